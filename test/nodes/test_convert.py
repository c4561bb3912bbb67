"""The estimator's messages carry the EKF's numbers where docs/TOPICS.md says."""
from __future__ import annotations

import json

import numpy as np
import pytest

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.errors import DataError, FormatError
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.interfaces import BoardEstimate, MarkerFrame
from skate_ros.nodes import convert
from skate_ros.nodes.convert import EstimateMessages


def test_odometry_covariances_are_the_ekfs_pose_and_velocity_blocks():
    sim = simulate_session(RiderParams.from_config(duration_s=1.0))
    est = OnlineEstimator.from_config()
    last = None
    for f in sim.session.frames():
        last = est.update(f) or last
    cov = last.state_cov
    # the two blocks differ (m^2 against (m/s)^2): a test of which one is sent can fail
    assert not np.allclose(cov[:3, :3], cov[3:, 3:], rtol=0.1, atol=0.0)
    odom = EstimateMessages('world', 'board').fill(last)[1]
    pose = np.asarray(odom.pose.covariance).reshape(6, 6)
    twist = np.asarray(odom.twist.covariance).reshape(6, 6)
    rows = np.ix_(EstimateMessages.OBSERVED, EstimateMessages.OBSERVED)
    # copied through float64 fields: the same doubles, compared to 1 ulp
    np.testing.assert_allclose(pose[rows], cov[:3, :3], rtol=2.3e-16, atol=0.0)   # x, y, yaw
    np.testing.assert_allclose(twist[rows], cov[3:, 3:], rtol=2.3e-16, atol=0.0)  # u, v, omega
    for block in (pose, twist):   # z, roll, pitch (vz, wx, wy) unobserved: a large variance
        np.testing.assert_allclose(np.diag(block)[2:5], EstimateMessages.UNOBSERVED_VARIANCE,
                                   rtol=0.0)
    np.testing.assert_allclose(odom.twist.twist.linear.x, last.state[3], rtol=2.3e-16)


# ---------------------------------------------------------------- the rest of the conversions
# (numbers exact in binary where compared exactly: they are copied, not computed)

def _estimate(**over) -> BoardEstimate:
    base = dict(stamp_s=12.5, frame_number=7, state=np.array([1.0, 2.0, 0.5, 3.0, 0.25, 0.125]),
                state_cov=np.diag([1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4]),
                wheel_angles=np.array([0.25, -0.5]), wheel_rates=np.array([1.5, -2.5]),
                wheel_angle_sigma=np.array([0.01, 0.02]), force_n=40.0, force_sigma_n=2.0,
                force_measured=True, torque_nm=-3.0, torque_sigma_nm=0.5,
                fit=np.arange(8.0), fit_sigma=np.arange(8.0) / 16, fit_valid=True, status='ok',
                denoised=np.array([0.125, -0.25, 30.0]))
    return BoardEstimate(**{**base, **over})


def test_stamps_in_and_out():
    t = convert.to_time(12.25)
    assert (t.sec, t.nanosec) == (12, 250_000_000)
    assert convert.to_seconds(t) == 12.25
    assert convert.to_time(3.9999999999).nanosec == 999_999_999   # rounding stays in range
    for bad in (float('nan'), float('inf'), 2.0 ** 31, -2.0 ** 31 - 1):
        with pytest.raises(DataError, match='does not fit a ROS stamp'):
            convert.to_time(bad)
    assert convert.to_time(-2.0 ** 31).sec == -2 ** 31


def test_frame_counter_check_frame_and_finite():
    assert convert.frame_counter(-1) == 2 ** 32 - 1 and convert.frame_counter(5) == 5
    labels = ('board', 'front', 'rear')
    ok = MarkerFrame(1, 0.5, labels, np.zeros((3, 3)), 1.0)
    convert.check_frame(ok, 3)
    with pytest.raises(DataError, match=r'shape \(2, 3\), expected \(3, 3\)'):
        convert.check_frame(MarkerFrame(1, 0.5, labels, np.zeros((2, 3))), 3)
    with pytest.raises(DataError, match='is not a real number'):
        convert.check_frame(MarkerFrame(1, 0.5, labels, np.zeros((3, 3)), 1 + 2j), 3)
    with pytest.raises(DataError, match='does not fit a ROS stamp'):
        convert.check_frame(MarkerFrame(1, float('nan'), labels, np.zeros((3, 3))), 3)
    assert convert.finite(1.0, 2.0) and not convert.finite(1.0, float('nan'))
    assert not convert.finite(1j) and not convert.finite(float('inf'))


def test_bridge_messages_and_the_cloud_back():
    labels = ('board', 'front', 'rear')
    pos = np.array([[1.0, 2.0, 0.5], [1.5, 2.0, 0.5], [0.5, 2.0, 0.5]])
    msgs = convert.BridgeMessages('world', 'board_link')
    force, cloud, pose = msgs.fill(MarkerFrame(9, 4.5, labels, pos, 25.0), 4.5)
    assert force.header.frame_id == 'board_link' and force.wrench.force.y == 25.0
    assert convert.to_seconds(force.header.stamp) == 4.5
    assert cloud.header.frame_id == 'world' and cloud.width == 3 and cloud.row_step == 96
    assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (1.0, 2.0, 0.5)
    assert pose.header.frame_id == 'world' and convert.to_seconds(pose.header.stamp) == 4.5
    assert (pose.pose.orientation.z, pose.pose.orientation.w) == (0.0, 1.0)   # yaw 0: +x
    back = convert.marker_frame_from_cloud(cloud, labels, 25.0)
    assert back.frame_number == 9 and back.stamp_s == 4.5 and back.force_n == 25.0
    np.testing.assert_array_equal(back.positions, pos)
    hidden = pos.copy()
    hidden[1] = np.nan
    force, cloud, pose = msgs.fill(MarkerFrame(10, 4.75, labels, hidden), 4.75)
    assert force is None and pose is None and cloud.width == 2   # NaN force, front occluded
    assert convert.marker_frame_from_cloud(convert.marker_cloud_msg(
        MarkerFrame(3, 1.0, labels, np.full((3, 3), np.nan)), 1.0, 'world'),
        labels).frame_number == -1                               # an empty cloud has none
    info = json.loads(convert.labels_msg(labels, 'FN', 'world').data)
    assert info == {'labels': list(labels), 'force_label': 'FN', 'world_frame': 'world'}


def test_estimate_messages():
    m = EstimateMessages('world', 'board_link')
    est = _estimate()
    joints, odom, wrench, fit = m.fill(est)
    assert joints.name == list(convert.WHEEL_JOINTS) and joints.header.frame_id == 'board_link'
    assert list(joints.position) == [0.25, -0.5] and list(joints.velocity) == [1.5, -2.5]
    assert (wrench.wrench.force.y, wrench.wrench.torque.z) == (40.0, -3.0)
    assert convert.to_seconds(joints.header.stamp) == 12.5 == convert.to_seconds(odom.header.stamp)
    assert odom.header.frame_id == 'world' and odom.child_frame_id == 'board_link'
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (1.0, 2.0)
    np.testing.assert_allclose([odom.pose.pose.orientation.z, odom.pose.pose.orientation.w],
                               [np.sin(0.25), np.cos(0.25)], rtol=1e-15)
    assert (odom.twist.twist.linear.x, odom.twist.twist.linear.y,
            odom.twist.twist.angular.z) == (3.0, 0.25, 0.125)
    assert convert.speed_from_odometry(odom) == (12.5, 3.0)
    assert list(fit.data) == [v for k in range(8) for v in (float(k), k / 16)]
    assert [d.label for d in fit.layout.dim] == [','.join(convert.SINE_FIT_KEYS), 'value,sigma']
    assert [(d.size, d.stride) for d in fit.layout.dim] == [(8, 16), (2, 2)]
    for bad in (dict(force_n=float('nan')), dict(fit=np.full(8, np.inf))):
        assert m.fill(_estimate(**bad)) is None and m.fill_rest(_estimate(**bad)) is None
    assert m.fill_odometry(_estimate(stamp_s=float('nan'))) is None
    assert m.fill_odometry(_estimate(state=np.full(6, np.nan))) is None
    assert m.fill_odometry(_estimate(state_cov=np.full((6, 6), np.inf))) is None
    dj, dw = m.fill_denoised(est)
    assert list(dj.position) == [0.125, -0.25] and dw.wrench.force.y == 30.0
    assert dj.name == list(convert.WHEEL_JOINTS) and dw.header.frame_id == 'board_link'
    assert convert.to_seconds(dw.header.stamp) == 12.5
    assert m.fill_denoised(_estimate(denoised=np.array([0.1, 0.2, np.nan])))[1] is None
    assert m.fill_denoised(_estimate(denoised=np.array([np.nan, 0.2, 1.0]))) is None
    assert m.fill_denoised(_estimate(denoised=np.array([0.1, np.nan, 1.0]))) is None


def test_margins_and_diagnostics():
    values = {k: float(i) for i, k in enumerate(convert.MARGIN_KEYS)}
    values['wobble_freq_hz'] = float('nan')
    msg = convert.margins_msg(values)
    assert list(msg.data) == [float(i) for i in range(len(convert.MARGIN_KEYS) - 1)] + [-1.0]
    assert msg.layout.dim[0].label == ','.join(convert.MARGIN_KEYS)
    assert (msg.layout.dim[0].size, msg.layout.dim[0].stride) == (8, 8)
    assert convert.margins_msg(values, msg) is msg
    pairs = convert.key_values({'a': 1.25, 'b': float('nan'), 'c': None, 'd': 'x', 'e': 3})
    assert [(p.key, p.value) for p in pairs] == [('a', '1.25'), ('b', 'none'), ('c', 'none'),
                                                 ('d', 'x'), ('e', '3')]
    s = convert.StatusMessage('wobble', 'board')
    out = s.fill(2.5, 1, 'near', {'u': 1.5, 'v': None})
    st = out.status[0]
    assert (st.name, st.hardware_id, st.level, st.message) == ('wobble', 'board', b'\x01', 'near')
    assert [(p.key, p.value) for p in st.values] == [('u', '1.5'), ('v', 'none')]
    assert convert.to_seconds(out.header.stamp) == 2.5
    st = s.fill(2.75, 0, 'ok', {'u': 2.5, 'v': 1.0}).status[0]
    assert [(p.key, p.value) for p in st.values] == [('u', '2.5'), ('v', '1')]
    st = s.fill(3.0, 0, 'ok', {'w': 0.5}).status[0]
    assert [(p.key, p.value) for p in st.values] == [('w', '0.5')]
    arr = convert.diagnostic_array(1.5, [(2, 'n', 'h', 'm', {'k': 0.5})])
    st = arr.status[0]
    assert (st.level, st.name, st.hardware_id, st.message) == (b'\x02', 'n', 'h', 'm')
    assert [(p.key, p.value) for p in st.values] == [('k', '0.5')]
    assert convert.to_seconds(arr.header.stamp) == 1.5


def test_the_pose_yaw_and_which_markers_it_needs():
    labels = ('board', 'front', 'rear')
    pos = np.array([[1.0, 2.0, 0.5], [1.0, 2.5, 0.5], [1.0, 1.5, 0.5]])   # heading +y
    msgs = convert.BridgeMessages('world', 'board_link')
    pose = msgs.fill(MarkerFrame(1, 1.0, labels, pos), 1.0)[2]
    np.testing.assert_allclose([pose.pose.orientation.z, pose.pose.orientation.w],
                               [np.sin(np.pi / 4), np.cos(np.pi / 4)], rtol=1e-15)
    pos[:, 0] = [3.0, 3.5, 2.5]                                           # heading 45 deg
    pos[:, 1] = [2.0, 2.5, 1.5]
    pose = msgs.fill(MarkerFrame(2, 1.0, labels, pos), 1.0)[2]
    np.testing.assert_allclose([pose.pose.orientation.z, pose.pose.orientation.w],
                               [np.sin(np.pi / 8), np.cos(np.pi / 8)], rtol=1e-15)
    for hidden in range(3):                    # any of the three occluded: no pose
        seen = pos.copy()
        seen[hidden] = np.nan
        assert msgs.fill(MarkerFrame(3, 1.0, labels, seen), 1.0)[2] is None


def test_the_cloud_header_and_a_cloud_not_ours():
    labels = ('board', 'front', 'rear')
    cloud = convert.marker_cloud_msg(MarkerFrame(4, 2.0, labels, np.zeros((3, 3))), 2.0, 'world')
    assert cloud.header.frame_id == 'world' and cloud.is_dense and not cloud.is_bigendian
    assert (cloud.height, cloud.point_step) == (1, 32)
    assert [f.name for f in cloud.fields] == ['x', 'y', 'z', 'marker_id', 'flags', 'frame_number']
    assert convert.marker_frame_from_cloud(cloud, labels).labels == labels
    cloud.is_bigendian = True
    with pytest.raises(FormatError, match='big-endian'):
        convert.marker_frame_from_cloud(cloud, labels)
    cloud.is_bigendian, cloud.height = False, 2
    with pytest.raises(FormatError, match='height must be 1'):
        convert.marker_frame_from_cloud(cloud, labels)


@pytest.mark.parametrize('field', ['state', 'state_cov', 'wheel_angles', 'wheel_rates',
                                   'wheel_angle_sigma', 'force_n', 'force_sigma_n', 'torque_nm',
                                   'torque_sigma_nm', 'fit', 'fit_sigma'])
def test_any_non_finite_part_of_an_estimate_sends_nothing(field):
    value = getattr(_estimate(), field)
    bad = np.full_like(value, np.nan) if isinstance(value, np.ndarray) else float('nan')
    assert EstimateMessages('world', 'board_link').fill(_estimate(**{field: bad})) is None


def test_a_status_keeps_its_key_value_pairs_while_the_keys_stay():
    s = convert.StatusMessage('wobble', 'board')
    first = list(s.fill(1.0, 0, 'ok', {'u': 1.0, 'v': 2.0}).status[0].values)
    again = list(s.fill(1.25, 0, 'ok', {'u': 1.5, 'v': 2.5}).status[0].values)
    assert all(a is b for a, b in zip(first, again))           # refilled, not rebuilt
    assert [p.value for p in again] == ['1.5', '2.5']


def test_stamp_limits_frames_and_the_finite_fallback():
    assert convert.to_time(0.75).nanosec == 750_000_000
    convert.to_time(2.0 ** 31 - 1.5)
    with pytest.raises(DataError, match='does not fit a ROS stamp'):
        convert.to_time(2.0 ** 31 - 1)        # the int32 bound itself is refused
    m = EstimateMessages('world', 'board_link')
    assert m.wrench.header.frame_id == 'board_link'
    assert m.denoised_joints.header.frame_id == 'board_link'
    # what math.isfinite cannot take goes through numpy: a numeric string, as its comment says
    assert convert.finite('2.5') and not convert.finite('nan') and not convert.finite(None)
