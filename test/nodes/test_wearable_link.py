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
            progress = {'frames': -1, 'since': time.monotonic()}

            def drained() -> bool:   # every frame, or none for 2 s (a loaded machine queues)
                seen = estimator.counts['frames']
                if seen != progress['frames']:
                    progress.update(frames=seen, since=time.monotonic())
                return seen >= n - 1 or time.monotonic() - progress['since'] > 2.0
            assert wait_for(drained, 60.0)
            # the input stopped: the monitor says STALE, at its heartbeat rate
            assert wait_for(lambda: sink.count(LEVEL) and sink.messages[LEVEL][-1].data == 3,
                            5.0)
            time.sleep(0.3)
            with sink._lock:   # one snapshot of the three topics (STALE goes on at 20 Hz)
                published = [m.data for m in sink.messages[LEVEL]]
                warnings = list(sink.messages[WARNING])
                ttw = [m.data for m in sink.messages[TTW]]
            assert wait_for(lambda: len([f for f in receiver.of_kind('frame') if not f['flags']])
                            >= len(published), 5.0)
            stats = link.link.stats
    finally:
        counts = receiver.close()
    decoded = receiver.of_kind('frame')
    forwarded = [f for f in decoded if not f['flags'] & fr.FLAG_REPEAT]
    # every warning's level reached the device, in order, none lost, none invented (the
    # monitor's STALE goes on at 20 Hz after the snapshot: those came later)
    assert [f['level'] for f in forwarded][:len(published)] == published
    assert {0, 1, 3} <= set(published)   # this session reaches WARN, then stops: STALE
    assert counts['crc_errors'] == 0 and counts['old_frames'] == 0
    assert stats.frames_dropped == 0 and stats.failures == 0
    # /rider/level and /rider/warning go out together, as do the time to wobble's (-1: none)
    # (the snapshot may fall between one STALE's three messages: one apart at most)
    counts = (len(published), len(warnings), len(ttw))
    assert max(counts) - min(counts) <= 1, counts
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


class Feeder:
    """Odometry at ~120 Hz from a thread, stamped now, at a steady speed (the monitor's input)."""

    def __init__(self, node, speed_mps: float = 2.0):
        import threading
        from nav_msgs.msg import Odometry
        from skate_ros.nodes import convert
        self.pub = node.create_publisher(Odometry, '/board/odometry', 100)
        self._stop = threading.Event()

        def run():
            msg = Odometry()
            msg.twist.twist.linear.x = speed_mps
            while not self._stop.is_set():
                msg.header.stamp = convert.to_time(time.time())
                self.pub.publish(msg)
                time.sleep(1 / 120)
        self._thread = threading.Thread(target=run, daemon=True)

    def start(self) -> 'Feeder':
        assert wait_for(lambda: self.pub.get_subscription_count() > 0, 10.0)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def link_status(sink) -> list[dict]:
    """The wearable link's /diagnostics entries so far: level, message and values."""
    out = []
    for msg in list(sink.messages['/diagnostics']):
        for s in msg.status:
            if s.name == 'skate_ros: wearable_link':
                out.append({'level': int.from_bytes(s.level, 'little'), 'message': s.message,
                            **{kv.key: kv.value for kv in s.values}})
    return out


FAST = {'reopen_min_s': 0.05, 'reopen_max_s': 0.4, 'diagnostics_period_s': 0.1}


@pytest.mark.alone
def test_unplugged_device_is_reopened_with_backoff(ros, tmp_path):
    exe = built_receiver()
    port = tmp_path / 'ttyWEARABLE'      # a stable name, as /dev/serial/by-id gives one
    first = Receiver.pty(exe, link_path=port)
    second = None
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, {'/diagnostics': DiagnosticArray}))
            monitor = graph.add(WobbleMonitor(context=ros))
            link = graph.add(WearableLink(context=ros, parameter_overrides=params(
                {'serial.port': str(port), **FAST})))
            feeder = Feeder(monitor).start()
            assert wait_for(lambda: len(first.of_kind('frame')) >= 20, 10.0)
            first.close()                                    # unplugged
            assert wait_for(lambda: link.link.state == 'down', 5.0)
            time.sleep(1.0)   # reopen attempts against a name that leads nowhere, backing off
            assert link.link.state == 'down' and link.link.retry_in_s() <= 0.4
            down = link_status(sink)[-1]
            seq_at_replug = link.forwarder.seq
            second = Receiver.pty(exe, link_path=port)      # plugged back
            assert wait_for(lambda: len(second.of_kind('frame')) >= 20, 10.0)
            assert wait_for(lambda: link_status(sink)[-1]['state'] == 'up', 5.0)
            feeder.stop()
            stats = link.link.stats
    finally:
        first.close()
        if second is not None:
            second.close()
    assert down['level'] == 2 and down['message'].startswith('link down: ')
    assert stats.failures == 1 and stats.reopens == 1
    # no queue: the frames written while unplugged are gone, not delivered late on replug
    assert all(f['seq'] > seq_at_replug for f in second.of_kind('frame'))
    # 2 m/s: nothing near a wobble (a machine loaded enough to stall the feed can make the
    # monitor say STALE in between, which is the truth then; never WARN or ERROR)
    assert {f['level'] for f in second.of_kind('frame')} <= {0, 3}


def _free_udp_port() -> int:
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_unreachable_udp_host_is_a_diagnostic_then_reached(ros):
    exe = built_receiver()
    port = _free_udp_port()          # nothing listens: the kernel refuses the datagrams
    receiver = None
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, {'/diagnostics': DiagnosticArray}))
            monitor = graph.add(WobbleMonitor(context=ros))
            link = graph.add(WearableLink(context=ros, parameter_overrides=params(
                {'transport': 'udp', 'udp.host': '127.0.0.1', 'udp.port': port, **FAST})))
            feeder = Feeder(monitor).start()
            assert wait_for(lambda: any(s['state'] == 'down' for s in link_status(sink)), 10.0)
            down = next(s for s in link_status(sink) if s['state'] == 'down')
            receiver = Receiver.udp(exe, port=port)
            assert wait_for(lambda: len(receiver.of_kind('frame')) >= 10, 10.0)
            feeder.stop()
    finally:
        if receiver is not None:
            receiver.close()
    assert 'refused' in down['last_error'].lower() and down['level'] == 2
    assert link.link.stats.reopens >= 1


def _node_process(*ros_args: str):
    import subprocess
    import sys
    return subprocess.run([sys.executable, '-m', 'skate_ros.nodes.wearable_link', '--ros-args',
                           *ros_args], capture_output=True, text=True, timeout=60)


def test_a_port_missing_at_start_is_one_line_naming_it(tmp_path):
    missing = tmp_path / 'ttyACM9'
    run = _node_process('-p', f'serial.port:={missing}')
    lines = [x for x in run.stderr.splitlines() if x.strip()]
    assert run.returncode == 2 and len(lines) == 1, run.stderr
    assert lines[0].startswith('ERROR: wearable_link: ') and str(missing) in lines[0]


def test_a_refused_baud_is_one_line_naming_port_and_baud():
    # a pty takes any rate; a device that is not a serial port refuses the termios settings
    run = _node_process('-p', 'serial.port:=/dev/null', '-p', 'serial.baud:=230400')
    lines = [x for x in run.stderr.splitlines() if x.strip()]
    assert run.returncode == 2 and len(lines) == 1, run.stderr
    assert '/dev/null refused 230400 baud' in lines[0]


@pytest.mark.alone
def test_the_graph_stopping_is_stale_then_silence_never_ok(ros):
    exe = built_receiver()
    receiver = Receiver.pty(exe)
    try:
        with SpinningGraph(ros) as outer:
            link = outer.add(WearableLink(context=ros, parameter_overrides=params(
                {'serial.port': receiver.path, **FAST})))
            with SpinningGraph(ros) as inner:
                monitor = inner.add(WobbleMonitor(context=ros))
                feeder = Feeder(monitor).start()
                assert wait_for(lambda: len(receiver.of_kind('frame')) >= 30, 10.0)
                feeder.stop()                   # the estimator stops: the monitor says STALE
                stopped_at = len(receiver.of_kind('frame'))
                assert wait_for(lambda: any(f['condition'] == fr.CONDITIONS['stale']
                                            for f in receiver.of_kind('frame')), 5.0)
            # the monitor is gone: the link says STALE itself, "no warning"
            assert wait_for(lambda: any(f['condition'] == fr.NO_WARNING
                                        for f in receiver.of_kind('frame')), 5.0)
            assert link.link.state == 'up'
        # the link is gone too: the device hears silence and plays "no protection"
        assert wait_for(lambda: receiver.of_kind('silence'), 5.0)
    finally:
        receiver.close()
    frames = receiver.of_kind('frame')
    assert frames[0]['level'] == 0
    # what came after the input stopped: (the OK frames already on their way, then) STALE only
    tail = frames[stopped_at:]
    first_stale = next(i for i, f in enumerate(tail) if f['level'] == 3)
    assert all(f['level'] == 3 for f in tail[first_stale:])
    silence = receiver.of_kind('silence')[0]
    assert silence['level'] == 3 and silence['pulse_ms'] == 500


@pytest.mark.alone   # a live 120 Hz run: it keeps pace only with the machine to itself
def test_the_demo_drives_a_wearable_link(tmp_path, capsys):
    import json
    from skate_ros.cli.main import main
    exe = built_receiver()
    receiver = Receiver.udp(exe)
    try:
        code = main(['demo', '--duration', '4', '--out', str(tmp_path / 'demo'), '--json',
                     '--wearable', f'udp:127.0.0.1:{receiver.port}'])
        summary = json.loads(capsys.readouterr().out)
    finally:
        counts = receiver.close()
    # the demo's own verdict (frames kept pace) is test_graph.py's; here: the link's part
    assert code in (0, 1) and summary['frames']['served'] > 0
    link = summary['wearable_link']
    decoded = receiver.of_kind('frame')
    # every frame the link wrote was decoded (UDP on loopback), none failed its CRC
    assert link['state'] == 'up' and int(link['frames_dropped']) == 0
    assert len(decoded) >= int(link['frames_sent']) > 0 and counts['crc_errors'] == 0
    # every level the demo's warnings reached, the device heard
    names = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    assert set(summary['warnings']['levels_reached']) <= {names[f['level']] for f in decoded}
    assert summary['warnings']['levels_reached']


def test_a_wearable_target_that_is_neither_serial_nor_udp_is_one_line(capsys):
    from skate_ros.cli.main import main
    assert main(['demo', '--duration', '1', '--wearable', 'bluetooth:AA:BB']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ERROR: --wearable 'bluetooth:AA:BB': expected serial:PORT or udp:HOST:PORT"]
