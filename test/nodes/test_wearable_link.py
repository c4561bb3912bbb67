"""The warning reaches the device: a committed session replayed through the estimator and the
monitor, /rider/level and /rider/warning -> wearable_link -> the host-built C receiver, over a
real pseudo-terminal pair (raw, at a baud) and over UDP on loopback. The level sequence the
receiver decodes is the one on /rider/level, nothing lost, each change in the frame that
carries it; when the graph stops the device hears STALE, then silence, never OK."""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float32, UInt8

from skate_ros.formats import BagReader
from skate_ros.nodes.estimator import Estimator
from skate_ros.nodes.player import Player
from skate_ros.nodes.runner import SpinningGraph
from skate_ros.nodes.wearable_link import WearableLink
from skate_ros.nodes.wobble_monitor import WobbleMonitor
from skate_ros.wearable import frame as fr
from skate_ros.wearable.host import Receiver

from ros_helpers import Collector, wait_for
from wearable_receiver import built_receiver

BAGS = Path(__file__).resolve().parents[2] / 'bags'
LEVEL, TTW, WARNING = '/rider/level', '/rider/time_to_wobble', '/rider/warning'


def params(values: dict) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def link_params(receiver: Receiver, transport: str) -> dict:
    if transport == 'pty':
        return {'transport': 'serial', 'serial.port': receiver.path, 'serial.baud': 115200}
    return {'transport': 'udp', 'udp.host': '127.0.0.1', 'udp.port': receiver.port}


@pytest.mark.alone
@pytest.mark.parametrize('transport', ['pty', 'udp'])
def test_replayed_session_reaches_the_c_receiver(ros, transport):
    exe = built_receiver()
    bag = BAGS / 'session_trial5'
    n = BagReader(bag).topics['/mocap/markers'].message_count
    receiver = Receiver.pty(exe) if transport == 'pty' else Receiver.udp(exe)
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, {LEVEL: UInt8, TTW: Float32, WARNING: DiagnosticArray}))
            estimator = graph.add(Estimator(context=ros))
            # W_s = 0: a wobble speed of 4.73 m/s, approached in this session (OK, then WARN)
            graph.add(WobbleMonitor(context=ros, parameter_overrides=params(
                {'somatosensory_weight': 0.0})))
            link = graph.add(WearableLink(context=ros, parameter_overrides=params(
                link_params(receiver, transport))))
            assert wait_for(lambda: link.inputs[0].get_publisher_count() > 0
                            and sink.count(LEVEL) == 0, 10.0)
            player = graph.add(Player(context=ros, parameter_overrides=params(
                {'bag': str(bag), 'rate': 1.0,
                 'only_topics': ['/mocap/markers', '/mocap/marker_labels', '/mocap/force']})))
            assert wait_for(lambda: player.done.is_set(), 60.0)
            assert wait_for(lambda: estimator.counts['frames'] >= n - 1, 20.0)
            # the input stopped: the monitor says STALE, at its heartbeat rate
            assert wait_for(lambda: sink.count(LEVEL) and sink.messages[LEVEL][-1].data == 3,
                            5.0)
            time.sleep(0.3)
            published = [m.data for m in list(sink.messages[LEVEL])]
            warnings = list(sink.messages[WARNING])
            ttw = [m.data for m in list(sink.messages[TTW])]
            assert wait_for(lambda: len([f for f in receiver.of_kind('frame') if not f['flags']])
                            >= len(published), 5.0)
            stats = link.link.stats
    finally:
        counts = receiver.close()
    decoded = receiver.of_kind('frame')
    forwarded = [f for f in decoded if not f['flags'] & fr.FLAG_REPEAT]
    # every warning's level reached the device, in order, none lost, none invented
    assert [f['level'] for f in forwarded] == published
    assert {0, 1, 3} <= set(published)   # this session reaches WARN, then stops: STALE
    assert counts['crc_errors'] == 0 and counts['old_frames'] == 0
    assert stats.frames_dropped == 0 and stats.failures == 0
    # /rider/level and /rider/warning go out together, as do the time to wobble's (-1: none)
    assert len(published) == len(warnings) == len(ttw)
    assert all(t == -1.0 or t >= 0.0 for t in ttw)
    # each level change is in the frame forwarded for it (a heartbeat repeat never carries a
    # new level first), so it reaches the device within one heartbeat of the topic's
    changes = [(a['level'], b) for a, b in zip(decoded, decoded[1:]) if a['level'] != b['level']]
    late = [b for _, b in changes if b['flags'] & fr.FLAG_REPEAT
            and b['condition'] != fr.NO_WARNING]
    assert changes and not late
    # after the session, nothing but STALE: the device never hears OK that was not said
    last_fresh = max(i for i, f in enumerate(decoded) if f['level'] != 3)
    assert all(f['level'] == 3 for f in decoded[last_fresh + 1:])
    # the coded time to wobble is the topic's, to its 10 ms step
    coded = [f['ttw_cs'] for f in forwarded]
    for t, c in zip(ttw, coded):
        assert (c == 0xFFFF) if t < 0 else abs(c * fr.TTW_UNIT_S - min(t, 655.34)) <= 0.006
