"""The mocap bridge with ``source:=qualisys`` over real DDS, fed by the QTM RT simulator over
real TCP: the same topics as for NatNet, from Qualisys' own client library."""
from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import PointCloud2

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.nodes import convert
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.runner import SpinningGraph
from skate_ros.qualisys.server import QtmServer

from ros_helpers import Collector, wait_for

LABELS = ('board', 'front', 'rear')
TOPICS = {'/mocap/markers': PointCloud2, '/mocap/force': WrenchStamped,
          '/diagnostics': DiagnosticArray}


@pytest.fixture
def ros():
    """An initialised rclpy context, shut down after the test (nodes destroyed first)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def test_bridge_publishes_qtm_frames_with_occlusions_and_force(ros):
    sim = simulate_session(RiderParams.from_config(duration_s=1.0,
                                                   occlusions=['front:0.4:0.2']))
    server = QtmServer(sim.session.frames(), LABELS, port=0, rate_hz=120.0).start()
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, TOPICS))
            graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='qualisys'),
                Parameter('qualisys.port', value=server.port)]))
            assert wait_for(server.done.is_set, 15.0)
            n = len(sim.session.frame_numbers)   # the bridge may lag on a loaded machine
            assert wait_for(lambda: sink.count('/mocap/markers') >= n, 10.0)
            assert wait_for(lambda: sink.count('/diagnostics') >= 1, 3.0)
    finally:
        server.stop()
    frames = [convert.marker_frame_from_cloud(m, LABELS) for m in sink.messages['/mocap/markers']]
    numbers = [f.frame_number for f in frames]
    assert numbers == list(sim.session.frame_numbers)
    truth = {int(n): m for n, m in zip(sim.session.frame_numbers, sim.session.markers)}
    for frame in frames:
        want = truth[frame.frame_number]
        seen = np.isfinite(want).all(axis=1)
        assert (np.isfinite(frame.positions).all(axis=1) == seen).all()   # NaN, never zeros
        # QTM streams float32 millimetres: 1e-6 m is far above their rounding at < 2 m
        np.testing.assert_allclose(frame.positions[seen], want[seen], atol=1e-6)
    forces = [m.wrench.force.y for m in sink.messages['/mocap/force']]
    assert len(forces) == len(frames)
