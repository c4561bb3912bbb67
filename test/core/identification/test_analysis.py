"""The residual loop on sessions with effects it is not told about (test/data/analysis/case_*.c3d).

The truth of each shipped case lives only here (``CASES``); ``make_cases.py`` imports it to
regenerate the files. Sizes as a lab would meet them (c_v 1-3 N s/m, f_c ~1 N, c_d 0.3-0.6 kg/m, c_yaw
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

from skate_ros.core.identification.analysis import CANDIDATE_KINDS, analyze_session
from skate_ros.core.board.caster import SineInputs
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.params import spec

DATA = Path(__file__).resolve().parents[2] / 'data' / 'analysis'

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
    # the model's error is its floor: the same fit on noise alone (bootstrap of 3 sessions);
    # 20 %: the RMS of ~700 frames varies by a few per cent, the bootstrap mean of 3 by less
    for key in ('travel_rms_m', 'position_rms_m', 'yaw_rms_rad'):
        assert out['error_after'][key] <= 1.2 * out['floor'][key], key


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
    # the generalized-force residual (a diagnostic from differentiated data, not in the score)
    # falls towards its noise floor (~1.5 N here)
    assert out['error_after']['force_residual_rms_N'] < out['error_before']['force_residual_rms_N']


@pytest.mark.parametrize('name', ['case_b', 'case_c', 'case_d', 'case_e', 'case_f', 'case_g',
                                  'case_h', 'case_j'])
def test_model_after_is_at_the_floor(name):
    """Before and after are the same whole-session fit without and with the effect; after, the
    trajectory error is the floor (the fitted model on noise alone). 20 %: see the clean case."""
    out = result(name).to_json()
    for key in ('travel_rms_m', 'position_rms_m', 'yaw_rms_rad'):
        assert out['error_after'][key] <= 1.2 * out['floor'][key], key


# Trial 5's T_A in the fit's sign convention: the fit reports F_A >= 0, so T_A's sign follows
# F_A's (Table 1: F_A = -33.8 N, T_A = 3.8 N m).
TRUE_TA_FIT_SIGN = -3.8


@pytest.mark.parametrize('name', ['case_b', 'case_c', 'case_d', 'case_j'])
def test_adding_the_effect_halves_the_travel_error(name):
    """Effects T_A's mean propulsion cannot mimic: the travel error at least halves."""
    out = result(name).to_json()
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


@pytest.mark.parametrize('name', ['case_e', 'case_f', 'case_g'])
def test_effects_the_trajectory_hides_are_found_by_the_likelihood(name):
    """Marker offset, force delay, Coulomb: the inputs and T_A absorb them in the trajectory
    (Coulomb: before 0.5 mm, at the floor), so the travel cannot halve; the likelihood ratio
    still finds them, and with the effect T_A is right: within 4 sigma of the truth, while
    before it is not (measured 6.7 sigma off on case_e, more on f and g)."""
    res = result(name)
    before, after = res.before.fit, res.after.fit
    assert abs(after.values['T_A_Nm'] - TRUE_TA_FIT_SIGN) <= 4 * after.sigma['T_A_Nm']
    assert abs(before.values['T_A_Nm'] - TRUE_TA_FIT_SIGN) > 4 * before.sigma['T_A_Nm']
    first = res.rounds[0]['candidates'][CASES[name]['effects'][0]['kind']]
    assert first['significant'] and first['lr'] > 100.0


def test_two_effects_at_once_are_both_found():
    effects = found('case_h')
    assert sorted(effects) == sorted(e['kind'] for e in CASES['case_h']['effects'])
    for truth in CASES['case_h']['effects']:
        check_parameter(effects[truth['kind']], truth)
    out = result('case_h').to_json()
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


def test_structure_no_candidate_explains_is_reported_unexplained():
    """A 1.3 Hz yaw moment (not the stride's frequency): no candidate is significant, the
    output-error residual stays structured, the session is flagged."""
    out = result('case_i').to_json()
    assert out['effects'] == []
    assert out['residual_white_before'] is False
    assert out['unexplained'] is True
    assert out['residual_white_after'] is False


@pytest.mark.parametrize('seed', [31])
def test_clean_session_finds_nothing_on_other_seeds(seed):
    """No false discovery on fresh noise (case_a is seed 11)."""
    out = analyze_session(simulate_case({'effects': [], 'seed': seed}).session).to_json()
    assert out['effects'] == [] and out['unexplained'] is False


def test_each_round_tests_at_the_family_wise_level():
    """Each round tests its n candidates at significance_level / n (Bonferroni). Seed 1 with a
    viscous resistance just under what the session can detect (c_v 2.4e-4, `detectable` says
    2.6e-4): its likelihood-ratio p-value (measured 3.6e-4) lies between the family-wise level
    and the unadjusted one, so it is not a discovery; at the unadjusted level it would be."""
    from skate_ros.core.identification.analysis import SelectionParams
    sel = SelectionParams.from_config()
    case = {'effects': [{'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 2.4e-4}}],
            'seed': 1}
    res = analyze_session(simulate_case(case).session)
    first = res.rounds[0]['candidates']
    viscous = first['rolling_resistance_viscous']
    family_level = sel.significance_level / len(first)
    assert family_level <= viscous['p_value'] < sel.significance_level, \
        'the case no longer falls between the two levels: it does not probe the rule'
    assert not viscous['significant'] and res.to_json()['effects'] == []


def test_json_contract_is_exact():
    out = result('case_b').to_json()
    assert sorted(out) == sorted(['effects', 'error_before', 'error_after',
                                  'residual_white_before', 'residual_white_after', 'unexplained',
                                  'detectable', 'floor', 'ambiguous', 'rounds'])
    (effect,) = out['effects']
    assert sorted(effect) == ['implausible', 'kind', 'parameters', 'status', 'uncertainty']
    assert effect['status'] == 'found' and effect['implausible'] == {}
    # the forward rounds, then the backward check that keeps the one effect
    steps = [r['step'] for r in out['rounds']]
    assert steps == ['forward'] * (len(steps) - 1) + ['backward']
    assert out['rounds'][0]['added'] == 'rolling_resistance_viscous'
    assert out['rounds'][-1]['removed'] is None
    assert out['rounds'][-1]['candidates']['rolling_resistance_viscous']['significant'] is True
    assert sorted(effect['uncertainty']) == sorted(effect['parameters'])
    assert effect['uncertainty']['c_v'] > 0
    assert sorted(out['detectable']) == sorted(CANDIDATE_KINDS)
    assert out['detectable']['rolling_resistance_viscous']['c_v'] > 0
    assert sorted(out['detectable']['ground_slope']) == ['angle_x_rad', 'angle_y_rad']
    assert sorted(out['floor']) == sorted(['travel_rms_m', 'lateral_rms_m', 'position_rms_m',
                                           'yaw_rms_rad', 'force_channel_rms_N'])
    json.dumps(out)  # plain types only


def test_detectable_is_what_the_session_could_see():
    """The clean session's detectable sizes: a viscous resistance far below the shipped
    case's 2.0 N s/m, a slope far below case_j's 2 deg; a Coulomb resistance, which T_A's mean
    propulsion nearly mimics, far less detectable than its own unit would suggest (> 0.05 N)."""
    det = result('case_a').to_json()['detectable']
    assert 0 < det['rolling_resistance_viscous']['c_v'] < 0.05
    assert 0 < det['ground_slope']['angle_x_rad'] < 0.1 * math.radians(2.0)
    assert det['rolling_resistance_coulomb']['f_c'] > 0.05


MUJOCO = DATA.parent / 'mujoco'
# The truth's own uncertainty as a contact_lag: the energy book leaves the integrator's O(dt)
# share unbooked (1.37 J of 34.1 J contact friction on 10 s, 0.10 of 2.86 J on 4 s: ~4 %).
LAG_TRUTH_REL = 0.04
# The coast-down fixes the axle friction only through the deceleration it gives the mass
# M + 2 J/r^2 (f_c = decel (M + 2 m_w) / 2); the wheels' share 2 m_w / (M + 2 m_w) = 3 % of
# that mass is what the session's m_w may take up or leave out (wheel_inertia absent, or
# standing in also for the casters' steering inertia, which the library lacks).
COULOMB_MASS_REL = 0.03


def mujoco_axle_friction(name: str) -> float:
    """MuJoCo's axle friction as the reduced model's f_c per wheel, N: Crr M g / 2 (its axle
    torque is Crr (M g / 2) r: docs/MUJOCO.md), from the truth JSON."""
    from skate_ros.core.board.effects import GRAVITY_MPS2
    truth = json.loads((MUJOCO / f'{name}.truth.json').read_text())
    return (truth['mujoco']['contact']['rolling_resistance'] * truth['board']['mass_kg']
            * GRAVITY_MPS2 / 2.0)


@lru_cache(maxsize=None)
def mujoco_result(name: str):
    from skate_ros.formats import read_session
    return analyze_session(read_session(MUJOCO / f'{name}.c3d'))


def mujoco_truth_lag(name: str) -> float:
    """MuJoCo's energy-equivalent contact lag, s: the contact-friction energy of the truth book
    over ``integral sum N_i s_i Omega_i dt``, with N_i from the reduced model's equations on the
    true states (they match MuJoCo's contact forces, test_effects) and Omega_i = omega +
    dalpha_i/dt the wheels' true turning rates."""
    from skate_ros.core.board.caster import BoardParams, no_slip_coefficients
    from skate_ros.core.board.effects import lateral_wheel_forces
    truth = json.loads((MUJOCO / f'{name}.truth.json').read_text())
    s = {k: np.asarray(v, dtype=float) for k, v in truth['series'].items()}
    t, u = s['t_s'], s['u_mps']
    a1, a2 = s['alpha_front_rad'], s['alpha_rear_rad']
    dt = t[1] - t[0]
    da1, da2 = np.gradient(a1, dt), np.gradient(a2, dt)
    board = BoardParams.from_config()
    a, b, da, db = no_slip_coefficients(a1, a2, da1, da2, board.half_wheelbase_m)
    n1, n2 = lateral_wheel_forces(board, u, np.gradient(u, dt), a1, a2, a, b, da, db,
                                  s['F_N'], s['T_Nm'])
    omega = s['omega_radps']
    power = (n1 * u / np.cos(a1) * (omega + da1) + n2 * u / np.cos(a2) * (omega + da2))
    return truth['energy_J']['contact_friction_dissipated_J'] / np.trapezoid(power, t)


def mujoco_slip_lag(name: str) -> float:
    """MuJoCo's kinematic contact lag, s: the least-squares tau of the true lateral slip
    velocities against ``-tau s_i Omega_i`` over |u| > 0.3 m/s, both wheels (docs/MUJOCO.md:
    2.32 ms on the coast session)."""
    truth = json.loads((MUJOCO / f'{name}.truth.json').read_text())
    s = {k: np.asarray(v, dtype=float) for k, v in truth['series'].items()}
    t, u, omega = s['t_s'], s['u_mps'], s['omega_radps']
    moving = np.abs(u) > 0.3
    x, y = [], []
    for wheel in ('front', 'rear'):
        alpha = s[f'alpha_{wheel}_rad']
        x.append((-u / np.cos(alpha) * (omega + np.gradient(alpha, t)))[moving])
        y.append(s[f'slip_lat_{wheel}_mps'][moving])
    x, y = np.concatenate(x), np.concatenate(y)
    return float(x @ y / (x @ x))


def check_lag(value: float, sigma: float, name: str) -> None:
    """The fitted lag against the truth. MuJoCo's contact is not exactly one time constant: its
    slip velocities give tau = 2.32 ms (mujoco_slip_lag), its dissipated energy 2.10 ms
    (mujoco_truth_lag). With the lagged kinematics the model's one tau is fitted to both (the
    markers see the velocity directions, the travel the dissipation), so it must lie between
    the two, widened by 3 sigma of the fit and the energy book's own 4 %."""
    lo, hi = sorted((mujoco_truth_lag(name), mujoco_slip_lag(name)))
    assert (lo * (1.0 - LAG_TRUTH_REL) - 3.0 * sigma <= value
            <= hi * (1.0 + LAG_TRUTH_REL) + 3.0 * sigma), (value, sigma, lo, hi)


def test_mujoco_contact_velocity_directions_are_the_headings_lagged_by_tau_omega():
    """The kinematics of contact_lag (effects.lag_kinematics) on MuJoCo's truth: each wheel's
    contact velocity direction relative to the board, atan2(v +- d omega, u), is a sinusoid
    (the servo-tracked heading, delayed) minus tau omega, omega the board's yaw rate. With the
    energy-equivalent tau the sinusoid fits it to within the servos' own tracking error (the
    truth's steering_error_max: the heading itself is a sinusoid to that); without the
    tau omega term it does not (the yaw rate grows with the speed, 0 -> 3.7 m/s)."""
    from scipy.optimize import least_squares
    truth = json.loads((MUJOCO / 'trial5_coast.truth.json').read_text())
    s = {k: np.asarray(v, dtype=float) for k, v in truth['series'].items()}
    t, u, v, omega = s['t_s'], s['u_mps'], s['v_mps'], s['omega_radps']
    d = truth['board']['half_wheelbase_m']
    f = truth['table1_row']['f_hz']
    driven = (t > 0.3) & (t < truth['release']['release_s'])   # u > 0.1 m/s, sinusoidal inputs
    tau = mujoco_truth_lag('trial5_coast')

    def misfit(direction):
        def r(x):
            return x[0] * np.sin(2 * np.pi * x[2] * t[driven] + x[1]) - direction[driven]
        return math.sqrt(np.mean(least_squares(r, [0.4, 0.0, f]).fun ** 2))

    for sign, wheel in ((1.0, 'front'), (-1.0, 'rear')):
        direction = np.arctan2(v + sign * d * omega, u)
        bound = truth['contact_summary'][wheel]['steering_error_max_rad']
        assert misfit(direction + tau * omega) <= bound, wheel
        assert misfit(direction) > bound, wheel


# The whole-session analysis of MuJoCo's 10-13 s sessions takes minutes on this machine:
# `-m slow` runs them (docs/TESTING.md); the test command runs the 4 s session.
@pytest.mark.slow
@pytest.mark.timeout(1200)  # four rounds, the significant candidates iterated to convergence
def test_mujoco_coast_down_session_finds_the_contact_lag_and_the_axle_friction():
    """test/data/mujoco/trial5_coast (10 s of trial 5, inputs released, 3 s coasting): MuJoCo's
    own extra effects are found, no air drag. The lateral slip of its soft contacts follows the
    wheels' turning (velocity direction ~2 ms behind the heading: docs/MUJOCO.md), which is
    contact_lag, and the axle's dry friction is rolling_resistance_coulomb within 3 sigma plus
    the wheels' 3 % share of the decelerated mass (COULOMB_MASS_REL) of Crr M g / 2. The coast-down is what rejects drag: c_d |u|^3 would decelerate the coasting
    board, which only the axle friction does."""
    out = mujoco_result('trial5_coast').to_json()
    effects = {e['kind']: e for e in out['effects']}
    assert {'contact_lag', 'rolling_resistance_coulomb'} <= set(effects)
    assert 'aero_drag' not in effects
    lag = effects['contact_lag']
    check_lag(lag['parameters']['tau_s'], lag['uncertainty']['tau_s'], 'trial5_coast')
    coulomb = effects['rolling_resistance_coulomb']
    f_c, sigma = coulomb['parameters']['f_c'], coulomb['uncertainty']['f_c']
    truth = mujoco_axle_friction('trial5_coast')
    assert abs(f_c - truth) <= 3.0 * sigma + COULOMB_MASS_REL * truth, (f_c, sigma, truth)
    before, after = out['error_before'], out['error_after']
    for key in ('travel_rms_m', 'position_rms_m', 'yaw_rms_rad'):
        assert after[key] <= 0.2 * before[key], key


@pytest.mark.slow
@pytest.mark.timeout(1200)  # runs the coast-down analysis when it is not cached
def test_mujoco_coast_down_release_is_found_in_the_inputs():
    """The rider lets go at 10 s over 0.3 s (truth JSON); the sinusoid fit finds both from the
    markers and the force (measured 10.002 s, 0.298 s; 1-sigma 3.6 and 6.9 ms: 5 sigma)."""
    sines = mujoco_result('trial5_coast').identifier.sines
    release = json.loads((MUJOCO / 'trial5_coast.truth.json').read_text())['release']
    assert sines.inputs.release_s == pytest.approx(release['release_s'],
                                                   abs=5 * sines.sigma['release_s'])
    assert sines.inputs.ramp_s == pytest.approx(release['ramp_s'], abs=5 * sines.sigma['ramp_s'])


def test_mujoco_short_session_finds_the_contact_lag():
    """4 s of trial 5 (speed < 2.0 m/s): the whole-session likelihood selects contact_lag alone
    (round-1 LR 13855 against viscous 13232, yaw damping 13203, drag 12366; the local
    regression could not tell them apart), and the model after is at its floor and white.
    Its tau (measured 2.164 +- 0.005 ms) lies between MuJoCo's energy-equivalent (2.13 ms) and
    slip-velocity (2.36 ms) lags, as check_lag requires."""
    res = mujoco_result('trial5')
    out = res.to_json()
    assert [e['kind'] for e in out['effects']] == ['contact_lag']
    assert out['unexplained'] is False
    lag = out['effects'][0]
    check_lag(lag['parameters']['tau_s'], lag['uncertainty']['tau_s'], 'trial5')
    for key in ('travel_rms_m', 'position_rms_m', 'yaw_rms_rad'):
        assert out['error_after'][key] <= 1.2 * out['floor'][key], key
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


@pytest.mark.slow
def test_mujoco_long_session_finds_the_contact_lag_not_drag():
    """10 s of trial 5 without the coast-down (speed 0 -> 3.6 m/s, from rest): contact_lag, no
    drag, and the axle's dry friction as rolling_resistance_coulomb within 3 sigma plus the
    wheels' share of the mass (as on the coast-down; measured 0.172 +- 0.043 N against 0.1226).
    Without a coast-down a constant force against the travel is nearly a slope along it, so
    the two may be reported as not distinguishable, never the slope alone."""
    out = mujoco_result('trial5_10s').to_json()
    kinds = [e['kind'] for e in out['effects']]
    assert kinds[0] == 'contact_lag' and 'aero_drag' not in kinds
    assert 'rolling_resistance_coulomb' in kinds and 'ground_slope' not in kinds
    coulomb = next(e for e in out['effects'] if e['kind'] == 'rolling_resistance_coulomb')
    f_c, sigma = coulomb['parameters']['f_c'], coulomb['uncertainty']['f_c']
    truth = mujoco_axle_friction('trial5_10s')
    assert abs(f_c - truth) <= 3.0 * sigma + COULOMB_MASS_REL * truth, (f_c, sigma, truth)
    for key in ('travel_rms_m', 'position_rms_m', 'yaw_rms_rad'):
        assert out['error_after'][key] <= 0.2 * out['error_before'][key], key


def test_readme_worked_example_is_case_b_as_printed():
    """The README's headline row for `analyze` on case_b.c3d: the effect and c_v +/- 1-sigma
    as printed (at their printed precision)."""
    import re
    readme = (Path(__file__).resolve().parents[3] / 'README.md').read_text(encoding='utf-8')
    row = next(ln for ln in readme.splitlines() if ln.startswith('| `analyze` on `case_b.c3d`'))
    kind = re.search(r'`(\w+)`, ([\d.]+) \+/- ([\d.]+) N s/m', row)
    assert kind, row
    effects = result('case_b').to_json()['effects']
    assert [e['kind'] for e in effects] == [kind.group(1)]
    for key, printed in (('parameters', kind.group(2)), ('uncertainty', kind.group(3))):
        decimals = len(printed.split('.')[1])
        # within half a unit of the last printed digit (a bound, not the formatted text: the
        # fit's last bits depend on the CPU's kernels)
        assert abs(effects[0][key]['c_v'] - float(printed)) <= 0.5 * 10.0 ** -decimals, printed


@pytest.mark.parametrize('name', ['case_b', 'case_c', 'case_d', 'case_e', 'case_f', 'case_g',
                                  'case_h', 'case_j'])
def test_shipped_effects_are_findings_inside_their_physical_range(name):
    """The shipped truths are sizes a lab meets (module docstring), inside the ranges of
    config/analysis.yaml: nothing is flagged, and a white residual makes them findings."""
    for effect in result(name).to_json()['effects']:
        assert effect['status'] == 'found'
        assert effect['implausible'] == {}, effect


def test_a_value_outside_its_physical_range_is_flagged_beside_it():
    """case_j's 2 deg slope against a range that ends at 1 deg: flagged in the JSON (with the
    range) and in the text, beside the value; its direction has no range and is not flagged."""
    from dataclasses import replace
    from skate_ros.core.identification.analysis import summary_lines
    from skate_ros.core.identification.findings import PlausibleRanges
    narrow = replace(PlausibleRanges.from_config(), angle_rad=(0.0, math.radians(1.0)))
    res = replace(result('case_j'), plausible=narrow)
    (effect,) = res.to_json()['effects']
    assert effect['implausible'] == {'angle_rad': [0.0, pytest.approx(math.radians(1.0))]}
    (line,) = [ln for ln in summary_lines(res) if ln.startswith('effect ground_slope')]
    angle, direction = line.split('direction_rad')
    assert 'IMPLAUSIBLE' in angle and 'IMPLAUSIBLE' not in direction


def test_effects_of_a_structured_residual_are_partial(tmp_path):
    """case_i (a 1.3 Hz yaw moment, no candidate): at a looser family-wise level (0.05) its
    best candidate (a ground slope) is added, but the residual stays structured, so the effect
    is reported partial in the JSON, the text and the report, not as a finding."""
    import yaml
    from skate_ros.cli.report import write_report
    from skate_ros.core.identification.analysis import summary_lines
    from skate_ros.core.params import config_path
    from skate_ros.formats import read_session
    raw = yaml.safe_load(config_path('analysis.yaml').read_text())
    raw['/**']['ros__parameters']['selection']['significance_level'] = 0.05
    config = tmp_path / 'loose.yaml'
    config.write_text(yaml.safe_dump(raw))
    res = analyze_session(read_session(DATA / 'case_i.c3d'), config=str(config))
    out = res.to_json()
    assert out['unexplained'] is True and out['effects'], 'nothing added: no partial fit to mark'
    assert all(e['status'] == 'partial' for e in out['effects'])
    text = summary_lines(res)
    assert all(not ln.startswith('effect ') for ln in text)
    assert any(ln.startswith('partial effect ') for ln in text)
    write_report(res, tmp_path / 'report', config=str(config))
    summary = (tmp_path / 'report' / 'summary.md').read_text()
    assert '- partial effect ' in summary and '- effect ' not in summary


def test_backward_check_removes_an_effect_the_final_model_does_not_need():
    """case_b (viscous only) with a force delay forced into the model beside the viscous law:
    dropped from the model, the delay's likelihood ratio is far below the level (it was not
    significant in round 2 either), so the check removes it, reports the removal and keeps
    the viscous law, which still earns its place."""
    from skate_ros.core.identification.analysis import (SelectionParams, WholeSession,
                                                        backward_check)
    from skate_ros.core.identification.identify import Identifier
    from skate_ros.formats import read_session
    sel = SelectionParams.from_config()
    ws = WholeSession(Identifier(read_session(DATA / 'case_b.c3d')), sel, lambda _m: None)
    viscous = ws.polish(ws(('rolling_resistance_viscous',), ws.polish(ws(()))))
    both = ws.polish(ws(('force_time_offset', 'rolling_resistance_viscous'), viscous))
    rounds = []
    final = backward_check(ws, both, sel, rounds)
    assert final.kinds == ('rolling_resistance_viscous',)
    assert [r['removed'] for r in rounds] == ['force_time_offset', None]
    first = rounds[0]
    assert first['step'] == 'backward'
    assert first['level'] == pytest.approx(sel.significance_level / (len(CANDIDATE_KINDS) - 1))
    assert not first['candidates']['force_time_offset']['significant']
    assert first['candidates']['rolling_resistance_viscous']['lr'] > 1000.0


def test_a_ranked_candidate_stops_iterating_only_where_it_could_not_have_been_chosen():
    """case_g (Coulomb 1 N): round 1 has three significant candidates; the two that cannot come
    within distinguishable_lr of Coulomb's penalised LR stop iterating (their entries say
    converged false) and the choice is Coulomb's. Each of them, iterated to convergence on the
    same null, stays that far below: stopping changed no decision."""
    from skate_ros.core.identification import likelihood as lk
    from skate_ros.core.identification.analysis import SelectionParams, WholeSession
    sel = SelectionParams.from_config()
    first = result('case_g').rounds[0]
    best = first['candidates'][first['added']]
    assert first['added'] == 'rolling_resistance_coulomb' and best['converged']
    stopped = [k for k, e in first['candidates'].items()
               if e['significant'] and not e['converged']]
    assert stopped, 'no candidate stopped early: the round iterated every one to convergence'
    ws = WholeSession(result('case_g').identifier, sel, lambda _m: None)
    null = ws.polish(ws.polish(ws(())))  # the round's null, as analyze_session reaches it
    for kind in stopped:
        assert first['candidates'][kind]['penalised'] < best['penalised'] - sel.distinguishable_lr
        converged = ws.polish(ws((kind,), null))
        penalised = lk.likelihood_ratio(null, converged) - 2 * len(lk.kind_names(kind))
        assert penalised < best['penalised'] - sel.distinguishable_lr, (kind, penalised)
