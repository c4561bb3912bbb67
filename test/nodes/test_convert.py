"""The estimator's messages carry the EKF's numbers where docs/TOPICS.md says."""
from __future__ import annotations

import numpy as np

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.estimator import OnlineEstimator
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
