"""The residual loop on sessions with effects it is not told about (test/data/analysis/case_*.c3d).

The truth of each shipped case lives only here (``CASES``); ``make_cases.py`` imports it to
regenerate the files. Sizes follow the brief (c_v 1-3 N s/m, f_c ~1 N, c_d 0.3-0.6 kg/m, c_yaw
0.2-1 N m s/rad, offsets 2-4 cm, dt 20-50 ms) on Ito's trial 5, 6 s at 120 Hz, 0.5 mm / 1 N noise.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from skate_ros.core.analysis import analyze_session
from skate_ros.core.caster import SineInputs
from skate_ros.core.rider import RiderParams, simulate_session
from skate_ros.core.params import spec

DATA = Path(__file__).resolve().parents[1] / 'data' / 'analysis'

CASES = {
    'case_a': {'effects': [], 'seed': 11},
    'case_b': {'effects': [{'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 2.0}}],
               'seed': 12},
    'case_c': {'effects': [{'kind': 'aero_drag', 'parameters': {'c_d': 0.45}}], 'seed': 13},
    'case_d': {'effects': [{'kind': 'yaw_damping', 'parameters': {'c_yaw': 0.5}}], 'seed': 14},
    'case_e': {'effects': [{'kind': 'marker_offset', 'parameters': {'offset_m': [0.03, 0.02]}}],
               'seed': 15},
    'case_f': {'effects': [{'kind': 'force_time_offset', 'parameters': {'dt_s': 0.03}}],
               'seed': 16},
    'case_g': {'effects': [{'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 1.0}}],
               'seed': 17},
    'case_h': {'effects': [{'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 1.5}},
                           {'kind': 'marker_offset', 'parameters': {'offset_m': [0.03, -0.02]}}],
               'seed': 18},
    # Not in the library: a periodic yaw moment at another frequency than the stride's (a slow
    # body sway, 1.0 N m at 1.3 Hz). The earlier case (T leading F_N by 60 deg) was explainable:
    # a force delay of 60 deg / (360 deg * 3.1 Hz) = 54 ms moves the modelled T's phase there
    # (docs/ANALYSIS.md).
    'case_i': {'effects': [], 'seed': 19, 'yaw_disturbance': {'amplitude_Nm': 1.0, 'f_hz': 1.3}},
    # Ground slope 2 deg descending towards world direction 1 rad; trial 5 turns the board's
    # heading through ~40 deg in 6 s, which separates the slope from T_A's mean propulsion.
    'case_j': {'effects': [{'kind': 'ground_slope',
                            'parameters': {'angle_rad': math.radians(2.0), 'direction_rad': 1.0}}],
               'seed': 20},
}


@dataclass(frozen=True)
class DisturbedTorque(SineInputs):
    """Ito's inputs plus a yaw moment ``amplitude_Nm sin(2 pi f_disturbance_hz t)``."""

    amplitude_Nm: float = field(default=0.0, metadata=spec('N m'))
    f_disturbance_hz: float = field(default=1.0, metadata=spec('Hz', 'positive'))

    def __call__(self, t):
        out = super().__call__(t)
        out.torque = out.torque + self.amplitude_Nm * np.sin(2 * np.pi * self.f_disturbance_hz * t)
        return out


def simulate_case(case: dict):
    params = RiderParams.from_config(duration_s=6.0, seed=case['seed'],
                                     effects=[json.dumps(e) for e in case['effects']])
    inputs = None
    if 'yaw_disturbance' in case:
        base = SineInputs.from_trial(params.trial)
        dist = case['yaw_disturbance']
        inputs = DisturbedTorque(**{k: getattr(base, k) for k in base.__dataclass_fields__},
                                 amplitude_Nm=dist['amplitude_Nm'],
                                 f_disturbance_hz=dist['f_hz'])
    return simulate_session(params, inputs=inputs)


@lru_cache(maxsize=None)
def result(name: str):
    from skate_ros.formats import read_session
    return analyze_session(read_session(DATA / f'{name}.c3d'))


def found(name: str) -> dict:
    return {e['kind']: e for e in result(name).to_json()['effects']}


def check_parameter(effect: dict, truth: dict, rel: float = 0.2) -> None:
    for key, value in truth['parameters'].items():
        got = effect['parameters'][key]
        if isinstance(value, list):
            # offsets: the vector within 20 % of its length
            err = math.hypot(got[0] - value[0], got[1] - value[1])
            assert err <= rel * math.hypot(*value), (key, got, value)
        else:
            assert got == pytest.approx(value, rel=rel), (key, got, value)


def test_shipped_cases_are_small_and_complete():
    files = sorted(DATA.glob('case_*.c3d'))
    assert [f.stem for f in files] == sorted(CASES)
    assert sum(f.stat().st_size for f in files) < 3_000_000


def test_clean_session_finds_nothing():
    out = result('case_a').to_json()
    assert out['effects'] == []
    assert out['unexplained'] is False
    assert out['residual_white_before'] is True


@pytest.mark.parametrize('name', ['case_b', 'case_c', 'case_d', 'case_e', 'case_f', 'case_g',
                                  'case_j'])
def test_single_effect_is_found_and_measured(name):
    truth = CASES[name]['effects'][0]
    effects = found(name)
    assert list(effects) == [truth['kind']]
    check_parameter(effects[truth['kind']], truth)
    out = result(name).to_json()
    assert out['unexplained'] is False
    assert out['residual_white_before'] is False and out['residual_white_after'] is True
    # the generalized-force residual falls towards its noise floor (~1.5 N here)
    assert out['error_after']['force_residual_rms_N'] < out['error_before']['force_residual_rms_N']


# Trial 5's T_A in the fit's sign convention: the fit reports F_A >= 0, so T_A's sign follows
# F_A's (Table 1: F_A = -33.8 N, T_A = 3.8 N m).
TRUE_TA_FIT_SIGN = -3.8


@pytest.mark.parametrize('name', ['case_b', 'case_c', 'case_d', 'case_j'])
def test_adding_the_effect_halves_the_travel_error(name):
    """Effects T_A's mean propulsion cannot mimic: the travel error at least halves (measured
    ratios 0.02-0.45, docs/ANALYSIS.md)."""
    out = result(name).to_json()
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


@pytest.mark.parametrize('name', ['case_e', 'case_f', 'case_g'])
def test_effects_travel_cannot_show_are_shown_by_force_and_torque(name):
    """Marker offset, force delay, Coulomb: the model before travels as well as the model after
    (5-6 mm vs 3.5-7.7 mm: T_A absorbs the effect), so the issue's halving criterion does not
    apply (docs/ANALYSIS.md). What the effect changes is the force balance: after, the
    generalized-force residual is at the clean session's level and T_A is right; before, T_A is
    biased by 0.99-3.9 N m to explain the session without the effect."""
    floor = result('case_a').to_json()['error_after']['force_residual_rms_N']
    out = result(name).to_json()
    # the clean case's residual is the noise floor; 10 %: the spread of that floor over seeds
    # 11, 31, 32 (1.53-1.89 N measured)
    assert out['error_after']['force_residual_rms_N'] <= 1.1 * floor
    before = abs(result(name).before.fit.values['T_A_Nm'] - TRUE_TA_FIT_SIGN)
    after = abs(result(name).after.fit.values['T_A_Nm'] - TRUE_TA_FIT_SIGN)
    # the effect must remove most of T_A's bias (measured: 11x-100x smaller)
    assert after <= 0.2 * before


def test_two_effects_at_once_are_both_found():
    effects = found('case_h')
    assert sorted(effects) == sorted(e['kind'] for e in CASES['case_h']['effects'])
    for truth in CASES['case_h']['effects']:
        check_parameter(effects[truth['kind']], truth)
    out = result('case_h').to_json()
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


def test_structure_no_candidate_explains_is_reported_unexplained():
    """A 1.3 Hz yaw moment (not the stride's frequency): no candidate is significant, the work
    residual stays structured, the session is flagged."""
    out = result('case_i').to_json()
    assert out['effects'] == []
    assert out['residual_white_before'] is False
    assert out['unexplained'] is True
    assert out['residual_white_after'] is False


@pytest.mark.parametrize('seed', [31, 32])
def test_clean_session_finds_nothing_on_other_seeds(seed):
    """No false discovery on fresh noise (case_a is seed 11)."""
    out = analyze_session(simulate_case({'effects': [], 'seed': seed}).session).to_json()
    assert out['effects'] == [] and out['unexplained'] is False


def test_json_contract_is_exact():
    out = result('case_b').to_json()
    assert sorted(out) == sorted(['effects', 'error_before', 'error_after',
                                  'residual_white_before', 'residual_white_after', 'unexplained'])
    (effect,) = out['effects']
    assert sorted(effect) == ['kind', 'parameters', 'uncertainty']
    assert sorted(effect['uncertainty']) == sorted(effect['parameters'])
    assert effect['uncertainty']['c_v'] > 0
    json.dumps(out)  # plain types only


MUJOCO_TRUTH = {'f_c': 0.12,      # Crr M g / 2 per wheel (docs/MUJOCO.md)
                'm_w_kg': 0.075}  # J / r^2 = 9.19e-5 kg m^2 / (0.035 m)^2 per wheel


@lru_cache(maxsize=None)
def mujoco_result():
    from skate_ros.formats import read_session
    return analyze_session(read_session(DATA.parent / 'mujoco' / 'trial5.c3d'))


def test_mujoco_session_pins_what_analyze_finds():
    """The independent MuJoCo board (test/data/mujoco, docs/MUJOCO.md): its truth is dry axle
    friction (f_c = 0.12 N per wheel), lateral creep slip of the soft contacts (the largest
    energy sink, 2.1 J of 4.0 J) and wheel spin inertia (0.075 kg per wheel). The loop finds one
    speed-dependent resistance (viscous, tied with aero): a stand-in for axle friction plus creep
    (the library has no slip term). Pinned here, discussed in docs/ANALYSIS.md."""
    res = mujoco_result()
    out = res.to_json()
    assert [e['kind'] for e in out['effects']] == ['rolling_resistance_viscous']
    # measured 0.184 +- 0.011 N s/m on this file; pinned to 3 sigma
    assert out['effects'][0]['parameters']['c_v'] == pytest.approx(0.184, abs=0.03)
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']
    assert out['unexplained'] is False
    # wheel_inertia was a candidate in every round and never significant
    assert all(not r['wheel_inertia']['significant'] for r in res.rounds)


def test_mujoco_axle_friction_and_wheel_inertia_are_consistent_but_unresolved():
    """Fitted jointly with the viscous stand-in, Coulomb and wheel inertia agree with MuJoCo's
    truth within 2 sigma, but 4 s of trial 5 cannot resolve them: sigma(m_w) is about the
    truth itself (the spin energy is 3 % of the board's and changes with it)."""
    idf = mujoco_result().identifier
    fit = idf.fit(('rolling_resistance_coulomb', 'rolling_resistance_viscous', 'wheel_inertia'))
    for name, truth in MUJOCO_TRUTH.items():
        assert abs(fit.values[name] - truth) <= 2.0 * fit.sigma[name], (name, fit.values[name])
    # the honest disagreement: neither is resolved at 2 sigma from zero
    assert fit.values['f_c'] < 2.0 * fit.sigma['f_c']
    assert fit.sigma['m_w_kg'] > 0.5 * MUJOCO_TRUTH['m_w_kg']


def mujoco_truth_compliance(name: str) -> float:
    """MuJoCo's energy-equivalent cornering compliance 1/C_alpha, rad/N: the contact-friction
    energy of the truth book over ``integral sum |s_i| N_i^2 dt``, with N_i from the reduced
    model's equations on the true states (they match MuJoCo's contact forces, test_effects)."""
    from skate_ros.core.caster import BoardParams, no_slip_coefficients
    from skate_ros.core.effects import lateral_wheel_forces
    truth = json.loads((DATA.parent / 'mujoco' / f'{name}.truth.json').read_text())
    s = {k: np.asarray(v, dtype=float) for k, v in truth['series'].items()}
    t, u = s['t_s'], s['u_mps']
    a1, a2 = s['alpha_front_rad'], s['alpha_rear_rad']
    dt = t[1] - t[0]
    board = BoardParams.from_config()
    a, b, da, db = no_slip_coefficients(a1, a2, np.gradient(a1, dt), np.gradient(a2, dt),
                                        board.half_wheelbase_m)
    n1, n2 = lateral_wheel_forces(board, u, np.gradient(u, dt), a1, a2, a, b, da, db,
                                  s['F_N'], s['T_Nm'])
    power = np.abs(u / np.cos(a1)) * n1 ** 2 + np.abs(u / np.cos(a2)) * n2 ** 2
    return truth['energy_J']['contact_friction_dissipated_J'] / np.trapezoid(power, t)


@lru_cache(maxsize=None)
def mujoco_long_result():
    from skate_ros.formats import read_session
    return analyze_session(read_session(DATA.parent / 'mujoco' / 'trial5_10s.c3d'))


def test_mujoco_long_session_pins_what_analyze_finds():
    """10 s of trial 5 (speed 0 -> 3.7 m/s): the loop adds aero_drag then viscous, a
    misattribution (MuJoCo has no drag): the creep slip grows with the lateral forces, which
    grow with u^2, and the work residual prefers c_d |u|^3 to the cornering-stiffness law
    (LR 1393 vs 1216; MuJoCo's creep is closer to a slip *velocity* than a slip angle
    proportional to the force, docs/ANALYSIS.md). Pinned, with cornering_compliance
    significant in round 1 but not the winner."""
    res = mujoco_long_result()
    out = res.to_json()
    assert [e['kind'] for e in out['effects']] == ['aero_drag', 'rolling_resistance_viscous']
    first = res.rounds[0]
    assert first['cornering_compliance']['significant']
    assert first['aero_drag']['delta_bic'] > first['cornering_compliance']['delta_bic']
    # measured c_d 0.103 +- 0.0055 kg/m; pinned to 3 sigma
    assert out['effects'][0]['parameters']['c_d'] == pytest.approx(0.103, abs=0.017)
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


@pytest.mark.parametrize('name', ['trial5', 'trial5_10s'])
def test_mujoco_cornering_compliance_matches_the_creep_energy(name):
    """Fitted alone, cornering_compliance recovers MuJoCo's energy-equivalent C_alpha (3716 and
    5858 N/rad on the 4 s and 10 s sessions; fitted 3925 and 6341: +6 %, +8 %). 20 %: the fit
    also pays the axle and steering friction and the unbooked integrator loss the truth
    ratio leaves out (1.4 J of 4.0 J in 4 s), and the truth itself moves by 58 % between the
    sessions (the law is not exact), so only the right size is claimed. On the long session its
    forward simulation beats the loop's aero + viscous model (position 17.5 vs 30.8 mm)."""
    res = mujoco_result() if name == 'trial5' else mujoco_long_result()
    idf = res.identifier
    fit = idf.fit(('cornering_compliance',))
    params, sigma = fit.effect_parameters('cornering_compliance')
    truth = 1.0 / mujoco_truth_compliance(name)
    assert params['C_alpha_N_per_rad'] == pytest.approx(truth, rel=0.2)
    assert sigma['C_alpha_N_per_rad'] < 0.1 * params['C_alpha_N_per_rad']  # resolved
    if name == 'trial5_10s':
        from skate_ros.core.analysis import SelectionParams, _report
        rep = _report(idf, fit, SelectionParams.from_config())
        assert rep.errors['position_rms_m'] < res.after.errors['position_rms_m']
        assert rep.errors['position_rms_m'] < 0.1 * res.before.errors['position_rms_m']
