"""Every analytic Jacobian of the estimators against central finite differences.

The marker fit's forward-mode Jacobian is checked against the complex-step derivative in
test_marker_fit.py, and ``row_from_oscillators``' propagation in test_sinefit.py; the rest are
here. Central differences with a step h have a truncation error ~h^2 f''' / 6 and a round-off
error ~1e-16 |f| / h: with h ~ 1e-6 of each coordinate's scale both are ~1e-9 relative, so a
tolerance of 1e-6 relative to each row's scale leaves three decades of room and still catches
any wrong term (a missing term changes an entry by its own size, O(1) relative).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from skate_ros.core.board.caster import BoardParams, SineInputs
from skate_ros.core.estimation import ekf as ekf_mod
from skate_ros.core.estimation.ekf import N_STATE, BoardEKF
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.estimation.sinefit import _jacobian as sine_jacobian
from skate_ros.core.estimation.sinefit import shared_sine_model
from skate_ros.core.estimation.window_fit import WindowFit, WindowFitParams

RTOL = 1e-6


def _central(fun, x: np.ndarray, rel: float = 1e-6) -> np.ndarray:
    """d fun / d x by central differences, one column per coordinate of ``x``."""
    f0 = np.asarray(fun(x), float)
    out = np.empty((f0.size, x.size))
    for k in range(x.size):
        h = rel * max(1.0, abs(x[k]))
        hi, lo = x.copy(), x.copy()
        hi[k] += h
        lo[k] -= h
        out[:, k] = (np.asarray(fun(hi), float) - np.asarray(fun(lo), float)).ravel() / (2 * h)
    return out


def _assert_jacobian(analytic: np.ndarray, numeric: np.ndarray) -> None:
    scale = np.maximum(np.abs(numeric).max(axis=1, keepdims=True), 1.0)
    err = np.abs(analytic - numeric) / scale
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() < RTOL, f'entry {worst}: analytic {analytic[worst]}, numeric {numeric[worst]}'


@pytest.fixture(scope='module')
def ekf():
    return BoardEKF(BoardParams.from_config(), OnlineEstimator.from_config().params)


def _states(n: int) -> list[np.ndarray]:
    """Plausible, generic states: every term of the Jacobians non-zero."""
    rng = np.random.default_rng(5)
    out = []
    for _ in range(n):
        x = np.empty(N_STATE)
        x[:3] = rng.uniform(-2, 2, 3)                       # x, y, theta
        x[3] = rng.uniform(0.5, 6.0)                        # u
        x[[4, 6]] = rng.uniform(-0.5, 0.5, 2)               # wheel angles (< 30 deg)
        x[[5, 7]] = rng.uniform(-4, 4, 2)                   # their rates
        x[8], x[9] = rng.uniform(-60, 60), rng.uniform(-900, 900)   # F_N, rate
        x[10], x[11] = rng.uniform(-5, 5), rng.uniform(-90, 90)     # T, rate
        x[12] = 2 * math.pi * rng.uniform(2.0, 3.5)                 # omega_f
        x[13:15] = rng.uniform(-0.03, 0.03, 2)              # toe-marker offset
        x[15] = rng.uniform(-0.5, 0.5)                      # omega_f rate
        out.append(x)
    return out


@pytest.mark.parametrize('x', _states(4))
def test_ekf_process_jacobian(ekf, x):
    analytic = ekf.jacobian(x).copy()
    _assert_jacobian(analytic, _central(lambda s: ekf._f(s.tolist()), x))


@pytest.mark.parametrize('x', _states(4))
def test_ekf_marker_jacobian(ekf, x):
    _, H = ekf.marker_model(x)
    analytic = H.copy()
    _assert_jacobian(analytic, _central(lambda s: ekf.marker_model(s)[0].ravel(), x))


@pytest.mark.parametrize('x', _states(4))
def test_ekf_same_phase_jacobian(ekf, x):
    """The pseudo-measurement's H holds F_N's amplitude constant (its docstring says why), so
    the reference is h with that amplitude frozen at the linearisation point."""
    def amp(s):
        return max(math.hypot(s[ekf_mod.IF], s[ekf_mod.IDF] / s[ekf_mod.IW]),
                   ekf.p.force_noise_n)

    row = np.zeros(N_STATE)
    ekf._same_phase(x, row)
    a0 = amp(x)
    numeric = _central(lambda s: [ekf._same_phase(s, np.zeros(N_STATE))[0] * amp(s) / a0], x)
    _assert_jacobian(row[None, :], numeric)


def test_shared_sine_jacobian():
    rng = np.random.default_rng(2)
    signs = (1.0, -1.0, 1.0)
    params = np.array([3.1, 0.3, -1.2, 2.0, 0.39, 0.48, 33.0])
    t = np.sort(rng.uniform(0, 2, 50))
    analytic = sine_jacobian(params, t, signs).reshape(len(signs) * t.size, -1)
    numeric = _central(lambda p: shared_sine_model(p, t, signs).ravel(), params)
    _assert_jacobian(analytic, numeric)


def test_window_fit_converges_to_the_least_squares_optimum():
    """The window fit's Gauss-Newton steps use its analytic Jacobian in (omega, a_k, b_k); at
    convergence its row must be the weighted least-squares optimum that scipy finds with its
    own finite-difference Jacobian. A wrong term steers the steps elsewhere."""
    rng = np.random.default_rng(7)
    row = SineInputs.from_trial(5)
    f, phis = row.f_hz, np.array([row.phi1_rad, row.phi2_rad, row.phiF_rad])
    amps, signs = np.array([row.A1_rad, row.A2_rad, row.FA_N]), np.array([1.0, -1.0, 1.0])
    sig = np.array([math.radians(0.8), math.radians(0.8), 1.0])
    t = 3.0 + np.arange(241) / 120.0
    clean = signs[:, None] * amps[:, None] * np.sin(2 * math.pi * f * t + phis[:, None])
    y = clean + rng.normal(0, 1, clean.shape) * sig[:, None]
    # iterated to convergence: the check is of the steps' direction, not of the live budget
    wf = WindowFit(WindowFitParams.from_config(fit_cold_iterations=40), 2.0, 0.5, 8.0)
    for k in range(t.size):
        wf.push(float(t[k]), y[0, k], y[1, k], y[2, k], *(sig ** 2), f)
    sol = wf.fit(2 * math.pi * (f + 0.01))
    data = wf.samples()                      # the window it fitted (alpha_2 stored negated)
    tw, yw = data[:, 0], data[:, 1:4].T

    def residual(p):
        return ((yw - shared_sine_model(p, tw, (1.0, 1.0, 1.0))) / sig[:, None]).ravel()

    start = np.r_[f + 0.01, phis + np.array([0.0, math.pi, 0.0]), amps]
    ref = least_squares(residual, start, method='lm', xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    # both optima to round-off (~1e-10 relative); 1e-3 of each sigma leaves wide room while a
    # wrong term moves the fixed point J' W r = 0 by a sizeable fraction of sigma. The row's
    # phases are referred to t = 0 unwrapped, so the fitted curves are compared, in units of
    # each channel's noise
    assert abs(sol.row[0] - ref[0]) < 1e-3 * sol.sigma[0]
    ones = (1.0, 1.0, 1.0)
    gap = (shared_sine_model(sol.row[:7], tw, ones) - shared_sine_model(ref, tw, ones))
    assert np.abs(gap / sig[:, None]).max() < 1e-3
