"""Rosatello's skateboard speed-wobble models, linearized, as poles, margins and critical speeds.

Model 1 (rider rigid with the board, Rosatello eqs. 23-24): one tilt coordinate ``gamma``,
characteristic polynomial ``A0 s^2 + B0 s + C0``. Model 2 (rider free about the board's x axis,
``q = [gamma, phi]``, ankle torque ``T_B`` of eq. 26 in the loop): a quartic, or degree
``4 + pade_order`` with the neural-delay extension. The matrices here are the closed forms of
:mod:`skate_ros.core.wobble.wobble_derivation` (derived with sympy from the energies; the tests check
that both agree); docs/WOBBLE.md lists where they differ from the printed equations.

Conventions: SI units, radians; ``gamma`` and ``phi`` positive when the board/rider lean
towards board ``-y`` (right, REP-103), as in Rosatello's eqs. (13) and (19).

One evaluation of :func:`model1_poles` or :func:`model2_poles` takes tens of microseconds;
critical speeds are cached per parameter set, so a 120 Hz monitor can call
:meth:`WobbleAnalyzer.at_speed` every frame.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import os
from typing import Any, Mapping

import numpy as np

from skate_ros.core import params as _params
from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.wobble.linear import PoleMargin, companion_matrix, critical_speeds, polynomial_poles, \
    second_order_charpoly, state_space_poles
from skate_ros.core.params import spec

__all__ = ['RosatelloParams', 'model1_coefficients', 'model1_matrices', 'model1_poles',
           'model1_stability', 'model1_critical_stiffness', 'model1_critical_speed',
           'model2_matrices', 'model2_state_matrix', 'model2_charpoly', 'model2_poles',
           'in_band', 'wobble_track', 'model2_wobble_pole', 'model2_wobble_margin',
           'model2_critical_wobble_speed', 'model2_divergence_rate', 'model2_self_stable_speed',
           'WobbleState', 'WobbleAnalyzer', 'DEFAULT_CONFIG']

DEFAULT_CONFIG = 'rosatello.yaml'
# YAML keys in degrees (as Table 1 prints them) -> fields in radians
_DEGREE_KEYS = {'lambda_f_deg': 'lambda_f', 'lambda_r_deg': 'lambda_r'}


@dataclasses.dataclass(frozen=True)
class RosatelloParams:
    """Rosatello's skateboard-rider parameters (Table 1), Model 2 controller, analysis set-up.

    Field names follow the paper's symbols. ``W_v = 1 - W_s`` is derived, not stored, so the
    weights always sum to one. In YAML the pivot angles are given in degrees
    (``lambda_f_deg``, ``lambda_r_deg``); inside they are radians.
    """

    g: float = dataclasses.field(metadata=spec('m/s^2', 'positive', 'gravity'))
    m_B: float = dataclasses.field(metadata=spec('kg', 'positive', 'board mass'))
    m_R: float = dataclasses.field(metadata=spec('kg', 'positive', 'rider mass'))
    a: float = dataclasses.field(metadata=spec('m', 'positive', 'wheelbase'))
    l: float = dataclasses.field(metadata=spec('m', 'positive', 'rider COM height above board'))
    h: float = dataclasses.field(metadata=spec('m', 'positive', 'board height above axles'))
    p: float = dataclasses.field(metadata=spec('m', 'finite', 'rider COM ahead of board centre'))
    lambda_f: float = dataclasses.field(metadata=spec('rad', 'positive', 'front pivot angle'))
    lambda_r: float = dataclasses.field(metadata=spec('rad', 'positive', 'rear pivot angle'))
    I_Bx: float = dataclasses.field(metadata=spec('kg m^2', 'positive', 'board roll inertia'))
    I_Rx: float = dataclasses.field(metadata=spec('kg m^2', 'positive', 'rider roll inertia'))
    m_f: float = dataclasses.field(metadata=spec('kg', 'nonnegative', 'feet mass (Model 2)'))
    I_fx: float = dataclasses.field(metadata=spec('kg m^2', 'nonnegative', 'feet roll inertia'))
    k_gamma: float = dataclasses.field(metadata=spec('N m/rad', 'positive', 'truck stiffness'))
    mu: float = dataclasses.field(metadata=spec('1', 'positive', 'k_gamma_f / k_gamma_r'))
    K_p: float = dataclasses.field(metadata=spec('N m/rad', 'nonnegative', 'active P gain'))
    K_d: float = dataclasses.field(metadata=spec('N m s/rad', 'nonnegative', 'active D gain'))
    K: float = dataclasses.field(metadata=spec('N m/rad', 'nonnegative', 'passive stiffness'))
    C: float = dataclasses.field(metadata=spec('N m s/rad', 'nonnegative', 'passive damping'))
    W_s: float = dataclasses.field(metadata=spec('1', 'nonnegative', 'somatosensory weight'))
    delay_s: float = dataclasses.field(metadata=spec('s', 'nonnegative', 'neural delay'))
    pade_order: int = dataclasses.field(metadata=spec('1', 'int>0', 'Pade order of the delay'))
    u_max: float = dataclasses.field(metadata=spec('m/s', 'positive', 'top of the speed scan'))
    u_step: float = dataclasses.field(metadata=spec('m/s', 'positive', 'speed scan spacing'))
    wobble_f_min_hz: float = dataclasses.field(
        metadata=spec('Hz', 'positive', 'slowest oscillation counted as wobble'))
    wobble_f_max_hz: float = dataclasses.field(
        metadata=spec('Hz', 'positive', 'fastest oscillation counted as wobble'))
    u_report: float = dataclasses.field(
        metadata=spec('m/s', 'nonnegative', 'speed reported when none is asked for'))
    u_valid_max: float = dataclasses.field(
        metadata=spec('m/s', 'positive', 'fastest speed the models are evaluated at'))

    def validate(self, where: str = '') -> None:
        """Cross-field checks (called by :func:`skate_ros.core.params.from_mapping`)."""
        where = where or type(self).__name__
        for name in ('lambda_f', 'lambda_r'):
            value = getattr(self, name)
            if not 0.0 < value < math.pi / 2:
                raise ParameterError(f'{where}: {name} must be in (0, 90) deg, got '
                                     f'{math.degrees(value):.6g} deg')
        if self.W_s > 1.0:
            raise ParameterError(f'{where}: W_s must be in [0, 1] (W_v = 1 - W_s), got {self.W_s}')
        if self.m_f >= self.m_R:
            raise ParameterError(f'{where}: m_f ({self.m_f} kg) must be below m_R ({self.m_R} kg)')
        if self.I_fx >= self.I_Rx:
            raise ParameterError(f'{where}: I_fx ({self.I_fx}) must be below I_Rx ({self.I_Rx})')
        if self.wobble_f_max_hz <= self.wobble_f_min_hz:
            raise ParameterError(f'{where}: wobble_f_max_hz ({self.wobble_f_max_hz}) must exceed '
                                 f'wobble_f_min_hz ({self.wobble_f_min_hz})')
        if self.u_step >= self.u_max:
            raise ParameterError(f'{where}: u_step ({self.u_step}) must be below u_max '
                                 f'({self.u_max})')

    @property
    def W_v(self) -> float:
        """Visual + vestibular weight, ``1 - W_s``."""
        return 1.0 - self.W_s

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], where: str = '') -> RosatelloParams:
        """Build from a (possibly sectioned) ``ros__parameters`` mapping, degrees converted.

        Raises:
            ParameterError: unknown, repeated, missing or invalid keys, each named.
        """
        where = where or cls.__name__
        if not isinstance(mapping, Mapping):
            raise ParameterError(f'{where}: expected a mapping, got {type(mapping).__name__}')
        flat: dict[str, Any] = {}
        for dotted, value in _params.flatten(mapping).items():
            key = dotted.rsplit('.', 1)[-1]   # sections (board:, rider:, ...) only group keys
            if key in flat:
                raise ParameterError(f'{where}: parameter {key!r} given twice (at {dotted!r})')
            flat[key] = value
        fields = {f.name for f in dataclasses.fields(cls)}
        known = (fields - set(_DEGREE_KEYS.values())) | set(_DEGREE_KEYS)
        unknown = sorted(set(flat) - known - fields)
        if unknown:
            raise ParameterError(f'{where}: unknown parameter(s) {unknown}; '
                                 f'known: {sorted(known)}')
        for deg_key, field in _DEGREE_KEYS.items():
            if deg_key in flat:
                if field in flat:
                    raise ParameterError(f'{where}: give {deg_key!r} or {field!r}, not both')
                value = flat.pop(deg_key)
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ParameterError(f'{where}: {deg_key} must be a number, got {value!r}')
                flat[field] = math.radians(value)
        return _params.from_mapping(cls, flat, where)

    @classmethod
    def from_config(cls, path: str | os.PathLike | None = None) -> RosatelloParams:
        """Load ``config/rosatello.yaml`` (Table 1 and the Model 2 controller) or ``path``."""
        name = DEFAULT_CONFIG if path is None else path
        mapping = _params.load_ros_parameters(name)
        return cls.from_mapping(mapping, where=str(_params.config_path(name)))

    def with_overrides(self, **overrides: Any) -> RosatelloParams:
        """A validated copy with fields replaced (radians for the pivot angles)."""
        return _params.with_overrides(self, **overrides)

    @property
    def eps(self) -> float:
        """Eq. (24) ``eps = (mu+1)/(4 mu) (c_f - c_r mu)``: speed-proportional tilt damping."""
        return (self.mu + 1) / (4 * self.mu) * (math.tan(self.lambda_f)
                                                - math.tan(self.lambda_r) * self.mu)

    @property
    def eta(self) -> float:
        """Eq. (24) ``eta = (mu+1)/(2 mu) (c_f + c_r mu)``: steer per unit tilt, both trucks."""
        return (self.mu + 1) / (2 * self.mu) * (math.tan(self.lambda_f)
                                                + math.tan(self.lambda_r) * self.mu)


def _speed(u: float) -> float:
    try:
        u = float(u)
    except (TypeError, ValueError):
        raise DataError(f'speed must be a number, got {u!r}') from None
    if not math.isfinite(u) or u < 0.0:
        raise DataError(f'speed must be finite and >= 0 m/s, got {u}')
    return u


# ---------------------------------------------------------------------------------- Model 1

def model1_coefficients(prm: RosatelloParams, u: float) -> tuple[float, float, float]:
    """``(A0, B0, C0)`` of eq. (23): ``A0 gamma'' + B0 gamma' + C0 gamma = 0`` at speed ``u``."""
    u = _speed(u)
    big_l = prm.h + prm.l
    mass_moment = prm.m_R * big_l + prm.m_B * prm.h     # first moment of mass about the axles
    a0 = prm.I_Bx + prm.I_Rx + prm.m_R * big_l ** 2 + prm.m_B * prm.h ** 2
    b0 = (prm.m_R * big_l * (prm.eps + prm.eta * prm.p / prm.a) + prm.m_B * prm.h * prm.eps) * u
    c0 = prm.k_gamma - prm.g * mass_moment + prm.eta * u ** 2 / prm.a * mass_moment
    return a0, b0, c0


def model1_matrices(prm: RosatelloParams, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Model 1 as 1x1 ``(M, C, K)`` (for the generic second-order route)."""
    return tuple(np.array([[v]]) for v in model1_coefficients(prm, u))


def model1_poles(prm: RosatelloParams, u: float) -> PoleMargin:
    """Poles of Model 1 at speed ``u`` (m/s), roots of ``A0 s^2 + B0 s + C0``."""
    return polynomial_poles(model1_coefficients(prm, u))


def model1_stability(prm: RosatelloParams, u: float, rtol: float = 1e-12) -> str:
    """``'stable'``, ``'marginal'`` or ``'unstable'`` from the signs of ``A0, B0, C0``.

    A quadratic with ``A0 > 0`` is stable iff ``B0 > 0`` and ``C0 > 0`` (Routh-Hurwitz); this is
    exact where the pole real parts are zero up to round-off (the symmetric board). A
    coefficient within ``rtol`` of the scale of its terms counts as zero.
    """
    _, b0, c0 = model1_coefficients(prm, u)
    mass_moment = prm.m_R * (prm.h + prm.l) + prm.m_B * prm.h
    b_scale = mass_moment * (abs(prm.eps) + prm.eta * abs(prm.p) / prm.a) * u
    c_scale = prm.k_gamma + mass_moment * (prm.g + prm.eta * u ** 2 / prm.a)
    b_zero, c_zero = abs(b0) <= rtol * b_scale, abs(c0) <= rtol * c_scale
    if (b0 < 0 and not b_zero) or (c0 < 0 and not c_zero):
        return 'unstable'
    return 'marginal' if b_zero or c_zero else 'stable'


def model1_critical_stiffness(prm: RosatelloParams) -> float:
    """``k_cr = g (m_R L + m_B h)``: truck stiffness that makes ``C0 = 0`` at rest (N m/rad)."""
    return prm.g * (prm.m_R * (prm.h + prm.l) + prm.m_B * prm.h)


def model1_critical_speed(prm: RosatelloParams) -> float:
    """Speed where ``C0 = 0`` (m/s): the static (capsize) mode turns oscillatory above it.

    Above this speed Model 1 is stable if ``B0 > 0`` (see :func:`model1_stability`), marginal
    if ``B0 = 0`` (the symmetric board) and unstable at every speed if ``B0 < 0``. Returns 0.0
    when ``k_gamma >= k_cr``. This is not where the discriminant ``B0^2 - 4 A0 C0`` vanishes:
    that marks where the roots turn complex (docs/WOBBLE.md).
    """
    mass_moment = prm.m_R * (prm.h + prm.l) + prm.m_B * prm.h
    deficit = model1_critical_stiffness(prm) - prm.k_gamma
    if deficit <= 0.0:
        return 0.0
    # C0 = -deficit + eta u^2 / a * mass_moment = 0; eta > 0 for pivot angles in (0, 90) deg
    return math.sqrt(deficit * prm.a / (prm.eta * mass_moment))


# ---------------------------------------------------------------------------------- Model 2

def _model2_parts(prm: RosatelloParams, u: float):
    """Mechanical ``M, C, K`` plus the passive and active ankle-torque rows of Model 2.

    ``T_B = T_a + T_p`` acts on the board as ``+T_B`` and on the rider as ``-T_B`` (``b``
    below), the restoring sign (the printed ``Q_2`` sign destabilizes; docs/WOBBLE.md).
    """
    u = _speed(u)
    m_bp, m_rp = prm.m_B + prm.m_f, prm.m_R - prm.m_f             # eq. (15)
    i_bp, i_rp = prm.I_Bx + prm.I_fx, prm.I_Rx - prm.I_fx         # eq. (16)
    m, h, l, eps, eta = prm.m_B + prm.m_R, prm.h, prm.l, prm.eps, prm.eta
    lateral = eps + eta * prm.p / prm.a     # lateral velocity of R per unit speed and tilt
    mass = np.array([[i_bp + m * h * h, m_rp * h * l],
                     [m_rp * h * l, i_rp + m_rp * l * l]])
    damp = u * np.array([[(m * eps + m_rp * eta * prm.p / prm.a) * h, 0.0],
                         [m_rp * l * lateral, 0.0]])
    centripetal = eta * u * u / prm.a
    stiff = np.array([[prm.k_gamma - m * prm.g * h + m * h * centripetal, 0.0],
                      [m_rp * l * centripetal, -m_rp * prm.g * l]])
    b = np.array([1.0, -1.0])
    # eq. (26) split: active T_a = K_p e + K_d e', e = phi - W_s gamma; passive T_p on phi - gamma
    active_k = np.array([-prm.K_p * prm.W_s, prm.K_p])
    active_c = np.array([-prm.K_d * prm.W_s, prm.K_d])
    passive_k = np.array([-prm.K, prm.K])
    passive_c = np.array([-prm.C, prm.C])
    return mass, damp, stiff, b, (active_k, active_c), (passive_k, passive_c)


def model2_matrices(prm: RosatelloParams, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-loop Model 2 without delay as ``M q'' + C q' + K q = 0``, ``q = [gamma, phi]``."""
    mass, damp, stiff, b, (ak, ac), (pk, pc) = _model2_parts(prm, u)
    return mass, damp - np.outer(b, ac + pc), stiff - np.outer(b, ak + pk)


@functools.lru_cache(maxsize=64)
def _pade(delay: float, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """State-space ``(A, B, C, D)`` of the order-``order`` Pade approximation of ``exp(-s delay)``.

    ``N(s)/D(s)`` with ``c_k = (2n-k)! n! / ((2n)! k! (n-k)!)``, ``N = sum c_k (-delay s)^k``,
    ``D = sum c_k (delay s)^k``; controllable canonical form of ``N/D``.
    """
    n = order
    fac = math.factorial
    c = [fac(2 * n - k) * fac(n) / (fac(2 * n) * fac(k) * fac(n - k)) for k in range(n + 1)]
    den = np.array([c[k] * delay ** k for k in range(n + 1)])          # ascending powers
    num = np.array([c[k] * (-delay) ** k for k in range(n + 1)])
    den, num = den / den[n], num / den[n]                               # monic denominator
    d = num[n]
    r = num[:n] - d * den[:n]
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -den[:n]
    b = np.zeros(n)
    b[-1] = 1.0
    return a, b, r, d


def model2_state_matrix(prm: RosatelloParams, u: float) -> np.ndarray:
    """Closed-loop state matrix of Model 2, state ``[gamma, phi, gamma', phi', z]``.

    ``z`` are the ``pade_order`` states of the delayed active torque (absent when
    ``delay_s = 0``). The passive torque ``K, C`` is muscle-intrinsic and not delayed; the
    active PD torque is, as in Peterka-type balance models (documented extension).
    """
    if prm.delay_s == 0.0:
        return companion_matrix(*model2_matrices(prm, u))
    mass, damp, stiff, b, (ak, ac), (pk, pc) = _model2_parts(prm, u)
    plant = companion_matrix(mass, damp - np.outer(b, pc), stiff - np.outer(b, pk))
    a_d, b_d, c_d, d_d = _pade(prm.delay_s, prm.pade_order)
    n = a_d.shape[0]
    y = np.concatenate([ak, ac])                      # undelayed active torque = y . x
    g = np.concatenate([np.zeros(2), np.linalg.solve(mass, b)])   # x' gains g * T_a
    top = np.hstack([plant + d_d * np.outer(g, y), np.outer(g, c_d)])
    bottom = np.hstack([np.outer(b_d, y), a_d])
    return np.vstack([top, bottom])


def model2_charpoly(prm: RosatelloParams, u: float) -> np.ndarray:
    """Quartic ``det(M s^2 + C s + K)`` of Model 2 without delay (eq. 27), highest power first.

    Raises:
        ParameterError: ``delay_s > 0`` (use :func:`model2_state_matrix`).
    """
    if prm.delay_s != 0.0:
        raise ParameterError(f'delay_s = {prm.delay_s}: the quartic (eq. 27) has no delay')
    return second_order_charpoly(*model2_matrices(prm, u))


def model2_poles(prm: RosatelloParams, u: float) -> PoleMargin:
    """Poles of closed-loop Model 2 at speed ``u`` (m/s), neural delay included if set."""
    return state_space_poles(model2_state_matrix(prm, u))


# ------------------------------------------------------------------- the wobble mode, tracked

_MAX_SPLITS = 8   # halvings of a tracking step before the nearest pole is taken as it is


def _upper(poles: np.ndarray) -> np.ndarray:
    """One pole of each conjugate pair (Im > 0) and the real poles (Im = 0)."""
    return poles[poles.imag >= 0.0]


def _follow(prm: RosatelloParams, u0: float, s0: complex, u1: float, depth: int = 0) -> complex:
    """The pole at ``u1`` continuous with pole ``s0`` at ``u0``.

    The nearest pole is taken when it is unambiguous (at most half as far as the next
    nearest); otherwise the step is halved, so that two modes passing close to each other
    (the W_s = 0 veering near 4 m/s) are told apart by their paths, not by a guess.
    """
    cand = _upper(model2_poles(prm, u1).poles)
    d = np.abs(cand - s0)
    order = np.argsort(d)
    if cand.size < 2 or d[order[0]] <= 0.5 * d[order[1]] or depth >= _MAX_SPLITS:
        return complex(cand[order[0]])
    mid = 0.5 * (u0 + u1)
    return _follow(prm, mid, _follow(prm, u0, s0, mid, depth + 1), u1, depth + 1)


def in_band(prm: RosatelloParams, pole: complex | None) -> bool:
    """An oscillatory pole whose frequency lies in ``[wobble_f_min_hz, wobble_f_max_hz]``."""
    if pole is None or not pole.imag > 0.0:
        return False
    f = pole.imag / (2.0 * math.pi)
    return prm.wobble_f_min_hz <= f <= prm.wobble_f_max_hz


@functools.lru_cache(maxsize=64)
def wobble_track(prm: RosatelloParams, u_max: float | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Model 2's wobble mode followed over ``[0, u_max]`` every ``u_step`` (docs/WOBBLE.md).

    The wobble is identified where it is unambiguous, at the top of the scan: the oscillatory
    pole (Im > 0) of largest real part there. It is then followed down in speed by
    continuity (:func:`_follow`) until its frequency falls below ``wobble_f_min_hz``; below
    that speed there is no wobble mode. A real pole is never the wobble.

    Returns:
        ``(speeds, poles)``: the grid (m/s) and the tracked pole there (complex, 1/s; NaN
        where the mode does not exist). In-band or not is :func:`in_band`'s question.
    """
    top = prm.u_max if u_max is None else float(u_max)
    n = max(2, int(math.ceil(top / prm.u_step - 1e-9)) + 1)
    speeds = np.linspace(0.0, top, n)
    poles = np.full(n, complex(math.nan, math.nan))
    at_top = model2_poles(prm, float(speeds[-1])).poles
    oscillatory = at_top[at_top.imag > 0.0]
    if oscillatory.size == 0:
        return speeds, poles
    s = complex(oscillatory[np.argmax(oscillatory.real)])
    poles[-1] = s
    w_min = 2.0 * math.pi * prm.wobble_f_min_hz
    for k in range(n - 2, -1, -1):
        s = _follow(prm, float(speeds[k + 1]), s, float(speeds[k]))
        if s.imag < w_min:
            break                      # the mode has left the band: none at lower speeds
        poles[k] = s
    speeds.flags.writeable = poles.flags.writeable = False
    return speeds, poles


def model2_wobble_pole(prm: RosatelloParams, u: float,
                       poles: np.ndarray | None = None) -> complex | None:
    """Model 2's wobble pole at ``u`` (1/s): the tracked mode, if it exists there and its
    frequency is in the band; None otherwise. ``poles``: Model 2's poles at ``u`` if known."""
    u = _speed(u)
    speeds, track = wobble_track(prm)
    if u > speeds[-1]:                 # beyond the scan: follow on from its top
        if u > prm.u_valid_max:        # the follow costs a step per u_step: bound it (a scan
                                       # to a higher u_max still covers what it scanned)
            raise DataError(f'speed {u:.6g} m/s is beyond the fastest the models are '
                            f'evaluated at (u_valid_max {prm.u_valid_max:g} m/s): not a '
                            f'board speed')
        s = track[-1]
        if not math.isfinite(s.real):
            return None
        n = int(math.ceil((u - speeds[-1]) / prm.u_step)) + 1
        steps = np.linspace(float(speeds[-1]), u, n)
        for a, b in zip(steps, steps[1:]):
            s = _follow(prm, float(a), s, float(b))
        return s if in_band(prm, s) else None
    k = min(int(np.searchsorted(speeds, u, side='right')) - 1, len(speeds) - 2)
    lo, hi = track[k], track[k + 1]
    known = [z for z in (lo, hi) if math.isfinite(z.real)]
    if not known:
        return None
    w = (u - speeds[k]) / (speeds[k + 1] - speeds[k])
    guess = lo + w * (hi - lo) if len(known) == 2 else known[0]
    cand = _upper(model2_poles(prm, u).poles if poles is None else poles)
    s = complex(cand[np.argmin(np.abs(cand - guess))])
    return s if in_band(prm, s) else None


def model2_wobble_margin(prm: RosatelloParams, u: float) -> float:
    """Real part of Model 2's wobble pole at ``u`` (1/s); ``-inf`` where no wobble mode exists."""
    pole = model2_wobble_pole(prm, u)
    return -math.inf if pole is None else pole.real


@functools.lru_cache(maxsize=256)
def model2_critical_wobble_speed(prm: RosatelloParams, u_max: float | None = None) -> float | None:
    """Lowest speed in ``(0, u_max]`` where the wobble mode's real part turns positive (m/s).

    A grid scan at ``prm.u_step`` from ``prm.u_step`` brackets the onset, Brent's method refines
    it. Returns None if the wobble mode stays stable up to ``u_max`` (default ``prm.u_max``),
    and ``prm.u_step`` if it is already unstable there. Cached per parameter set.
    """
    top = prm.u_max if u_max is None else float(u_max)
    if not math.isfinite(top) or top <= prm.u_step:
        raise ParameterError(f'u_max must exceed u_step = {prm.u_step} m/s, got {u_max}')
    scan = prm.with_overrides(u_max=top) if top != prm.u_max else prm
    if model2_wobble_margin(scan, prm.u_step) > 0.0:
        return prm.u_step
    found = critical_speeds(lambda v: model2_wobble_margin(scan, v), prm.u_step, top,
                            prm.u_step, direction=+1, xtol=1e-9)
    # a mode that enters its band already growing (a delayed balance loop) has no zero
    # crossing: its onset is where it enters, to the scan's step
    speeds, track = wobble_track(scan)
    growing = [float(u) for u, z in zip(speeds, track) if u >= prm.u_step and z.real > 0.0
               and in_band(scan, complex(z))]
    onsets = found + growing[:1]
    return min(onsets) if onsets else None


def model2_divergence_rate(prm: RosatelloParams, u: float) -> float | None:
    """Largest real part of Model 2's real poles at ``u`` (1/s) when positive: the board and
    rider falling over without oscillating; None if no real pole is unstable."""
    s = model2_poles(prm, u).poles
    real = s[s.imag == 0.0].real
    top = float(real.max()) if real.size else -math.inf
    return top if top > 0.0 else None


@functools.lru_cache(maxsize=256)
def model2_self_stable_speed(prm: RosatelloParams) -> float:
    """Speed above which Model 2 has no unstable real pole (m/s); 0.0 if it has none at rest.

    Below it the rider balances a slow divergence (+1.8 1/s at 0.35 m/s for W_s = 0.5), as
    every rider does when starting off: that is no wobble. Scanned at ``u_step`` from rest
    to the first speed without one, refined by Brent's method where the pole crosses zero.
    """
    def rate(v: float) -> float:
        r = model2_divergence_rate(prm, v)
        if r is not None:
            return r
        s = model2_poles(prm, v).poles
        real = s[s.imag == 0.0].real
        return float(real.max()) if real.size else -math.inf

    if rate(0.0) <= 0.0:
        return 0.0
    grid = np.arange(prm.u_step, prm.u_max + 0.5 * prm.u_step, prm.u_step)
    prev = 0.0
    for u in grid:
        r = rate(float(u))
        if not r > 0.0:
            if math.isfinite(r):
                from scipy.optimize import brentq
                return float(brentq(rate, prev, float(u), xtol=1e-9))
            return float(u)            # the pole left the real axis: grid precision
        prev = float(u)
    return float(prm.u_max)


# --------------------------------------------------------------------------------- analyzer

@dataclasses.dataclass(frozen=True)
class WobbleState:
    """Both models at one speed. Speed margins are positive on the safe side.

    Attributes:
        speed_mps: the speed analysed (m/s).
        model1, model2: the poles of each model.
        model1_stability: ``'stable' | 'marginal' | 'unstable'`` (Routh-Hurwitz on eq. 23).
        model1_critical_speed_mps: ``C0 = 0`` speed (m/s).
        model1_speed_margin_mps: ``u - u_cr`` (m/s); below zero the board capsizes statically.
        model2_critical_wobble_speed_mps: wobble onset (m/s) or None (none up to ``u_max``).
        model2_speed_margin_mps: ``u_crw - u`` (m/s) or None; below zero the wobble grows.
        wobble_pole: Model 2's wobble pole (1/s), the tracked mode in its band, or None.
        wobble_frequency_hz: its oscillation frequency ``Im/(2 pi)`` (Hz) or None.
        model2_self_stable_speed_mps: below it Model 2 has an unstable real pole (m/s).
        divergence_rate_per_s: that pole's real part (1/s), None where there is none.
    """

    speed_mps: float
    model1: PoleMargin
    model2: PoleMargin
    model1_stability: str
    model1_critical_speed_mps: float
    model1_speed_margin_mps: float
    model2_critical_wobble_speed_mps: float | None
    model2_speed_margin_mps: float | None
    wobble_pole: complex | None
    wobble_frequency_hz: float | None
    model2_self_stable_speed_mps: float
    divergence_rate_per_s: float | None

    @property
    def below_self_stable_speed(self) -> bool:
        return self.speed_mps < self.model2_self_stable_speed_mps


class WobbleAnalyzer:
    """Both models for one parameter set; critical speeds computed once, poles per call.

    Args:
        params: the parameter set (default: :meth:`RosatelloParams.from_config`).
    """

    def __init__(self, params: RosatelloParams | None = None):
        self.params = RosatelloParams.from_config() if params is None else params
        self.model1_critical_speed_mps = model1_critical_speed(self.params)
        self.model2_critical_wobble_speed_mps = model2_critical_wobble_speed(self.params)
        self.model2_self_stable_speed_mps = model2_self_stable_speed(self.params)

    def at_speed(self, u: float) -> WobbleState:
        """Poles, margins and wobble frequency at speed ``u`` (m/s).

        Raises:
            DataError: ``u`` negative or not finite.
        """
        u = _speed(u)
        prm = self.params
        m2 = model2_poles(prm, u)
        pole = model2_wobble_pole(prm, u, m2.poles)
        real = m2.poles[m2.poles.imag == 0.0].real
        divergence = float(real.max()) if real.size and real.max() > 0.0 else None
        u_crw = self.model2_critical_wobble_speed_mps
        return WobbleState(
            speed_mps=u, model1=model1_poles(prm, u), model2=m2,
            model1_stability=model1_stability(prm, u),
            model1_critical_speed_mps=self.model1_critical_speed_mps,
            model1_speed_margin_mps=u - self.model1_critical_speed_mps,
            model2_critical_wobble_speed_mps=u_crw,
            model2_speed_margin_mps=None if u_crw is None else u_crw - u,
            wobble_pole=pole,
            wobble_frequency_hz=None if pole is None else pole.imag / (2 * math.pi),
            model2_self_stable_speed_mps=self.model2_self_stable_speed_mps,
            divergence_rate_per_s=divergence)
