"""Each effect's generalized force equals its power divided by u, computed independently."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.board.caster import BoardParams, Kinematics, no_slip_coefficients
from skate_ros.core.board.effects import (SIGN_SPEED_MPS, AeroDrag, CoulombRolling, GroundSlope,
                                          ViscousRolling, YawDamping, effect_from_dict,
                                          smooth_sign)
from skate_ros.core.errors import ParameterError

BOARD = BoardParams.from_config()
RNG = np.random.default_rng(7)
N = 50
U = RNG.uniform(-3.0, 3.0, N)
THETA = RNG.uniform(-math.pi, math.pi, N)
A1, A2 = RNG.uniform(-0.5, 0.5, N), RNG.uniform(-0.5, 0.5, N)
a, b, _, _ = no_slip_coefficients(A1, A2, 0.0, 0.0, BOARD.half_wheelbase_m)
KIN = Kinematics(u=U, theta=THETA, alpha1=A1, alpha2=A2, a=a, b=b, board=BOARD)
S1, S2 = U / np.cos(A1), U / np.cos(A2)  # wheel rolling speeds
V = a * U
OMEGA = b * U


@pytest.mark.parametrize('effect, power', [
    (ViscousRolling(c_v=2.0), -2.0 * (S1 ** 2 + S2 ** 2)),
    (CoulombRolling(f_c=3.0), -3.0 * (np.abs(S1) + np.abs(S2))),
    (AeroDrag(c_d=0.4), -0.4 * np.hypot(U, V) ** 3),
    (YawDamping(c_yaw=0.5), -0.5 * OMEGA ** 2),
])
def test_generalized_force_is_power_over_speed(effect, power):
    # away from rest (|u| > 20 SIGN_SPEED_MPS), where a dry force's smooth sign is sign(u) to
    # double precision (test_dry_friction_turns_smoothly_through_rest)
    moving = np.abs(U) > 20.0 * SIGN_SPEED_MPS
    assert np.allclose((effect.generalized_force(KIN) * U)[moving], power[moving], rtol=1e-12,
                       atol=1e-12)


def test_dry_friction_turns_smoothly_through_rest():
    """Coulomb friction's sign(u) is tanh(u / SIGN_SPEED_MPS): sign(u) exactly (to double
    precision) beyond 20 SIGN_SPEED_MPS, zero at rest, and differentiable there: its slope
    at 0 is 1 / SIGN_SPEED_MPS, the same from both sides (central differences at 1e-3 of the
    scale: truncation error ~1e-7 of the slope)."""
    far = 20.0 * SIGN_SPEED_MPS * np.array([1.0, 1.5, 10.0, 1e3])
    # to double precision: within 4 ulp below 1 (numpy's tanh kernel is picked by CPU, AVX-512
    # SVML or libm, and neither is promised correctly rounded); tanh(+-0) is +-0 (C99 F.9.5)
    ulp4 = 4 * np.finfo(float).epsneg
    assert np.all(np.abs(smooth_sign(far) - 1.0) <= ulp4)
    assert np.all(np.abs(smooth_sign(-far) + 1.0) <= ulp4)
    assert smooth_sign(0.0) == 0.0
    h = 1e-3 * SIGN_SPEED_MPS
    for at in (-h, 0.0, h):
        slope = (smooth_sign(at + h) - smooth_sign(at - h)) / (2.0 * h)
        assert slope == pytest.approx(1.0 / SIGN_SPEED_MPS, rel=1e-5)
    kin = Kinematics(u=np.array([-h, 0.0, h]), theta=np.zeros(3), alpha1=np.full(3, 0.2),
                     alpha2=np.full(3, -0.3), a=np.zeros(3), b=np.zeros(3), board=BOARD)
    q = CoulombRolling(f_c=1.0).generalized_force(kin)
    assert q[1] == 0.0 and q[0] == pytest.approx(-q[2], rel=1e-12) and q[2] < 0.0


def test_slope_force_does_the_work_of_gravity():
    slope = GroundSlope(angle_rad=0.02, direction_rad=0.7)
    f = BOARD.mass_kg * 9.81 * math.sin(0.02)
    # world velocity of the centre, dotted with the world force
    vx = U * np.cos(THETA) - V * np.sin(THETA)
    vy = U * np.sin(THETA) + V * np.cos(THETA)
    power = f * (math.cos(0.7) * vx + math.sin(0.7) * vy)
    assert np.allclose(slope.generalized_force(KIN) * U, power, rtol=1e-12, atol=1e-12)


def test_effects_round_trip_through_their_json_form():
    for effect in (ViscousRolling(2.0), GroundSlope(0.01, 1.0)):
        assert effect_from_dict(effect.as_dict()) == effect


@pytest.mark.parametrize('obj, message', [
    ({'kind': 'magic_drag', 'parameters': {}}, "unknown effect kind 'magic_drag'"),
    ({'kind': 'aero_drag', 'parameters': {'cd': 1.0}}, r"unknown parameter\(s\) \['cd'\]"),
    ({'kind': 'aero_drag', 'parameters': {'c_d': -1.0}}, 'c_d must be non-negative'),
    ({'kind': 'marker_offset', 'parameters': {'offset_m': [0.1]}}, r'offset_m must be \[x, y\]'),
])
def test_bad_effects_are_rejected_by_name(obj, message):
    with pytest.raises(ParameterError, match=message):
        effect_from_dict(obj)


def test_lateral_wheel_forces_match_the_mujoco_contact_forces():
    """The reduced model's lateral constraint forces, evaluated on MuJoCo's true states and
    inputs, are the contact forces the MuJoCo wheels carry (an independent simulation):
    correlation 0.997 and RMS within 1 % measured on 10 s of trial 5; 0.99 and 3 % bound it
    (|F_t| also holds the 0.12 N axle friction and the soft contact's lag)."""
    import json
    from pathlib import Path

    from skate_ros.core.board.effects import lateral_wheel_forces
    path = Path(__file__).resolve().parents[2] / 'data' / 'mujoco' / 'trial5_10s.truth.json'
    s = {k: np.asarray(v, dtype=float)
         for k, v in json.loads(path.read_text())['series'].items()}
    t, u = s['t_s'], s['u_mps']
    a1, a2 = s['alpha_front_rad'], s['alpha_rear_rad']
    dt = t[1] - t[0]
    a_, b_, da, db = no_slip_coefficients(a1, a2, np.gradient(a1, dt), np.gradient(a2, dt),
                                          BOARD.half_wheelbase_m)
    forces = lateral_wheel_forces(BOARD, u, np.gradient(u, dt), a1, a2, a_, b_, da, db,
                                  s['F_N'], s['T_Nm'])
    for model, wheel in zip(forces, ('front', 'rear')):
        contact = s[f'tangential_{wheel}_N']
        assert np.corrcoef(np.abs(model), contact)[0, 1] > 0.99
        assert np.sqrt(np.mean(model ** 2)) == pytest.approx(np.sqrt(np.mean(contact ** 2)),
                                                             rel=0.03)


def _slip_kinematics():
    """KIN plus the rates and inputs the slip effects need (arbitrary but consistent values)."""
    from dataclasses import replace
    kin = replace(KIN)
    kin.du, kin.dalpha1, kin.dalpha2 = (RNG.uniform(-2.0, 2.0, N) for _ in range(3))
    _, _, kin.da, kin.db = no_slip_coefficients(A1, A2, kin.dalpha1, kin.dalpha2,
                                                BOARD.half_wheelbase_m)
    kin.force, kin.torque = RNG.uniform(-40.0, 40.0, N), RNG.uniform(-5.0, 5.0, N)
    return kin


def test_slip_effects_dissipate_force_times_slip_velocity():
    """lateral_creep and contact_lag: the generalized force times u is the lateral force at
    each wheel times its slip velocity (k N_i, resp. tau s_i (omega + dalpha_i/dt)), with the
    lateral forces recomputed here from the board's y and yaw equations."""
    from skate_ros.core.board.effects import ContactLag, LateralCreep
    kin = _slip_kinematics()
    m, inertia, d = BOARD.mass_kg, BOARD.inertia_kgm2, BOARD.half_wheelbase_m
    # the joints' lateral force sum and moment balance the board's y and yaw equations
    lat = m * (kin.a * kin.du + U * kin.da + kin.b * U * U) - kin.force
    yaw = (inertia * (kin.b * kin.du + U * kin.db) - kin.torque) / d
    n1 = (lat + yaw) / (2 * np.cos(A1))
    n2 = (lat - yaw) / (2 * np.cos(A2))
    creep = LateralCreep(k_creep_m_per_Ns=8e-4)
    assert np.allclose(creep.generalized_force(kin) * U, -8e-4 * (n1 ** 2 + n2 ** 2),
                       rtol=1e-12, atol=1e-12)
    lag = ContactLag(tau_s=2e-3)
    slip1, slip2 = 2e-3 * S1 * (OMEGA + kin.dalpha1), 2e-3 * S2 * (OMEGA + kin.dalpha2)
    assert np.allclose(lag.generalized_force(kin) * U, -(n1 * slip1 + n2 * slip2),
                       rtol=1e-12, atol=1e-12)
    # below the regularising speed the creep power is scaled by (u / speed)^2
    slow = creep.generalized_force(kin, min_speed_mps=10.0) * U
    assert np.allclose(slow, -8e-4 * (n1 ** 2 + n2 ** 2) * (U / 10.0) ** 2, rtol=1e-12)
    for effect in (creep, lag):
        assert effect_from_dict(effect.as_dict()) == effect
    with pytest.raises(ParameterError, match='contact_lag needs'):
        lag.generalized_force(KIN)


def _lagged(tau, t, u=3.0, d=0.3):
    """lag_kinematics on sinusoidal wheel angles at time t (trial-5-like amplitudes)."""
    from skate_ros.core.board.effects import lag_kinematics
    w = 2 * math.pi * 3.1
    a1, a2 = 0.39 * math.sin(w * t - 0.27), -0.49 * math.sin(w * t + 0.33)
    da1, da2 = 0.39 * w * math.cos(w * t - 0.27), -0.49 * w * math.cos(w * t + 0.33)
    a, b, da, db = no_slip_coefficients(a1, a2, da1, da2, d)
    return lag_kinematics(tau, u, a1, a2, da1, da2, a, b, da, db, d), (a1, a2, a, b)


@pytest.mark.parametrize('t', [0.0, 0.05, 0.11, 0.2])
def test_lag_kinematics_are_the_exact_ones_of_the_lagged_angles_to_first_order(t):
    """The independent oracle: no_slip_coefficients of the velocity directions alpha_i - eps,
    eps = tau omega = tau b u. The first-order formula's error must fall as tau^2 (the ratio of
    the errors at tau and tau / 2 near 4: between 3 and 5 allows the next order's share)."""
    errors = []
    for tau in (4e-3, 2e-3):
        (a_l, b_l, *_), (a1, a2, a, b) = _lagged(tau, t)
        eps = tau * b * 3.0
        a_x, b_x, _, _ = no_slip_coefficients(a1 - eps, a2 - eps, 0.0, 0.0, 0.3)
        errors.append(max(abs(a_l - a_x), abs(b_l - b_x)))
        # first order: the lag's own effect is far larger than what is left
        assert max(abs(a_l - a), abs(b_l - b)) > 10 * errors[-1]
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_lag_kinematics_derivatives_by_finite_differences():
    """da'/dt and db'/dt at constant u, and the mass terms a' u da'/du, b' u db'/du, against
    central differences (step 1e-6: truncation ~1e-12, rounding ~1e-10 on values of order 1)."""
    from skate_ros.core.board.effects import lag_kinematics
    tau, t, h = 2e-3, 0.07, 1e-6
    (a_l, b_l, da_l, db_l, ma, mb), _ = _lagged(tau, t)
    (a_p, b_p, *_), _ = _lagged(tau, t + h)
    (a_m, b_m, *_), _ = _lagged(tau, t - h)
    assert da_l == pytest.approx((a_p - a_m) / (2 * h), abs=1e-6)
    assert db_l == pytest.approx((b_p - b_m) / (2 * h), abs=1e-6)
    (a_up, b_up, *_), _ = _lagged(tau, t, u=3.0 + h)
    (a_um, b_um, *_), _ = _lagged(tau, t, u=3.0 - h)
    assert ma == pytest.approx(a_l * 3.0 * (a_up - a_um) / (2 * h), abs=1e-6)
    assert mb == pytest.approx(b_l * 3.0 * (b_up - b_um) / (2 * h), abs=1e-6)
