"""Shared-frequency sinusoid fits, the Table 1 conventions and the Cramer-Rao bounds."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.board.caster import SineInputs
from skate_ros.core.errors import DataError
from skate_ros.core.interfaces import SINE_FIT_KEYS
from skate_ros.core.estimation.sinefit import (_raw_row, canonical_row, fit_shared_sines,
                                    row_from_oscillators, shared_sine_model, sinusoid_crb, wrap)

FS = 120.0
SIGNS = (1.0, -1.0, 1.0)


def _params(trial=5):
    row = SineInputs.from_trial(trial)
    return np.array([row.f_hz, row.phi1_rad, row.phi2_rad, row.phiF_rad, row.A1_rad, row.A2_rad,
                     row.FA_N])


def test_clean_sinusoid_is_recovered_exactly():
    t = np.arange(240) / FS
    truth = _params()
    y = shared_sine_model(truth, t, SIGNS)
    est, _ = fit_shared_sines(t, y, [1e-3, 1e-3, 1.0], SIGNS, f0=truth[0] + 0.05)
    # (A, phi) and (-A, phi + pi) are the same signal: compare in Table 1 form
    np.testing.assert_allclose(canonical_row(np.r_[est, 0.0]), canonical_row(np.r_[truth, 0.0]),
                               atol=1e-9)  # noise-free: round-off only


def test_noisy_fit_reaches_the_cramer_rao_bound():
    rng = np.random.default_rng(7)
    t = np.arange(240) / FS  # a 2 s window
    truth = _params()
    sig = np.array([math.radians(0.81), math.radians(0.81), 1.0])
    runs = []
    for _ in range(200):
        y = shared_sine_model(truth, t, SIGNS) + rng.normal(0, 1, (3, t.size)) * sig[:, None]
        est, cov = fit_shared_sines(t, y, sig, SIGNS, f0=truth[0])
        runs.append(est)
    runs = np.array(runs)
    eta = [(a / s) ** 2 / 2 for a, s in zip(truth[4:], sig)]
    crb_f = sinusoid_crb(truth[4], sig[0], t.size, FS, channels_eta=sum(eta))['f_hz']
    crb_a1 = sinusoid_crb(truth[4], sig[0], t.size, FS)['amplitude']
    # 200 runs: the sample std has a relative sd of 1/sqrt(398) = 5 %; 20 % is 4 sd
    assert abs(runs[:, 0].std() / crb_f - 1) < 0.2
    assert abs(runs[:, 4].std() / crb_a1 - 1) < 0.2
    # the covariance the fit reports is the same bound (J'WJ)^-1 at the estimate
    assert abs(math.sqrt(cov[0, 0]) / crb_f - 1) < 0.05
    assert abs(np.mean(runs[:, 0]) - truth[0]) < 4 * crb_f / math.sqrt(200)  # unbiased


def test_too_few_samples_raise():
    with pytest.raises(DataError, match='valid samples'):
        fit_shared_sines(np.arange(3.0), np.full((3, 3), np.nan), [1, 1, 1], SIGNS, 3.0)


@pytest.mark.parametrize('trial', [1, 2, 3, 4, 5])
def test_table_rows_are_canonical(trial):
    row = SineInputs.from_trial(trial)
    vec = np.array([getattr(row, k) for k in SINE_FIT_KEYS])
    np.testing.assert_allclose(canonical_row(vec), vec, atol=1e-12)
    flipped = vec.copy()
    flipped[3], flipped[6], flipped[7] = vec[3] + math.pi, -vec[6], -vec[7]  # same signals
    np.testing.assert_allclose(canonical_row(flipped), vec, atol=1e-12)


def test_row_from_oscillators_reads_the_signals_and_its_jacobian_is_right():
    truth = SineInputs.from_trial(5)
    t = 3.7
    w = 2 * math.pi * truth.f_hz
    inp = truth(t)
    th = w * t + truth.phiF_rad
    z = np.array([inp.alpha1, inp.dalpha1, inp.alpha2, inp.dalpha2, inp.force,
                  truth.FA_N * w * math.cos(th), inp.torque, truth.TA_Nm * w * math.cos(th), w])
    row, sigma = row_from_oscillators(z, np.eye(9), t)
    vec = np.array([getattr(truth, k) for k in SINE_FIT_KEYS])
    np.testing.assert_allclose(row, vec, atol=1e-9)
    J = np.empty((8, 9))
    for k in range(9):  # central differences of the plain formula
        h = 1e-6 * max(1.0, abs(z[k]))
        hi, lo = z.copy(), z.copy()
        hi[k] += h
        lo[k] -= h
        d = _raw_row(hi, t) - _raw_row(lo, t)
        d[1:4] = wrap(d[1:4])
        J[:, k] = d / (2 * h)
    # identity covariance: sigma is the row norm of J; differencing error ~1e-8 relative
    np.testing.assert_allclose(sigma, np.sqrt((J ** 2).sum(1)), rtol=1e-5)


def test_closed_form_bounds_equal_the_numerical_fisher_matrix():
    """REFERENCE.md's closed forms against (J'WJ)^-1 of the fit's own measurement model."""
    from skate_ros.core.estimation.sinefit import _jacobian, fisher_crb
    n = 240
    t = np.arange(n) / FS
    truth = _params()
    sig = np.array([math.radians(0.81), math.radians(0.81), 1.0])
    J = _jacobian(truth, t, SIGNS)                        # (K, N, 1 + 2K)
    w = np.repeat(sig, n)
    cov = fisher_crb(J.reshape(3 * n, -1), w)
    eta = [(a / s) ** 2 / 2 for a, s in zip(truth[4:], sig)]
    closed = sinusoid_crb(truth[4], sig[0], n, FS, channels_eta=sum(eta))
    # K channels sharing f: their etas add (exact up to the O(1/N) terms of the closed form)
    assert math.sqrt(cov[0, 0]) == pytest.approx(closed['f_hz'], rel=0.02)
    assert math.sqrt(cov[4, 4]) == pytest.approx(closed['amplitude'], rel=0.02)
    # one channel alone: the phase at the newest sample, phi_N = phi + 2 pi f t_N
    J1 = _jacobian(truth[[0, 1, 4]], t, SIGNS[:1]).reshape(n, -1)
    c1 = fisher_crb(J1, np.full(n, sig[0]))
    g = np.array([2 * math.pi * t[-1], 1.0, 0.0])
    one = sinusoid_crb(truth[4], sig[0], n, FS)
    # a real sinusoid: the closed form drops the double-frequency terms, which depend on the
    # phase and are a few % over 6 cycles (measured 0.97-1.01 for phases in [-pi, pi])
    assert math.sqrt(g @ c1 @ g) == pytest.approx(one['phase_rad'], rel=0.05)
    # at the window centre it is about 2x smaller (4x in variance)
    gc = np.array([2 * math.pi * t[n // 2], 1.0, 0.0])
    assert math.sqrt(g @ c1 @ g) / math.sqrt(gc @ c1 @ gc) == pytest.approx(2.0, rel=0.05)
