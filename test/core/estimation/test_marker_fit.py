"""The output-error fit of the row to the raw markers (core/estimation/marker_fit.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from skate_ros.core.board.caster import BoardParams, CasterBoard, SineInputs
from skate_ros.core.board.chirp import ChirpInputs
from skate_ros.core.estimation.marker_fit import MarkerFit, MarkerFitParams
from skate_ros.core.estimation.marker_model import (WindowModel, cumulative_simpson_uniform,
                                                    predict, predict_with_jacobian)
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.sinefit import fisher_crb, row_error

BOARD = BoardParams.from_config()
NOISE_M, NOISE_F = 0.0005, 1.0           # config/rider.yaml's noise, as the estimator's


@pytest.mark.parametrize('n', [3, 4, 5, 240, 241])
def test_cumulative_simpson_is_scipys(n):
    z = np.random.default_rng(n).normal(size=(3, n))
    ref = cumulative_simpson(z, dx=0.01, axis=-1, initial=0.0)
    # the same formula summed in another order: round-off only
    assert np.allclose(cumulative_simpson_uniform(z, 0.01), ref, rtol=0, atol=1e-14)


def test_forward_mode_jacobian_is_the_complex_step_derivative():
    grid = 3.0 + np.arange(241) / 120.0
    p = np.array([2.9, 0.3, 0.2, 0.1, 0.26, 0.5, 100.0, -10.0, 0.4, -0.2, 0.3, 1.0])
    ref = predict(BOARD, p[:, None] + 1j * 1e-30 * np.eye(12), grid, 4.0)
    values, deriv = predict_with_jacobian(BOARD, p, grid, 4.0)
    for k in range(5):
        # complex step is exact to round-off, so the two agree to ~1e-15 relative
        assert np.allclose(values[k], ref[k][0].real, rtol=1e-12, atol=1e-12)
        scale = np.abs(ref[k].imag).max() / 1e-30
        assert np.abs(deriv[k] - ref[k].imag / 1e-30).max() <= 1e-12 * scale


def test_closed_form_trajectory_matches_the_rk4_model():
    """The sqrt(m) u form is the power balance itself: same trajectory as CasterBoard's RK4."""
    inputs = SineInputs.from_trial(5)
    traj = CasterBoard(BOARD).simulate(inputs, 2.0, 1.0 / 1200.0, (0.1, -0.2, 0.3, 0.5))
    grid = np.arange(481) / 240.0
    row = [getattr(inputs, k) for k in ('f_hz', 'phi1_rad', 'phi2_rad', 'phiF_rad', 'A1_rad',
                                        'A2_rad', 'FA_N', 'TA_Nm')]
    p = np.array([*row, 0.1, -0.2, 0.3, 0.5])
    x, y, heading, u, _ = (z[0] for z in predict(BOARD, p[:, None], grid, 0.0))
    idx = np.arange(0, len(traj.t), 5)          # the same instants
    # RK4 at 1/1200 s and Simpson at 1/240 s are both 4th order: far below the 0.5 mm noise
    assert np.abs(x - traj.x[idx]).max() < 1e-6 and np.abs(y - traj.y[idx]).max() < 1e-6
    assert np.abs(heading - traj.theta[idx]).max() < 1e-6
    assert np.abs(u - traj.u[idx]).max() < 1e-6


def _fit_session(sim, params=None, force=True, inputs=None):
    """Feed the session's markers (and the true state, as the EKF's) to a MarkerFit; fit the
    last window from a guess off the truth (``inputs``: the row, if not the session's)."""
    p = params or MarkerFitParams.from_config()
    fit = MarkerFit(p, BOARD, 2.0, NOISE_M, NOISE_F, 0.5, 8.0)
    s, tr = sim.session, sim.truth
    t = s.t - s.t[0]
    labels = list(s.labels)
    rows = [labels.index(r) for r in ('board', 'front', 'rear')]
    for k in range(len(t)):
        markers = s.markers[k][rows, :2]
        state = np.interp(s.t[k], tr.t, tr.x), np.interp(s.t[k], tr.t, tr.y), \
            np.interp(s.t[k], tr.t, tr.theta), np.interp(s.t[k], tr.t, tr.u)
        fit.push(float(t[k]), markers, float(s.force_n[k]) if force else math.nan, state,
                 (0.0, 0.0))
    truth = np.array([getattr(inputs or sim.inputs, k) for k in ('f_hz', 'phi1_rad', 'phi2_rad',
                                                        'phiF_rad', 'A1_rad', 'A2_rad',
                                                        'FA_N', 'TA_Nm')])
    # a cold guess 0.02 Hz, 5 deg, 10 % off (the EKF's row after a second is better)
    guess = truth * np.array([1, 1, 1, 1, 1.1, 0.9, 1.1, 0.9]) + \
        np.array([0.02, 0.09, -0.09, 0.09, 0, 0, 0, 0])
    return fit, fit.fit(guess), truth


def _session_crb(sim) -> np.ndarray:
    """The window's Cramer-Rao bound, independently: RK4 (CasterBoard) and central
    differences of the three markers and F_N over the last 2 s, the state at the window's
    start as nuisance."""
    s = sim.session
    n = int(round(2.0 * sim.params.rate_hz))
    t0 = float(s.t[-1] - s.t[0]) - n / sim.params.rate_hz
    tr = sim.truth
    k0 = int(np.searchsorted(tr.t, s.t[0] + t0 - 1e-9))
    p0 = np.r_[[getattr(sim.inputs, k) for k in ('f_hz', 'phi1_rad', 'phi2_rad', 'phiF_rad',
                                                  'A1_rad', 'A2_rad', 'FA_N', 'TA_Nm')],
               tr.x[k0], tr.y[k0], tr.theta[k0], tr.u[k0]]
    model = CasterBoard(BOARD)
    dt = 1.0 / sim.params.rate_hz
    d = BOARD.half_wheelbase_m

    def measure(p):
        row = SineInputs(*p[:8])
        shifted = SineInputs(row.f_hz, *(ph + 2 * math.pi * row.f_hz * t0 for ph in p[1:4]),
                             *p[4:8])
        traj = model.simulate(shifted, n * dt, dt, p[8:])
        c, si = np.cos(traj.theta), np.sin(traj.theta)
        return np.concatenate([traj.x, traj.y, traj.x + d * c, traj.y + d * si,
                               traj.x - d * c, traj.y - d * si, traj.inputs.force])

    steps = np.array([1e-6, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-4, 1e-5, 1e-6, 1e-6, 1e-6, 1e-6])
    J = np.stack([(measure(p0 + h * e) - measure(p0 - h * e)) / (2 * h)
                  for h, e in zip(steps, np.eye(12))], axis=1)
    m = n + 1
    sig = np.r_[np.full(6 * m, NOISE_M), np.full(m, NOISE_F)]
    return np.sqrt(np.diag(fisher_crb(J, sig)))[:8]


def test_fit_reaches_the_cramer_rao_bound_of_the_window():
    sim = simulate_session(RiderParams.from_config(trial=5, seed=3, duration_s=4.0))
    fit, sol, truth = _fit_session(sim)
    assert sol is not None and sol.valid and sol.force_in_window
    # chi^2 per dof of a converged ML fit with the right noise: 1 +- sqrt(2/1434) = 0.037
    assert abs(sol.chi2_ratio[0] - 1.0) < 5 * 0.037
    crb = _session_crb(sim)
    # the sigmas are the bound, phases referred to t = 0 at both: the two Jacobians differ
    # only by RK4 vs quadrature and finite differences (~1e-6): 5 % covers the rounding
    # of the 2-s window to whole frames on either side
    centre_t = sol.centre_s
    assert centre_t > 2.0
    assert np.allclose(sol.sigma[[0, 4, 5, 6, 7]], crb[[0, 4, 5, 6, 7]], rtol=0.05)
    err = row_error(sol.row, truth)
    assert np.all(np.abs(err) < 4 * sol.sigma), (err, sol.sigma)   # 4 sigma: 8 entries


def test_a_frequency_step_inside_the_window_is_not_valid():
    inputs = ChirpInputs(SineInputs.from_trial(5), step_time_s=3.0, step_hz=0.3)
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=4.0), inputs=inputs)
    _, sol, _ = _fit_session(sim, inputs=inputs.base)
    # one sinusoid cannot describe both halves: markers far from the model (chi^2/dof >> 1)
    assert sol is not None and not sol.valid
    p = MarkerFitParams.from_config()
    dof = 6 * 241 - 14
    assert sol.chi2_ratio[0] > 1.0 + p.chi2_floor + p.max_chi2_sigmas * math.sqrt(2.0 / dof)


def test_occlusions_and_a_missing_force_channel_are_left_out():
    sim = simulate_session(RiderParams.from_config(trial=5, seed=2, duration_s=4.0))
    s = sim.session
    # the toe markers occluded for 0.3 s inside the window, the centre for 0.1 s
    t = s.t - s.t[0]
    s.markers[(t > 2.5) & (t < 2.8), 1:, :] = np.nan
    s.markers[(t > 3.1) & (t < 3.2), 0, :] = np.nan
    fit, sol, truth = _fit_session(sim, force=False)
    assert sol is not None and not sol.force_in_window
    assert np.all(np.isfinite(sol.row)) and np.all(np.isfinite(sol.sigma))
    err = row_error(sol.row, truth)
    # the kinematic entries do not need F_N: within 4 of their sigma
    for k in (0, 1, 2, 4, 5):
        assert abs(err[k]) < 4 * sol.sigma[k], (k, err[k], sol.sigma[k])


def test_the_force_frequency_is_within_the_sinusoids_bound():
    sim = simulate_session(RiderParams.from_config(trial=4, seed=3, duration_s=0.65))
    fit, _, truth = _fit_session(sim)
    w = WindowModel(np.array(fit.samples()), 2, BOARD, NOISE_M, NOISE_F)
    f = w.frequency_from_force(2.9, 0.6, 0.5, 8.0)
    # Cramer-Rao bound of one sinusoid's frequency (amplitude A, noise s, N samples over T):
    # sd = sqrt(12) s / (2 pi A T sqrt(N)); the grid (1/8 of 1/T) and its parabola add a
    # small fraction of that; 4 sd
    n, span = len(w.force), w.t_e - w.t_s
    bound = math.sqrt(12) * NOISE_F / (2 * math.pi * abs(truth[6]) * span * math.sqrt(n))
    assert abs(f - truth[0]) < 4 * bound, (f - truth[0], bound)


@pytest.mark.parametrize('seed', [1, 2, 3, 4, 5])
def test_the_wheel_angle_guess_from_the_toe_markers(seed):
    """The cold guess's wheel angles, over the first second from rest (trial 3)."""
    sim = simulate_session(RiderParams.from_config(trial=3, seed=seed, duration_s=1.05))
    fit, _, truth = _fit_session(sim)
    w = WindowModel(np.array(fit.samples()), 2, BOARD, NOISE_M, NOISE_F)
    p = np.zeros(14)
    p[0] = truth[0]
    out = w.wheel_angles_from_markers(p, (0.0, 0.0))
    assert out is not None
    # noise: 0.5 mm over +-2 frames is 21 mm/s per velocity sample, against a joint speed of
    # ~0.25 m/s over 120 samples (every other one independent): sd of (c, c') ~0.9 deg
    sd = math.radians(0.9)
    for k, ph in ((4, 1), (5, 2)):
        # tan(A) is fitted as the angle's sinusoid: up to tan(A)/A - 1 above (8 % at 21 deg)
        bias = math.tan(truth[k]) - truth[k]
        assert abs(out[k] - truth[k]) < bias + 4 * sd, (k, out[k], truth[k])
        # the phase at the window centre: that noise over the amplitude
        centre = truth[ph] + 2 * math.pi * truth[0] * w.t_c
        assert abs(math.remainder(out[ph] - centre, 2 * math.pi)) < 4 * sd / truth[k]
