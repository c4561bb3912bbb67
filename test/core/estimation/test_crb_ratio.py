"""The online estimator's Table 1 row is as good as the Cramer-Rao bound says, on a few seeds.

The reported row comes from the marker fit, whose sigmas are the bound of its 2 s window (the
inverse Fisher matrix of the full measurement model). Over n independent seeds the normalised
errors ``z = error / sigma`` of each parameter are N(0, 1) if the fit is efficient and its
sigma is the bound, so ``sum z^2 ~ chi^2_n``: the RMS / bound ratio ``sqrt(chi^2_n / n)``
stays inside the chi-square quantiles below. One anchor is independent of the fit's own
covariance: F_A's bound is the closed form ``sqrt(2 s2 / N)`` of a sinusoid's amplitude in
white noise (docs/REFERENCE.md; the markers add almost nothing to it).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.estimation.sinefit import row_error

SEEDS = (1, 2, 3, 4, 5, 6)
NAMES = ('f', 'phi1', 'phi2', 'phiF', 'A1', 'A2', 'F_A', 'T_A')
# each of the 8 ratios two-sided at 1e-3 overall (Bonferroni: 1e-3 / 8 per parameter)
ALPHA = 1e-3 / len(NAMES)
LOW = math.sqrt(stats.chi2.ppf(ALPHA / 2, len(SEEDS)) / len(SEEDS))
HIGH = math.sqrt(stats.chi2.ppf(1 - ALPHA / 2, len(SEEDS)) / len(SEEDS))


@pytest.fixture(scope='module')
def runs():
    out = []
    for seed in SEEDS:
        sim = simulate_session(RiderParams.from_config(trial=5, seed=seed, duration_s=4.0))
        est = OnlineEstimator.from_config()
        last = [est.update(f) for f in sim.session.frames()][-1]
        i = sim.inputs
        truth = np.array([i.f_hz, i.phi1_rad, i.phi2_rad, i.phiF_rad, i.A1_rad, i.A2_rad,
                          i.FA_N, i.TA_Nm])
        out.append((last, row_error(last.fit, truth), est))
    return out


def test_rms_error_over_the_bound_is_inside_the_chi_square_spread(runs):
    assert all(last.fit_valid for last, _, _ in runs)
    z = np.array([err / last.fit_sigma for last, err, _ in runs])     # (seeds, 8)
    ratio = np.sqrt((z ** 2).mean(axis=0))
    outside = {n: round(float(r), 2) for n, r in zip(NAMES, ratio) if not LOW <= r <= HIGH}
    assert not outside, f'RMS / bound outside [{LOW:.2f}, {HIGH:.2f}]: {outside}'


def test_force_amplitude_bound_is_the_closed_form(runs):
    last, _, est = runs[0]
    n = round(est.params.fit_window_s * 120) + 1          # samples in the 2 s window
    closed = math.sqrt(2 * est.params.force_noise_n ** 2 / n)
    # the markers add a little information on F_A, so the bound can only be lower; 10 %
    # covers that and the window's exact sample count
    assert 0.9 * closed <= last.fit_sigma[6] <= 1.01 * closed, (last.fit_sigma[6], closed)
