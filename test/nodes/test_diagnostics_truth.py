"""Over real DDS: a node's /diagnostics never says OK while its output is empty (the bridge's
own cases are in test_mocap_bridge.py)."""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2

from skate_ros.nodes.estimator import Estimator
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.recorder import Recorder
from skate_ros.nodes.runner import SpinningGraph

from ros_helpers import Collector, rider_config, wait_for

TOPICS = {'/diagnostics': DiagnosticArray, '/board/odometry': Odometry}
PERIOD = Parameter('diagnostics_period_s', value=0.2)


def statuses(sink, name):
    with sink._lock:
        return [s for m in sink.messages['/diagnostics'] for s in m.status if s.name == name]


def test_markers_that_yield_no_odometry_are_not_reported_ok(ros, tmp_path):
    cfg = rider_config(tmp_path, duration_s=4.0)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, TOPICS))
        estimator = graph.add(Estimator(context=ros, parameter_overrides=[PERIOD]))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('wait_for_subscribers', value=1),
            Parameter('wait_for_subscribers_timeout_s', value=30.0)]))

        def last():
            got = statuses(sink, 'skate_ros: estimator')
            return got[-1] if got else None
        assert wait_for(lambda: last() is not None and last().level == b'\x00', 30.0)
        assert wait_for(bridge.done.is_set, 30.0)
        # The bridge's file has ended; another node goes on publishing clouds on the markers'
        # topic that are not in the bridge's layout: markers arrive, no odometry goes out.
        other = graph.add(Node('other_cloud_source', context=ros))
        pub = other.create_publisher(PointCloud2, '/mocap/markers', 10)
        odometry = sink.count('/board/odometry')
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not (
                estimator.counts['bad_messages'] > 0
                and last().message.startswith('no odometry for')):
            pub.publish(PointCloud2())
            time.sleep(0.02)
        status = last()
    assert estimator.counts['bad_messages'] > 0
    assert status.level == b'\x01', status.message
    assert status.message.startswith('no odometry for'), status.message
    assert sink.count('/board/odometry') == odometry   # nothing went out meanwhile


def test_a_recorder_writing_nothing_is_not_reported_ok(ros, tmp_path):
    cfg = rider_config(tmp_path, duration_s=1.0)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, TOPICS))
        recorder = graph.add(Recorder(context=ros, parameter_overrides=[
            Parameter('output_dir', value=str(tmp_path)), Parameter('bag_name', value='rec'),
            PERIOD]))

        def messages():
            return [s.message for s in statuses(sink, 'recorder')]
        # only the nodes' diagnostics on the graph: nothing of a session is written
        assert wait_for(lambda: len(messages()) >= 3, 10.0)
        assert set(messages()) == {'recording: nothing written yet'}
        assert all(s.level == b'\x01' for s in statuses(sink, 'recorder'))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('start_delay_s', value=1.0)]))
        assert wait_for(lambda: 'recording' in messages(), 15.0), messages()
        assert wait_for(bridge.done.is_set, 15.0)
        # the session is over: the bag gets nothing more, and the recorder says so
        assert wait_for(lambda: messages()[-1].startswith('recording: nothing written for'),
                        10.0), messages()
    last = statuses(sink, 'recorder')[-1]
    assert last.level == b'\x01'
    assert recorder.counts['/mocap/markers'] > 0
