"""The MuJoCo board under Ito's inputs, coasting straight, and circling with fixed casters."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.caster import SineInputs
from skate_ros.mujoco_board.model import GRAVITY_MPS2, mass_budget
from skate_ros.mujoco_board.run import ConstantInputs, simulate

MIN_ROLL_SPEED_MPS = 0.2  # slip angles are only defined while a wheel rolls


def _check_sane_run(run, min_travel_m):
    assert np.all(np.isfinite(run.pose)) and np.all(np.isfinite(run.vel_world))
    assert run.meta['airborne_frames'] == 0
    # Ito's board goes forward, to the goal direction: a blown-up run would not.
    assert run.pose[-1, 0] > min_travel_m
    # Lateral deviation and heading stay within what the reduced model gives (cm, degrees);
    # 0.5 m / 30 deg would mean the contact model let the board slide away.
    assert np.abs(run.pose[:, 1]).max() < 0.5
    assert np.degrees(np.abs(run.pose[:, 3])).max() < 30.0
    # The height coordinate only sinks into the soft contact (sub-mm), never jumps.
    assert np.abs(run.pose[:, 2]).max() < 1e-3
    # Steering servo: kp 50 N m/rad against ~0.02 N m of load -> < 0.1 deg error; 0.2 deg bound.
    assert np.degrees(np.abs(run.alpha - run.alpha_cmd)).max() < 0.2


def test_trial5_rolls_without_blowing_up(trial5):
    _, run = trial5
    _check_sane_run(run, min_travel_m=2.0)  # reduced model: 4.9 m in 4 s
    ledger = run.ledger
    # Energy book: input work - change of energy = what the constraints dissipated. The rest
    # is the integrator's O(dt) bookkeeping error: measured 0.42 J of 3.98 J at 10 substeps,
    # halving with each halving of the step; 20% bounds it.
    assert ledger['dissipated_total_J'] > 0
    assert abs(ledger['book_closure_J']) < 0.2 * ledger['dissipated_total_J']


def test_trial4_rolls_without_blowing_up(board, params):
    run = simulate(board, params, SineInputs.from_trial(4), duration_s=3.0)
    _check_sane_run(run, min_travel_m=1.0)  # reduced model: 2.0 m in 3 s


def test_straight_push_decelerates_only_by_rolling_resistance(board, params):
    speed0 = 1.0
    run = simulate(board, params, ConstantInputs(0.0, 0.0), duration_s=2.0,
                   initial_speed_mps=speed0)
    u = run.vel_body[:, 0]
    decel = (speed0 - u[-1]) / run.t[-1]
    # Coulomb axle friction Crr * M g / 2 per wheel decelerates board + spinning wheels
    # (each adds I_w / r^2 of mass) at a constant rate:
    budget = mass_budget(board, params)
    r = params.geometry.wheel_radius_m
    expected = (params.contact.rolling_resistance * board.mass_kg * GRAVITY_MPS2
                / (board.mass_kg + 2 * budget.wheel_inertia_kgm2[1] / r ** 2))
    # Measured 0.5 % off (MuJoCo's dry friction is a soft constraint); 3 % bound.
    assert decel == pytest.approx(expected, rel=0.03)
    assert u[-1] > 0.85 * speed0  # "only a little": 10 % in 2 s
    assert np.abs(run.pose[:, 1]).max() < 1e-4 and np.abs(run.pose[:, 3]).max() < 1e-4


def _fit_circle(x, y):
    """Algebraic (Kasa) least-squares circle: centre and radius."""
    a = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    (cx, cy, c), *_ = np.linalg.lstsq(a, x ** 2 + y ** 2, rcond=None)
    return cx, cy, math.sqrt(c + cx ** 2 + cy ** 2)


def test_fixed_casters_circle_with_the_no_slip_radius(board, params):
    alpha = math.radians(10.0)
    d = board.half_wheelbase_m
    run = simulate(board, params, ConstantInputs(alpha, -alpha), duration_s=3.0,
                   initial_speed_mps=1.0)
    _, cy, radius = _fit_circle(run.pose[:, 0], run.pose[:, 1])
    assert cy > 0  # alpha_1 > 0 > alpha_2 turns left (counter-clockwise)
    rolling = np.abs(run.roll_speed).min(axis=1) > MIN_ROLL_SPEED_MPS
    slip = np.abs(run.slip_angle[rolling]).max()
    # The soft contacts creep: measured slip angles 0.07 deg at 1 m/s. A slip angle beta shifts
    # a wheel's rolling direction by beta; R = d / tan(alpha) moves by at most
    # (d / sin^2 alpha) * beta when the two slips act in opposite senses (the worst case).
    assert slip < math.radians(0.5)
    tolerance = d / math.sin(alpha) ** 2 * slip
    assert abs(radius - d / math.tan(alpha)) < tolerance
