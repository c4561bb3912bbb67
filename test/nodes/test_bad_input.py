"""Bad input over real DDS and real UDP: a diagnostic, never a crash, a hang or a NaN on a topic."""
from __future__ import annotations

import math
import time

import numpy as np
from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from skate_ros.cli.main import main
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.formats import write_session
from skate_ros.natnet.server import FaultParams, NatNetServer
from skate_ros.nodes import convert
from skate_ros.nodes.estimator import Estimator
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.runner import SpinningGraph
from skate_ros.nodes.wobble_monitor import WobbleMonitor

from ros_helpers import Collector, wait_for

LABELS = ('board', 'front', 'rear')
OUTPUTS = {'/board/odometry': Odometry, '/board/wheel_angles': JointState,
           '/board/sine_fit': Float64MultiArray, '/wobble/margins': Float64MultiArray,
           '/rider/warning': DiagnosticArray, '/diagnostics': DiagnosticArray,
           '/mocap/markers': PointCloud2}


def all_finite(sink) -> bool:
    """No NaN/inf anywhere in the estimator's and monitor's numeric outputs."""
    values = []
    for m in sink.messages['/board/odometry']:
        values += [m.twist.twist.linear.x, m.pose.pose.position.x, *m.pose.covariance]
    for m in sink.messages['/board/wheel_angles']:
        values += [*m.position, *m.velocity]
    for name in ('/board/sine_fit', '/wobble/margins'):
        for m in sink.messages[name]:
            values += list(m.data)
    return bool(np.all(np.isfinite(values)))


def diag_values(sink, name):
    for msg in reversed(sink.messages['/diagnostics']):
        for status in msg.status:
            if status.name == name:
                return {kv.key: kv.value for kv in status.values}
    return {}


def test_malformed_truncated_and_oversized_packets_are_counted_not_fatal(ros):
    sim = simulate_session(RiderParams.from_config(duration_s=1.5))
    faults = FaultParams(seed=0, drop_probability=0.0, skip_frames=(), occlusion_probability=0.2,
                         truncate_frames=(20, 21), bad_count_frames=(40,),
                         garbage_frames=(60, 61, 62))
    server = NatNetServer(sim.session.frames(), LABELS, rate_hz=120.0, host='127.0.0.1',
                          command_port=0, data_port=0, faults=faults).start()
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, OUTPUTS))
            estimator = graph.add(Estimator(context=ros))
            graph.add(WobbleMonitor(context=ros))
            graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='natnet'),
                Parameter('natnet.command_port', value=server.ports[0])]))
            assert wait_for(server.done.is_set, 15.0)
            assert wait_for(lambda: diag_values(sink, 'skate_ros: mocap_bridge')
                            .get('source_malformed') == '6', 3.0)
    finally:
        server.stop()
    numbers = [convert.marker_frame_from_cloud(m, LABELS).frame_number
               for m in sink.messages['/mocap/markers'] if m.width]
    assert not {20, 21, 40, 60, 61, 62} & set(numbers)
    # the estimator went on estimating (every frame it got; a backlog on a loaded machine is
    # published as its newest estimate, so the odometry may be fewer)
    assert estimator.counts['fused'] > 150, estimator.counts
    assert sink.messages['/board/odometry']
    assert all_finite(sink)


def test_missing_label_in_the_stream_is_a_diagnostic(ros):
    sim = simulate_session(RiderParams.from_config(duration_s=1.0))
    two = [MarkerFrame(f.frame_number, f.stamp_s, LABELS[:2], f.positions[:2], f.force_n)
           for f in sim.session.frames()]
    server = NatNetServer(two, LABELS[:2], rate_hz=120.0, host='127.0.0.1', command_port=0,
                          data_port=0).start()
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, OUTPUTS))
            graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='natnet'),
                Parameter('natnet.command_port', value=server.ports[0])]))
            assert wait_for(lambda: 'rear' in diag_values(sink, 'skate_ros: mocap_bridge')
                            .get('source_last_error', ''), 5.0)
    finally:
        server.stop()
    assert sink.count('/mocap/markers') == 0


def test_nan_markers_out_of_order_duplicates_and_a_looped_file(ros, tmp_path):
    sim = simulate_session(RiderParams.from_config(duration_s=1.5, occlusions=['rear:0.5:0.3']))
    s = sim.session
    s.markers[30] = np.nan                    # a frame with every marker missing
    s.markers[40, 1, 0] = np.nan              # a half-NaN row
    order = list(range(len(s)))
    order[50], order[51] = order[51], order[50]   # out of order
    order.insert(70, 70)                          # duplicated
    from skate_ros.core.interfaces import Session
    shuffled = Session(s.rate_hz, s.labels, s.t[order], s.frame_numbers[order], s.markers[order],
                       s.force_n[order])
    path = tmp_path / 'messy.csv'  # CSV keeps the row order (a bag is read in time order)
    write_session(shuffled, path)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, OUTPUTS))
        estimator = graph.add(Estimator(context=ros))
        graph.add(WobbleMonitor(context=ros))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('source', value='file'), Parameter('file', value=str(path)),
            Parameter('loop', value=True), Parameter('start_delay_s', value=0.3)]))
        # the file plays twice and starts a third time: time jumps back twice
        assert wait_for(lambda: bridge.source.loops >= 2, 10.0)
        assert wait_for(lambda: int(diag_values(sink, 'skate_ros: mocap_bridge')
                                    .get('restarts', 0)) >= 2, 3.0)
    gate = bridge.gate.stats
    assert gate.duplicates >= 2 and gate.out_of_order >= 2 and gate.restarts >= 2
    # the half-NaN row became an occluded marker already in the reader (any NaN coordinate)
    assert gate.occlusions['front'] >= 2
    assert estimator.counts['fused'] > 300, estimator.counts   # (as above)
    assert sink.messages['/board/odometry']
    assert all_finite(sink)
    for m in sink.messages['/mocap/markers']:
        pts = np.frombuffer(bytes(m.data), dtype=np.float64).reshape(-1, 4)[:, :3] \
            if m.width else np.empty((0, 3))
        assert np.all(np.isfinite(pts))


def test_truncated_and_corrupt_bags_give_clear_messages(tmp_path, capsys):
    from skate_ros.formats import BagReader
    src = tmp_path / 'ok'
    assert main(['simulate', '--duration', '2', '--out', str(src)]) == 0
    data = (src / 'ok_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    reader = BagReader(cut)
    assert reader.damage and reader.message_count > 0
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    assert main(['replay', str(junk)]) == 2
    assert 'ERROR:' in capsys.readouterr().err
    assert math.isfinite(reader.message_count)


def test_bag_info_says_where_a_bag_is_damaged(tmp_path, capsys):
    src = tmp_path / 'ok'
    assert main(['simulate', '--duration', '2', '--out', str(src)]) == 0
    assert main(['bag-info', str(src)]) == 0
    data = (src / 'ok_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    capsys.readouterr()
    assert main(['bag-info', str(cut), '--json']) == 1
    import json
    info = json.loads(capsys.readouterr().out)
    assert 'truncated' in info['damage'] and info['topics']['/mocap/markers']['count'] > 0


class EstimatorWithABug(Estimator):
    """The real estimator plus one callback that raises, standing for a bug not yet found."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.create_timer(0.1, self.buggy)

    def buggy(self):
        raise RuntimeError('injected')


def test_an_exception_in_a_callback_is_reported_and_the_node_carries_on(ros):
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/diagnostics': DiagnosticArray}))
        node = graph.add(EstimatorWithABug(context=ros, parameter_overrides=[
            Parameter('diagnostics_period_s', value=0.2)]))

        def errors():
            return [s for m in sink.messages['/diagnostics'] for s in m.status
                    if s.name == 'skate_ros: estimator' and s.level == b'\x02']
        assert wait_for(lambda: len(errors()) >= 2, 10.0)   # reported again and again: alive
        assert all(t.is_alive() for t in graph._threads)
    status = errors()[-1]
    assert 'callback failed: RuntimeError: injected (test_bad_input.py:' in status.message
    assert node.counts['internal_errors'] >= 2


def test_a_bridge_without_a_server_says_so(ros):
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]   # nobody answers here (bound, never read)
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, {'/diagnostics': DiagnosticArray}))
            graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='natnet'), Parameter('natnet.command_port', value=port),
                Parameter('diagnostics_period_s', value=0.2)]))
            assert wait_for(lambda: any(
                st.message.startswith('no frames yet: no SERVERINFO from 127.0.0.1:')
                for m in sink.messages['/diagnostics'] for st in m.status), 10.0)
    last = sink.messages['/diagnostics'][-1].status[0]
    assert last.level == b'\x01'


def test_estimator_counters_are_current_not_those_of_its_last_estimate(ros):
    from rclpy.node import Node
    sim = simulate_session(RiderParams.from_config(duration_s=0.5))
    frames = list(sim.session.frames())[:40]
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/diagnostics': DiagnosticArray,
                                         '/board/odometry': Odometry}))
        graph.add(Estimator(context=ros, parameter_overrides=[
            Parameter('diagnostics_period_s', value=0.2)]))
        feeder = graph.add(Node('feeder', context=ros))
        pub = feeder.create_publisher(PointCloud2, '/mocap/markers', 100)
        assert wait_for(lambda: pub.get_subscription_count() >= 1, 5.0)
        msgs = [convert.marker_cloud_msg(f, 1000.0 + f.stamp_s, 'world') for f in frames]
        for msg in msgs + [msgs[-1]] * 25:   # then 25 repeats: no estimate comes of them
            pub.publish(msg)
            time.sleep(0.002)
        assert wait_for(lambda: diag_values(sink, 'skate_ros: estimator').get('frames') == '65',
                        5.0), diag_values(sink, 'skate_ros: estimator')
    values = diag_values(sink, 'skate_ros: estimator')
    assert values['core_frames'] == '65' and values['dropped_duplicate'] == '25'
    assert int(values['estimates']) == len(sink.messages['/board/odometry']) <= 40
