"""The one place where ROS messages meet the core records. Layouts: docs/TOPICS.md.

Nothing here publishes a NaN: a quantity that is unknown is left out of its message (or the
message is not sent) and counted in the node's diagnostics.
"""
from __future__ import annotations

import json
import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from skate_ros.core.errors import DataError
from skate_ros.core.interfaces import SINE_FIT_KEYS, BoardEstimate, MarkerFrame
from ..formats import marker_cloud

WHEEL_JOINTS = ('front_caster', 'rear_caster')
# The message type each key of config/topics.yaml `topics` carries.
TOPIC_TYPES = {
    'markers': 'sensor_msgs/msg/PointCloud2', 'marker_labels': 'std_msgs/msg/String',
    'board_pose': 'geometry_msgs/msg/PoseStamped', 'force': 'geometry_msgs/msg/WrenchStamped',
    'wheel_angles': 'sensor_msgs/msg/JointState', 'odometry': 'nav_msgs/msg/Odometry',
    'wrench_estimate': 'geometry_msgs/msg/WrenchStamped',
    'sine_fit': 'std_msgs/msg/Float64MultiArray', 'wobble_margins': 'std_msgs/msg/Float64MultiArray',
    'rider_warning': 'diagnostic_msgs/msg/DiagnosticArray',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray', 'clock': 'rosgraph_msgs/msg/Clock',
    'board_markers': 'visualization_msgs/msg/MarkerArray'}
# Order of /wobble/margins (documented in docs/TOPICS.md).
MARGIN_KEYS = ('speed_mps', 'model1_margin_per_s', 'model2_margin_per_s',
               'model1_critical_speed_mps', 'model2_critical_speed_mps',
               'model1_speed_margin_mps', 'model2_speed_margin_mps', 'wobble_freq_hz')


_INT32 = (-2 ** 31, 2 ** 31 - 1)
_UINT32 = 0xFFFFFFFF


def to_time(seconds: float) -> Time:
    """Raises DataError for a time a ROS stamp cannot hold (non-finite, beyond int32 s)."""
    if not math.isfinite(seconds) or not _INT32[0] <= seconds < _INT32[1]:
        raise DataError(f'time {seconds} s does not fit a ROS stamp (finite, int32 seconds)')
    sec = math.floor(seconds)
    return Time(sec=int(sec), nanosec=min(999_999_999, int(round((seconds - sec) * 1e9))))


def frame_counter(number: int) -> int:
    """A source's frame number as the cloud's UINT32 ``frame_number``.

    NatNet's counter is an int32: past 2^31 - 1 it wraps to -2^31. Read as unsigned (the same
    32 bits) it runs on continuously through that wrap, so the bridge's gap/restart screen sees
    one step, not a restart. Files may count from any integer; they get the same reading.
    """
    return int(number) & _UINT32


def check_frame(frame: MarkerFrame, n_labels: int) -> None:
    """Raise DataError unless ``frame`` can be published: a finite stamp a ROS stamp holds,
    (n_labels, 3) positions, a real force (NaN: none)."""
    to_time(float(frame.stamp_s))
    shape = np.shape(frame.positions)
    if shape != (n_labels, 3):
        raise DataError(f'positions have shape {shape}, expected ({n_labels}, 3) for the labels')
    if isinstance(frame.force_n, complex):
        raise DataError(f'force {frame.force_n!r} is not a real number')


def to_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def finite(*values: float) -> bool:
    """All ``values`` are finite numbers (NaN, infinity and a complex number are not)."""
    try:  # math.isfinite per value: a tenth of numpy's cost for the handful a message has
        return all(map(math.isfinite, values))
    except TypeError:  # not a real scalar (a complex number, a numeric string...)
        try:
            return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))
        except (TypeError, ValueError):   # a complex number or text: not a finite real
            return False


# --- mocap bridge ------------------------------------------------------------------------------

def marker_cloud_msg(frame: MarkerFrame, stamp_s: float, world_frame: str) -> PointCloud2:
    return fill_marker_cloud(_empty_cloud(world_frame), frame, stamp_s)


def _empty_cloud(world_frame: str) -> PointCloud2:
    """A cloud with the layout of docs/TOPICS.md and no points yet."""
    msg = PointCloud2()
    msg.header.frame_id = world_frame
    msg.fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count)
                  for f in marker_cloud.FIELDS]
    msg.is_bigendian, msg.point_step, msg.height, msg.is_dense = (
        False, marker_cloud.POINT_STEP, 1, True)
    return msg


def fill_marker_cloud(msg: PointCloud2, frame: MarkerFrame, stamp_s: float) -> PointCloud2:
    """Refill a cloud made by :func:`marker_cloud_msg` with ``frame``'s markers."""
    data, width = marker_cloud.pack_markers(frame.positions, frame.frame_number)
    msg.header.stamp = to_time(stamp_s)
    msg.width, msg.row_step = width, marker_cloud.POINT_STEP * width
    msg.data = data
    return msg


class BridgeMessages:
    """The bridge's three messages per frame, built once and refilled (an rclpy message's
    construction costs several times its filling; publish() serialises synchronously, so
    reuse is safe)."""

    def __init__(self, world_frame: str, board_frame: str, roles=('board', 'front', 'rear')):
        self.roles = roles
        self.cloud = _empty_cloud(world_frame)
        self.force = WrenchStamped()
        self.force.header.frame_id = board_frame
        self.pose = PoseStamped()
        self.pose.header.frame_id = world_frame

    def fill(self, frame: MarkerFrame, stamp_s: float, with_pose: bool = True):
        """(force or None, cloud, pose or None) for ``frame`` stamped ``stamp_s``: None where
        the force is missing, a marker the pose needs is occluded, or not ``with_pose``.
        Raises DataError or FormatError (nothing filled is then fit to publish)."""
        cloud = fill_marker_cloud(self.cloud, frame, stamp_s)
        t = cloud.header.stamp
        force = None
        if finite(frame.force_n):
            force = self.force
            force.header.stamp = t
            force.wrench.force.y = float(frame.force_n)
        pose = None
        yaw_pose = _pose_of(frame, self.roles) if with_pose else None
        if yaw_pose is not None:
            (x, y, z), yaw = yaw_pose
            pose = self.pose
            pose.header.stamp = t
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        return force, cloud, pose


def _pose_of(frame: MarkerFrame, roles):
    """((x, y, z) of the centre marker, yaw from the rear to the front toe marker), or None if
    one of them is occluded."""
    centre, front, rear = (frame.marker(r) for r in roles)
    if not finite(*centre, *front, *rear):
        return None
    return tuple(map(float, centre)), math.atan2(front[1] - rear[1], front[0] - rear[0])


def marker_frame_from_cloud(msg: PointCloud2, labels: tuple[str, ...],
                            force_n: float = float('nan')) -> MarkerFrame:
    """Raises FormatError (from the layout check) when the cloud is not ours."""
    positions, frame_number, _ = marker_cloud.unpack_markers(
        msg.data, msg.width, msg.point_step, msg.fields, len(labels), msg.is_bigendian,
        msg.height)
    return MarkerFrame(-1 if frame_number is None else int(frame_number),
                       to_seconds(msg.header.stamp), labels, positions, force_n)


def labels_msg(labels, force_label: str, world_frame: str) -> String:
    return String(data=json.dumps({'labels': list(labels), 'force_label': force_label,
                                   'world_frame': world_frame}))


# --- estimator ---------------------------------------------------------------------------------

def _checked(estimate: BoardEstimate) -> bool:
    return finite(*estimate.state, *estimate.state_cov.ravel(), *estimate.wheel_angles,
                  *estimate.wheel_rates, *estimate.wheel_angle_sigma, estimate.force_n,
                  estimate.force_sigma_n, estimate.torque_nm, estimate.torque_sigma_nm,
                  *estimate.fit, *estimate.fit_sigma)


class EstimateMessages:
    """The estimator's four messages, built once and refilled per frame (rclpy message
    construction costs more than the estimate itself; publish() serialises synchronously, so
    reuse is safe).

    Odometry: pose in ``world_frame``, twist in ``board_frame`` (u, v, omega). The covariance rows
    are REP-147 order (x, y, z, roll, pitch, yaw) / (vx, vy, vz, wx, wy, wz); unobserved axes get
    a large variance (1e6), not zero.
    """

    UNOBSERVED_VARIANCE = 1e6
    OBSERVED = [0, 1, 5]  # x, y, yaw (pose) and vx, vy, wz (twist) rows of the 6x6 blocks

    def __init__(self, world_frame: str, board_frame: str):
        self.joints = JointState()
        self.joints.header.frame_id = board_frame
        self.joints.name = list(WHEEL_JOINTS)
        self.odom = Odometry()
        self.odom.header.frame_id, self.odom.child_frame_id = world_frame, board_frame
        self.wrench = WrenchStamped()
        self.wrench.header.frame_id = board_frame
        self.fit = Float64MultiArray()
        self.denoised_joints = JointState()
        self.denoised_joints.header.frame_id = board_frame
        self.denoised_joints.name = list(WHEEL_JOINTS)
        self.denoised_wrench = WrenchStamped()
        self.denoised_wrench.header.frame_id = board_frame
        n = len(SINE_FIT_KEYS)
        self.fit.layout.dim = [MultiArrayDimension(label=','.join(SINE_FIT_KEYS), size=n,
                                                   stride=2 * n),
                               MultiArrayDimension(label='value,sigma', size=2, stride=2)]
        self._stamped: tuple | None = None   # (estimate, its stamp as a Time)
        self._cov = np.diag([0.0, 0.0] + [self.UNOBSERVED_VARIANCE] * 3 + [0.0]).ravel()
        # the observed 3 x 3 blocks: flat indices in the message's 6 x 6 and in state_cov's
        obs = self.OBSERVED
        self._dst = np.array([6 * a + b for a in obs for b in obs])
        self._src_pose = np.array([6 * i + j for i in range(3) for j in range(3)])
        self._src_twist = self._src_pose + 21      # rows and columns 3-5: 6 * 3 + 3 on

    def fill(self, est: BoardEstimate):
        """(JointState, Odometry, WrenchStamped, Float64MultiArray), or None if anything in
        ``est`` is not finite (nothing is published then)."""
        if not _checked(est):
            return None
        joints, wrench, fit = self.fill_rest(est)
        return joints, self.fill_odometry(est), wrench, fit

    def fill_odometry(self, est) -> Odometry | None:
        """The Odometry alone from ``est`` (a BoardEstimate or a StateEstimate: stamp, state,
        state_cov), or None if any of them is not finite."""
        state, cov = est.state, est.state_cov
        # one sum each: NaN and infinities carry through it (inf - inf is NaN), and a sum
        # that overflows is no covariance to publish either
        if not math.isfinite(float(state.sum()) + float(cov.sum()) + est.stamp_s):
            return None
        o = self.odom
        o.header.stamp = to_time(est.stamp_s)
        x, y, theta, u, v, omega = state.tolist()
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z = math.sin(theta / 2)
        o.pose.pose.orientation.w = math.cos(theta / 2)
        o.twist.twist.linear.x, o.twist.twist.linear.y = u, v
        o.twist.twist.angular.z = omega
        flat = cov.ravel()
        pose, twist = self._cov.copy(), self._cov.copy()   # arrays of their own each
        pose[self._dst] = flat[self._src_pose]
        twist[self._dst] = flat[self._src_twist]
        o.pose.covariance, o.twist.covariance = pose, twist
        return o

    def fill_rest(self, est: BoardEstimate):
        """(JointState, WrenchStamped, Float64MultiArray) from ``est``, or None if anything in
        it is not finite."""
        if not _checked(est):
            return None
        return self.fill_joints(est), self.fill_wrench(est), self.fill_fit(est)

    # One message each, from an estimate :func:`estimate_finite` passed (the estimator node
    # registers them with its bounded outputs, nodes/outputs.py).
    def _stamp(self, est: BoardEstimate) -> Time:
        if self._stamped is None or self._stamped[0] is not est:   # one Time per estimate
            self._stamped = (est, to_time(est.stamp_s))
        return self._stamped[1]

    def fill_joints(self, est: BoardEstimate) -> JointState:
        j = self.joints
        j.header.stamp = self._stamp(est)
        j.position = est.wheel_angles.tolist()
        j.velocity = est.wheel_rates.tolist()
        return j

    def fill_wrench(self, est: BoardEstimate) -> WrenchStamped:
        w = self.wrench
        w.header.stamp = self._stamp(est)
        w.wrench.force.y = float(est.force_n)
        w.wrench.torque.z = float(est.torque_nm)
        return w

    def fill_fit(self, est: BoardEstimate) -> Float64MultiArray:
        f = self.fit
        f.data = np.column_stack((est.fit, est.fit_sigma)).ravel().tolist()
        return f

    def fill_denoised(self, est: BoardEstimate):
        """(JointState of the band-passed alpha_1, alpha_2; WrenchStamped of the band-passed
        F_N, or None without a force channel), or None before the filters have data."""
        joints = self.fill_denoised_angles(est)
        return None if joints is None else (joints, self.fill_denoised_force(est))

    def fill_denoised_angles(self, est: BoardEstimate) -> JointState | None:
        """The band-passed alpha_1, alpha_2; None before the filters have data."""
        a1, a2 = est.denoised[:2].tolist()
        if not (math.isfinite(a1) and math.isfinite(a2)):
            return None
        j = self.denoised_joints
        j.header.stamp = self._stamp(est)
        j.position = [a1, a2]
        return j

    def fill_denoised_force(self, est: BoardEstimate) -> WrenchStamped | None:
        """The band-passed F_N; None without a force channel or before the filters have data."""
        a1, a2, fn = est.denoised.tolist()
        if not (math.isfinite(a1) and math.isfinite(a2) and math.isfinite(fn)):
            return None
        w = self.denoised_wrench
        w.header.stamp = self._stamp(est)
        w.wrench.force.y = fn
        return w


def estimate_finite(est: BoardEstimate) -> bool:
    """Everything the estimator's messages carry of ``est`` is finite (else none is sent)."""
    return _checked(est)


SUMMARY_COLUMNS = ('value', 'sigma', 'spread')
NO_SPREAD = -1.0   # a spread not defined yet (before two whole windows): never NaN


def summary_msg(summary, msg: Float64MultiArray | None = None) -> Float64MultiArray | None:
    """/board/sine_fit_summary from a :class:`~skate_ros.core.estimation.row_summary.RowSummary`:
    SUMMARY_KEYS rows x [value, sigma, spread] (docs/TOPICS.md), or None if a value or sigma
    is not finite."""
    from skate_ros.core.estimation.row_summary import SUMMARY_KEYS
    row, sigma = summary.row, summary.sigma
    values = np.concatenate([summary.relative, row[[0, 4, 5, 6, 7]]])
    sigmas = np.concatenate([summary.relative_sigma, sigma[[0, 4, 5, 6, 7]]])
    if not (np.isfinite(values).all() and np.isfinite(sigmas).all()):
        return None
    spread = summary.variability[[5, 6, 0, 1, 2, 3, 4]]   # VARIABILITY_KEYS -> SUMMARY_KEYS
    spread = np.where(np.isfinite(spread), spread, NO_SPREAD)
    if msg is None:
        msg = Float64MultiArray()
        n = len(SUMMARY_KEYS)
        msg.layout.dim = [MultiArrayDimension(label=','.join(SUMMARY_KEYS), size=n, stride=3 * n),
                          MultiArrayDimension(label=','.join(SUMMARY_COLUMNS), size=3, stride=3)]
    msg.data = np.column_stack((values, sigmas, spread)).ravel().tolist()
    return msg


def speed_from_odometry(msg: Odometry) -> tuple[float, float]:
    """(stamp_s, u) from the estimator's odometry."""
    return to_seconds(msg.header.stamp), float(msg.twist.twist.linear.x)


# --- monitor and diagnostics -------------------------------------------------------------------

def margins_msg(values: dict[str, float], msg: Float64MultiArray | None = None
                ) -> Float64MultiArray:
    """/wobble/margins from ``values`` (refilling ``msg`` if given, one made here before)."""
    if msg is None:
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=','.join(MARGIN_KEYS),
                                              size=len(MARGIN_KEYS), stride=len(MARGIN_KEYS))]
    # NaN means "no such speed" (no crossing in range); sent as -1, documented in TOPICS.md.
    msg.data = [float(values[k]) if finite(values[k]) else -1.0 for k in MARGIN_KEYS]
    return msg


def _text(value) -> str:
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else 'none'
    return 'none' if value is None else str(value)


def key_values(values: dict) -> list[KeyValue]:
    return [KeyValue(key=key, value=_text(value)) for key, value in values.items()]


class StatusMessage:
    """A DiagnosticArray of one status, built once and refilled: the rider warning goes out
    with every frame, and building its key-value list afresh costs more than its margins."""

    def __init__(self, name: str, hardware_id: str):
        self.msg = DiagnosticArray()
        self.status = DiagnosticStatus(name=name, hardware_id=hardware_id)
        self.msg.status = [self.status]
        self._keys: tuple = ()

    def fill(self, stamp_s: float, level: int, message: str, values: dict) -> DiagnosticArray:
        self.msg.header.stamp = to_time(stamp_s)
        status = self.status
        status.level, status.message = bytes([level]), message
        keys = tuple(values)
        if keys != self._keys:   # (the same keys frame after frame: the pairs are kept)
            status.values = [KeyValue(key=key) for key in keys]
            self._keys = keys
        for pair, value in zip(status.values, values.values()):
            pair.value = _text(value)
        return self.msg


def diagnostic_array(stamp_s: float, statuses: list[tuple[int, str, str, str, dict]]
                     ) -> DiagnosticArray:
    """statuses: (level, name, hardware_id, message, values)."""
    msg = DiagnosticArray()
    msg.header.stamp = to_time(stamp_s)
    for level, name, hardware_id, message, values in statuses:
        status = DiagnosticStatus(level=bytes([level]), name=name, hardware_id=hardware_id,
                                  message=message)
        status.values = key_values(values)
        msg.status.append(status)
    return msg
