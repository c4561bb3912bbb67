"""Property: whatever a frame holds (NaN, infinities, 1e300, stamps jumping either way), the
estimator neither raises nor hangs, and everything it returns is finite."""
from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.interfaces import MarkerFrame

SIM = simulate_session(RiderParams.from_config(duration_s=1.5))
FRAMES = list(SIM.session.frames())
ESTIMATOR = OnlineEstimator.from_config()

bad_value = st.sampled_from([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e30, 5e3, 0.0])
corruption = st.tuples(
    st.integers(0, len(FRAMES) - 1),                 # which frame
    st.sampled_from(['marker', 'all_markers', 'force', 'stamp']),
    bad_value, st.integers(0, 2))


def _finite(est) -> bool:
    parts = [est.state, est.state_cov, est.wheel_angles, est.wheel_rates, est.fit,
             est.fit_sigma, [est.force_n, est.force_sigma_n, est.torque_nm,
                             est.torque_sigma_nm, est.stamp_s]]
    return all(np.all(np.isfinite(np.asarray(p, dtype=float))) for p in parts)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(corruption, min_size=1, max_size=12))
def test_corrupt_frames_never_raise_and_never_give_non_finite_estimates(corruptions):
    ESTIMATOR.reset()
    by_frame = {}
    for k, kind, value, row in corruptions:
        by_frame.setdefault(k, []).append((kind, value, row))
    for i, f in enumerate(FRAMES[:120]):
        pos, force, stamp = f.positions.copy(), f.force_n, f.stamp_s
        for kind, value, row in by_frame.get(i, []):
            if kind == 'marker':
                pos[row] = value
            elif kind == 'all_markers':
                pos[:] = value
            elif kind == 'force':
                force = value
            else:                     # a stamp jump of +-value seconds (or NaN)
                stamp = stamp + (value if row else -value)
        out = ESTIMATOR.update(MarkerFrame(f.frame_number, stamp, f.labels, pos, force))
        assert out is None or _finite(out)
