"""The rider who is not a metronome (core/board/realism.py): its statistics are the ones
configured, it is seeded, and the preset ``none`` is the paper's sinusoids exactly."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from skate_ros.core.board.caster import SineInputs
from skate_ros.core.board.realism import RealismParams, RealisticInputs, dropout_mask
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.errors import ParameterError


def _rider(**over) -> RealismParams:
    return dataclasses.replace(RealismParams.preset('none'), **over)


def test_preset_none_is_the_metronome_and_gives_the_same_session():
    assert RealismParams.preset('none').is_metronome
    a = simulate_session(RiderParams.from_config(trial=3, duration_s=2.0))
    b = simulate_session(RiderParams.from_config(trial=3, duration_s=2.0, rider='none'))
    assert isinstance(b.inputs, SineInputs)
    # the same code path and draws: equal far below the 0.5 mm marker noise
    np.testing.assert_allclose(a.session.markers, b.session.markers, rtol=0, atol=1e-12)


def test_a_realistic_session_is_seeded():
    p = RiderParams.from_config(trial=5, duration_s=3.0, rider='strong', seed=4)
    a, b = simulate_session(p), simulate_session(p)
    np.testing.assert_allclose(a.session.markers, b.session.markers, rtol=0, atol=1e-12,
                               equal_nan=True)
    c = simulate_session(dataclasses.replace(p, seed=5))
    # another seed, another wander: the wheel angles differ by degrees, not by rounding
    diff = np.abs(a.truth.inputs.alpha1 - c.truth.inputs.alpha1)
    assert np.max(diff) > math.radians(1.0)
    assert 'rider' in a.truth_dict() and a.truth_dict()['rider']['preset'] == 'strong'


def test_phase_wander_is_a_random_walk_of_the_configured_rate():
    rate = 30.0
    inp = RealisticInputs(SineInputs.from_trial(5), _rider(phase_wander_deg_per_sqrt_s=rate,
                                                           wander_knot_s=0.35), 2000.0, 1)
    t = np.arange(0.0, 2000.0, 1.0)
    steps = np.degrees(np.diff(inp.wander(t)))
    # 1999 one-second increments: the sd of their sd is 1/sqrt(2 n) = 1.6 %; 4 of it is 6.3 %,
    # plus the spline's smoothing of increments over 1 s (0.35 s knots, < 2 %)
    assert np.std(steps) == pytest.approx(rate, rel=0.085)
    assert abs(np.mean(steps)) < 4.0 * rate / math.sqrt(len(steps))


def test_amplitude_modulation_and_its_rate_of_change():
    base = SineInputs.from_trial(2)
    inp = RealisticInputs(base, _rider(am_depth=0.2, am_rate_hz=0.3), 20.0, 2)
    t = np.linspace(0.0, 20.0, 20001)
    g, dg = inp.envelope(t)
    assert g.max() == pytest.approx(1.2, abs=1e-4) and g.min() == pytest.approx(0.8, abs=1e-4)
    # the inputs' rates are the derivatives of the inputs (the board's dynamics use them):
    # central differences at 1 ms are exact to O(dt^2 w^3 A) ~ 1e-5 rad/s here
    s = inp(t)
    num = np.gradient(s.alpha1, t)
    np.testing.assert_allclose(s.dalpha1[1:-1], num[1:-1], rtol=0, atol=2e-3)


def test_row_over_a_window_of_a_modulated_rider():
    base = SineInputs.from_trial(4)
    inp = RealisticInputs(base, _rider(am_depth=0.1, am_rate_hz=0.25), 10.0, 3)
    row = inp.row_over(4.0, 6.0)
    assert row[0] == pytest.approx(base.f_hz, rel=1e-9)   # no wander, no drift
    t = np.linspace(4.0, 6.0, 400)
    assert row[4] == pytest.approx(base.A1_rad * np.mean(inp.envelope(t)[0]), rel=1e-9)
    # relative phases are the nominal ones whatever the wander
    wander = RealisticInputs(base, _rider(phase_wander_deg_per_sqrt_s=30.0), 10.0, 3)
    r = wander.row_over(7.0, 9.0)
    assert r[2] - r[1] == pytest.approx(base.phi2_rad - base.phi1_rad, abs=1e-12)


def test_dropout_bursts_hide_one_marker_for_the_configured_lengths():
    p = _rider(dropout_rate_hz=0.3, dropout_min_s=0.2, dropout_max_s=0.5)
    t = np.arange(0.0, 600.0, 1.0 / 120.0)
    hidden = dropout_mask(t, 3, p, 7)
    assert not np.any(hidden.sum(axis=1) > 1)   # one marker at a time
    # a renewal process: hidden share = mean length / (1/rate + mean length) = 0.095; about
    # 170 bursts, so the share's sd is ~8 %: 25 % is 3 of it
    share = hidden.any(axis=1).mean()
    assert share == pytest.approx(0.35 / (1.0 / 0.3 + 0.35), rel=0.25)
    assert not dropout_mask(t, 3, RealismParams.preset('none'), 7).any()


@pytest.mark.parametrize('over, match', [({'am_depth': 1.0}, 'am_depth'),
                                         ({'stride_amplitude_sd': 0.5}, 'stride_amplitude_sd'),
                                         ({'dropout_min_s': 0.5, 'dropout_max_s': 0.2},
                                          'dropout_max_s')])
def test_a_rider_out_of_range_is_refused_by_name(over, match):
    with pytest.raises(ParameterError, match=match):
        _rider(**over).validate('rider')


def test_an_unknown_preset_is_refused_with_the_ones_there_are():
    with pytest.raises(ParameterError, match='realistic'):
        RealismParams.preset('wobbly')
