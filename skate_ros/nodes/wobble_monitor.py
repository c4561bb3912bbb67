"""Wobble-monitor node: Rosatello's pole margins at the estimated speed, and the rider warning.

Subscribes to the estimator's odometry and evaluates the warning on every one; publishes the
rider warning (diagnostic_msgs/DiagnosticArray, contract in docs/WEARABLE.md) with hysteresis
and a rate limit, a level change at once, and /wobble/margins (for people and plots) every frame
up to ``publish_max_rate_hz`` (on the frames' stamps, nodes/outputs.py). The warning's header stamp is the stamp of the mocap frame behind it. When frames
stop for ``warning.stale_after_s``, a timer publishes level 3 (STALE) saying so, and the node's
own /diagnostics says the input is stale, not that it is monitoring.
"""
from __future__ import annotations

import math
import time

from rclpy.node import Node

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from std_msgs.msg import Float32, Float64MultiArray, UInt8

from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.params import from_mapping
from skate_ros.core.stats import RunningStats
from skate_ros.core.wobble.evaluate import MonitorModels
from skate_ros.core.wobble.warning import WarningParams, WarningPolicy
from . import convert
from .node_params import declare_from_config
from .outputs import BoundedOutputs
from .runner import inputs_waiting, matched_publishers

WARNING_NAME = 'skate_ros: rider warning'
STALE = 3   # diagnostic_msgs/DiagnosticStatus.STALE (docs/WEARABLE.md)


def _validate(values: dict) -> None:
    from_mapping(WarningParams, values['warning'], 'wobble_monitor.warning')
    if values['table_step_mps'] * 2 > values['table_max_speed_mps']:
        raise ParameterError('wobble_monitor: table_step_mps must be at most half of '
                             'table_max_speed_mps (the table needs two rows to interpolate)')


class WobbleMonitor(Node):
    def __init__(self, **node_kwargs):
        super().__init__('wobble_monitor', **node_kwargs)
        p = self.p = declare_from_config(self, 'wobble_monitor.yaml', _validate,
                                         runtime_keys=('warning.',))
        models = MonitorModels.from_parameters(p, path='wobble_monitor')  # as warn-eval's
        self.analyzer, self.table = models.analyzer, models.table
        self.policy = WarningPolicy(models.params)
        self.add_post_set_parameters_callback(self._apply_warning_params)  # after validation
        topics = p['topics']
        depth = int(p['queue_depth'])
        # the rest of the frame, at most publish_max_rate_hz: one line each
        self.rest = BoundedOutputs(float(p['publish_max_rate_hz']))
        self.pub_margins = self.rest.add(self.create_publisher(
            Float64MultiArray, topics['wobble_margins'], depth), self._fill_margins)
        self.pub_warning = self.create_publisher(DiagnosticArray, topics['rider_warning'], depth)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics['diagnostics'], 10)
        # the warning's compact form for firmware (docs/WEARABLE.md), sent with each warning
        compact = p['compact_topics']
        self.pub_level = self.create_publisher(UInt8, compact['level'], depth)
        self.pub_ttw = self.create_publisher(Float32, compact['time_to_wobble'], depth)
        self.inputs = (self.create_subscription(Odometry, topics['odometry'], self.on_odometry,
                                                depth),)
        self.warning = convert.StatusMessage(WARNING_NAME, 'wearable')   # refilled per frame
        self.margins = convert.margins_msg(dict.fromkeys(convert.MARGIN_KEYS, float('nan')))
        self.latency = RunningStats()
        self.counts = {'OK': 0, 'WARN': 0, 'ERROR': 0, 'STALE': 0}
        self.frames = 0
        self.rejected = 0             # odometry whose speed the models refuse (DataError)
        self.last_rejection = ''
        # level changes published, and the widest gap of stamps between the odometry that
        # changed the level and the one before it (how late a change can be, in frames)
        self.level_changes = 0
        self.change_gap_max_s = float('nan')   # (none until a change from a frame)
        self._published_level: int | None = None
        self._last_stamp: float | None = None
        self.last_received: float | None = None   # monotonic, for the stale check
        self.create_timer(float(p['diagnostics_period_s']), self.publish_diagnostics)
        self.get_logger().info(
            f"monitoring {topics['odometry']}: Model 1 critical speed "
            f'{self.analyzer.model1_critical_speed_mps:.2f} m/s, Model 2 wobble speed '
            f'{self.analyzer.model2_critical_wobble_speed_mps} m/s (W_s {self.analyzer.params.W_s:g})')
        self.create_timer(float(p['stale_check_period_s']), self.check_stale)

    @staticmethod
    def _monotonic() -> float:
        # the stale check runs on arrival times, not stamps: a replayed bag's stamps are old
        return time.monotonic()

    def _apply_warning_params(self, params) -> None:
        changed = {x.name[len('warning.'):]: x.value for x in params
                   if x.name.startswith('warning.')}
        if changed:  # accepted: declare_from_config's callback validated them
            current = {k: getattr(self.policy.p, k) for k in self.p['warning']}
            self.policy.p = from_mapping(WarningParams, {**current, **changed}, 'warning')

    def on_odometry(self, msg: Odometry) -> None:
        stamp, speed = convert.speed_from_odometry(msg)
        if not convert.finite(stamp, speed):
            return
        try:
            m = self.table.at_speed(speed)
        except DataError as e:          # e.g. an estimate far beyond any board's speed
            self.rejected += 1
            self.last_rejection = str(e)
            return
        self.frames += 1
        self.last_received = self._monotonic()
        a = self.policy.assess(stamp, m, received_s=self.last_received)
        if a.publish:
            if a.level != self._published_level and self._last_stamp is not None \
                    and self._published_level not in (None, STALE):   # (STALE: no frames)
                gap = stamp - self._last_stamp
                if math.isnan(self.change_gap_max_s) or gap > self.change_gap_max_s:
                    self.change_gap_max_s = gap
            self.publish_warning(a, stamp)
        self._last_stamp = stamp
        if self.rest.due(stamp):
            self.rest.publish(m)

    def _fill_margins(self, m) -> Float64MultiArray:
        none = float('nan')  # no such speed: margins_msg sends -1 (docs/TOPICS.md)
        return convert.margins_msg({
            'speed_mps': m.speed_mps, 'model1_margin_per_s': m.model1_margin_per_s,
            'model2_margin_per_s': m.model2_margin_per_s,
            'model1_critical_speed_mps': m.model1_critical_speed_mps,
            'model2_critical_speed_mps': none if m.model2_critical_speed_mps is None
            else m.model2_critical_speed_mps,
            'model1_speed_margin_mps': m.model1_speed_margin_mps,
            'model2_speed_margin_mps': none if m.model2_speed_margin_mps is None
            else m.model2_speed_margin_mps,
            'wobble_freq_hz': none if m.wobble_freq_hz is None else m.wobble_freq_hz},
            self.margins)

    def check_stale(self) -> None:
        a = self.policy.check_stale(self._monotonic())
        if a is not None:
            self.publish_warning(a, a.stamp_s)

    def publish_warning(self, a, stamp: float) -> None:
        """``stamp``: the frame behind the warning (for STALE, the last frame received)."""
        self.counts[a.level_name] += 1
        if self._published_level is not None and a.level != self._published_level:
            self.level_changes += 1
        self._published_level = a.level
        if a.level_name != getattr(self, '_last_warning', 'OK'):  # every level change
            self._last_warning = a.level_name
            at = '' if a.speed_mps is None else f' at {a.speed_mps:.2f} m/s'  # STALE: no speed
            self.get_logger().info(f'rider warning {a.level_name}{at}: {a.message}')
        now = self.get_clock().now().nanoseconds * 1e-9
        # latency_ms: mocap mid-exposure to this message; for STALE it is the last frame's age
        values = {**a.values(), 'latency_ms': (now - stamp) * 1e3}
        self.pub_warning.publish(self.warning.fill(stamp, a.level, a.message, values))
        self.pub_level.publish(UInt8(data=a.level))
        ttw = a.time_to_wobble_s   # -1: not approaching the wobble speed (never NaN)
        self.pub_ttw.publish(Float32(data=-1.0 if ttw is None or not math.isfinite(ttw)
                                     else float(ttw)))
        if a.level_name != 'STALE':
            self.latency.add(self.get_clock().now().nanoseconds * 1e-9 - stamp)

    def publish_diagnostics(self) -> None:
        values = {'frames': self.frames, 'rejected_speeds': self.rejected,
                  'last_rejection': self.last_rejection,
                  **{f'warnings_{k}': v for k, v in self.counts.items()},
                  'level_changes': self.level_changes,
                  'level_change_odometry_gap_max_s': self.change_gap_max_s,
                  'inputs_waiting': inputs_waiting(self, self.inputs),
                  'matched_publishers': matched_publishers(self.inputs),
                  **self.latency.summary('frame_to_warning_ms', 1e3),
                  'model1_critical_speed_mps': self.analyzer.model1_critical_speed_mps,
                  'model2_critical_wobble_speed_mps':
                      self.analyzer.model2_critical_wobble_speed_mps,
                  'model2_self_stable_speed_mps': self.analyzer.model2_self_stable_speed_mps,
                  'somatosensory_weight': self.analyzer.params.W_s}   # the viewer's pole map
        if not self.frames:
            level, message = 1, 'no odometry yet'
        else:
            silent = self._monotonic() - self.last_received
            values['last_odometry_age_s'] = silent
            if silent > self.policy.p.stale_after_s:   # the truth: not monitoring anything
                level, message = 3, f'stale: no odometry for {silent:.1f} s'
            else:
                level, message = 0, 'monitoring'
        self.pub_diag.publish(convert.diagnostic_array(
            self.get_clock().now().nanoseconds * 1e-9,
            [(level, 'skate_ros: wobble_monitor', 'wobble_monitor', message, values)]))


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [WobbleMonitor])


if __name__ == '__main__':
    main()
