"""Wheel angles and board state read off the markers agree with the simulated truth."""
from __future__ import annotations

import numpy as np

from skate_ros.core.board.observe import observe
from skate_ros.core.board.rider import RiderParams, simulate_session


def test_noise_free_markers_give_the_true_wheel_angles():
    sim = simulate_session(RiderParams.from_config(marker_noise_m=0.0, force_noise_n=0.0,
                                                   duration_s=4.0))
    obs = observe(sim.session, 0.30)
    tr = sim.truth
    moving = np.isfinite(obs.alpha1) & (tr.u > 0.5)
    moving[-5:] = False  # the last half-window is extrapolated by the filter: less accurate
    assert moving.sum() > 300
    # A 9-frame cubic Savitzky-Golay derivative of a ~3 Hz motion: truncation error of order
    # (w h)^4 ~ (2 pi 3.1 * 0.0375)^4 ~ 3e-3 relative; angles agree to well under 0.5 deg.
    for est, true in ((obs.alpha1, tr.inputs.alpha1), (obs.alpha2, tr.inputs.alpha2)):
        assert np.max(np.abs(est[moving] - true[moving])) < np.radians(0.5)
    assert np.max(np.abs(obs.theta - tr.theta)) < 1e-9
    assert np.max(np.abs(obs.u[moving] - tr.u[moving])) < 0.02


def test_occluded_and_dropped_frames_leave_gaps_not_guesses():
    sim = simulate_session(RiderParams.from_config(duration_s=3.0, occlusions=['front:1:0.5'],
                                                   drop_probability=0.05))
    obs = observe(sim.session, 0.30)
    n = sim.session.frame_numbers[-1] + 1
    assert len(obs.t) == n
    gap = (obs.t >= 1.0) & (obs.t < 1.5)
    assert np.all(np.isnan(obs.alpha1[gap]))
    assert np.isfinite(obs.alpha1[~gap & (sim.truth.u > 0.5)]).mean() > 0.6
