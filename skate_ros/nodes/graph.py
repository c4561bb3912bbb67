"""The whole graph in one process (demo, replay, tests), and what it measured.

The nodes are the same classes the console scripts run; here one executor spins them, and a
:class:`Observer` node listens the way a user's tools would, to summarise the run.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from skate_ros.core.interfaces import SINE_FIT_KEYS
from ..formats import marker_cloud
from . import convert
from ..process import frozen_heap
from .runner import SpinningGraph, executor_defaults


def overrides(values: dict[str, Any]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


class Observer(Node):
    """Listens to the graph's outputs and keeps what a summary needs (receive times on the
    ROS clock, so latency = receive - header stamp = mocap mid-exposure to arrival)."""

    ALL = ('markers', 'odometry', 'wheel_angles', 'wrench_estimate', 'sine_fit', 'rider_warning',
           'diagnostics')

    def __init__(self, topics: dict[str, str], only: tuple[str, ...] = ALL, **kw):
        super().__init__('skate_observer', **kw)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.lock = threading.Lock()
        self.first_frame: tuple[int, float] | None = None   # (frame number, stamp)
        self.frames = 0
        self.odometry: list[tuple[float, float, float]] = []  # (stamp, u, omega)
        self.wheels: list[tuple[float, float, float]] = []    # (stamp, alpha1, alpha2)
        self.wrench: list[tuple[float, float, float]] = []    # (stamp, F_N, T)
        self.fit: list[tuple[float, list[float]]] = []
        self.fit_summary: list[float] | None = None   # the last /board/sine_fit_summary
        self.warnings: list[dict] = []
        self.diagnostics: dict[str, dict[str, str]] = {}
        subscriptions = {
            'markers': (PointCloud2, self._markers), 'odometry': (Odometry, self._odom),
            'wheel_angles': (JointState, self._wheels),
            'wrench_estimate': (WrenchStamped, self._wrench),
            'sine_fit': (Float64MultiArray, self._fit),
            'rider_warning': (DiagnosticArray, self._warning),
            'diagnostics': (DiagnosticArray, self._diag)}
        self.subscribed = {}
        for key in only:  # a benchmark listens to the warning alone, not to load the machine
            msg_type, callback = subscriptions[key]
            self.subscribed[key] = self.create_subscription(msg_type, topics[key], callback, qos)
        if 'sine_fit' in only:   # the estimator's row summary beside it (estimator_node.yaml)
            from skate_ros.core.params import load_ros_parameters
            self.create_subscription(
                Float64MultiArray, load_ros_parameters('estimator_node.yaml')['summary_topic'],
                self._fit_summary, qos)

    def matched(self, keys: tuple[str, ...]) -> bool:
        """Each of this observer's subscriptions among ``keys`` is matched to a publisher."""
        return all(self.subscribed[k].get_publisher_count() > 0
                   for k in keys if k in self.subscribed)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _markers(self, msg: PointCloud2) -> None:
        with self.lock:
            self.frames += 1
            if self.first_frame is None and msg.width:
                _, number, _ = marker_cloud.unpack_markers(msg.data, msg.width, msg.point_step,
                                                           msg.fields, 2 ** 16)
                self.first_frame = (number, convert.to_seconds(msg.header.stamp))

    def _odom(self, msg: Odometry) -> None:
        with self.lock:
            self.odometry.append((convert.to_seconds(msg.header.stamp), msg.twist.twist.linear.x,
                                  msg.twist.twist.angular.z))

    def _wheels(self, msg: JointState) -> None:
        with self.lock:
            self.wheels.append((convert.to_seconds(msg.header.stamp), *msg.position[:2]))

    def _wrench(self, msg: WrenchStamped) -> None:
        with self.lock:
            self.wrench.append((convert.to_seconds(msg.header.stamp), msg.wrench.force.y,
                                msg.wrench.torque.z))

    def _fit(self, msg: Float64MultiArray) -> None:
        with self.lock:
            self.fit.append((self._now(), list(msg.data)))

    def _fit_summary(self, msg: Float64MultiArray) -> None:
        with self.lock:
            self.fit_summary = list(msg.data)

    def _warning(self, msg: DiagnosticArray) -> None:
        now = self._now()
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            with self.lock:
                self.warnings.append({**values,
                                      'stamp': convert.to_seconds(msg.header.stamp),
                                      'latency_s': now - convert.to_seconds(msg.header.stamp),
                                      'level': int.from_bytes(status.level, 'little'),
                                      'message': status.message})

    def _diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            for status in msg.status:
                self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}


# The /diagnostics status of each node that reports ``inputs_waiting`` (runner.inputs_waiting)
STATUS_NAMES = {'estimator': 'skate_ros: estimator', 'wobble_monitor': 'skate_ros: wobble_monitor',
                'recorder': 'recorder'}


def _matched(report: str) -> list[tuple[str, int]]:
    """(topic, publishers matched) from a ``matched_publishers`` value (runner.matched_publishers)."""
    pairs = [item.rpartition('=') for item in report.split(',') if item]
    return [(topic, int(n)) for topic, _, n in pairs]


def wait_for_discovery(observer: Node, topics: dict[str, str], timeout_s: float,
                       readers: int = 3, connected: tuple[str, ...] = ()) -> bool:
    """Wait until the chain's publishers exist and the markers and odometry have ``readers``
    subscribers each (the demo: the next node, the recorder, this observer), this observer's
    own subscriptions are matched, and each node named in ``connected`` (keys of STATUS_NAMES;
    the observer must hear /diagnostics) says in its diagnostics that every input is matched
    on its side too, to as many publishers as this observer sees on it: the graph view runs
    ahead of the endpoint matching, and a frame sent to a reader that has not matched its
    writer yet comes late, or, to a recorder, not at all. Returns False on timeout (the run
    goes on)."""
    chain = ('markers', 'odometry', 'rider_warning')
    deadline = time.monotonic() + timeout_s

    def inputs_connected() -> bool:
        with observer.lock:
            reports = [observer.diagnostics.get(STATUS_NAMES[n]) for n in connected]
        return all(r is not None and r.get('inputs_waiting') == ''
                   and all(matched >= observer.count_publishers(topic)   # by this view too
                           for topic, matched in _matched(r.get('matched_publishers', '')))
                   for r in reports)

    while time.monotonic() < deadline:
        if (all(observer.count_publishers(topics[k]) > 0 for k in chain)
                and observer.count_subscribers(topics['markers']) >= readers
                and observer.count_subscribers(topics['odometry']) >= readers
                and (not isinstance(observer, Observer) or observer.matched(chain))
                and inputs_connected()):
            time.sleep(0.5)   # settle
            return True
        time.sleep(0.05)
    return False


@dataclass
class RunResult:
    """What a run of the graph produced, for the summary and the tests."""

    observer: Observer
    bag_path: str | None
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)


def run_graph(context, node_specs: list[tuple[type, dict[str, Any]]], topics: dict[str, str],
              done: Callable[[list], bool], timeout_s: float, settle_s: float = 0.5,
              progress: Callable[[float], None] | None = None,
              started: Callable[[Observer], None] | None = None,
              observe: tuple[str, ...] = Observer.ALL) -> RunResult:
    """Spin the given nodes (class, parameter overrides) until ``done(nodes)`` or the timeout.

    The recorder, if present, must come first so that it is subscribed before frames flow.
    ``started(observer)`` runs once the nodes exist (e.g. to start a server after discovery);
    ``timeout_s`` counts from its return, so a slow discovery does not eat the run's time.
    """
    start = time.monotonic()
    with SpinningGraph(context) as graph:
        observer = graph.add(Observer(topics, observe, context=context))
        nodes = [graph.add(cls(context=context, parameter_overrides=overrides(params)))
                 for cls, params in node_specs]
        # this process also serves or observes the frames: its start-up heap is frozen too
        with frozen_heap(executor_defaults()['gc_freeze']):
            if started is not None:
                started(observer)
            running = time.monotonic()
            next_report = start + 1.0
            while time.monotonic() - running < timeout_s and not done(nodes):
                time.sleep(0.05)
                if progress and time.monotonic() >= next_report:
                    progress(time.monotonic() - start)
                    next_report += 1.0
            time.sleep(settle_s)  # let the last messages land
        bag = next((str(n.bag_path) for n in nodes if hasattr(n, 'bag_path')), None)
        for n in nodes:
            if hasattr(n, 'close'):
                n.close()
        return RunResult(observer, bag, time.monotonic() - start)


def percentiles_ms(values) -> dict[str, float]:
    v = np.asarray([x for x in values if math.isfinite(x)]) * 1e3
    if v.size == 0:
        return {}
    return {'p50_ms': float(np.percentile(v, 50)), 'p99_ms': float(np.percentile(v, 99)),
            'max_ms': float(v.max()), 'n': int(v.size)}


def fit_row_degrees(data: list[float]) -> tuple[dict[str, float], dict[str, float]]:
    """/board/sine_fit data (8 x [value, sigma], SI) -> the Table 1 row in degrees + sigmas."""
    values, sigmas = data[0::2], data[1::2]
    row, sig = {}, {}
    for key, v, s in zip(SINE_FIT_KEYS, values, sigmas):
        name = key.replace('_rad', '_deg')
        scale = 180.0 / math.pi if key.endswith('_rad') else 1.0
        row[name], sig[name] = v * scale, s * scale
    return row, sig


def compare_with_truth(obs: Observer, truth: dict) -> dict[str, Any]:
    """Estimates against the simulated truth, aligned by the first frame's stamp."""
    traj = truth['trajectory']
    if obs.first_frame is None:
        return {}
    number, stamp0 = obs.first_frame
    t_truth = np.asarray(traj['t_s'])
    t0 = stamp0 - t_truth[min(number, len(t_truth) - 1)]
    out: dict[str, Any] = {}
    with obs.lock:
        odom, wrench = np.array(obs.odometry), np.array(obs.wrench)
        fit = obs.fit[-1][1] if obs.fit else None
        summary = obs.fit_summary
    settled = 2.0  # s: compare after the estimator's fit window has filled
    if odom.size:
        t = odom[:, 0] - t0
        keep = (t >= settled) & (t <= t_truth[-1])
        out['final_speed_mps'] = float(odom[-1, 1])
        if keep.any():
            u_true = np.interp(t[keep], t_truth, traj['u_mps'])
            out['speed_rms_error_mps'] = float(np.sqrt(np.mean((odom[keep, 1] - u_true) ** 2)))
    t = wrench[:, 0] - t0 if wrench.size else np.empty(0)
    keep = (t >= settled) & (t <= t_truth[-1])
    if keep.any():
        torque_true = np.interp(t[keep], t_truth, traj['T_Nm'])
        out['torque_rms_error_nm'] = float(np.sqrt(np.mean((wrench[keep, 2] - torque_true) ** 2)))
        out['torque_rms_true_nm'] = float(np.sqrt(np.mean(torque_true ** 2)))
    if fit is not None:
        row, sig = fit_row_degrees(fit)
        out['fit'] = {k: {'estimate': row[k], 'sigma': sig[k], 'truth': truth['table1_row'][k]}
                      for k in row}
    if summary is not None:
        out.update(summary_degrees(summary, truth['table1_row']))
    return out


def summary_degrees(data: list[float], table_row: dict) -> dict[str, Any]:
    """/board/sine_fit_summary data (7 x [value, sigma, spread], docs/TOPICS.md) -> the
    relative phases (deg, with the trial's nominal ones) and the variability (None: undefined
    yet)."""
    from skate_ros.core.estimation.row_summary import SUMMARY_KEYS
    rows = np.asarray(data, dtype=float).reshape(len(SUMMARY_KEYS), 3)
    nominal = {'phi2_minus_phi1': table_row['phi2_deg'] - table_row['phi1_deg'],
               'phiF_minus_phi1': table_row['phiF_deg'] - table_row['phi1_deg']}
    rel, spread = {}, {}
    for key, (value, sigma, sd) in zip(SUMMARY_KEYS, rows):
        scale = 180.0 / math.pi if key.endswith('_rad') else 1.0
        name = key.replace('_rad', '_deg')
        spread[name] = None if sd < 0 else float(sd * scale)
        if key.startswith('phi'):
            rel[name] = {'estimate': float(value * scale), 'sigma': float(sigma * scale),
                         'truth': nominal[key[:-4]]}
    return {'relative_phases': rel, 'variability': spread}
