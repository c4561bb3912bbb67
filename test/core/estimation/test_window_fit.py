"""The sliding-window shared-frequency fit: the bound, its sigmas, warm start, validity."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.board.caster import SineInputs
from skate_ros.core.estimation.sinefit import fit_shared_sines, sinusoid_crb
from skate_ros.core.estimation.window_fit import WindowFit, WindowFitParams

FS = 120.0
WINDOW_S = 2.0
N = int(WINDOW_S * FS)   # samples in a full window
SIG = np.array([math.radians(0.81), math.radians(0.81), 1.0])   # REFERENCE.md's example noise


def _truth(trial=5):
    r = SineInputs.from_trial(trial)
    return r.f_hz, np.array([r.phi1_rad, r.phi2_rad, r.phiF_rad]), \
        np.array([r.A1_rad, r.A2_rad, r.FA_N])


def _signals(t, f, phis, amps):
    """alpha_1, alpha_2, F_N of Ito's eqs. (1)-(3)."""
    s = amps[:, None] * np.sin(2 * math.pi * f * t[None, :] + phis[:, None])
    return s[0], -s[1], s[2]


def _window(**over) -> WindowFit:
    return WindowFit(WindowFitParams.from_config(**over), WINDOW_S, 0.5, 8.0)


def _fill(fit, t, a1, a2, force, sig=SIG, f_ekf=None):
    for k in range(t.size):
        fit.push(float(t[k]), a1[k], a2[k], force[k], sig[0] ** 2, sig[1] ** 2, sig[2] ** 2,
                 f_ekf[k] if f_ekf is not None else 3.1)


def _noise(rng, sig, n, rho=0.0):
    """(3, n) AR(1) noise of marginal sd ``sig`` and lag-1 correlation ``rho``."""
    e = rng.normal(0, 1, (3, n))
    out = np.empty_like(e)
    out[:, 0] = e[:, 0]
    for k in range(1, n):
        out[:, k] = rho * out[:, k - 1] + math.sqrt(1 - rho * rho) * e[:, k]
    return out * sig[:, None]


def test_white_noise_fit_reaches_the_cramer_rao_bound():
    rng = np.random.default_rng(11)
    f, phis, amps = _truth()
    t = 3.0 + np.arange(N + 1) / FS        # a window away from t = 0
    clean = np.array(_signals(t, f, phis, amps))
    runs, sig_f, sig_c = [], [], []
    for _ in range(200):
        y = clean + _noise(rng, SIG, t.size)
        wf = _window()
        _fill(wf, t, *y)
        sol = wf.fit(2 * math.pi * (f + 0.01))   # cold, 10 mHz off (the EKF's start)
        runs.append(np.r_[sol.row, sol.centre_phase])
        sig_f.append(sol.sigma[0])
        sig_c.append(sol.centre_phase_sigma[0])
    runs = np.array(runs)
    n = t.size
    eta = [(a / s) ** 2 / 2 for a, s in zip(amps, SIG)]
    crb = sinusoid_crb(amps[0], SIG[0], n, FS, channels_eta=sum(eta))
    # newest-sample phase bound / 2 = centre phase bound (REFERENCE.md: variance ~4x smaller)
    crb_centre = 0.5 * crb['phase_rad']
    # 200 runs: a sample sd has a relative sd of 1/sqrt(398) = 5 %; 20 % is 4 of them, well
    # inside the 1.5x target
    assert abs(runs[:, 0].std() / crb['f_hz'] - 1) < 0.2
    assert abs(runs[:, 4].std() / crb['amplitude'] - 1) < 0.2
    assert abs(runs[:, 7].std() / crb_centre - 1) < 0.2
    # the reported sigmas are the same bound (residual variance from 241 samples: ~10 %)
    assert abs(np.mean(sig_f) / crb['f_hz'] - 1) < 0.1
    assert abs(np.mean(sig_c) / crb_centre - 1) < 0.1
    assert abs(runs[:, 0].mean() - f) < 4 * crb['f_hz'] / math.sqrt(200)   # unbiased


def test_warm_start_equals_a_converged_fit_and_phase_sigma_grows_with_t():
    rng = np.random.default_rng(3)
    f, phis, amps = _truth(1)
    t = np.arange(int(6 * FS)) / FS
    y = np.array(_signals(t, f, phis, amps)) + _noise(rng, SIG, t.size)
    wf = _window(fit_every_frames=12)
    for k in range(t.size):
        if wf.push(t[k], y[0, k], y[1, k], y[2, k], *(SIG ** 2), 3.1):
            sol = wf.fit(2 * math.pi * 2.9)
    last = wf.samples()                    # columns: t, alpha_1, -alpha_2, F_N, ...
    ref, cov = fit_shared_sines(last[:, 0], last[:, 1:4].T,
                                SIG, (1.0, 1.0, 1.0), f0=f)
    neg = ref[4:7] < 0                     # (A, phi) ~ (-A, phi + pi): take A >= 0
    ref[1:4] += np.pi * neg
    ref[4:7] = np.abs(ref[4:7])
    # one Gauss-Newton step from the previous window's solution: converged to 1 % of sigma
    # (ref's model is A sin(w t + phi) with t from 0, the same parameters as sol.row)
    np.testing.assert_allclose(sol.row[0], ref[0], atol=0.01 * sol.sigma[0])
    dphi = (sol.row[1:4] - ref[1:4] + math.pi) % (2 * math.pi) - math.pi
    assert np.all(np.abs(dphi) < 0.01 * sol.sigma[1:4])
    np.testing.assert_allclose(sol.row[4:7], ref[4:7], atol=0.01 * float(sol.sigma[4:7].min()))
    # phases referred to t = 0: var = centre var + (2 pi t_c sigma_f)^2 (uncorrelated at the
    # centre, up to the real sinusoid's double-frequency terms: 2 %)
    grown = np.hypot(sol.centre_phase_sigma, 2 * math.pi * sol.centre_s * sol.sigma[0])
    np.testing.assert_allclose(sol.sigma[1:4], grown, rtol=0.02)
    # t_c = 5 s: 2 pi t_c sigma_f is ~1.4x the centre sigma here, so phi_1 at t = 0 is >1.5x
    assert sol.sigma[1] > 1.5 * sol.centre_phase_sigma[0]


def test_correlated_errors_inflate_the_sigmas_to_the_scatter():
    """AR(1) errors (rho 0.8, like a smoothed series): the white-noise sigma would be too
    small by sqrt(S(w)/s2) = 2.5; the AR(1) correction keeps it honest."""
    rng = np.random.default_rng(5)
    f, phis, amps = _truth(5)
    t = np.arange(N + 1) / FS
    clean = np.array(_signals(t, f, phis, amps))
    amp1, sig1 = [], []
    for _ in range(200):
        wf = _window()
        _fill(wf, t, *(clean + _noise(rng, SIG, t.size, rho=0.8)))
        sol = wf.fit(2 * math.pi * f)
        amp1.append(sol.row[4])
        sig1.append(sol.sigma[4])
    # 200 runs: 5 % sd of the sample sd, plus rho's own estimation error: 25 %
    assert abs(np.std(amp1) / np.mean(sig1) - 1) < 0.25


@pytest.mark.parametrize('case', ['step', 'residual'])
def test_a_window_that_is_not_one_sinusoid_is_not_valid(case):
    rng = np.random.default_rng(2)
    f, phis, amps = _truth(4)
    t = np.arange(N + 1) / FS
    y = np.array(_signals(t, f, phis, amps)) + _noise(rng, SIG, t.size)
    f_ekf = np.full(t.size, f)
    good = _window()
    _fill(good, t, *y, f_ekf=f_ekf)
    assert good.fit(2 * math.pi * f).valid
    if case == 'step':       # the EKF's frequency moved 0.3 Hz half-way through the window
        f_ekf[t > 1.0] += 0.3
    else:                    # the force is off the sinusoid by 3 sigma of its noise
        y[2] += 3 * SIG[2] * np.sin(2 * math.pi * 7.0 * t)
    bad = _window()
    _fill(bad, t, *y, f_ekf=f_ekf)
    assert not bad.fit(2 * math.pi * f).valid


def test_missing_force_fits_the_wheel_angles_alone():
    f, phis, amps = _truth(3)
    t = np.arange(N + 1) / FS
    a1, a2, _ = _signals(t, f, phis, amps)
    wf = _window()
    _fill(wf, t, a1, a2, np.full(t.size, np.nan))
    sol = wf.fit(2 * math.pi * (f - 0.02))
    assert list(sol.channels) == [True, True, False]
    # noise-free: round-off only, after the cold iterations from 20 mHz off
    assert abs(sol.row[0] - f) < 1e-8 and np.all(np.isfinite(sol.sigma))
