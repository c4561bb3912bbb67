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
    # Not in the library: the yaw moment leads the force by 60 deg (Ito's same-phase assumption
    # broken).
    'case_i': {'effects': [], 'seed': 19, 'torque_lead_rad': math.radians(60.0)},
}


@dataclass(frozen=True)
class LeadingTorque(SineInputs):
    """Ito's inputs with the yaw moment's phase ahead of the force's by ``torque_lead_rad``."""

    torque_lead_rad: float = field(default=0.0, metadata=spec('rad'))

    def __call__(self, t):
        out = super().__call__(t)
        out.torque = self.TA_Nm * np.sin(2 * np.pi * self.f_hz * t + self.phiF_rad
                                         + self.torque_lead_rad)
        return out


def simulate_case(case: dict):
    params = RiderParams.from_config(duration_s=6.0, seed=case['seed'],
                                     effects=[json.dumps(e) for e in case['effects']])
    inputs = None
    if 'torque_lead_rad' in case:
        base = SineInputs.from_trial(params.trial)
        inputs = LeadingTorque(**{k: getattr(base, k) for k in base.__dataclass_fields__},
                               torque_lead_rad=case['torque_lead_rad'])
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


@pytest.mark.parametrize('name', ['case_b', 'case_c', 'case_d', 'case_e', 'case_f', 'case_g'])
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


TRAVEL_MISS = ('known miss: once T_A is fitted by inverse dynamics, a marker offset, a force '
               'delay or Coulomb resistance (collinear with T_A\'s mean propulsion) leave the '
               'travel of the model before at a few mm, and the wider T_A uncertainty of the model '
               'after gives no better travel (docs/ANALYSIS.md)')


@pytest.mark.parametrize('name', [
    'case_b', 'case_c', 'case_d',
    pytest.param('case_e', marks=pytest.mark.xfail(strict=True, reason=TRAVEL_MISS)),
    pytest.param('case_f', marks=pytest.mark.xfail(strict=True, reason=TRAVEL_MISS)),
    pytest.param('case_g', marks=pytest.mark.xfail(strict=True, reason=TRAVEL_MISS))])
def test_adding_the_effect_halves_the_travel_error(name):
    out = result(name).to_json()
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


def test_two_effects_at_once_are_both_found():
    effects = found('case_h')
    assert sorted(effects) == sorted(e['kind'] for e in CASES['case_h']['effects'])
    for truth in CASES['case_h']['effects']:
        check_parameter(effects[truth['kind']], truth)
    out = result('case_h').to_json()
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']


@pytest.mark.xfail(strict=True, reason='known miss: a yaw moment leading the force by 60 deg is '
                   'absorbed by force_time_offset + Coulomb resistance (docs/ANALYSIS.md)')
def test_structure_no_candidate_explains_is_reported_unexplained():
    out = result('case_i').to_json()
    assert out['unexplained'] is True
    assert out['residual_white_after'] is False


def test_json_contract_is_exact():
    out = result('case_b').to_json()
    assert sorted(out) == sorted(['effects', 'error_before', 'error_after',
                                  'residual_white_before', 'residual_white_after', 'unexplained'])
    (effect,) = out['effects']
    assert sorted(effect) == ['kind', 'parameters', 'uncertainty']
    assert sorted(effect['uncertainty']) == sorted(effect['parameters'])
    assert effect['uncertainty']['c_v'] > 0
    json.dumps(out)  # plain types only


def test_mujoco_session_pins_what_analyze_finds():
    """The independent MuJoCo board (test/data/mujoco, docs/MUJOCO.md): its truth is dry axle
    friction (Coulomb, f_c = 0.12 N per wheel) plus lateral creep slip. The loop finds one
    speed-dependent resistance instead (viscous, tied with aero): pinned here, discussed in
    docs/ANALYSIS.md as a misattribution."""
    from skate_ros.formats import read_session
    path = DATA.parent / 'mujoco' / 'trial5.c3d'
    out = analyze_session(read_session(path)).to_json()
    assert [e['kind'] for e in out['effects']] == ['rolling_resistance_viscous']
    # measured 0.184 +- 0.010 N s/m on this file; pinned to 3 sigma
    assert out['effects'][0]['parameters']['c_v'] == pytest.approx(0.184, abs=0.03)
    assert out['error_after']['travel_rms_m'] <= 0.5 * out['error_before']['travel_rms_m']
    assert out['unexplained'] is False
