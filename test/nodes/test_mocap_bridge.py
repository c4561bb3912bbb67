"""The mocap bridge over real DDS, fed by the NatNet simulator over real loopback UDP."""
from __future__ import annotations

import json

import numpy as np
from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.natnet.server import FaultParams, NatNetServer
from skate_ros.nodes import convert
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.runner import SpinningGraph

from ros_helpers import Collector, rider_config, wait_for

LABELS = ('board', 'front', 'rear')
TOPICS = {'/mocap/markers': PointCloud2, '/mocap/marker_labels': String,
          '/mocap/board_pose': PoseStamped, '/mocap/force': WrenchStamped,
          '/diagnostics': DiagnosticArray}


def test_simulated_source_publishes_every_frame_with_labels(ros, tmp_path):
    cfg = rider_config(tmp_path, duration_s=1.0)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, TOPICS, latched={'/mocap/marker_labels'}))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg)]))
        assert wait_for(lambda: bridge.finished and sink.count('/mocap/markers') >= 121, 10.0)
        assert wait_for(lambda: sink.count('/diagnostics') >= 1, 3.0)
    labels = json.loads(sink.messages['/mocap/marker_labels'][0].data)
    assert labels['labels'] == list(LABELS)
    frames = [convert.marker_frame_from_cloud(m, LABELS) for m in sink.messages['/mocap/markers']]
    assert [f.frame_number for f in frames] == list(range(121))
    sim = simulate_session(RiderParams.from_config(cfg))
    got = np.array([f.positions for f in frames])
    assert np.allclose(got, sim.session.markers, atol=1e-12)  # FLOAT64 on the wire: exact
    stamps = np.array([f.stamp_s for f in frames])
    # Stamps follow the capture times, mapped by the running-minimum clock offset. Within its
    # 240-frame window that offset only falls (the first frames' scheduling delay: above
    # 0.5 ms under load, measured), by at most max_slew = half a frame interval per frame, so
    # the stamps advance by 1/120 s except while it falls, by at least half of that, never
    # back, and never by the receive-time jitter of each frame.
    # (float64 epoch seconds resolve 2.4e-7 s at 1.7e9 s: 5e-7 of round-off either side)
    steps = np.diff(stamps)
    assert np.all(steps >= 0.5 / 120 - 5e-7) and np.all(steps <= 1 / 120 + 5e-7), steps
    assert np.median(np.abs(steps - 1 / 120)) < 1e-6
    assert len(sink.messages['/mocap/force']) == 121


def test_natnet_stream_with_drops_and_occlusions(ros, tmp_path):
    sim = simulate_session(RiderParams.from_config(duration_s=1.5, occlusions=['front:0.5:0.25']))
    faults = FaultParams.none().__class__(0, 0.0, (10, 11, 50), 0.0, (), (70,), ())
    server = NatNetServer(sim.session.frames(), LABELS, rate_hz=120.0, host='127.0.0.1',
                          command_port=0, data_port=0, faults=faults).start()
    try:
        cmd_port, _ = server.ports
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, TOPICS, latched={'/mocap/marker_labels'}))
            graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='natnet'),
                Parameter('natnet.command_port', value=cmd_port)]))
            assert wait_for(lambda: server.done.is_set(), 10.0)
            assert wait_for(lambda: sink.count('/diagnostics') >= 1, 3.0)
            wait_for(lambda: False, 0.3)  # let the last frames land
    finally:
        server.stop()
    frames = [convert.marker_frame_from_cloud(m, LABELS) for m in sink.messages['/mocap/markers']]
    numbers = [f.frame_number for f in frames]
    assert 10 not in numbers and 11 not in numbers and 50 not in numbers and 70 not in numbers
    assert numbers == sorted(numbers)
    hidden = [f for f in frames if 60 <= f.frame_number < 90]
    # occluded markers are left out of the cloud, never sent as zeros
    assert hidden and all(np.isnan(f.positions[1]).all() for f in hidden)
    for f in frames:
        assert not np.any(f.positions == 0.0)
    diag = sink.messages['/diagnostics'][-1].status[0]
    values = {kv.key: kv.value for kv in diag.values}
    assert int(values['dropped_frames']) >= 4  # 3 skipped + 1 malformed (bad count)
    assert int(values['source_malformed']) >= 1
