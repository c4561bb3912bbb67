"""Batch identification: the sinusoid fit, d and noise from the markers, the joint model fit."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from skate_ros.core.board.caster import SineInputs
from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.identification.identify import IdentifyParams, Identifier
from skate_ros.core.identification.input_fit import fit_sines
from skate_ros.core.board.rider import RiderParams, simulate_session


def session(**kw):
    return simulate_session(RiderParams.from_config(duration_s=4.0, **kw)).session


def test_sine_fit_recovers_trial_5():
    truth = SineInputs.from_trial(5)
    t = np.arange(600) / 120
    inp = truth(t)
    rng = np.random.default_rng(3)
    fit = fit_sines(t, inp.alpha1 + rng.normal(0, 0.01, 600), inp.alpha2 + rng.normal(0, 0.01, 600),
                    inp.force + rng.normal(0, 1.0, 600), IdentifyParams.from_config())
    s = fit.inputs
    # 0.01 rad noise on 600 samples: sigma(A) ~ 0.01 sqrt(2/600) = 6e-4 rad; allow ~5 sigma.
    assert abs(s.A1_rad - truth.A1_rad) < 3e-3 and abs(s.A2_rad - truth.A2_rad) < 3e-3
    assert s.f_hz == pytest.approx(3.1, abs=2e-3)
    # Table 1 has F_A < 0: the fit reports A >= 0 and the phase shifted by pi
    assert abs(math.remainder(s.phiF_rad - truth.phiF_rad - math.pi, 2 * math.pi)) < 0.02
    assert fit.sigma['A1_rad'] < 1e-3


def test_wheelbase_and_noise_come_from_the_markers():
    idf = Identifier(session())
    # 0.5 mm noise on 480 frames: the median distance is within ~0.1 mm of 2d
    assert idf.d == pytest.approx(0.30, abs=2e-4)
    # robust 4th-difference estimate of 0.5 mm / 1 N: within 10 % (thousands of differences)
    assert idf.sigma_marker == pytest.approx(5e-4, rel=0.1)
    assert idf.sigma_force == pytest.approx(1.0, rel=0.1)


def test_base_fit_gives_the_torque_amplitude():
    idf = Identifier(session())
    fit = idf.fit(())
    # Trial 5: T_A = 3.8 N m with F_A < 0; our F_A >= 0 convention flips T_A's sign.
    assert fit.values['T_A_Nm'] == pytest.approx(-3.8, abs=5 * fit.sigma['T_A_Nm'] + 0.02)
    # the whitened work residual has unit variance when the noise model is right (213 windows:
    # sample variance within ~3 * sqrt(2/213) = 0.3)
    assert 0.7 < np.var(fit.work) < 1.3


def test_viscous_fit_recovers_c_v():
    drag = json.dumps({'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 2.0}})
    fit = Identifier(session(effects=[drag])).fit(('rolling_resistance_viscous',))
    # 4 s at 0.5 mm: sigma(c_v) ~ 0.04; 10 % is > 4 sigma
    assert fit.values['c_v'] == pytest.approx(2.0, rel=0.1)


def test_errors_say_what_is_wrong():
    s = session()
    s.force_n[:] = np.nan
    with pytest.raises(DataError, match='no force channel'):
        Identifier(s)
    with pytest.raises(ParameterError, match='unknown effect kind'):
        Identifier(session()).fit(('wind',))
    with pytest.raises(ParameterError, match='min_frequency_hz'):
        IdentifyParams.from_config(min_frequency_hz=9.0)


def test_wheel_inertia_conserves_board_plus_spin_energy():
    """InertialCasterBoard with wheel_inertia: the board's kinetic energy plus the wheels' spin
    energy changes by exactly the input work (MODEL.md's power balance with E_w added)."""
    from scipy.integrate import cumulative_simpson

    from skate_ros.core.board.caster import BoardParams, effective_mass, no_slip_coefficients
    from skate_ros.core.board.effects import WheelInertia
    from skate_ros.core.board.inertial import InertialCasterBoard

    board = BoardParams.from_config()
    wheel = WheelInertia(0.075)  # the MuJoCo board's J / r^2
    inputs = SineInputs.from_trial(5)
    step = 1.0 / 1200.0
    traj = InertialCasterBoard(board, [wheel]).simulate(inputs, 2.0, step, (0, 0, 0, 0.5))
    inp = traj.inputs
    a, b, _, _ = no_slip_coefficients(inp.alpha1, inp.alpha2, inp.dalpha1, inp.dalpha2,
                                      board.half_wheelbase_m)
    kin = type('K', (), {'u': traj.u, 'alpha1': inp.alpha1, 'alpha2': inp.alpha2})
    energy = 0.5 * effective_mass(board, a, b) * traj.u ** 2 + wheel.energy(kin)
    work = cumulative_simpson((a * inp.force + b * inp.torque) * traj.u, dx=step, initial=0.0)
    # RK4 and Simpson at 1/1200 s: 8e-9 J measured; 1e-6 J leaves room and still
    # catches a missing steering-rate term (0.029 J measured over 2 s)
    assert np.max(np.abs(energy - energy[0] - work)) < 1e-6
    # and the spin inertia slows the board: without it the same inputs end faster
    plain = InertialCasterBoard(board, []).simulate(inputs, 2.0, step, (0, 0, 0, 0.5))
    assert plain.x[-1] > traj.x[-1]


def test_cornering_compliance_dissipates_its_slip_power():
    """InertialCasterBoard with cornering_compliance: the board's kinetic energy changes by the
    input work minus ``integral sum |s_i| N_i^2 / C_alpha dt`` (the effect's power), with N_i
    recomputed here from the trajectory's own du/dt."""
    from scipy.integrate import cumulative_simpson

    from skate_ros.core.board.caster import BoardParams, effective_mass, no_slip_coefficients
    from skate_ros.core.board.effects import CorneringCompliance, lateral_wheel_forces
    from skate_ros.core.board.inertial import InertialCasterBoard

    board = BoardParams.from_config()
    slip = CorneringCompliance(4000.0)  # the MuJoCo board's energy-equivalent value (4 s)
    inputs = SineInputs.from_trial(5)
    step = 1.0 / 1200.0
    traj = InertialCasterBoard(board, [slip]).simulate(inputs, 2.0, step, (0, 0, 0, 0.5))
    inp = traj.inputs
    a, b, da, db = no_slip_coefficients(inp.alpha1, inp.alpha2, inp.dalpha1, inp.dalpha2,
                                        board.half_wheelbase_m)
    du = np.gradient(traj.u, step)
    n1, n2 = lateral_wheel_forces(board, traj.u, du, inp.alpha1, inp.alpha2, a, b, da, db,
                                  inp.force, inp.torque)
    power = -(np.abs(traj.u / np.cos(inp.alpha1)) * n1 ** 2
              + np.abs(traj.u / np.cos(inp.alpha2)) * n2 ** 2) / slip.C_alpha_N_per_rad
    energy = 0.5 * effective_mass(board, a, b) * traj.u ** 2
    work = cumulative_simpson((a * inp.force + b * inp.torque) * traj.u + power, dx=step,
                              initial=0.0)
    lost = -cumulative_simpson(power, dx=step, initial=0.0)[-1]
    assert lost > 0.1  # it does dissipate (0.77 J measured over 2 s)
    # The simulator evaluates N_i with the du/dt without slip: its error is second order in
    # 1/C_alpha (measured 9.5e-4 J of 0.77 J, 0.12 %); 1 % of the dissipated energy bounds it
    # and still catches a missing or doubled term (100 %).
    assert np.max(np.abs(energy - energy[0] - work)) < 0.01 * lost


def test_contact_lag_dissipates_its_slip_power():
    """InertialCasterBoard with contact_lag: the board's kinetic energy
    ``M (u^2 + v^2) / 2 + I omega^2 / 2`` (v = a' u, omega = b' u: the lagged velocity
    directions of lag_kinematics) changes by the input work ``(a' F_N + b' T) u`` minus
    ``integral tau sum N_i s_i Omega_i dt`` (N_i recomputed from the trajectory's own du/dt), as
    for cornering_compliance. This checks the mass and steering-power terms the lagged
    kinematics add to the speed's equation."""
    from scipy.integrate import cumulative_simpson

    from skate_ros.core.board.caster import BoardParams, effective_mass, no_slip_coefficients
    from skate_ros.core.board.effects import ContactLag, lag_kinematics, lateral_wheel_forces
    from skate_ros.core.board.inertial import InertialCasterBoard

    board = BoardParams.from_config()
    lag = ContactLag(2.1e-3)  # the MuJoCo board's (docs/MUJOCO.md)
    inputs = SineInputs.from_trial(5)
    step = 1.0 / 1200.0
    traj = InertialCasterBoard(board, [lag]).simulate(inputs, 2.0, step, (0, 0, 0, 0.5))
    inp = traj.inputs
    a, b, da, db = no_slip_coefficients(inp.alpha1, inp.alpha2, inp.dalpha1, inp.dalpha2,
                                        board.half_wheelbase_m)
    n1, n2 = lateral_wheel_forces(board, traj.u, np.gradient(traj.u, step), inp.alpha1,
                                  inp.alpha2, a, b, da, db, inp.force, inp.torque)
    omega = b * traj.u
    power = -lag.tau_s * (n1 * traj.u / np.cos(inp.alpha1) * (omega + inp.dalpha1)
                          + n2 * traj.u / np.cos(inp.alpha2) * (omega + inp.dalpha2))
    a_l, b_l = lag_kinematics(lag.tau_s, traj.u, inp.alpha1, inp.alpha2, inp.dalpha1,
                              inp.dalpha2, a, b, da, db, board.half_wheelbase_m)[:2]
    energy = 0.5 * effective_mass(board, a_l, b_l) * traj.u ** 2
    work = cumulative_simpson((a_l * inp.force + b_l * inp.torque) * traj.u + power, dx=step,
                              initial=0.0)
    lost = -cumulative_simpson(power, dx=step, initial=0.0)[-1]
    assert lost > 0.1  # it dissipates (1.18 J over 2 s measured)
    # N_i at the du/dt without slip: second order in tau (measured 0.06 % of the loss); 1 %
    # still catches a missing or doubled term
    assert np.max(np.abs(energy - energy[0] - work)) < 0.01 * lost


def test_released_inputs_are_found_and_absent_ones_are_not():
    """A rider who lets go: the sinusoids times a raised cosine from release_s over ramp_s.
    The fit finds both (0.01 rad, 1 N noise); on a session driven to its end it finds no
    release (release_s stays inf: Ito's inputs exactly)."""
    from skate_ros.core.board.inputs import ReleasedSineInputs
    truth = ReleasedSineInputs(**{k: getattr(SineInputs.from_trial(5), k)
                                  for k in SineInputs.__dataclass_fields__},
                               release_s=3.0, ramp_s=0.3)
    t = np.arange(720) / 120
    inp = truth(t)
    rng = np.random.default_rng(5)
    fit = fit_sines(t, inp.alpha1 + rng.normal(0, 0.01, 720), inp.alpha2 + rng.normal(0, 0.01, 720),
                    inp.force + rng.normal(0, 1.0, 720), IdentifyParams.from_config())
    # ~360 driven samples per channel: measured 2.995 +- 0.0037 s, 0.310 +- 0.0071 s; 5 sigma
    assert fit.inputs.release_s == pytest.approx(3.0, abs=5 * fit.sigma['release_s'])
    assert fit.inputs.ramp_s == pytest.approx(0.3, abs=5 * fit.sigma['ramp_s'])
    assert fit.sigma['release_s'] < 0.02
    assert fit.inputs.A1_rad == pytest.approx(truth.A1_rad, abs=3e-3)
    assert math.isinf(Identifier(session()).sines.inputs.release_s)
