"""The simulated rider: markers where the model says, noise, gaps, drops and measurement effects."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from skate_ros.core.errors import ParameterError
from skate_ros.core.board.rider import RiderParams, joint_positions, simulate_session


def quiet(**overrides):
    return RiderParams.from_config(**{'marker_noise_m': 0.0, 'force_noise_n': 0.0,
                                      'duration_s': 2.0, **overrides})


def test_noise_free_markers_sit_on_the_model_trajectory():
    sim = simulate_session(quiet())
    s, tr = sim.session, sim.truth
    assert s.labels == ('board', 'front', 'rear')
    assert len(s) == 241 and s.rate_hz == 120.0
    front, rear = joint_positions(tr.x, tr.y, tr.theta, sim.board.half_wheelbase_m)
    assert np.allclose(s.marker('board')[:, :2], np.stack([tr.x, tr.y], -1), atol=1e-12)
    assert np.allclose(s.marker('front')[:, :2], front, atol=1e-12)
    assert np.allclose(s.marker('rear')[:, :2], rear, atol=1e-12)
    assert np.allclose(s.force_n, tr.inputs.force, atol=1e-12)


def test_noise_has_the_configured_size():
    sim = simulate_session(RiderParams.from_config(duration_s=5.0))
    clean = simulate_session(quiet(duration_s=5.0))
    err = sim.session.markers - clean.session.markers
    # 601 frames x 9 coordinates: the sample std is within ~3 % of 0.5 mm (1/sqrt(2 * 5409)).
    assert np.std(err) == pytest.approx(5e-4, rel=0.05)


def test_toe_marker_offset_effect_moves_both_toe_markers():
    eff = json.dumps({'kind': 'marker_offset', 'parameters': {'offset_m': [0.03, -0.02]}})
    sim = simulate_session(quiet(effects=[eff]))
    tr = sim.truth
    front, rear = joint_positions(tr.x, tr.y, tr.theta, 0.30, (0.03, -0.02))
    assert np.allclose(sim.session.marker('front')[:, :2], front, atol=1e-12)
    assert np.allclose(sim.session.marker('rear')[:, :2], rear, atol=1e-12)


def test_force_time_offset_delays_the_recorded_force():
    eff = json.dumps({'kind': 'force_time_offset', 'parameters': {'dt_s': 0.025}})
    sim = simulate_session(quiet(effects=[eff]))
    assert np.allclose(sim.session.force_n, sim.inputs(sim.truth.t - 0.025).force, atol=1e-12)


def test_occlusions_are_nan_and_drops_skip_frame_numbers():
    sim = simulate_session(quiet(occlusions=['front:0.5:0.25'], drop_probability=0.1))
    s = sim.session
    hidden = (s.t >= 0.5) & (s.t < 0.75)
    assert np.all(np.isnan(s.marker('front')[hidden]))
    assert np.all(np.isfinite(s.marker('front')[~hidden]))
    assert np.all(np.isfinite(s.marker('board')))
    gaps = np.diff(s.frame_numbers)
    assert np.all(gaps >= 1) and np.any(gaps > 1)
    # 241 frames at p = 0.1: the drop count is binomial, 24 +- 4.7; allow 4 sigma.
    assert abs(sim.session.meta['dropped_frames'] - 24) < 19
    assert np.allclose(s.t, s.frame_numbers / 120.0)


def test_dynamic_effect_slows_the_board():
    drag = json.dumps({'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 2.0}})
    free, slowed = simulate_session(quiet()), simulate_session(quiet(effects=[drag]))
    assert slowed.truth.x[-1] < free.truth.x[-1]


@pytest.mark.parametrize('override, message', [
    ({'occlusions': ['toe:1:1']}, "occlusion label 'toe'"),
    ({'drop_probability': 1.0}, 'drop_probability must be below 1'),
    ({'rate_hz': 0.0}, 'rate_hz must be positive'),
    ({'effects': ['{"kind": "wind"}']}, "unknown effect kind 'wind'"),
])
def test_bad_rider_parameters_name_the_parameter(override, message):
    with pytest.raises(ParameterError, match=message):
        simulate_session(RiderParams.from_config(duration_s=1.0, **override))


def test_truth_json_holds_every_state_and_input(tmp_path):
    sim = simulate_session(quiet())
    sim.write_truth(tmp_path / 't.json')
    truth = json.loads((tmp_path / 't.json').read_text())
    traj = truth['trajectory']
    for key in ('t_s', 'x_m', 'y_m', 'theta_rad', 'u_mps', 'alpha1_rad', 'alpha2_rad', 'F_N',
                'T_Nm'):
        assert len(traj[key]) == 241
    assert truth['table1_row']['f_hz'] == 3.1
    assert math.isclose(truth['table1_row']['A2_deg'], 27.8)
