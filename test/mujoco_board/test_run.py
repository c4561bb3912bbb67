"""The MuJoCo board under Ito's inputs, coasting straight, and circling with fixed casters."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.board.caster import SineInputs
from skate_ros.mujoco_board.model import GRAVITY_MPS2, mass_budget
from skate_ros.mujoco_board.run import ConstantInputs, ReleasedInputs, simulate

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
    # is the integrator's O(dt) bookkeeping error: on 10 s of trial 5 it measured 6.07, 2.84,
    # 1.37, 0.68 J at 10, 20, 40, 80 substeps (docs/MUJOCO.md); at the configured 40, 0.10 J of
    # 4.44 J over these 4 s. 20 % bounds it (10 substeps would still pass: 0.42 of 3.98 J).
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


def test_released_inputs_fade_out_with_consistent_rates():
    """The coast-down's inputs: Ito's sinusoids times a raised cosine from 1 to 0 over the ramp;
    the steering rates are the time derivatives of the angles (product rule)."""
    inputs = ReleasedInputs(SineInputs.from_trial(5), release_s=1.0, ramp_s=0.3)
    t = np.arange(0.0, 2.0, 1e-4)
    inp = inputs(t)
    plain = SineInputs.from_trial(5)(t)
    before, after = t < 1.0, t > 1.3
    # the envelope is 0.5 (1 + cos(pi x)) at x = 0 before the release and x = 1 after the ramp:
    # 1 and 0 to the last bits of numpy's cos, whose kernel is picked by CPU (1e-15 relative)
    np.testing.assert_allclose(inp.alpha1[before], plain.alpha1[before], rtol=1e-15, atol=0.0)
    for x, full in ((inp.alpha1, plain.alpha1), (inp.alpha2, plain.alpha2),
                    (inp.dalpha1, plain.dalpha1), (inp.force, plain.force),
                    (inp.torque, plain.torque)):
        assert np.abs(x[after]).max() <= 1e-15 * np.abs(full).max()
    # central differences at h = 0.1 ms: ~1e-5 rad/s on the smooth parts; at the ramp's ends
    # the envelope's curvature jumps by pi^2 / (2 ramp^2) = 55 /s^2, times A ~ 0.4 rad, which
    # a central difference turns into ~h * 22 / 4 = 5e-4 rad/s (2e-4 measured). 1e-3 bounds it
    # and still catches a missing envelope-rate term (A pi / (2 ramp) ~ 2 rad/s).
    for angle, rate in ((inp.alpha1, inp.dalpha1), (inp.alpha2, inp.dalpha2)):
        numeric = np.gradient(angle, t)
        assert np.max(np.abs(numeric[1:-1] - rate[1:-1])) < 1e-3


def test_committed_coast_down_decelerates_by_axle_friction_only(board, params):
    """test/data/mujoco/trial5_coast: 10 s of trial 5, then the inputs released over 0.3 s and
    3 s of coasting. After the release the casters are straight and nothing pushes: the board
    decelerates by the axle friction alone (as in the straight push), with no lateral slip."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / 'data' / 'mujoco' / 'trial5_coast.truth.json'
    truth = json.loads(path.read_text())
    s = {k: np.asarray(v, dtype=float) for k, v in truth['series'].items()}
    rel = truth['release']
    # from 0.1 s after the ramp: the steering servo's last 0.2 mrad settle in ~60 ms (measured)
    coast = s['t_s'] >= rel['release_s'] + rel['ramp_s'] + 0.1
    assert s['t_s'][coast][-1] - s['t_s'][coast][0] > 2.5  # 2.6 s of coasting
    # zero up to float rounding (cos(pi) = -1 + 1e-16 at the ramp's end)
    assert np.abs(s['F_N'][coast]).max() < 1e-9 and np.abs(s['T_Nm'][coast]).max() < 1e-9
    # the servos hold 0 rad (< 1e-9 rad from 0.1 s after the ramp, measured) and nothing pushes
    # sideways: the lateral slip decays from 2e-9 m/s to 1e-16 (driven: ~20 mm/s rms); 1e-6
    for wheel in ('front', 'rear'):
        assert np.abs(s[f'alpha_{wheel}_rad'][coast]).max() < 1e-6
        assert np.abs(s[f'slip_lat_{wheel}_mps'][coast]).max() < 1e-6
    slope = np.polyfit(s['t_s'][coast], s['u_mps'][coast], 1)[0]
    budget = mass_budget(board, params)
    r = params.geometry.wheel_radius_m
    expected = (params.contact.rolling_resistance * board.mass_kg * GRAVITY_MPS2
                / (board.mass_kg + 2 * budget.wheel_inertia_kgm2[1] / r ** 2))
    # measured 0.04779 vs 0.04762 m/s^2 (0.4 %); 3 % as for the straight push
    assert -slope == pytest.approx(expected, rel=0.03)
