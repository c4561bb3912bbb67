"""Estimator node: the online estimator (core/estimation/estimator.py) between the bridge and
the monitor.

Subscribes to the markers, their labels and F_N (paired by stamp, core/estimation/pairing.py).
Every frame is estimated: the EKF fuses it and the fits and band-passes are fed. Frames that
queued while a callback ran are taken and estimated first, then the newest estimate is
published once (a burst costs one publication, not a backlog): the board state (Odometry with
covariance; the wobble monitor's input, so nothing else sits on the warning's path), every
frame up to ``odometry_max_rate_hz``; then the rest of the frame (wheel angles, F_N and yaw
moment, the sinusoid fit, the band-passed inputs), at most ``publish_max_rate_hz`` (outputs.py:
each such publisher registered once with ``self.rest.add``); then the frames' stages of the
window fits. Diagnostics on a timer. Never publishes a NaN: an estimate that is not finite is
dropped and counted. While the estimator has no fix nothing is published and the diagnostics
say so.
"""
from __future__ import annotations

import json
import os
import time
import traceback

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from skate_ros.core.board.drawing import BoardShape, board_picture
from skate_ros.core.errors import SkateError
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.estimation.pairing import ForcePairing
from skate_ros.core.estimation.row_summary import RowTracker
from skate_ros.core.stats import RunningStats
from . import convert
from .board_markers import BoardMarkers
from .node_params import declare_from_config
from .outputs import BoundedOutputs, RateBound
from .runner import inputs_waiting, matched_publishers


class Estimator(Node):
    def __init__(self, **node_kwargs):
        super().__init__('estimator', **node_kwargs)
        p = self.p = declare_from_config(self, 'estimator_node.yaml')
        self.estimator = OnlineEstimator.from_config(p['estimator_config'])
        self.messages = convert.EstimateMessages(p['world_frame'], p['board_frame'])
        self.labels = tuple(p['marker_labels'])
        topics = p['topics']
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        depth = self.depth = int(p['queue_depth'])
        self.drain = bool(p['drain_queue'])
        m = self.messages
        self.pub_odom = self.create_publisher(Odometry, topics['odometry'], depth)
        self.odometry_bound = RateBound(float(p['odometry_max_rate_hz']))
        # The rest of the frame, in this order, at most publish_max_rate_hz: one line each.
        self.rest = BoundedOutputs(float(p['publish_max_rate_hz']))
        self.pub_joints = self.rest.add(
            self.create_publisher(JointState, topics['wheel_angles'], depth), m.fill_joints)
        self.pub_wrench = self.rest.add(
            self.create_publisher(WrenchStamped, topics['wrench_estimate'], depth), m.fill_wrench)
        self.pub_fit = self.rest.add(
            self.create_publisher(Float64MultiArray, topics['sine_fit'], depth), m.fill_fit)
        self.pub_denoised_angles = self.rest.add(self.create_publisher(
            JointState, p['denoised_topics']['wheel_angles'], depth), m.fill_denoised_angles)
        self.pub_denoised_force = self.rest.add(self.create_publisher(
            WrenchStamped, p['denoised_topics']['force'], depth), m.fill_denoised_force)
        # the row with a sigma for a non-metronome rider, relative phases, spread (TOPICS.md)
        self.row_tracker = RowTracker.from_config(p['estimator_config'])
        self._summary_msg = None
        self.pub_summary = self.rest.add(self.create_publisher(
            Float64MultiArray, p['summary_topic'], depth), self._fill_summary)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics['diagnostics'], 10)
        self.create_subscription(String, topics['marker_labels'], self.on_labels, latched)
        self.inputs = (  # the markers and F_N; the labels are latched, heard whenever
            self.create_subscription(WrenchStamped, topics['force'], self.on_force, depth),
            self.create_subscription(PointCloud2, topics['markers'], self.on_markers, depth))
        self.create_timer(float(p['diagnostics_period_s']), self.publish_diagnostics)
        self.pairing = ForcePairing(float(p['force_absent_after_s']), int(p['force_buffer_frames']))
        self.cost = RunningStats()          # update_state() + odometry: the warning's path
        self.fit_cost = RunningStats()      # advance_fits(): the fits' stage, after publishing
        # frames: received; fused: estimated (the EKF ran and the fits were fed); odometry and
        # estimates: published; drained: frames taken from the queue behind a callback's
        self.counts = {'frames': 0, 'fused': 0, 'odometry': 0, 'estimates': 0, 'drained': 0,
                       'bad_messages': 0, 'nonfinite_dropped': 0, 'internal_errors': 0}
        self.last_status = 'waiting'
        self.last_error = ''
        self.last_markers: float | None = None   # monotonic arrival of the last cloud
        self.last_odometry: float | None = None  # monotonic time of the last odometry sent
        self._errors_reported = 0
        self._last_level = None
        self.create_timer(float(p['console_period_s']), self.log_progress)
        # the board for 3D panels (board_markers.py), every period_s of stamps, coloured by the
        # rider warning's last level (at most warning.max_rate_hz messages: a small callback)
        drawn = p['board_markers']
        self.board_shape = BoardShape.from_config(drawn['wheel_length_m'],
                                                  drawn['velocity_arrow_s'])
        self.board_markers = BoardMarkers(p['world_frame'])
        self.markers_period_s = float(drawn['period_s'])
        self.markers_stamp: float | None = None
        self.warning_level: int | None = None
        self.pub_markers = self.rest.add(self.create_publisher(
            MarkerArray, topics['board_markers'], depth), self._fill_board_markers)
        self.create_subscription(DiagnosticArray, topics['rider_warning'], self.on_warning, depth)

    def on_warning(self, msg: DiagnosticArray) -> None:
        if msg.status:
            self.warning_level = msg.status[0].level[0]

    def _fill_board_markers(self, est):
        """The board's MarkerArray, once per ``period_s`` of stamps (else None)."""
        if self.markers_stamp is not None and \
                0.0 <= est.stamp_s - self.markers_stamp < self.markers_period_s:
            return None
        self.markers_stamp = est.stamp_s
        x, y, yaw, u, v, _ = est.state.tolist()
        a1, a2 = est.wheel_angles.tolist()
        picture = board_picture(self.board_shape, x, y, yaw, u, v, a1, a2)
        return self.board_markers.fill(est.stamp_s, picture, self.warning_level)

    def on_labels(self, msg: String) -> None:
        try:
            labels = tuple(json.loads(msg.data)['labels'])
        except (ValueError, KeyError, TypeError):
            self.counts['bad_messages'] += 1
            return
        if labels != self.labels:
            self.get_logger().info(f'marker labels from the bridge: {list(labels)}')
            self.labels = labels

    def on_force(self, msg: WrenchStamped) -> None:
        self._estimate(self._force_frames(msg))

    def on_markers(self, msg: PointCloud2) -> None:
        ready = self._marker_frames(msg)
        self._estimate(ready + self._paired() if self.drain else ready)

    def _force_frames(self, msg: WrenchStamped) -> list:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        return self.pairing.add_force(stamp_ns, msg.wrench.force.y, time.monotonic())

    def _marker_frames(self, msg: PointCloud2) -> list:
        self.last_markers = time.monotonic()
        try:
            frame = convert.marker_frame_from_cloud(msg, self.labels)
        except SkateError as exc:
            self.counts['bad_messages'] += 1
            self.last_error = str(exc)
            self.get_logger().warning(
                f'a marker cloud not in the bridge layout was dropped ({exc}); is another node '
                f"publishing on {self.p['topics']['markers']}?", throttle_duration_sec=10.0)
            return []
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        frame.stamp_s = stamp_ns * 1e-9
        return self.pairing.add_frame(frame, stamp_ns, self.last_markers)

    def _queued_frame(self) -> tuple[bool, list]:
        """(whether a cloud was waiting, the frames now ready): the next marker cloud waiting
        in its queue, taken without waiting for the executor, and the F_N samples waiting
        until its frame is paired (F_N is sent first: it is the next one waiting, if not
        taken already). (False, []) if no cloud waits: one look, the usual case."""
        markers = self.inputs[1]
        msg = markers.handle.take_message(markers.msg_type, markers.raw)
        if msg is None:
            return False, []
        self.counts['drained'] += 1
        return True, self._marker_frames(msg[0]) + self._paired()

    def _paired(self) -> list:
        """A frame waiting for its F_N, with the F_N samples waiting in their queue until it
        comes (the next one, if not taken already); [] if none waits."""
        force = self.inputs[0]
        ready = []
        while self.pairing.pending is not None and (
                msg := force.handle.take_message(force.msg_type, force.raw)) is not None:
            ready += self._force_frames(msg[0])
        return ready

    def _estimate(self, ready: list) -> None:
        """Estimate the ``ready`` frames and every frame queued behind them (at most
        ``queue_depth``), each published within the bounds as it is estimated (a source at or
        below them has every message, queued or not), the newest state's odometry in any
        case; then run the last frame's stage of the fits (each earlier frame's ran before the
        next frame was fused). Above the bounds a burst costs their share of publications."""
        if not self.drain:            # every frame published in turn (replay into a bag)
            for frame in ready:
                state = self._fuse(frame)
                if state is not None:
                    self._publish(state, bool(self._fed))
                self._advance_fits()
            return
        if not ready:
            return
        state = None               # the newest state
        sent = False               # whether its odometry went out
        owed = False               # a fits' stage not run yet
        n = 0
        taken = True
        while taken:
            for frame in ready:
                if owed:
                    self._advance_fits()
                got = self._fuse(frame)
                owed, n = True, n + 1
                if got is not None:
                    # the frame fed last can be assembled whole (a frame dropped by the
                    # screening after it leaves it so)
                    state, sent = got, self._publish(got, self.estimator.assemblable)
            # what is left beyond queue_depth stays queued for the executor to deliver
            taken, ready = self._queued_frame() if n < self.depth else (False, [])
        if state is not None and not sent:   # the monitor's input: the newest, always
            self._publish(state, False, force_odometry=True)
        if owed:
            self._advance_fits()

    def _fuse(self, frame):
        """One frame: the EKF, then the fits fed. The state, or None."""
        self.counts['frames'] += 1
        start = time.perf_counter()
        state = self._guarded(lambda: self.estimator.update_state(frame))
        self.cost.add(time.perf_counter() - start)
        self._fed = False
        if state is not None:
            self.counts['fused'] += 1
            self._fed = self._guarded(self._feed)
        self.last_status = self.estimator.status   # e.g. no_fix: nothing is published
        return state

    def _feed(self) -> bool:
        self.estimator.feed()
        return True

    def _advance_fits(self) -> None:
        start = time.perf_counter()
        self._guarded(self.estimator.advance_fits)
        self.fit_cost.add(time.perf_counter() - start)

    def _publish(self, state, assemble: bool, force_odometry: bool = False) -> bool:
        """The odometry of ``state`` (within its bound, or ``force_odometry``), then
        (``assemble``: ``state`` is the frame fed last) the rest of its estimate, within its
        bound. Whether the odometry went out."""
        sent = False
        if self.odometry_bound.due(state.stamp_s) or force_odometry:
            odom = self.messages.fill_odometry(state)
            if odom is None:
                self.counts['nonfinite_dropped'] += 1
                return True     # nothing finite to send: not owed either
            self.pub_odom.publish(odom)
            self.counts['odometry'] += 1
            self.last_odometry = time.monotonic()
            sent = True
        if not assemble or not self.rest.due(state.stamp_s):
            return sent
        est = self._guarded(self.estimator.assemble)
        if est is None:
            return sent
        if not convert.estimate_finite(est):
            self.counts['nonfinite_dropped'] += 1
            return sent
        self.rest.publish(est)
        self.counts['estimates'] += 1
        self.last_estimate = est
        return sent

    def _guarded(self, step):
        """``step()``, or None after a bad message or any failure inside the estimator
        (counted, reported with file:line, and the filter started over: one frame must not
        take the node down)."""
        try:
            return step()
        except SkateError as exc:
            self.counts['bad_messages'] += 1
            self.last_error = str(exc)
        except Exception as exc:   # a defect: reported in /diagnostics, the node goes on
            self.counts['internal_errors'] += 1
            where = traceback.extract_tb(exc.__traceback__)[-1]   # for a bug report
            self.last_error = (f'estimator reset after {type(exc).__name__}: {exc} '
                               f'({os.path.basename(where.filename)}:{where.lineno})')
            self.get_logger().error(self.last_error, throttle_duration_sec=5.0)
            self.estimator.reset()
        return None

    def note_internal_error(self, text: str) -> None:
        """A callback of this node failed (runner.report_callback_error): ERROR next report."""
        self.counts['internal_errors'] = self.counts.get('internal_errors', 0) + 1
        self.last_error = text

    def _fill_summary(self, est):
        """/board/sine_fit_summary, each time the tracker samples the row (else None)."""
        if not self.row_tracker.push(est, self.estimator.last_t):
            return None
        msg = convert.summary_msg(self.row_tracker.summary(), self._summary_msg)
        if msg is not None:
            self._summary_msg = msg
        return msg

    def publish_diagnostics(self) -> None:
        # the latest estimate's diagnostics, the estimator's live counts over them (an
        # estimate's copy goes stale while no estimates come), then the node's own
        values = {}
        est = getattr(self, 'last_estimate', None)
        if est is not None:  # the core's view at the last estimate: its counts are prefixed,
            for k, v in est.diagnostics.items():  # the node's own (current) counts win
                if isinstance(v, (int, float, str, bool)):
                    values[f'core_{k}' if k in self.counts else k] = v
            values['force_measured'] = est.force_measured
        core = getattr(self.estimator, 'counts', {})   # the core's counters now, not then
        values.update({f'core_{k}' if k in self.counts else k: v for k, v in core.items()})
        now = time.monotonic()
        age = now - self.last_markers if self.last_markers is not None else None
        values.update({**self.counts, 'force_missing': self.pairing.force_missing,
                       'status': self.last_status,
                       'inputs_waiting': inputs_waiting(self, self.inputs),
                  'matched_publishers': matched_publishers(self.inputs),
                       **({'input_age_s': age} if age is not None else {}),
                       **self.cost.summary('update_cost_ms', 1e3),
                       **self.fit_cost.summary('fit_stage_cost_ms', 1e3)})
        if self.last_error:
            values['last_error'] = self.last_error
        errors = self.counts.get('internal_errors', 0)
        if errors > self._errors_reported:
            level, message = 2, f'internal error: {self.last_error}'
        elif self.last_markers is None:
            level, message = 1, 'no markers yet'
        elif age > float(self.p['stale_after_s']):
            level, message = 1, f'input stopped: no markers for {age:.1f} s'
        elif self.last_status == 'no_fix':
            level, message = 1, 'no fix'
        else:
            level, message = (0 if self.last_status == 'ok' else 1), self.last_status
            idle = now - (self.last_odometry or 0.0)
            if level == 0 and idle > float(self.p['stale_after_s']):   # markers, no estimate
                level = 1
                message = (f'no odometry for {idle:.1f} s' if self.last_odometry else
                           'no odometry yet') + (f': {self.last_error}' if self.last_error else '')
        self._errors_reported = errors
        if (level, message.split(':')[0]) != self._last_level:
            self._last_level = (level, message.split(':')[0])
            text = f'{("OK", "WARN", "ERROR")[level]}: {message}'
            if level == 0:
                self.get_logger().info(text)
            elif level == 1:
                self.get_logger().warning(text)
            else:
                self.get_logger().error(text)
        self.pub_diag.publish(convert.diagnostic_array(
            self.get_clock().now().nanoseconds * 1e-9,
            [(level, 'skate_ros: estimator', 'estimator', message, values)]))

    def log_progress(self) -> None:
        """Frames and estimates every ``console_period_s``."""
        c = self.counts
        self.get_logger().info(
            f"{c['frames']} frames, {c['estimates']} estimates ({self.last_status}); "
            f"{c['bad_messages']} bad messages, {c.get('internal_errors', 0)} internal errors")


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [Estimator])


if __name__ == '__main__':
    main()
