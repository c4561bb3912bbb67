"""Ito's two-wheeled caster board as a reduced-order, one-degree-of-freedom model.

Conventions are fixed in docs/MODEL.md: board centre =
centre of mass, planar pose ``(x, y, theta)``, caster joints at board ``x = +d`` (front, wheel 1) and
``x = -d`` (rear, wheel 2), rolling directions ``alpha_1, alpha_2`` relative to the board axis.
No lateral slip at either wheel gives ``v = a u`` and ``omega = b u`` with

    a = (tan a1 + tan a2) / 2,   b = (tan a1 - tan a2) / (2 d),

and the power balance (constraint forces do no work) gives the one remaining equation

    m_eff du/dt = a F_N + b T - (M a da/dt + I b db/dt) u + Q_extra,
    m_eff = M (1 + a^2) + I b^2.

``Q_extra`` is the sum of the generalized forces of the effects in :mod:`skate_ros.core.board.effects`.
Everything here works on numpy arrays as well as scalars, so the same functions serve simulation,
inverse dynamics and the residual analysis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import numpy as np

from skate_ros.core.params import from_mapping, load_ros_parameters, spec

BOARD_CONFIG = 'ito_board.yaml'
STATE_NAMES = ('x', 'y', 'theta', 'u')
STATE_UNITS = ('m', 'm', 'rad', 'm/s')


@dataclass(frozen=True)
class BoardParams:
    """Rigid board parameters (Ito section 3.4)."""

    mass_kg: float = field(metadata=spec('kg', 'positive', 'board mass M'))
    length_m: float = field(metadata=spec('m', 'positive', 'board length l (inertia)'))
    width_m: float = field(metadata=spec('m', 'positive', 'board width w (inertia)'))
    half_wheelbase_m: float = field(
        metadata=spec('m', 'positive', 'd: half the distance between the caster joints'))

    @property
    def inertia_kgm2(self) -> float:
        """Yaw moment of inertia of a uniform plate, I = M (l^2 + w^2) / 12."""
        return self.mass_kg * (self.length_m ** 2 + self.width_m ** 2) / 12.0

    @classmethod
    def from_config(cls, path: str = BOARD_CONFIG) -> 'BoardParams':
        return from_mapping(cls, load_ros_parameters(path)['board'], f'{path}: board')


@dataclass(frozen=True)
class IntegrationParams:
    step_s: float = field(metadata=spec('s', 'positive', 'RK4 step'))
    initial_speed_mps: float = field(metadata=spec('m/s', 'finite', 'u at t = 0'))

    @classmethod
    def from_config(cls, path: str = BOARD_CONFIG) -> 'IntegrationParams':
        return from_mapping(cls, load_ros_parameters(path)['integration'],
                            f'{path}: integration')


@dataclass(frozen=True)
class SineInputs:
    """Ito's eqs. (1)-(4), one Table 1 row, stored in SI units (radians).

    alpha_1 = A1 sin(2 pi f t + phi_1), alpha_2 = -A2 sin(2 pi f t + phi_2),
    F_N = F_A sin(2 pi f t + phi_F), T = T_A sin(2 pi f t + phi_F).
    """

    f_hz: float = field(metadata=spec('Hz', 'positive'))
    phi1_rad: float = field(metadata=spec('rad'))
    phi2_rad: float = field(metadata=spec('rad'))
    phiF_rad: float = field(metadata=spec('rad'))
    A1_rad: float = field(metadata=spec('rad'))
    A2_rad: float = field(metadata=spec('rad'))
    FA_N: float = field(metadata=spec('N'))
    TA_Nm: float = field(metadata=spec('N m'))

    TABLE_KEYS = ('f_hz', 'phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm')

    @classmethod
    def from_table_row(cls, row: dict, where: str = 'Table 1 row') -> 'SineInputs':
        """From a row in the paper's units (degrees), e.g. ``config/ito_board.yaml`` trials."""
        unknown = sorted(set(row) - set(cls.TABLE_KEYS))
        if unknown:
            from skate_ros.core.errors import ParameterError
            raise ParameterError(f'{where}: unknown key(s) {unknown}; known: {list(cls.TABLE_KEYS)}')
        si = {k.replace('_deg', '_rad'): (math.radians(v) if k.endswith('_deg') and
                                          isinstance(v, (int, float)) else v)
              for k, v in row.items()}
        return from_mapping(cls, si, where)

    @classmethod
    def from_trial(cls, trial: int, path: str = BOARD_CONFIG) -> 'SineInputs':
        trials = load_ros_parameters(path)['trials']
        key = f'trial_{trial}'
        if key not in trials:
            from skate_ros.core.errors import ParameterError
            raise ParameterError(f'{path}: no trial {trial} (have {sorted(trials)})')
        return cls.from_table_row(trials[key], f'{path}: trials.{key}')

    def table_row(self) -> dict[str, float]:
        """The row in the paper's units (degrees), keys as in ``fit --json``."""
        return {'f_hz': self.f_hz, 'phi1_deg': math.degrees(self.phi1_rad),
                'phi2_deg': math.degrees(self.phi2_rad), 'phiF_deg': math.degrees(self.phiF_rad),
                'A1_deg': math.degrees(self.A1_rad), 'A2_deg': math.degrees(self.A2_rad),
                'FA_N': self.FA_N, 'TA_Nm': self.TA_Nm}

    def __call__(self, t):
        """Inputs at time(s) ``t``: an :class:`InputSample` (arrays if ``t`` is an array)."""
        w = 2.0 * math.pi * self.f_hz
        s1, c1 = np.sin(w * t + self.phi1_rad), np.cos(w * t + self.phi1_rad)
        s2, c2 = np.sin(w * t + self.phi2_rad), np.cos(w * t + self.phi2_rad)
        sf = np.sin(w * t + self.phiF_rad)
        return InputSample(alpha1=self.A1_rad * s1, alpha2=-self.A2_rad * s2,
                           dalpha1=self.A1_rad * w * c1, dalpha2=-self.A2_rad * w * c2,
                           force=self.FA_N * sf, torque=self.TA_Nm * sf)


@dataclass
class InputSample:
    """The model's inputs at one instant (or arrays over time): wheel angles (rad), their rates
    (rad/s), lateral force F_N (N, along board y, at the centre) and yaw moment T (N m)."""

    alpha1: float | np.ndarray
    alpha2: float | np.ndarray
    dalpha1: float | np.ndarray
    dalpha2: float | np.ndarray
    force: float | np.ndarray
    torque: float | np.ndarray


InputFunction = Callable[[float], InputSample]


@dataclass
class Kinematics:
    """No-slip kinematic coefficients and what the effects need, at one instant or over arrays."""

    u: float | np.ndarray
    theta: float | np.ndarray
    alpha1: float | np.ndarray
    alpha2: float | np.ndarray
    a: float | np.ndarray
    b: float | np.ndarray
    board: BoardParams

    @property
    def omega(self):
        return self.b * self.u

    @property
    def v(self):
        return self.a * self.u


def no_slip_coefficients(alpha1, alpha2, dalpha1, dalpha2, d: float):
    """``a, b`` and their time derivatives from the wheel angles (MODEL.md section 1)."""
    t1, t2 = np.tan(alpha1), np.tan(alpha2)
    sec1, sec2 = 1.0 / np.cos(alpha1) ** 2, 1.0 / np.cos(alpha2) ** 2
    a = 0.5 * (t1 + t2)
    b = (t1 - t2) / (2.0 * d)
    da = 0.5 * (sec1 * dalpha1 + sec2 * dalpha2)
    db = (sec1 * dalpha1 - sec2 * dalpha2) / (2.0 * d)
    return a, b, da, db


def effective_mass(board: BoardParams, a, b):
    """m_eff = M (1 + a^2) + I b^2: the kinetic energy is m_eff u^2 / 2."""
    return board.mass_kg * (1.0 + a * a) + board.inertia_kgm2 * b * b


class CasterBoard:
    """The reduced-order caster-board model with an effects hook.

    Args:
        board: rigid-board parameters.
        effects: dynamic effects (objects with ``generalized_force(kin)``), summed into Q_extra.
            Measurement effects are ignored here (they act in :mod:`skate_ros.core.board.rider`).
    """

    state_vars = STATE_NAMES
    state_units = STATE_UNITS

    def __init__(self, board: BoardParams, effects: Iterable = ()):
        self.board = board
        self.effects = tuple(e for e in effects if getattr(e, 'is_dynamic', False))

    def q_extra(self, kin: Kinematics):
        """Sum of the effects' generalized forces along u, N."""
        total = 0.0 * kin.u
        for effect in self.effects:
            total = total + effect.generalized_force(kin)
        return total

    def kinematics(self, state, inp: InputSample) -> Kinematics:
        a, b, _, _ = no_slip_coefficients(inp.alpha1, inp.alpha2, inp.dalpha1, inp.dalpha2,
                                          self.board.half_wheelbase_m)
        return Kinematics(u=state[3], theta=state[2], alpha1=inp.alpha1, alpha2=inp.alpha2,
                          a=a, b=b, board=self.board)

    def derivative(self, state: np.ndarray, inp: InputSample) -> np.ndarray:
        """d/dt of ``[x, y, theta, u]`` given the inputs at that instant."""
        _, _, theta, u = state
        M, I = self.board.mass_kg, self.board.inertia_kgm2
        a, b, da, db = no_slip_coefficients(inp.alpha1, inp.alpha2, inp.dalpha1, inp.dalpha2,
                                            self.board.half_wheelbase_m)
        kin = Kinematics(u=u, theta=theta, alpha1=inp.alpha1, alpha2=inp.alpha2, a=a, b=b,
                         board=self.board)
        # m_eff du/dt = a F_N + b T - (M a a' + I b b') u + Q_extra   (power balance)
        du = (a * inp.force + b * inp.torque - (M * a * da + I * b * db) * u
              + self.q_extra(kin)) / effective_mass(self.board, a, b)
        v = a * u
        c, s = math.cos(theta), math.sin(theta)
        return np.array([u * c - v * s, u * s + v * c, b * u, du])

    def simulate(self, inputs: InputFunction, duration_s: float, step_s: float,
                 initial_state: Sequence[float] = (0.0, 0.0, 0.0, 0.0)) -> 'Trajectory':
        """Fixed-step RK4 from ``initial_state`` over ``[0, duration_s]``.

        Returns the trajectory at every step, with the inputs evaluated at the same instants.
        """
        n = int(round(duration_s / step_s)) + 1
        t = np.arange(n) * step_s
        states = np.empty((n, 4))
        states[0] = initial_state
        half = 0.5 * step_s
        for k in range(n - 1):
            tk, xk = t[k], states[k]
            k1 = self.derivative(xk, inputs(tk))
            mid = inputs(tk + half)
            k2 = self.derivative(xk + half * k1, mid)
            k3 = self.derivative(xk + half * k2, mid)
            k4 = self.derivative(xk + step_s * k3, inputs(tk + step_s))
            states[k + 1] = xk + (step_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if not np.all(np.isfinite(states[k + 1])):
                from skate_ros.core.errors import DataError
                raise DataError(f'simulation diverged at t = {t[k + 1]:.4f} s')
        return Trajectory.from_states(self, t, states, inputs(t))


@dataclass
class Trajectory:
    """A simulated (or reconstructed) trajectory: states, derived velocities and inputs."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    u: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    inputs: InputSample

    @classmethod
    def from_states(cls, model: CasterBoard, t, states, inputs: InputSample) -> 'Trajectory':
        a, b, _, _ = no_slip_coefficients(inputs.alpha1, inputs.alpha2, inputs.dalpha1,
                                          inputs.dalpha2, model.board.half_wheelbase_m)
        u = states[:, 3]
        return cls(t=t, x=states[:, 0], y=states[:, 1], theta=states[:, 2], u=u,
                   v=a * u, omega=b * u, inputs=inputs)

    def kinetic_energy(self, board: BoardParams) -> np.ndarray:
        a, b, _, _ = no_slip_coefficients(self.inputs.alpha1, self.inputs.alpha2,
                                          self.inputs.dalpha1, self.inputs.dalpha2,
                                          board.half_wheelbase_m)
        return 0.5 * effective_mass(board, a, b) * self.u ** 2

    def as_dict(self) -> dict[str, list[float]]:
        """Plain lists for JSON (the ground truth beside a simulated session)."""
        inp = self.inputs
        return {'t_s': self.t.tolist(), 'x_m': self.x.tolist(), 'y_m': self.y.tolist(),
                'theta_rad': self.theta.tolist(), 'u_mps': self.u.tolist(),
                'v_mps': self.v.tolist(), 'omega_radps': self.omega.tolist(),
                'alpha1_rad': np.asarray(inp.alpha1).tolist(),
                'alpha2_rad': np.asarray(inp.alpha2).tolist(),
                'F_N': np.asarray(inp.force).tolist(), 'T_Nm': np.asarray(inp.torque).tolist()}
