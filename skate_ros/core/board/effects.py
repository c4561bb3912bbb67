"""Effects the reduced caster-board model lacks, as named, parameterised terms.

A *dynamic* effect is a generalized force along ``u`` (its power divided by ``u``) added to
``Q_extra``; a *measurement* effect changes what the sensors record. Names, parameters and
formulas follow docs/MODEL.md; ``s_i = u / cos(alpha_i)`` is wheel ``i``'s rolling speed.

Every effect is a frozen dataclass with its SI parameters as fields, so it serialises to the
``{"kind": ..., "parameters": {...}}`` objects of ``analyze --json`` and back.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

import numpy as np

from skate_ros.core.errors import ParameterError
from skate_ros.core.params import from_mapping, spec

GRAVITY_MPS2 = 9.81

# The speed over which the direction of a dry (speed-independent) force turns: every effect
# term with sign(u) (Coulomb rolling resistance, cornering compliance's |s_i| / u) uses
# smooth_sign(u) = tanh(u / SIGN_SPEED_MPS), so that the trajectory is differentiable in the
# parameters and in the initial speed when the board starts from rest (u0 ~ 0) or stops: with
# sign(u) the frame-step RK4 chatters there, by +-F h / m per step, and a fit's finite-difference
# Jacobian sees a different chatter at every step of f_c or u0. Bounds on the value:
# - above the RK4 step's own speed resolution: the linearised friction du/dt = -F u / (m u_eps)
#   must stay inside RK4's stability interval (h lambda < 2.78) at the 1/120 s frame step,
#   F h / (m u_eps) < 2.78; with m_eff >= M = 5 kg and F <= 2.26 f_c (two wheels, 1/|cos a_i|
#   <= 1.13 at Ito's amplitudes <= 27.8 deg) that holds up to f_c = 1.5 N per wheel at 2 mm/s;
# - below what the markers can see: a board held by friction (drive D < F) creeps at
#   u_eps artanh(D / F), under 1.5 u_eps for D < 0.9 F, i.e. 3 mm/s; before the drive first
#   exceeds the friction (under half a stride, 0.2 s at Ito's 2.5-3.1 Hz) that moves it by
#   under 0.6 mm, about the 0.5 mm marker noise (config/rider.yaml), and not at all once moving.
SIGN_SPEED_MPS = 2e-3


def smooth_sign(u, speed: float = SIGN_SPEED_MPS):
    """``tanh(u / speed)``: sign(u) away from rest (|u| > 20 speed: +-1 to double precision),
    differentiable through u = 0 (:data:`SIGN_SPEED_MPS`)."""
    return np.tanh(np.asarray(u, dtype=float) / speed)


@dataclass(frozen=True)
class Effect:
    kind: ClassVar[str] = ''
    is_dynamic: ClassVar[bool] = True

    def as_dict(self) -> dict[str, Any]:
        params = {k: (list(v) if isinstance(v, tuple) else v)
                  for k, v in dataclasses.asdict(self).items()}
        return {'kind': self.kind, 'parameters': params}


@dataclass(frozen=True)
class ViscousRolling(Effect):
    """Viscous rolling resistance ``-c_v s_i`` at each wheel, along its rolling direction."""

    kind: ClassVar[str] = 'rolling_resistance_viscous'
    c_v: float = field(metadata=spec('N s/m', 'nonnegative'))

    def generalized_force(self, kin):
        # power -c_v s_i^2 per wheel, divided by u
        return -self.c_v * kin.u * (1.0 / np.cos(kin.alpha1) ** 2 + 1.0 / np.cos(kin.alpha2) ** 2)


@dataclass(frozen=True)
class CoulombRolling(Effect):
    """Coulomb rolling resistance of constant magnitude ``f_c`` at each wheel, against the
    travel: ``sign(u)`` as :func:`smooth_sign` (turning through rest over
    :data:`SIGN_SPEED_MPS`)."""

    kind: ClassVar[str] = 'rolling_resistance_coulomb'
    f_c: float = field(metadata=spec('N', 'nonnegative'))

    def generalized_force(self, kin):
        return -self.f_c * smooth_sign(kin.u) * (1.0 / np.abs(np.cos(kin.alpha1))
                                            + 1.0 / np.abs(np.cos(kin.alpha2)))


@dataclass(frozen=True)
class AeroDrag(Effect):
    """Quadratic drag ``-c_d |V| V`` on the centre (rider and board)."""

    kind: ClassVar[str] = 'aero_drag'
    c_d: float = field(metadata=spec('kg/m', 'nonnegative'))

    def generalized_force(self, kin):
        return -self.c_d * np.abs(kin.u) * kin.u * (1.0 + kin.a ** 2) ** 1.5


@dataclass(frozen=True)
class GroundSlope(Effect):
    """A ground plane tilted by ``angle_rad``, descending towards world ``direction_rad``."""

    kind: ClassVar[str] = 'ground_slope'
    angle_rad: float = field(metadata=spec('rad'))
    direction_rad: float = field(metadata=spec('rad'))

    def validate(self, where: str) -> None:
        if abs(self.angle_rad) >= np.pi / 2:
            raise ParameterError(f'{where}: angle_rad must be within +-pi/2, got {self.angle_rad}')

    def generalized_force(self, kin):
        f = kin.board.mass_kg * GRAVITY_MPS2 * np.sin(self.angle_rad)
        rel = self.direction_rad - kin.theta  # world direction seen from the board frame
        return f * np.cos(rel) + kin.a * f * np.sin(rel)  # Q = F_x + a F_y


@dataclass(frozen=True)
class YawDamping(Effect):
    """A yaw torque ``-c_yaw omega`` (e.g. scrubbing of the wheels' contact patches)."""

    kind: ClassVar[str] = 'yaw_damping'
    c_yaw: float = field(metadata=spec('N m s/rad', 'nonnegative'))

    def generalized_force(self, kin):
        return -self.c_yaw * kin.b ** 2 * kin.u


@dataclass(frozen=True)
class MarkerOffset(Effect):
    """Both toe markers sit at their caster joint plus ``offset_m`` (board frame x, y), m."""

    kind: ClassVar[str] = 'marker_offset'
    is_dynamic: ClassVar[bool] = False
    offset_m: tuple = field(metadata=spec('m', 'list:finite'))

    def validate(self, where: str) -> None:
        if len(self.offset_m) != 2:
            raise ParameterError(f'{where}: offset_m must be [x, y], got {list(self.offset_m)}')


@dataclass(frozen=True)
class ForceTimeOffset(Effect):
    """The force channel records the true force delayed: ``F_rec(t) = F_N(t - dt_s)``."""

    kind: ClassVar[str] = 'force_time_offset'
    is_dynamic: ClassVar[bool] = False
    dt_s: float = field(metadata=spec('s'))


EFFECT_TYPES: dict[str, type[Effect]] = {
    cls.kind: cls for cls in (ViscousRolling, CoulombRolling, AeroDrag, GroundSlope, YawDamping,
                              MarkerOffset, ForceTimeOffset)}


def effect_from_dict(obj: Mapping[str, Any], where: str = 'effect') -> Effect:
    """``{"kind": ..., "parameters": {...}}`` -> the effect, validated by name."""
    if not isinstance(obj, Mapping) or 'kind' not in obj:
        raise ParameterError(f'{where}: expected {{"kind": ..., "parameters": {{...}}}}, got {obj!r}')
    kind = obj['kind']
    if kind not in EFFECT_TYPES:
        raise ParameterError(f'{where}: unknown effect kind {kind!r}; known: {sorted(EFFECT_TYPES)}')
    extra = sorted(set(obj) - {'kind', 'parameters'})
    if extra:
        raise ParameterError(f'{where}: unknown key(s) {extra}')
    return from_mapping(EFFECT_TYPES[kind], obj.get('parameters', {}), f'{where} ({kind})')


def find_effect(effects, kind: str):
    """The first effect of ``kind`` in ``effects``, or None."""
    return next((e for e in effects if e.kind == kind), None)


# ---- effects added for the residual analysis of the MuJoCo board (docs/MODEL.md, last section) ----
@dataclass(frozen=True)
class WheelInertia(Effect):
    """The wheels' spin inertia ``J / r^2 = m_w_kg`` per wheel, on the rolling speeds ``s_i``.

    Spin energy ``E_w = m_w (s_1^2 + s_2^2) / 2`` with ``s_i = u / cos(alpha_i)``; its power
    ``-m_w sum s_i ds_i/dt`` over ``u`` is the generalized force
    ``Q = -m_w [du/dt (sec^2 a1 + sec^2 a2) + u (sec^2 a1 tan a1 da1/dt + sec^2 a2 tan a2 da2/dt)]``:
    an added mass ``m_w sum sec^2 a_i`` plus a steering-rate term. It needs ``du/dt`` and the
    steering rates, so ``kin`` must carry ``du``, ``dalpha1``, ``dalpha2`` (the residual analysis
    passes them; a simulator treats the effect through :meth:`added_mass` and
    :meth:`velocity_force`).
    """

    kind: ClassVar[str] = 'wheel_inertia'
    m_w_kg: float = field(metadata=spec('kg', 'nonnegative'))

    def energy(self, kin):
        """Spin kinetic energy of both wheels, J."""
        return 0.5 * self.m_w_kg * kin.u ** 2 * (1.0 / np.cos(kin.alpha1) ** 2
                                                  + 1.0 / np.cos(kin.alpha2) ** 2)

    def added_mass(self, kin):
        """The part of ``-Q`` proportional to ``du/dt``: ``m_w (sec^2 a1 + sec^2 a2)``, kg."""
        return self.m_w_kg * (1.0 / np.cos(kin.alpha1) ** 2 + 1.0 / np.cos(kin.alpha2) ** 2)

    def velocity_force(self, kin, dalpha1, dalpha2):
        """The part of ``Q`` that does not involve ``du/dt``, N."""
        return -self.m_w_kg * kin.u * (np.tan(kin.alpha1) / np.cos(kin.alpha1) ** 2 * dalpha1
                                       + np.tan(kin.alpha2) / np.cos(kin.alpha2) ** 2 * dalpha2)

    def generalized_force(self, kin):
        missing = [n for n in ('du', 'dalpha1', 'dalpha2') if getattr(kin, n, None) is None]
        if missing:
            raise ParameterError(f'wheel_inertia needs {missing} on the kinematics (it is an '
                                 'added mass: simulate it through added_mass/velocity_force)')
        return (-self.added_mass(kin) * kin.du
                + self.velocity_force(kin, kin.dalpha1, kin.dalpha2))


EFFECT_TYPES[WheelInertia.kind] = WheelInertia


def lateral_wheel_forces(board, u, du, alpha1, alpha2, a, b, da, db, force, torque):
    """The wheels' lateral constraint forces ``(N_1, N_2)`` of the no-slip model, N.

    ``N_i`` acts at joint ``i`` (board ``x = +-d``) along the wheel's axle direction
    ``n_i = (-sin alpha_i, cos alpha_i)``. The board-y and yaw equations of motion
    ``M (dv/dt + u omega) = F_N + N_1 cos a1 + N_2 cos a2`` and
    ``I domega/dt = T + d (N_1 cos a1 - N_2 cos a2)`` with ``v = a u``, ``omega = b u`` give
    ``N_1 cos a1 = (A + B) / 2``, ``N_2 cos a2 = (A - B) / 2``,
    ``A = M (a du/dt + u da/dt + b u^2) - F_N``, ``B = (I (b du/dt + u db/dt) - T) / d``.
    """
    m, inertia, d = board.mass_kg, board.inertia_kgm2, board.half_wheelbase_m
    lat = m * (a * du + u * da + b * u * u) - force
    yaw = (inertia * (b * du + u * db) - torque) / d
    return 0.5 * (lat + yaw) / np.cos(alpha1), 0.5 * (lat - yaw) / np.cos(alpha2)


def kinematics_wheel_forces(kin, kind: str, extra: tuple = ()):
    """:func:`lateral_wheel_forces` from a kinematics record, for the slip effects.

    Raises:
        ParameterError: the record lacks what the forces (or ``extra``, more fields the
            effect ``kind`` needs) depend on: du/dt, the steering rates and the inputs.
    """
    missing = [n for n in ('du', 'da', 'db', *extra, 'force', 'torque')
               if getattr(kin, n, None) is None]
    if missing:
        raise ParameterError(f'{kind} needs {missing} on the kinematics (the lateral wheel '
                             'forces depend on du/dt, the steering rates and the inputs)')
    return lateral_wheel_forces(kin.board, kin.u, kin.du, kin.alpha1, kin.alpha2, kin.a,
                                kin.b, kin.da, kin.db, kin.force, kin.torque)


@dataclass(frozen=True)
class CorneringCompliance(Effect):
    """Lateral slip of the wheels: slip angle ``beta_i = N_i / C_alpha`` (cornering stiffness).

    Each wheel's contact point creeps across its rolling direction at ``|s_i| beta_i`` while it
    carries the lateral force ``N_i`` (:func:`lateral_wheel_forces`); the force then does the
    work ``-|s_i| N_i^2 / C_alpha`` per second, so
    ``Q = -(|s_1| N_1^2 + |s_2| N_2^2) / (C_alpha u)
    = -sign(u) sum N_i^2 / (C_alpha |cos a_i|)``, sign(u) as :func:`smooth_sign`. The toe
    markers' velocity directions are the slipping wheels' ones (what ``observe`` reads as
    alpha_i), so the kinematics stay consistent and the effect shows only in the power balance.
    It needs ``du``, ``da``, ``db``, ``force`` and ``torque`` on the kinematics (the residual
    analysis and :class:`skate_ros.core.board.inertial.InertialCasterBoard` pass them).
    """

    kind: ClassVar[str] = 'cornering_compliance'
    C_alpha_N_per_rad: float = field(metadata=spec('N/rad', 'positive'))

    @staticmethod
    def slip_power_per_compliance(kin):
        """``sum |s_i| N_i^2``, W per (rad/N): the dissipated power times ``C_alpha``."""
        n1, n2 = kinematics_wheel_forces(kin, 'cornering_compliance')
        s1, s2 = np.abs(kin.u / np.cos(kin.alpha1)), np.abs(kin.u / np.cos(kin.alpha2))
        return s1 * n1 ** 2 + s2 * n2 ** 2

    def generalized_force(self, kin):
        # |s_i| / u = sign(u) / |cos a_i|, with sign(u) as smooth_sign (through rest)
        n1, n2 = kinematics_wheel_forces(kin, 'cornering_compliance')
        per_compliance = (n1 ** 2 / np.abs(np.cos(kin.alpha1))
                          + n2 ** 2 / np.abs(np.cos(kin.alpha2)))
        return -smooth_sign(kin.u) * per_compliance / self.C_alpha_N_per_rad


EFFECT_TYPES[CorneringCompliance.kind] = CorneringCompliance


@dataclass(frozen=True)
class LateralCreep(Effect):
    """Lateral creep of the wheels' contacts: slip *velocity* ``k N_i`` across each wheel.

    A soft (compliant, viscoelastic) contact that carries the lateral force ``N_i``
    (:func:`lateral_wheel_forces`) lets its contact point creep along the axle direction at a
    velocity proportional to the force, ``sigma_i = -k N_i`` (``k = k_creep_m_per_Ns``, m/s per
    N; ``1/k`` is a lateral damping coefficient in N s/m), whatever the rolling speed. The force
    then does the work ``-k N_i^2`` per second, so ``Q = -k (N_1^2 + N_2^2) / u``. Against
    ``cornering_compliance`` (slip angle ``N_i / C_alpha``, power ``|s_i| N_i^2 / C_alpha``) the
    dissipated power does not grow with the rolling speed at a given force. As there, the toe
    markers move with the creeping joints, so ``observe`` reads ``alpha_i`` as the velocity
    direction and the effect shows only in the power balance; it needs ``du``, ``da``, ``db``,
    ``force`` and ``torque`` on the kinematics.

    At ``u -> 0`` the power stays finite while ``u`` does not carry it: a one-degree-of-freedom
    model cannot represent a board creeping sideways at rest. :meth:`generalized_force` takes a
    ``min_speed_mps`` below which the power is scaled by ``(u / min_speed)^2`` (a simulator's
    regularisation; the residual analysis only uses frames above its own minimum speed).
    """

    kind: ClassVar[str] = 'lateral_creep'
    k_creep_m_per_Ns: float = field(metadata=spec('m/(N s)', 'nonnegative'))

    @staticmethod
    def creep_power_per_compliance(kin):
        """``N_1^2 + N_2^2``, W per (m/(N s)): the dissipated power over ``k``."""
        n1, n2 = kinematics_wheel_forces(kin, 'lateral_creep')
        return n1 ** 2 + n2 ** 2

    def generalized_force(self, kin, min_speed_mps: float = 0.0):
        power = -self.k_creep_m_per_Ns * self.creep_power_per_compliance(kin)
        u = np.asarray(kin.u, dtype=float)
        scale = np.maximum(np.abs(u), min_speed_mps)
        safe = np.where(scale > 0.0, scale, 1.0)
        return np.where(scale > 0.0, power * u / safe ** 2, 0.0)


EFFECT_TYPES[LateralCreep.kind] = LateralCreep


@dataclass(frozen=True)
class ContactLag(Effect):
    """The contact's velocity direction lags the wheel's heading by ``tau_s`` (a relaxation time).

    A contact that takes the time ``tau`` to realign its velocity with the wheel lets wheel ``i``
    slip across at ``sigma_i = -tau s_i Omega_i`` whenever its heading turns at
    ``Omega_i = omega + dalpha_i/dt`` (slip angle ``-tau Omega_i``: the velocity points where the
    wheel pointed ``tau`` ago). The lateral force ``N_i`` (:func:`lateral_wheel_forces`) then
    does the work ``-tau N_i s_i Omega_i`` per second, so
    ``Q = -tau sum N_i s_i Omega_i / u = -tau sum N_i Omega_i / cos(alpha_i)``. A soft contact
    whose constraint relaxes with a time constant (MuJoCo's solref) has exactly this law; against
    ``lateral_creep`` its slip follows the wheel's turning, not the force. As for the other slip
    effects the toe markers move with the slipping joints, so the effect shows only in the power
    balance; it needs ``du``, ``da``, ``db``, ``dalpha1``, ``dalpha2``, ``force`` and ``torque`` on
    the kinematics.
    """

    kind: ClassVar[str] = 'contact_lag'
    tau_s: float = field(metadata=spec('s', 'nonnegative'))

    @staticmethod
    def lag_power_per_time(kin):
        """``sum N_i s_i Omega_i``, W per s: the dissipated power over ``tau``."""
        return ContactLag.lag_force_per_time(kin) * kin.u

    @staticmethod
    def lag_force_per_time(kin):
        """``sum N_i Omega_i / cos(alpha_i)``, N per s: the power over ``tau u`` (finite at
        ``u = 0``: the slip velocity is proportional to the rolling speed)."""
        n1, n2 = kinematics_wheel_forces(kin, 'contact_lag', ('dalpha1', 'dalpha2'))
        omega = kin.b * kin.u
        return (n1 * (omega + kin.dalpha1) / np.cos(kin.alpha1)
                + n2 * (omega + kin.dalpha2) / np.cos(kin.alpha2))

    def generalized_force(self, kin):
        return -self.tau_s * self.lag_force_per_time(kin)


EFFECT_TYPES[ContactLag.kind] = ContactLag


def lag_kinematics(tau, u, alpha1, alpha2, dalpha1, dalpha2, a, b, da, db, d: float):
    """The board's kinematic coefficients when its wheels' contacts lag by ``tau`` (ContactLag).

    The contact of wheel ``i`` moves where its heading pointed ``tau`` earlier: in the world
    frame its velocity direction is ``theta(t - tau) + h_i(t - tau)`` (``h_i`` the wheel's heading
    relative to the board), so relative to the board it is
    ``h_i(t - tau) - tau omega`` to first order in ``tau``. The heading's own delay is a phase
    shift of a sinusoidal heading (what the input model's ``alpha_i`` carries), but ``tau omega``
    is not: the yaw rate grows with the speed, so at 3.5 m/s the velocity directions lag the
    sinusoid by a further 0.3 deg rms (MuJoCo's board, docs/ANALYSIS.md). With
    ``eps = tau omega`` common to both wheels, ``tan(alpha_i - eps) = tan alpha_i - eps sec^2
    alpha_i`` gives (first order in ``tau``, ``omega = b u``)

    ``a' = a - tau b u S / 2``, ``b' = b - tau b u D``, ``S = sec^2 a1 + sec^2 a2``,
    ``D = (sec^2 a1 - sec^2 a2) / (2 d)``,

    with ``v = a' u``, ``omega = b' u``. They depend on ``u``, so the power balance of
    ``E = M (u^2 + v^2) / 2 + I omega^2 / 2`` reads
    ``[M (1 + a'^2 + a' u da'/du) + I (b'^2 + b' u db'/du)] du/dt
    = a' F_N + b' T - (M a' da'/dt + I b' db'/dt) u + Q``.

    Returns ``(a', b', da'/dt, db'/dt, a' u da'/du, b' u db'/du)`` (the last two enter the mass
    as ``M`` and ``I`` times them).
    """
    return lagged_coefficients(tau, u, np.cos(alpha1), np.cos(alpha2), dalpha1, dalpha2,
                               a, b, da, db, d)


def lagged_coefficients(tau, u, c1, c2, dalpha1, dalpha2, a, b, da, db, d: float):
    """:func:`lag_kinematics` from the wheel angles' cosines ``c1, c2`` (their tangents are
    ``a +- b d``). Plain arithmetic, so that the same code serves numpy arrays, floats and the
    whole-session likelihood's compiled integration (which compiles it with numba)."""
    t1, t2 = a + b * d, a - b * d
    sec1, sec2 = 1.0 / (c1 * c1), 1.0 / (c2 * c2)
    s = sec1 + sec2
    dd = (sec1 - sec2) / (2.0 * d)
    ds = 2.0 * (sec1 * t1 * dalpha1 + sec2 * t2 * dalpha2)
    ddd = (sec1 * t1 * dalpha1 - sec2 * t2 * dalpha2) / d
    tu = tau * u
    a_l = a - 0.5 * tu * b * s
    b_l = b - tu * b * dd
    da_l = da - 0.5 * tu * (db * s + b * ds)
    db_l = db - tu * (db * dd + b * ddd)
    return a_l, b_l, da_l, db_l, -0.5 * a_l * tu * b * s, -b_l * tu * b * dd
