"""Mocap bridge node: publishes labelled markers, board pose and F_N from a mocap source.

Topics (docs/TOPICS.md): markers (PointCloud2, visible markers only) and force every frame,
marker_labels (latched JSON), board_pose (for people: at most ``publish_max_rate_hz``, on the
frames' stamps, nodes/outputs.py), and /diagnostics with rate, drops, latency and occlusions. Stamps are
camera mid-exposure on the source clock, mapped onto the ROS clock (core.clock), never receive
time.

Nothing a source sends stops the stream: a frame that cannot be published (a non-finite stamp,
a frame number outside the stream's counter, a shape that does not fit the labels) is dropped,
counted and named in /diagnostics (WARN, with the reason and file:line); an unexpected error in
the source thread is reported (ERROR, file:line) and the thread carries on. /diagnostics says
what the node actually publishes: WARN once no frame has gone out for ``stale_after_s``, and
WARN, published at once, when frames go out without some or all of the labels for
``missing_after_s`` of capture time (naming them, the marker sets and labels the source sees,
and what to set); OK again, at once, when they are back.
"""
from __future__ import annotations

import re
import threading
import time

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from geometry_msgs.msg import PoseStamped, WrenchStamped
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from skate_ros.core.errors import SkateError
from skate_ros.core.estimation.clock import ClockMapper, ClockParams
from skate_ros.core.estimation.frame_gate import DROP, RESTART, FrameGate
from skate_ros.core.stats import RunningStats
from . import convert
from .label_watch import LabelWatch
from .node_params import declare_from_config
from .outputs import RateBound
from .runner import where
from .sources import make_source, source_parameter_defaults

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
# Errors that mean "this frame's data cannot be published", not a bug of the node.
FRAME_ERRORS = (SkateError, ValueError, ArithmeticError, TypeError, IndexError, AssertionError)


class MocapBridge(Node):
    def __init__(self, **node_kwargs):
        super().__init__('mocap_bridge', **node_kwargs)
        p = self.p = declare_from_config(self, 'mocap_bridge.yaml',
                                         runtime_keys=('natnet.marker_set',),
                                         extra_defaults=source_parameter_defaults())
        self.labels = tuple(p['marker_labels'])
        topics = p['topics']
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.pub_markers = self.create_publisher(PointCloud2, topics['markers'], 100)
        self.pub_labels = self.create_publisher(String, topics['marker_labels'], latched)
        self.pub_pose = self.create_publisher(PoseStamped, topics['board_pose'], 100)
        self.pose_bound = RateBound(float(p['publish_max_rate_hz']))
        self.pub_force = self.create_publisher(WrenchStamped, topics['force'], 100)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics['diagnostics'], 10)
        self.publish_labels()
        # the first three labels are the pose's roles: centre, front toe, rear toe
        self.messages = convert.BridgeMessages(p['world_frame'], p['board_frame'],
                                               self.labels[:3])
        self.clock_map = ClockMapper(ClockParams.from_mapping(p['clock'], 'mocap_bridge.clock'))
        self.gate = FrameGate(int(p['restart_after_frames']))
        self.watch = LabelWatch(self.labels, float(p['missing_after_s']))
        self.latency = RunningStats()
        self.published = 0
        self.bad_frames = 0            # frames dropped because their data cannot be published
        self.internal_errors = 0       # unexpected exceptions caught in the source thread
        self.last_error = ''           # the last of either, with file:line
        self.last_publish = None       # monotonic time of the last frame published
        self.started = time.monotonic()
        self._rate_mark = (self.started, 0)
        self._period_mark = {'bad': 0, 'internal': 0, 'dropped': 0, 'malformed': 0}
        self._console_mark = (self.started, 0, 0, 0)
        self._last_level: tuple[int, str] | None = None
        self._labels_version = 0
        self._diag_lock = threading.Lock()
        self.source = make_source(p, self.labels)
        self.done = threading.Event()   # the source ended (end of file) and it was reported
        self._stop = threading.Event()
        self.context.on_shutdown(self._stop.set)   # Ctrl-C: the thread stops publishing first
        self.add_post_set_parameters_callback(self._apply_live)
        self.create_timer(float(p['diagnostics_period_s']), self.publish_diagnostics)
        self.create_timer(float(p['console_period_s']), self.log_progress)
        self.get_logger().info(f'source: {self.source.describe()}')
        self._thread = threading.Thread(target=self._run, name='mocap_source', daemon=True)
        self._thread.start()

    @property
    def finished(self) -> bool:
        return bool(getattr(self.source, 'finished', False))

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def publish_labels(self) -> None:
        self.pub_labels.publish(convert.labels_msg(self.labels, self.p['force_label'],
                                                   self.p['world_frame']))

    def _apply_live(self, params) -> None:
        for param in params:
            if param.name == 'natnet.marker_set' and hasattr(self.source, 'set_marker_set'):
                self.source.set_marker_set(param.value)

    def _wait_for_subscribers(self) -> None:
        """Hold the source until the markers have ``wait_for_subscribers`` matched readers (or
        the wait times out), so a recording or a test holds the session from its first frame."""
        wanted = int(self.p['wait_for_subscribers'])
        deadline = time.monotonic() + float(self.p['wait_for_subscribers_timeout_s'])
        while (wanted and self.pub_markers.get_subscription_count() < wanted
               and time.monotonic() < deadline and not self._stop.is_set()):
            time.sleep(0.02)

    # -- the source thread ----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._wait_for_subscribers()
            self.source.open()
            self._stream()
        except Exception as exc:  # noqa: BLE001 - reported, never a silent dead thread
            if not self._stopping():
                self._internal_error(exc, 'source thread stopped')
                self.publish_diagnostics()
        finally:
            if not self._stopping() and self.finished:
                self._end_of_file()

    def _stopping(self) -> bool:
        return self._stop.is_set() or not self.context.ok()

    def _stream(self) -> None:
        timeout = float(self.p['poll_timeout_s'])
        while not self._stopping():
            try:
                frames = self.source.poll(timeout)
            except Exception as exc:  # noqa: BLE001 - a source must never take the node down
                if self._stopping():
                    return
                self._internal_error(exc, 'mocap source failed')
                self._stop.wait(timeout)
                continue
            self._drain_notes()
            for frame in frames:
                try:
                    self.process_frame(frame, self._now_s())
                    if self.watch.changed:   # labels lost or back: said at once, not next tick
                        self._publish_diagnostics(advance=False)
                except FRAME_ERRORS as exc:
                    if self._stopping():
                        return
                    self.bad_frames += 1
                    self.last_error = (f'frame {getattr(frame, "frame_number", "?")} dropped: '
                                       f'{type(exc).__name__}: {exc} ({where(exc)})')
                except Exception as exc:  # noqa: BLE001 - e.g. RCLError at shutdown
                    if self._stopping():
                        return
                    self._internal_error(exc, f'frame {getattr(frame, "frame_number", "?")}')
            if self.finished:
                return

    def _drain_notes(self) -> None:
        notes = getattr(self.source, 'notes', None)
        while notes:
            self.get_logger().info(notes.pop(0))
        version = getattr(self.source, 'labels_version', 0)
        if version != self._labels_version:
            self._labels_version = version
            if version > 1:  # (re)learnt after the first time: tell late and old subscribers
                self.publish_labels()

    def _internal_error(self, exc: BaseException, what: str) -> None:
        self.internal_errors += 1
        self.last_error = f'{what}: {type(exc).__name__}: {exc} ({where(exc)})'
        self.get_logger().error(f'{self.last_error}; the bridge carries on. If it repeats, '
                                'report it with this line', throttle_duration_sec=5.0)

    def note_internal_error(self, text: str) -> None:
        """A callback of this node failed (runner.report_callback_error): ERROR next report."""
        self.internal_errors += 1
        self.last_error = text

    def _end_of_file(self) -> None:
        for pub in (self.pub_markers, self.pub_force, self.pub_pose):
            pub.wait_for_all_acked(Duration(seconds=float(self.p['stale_after_s'])))
        self.publish_diagnostics()
        self.get_logger().info(
            f'end of {self.source.describe()}: {self.published} frames published, '
            f'{self.bad_frames} dropped as bad; exiting (set loop:=true to play it again)')
        self.done.set()

    def process_frame(self, frame, receive_s: float) -> None:
        """Screen, map and publish one frame. Raises (FRAME_ERRORS) for data that cannot be
        published; nothing is published for that frame then."""
        # NatNet's frame counter is an int32 that wraps to negative; read as unsigned (the
        # cloud's UINT32 field) it runs on continuously through the wrap.
        frame.frame_number = convert.frame_counter(frame.frame_number)
        convert.check_frame(frame, len(self.labels))
        verdict = self.gate.screen(frame)
        if verdict == DROP:
            return
        stamp = self.clock_map.map(frame.stamp_s, receive_s, frame.transmit_s)
        # Everything is filled before anything is published: a frame goes out whole or not.
        force, markers, pose = self.messages.fill(frame, stamp, self.pose_bound.due(stamp))
        if verdict == RESTART:
            self.get_logger().warning(f'stream restarted at frame {frame.frame_number} '
                                      '(time went backwards)')
        if self.published == 0:
            visible = int(np.isfinite(frame.positions).all(axis=1).sum())
            self.get_logger().info(f'first frame: number {frame.frame_number}, {visible} of '
                                   f'{len(self.labels)} markers visible')
        self.latency.add(receive_s - stamp)  # mid-exposure to here, on the ROS clock
        # Force first: the estimator pairs it with the markers of the same stamp.
        if force is not None:
            self.pub_force.publish(force)
        self.pub_markers.publish(markers)
        if pose is not None:
            self.pub_pose.publish(pose)
        self.published += 1
        self.last_publish = time.monotonic()
        self.watch.add(frame.stamp_s, frame.positions)

    # -- what the node tells ------------------------------------------------------------------
    def status(self, advance: bool = True) -> tuple[int, str, dict]:
        """(level, message, values). ``advance``: a report of the period (the timer), whose
        rate and new counts start the next period; False for one between (a change of the
        labels), which leaves the period's marks where they are."""
        now = time.monotonic()
        t0, n0 = self._rate_mark
        rate = (self.published - n0) / max(now - t0, 1e-9)
        if advance:
            self._rate_mark = (now, self.published)
        source = self.source.stats()
        values = {'source': self.p['source'], 'rate_hz': rate, 'published': self.published,
                  'bad_frames': self.bad_frames, 'internal_errors': self.internal_errors,
                  'age_s': (now - self.last_publish) if self.last_publish else float('nan'),
                  **self.gate.stats.as_dict(), **self.latency.summary('latency_ms', 1e3),
                  'clock_offset_s': self.clock_map.offset_s, 'clock_resets': self.clock_map.resets}
        if self.last_error:
            values['last_error'] = self.last_error
        values.update({f'source_{k}': v for k, v in source.items()})
        counts = {'bad': self.bad_frames, 'internal': self.internal_errors,
                  'dropped': self.gate.stats.dropped_frames,
                  'malformed': int(source.get('malformed', 0))}
        new = {k: counts[k] - self._period_mark[k] for k in counts}
        if advance:
            self._period_mark = counts
        values['labels_missing'] = ','.join(self.watch.missing)
        values['labels_seen'] = ','.join(self.watch.visible)
        values['labels_missing_for_s'] = self.watch.missing_for_s()
        stale = float(self.p['stale_after_s'])
        source_error = source.get('last_error', '')
        if new['internal']:
            level, message = ERROR, f'internal error: {self.last_error}'
        elif self.finished and self.published:
            level, message = OK, f'end of file: {self.published} frames published'
        elif self.published == 0:
            level = WARN
            message = 'no frames yet' + (f': {source_error}' if source_error else '')
        elif now - self.last_publish > stale:
            level = WARN
            message = (f'stream stopped: no frame for {now - self.last_publish:.1f} s'
                       + (f': {source_error}' if source_error else ''))
        elif self.watch.missing:
            level, message = WARN, self._missing_message()
        elif new['bad']:
            level, message = WARN, f'{new["bad"]} bad frame(s) dropped: {self.last_error}'
        elif new['dropped'] or new['malformed']:
            level = WARN
            message = f'{new["dropped"]} frame(s) missing, {new["malformed"]} malformed packet(s)'
        elif rate > 0:
            level, message = OK, f'streaming at {rate:.1f} Hz'
        else:  # a pause shorter than stale_after_s: not (yet) a stopped stream
            level, message = OK, f'streaming, last frame {now - self.last_publish:.2f} s ago'
        return level, message, values

    def _missing_message(self) -> str:
        """What the frames lack, for how long, and why (the source's reason, if it has one)."""
        missing, seen = list(self.watch.missing), list(self.watch.visible)
        what = (f'no marker of {missing} in the frames' if not seen else
                f'label(s) {missing} missing from the frames (seen: {seen})')
        reason = getattr(self.source, 'content_problem', lambda: '')()
        return (f'{what} for {self.watch.missing_for_s():.1f} s: ' + (
            reason or 'occluded, or not labelled in the mocap software? (marker_labels names '
            'the labels the bridge expects)'))

    def publish_diagnostics(self) -> None:
        """The period's report (the timer; the source thread at the end of a file)."""
        self._publish_diagnostics(advance=True)

    def _publish_diagnostics(self, advance: bool) -> None:
        # (no argument on the timer's callback: rclpy would pass it a TimerInfo)
        with self._diag_lock:   # the timer, and the source thread
            self.watch.reported()
            level, message, values = self.status(advance)
            self.pub_diag.publish(convert.diagnostic_array(
                self._now_s(), [(level, 'skate_ros: mocap_bridge', self.p['source'], message,
                                 values)]))
            self._log_change(level, message)

    def _log_change(self, level: int, message: str) -> None:
        """Every change of the diagnostics level goes to the console, at its severity."""
        # what changed, not the numbers: 'streaming at 120 Hz' -> 'streaming'
        kind = re.sub(r'[\d.]+', '#', message.split(':')[0]).split(' at ')[0].split(',')[0]
        if self._last_level == (level, kind):
            return
        self._last_level = (level, kind)
        text = f'{LEVEL_NAMES[level]}: {message}'
        # (one call site per severity: rclpy's logger refuses to change it at one site)
        if level == OK:
            self.get_logger().info(text)
        elif level == WARN:
            self.get_logger().warning(text)
        else:
            self.get_logger().error(text)

    def log_progress(self) -> None:
        """Rate, drops and errors every ``console_period_s``; a missing server every time."""
        now = time.monotonic()
        t0, n0, d0, b0 = self._console_mark
        dropped, bad = self.gate.stats.dropped_frames, self.bad_frames
        self._console_mark = (now, self.published, dropped, bad)
        if self.published == 0:
            err = self.source.stats().get('last_error', '')
            if self.p['source'] == 'natnet':
                host, port = self.p['natnet']['server_host'], self.p['natnet']['command_port']
                self.get_logger().warning(
                    f'no frames from the NatNet server at {host}:{port} after '
                    f'{now - self.started:.0f} s ({err or "no answer"}). Is Motive running and '
                    'streaming (Streaming pane: Broadcast Frame Data on), and natnet.server_host '
                    'its address?')
            return
        rate = (self.published - n0) / max(now - t0, 1e-9)
        self.get_logger().info(
            f'{rate:.1f} Hz over the last {now - t0:.0f} s; {self.published} frames published, '
            f'{dropped - d0} missing and {bad - b0} bad in that time')

    def destroy_node(self):
        if hasattr(self, '_thread'):  # construction may have failed half-way
            self._stop.set()
            self._thread.join(timeout=2.0)
            self.source.close()
        return super().destroy_node()


def main(args=None):
    from .runner import run_nodes
    # The node ends (exit 0) once a non-looping file has been served and reported.
    run_nodes(args, [MocapBridge], until=lambda nodes: nodes[0].done.is_set())


if __name__ == '__main__':
    main()
