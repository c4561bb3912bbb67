"""Ito's reduced-order caster-board model: geometry, energy, integrator order, the five trials."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson

from skate_ros.core.board.caster import (BoardParams, CasterBoard, InputSample, SineInputs,
                                   no_slip_coefficients)
from skate_ros.core.errors import ParameterError
from skate_ros.core.params import with_overrides

BOARD = BoardParams.from_config()


def fixed_angles(a1, a2, force=0.0, torque=0.0):
    return lambda t: InputSample(a1, a2, 0.0, 0.0, force, torque)


def test_table1_rows_load_in_radians():
    trial5 = SineInputs.from_trial(5)
    assert trial5.f_hz == 3.1
    assert trial5.A1_rad == pytest.approx(math.radians(22.4), rel=1e-15)
    assert trial5.table_row()['phi1_deg'] == pytest.approx(-15.2, rel=1e-12)


def test_fixed_angles_drive_a_circle_of_radius_d_over_tan_alpha():
    alpha = math.radians(10.0)
    model = CasterBoard(BOARD)
    traj = model.simulate(fixed_angles(alpha, -alpha), 5.0, 1 / 120, (0.0, 0.0, 0.0, 1.0))
    radius = BOARD.half_wheelbase_m / math.tan(alpha)
    assert radius == pytest.approx(1.7014, abs=5e-5)  # MODEL.md's checked value for d = 0.3 m
    # Turning left (omega = b u > 0): the centre of the circle is at (0, R).
    dist = np.hypot(traj.x, traj.y - radius)
    # No force, no effects: u stays 1 m/s; RK4 error on a circle over 5 s at h = 1/120 s is
    # O((omega h)^4) per unit length, far below 1e-8 m.
    assert np.max(np.abs(dist - radius)) < 1e-8
    assert np.allclose(traj.u, 1.0, atol=1e-12)


def _power_balance_error(step):
    inputs = SineInputs.from_trial(5)
    model = CasterBoard(BOARD)
    traj = model.simulate(inputs, 2.0, step, (0.0, 0.0, 0.0, 0.5))
    a, b, _, _ = no_slip_coefficients(traj.inputs.alpha1, traj.inputs.alpha2,
                                      traj.inputs.dalpha1, traj.inputs.dalpha2,
                                      BOARD.half_wheelbase_m)
    power = (a * traj.inputs.force + b * traj.inputs.torque) * traj.u
    work = simpson(power, x=traj.t)
    energy = traj.kinetic_energy(BOARD)
    return abs(energy[-1] - energy[0] - work) / abs(work)


def test_kinetic_energy_changes_by_the_input_work():
    # The constraint forces do no work, so dKE/dt = (a F_N + b T) u exactly. Both RK4 and
    # Simpson's rule are 4th order: the mismatch must fall ~16x per halving of the step.
    coarse, fine = _power_balance_error(1 / 120), _power_balance_error(1 / 240)
    assert fine < 1e-5
    assert coarse / fine > 8.0


def test_rk4_converges_with_order_four():
    inputs = SineInputs.from_trial(3)
    model = CasterBoard(BOARD)
    finals = []
    for step in (1 / 60, 1 / 120, 1 / 240, 1 / 480):
        traj = model.simulate(inputs, 1.0, step, (0.0, 0.0, 0.0, 0.5))
        finals.append(np.array([traj.x[-1], traj.y[-1], traj.theta[-1], traj.u[-1]]))
    errors = [np.linalg.norm(finals[i] - finals[i + 1]) for i in range(3)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    # Richardson: successive differences shrink by 2^p; p = 4 within the asymptotic slack.
    assert all(3.6 < p < 4.4 for p in orders), orders


@pytest.mark.parametrize('trial', [1, 2, 3, 4, 5])
def test_every_trial_simulates_without_blow_up(trial):
    inputs = SineInputs.from_trial(trial)
    traj = CasterBoard(BOARD).simulate(inputs, 10.0, 1 / 120)
    assert np.all(np.isfinite([traj.x, traj.y, traj.theta, traj.u]))
    # From rest the board gains speed from the correlated inputs: it must move, but stay
    # below 30 m/s (a blow-up would run away far beyond a skateboard's speeds).
    assert 0.1 < np.max(np.abs(traj.u)) < 30.0


@pytest.mark.parametrize('key, value, message', [
    ('mass_kg', -5.0, 'mass_kg must be positive'),
    ('half_wheelbase_m', 0.0, 'half_wheelbase_m must be positive'),
    ('length_m', float('nan'), 'length_m must be finite'),
])
def test_bad_board_parameters_name_the_parameter(key, value, message):
    with pytest.raises(ParameterError, match=message):
        with_overrides(BOARD, **{key: value})


def test_unknown_key_in_a_config_file_is_rejected_by_name(tmp_path):
    bad = tmp_path / 'board.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    board: {mass_kg: 5.0, length_m: 0.8, '
                   'width_m: 0.2, half_wheelbase_m: 0.3, wheel_radius_m: 0.05}\n')
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) \['wheel_radius_m'\]"):
        BoardParams.from_config(str(bad))


def test_missing_key_is_rejected_by_name(tmp_path):
    bad = tmp_path / 'board.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    board: {mass_kg: 5.0, length_m: 0.8, '
                   'width_m: 0.2}\n')
    with pytest.raises(ParameterError, match="missing parameter 'half_wheelbase_m'"):
        BoardParams.from_config(str(bad))
