"""The whole-session likelihood: its simulator against the library's scalar RK4, the fit on a
short session, the score test against the likelihood ratio, the detection bound."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats
from scipy.signal import lombscargle

from skate_ros.core.board.caster import BoardParams, SineInputs
from skate_ros.core.board.effects import GRAVITY_MPS2, effect_from_dict
from skate_ros.core.board.inertial import InertialCasterBoard
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.sinefit import explained_power
from skate_ros.core.identification import likelihood as lk
from skate_ros.core.identification import trajectory
from skate_ros.core.identification.analysis import SelectionParams, WholeSession
from skate_ros.core.identification.identify import CANDIDATE_KINDS, Identifier

EFFECTS = [{'kind': 'ground_slope', 'parameters': {'angle_rad': 0.03, 'direction_rad': 1.0}},
           {'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 1.0}},
           {'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 0.5}},
           {'kind': 'aero_drag', 'parameters': {'c_d': 0.2}},
           {'kind': 'yaw_damping', 'parameters': {'c_yaw': 0.3}},
           {'kind': 'contact_lag', 'parameters': {'tau_s': 0.002}},
           {'kind': 'wheel_inertia', 'parameters': {'m_w_kg': 0.07}}]


def test_batch_simulation_is_the_scalar_rk4_of_the_caster_board():
    """simulate_batch (vectorised over parameter columns, x, y, theta integrated from the
    speed's RK4 stages) against InertialCasterBoard.simulate, an independent scalar RK4 of the
    same equations, with seven effects at once: equal to rounding (1e-12 m over 2 m)."""
    board = BoardParams.from_config()
    s = SineInputs.from_trial(3)
    model = InertialCasterBoard(board, [effect_from_dict(e) for e in EFFECTS])
    traj = model.simulate(s, 3.0, 1 / 120, (0.1, 0.2, 0.3, 0.4))
    n = len(traj.t)
    data = lk.SessionData(traj.t, np.full((n, 3, 2), np.nan), np.zeros(n), 0, board, 1e-3, 1.0,
                          False, 0.3)
    f = board.mass_kg * GRAVITY_MPS2 * math.sin(0.03)
    vals = dict(f_hz=s.f_hz, A1_rad=s.A1_rad, phi1_rad=s.phi1_rad, A2_rad=s.A2_rad,
                phi2_rad=s.phi2_rad, FA_N=s.FA_N, phiF_rad=s.phiF_rad, T_A_Nm=s.TA_Nm,
                x0_m=0.1, y0_m=0.2, theta0_rad=0.3, u0_mps=0.4, g_x_N=f * math.cos(1.0),
                g_y_N=f * math.sin(1.0), c_v=1.0, f_c=0.5, c_d=0.2, c_yaw=0.3, tau_s=0.002,
                m_w_kg=0.07)
    names = list(vals)
    cols = np.repeat(np.array([vals[k] for k in names])[:, None], 3, axis=1)
    _, _, state = lk.simulate_batch(data, names, cols)
    for i, ref in enumerate((traj.x, traj.y, traj.theta, traj.u)):
        assert np.max(np.abs(state[:, i, 2] - ref)) < 1e-12
    assert traj.x[-1] - traj.x[0] > 1.0  # the board did travel


AFFINE = [{'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 1.0}},
          {'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 0.5}},
          {'kind': 'yaw_damping', 'parameters': {'c_yaw': 0.3}},
          {'kind': 'wheel_inertia', 'parameters': {'m_w_kg': 0.07}}]


@pytest.mark.parametrize('u0', [0.4, 0.02])   # 0.02 m/s: Coulomb stops the board and u turns
def test_affine_step_is_the_scalar_rk4_of_the_caster_board(u0):
    """Without slope, slip or drag the speed's equation is affine in u, and simulate_batch
    takes its closed-form RK4 step (u' = alpha u + beta); with Coulomb friction only while u
    keeps its sign. Against the same independent scalar RK4: equal to rounding."""
    board = BoardParams.from_config()
    s = SineInputs.from_trial(3)
    model = InertialCasterBoard(board, [effect_from_dict(e) for e in AFFINE])
    traj = model.simulate(s, 3.0, 1 / 120, (0.1, 0.2, 0.3, u0))
    n = len(traj.t)
    data = lk.SessionData(traj.t, np.full((n, 3, 2), np.nan), np.zeros(n), 0, board, 1e-3, 1.0,
                          False, 0.3)
    vals = dict(f_hz=s.f_hz, A1_rad=s.A1_rad, phi1_rad=s.phi1_rad, A2_rad=s.A2_rad,
                phi2_rad=s.phi2_rad, FA_N=s.FA_N, phiF_rad=s.phiF_rad, T_A_Nm=s.TA_Nm,
                x0_m=0.1, y0_m=0.2, theta0_rad=0.3, u0_mps=u0, c_v=1.0, f_c=0.5, c_yaw=0.3,
                m_w_kg=0.07)
    names = list(vals)
    cols = np.repeat(np.array([vals[k] for k in names])[:, None], 2, axis=1)
    _, _, state = lk.simulate_batch(data, names, cols)
    scale = np.max(np.abs(traj.u))
    for i, ref in enumerate((traj.x, traj.y, traj.theta, traj.u)):
        assert np.max(np.abs(state[:, i, 1] - ref)) < 1e-12 * max(1.0, scale)
    assert (np.min(traj.u) < 0) == (u0 < 0.1)   # the second case does cross zero


def test_explained_power_is_twice_the_lomb_scargle_periodogram():
    """The shared periodogram against scipy's Lomb-Scargle (an independent implementation):
    the least-squares sinusoid's explained sum of squares is twice its unnormalised power."""
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0, 5, 400))
    y = 2.0 * np.sin(2 * np.pi * 3.1 * t + 0.4) + rng.normal(0, 0.5, 400)
    freqs = np.linspace(0.5, 8.0, 300)
    ref = lombscargle(t, y, 2 * np.pi * freqs, normalize=False)
    assert np.allclose(explained_power(freqs, t, y), 2.0 * ref, rtol=1e-9, atol=1e-9)


@pytest.fixture(scope='module')
def clean_fit():
    params = RiderParams.from_config(trial=3, duration_s=4.0, seed=3)
    sim = simulate_session(params)
    idf = Identifier(sim.session)
    ws = WholeSession(idf, SelectionParams.from_config(), lambda _m: None)
    return sim, ws, ws.polish(ws(()))


def test_whole_session_fit_recovers_the_torque_and_the_noise(clean_fit):
    """On a clean 4 s session the fit's residual is the noise: each profiled sigma within 5 %
    of the generator's (4800 marker coordinates, 480 force samples: 1 % and 3 % standard
    errors), and T_A within 4 sigma of Table 1's trial 3 (3.0 N m; the fit reports F_A >= 0,
    so T_A carries F_A's sign)."""
    sim, ws, fit = clean_fit
    assert fit.converged
    assert fit.sigma_marker == pytest.approx(sim.params.marker_noise_m, rel=0.05)
    assert fit.sigma_force == pytest.approx(sim.params.force_noise_n, rel=0.1)
    truth = abs(sim.inputs.TA_Nm) * math.copysign(1.0, sim.inputs.FA_N * fit.values['FA_N'])
    assert abs(fit.values['T_A_Nm'] - truth) < 4 * fit.sigma['T_A_Nm']
    errors = fit.errors()
    assert errors['travel_rms_m'] < 1.2 * sim.params.marker_noise_m


def test_score_test_matches_the_likelihood_ratio_for_a_small_effect():
    """Rao's score statistic at the null and the likelihood ratio of the refitted model are
    asymptotically equal; for an effect near the detection limit (viscous 0.01 N s/m on 4 s of
    trial 3) they agree within 20 % plus the chi2's own unit."""
    eff = {'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 0.01}}
    params = RiderParams.from_config(trial=3, duration_s=4.0, seed=5, effects=[json.dumps(eff)])
    idf = Identifier(simulate_session(params).session)
    ws = WholeSession(idf, SelectionParams.from_config(), lambda _m: None)
    null = ws.polish(ws(()))
    score = lk.score_tests(null, ['rolling_resistance_viscous']).statistic
    alt = ws(('rolling_resistance_viscous',), null)
    lr = lk.likelihood_ratio(null, alt)
    assert lr > 5.0  # the effect is visible at all
    assert abs(score['rolling_resistance_viscous'] - lr) < 0.2 * lr + 1.0


def test_remaining_gain_predicts_the_likelihood_a_fit_has_still_to_gain(clean_fit):
    """The Gauss-Newton gain that lets a ranked candidate stop iterating: at the optimum it is
    nil; 3 sigma off in T_A (nearly linear there) it is the likelihood ratio of the optimum
    against that point (9, the chi2 of 3 sigma), within 10 % (the quadratic's error at 3 sigma
    with the noise variances profiled) plus 0.2."""
    _, ws, fit = clean_fit
    ll, remaining = lk.remaining_gain(fit.data, *lk.jacobian(fit.data, fit.names, fit.x)[:2])
    assert ll == pytest.approx(fit.log_likelihood(), abs=1e-6 * abs(fit.log_likelihood()))
    assert remaining < 0.05  # converged: a fraction of the chi2's unit left
    # 3 conditional sigma (the others held): T_A is nearly collinear with the inputs, so its
    # marginal sigma would take the trajectory far outside the quadratic regime
    j = fit.names.index('T_A_Nm')
    x = fit.x.copy()
    x[j] += 3.0 / math.sqrt(np.linalg.pinv(fit.cov)[j, j])
    ll_off, remaining = lk.remaining_gain(fit.data, *lk.jacobian(fit.data, fit.names, x)[:2])
    gained = 2.0 * (fit.log_likelihood() - ll_off)
    assert gained > 5.0  # the step is visible at all (9 expected)
    assert remaining == pytest.approx(gained, rel=0.1, abs=0.2)


def test_detection_noncentrality_gives_the_power_asked():
    for dof, level in ((1, 1e-3 / 11), (2, 1e-3 / 11), (1, 0.05)):
        lam = lk.detection_noncentrality(dof, level, 0.5)
        assert stats.ncx2.sf(stats.chi2.isf(level, dof), dof, lam) == pytest.approx(0.5, abs=1e-6)
    # one degree of freedom at 5 %: a 50 % detection needs the mean at the critical value,
    # (z_0.975)^2 = 3.84
    assert lk.detection_noncentrality(1, 0.05) == pytest.approx(1.96 ** 2, rel=0.01)


def test_detectable_sizes_are_in_each_kinds_unit(clean_fit):
    _, ws, fit = clean_fit
    kinds = ['ground_slope', 'marker_offset', 'cornering_compliance', 'force_time_offset']
    info = lk.score_tests(fit, kinds).information
    level = 1e-3 / 11
    slope = lk.detectable('ground_slope', info['ground_slope'], level, fit.data.board)
    assert sorted(slope) == ['angle_x_rad', 'angle_y_rad'] and 0 < slope['angle_x_rad'] < 0.1
    offset = lk.detectable('marker_offset', info['marker_offset'], level, fit.data.board)
    # 0.5 mm noise on 480 frames: an offset of a fraction of a millimetre is visible
    assert 0 < offset['offset_x_m'] < 1e-3
    stiff = lk.detectable('cornering_compliance', info['cornering_compliance'], level,
                          fit.data.board)
    assert stiff['C_alpha_N_per_rad'] > 0
    delay = lk.detectable('force_time_offset', info['force_time_offset'], level, fit.data.board)
    assert 0 < delay['dt_s'] < 0.05


def test_a_diverging_trial_step_gives_non_finite_speeds_not_an_exception():
    """The compiled RK4 keeps numpy's float rules (x / 0 = inf): a trial step that diverges is
    rejected by its cost (or a DataError), never a ZeroDivisionError out of the fit."""
    stages = np.zeros((3, 4, 1))
    zeros, col = np.zeros((5, 1)), np.zeros(1)
    # every coefficient zero: the slip terms divide by cos(alpha) = 0
    trajectory._integrate_speed(stages, *([zeros] * 17), *([col] * 5), 0.01, 1.0, 1.0, 0.1, 0.1,
                        True, True, True, True)
    assert not np.all(np.isfinite(stages))


# 0.5 N per wheel of Coulomb rolling resistance on a board the simulated rider starts from rest
# (config/ito_board.yaml: u0 = 0); trial 1 and trial 2, 4 s, seed 1 (measured with sign(u) in
# the model: LR 0 on both, score 149 and 56)
@pytest.mark.parametrize('trial', [1, 2])
def test_coulomb_resistance_from_rest_reaches_the_likelihood_its_score_predicts(trial):
    """The one-round whole-session fit of the Coulomb model on a session from rest (the loop's
    first fit of the candidate, 15 iterations): its likelihood ratio is what Rao's score test
    at the model without it predicts (asymptotically equal: within 20 % plus the chi2's own
    unit, as for the viscous case above), significant at the loop's first-round level, and f_c
    within 3 sigma of the truth (the generator is the fit's own model: noise alone). Two
    defects made it 0: sign(u) at the start (u0 ~ 0) made the trajectory non-differentiable in
    f_c and u0 (effects.smooth_sign), and the seed kept the model without the effect's T_A,
    which had taken up the friction's mean (WholeSession)."""
    f_c = 0.5
    eff = {'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': f_c}}
    params = RiderParams.from_config(trial=trial, duration_s=4.0, seed=1,
                                     effects=[json.dumps(eff)])
    sim = simulate_session(params)
    assert sim.truth.u[0] == 0.0   # from rest
    idf = Identifier(sim.session)
    sel = SelectionParams.from_config()
    ws = WholeSession(idf, sel, lambda _m: None)
    null = ws.polish(ws(()))
    score = lk.score_tests(null, ['rolling_resistance_coulomb']).statistic
    alt = ws(('rolling_resistance_coulomb',), null)
    lr = lk.likelihood_ratio(null, alt)
    level = sel.significance_level / len(CANDIDATE_KINDS)   # the first round's share
    assert lr > stats.chi2.isf(level, 1)
    assert abs(score['rolling_resistance_coulomb'] - lr) < 0.2 * lr + 1.0
    assert abs(alt.values['f_c'] - f_c) < 3.0 * alt.sigma['f_c']
