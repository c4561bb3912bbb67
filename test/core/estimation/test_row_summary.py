"""The reported row of a rider who is not a metronome (core/estimation/row_summary.py): its
sigma covers the truth over the last fit window, the relative phases are reported, and a
metronome's row is the valid fit's, untouched."""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from scipy.stats import chi2

from skate_ros.core.board.caster import SineInputs
from skate_ros.core.board.realism import RealismParams, RealisticInputs
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.offline import fit_online
from skate_ros.core.estimation.row_summary import newey_west, relative_phases, wrap

# |error| <= 3 of its own sigma for every entry: a two-sided normal tail of 0.27 %, so the
# 7 entries x 3 sessions below fail by chance with probability ~5 %... at most, if the sigmas
# were exact; they are conservative (benchmarks/row_coverage.py: coverage at 2 sigma >= 90 %)
N_SIGMA = 3.0
WINDOW_S = 2.0   # config/estimator.yaml online.fit_window_s


def test_newey_west_gives_the_long_run_variance_of_an_ar1_series():
    rng = np.random.default_rng(3)
    rho, n = 0.8, 200_000
    x = np.empty(n)
    e = rng.normal(0.0, 1.0, n)
    x[0] = e[0]
    for i in range(1, n):
        x[i] = rho * x[i - 1] + e[i]
    lrv, gamma0 = newey_west((x - x.mean())[:, None], 200)
    # AR(1): variance 1/(1 - rho^2) = 2.78, long-run variance 1/(1 - rho)^2 = 25; Bartlett
    # weights at 200 lags bias it by ~ -sum k rho^k / 200 = -10 % (20 / 200 lags), its sd ~ 2 %
    assert gamma0[0] == pytest.approx(1.0 / (1.0 - rho ** 2), rel=0.03)
    assert lrv[0] == pytest.approx(1.0 / (1.0 - rho) ** 2, rel=0.15)


def test_relative_phases_drop_the_frequency_share_of_the_phases_at_t0():
    row = np.array([3.0, 0.1, 0.7, 0.2, 0.3, 0.4, 30.0, 3.0])
    sig_c, sig_f, t = np.array([0.01, 0.02, 0.03]), 1e-3, 10.0
    sigma = np.concatenate([[sig_f], np.sqrt(sig_c ** 2 + (2 * math.pi * t * sig_f) ** 2),
                            [0.01, 0.01, 0.1, 0.01]])
    rel, rel_sigma = relative_phases(row, sigma, t)
    np.testing.assert_allclose(rel, [0.6, 0.1], rtol=0, atol=1e-12)
    # the remaining sigmas are the centre phases' (the f share cancels in a difference)
    np.testing.assert_allclose(rel_sigma, np.hypot(sig_c[0], sig_c[1:]), rtol=1e-9)
    assert wrap(3.5 * math.pi) == pytest.approx(-0.5 * math.pi)


def _truth(sim, t_end: float) -> dict[str, float]:
    row = sim.inputs.row_over(t_end - WINDOW_S, t_end)
    return {'f_hz': row[0], 'A1_deg': math.degrees(row[4]), 'A2_deg': math.degrees(row[5]),
            'FA_N': row[6], 'TA_Nm': row[7],
            'phi2_minus_phi1_deg': math.degrees(wrap(row[2] - row[1])),
            'phiF_minus_phi1_deg': math.degrees(wrap(row[3] - row[1]))}


def _session(trial: int, seed: int, **rider):
    p = RiderParams.from_config(trial=trial, duration_s=8.0, seed=seed)
    inputs = RealisticInputs(SineInputs.from_trial(trial),
                             dataclasses.replace(RealismParams.preset('strong'), **rider),
                             p.duration_s, seed)
    return simulate_session(p, inputs=inputs)


@functools.lru_cache(maxsize=None)
def _fitted(trial: int, seed: int, rider: tuple):
    sim = _session(trial, seed, **dict(rider))
    return sim, fit_online(sim.session, 'estimator.yaml')


NONSTATIONARY = [
    (2, 1, {}),                                                     # 30 deg/sqrt(s), 20 % AM
    (4, 2, {'phase_wander_deg_per_sqrt_s': 15.0, 'am_depth': 0.1}),
    (5, 3, {'drift_hz_per_s': 0.0, 'dropout_rate_hz': 0.0})]


@pytest.mark.parametrize('trial, seed, rider', NONSTATIONARY)
def test_every_entry_covers_the_truth_over_the_last_window(trial, seed, rider):
    sim, out = _fitted(trial, seed, tuple(sorted(rider.items())))
    assert out['status'] in ('nonstationary', 'converging', 'coasting'), out['status']
    assert out['fit_valid'] is False
    truth = _truth(sim, float(sim.session.t[-1] - sim.session.t[0]))
    got = {**{k: (out['row'][k], out['sigma'][k]) for k in ('f_hz', 'A1_deg', 'A2_deg',
                                                              'FA_N', 'TA_Nm')},
           **{k: tuple(v) for k, v in out['relative_phases'].items()}}
    for key, (value, sigma) in got.items():
        assert math.isfinite(sigma) and sigma > 0, key
        assert abs(value - truth[key]) <= N_SIGMA * sigma, (key, value, sigma, truth[key])
    assert set(out['variability']) == set(truth)


def test_a_metronome_keeps_the_valid_fits_row():
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=6.0))
    out = fit_online(sim.session, 'estimator.yaml')
    assert out['status'] == 'ok' and out['fit_valid'] is True
    assert out['diagnostics'].get('marker_fit_valid', True)
    truth = sim.inputs.table_row()
    rel = out['relative_phases']['phi2_minus_phi1_deg']
    # the marker fit's relative phase is within 4 of its sigma (a fifth of a degree here)
    assert abs(rel[0] - (truth['phi2_deg'] - truth['phi1_deg'])) <= 4.0 * rel[1]
    assert rel[1] < 0.5


def _rms_z_floor(k: int) -> float:
    """The rms of k independent standard normal z's is below this with probability 0.1 %
    (chi^2(k)'s 0.1 % quantile over k): 0.55 for 21, 0.25 for 6."""
    return math.sqrt(chi2.ppf(0.001, k) / k)


def test_the_metronomes_sigmas_are_not_grossly_wide():
    # the valid marker fit's row, every entry (trial 5, 6 s, three seeds): rms z 1.12 measured,
    # so a sigma inflated 2.5x or more fails
    zs = []
    for seed in (1, 2, 3):
        sim = simulate_session(RiderParams.from_config(trial=5, duration_s=6.0, seed=seed))
        out = fit_online(sim.session, 'estimator.yaml')
        assert out['status'] == 'ok'
        truth = sim.inputs.table_row()
        truth['phi2_minus_phi1_deg'] = truth['phi2_deg'] - truth['phi1_deg']
        truth['phiF_minus_phi1_deg'] = truth['phiF_deg'] - truth['phi1_deg']
        got = {**{k: (out['row'][k], out['sigma'][k]) for k in ('f_hz', 'A1_deg', 'A2_deg',
                                                                  'FA_N', 'TA_Nm')},
               **{k: tuple(v) for k, v in out['relative_phases'].items()}}
        zs += [(v - truth[k]) / sd for k, (v, sd) in got.items()]
    rms = math.sqrt(float(np.mean(np.square(zs))))
    assert rms >= _rms_z_floor(len(zs)), (rms, zs)


def test_the_nonstationary_f_and_TA_sigmas_are_not_grossly_wide():
    # f and T_A, whose errors the window's rows measure (rms z 0.56 measured over these six;
    # the amplitudes', F_A's and relative phases' sigmas are 4-15x wide: docs/ESTIMATION.md),
    # so a sigma inflated 3x or more fails
    zs = []
    for trial, seed, rider in NONSTATIONARY:
        sim, out = _fitted(trial, seed, tuple(sorted(rider.items())))
        truth = _truth(sim, float(sim.session.t[-1] - sim.session.t[0]))
        zs += [(out['row'][k] - truth[k]) / out['sigma'][k] for k in ('f_hz', 'TA_Nm')]
    rms = math.sqrt(float(np.mean(np.square(zs))))
    assert rms >= _rms_z_floor(len(zs)), (rms, zs)
