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
        # the end of the session is reported (the console script then exits 0)
        assert wait_for(bridge.done.is_set, 5.0)
        assert wait_for(lambda: any(s.message == 'end of file: 121 frames published'
                                    for s in statuses(sink)), 3.0)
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


# --- robustness: nothing a source sends stops the stream; diagnostics tell the truth ---------

import dataclasses  # noqa: E402
import os  # noqa: E402
import queue  # noqa: E402
import re  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from skate_ros.core.interfaces import MarkerFrame  # noqa: E402


class QueueSource:
    """Frames handed in by the test, as a live source would deliver them."""

    finished = False
    notes: list = []
    labels_version = 1

    def __init__(self):
        self.queue = queue.Queue()

    def describe(self):
        return 'test queue'

    def open(self):
        pass

    def poll(self, timeout_s):
        try:
            return [self.queue.get(timeout=timeout_s)]
        except queue.Empty:
            return []

    def stats(self):
        return {}

    def close(self):
        pass


def bridge_on_queue(ros, graph, sink_topics=TOPICS, **overrides):
    """A real bridge whose source thread reads a QueueSource (swapped in while the thread
    waits for its first subscriber), and a collector (that subscriber)."""
    params = [Parameter('wait_for_subscribers', value=1),
              *(Parameter(k, value=v) for k, v in overrides.items())]
    bridge = graph.add(MocapBridge(context=ros, parameter_overrides=params))
    source = bridge.source = QueueSource()
    sink = graph.add(Collector(ros, sink_topics, latched={'/mocap/marker_labels'}))
    return bridge, source, sink


def good_frame(number, t):
    pos = np.array([[0.0, 0.0, 0.1], [0.2, 0.01, 0.18], [-0.2, -0.01, 0.18]]) + [t, 0, 0]
    return MarkerFrame(number, 100.0 + t, LABELS, pos, 10.0)


def statuses(sink):
    return [s for m in sink.messages['/diagnostics'] for s in m.status
            if s.name == 'skate_ros: mocap_bridge']


def test_bad_frames_are_dropped_counted_and_reported_and_the_stream_goes_on(ros):
    wrap = 2 ** 31
    frames = [good_frame(wrap - 3 + i, i / 120) for i in range(3)]       # up to 2^31 - 1
    frames += [good_frame(-wrap + i, (3 + i) / 120) for i in range(3)]   # int32 wrap (Motive)
    bad = [MarkerFrame(7, float('nan'), LABELS, frames[0].positions.copy(), 1.0),  # NaN stamp
           MarkerFrame(8, 1e300, LABELS, frames[0].positions.copy(), 1.0),         # huge stamp
           MarkerFrame(9, 100.1, LABELS[:2], np.zeros((2, 3)), 1.0)]               # wrong shape
    after = [good_frame(-wrap + 3 + i, (6 + i) / 120) for i in range(3)]
    with SpinningGraph(ros) as graph:
        bridge, source, sink = bridge_on_queue(ros, graph, diagnostics_period_s=0.2)
        assert wait_for(lambda: bridge.pub_markers.get_subscription_count() >= 1, 5.0)
        for f in frames[:3] + bad[:1] + frames[3:] + bad[1:] + after:
            source.queue.put(f)
        assert wait_for(lambda: sink.count('/mocap/markers') >= 9, 5.0)
        assert wait_for(lambda: any(s.level == b'\x01' and 'bad frame' in s.message
                                    for s in statuses(sink)), 3.0)
        assert bridge._thread.is_alive()
    numbers = [convert.marker_frame_from_cloud(m, LABELS).frame_number
               for m in sink.messages['/mocap/markers']]
    # the int32 counter read as UINT32 runs on through its wrap: one step each, no restart
    assert numbers == list(range(wrap - 3, wrap + 6))
    assert bridge.gate.stats.restarts == 0 and bridge.gate.stats.dropped_frames == 0
    assert bridge.bad_frames == 3
    warn = next(s for s in statuses(sink) if 'bad frame' in s.message)
    assert re.search(r'\(\w+\.py:\d+\)', warn.message), warn.message   # file:line of the cause


def test_a_stopped_stream_is_not_reported_as_streaming(ros):
    sim = simulate_session(RiderParams.from_config(duration_s=0.5))
    server = NatNetServer(sim.session.frames(), LABELS, rate_hz=120.0, host='127.0.0.1',
                          command_port=0, data_port=0).start()
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, TOPICS, latched={'/mocap/marker_labels'}))
            graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='natnet'),
                Parameter('natnet.command_port', value=server.ports[0]),
                Parameter('diagnostics_period_s', value=0.2),
                Parameter('stale_after_s', value=0.5)]))
            assert wait_for(server.done.is_set, 10.0)
            assert wait_for(lambda: any(s.message.startswith('stream stopped')
                                        for s in statuses(sink)), 3.0)
    finally:
        server.stop()
    last = statuses(sink)[-1]
    values = {kv.key: kv.value for kv in last.values}
    assert last.level == b'\x01' and last.message.startswith('stream stopped')
    assert float(values['rate_hz']) == 0.0 and int(values['published']) > 50


def test_marker_set_renamed_in_motive_is_reported_and_followed(ros):
    sim = simulate_session(RiderParams.from_config(duration_s=6.0))
    server = NatNetServer(sim.session.frames(), LABELS, rate_hz=120.0, host='127.0.0.1',
                          command_port=0, data_port=0).start()
    try:
        with SpinningGraph(ros) as graph:
            sink = graph.add(Collector(ros, TOPICS, latched={'/mocap/marker_labels'}))
            bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('source', value='natnet'),
                Parameter('natnet.command_port', value=server.ports[0]),
                Parameter('natnet.recheck_model_after_s', value=0.3),
                Parameter('diagnostics_period_s', value=0.2)]))
            assert wait_for(lambda: bridge.published > 20, 10.0)
            server.params = dataclasses.replace(server.params, marker_set='skateboard_2')

            def last_error():
                got = statuses(sink)
                return {kv.key: kv.value for kv in got[-1].values}.get(
                    'source_last_error', '') if got else ''
            assert wait_for(lambda: 'skateboard_2' in last_error(), 5.0), last_error()
            assert "no marker set 'skateboard'" in last_error()
            before = bridge.published
            labels_before = sink.count('/mocap/marker_labels')
            assert bridge.set_parameters([Parameter('natnet.marker_set',
                                                    value='skateboard_2')])[0].successful
            assert wait_for(lambda: bridge.published > before + 20, 5.0)
            assert wait_for(lambda: sink.count('/mocap/marker_labels') > labels_before, 3.0)

            def markers_again():   # frames go on without markers until the new model is in
                clouds = sink.messages['/mocap/markers']
                return bool(clouds) and np.isfinite(
                    convert.marker_frame_from_cloud(clouds[-1], LABELS).positions).all()
            # 5 s: the model asked for again (recheck_model_after_s 0.3) on a loaded machine
            assert wait_for(markers_again, 5.0), 'no markers under the new name'
    finally:
        server.stop()
    frames = [convert.marker_frame_from_cloud(m, LABELS) for m in sink.messages['/mocap/markers']]
    assert np.isfinite(frames[-1].positions).all()  # markers again, under the new name


# --- frames that no longer carry the labels: said at once, and the return too ----------------
# The bridge's diagnostics timer is set far beyond the test (TIMERLESS), so every status the
# test sees was published the moment the bridge's frames lost or regained labels.
TIMERLESS = Parameter('diagnostics_period_s', value=3600.0)
MISSING_AFTER_S = 0.5   # config/mocap_bridge.yaml missing_after_s


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def _natnet_bridge(ros, graph, server):
    sink = graph.add(Collector(ros, TOPICS, latched={'/mocap/marker_labels'}))
    bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
        Parameter('source', value='natnet'),
        Parameter('natnet.command_port', value=server.ports[0]), TIMERLESS]))
    return bridge, sink


def test_a_marker_set_renamed_mid_stream_is_reported_within_a_second_and_its_return(ros):
    sim = simulate_session(RiderParams.from_config(duration_s=20.0))
    server = NatNetServer(sim.session.frames(), LABELS, rate_hz=120.0, host='127.0.0.1',
                          command_port=0, data_port=0).start()
    try:
        with SpinningGraph(ros) as graph:
            bridge, sink = _natnet_bridge(ros, graph, server)
            assert wait_for(lambda: bridge.published > 20, 10.0)
            assert statuses(sink) == []   # streaming with every label: nothing to say yet
            server.params = dataclasses.replace(server.params, marker_set='skateboard_2')
            assert wait_for(lambda: statuses(sink), 5.0)
            warn = statuses(sink)[0]
            values = _values(warn)
            assert warn.level == b'\x01', warn.message
            assert "no marker set 'skateboard'" in warn.message, warn.message
            # the set the frames hold, with its labels (from the model asked for at once)
            assert "'skateboard_2' ['board', 'front', 'rear']" in warn.message, warn.message
            assert 'natnet.marker_set:=skateboard_2' in warn.message, warn.message
            assert values['labels_missing'] == 'board,front,rear' and values['labels_seen'] == ''
            # Said within a second of the rename, on the stream's own capture clock: the labels
            # had been gone for the window and at most one 120 Hz frame more (and drops).
            assert MISSING_AFTER_S < float(values['labels_missing_for_s']) <= 1.0, values
            assert values['source_marker_sets_seen'] == 'skateboard_2'
            # longer than stale_after_s (1 s) under the refused model: the frames go on, empty,
            # and the bridge still says why, not that the stream stopped
            assert wait_for(lambda: bridge.source.frames_without_model > 1.5 * 120, 5.0)
            level, message, _ = bridge.status(advance=False)
            assert level == 1 and message.startswith('no marker of'), message
            server.params = dataclasses.replace(server.params, marker_set='skateboard')
            assert wait_for(lambda: statuses(sink)[-1].level == b'\x00', 5.0), \
                statuses(sink)[-1].message
            back = statuses(sink)[-1]
            assert back.message.startswith('streaming'), back.message
            assert _values(back)['labels_missing'] == ''
            assert _values(back)['labels_seen'] == 'board,front,rear'
            published = bridge.published
            assert wait_for(lambda: bridge.published > published + 20, 5.0)
    finally:
        server.stop()
    frames = [convert.marker_frame_from_cloud(m, LABELS) for m in sink.messages['/mocap/markers']]
    assert np.isfinite(frames[-1].positions).all()   # markers again, under the old name


def test_labels_dropping_out_are_named_and_their_return_is_reported(ros):
    # the front toe marker is hidden for 1.5 s from t = 1 s (three times the window); the
    # others stay visible
    sim = simulate_session(RiderParams.from_config(duration_s=4.0,
                                                   occlusions=['front:1.0:1.5']))
    server = NatNetServer(sim.session.frames(), LABELS, rate_hz=120.0, host='127.0.0.1',
                          command_port=0, data_port=0).start()
    try:
        with SpinningGraph(ros) as graph:
            bridge, sink = _natnet_bridge(ros, graph, server)
            assert wait_for(lambda: len(statuses(sink)) >= 2, 15.0), \
                [s.message for s in statuses(sink)]
            warn, back = statuses(sink)[:2]
    finally:
        server.stop()
    values = _values(warn)
    assert warn.level == b'\x01', warn.message
    assert "label(s) ['front'] missing" in warn.message, warn.message
    assert "seen: ['board', 'rear']" in warn.message, warn.message
    assert values['labels_missing'] == 'front' and values['labels_seen'] == 'board,rear'
    assert MISSING_AFTER_S < float(values['labels_missing_for_s']) <= 1.0, values
    assert back.level == b'\x00' and back.message.startswith('streaming'), back.message
    assert _values(back)['labels_missing'] == ''


def _start(module, *ros_args):
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *ros_args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ))


def _wait_line(proc, text, timeout_s):
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        seen.append(line)
        if text in line:
            return ''.join(seen)
    raise AssertionError(f'{text!r} not seen: {"".join(seen)}')


def test_ctrl_c_on_a_streaming_bridge_exits_cleanly():
    for _ in range(3):  # the traceback came from a race: try it more than once
        proc = _start('skate_ros.nodes.mocap_bridge', '-p', 'start_delay_s:=0.0',
                      '-p', 'loop:=true')
        try:
            head = _wait_line(proc, 'first frame', 30.0)
            time.sleep(0.3)   # streaming: the source thread is publishing
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=15)
        finally:
            proc.kill()
        assert proc.returncode == 0, head + out
        assert 'Traceback' not in head + out and 'RCLError' not in head + out, head + out


def test_ctrl_c_on_every_other_node_exits_cleanly(tmp_path):
    for module, args, ready in (
            ('skate_ros.nodes.estimator', ('-p', 'diagnostics_period_s:=0.2'), 'no markers yet'),
            ('skate_ros.nodes.wobble_monitor', (), 'monitoring'),
            ('skate_ros.nodes.recorder', ('-p', f'output_dir:={tmp_path}'), None)):
        proc = _start(module, *args)
        try:
            if ready:
                _wait_line(proc, ready, 30.0)
            else:  # the recorder says nothing: its bag directory shows it is constructed
                assert wait_for(lambda: any(tmp_path.iterdir()), 30.0)
            time.sleep(0.5)   # spinning
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=15)
        finally:
            proc.kill()
        assert proc.returncode == 0, (module, out)
        assert 'Traceback' not in out, (module, out)
