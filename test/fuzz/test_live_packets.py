"""Property-based fuzz: mutated NatNet FRAMEOFDATA packets, sent from the server's own data
socket over real loopback UDP into a real bridge that is streaming: the bridge keeps
publishing, and /diagnostics counts what it could not use."""
from __future__ import annotations

import struct

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

rclpy = pytest.importorskip('rclpy')
from rclpy.parameter import Parameter  # noqa: E402

from skate_ros.core.board.rider import RiderParams, simulate_session  # noqa: E402
from skate_ros.natnet import encoder  # noqa: E402
from skate_ros.natnet.server import NatNetServer  # noqa: E402
from skate_ros.nodes.mocap_bridge import MocapBridge  # noqa: E402
from skate_ros.nodes.runner import SpinningGraph  # noqa: E402

from nodes.test_mocap_bridge import LABELS, TOPICS, statuses  # noqa: E402
from ros_helpers import Collector, wait_for  # noqa: E402

EDGE_NUMBERS = [-1, -2 ** 31, 2 ** 31 - 1, 0, 1]


@pytest.fixture
def ros():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def test_mutated_packets_never_stop_a_streaming_bridge(ros):
    sim = simulate_session(RiderParams.from_config(duration_s=40.0))
    frames = list(sim.session.frames())
    server = NatNetServer(frames, LABELS, rate_hz=120.0, host='127.0.0.1', command_port=0,
                          data_port=0).start()
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, TOPICS, latched={'/mocap/marker_labels'}))
            bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='natnet'),
                Parameter('natnet.command_port', value=server.ports[0]),
                Parameter('diagnostics_period_s', value=0.2)]))
            assert wait_for(lambda: bridge.published > 10, 15.0)
            base = encoder.encode_frame(server.frame_record(frames[5]), server.version)

            @settings(max_examples=100, deadline=None,
                      suppress_health_check=[HealthCheck.too_slow,
                                             HealthCheck.function_scoped_fixture])
            @given(flips=st.lists(st.tuples(st.integers(0, len(base) - 1), st.integers(0, 255)),
                                  max_size=6),
                   cut=st.integers(0, len(base)),
                   number=st.one_of(st.none(), st.sampled_from(EDGE_NUMBERS),
                                    st.integers(-2 ** 31, 2 ** 31 - 1)))
            def check(flips, cut, number):
                packet = bytearray(base[:cut] if cut >= 4 else base)
                if number is not None and len(packet) >= 8:
                    packet[4:8] = struct.pack('<i', number)   # the int32 frame counter
                for offset, value in flips:
                    if offset < len(packet):
                        packet[offset] = value
                for client in server.clients:
                    server._data.sendto(bytes(packet), client)
                before = bridge.published
                assert wait_for(lambda: bridge.published > before, 5.0)   # still streaming
                assert bridge._thread.is_alive()

            check()
            assert bridge.internal_errors == 0, bridge.last_error
            assert wait_for(lambda: statuses(sink) and int(
                {kv.key: kv.value for kv in statuses(sink)[-1].values}['source_malformed'])
                > 0, 3.0)
    finally:
        server.stop()
