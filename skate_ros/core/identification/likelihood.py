"""The whole-session likelihood of the raw markers and force (output error).

The model is Ito's reduced-order board (MODEL.md section 1) driven by its sinusoidal inputs:
every parameter is fitted jointly to the raw data of the whole session, with no differentiated
data anywhere:

- inputs: ``f, A1, phi1, A2, phi2`` (wheel angles), ``F_A, phi_F`` (the recorded force),
  ``release_s, ramp_s`` when the inputs fade out
  (:class:`~skate_ros.core.board.inputs.ReleasedSineInputs`),
  ``T_A`` (the yaw moment, in phase with the true force);
- the initial state ``x0, y0, theta0, u0`` at the first frame with a complete pose;
- the effect parameters (names as in :mod:`skate_ros.core.identification.identify`).

Predicted measurements: the three markers (centre; the caster joints at board ``x = +-d``, plus
the toe offset) and the recorded force. The residuals are Gaussian with one variance for the
marker coordinates and one for the force; both are profiled out of the log-likelihood
(estimated from the data). The fit is Levenberg-Marquardt on the residuals whitened by the
fourth-difference noise levels; its Jacobian is a forward difference, all columns integrated
at once (:func:`simulate_batch`: every time-dependent term for all parameter vectors at once,
then the speed's RK4 loop, in closed form where the equation is affine in the speed and
compiled with numba where it is not).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy import stats

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.board.effects import GRAVITY_MPS2, SIGN_SPEED_MPS, lagged_coefficients
from skate_ros.core.errors import DataError
from skate_ros.core.identification.identify import (LINEAR_PARAMETERS, NONLINEAR_PARAMETERS,
                                                    NONNEGATIVE, parameter_names)

INPUT_NAMES = ('f_hz', 'A1_rad', 'phi1_rad', 'A2_rad', 'phi2_rad', 'FA_N', 'phiF_rad')
RELEASE_NAMES = ('release_s', 'ramp_s')
STATE_NAMES = ('x0_m', 'y0_m', 'theta0_rad', 'u0_mps')
# Forward-difference steps of the Jacobian, per unit of each parameter (double precision
# simulations: a step of ~1e-6 of the parameter's scale keeps the truncation and the rounding
# error both below 1e-6 of the column).
STEP = {'f_hz': 1e-7, 'A1_rad': 1e-6, 'phi1_rad': 1e-6, 'A2_rad': 1e-6, 'phi2_rad': 1e-6,
        'FA_N': 1e-4, 'phiF_rad': 1e-6, 'release_s': 1e-5, 'ramp_s': 1e-5, 'T_A_Nm': 1e-5,
        'x0_m': 1e-6, 'y0_m': 1e-6, 'theta0_rad': 1e-6, 'u0_mps': 1e-6,
        'c_v': 1e-5, 'f_c': 1e-5, 'c_d': 1e-6, 'g_x_N': 1e-5, 'g_y_N': 1e-5, 'c_yaw': 1e-6,
        'm_w_kg': 1e-6, 'dt_s': 1e-7, 'offset_x_m': 1e-6, 'offset_y_m': 1e-6,
        'compliance_rad_per_N': 1e-9, 'k_creep_m_per_Ns': 1e-9, 'tau_s': 1e-7}


# smooth_sign(u) = tanh(u / SIGN_SPEED_MPS) is +-1 to double precision beyond this many
# SIGN_SPEED_MPS (1 - tanh(20) = 8.5e-18, below half the spacing of doubles at 1)
SATURATED = 20.0


def effect_names(kinds) -> list[str]:
    """The parameters of ``kinds`` (T_A_Nm excluded), in :func:`parameter_names` order."""
    lin, nonlin = parameter_names(kinds)
    return lin[1:] + nonlin


def kind_names(kind: str) -> tuple[str, ...]:
    return LINEAR_PARAMETERS.get(kind) or NONLINEAR_PARAMETERS[kind]


@dataclass
class SessionData:
    """The raw measurements the likelihood is built on (frames on a uniform grid).

    Attributes:
        t: (N,) frame times, s; h: the frame interval.
        markers: (N, 3, 2) world x, y of the centre, front and rear markers (NaN: missing).
        force: (N,) recorded force, N (NaN: missing).
        start: index of the first frame with all three markers (the initial state's frame).
        board: mass, inertia, half wheelbase d.
        sigma_marker, sigma_force: the noise levels that weight the fit (fourth differences).
        released: the inputs fade out (release_s, ramp_s are parameters).
        creep_min_speed_mps: lateral_creep's regularisation speed (as in the simulator).
    """

    t: np.ndarray
    markers: np.ndarray
    force: np.ndarray
    start: int
    board: BoardParams
    sigma_marker: float
    sigma_force: float
    released: bool
    creep_min_speed_mps: float
    h: float = field(init=False)

    def __post_init__(self):
        self.h = float(self.t[1] - self.t[0])
        self.marker_ok = np.isfinite(self.markers)
        self.marker_ok[:self.start] = False
        self.force_ok = np.isfinite(self.force)
        self.n_marker = int(self.marker_ok.sum())
        self.n_force = int(self.force_ok.sum())
        gap = self.markers[:, 1] - self.markers[:, 2]
        self.theta = np.arctan2(gap[:, 1], gap[:, 0])

    def base_names(self) -> list[str]:
        names = list(INPUT_NAMES) + (list(RELEASE_NAMES) if self.released else [])
        return names + ['T_A_Nm'] + list(STATE_NAMES)


def _envelope(t, release, ramp):
    """Raised-cosine fade-out (:func:`skate_ros.core.board.inputs.release_envelope`) over
    (M,) times and (B,) columns: ``(g, dg/dt)``, each (M, B)."""
    ramp = np.maximum(ramp, 1e-9)
    x = np.clip((t[:, None] - release[None, :]) / ramp[None, :], 0.0, 1.0)
    inside = (x > 0.0) & (x < 1.0)
    g = 0.5 * (1.0 + np.cos(np.pi * x))
    dg = np.where(inside, -0.5 * np.pi / ramp[None, :] * np.sin(np.pi * x), 0.0)
    return g, dg


def simulate_batch(data: SessionData, names: list[str], cols: np.ndarray):
    """Predicted markers and force for each column of ``cols`` (parameters ``names``, rows).

    RK4 with the frame interval as step (the simulated rider's own step at 120 Hz), from
    ``data.start``; inputs and every coefficient that depends only on time are evaluated for all
    stages at once, the loop carries only the state ``(x, y, theta, u)`` of all columns.

    Returns:
        markers (N, 3, 2, B) (NaN before ``start``), force (N, B), state (N, 4, B).
    """
    p = dict(zip(names, cols))
    nb = cols.shape[1]
    zero = np.zeros(nb)
    get = lambda n: p.get(n, zero)  # noqa: E731 (absent parameter: the effect is not there)
    board, h = data.board, data.h
    M, inertia, d = board.mass_kg, board.inertia_kgm2, board.half_wheelbase_m
    n = len(data.t) - data.start
    tt = data.t[data.start] + 0.5 * h * np.arange(2 * n - 1)  # frames and midpoints
    w = 2.0 * np.pi * p['f_hz']
    ph1 = w[None, :] * tt[:, None] + p['phi1_rad'][None, :]
    ph2 = w[None, :] * tt[:, None] + p['phi2_rad'][None, :]
    dt = get('dt_s')
    phf = w[None, :] * (tt[:, None] + dt[None, :]) + p['phiF_rad'][None, :]
    if data.released:
        g, dg = _envelope(tt, p['release_s'], p['ramp_s'])
        gf, _ = _envelope(tt, p['release_s'] - dt, p['ramp_s'])  # the true force's g(t + dt)
    else:
        g, dg = np.ones_like(ph1), np.zeros_like(ph1)
        gf = g
    A1, A2 = p['A1_rad'][None, :], p['A2_rad'][None, :]
    a1 = g * A1 * np.sin(ph1)
    a2 = -g * A2 * np.sin(ph2)
    da1 = g * A1 * w * np.cos(ph1) + dg * A1 * np.sin(ph1)
    da2 = -(g * A2 * w * np.cos(ph2) + dg * A2 * np.sin(ph2))
    sf = gf * np.sin(phf)
    force = p['FA_N'][None, :] * sf
    torque = p['T_A_Nm'][None, :] * sf
    c1, c2 = np.cos(a1), np.cos(a2)
    t1, t2 = np.tan(a1), np.tan(a2)
    sec1, sec2 = 1.0 / c1 ** 2, 1.0 / c2 ** 2
    a = 0.5 * (t1 + t2)
    b = (t1 - t2) / (2.0 * d)
    da = 0.5 * (sec1 * da1 + sec2 * da2)
    db = (sec1 * da1 - sec2 * da2) / (2.0 * d)
    m_eff = M * (1.0 + a * a) + inertia * b * b
    # every term proportional to u: steering power, viscous, yaw damping, wheel spin
    lin_u = (-(M * a * da + inertia * b * db) - get('c_v')[None, :] * (sec1 + sec2)
             - get('c_yaw')[None, :] * b * b
             - get('m_w_kg')[None, :] * (t1 * sec1 * da1 + t2 * sec2 * da2))
    inv_mass = 1.0 / (m_eff + get('m_w_kg')[None, :] * (sec1 + sec2))
    # du/dt = drive + lin_u u - coulomb sign(u) - aero |u| u + slope(theta) + slip, over the mass
    # (sign(u) as effects.smooth_sign)
    drive_m = (a * force + b * torque) * inv_mass
    lin_m = lin_u * inv_mass
    coulomb = get('f_c')[None, :] * (1.0 / np.abs(c1) + 1.0 / np.abs(c2)) * inv_mass
    aero = get('c_d')[None, :] * (1.0 + a * a) ** 1.5 * inv_mass
    gx, gy = get('g_x_N'), get('g_y_N')
    slope = bool(np.any(gx) or np.any(gy))
    gxm, gym = gx[None, :] * inv_mass, gy[None, :] * inv_mass
    comp, creep, tau = get('compliance_rad_per_N'), get('k_creep_m_per_Ns'), get('tau_s')
    slip = bool(np.any(comp) or np.any(creep) or np.any(tau))
    use_coulomb, use_aero = bool(np.any(coulomb)), bool(np.any(aero))
    umin = data.creep_min_speed_mps

    with np.errstate(all='ignore'):  # a diverging trial step is rejected by its cost
        stages = None
        if not (slope or slip or use_aero):
            # du/dt = drive + lin u (- coulomb smooth_sign(u), constant while |u| stays above
            # SATURATED speeds of one sign): affine in u, so the RK4 step is u' = alpha u + beta
            # with both known in advance
            sign = np.sign(p['u0_mps'])
            stages = _integrate_affine(drive_m - coulomb * sign[None, :], lin_m, n, h,
                                       p['u0_mps'])
            if use_coulomb and np.any(stages * sign[None, None, :]
                                      < SATURATED * SIGN_SPEED_MPS):
                stages = None     # u near or through rest: smooth_sign(u) is not constant
        if stages is None:
            # one memory layout for every array: one compiled signature
            grid = lambda x: np.ascontiguousarray(np.broadcast_to(x, a.shape), float)  # noqa
            col = lambda x: np.ascontiguousarray(np.broadcast_to(x, (nb,)), float)  # noqa
            stages = np.empty((n, 4, nb))
            _integrate_speed(stages, *map(grid, (drive_m, lin_m, coulomb, aero, gxm, gym, a, b,
                                                 da, db, da1, da2, force, torque, c1, c2,
                                                 inv_mass)),
                             *map(col, (comp, creep, tau, p['u0_mps'], p['theta0_rad'])),
                             float(h), float(M), float(inertia), float(d), float(umin),
                             use_coulomb, use_aero, slope, slip)
        if np.any(tau):
            # the contacts' velocity directions lag by tau omega (lag_kinematics)
            rows = np.arange(n)
            a_l = np.empty((n, 4, nb))
            b_l = np.empty((n, 4, nb))
            for i, off in enumerate((0, 1, 1, 2)):
                j = np.minimum(2 * rows + off, 2 * n - 2)
                al, bl = lagged_coefficients(tau[None, :], stages[:, i], c1[j], c2[j],
                                             da1[j], da2[j], a[j], b[j], da[j], db[j], d)[:2]
                a_l[:, i], b_l[:, i] = al, bl
            state = _pose(stages, a, b, h, p, (a_l, b_l))
        else:
            state = _pose(stages, a, b, h, p)
    if not np.all(np.isfinite(state[-1])):
        raise DataError('the whole-session simulation diverged')
    return _measurements(data, state, p, get, w, nb)


@numba.njit(cache=True, nogil=True, error_model='numpy')  # x / 0 -> inf, as numpy
def _integrate_speed(stages, drive, lin, coulomb, aero, gx, gy, a, b, da, db, da1, da2, force,
                     torque, c1, c2, inv_mass, comp, creep, tau, u0, theta0, h, M, inertia, d,
                     umin, use_coulomb, use_aero, slope, slip):
    """RK4 of the speed (and of the heading, which only a slope feeds back), compiled: fills
    ``stages`` (n, 4, B) with the speed at the four stages of every step (the last row: the
    final speed). x, y and (without a slope) theta do not feed back, so :func:`_pose`
    integrates them afterwards from these stages with the same RK4 weights. The time-dependent
    terms are given at the frames and midpoints (2n - 1, B); ``comp, creep, tau``, ``u0`` and
    ``theta0`` per column (B,)."""
    n, nb = stages.shape[0], stages.shape[2]
    half, sixth = 0.5 * h, h / 6.0
    for col in range(nb):
        u, th = u0[col], theta0[col]
        for k in range(n - 1):
            j = 2 * k
            k1 = _accel(j, col, u, th, drive, lin, coulomb, aero, gx, gy, a, b, da, db, da1,
                        da2, force, torque, c1, c2, inv_mass, comp, creep, tau, M, inertia, d,
                        umin, use_coulomb, use_aero, slope, slip)
            u2 = u + half * k1
            lag = slip and tau[col] != 0.0
            bw = (_lag_b(tau[col], u, c1[j, col], c2[j, col], b[j, col], d) if lag
                  else b[j, col])
            th2 = th + half * bw * u if slope else th
            k2 = _accel(j + 1, col, u2, th2, drive, lin, coulomb, aero, gx, gy, a, b, da, db,
                        da1, da2, force, torque, c1, c2, inv_mass, comp, creep, tau, M, inertia,
                        d, umin, use_coulomb, use_aero, slope, slip)
            u3 = u + half * k2
            bw2 = (_lag_b(tau[col], u2, c1[j + 1, col], c2[j + 1, col], b[j + 1, col], d)
                   if lag else b[j + 1, col])
            th3 = th + half * bw2 * u2 if slope else th
            k3 = _accel(j + 1, col, u3, th3, drive, lin, coulomb, aero, gx, gy, a, b, da, db,
                        da1, da2, force, torque, c1, c2, inv_mass, comp, creep, tau, M, inertia,
                        d, umin, use_coulomb, use_aero, slope, slip)
            u4 = u + h * k3
            bw3 = (_lag_b(tau[col], u3, c1[j + 1, col], c2[j + 1, col], b[j + 1, col], d)
                   if lag else b[j + 1, col])
            th4 = th + h * bw3 * u3 if slope else th
            k4 = _accel(j + 2, col, u4, th4, drive, lin, coulomb, aero, gx, gy, a, b, da, db,
                        da1, da2, force, torque, c1, c2, inv_mass, comp, creep, tau, M, inertia,
                        d, umin, use_coulomb, use_aero, slope, slip)
            stages[k, 0, col], stages[k, 1, col] = u, u2
            stages[k, 2, col], stages[k, 3, col] = u3, u4
            if slope:
                bw4 = (_lag_b(tau[col], u4, c1[j + 2, col], c2[j + 2, col], b[j + 2, col], d)
                       if lag else b[j + 2, col])
                th = th + sixth * (bw * u + 2.0 * (bw2 * u2 + bw3 * u3) + bw4 * u4)
            u = u + sixth * (k1 + 2.0 * (k2 + k3) + k4)
        for i in range(4):
            stages[n - 1, i, col] = u


@numba.njit(cache=True, nogil=True, error_model='numpy')  # x / 0 -> inf, as numpy
def _accel(j, col, u, th, drive, lin, coulomb, aero, gx, gy, a, b, da, db, da1, da2, force,
           torque, c1, c2, inv_mass, comp, creep, tau, M, inertia, d, umin, use_coulomb,
           use_aero, slope, slip):
    """du/dt = drive + lin u - coulomb sign(u) - aero |u| u + slope(theta) + slip, over the
    mass, at time index ``j`` of column ``col`` (sign(u) as effects.smooth_sign)."""
    du = drive[j, col] + lin[j, col] * u
    if use_coulomb:
        du -= coulomb[j, col] * math.tanh(u / SIGN_SPEED_MPS)   # effects.smooth_sign
    if use_aero:
        du -= aero[j, col] * abs(u) * u
    if slope:
        ct, st = math.cos(th), math.sin(th)
        aj = a[j, col]
        du += gx[j, col] * (ct - aj * st) + gy[j, col] * (st + aj * ct)
    if slip:
        aj, bj, cc1, cc2 = a[j, col], b[j, col], c1[j, col], c2[j, col]
        mass = 1.0 / inv_mass[j, col]
        if tau[col] != 0.0:
            # the contacts' velocity directions lag by tau omega: v = a' u, omega = b' u
            # (lag_kinematics), the power balance with the other forces as they are
            al, bl, dal, dbl, ma, mb = _lag(tau[col], u, cc1, cc2, da1[j, col], da2[j, col],
                                            aj, bj, da[j, col], db[j, col], d)
            fsum = (du * mass + (al - aj) * force[j, col] + (bl - bj) * torque[j, col]
                    - M * u * (al * dal - aj * da[j, col])
                    - inertia * u * (bl * dbl - bj * db[j, col]))
            mass = mass + M * (al * al - aj * aj + ma) + inertia * (bl * bl - bj * bj + mb)
            du = fsum / mass
        lat = M * (aj * du + u * da[j, col] + bj * u * u) - force[j, col]
        yaw = (inertia * (bj * du + u * db[j, col]) - torque[j, col]) / d
        n1 = 0.5 * (lat + yaw) / cc1
        n2 = 0.5 * (lat - yaw) / cc2
        q = -comp[col] * math.tanh(u / SIGN_SPEED_MPS) * (n1 * n1 / abs(cc1)
                                                         + n2 * n2 / abs(cc2))
        scale = max(abs(u), umin)
        q -= creep[col] * (n1 * n1 + n2 * n2) * u / (scale * scale)
        q -= tau[col] * (n1 * (bj * u + da1[j, col]) / cc1 + n2 * (bj * u + da2[j, col]) / cc2)
        du += q / mass
    return du


# effects.lag_kinematics at one instant, compiled from the same code
_lag = numba.njit(cache=True, nogil=True, error_model='numpy')(lagged_coefficients)


@numba.njit(cache=True, nogil=True, error_model='numpy')
def _lag_b(tau, u, c1, c2, b, d):
    """The yaw coefficient ``b'`` of :func:`_lag` alone (the heading's stages need no more)."""
    return b - tau * u * b * (1.0 / (c1 * c1) - 1.0 / (c2 * c2)) / (2.0 * d)


def _integrate_affine(drive, lin, n, h, u0):
    """RK4 of du/dt = drive(t) + lin(t) u, exactly the steps of :func:`_integrate_speed`:
    ``drive`` and ``lin`` at the frames and midpoints (2n - 1, B). Each stage is affine in the
    step's start speed, so the step is ``u_next = alpha u + beta`` with alpha, beta computed for
    all steps at once; only that recurrence is a loop. Returns the stages (n, 4, B)."""
    d0, dm, de = drive[0:-1:2], drive[1::2], drive[2::2]
    l0, lm, le = lin[0:-1:2], lin[1::2], lin[2::2]
    half = 0.5 * h
    # stage speeds as (coefficient of u, constant): u2 = c2 u + e2, ...
    c2, e2 = 1.0 + half * l0, half * d0
    c3, e3 = 1.0 + half * lm * c2, half * (dm + lm * e2)
    c4, e4 = 1.0 + h * lm * c3, h * (dm + lm * e3)
    # slopes k_i = d_i + l_i u_i, summed with the RK4 weights
    alpha = 1.0 + h / 6.0 * (l0 + 2.0 * lm * (c2 + c3) + le * c4)
    beta = h / 6.0 * (d0 + 2.0 * (2.0 * dm + lm * (e2 + e3)) + de + le * e4)
    u = np.empty((n,) + np.shape(u0))
    u[0] = u0
    for k in range(n - 1):
        u[k + 1] = alpha[k] * u[k] + beta[k]
    stages = np.empty((n, 4) + np.shape(u0))
    start = u[:-1]
    stages[:-1, 0] = start
    stages[:-1, 1] = c2 * start + e2
    stages[:-1, 2] = c3 * start + e3
    stages[:-1, 3] = c4 * start + e4
    stages[-1, :] = u[-1]
    return stages


def _pose(stages, a, b, h, p, lagged=None):
    """(n, 4, B) states ``x, y, theta, u`` at the frames from the speed's RK4 stages: each of
    x, y, theta advanced with the RK4 weights on its stage derivatives (exactly the four-state
    RK4, since none of them feeds back into the others' derivatives except theta into x, y).
    ``lagged``: the coefficients ``a', b'`` at each stage (n, 4, B) when they depend on the
    stage's speed (a contact lag)."""
    bj, bm, be = b[0:-1:2], b[1::2], b[2::2]
    aj, am, ae = a[0:-1:2], a[1::2], a[2::2]
    if lagged is not None:
        al, bl = lagged
        aj, a2, a3, ae = (al[:-1, i] for i in range(4))
        bj, b2, b3, be = (bl[:-1, i] for i in range(4))
        return _pose_stages(stages, (aj, a2, a3, ae), (bj, b2, b3, be), h, p)
    return _pose_stages(stages, (aj, am, am, ae), (bj, bm, bm, be), h, p)


def _pose_stages(stages, a_st, b_st, h, p):
    """:func:`_pose` with the coefficients given at the four stages of every step."""
    u1, u2, u3, u4 = (stages[:-1, i] for i in range(4))
    bj, b2, b3, be = b_st
    half, sixth = 0.5 * h, h / 6.0
    dth = sixth * (bj * u1 + 2.0 * (b2 * u2 + b3 * u3) + be * u4)
    th = p['theta0_rad'][None, :] + np.concatenate([np.zeros((1, dth.shape[1])),
                                                    np.cumsum(dth, axis=0)])
    t0 = th[:-1]
    th_st = (t0, t0 + half * bj * u1, t0 + half * b2 * u2, t0 + h * b3 * u3)
    u_st = (u1, u2, u3, u4)
    wts = (1.0, 2.0, 2.0, 1.0)
    dx = sixth * sum(wt * u * (np.cos(t) - aa * np.sin(t))
                     for wt, u, t, aa in zip(wts, u_st, th_st, a_st))
    dy = sixth * sum(wt * u * (np.sin(t) + aa * np.cos(t))
                     for wt, u, t, aa in zip(wts, u_st, th_st, a_st))
    zero = np.zeros((1, dx.shape[1]))
    x = p['x0_m'][None, :] + np.concatenate([zero, np.cumsum(dx, axis=0)])
    y = p['y0_m'][None, :] + np.concatenate([zero, np.cumsum(dy, axis=0)])
    return np.stack([x, y, th, stages[:, 0]], axis=1)


def _measurements(data, state, p, get, w, nb):
    d = data.board.half_wheelbase_m
    x, y, th = state[:, 0], state[:, 1], state[:, 2]
    ct, st = np.cos(th), np.sin(th)
    ox, oy = get('offset_x_m')[None, :], get('offset_y_m')[None, :]
    markers = np.full((len(data.t), 3, 2, nb), np.nan)
    sl = slice(data.start, None)
    markers[sl, 0, 0], markers[sl, 0, 1] = x, y
    for i, sign in ((1, 1.0), (2, -1.0)):
        bx = sign * d + ox
        markers[sl, i, 0] = x + ct * bx - st * oy
        markers[sl, i, 1] = y + st * bx + ct * oy
    # the recorded force is the sinusoid at frame times, undelayed: F_rec(t) = F_A g sin(w t + phi_F)
    tf = data.t
    gr = (_envelope(tf, p['release_s'], p['ramp_s'])[0] if data.released
          else np.ones((len(tf), nb)))
    rec = p['FA_N'][None, :] * gr * np.sin(w[None, :] * tf[:, None] + p['phiF_rad'][None, :])
    full_state = np.full((len(data.t), 4, nb), np.nan)
    full_state[sl] = state
    return markers, rec, full_state


@dataclass
class OutputFit:
    """One model fitted to the whole session by output error.

    Attributes:
        kinds: the effects in the model; names, x: its parameters and their values.
        cov: covariance of x (inverse Fisher information at the profiled noise levels).
        rss_marker, rss_force: residual sums of squares (m^2, N^2).
        markers, force, state: the fitted model's predictions (N, 3, 2), (N,), (N, 4).
        jac: the whitened Jacobian at x (rows: the finite marker entries, then the force).
    """

    kinds: tuple[str, ...]
    names: list[str]
    x: np.ndarray
    cov: np.ndarray
    rss_marker: float
    rss_force: float
    markers: np.ndarray
    force: np.ndarray
    state: np.ndarray
    data: SessionData
    jac: np.ndarray
    iterations: int
    converged: bool

    @property
    def values(self) -> dict[str, float]:
        return dict(zip(self.names, map(float, self.x)))

    @property
    def sigma(self) -> dict[str, float]:
        return {n: float(math.sqrt(max(self.cov[i, i], 0.0))) for i, n in enumerate(self.names)}

    @property
    def sigma_marker(self) -> float:
        return math.sqrt(self.rss_marker / self.data.n_marker)

    @property
    def sigma_force(self) -> float:
        return math.sqrt(self.rss_force / max(self.data.n_force, 1))

    def log_likelihood(self) -> float:
        """Gaussian log-likelihood with both noise variances profiled out (constants dropped)."""
        d = self.data
        return float(-0.5 * d.n_marker * math.log(max(self.rss_marker / d.n_marker, 1e-300))
                     - 0.5 * d.n_force * math.log(max(self.rss_force / max(d.n_force, 1), 1e-300)))

    def residual_series(self) -> dict[str, np.ndarray]:
        """Residual time series of each measured channel (NaN where missing), for whiteness."""
        out = {}
        for i, role in enumerate(('board', 'front', 'rear')):
            for j, axis in enumerate('xy'):
                r = self.data.markers[:, i, j] - self.markers[:, i, j]
                out[f'{role}_{axis}'] = r[self.data.start:]
        out['force'] = self.data.force - self.force
        return out

    def errors(self) -> dict[str, float]:
        """RMS errors of the fitted model's trajectory against the measured pose: travel (world
        x), lateral (world y), position (both) of the centre marker; yaw (heading from the toe
        markers); the recorded force against the force model."""
        d = self.data
        ok = d.marker_ok[:, 0, 0] & d.marker_ok[:, 0, 1] & d.marker_ok[:, 1:, :].all(axis=(1, 2))
        if ok.sum() < 2:
            raise DataError('fewer than two frames to compare the fitted model with')
        ex = self.markers[ok, 0, 0] - d.markers[ok, 0, 0]
        ey = self.markers[ok, 0, 1] - d.markers[ok, 0, 1]
        gap = self.markers[ok, 1] - self.markers[ok, 2]
        et = np.angle(np.exp(1j * (np.arctan2(gap[:, 1], gap[:, 0]) - d.theta[ok])))
        fr = (d.force - self.force)[d.force_ok]
        return {'travel_rms_m': float(np.sqrt(np.mean(ex ** 2))),
                'lateral_rms_m': float(np.sqrt(np.mean(ey ** 2))),
                'position_rms_m': float(np.sqrt(np.mean(ex ** 2 + ey ** 2))),
                'yaw_rms_rad': float(np.sqrt(np.mean(et ** 2))),
                'force_channel_rms_N': float(np.sqrt(np.mean(fr ** 2)))}


def _residuals(data: SessionData, markers: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Whitened residual rows (finite marker entries, then finite force samples) x columns."""
    rm = (data.markers[..., None] - markers)[data.marker_ok] / data.sigma_marker
    rf = (data.force[:, None] - force)[data.force_ok] / data.sigma_force
    return np.concatenate([rm, rf], axis=0)


def _split_rss(data: SessionData, r: np.ndarray) -> tuple[float, float]:
    nm = data.n_marker
    return (float(np.sum(r[:nm] ** 2)) * data.sigma_marker ** 2,
            float(np.sum(r[nm:] ** 2)) * data.sigma_force ** 2)


def _batch(data: SessionData, names: list[str], points: np.ndarray, at: int):
    """Residuals at each column of ``points`` (P, K), and the whitened Jacobian at column
    ``at`` (forward differences integrated in the same batch). Returns (costs (K,), residual
    at ``at``, Jacobian, predictions at ``at``); costs are inf where the simulation diverged."""
    steps = np.array([STEP[n] for n in names])
    base = points[:, at]
    probe = np.repeat(base[:, None], len(base), axis=1)
    probe[np.arange(len(base)), np.arange(len(base))] += steps
    cols = np.concatenate([points, probe], axis=1)
    try:
        markers, force, state = simulate_batch(data, names, cols)
    except DataError:
        markers = force = state = None
    k = points.shape[1]
    if markers is None:
        return np.full(k, np.inf), None, None, None
    r = _residuals(data, markers, force)
    costs = np.sum(r[:, :k] ** 2, axis=0)
    costs = np.where(np.isfinite(costs), costs, np.inf)
    jac = (r[:, at:at + 1] - r[:, k:]) / steps[None, :]  # d(prediction)/dx, whitened
    return costs, r[:, at], jac, (markers[..., at], force[:, at], state[..., at])


def jacobian(data: SessionData, names: list[str], x: np.ndarray):
    """(whitened residual at x, whitened Jacobian of the prediction, predictions) in one batch.

    Raises:
        DataError: the model diverges at ``x``.
    """
    costs, r, jac, pred = _batch(data, names, x[:, None], 0)
    if r is None or not np.isfinite(costs[0]):
        raise DataError('the whole-session simulation diverged at the starting point')
    return r, jac, pred


def fit_output_error(data: SessionData, kinds, x0: dict[str, float], max_iterations: int = 12,
                     tolerance: float = 1e-7) -> OutputFit:
    """Levenberg-Marquardt fit of the model ``kinds`` to the raw data, from ``x0``.

    Each iteration integrates four damped steps and the Jacobian at the least damped one in one
    batch, and keeps the step of lowest cost (none that raises it); the Jacobian is integrated
    again only when a more damped step wins.
    """
    names = data.base_names() + effect_names(kinds)
    x = np.array([float(x0.get(n, 0.0)) for n in names])
    lam = 1e-3
    it, converged = 0, False
    r, jac, pred = jacobian(data, names, x)
    cost = float(r @ r)
    for it in range(1, max_iterations + 1):
        jtj, g = jac.T @ jac, jac.T @ r
        scale = np.sqrt(np.maximum(np.diag(jtj), 1e-300))
        a = jtj / np.outer(scale, scale)
        gs = g / scale
        mus = (lam * 0.1, lam, lam * 10.0, lam * 1000.0)
        points = np.stack([x + np.linalg.lstsq(a + mu * np.eye(len(x)), gs, rcond=None)[0]
                           / scale for mu in mus], 1)
        costs, r_new, jac_new, pred_new = _batch(data, names, points, 0)
        best = int(np.argmin(costs))
        if not costs[best] < cost:
            lam *= 1e4
            if lam > 1e8:
                converged = True  # no step lowers the cost: a minimum to rounding
                break
            continue
        gain = (cost - costs[best]) / cost
        lam = max(mus[best], 1e-9)
        x = points[:, best]
        if best == 0:
            r, jac, pred = r_new, jac_new, pred_new
        else:
            r, jac, pred = jacobian(data, names, x)
        cost = float(r @ r)
        if gain < tolerance:
            converged = True
            break
    rss_m, rss_f = _split_rss(data, r)
    # Fisher information at the profiled noise levels
    nm = data.n_marker
    wm = data.sigma_marker ** 2 / max(rss_m / nm, 1e-300)
    wf = data.sigma_force ** 2 / max(rss_f / max(data.n_force, 1), 1e-300)
    jw = np.concatenate([jac[:nm] * math.sqrt(wm), jac[nm:] * math.sqrt(wf)])
    cov = np.linalg.pinv(jw.T @ jw)
    return OutputFit(tuple(kinds), names, x, cov, rss_m, rss_f, pred[0], pred[1], pred[2],
                     data, jw, it, converged)


def likelihood_ratio(null: OutputFit, alt: OutputFit) -> float:
    """``2 (log L_alt - log L_null)``, floored at 0; 0 when a sign-constrained parameter of the
    effects that ``alt`` adds comes out negative (the constrained fit is then ``null`` itself)."""
    added = [n for n in alt.names if n not in null.names]
    vals = alt.values
    if any(vals[n] < 0.0 for n in added if n in NONNEGATIVE + ('compliance_rad_per_N',
                                                                  'k_creep_m_per_Ns', 'tau_s')):
        return 0.0
    return max(0.0, 2.0 * (alt.log_likelihood() - null.log_likelihood()))


@dataclass
class ScoreTest:
    """Candidate effects tested at a fitted model without refitting (Rao's score test).

    Attributes:
        statistic: per kind, ``g' I_eff^-1 g`` (chi2 with the kind's number of parameters under
            the null), g the log-likelihood's gradient in the kind's parameters at 0.
        information: per kind, the Fisher information of its parameters with every parameter
            of the fitted model profiled out (the Schur complement), per unit^2.
    """

    statistic: dict[str, float]
    information: dict[str, np.ndarray]


def score_tests(fit: OutputFit, kinds) -> ScoreTest:
    """Score statistics and profiled Fisher information of ``kinds`` at ``fit`` (one batch)."""
    data = fit.data
    extra = [n for k in kinds for n in kind_names(k)]
    names = fit.names + extra
    x = np.concatenate([fit.x, np.zeros(len(extra))])
    r, jac, _ = jacobian(data, names, x)
    nm = data.n_marker
    wm = data.sigma_marker ** 2 / max(fit.rss_marker / nm, 1e-300)
    wf = data.sigma_force ** 2 / max(fit.rss_force / max(data.n_force, 1), 1e-300)
    w = np.concatenate([np.full(nm, wm), np.full(len(r) - nm, wf)])
    jw = jac * np.sqrt(w)[:, None]
    rw = r * np.sqrt(w)
    p = len(fit.names)
    base = jw[:, :p]
    # project the candidate columns off the fitted model's columns
    q, _ = np.linalg.qr(base)
    stat, info = {}, {}
    col = p
    for k in kinds:
        m = len(kind_names(k))
        c = jw[:, col:col + m]
        col += m
        c_perp = c - q @ (q.T @ c)
        i_eff = c_perp.T @ c_perp
        g = c.T @ rw
        stat[k] = float(g @ np.linalg.pinv(i_eff) @ g)
        info[k] = i_eff
    return ScoreTest(stat, info)


def detection_noncentrality(dof: int, level: float, power: float = 0.5) -> float:
    """Noncentrality lambda at which a chi2(dof) test at ``level`` rejects with ``power``."""
    crit = stats.chi2.isf(level, dof)
    lo, hi = 0.0, 4.0 * crit + 50.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if stats.ncx2.sf(crit, dof, mid) < power:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def detectable(kind: str, info: np.ndarray, level: float, board: BoardParams,
               power: float = 0.5) -> dict[str, float]:
    """Smallest magnitude of ``kind`` that this session detects with ``power`` at ``level``
    (noncentral chi2 with the profiled Fisher information ``info``), in the kind's own unit.

    Two-parameter kinds give one figure per axis (the effect along that axis alone, the other
    parameter still free in the test): slope along world x and y, offset along board x and y.
    """
    names = kind_names(kind)
    lam = detection_noncentrality(len(names), level, power)
    diag = np.maximum(np.diag(np.atleast_2d(info)), 1e-300)
    size = np.sqrt(lam / diag)
    weight = board.mass_kg * GRAVITY_MPS2
    if kind == 'ground_slope':
        return {'angle_x_rad': float(math.asin(min(1.0, size[0] / weight))),
                'angle_y_rad': float(math.asin(min(1.0, size[1] / weight)))}
    if kind == 'marker_offset':
        return {'offset_x_m': float(size[0]), 'offset_y_m': float(size[1])}
    if kind == 'cornering_compliance':
        return {'C_alpha_N_per_rad': float(1.0 / size[0])}
    return {names[0]: float(size[0])}


def bootstrap_floor(fit: OutputFit, replicates: int, seed: int = 0,
                    iterations: int = 3) -> dict[str, float]:
    """The errors of :meth:`OutputFit.errors` on noise alone: ``replicates`` sessions simulated
    from the fitted model with the fitted noise levels (parametric bootstrap), each refitted with
    the same model from the fitted values; the mean of each error."""
    rng = np.random.default_rng(seed)
    data = fit.data
    out: dict[str, list[float]] = {}
    for _ in range(replicates):
        markers = fit.markers + rng.normal(0.0, fit.sigma_marker, fit.markers.shape)
        markers[~data.marker_ok] = data.markers[~data.marker_ok]
        force = fit.force + rng.normal(0.0, fit.sigma_force, fit.force.shape)
        force[~data.force_ok] = np.nan
        rep = SessionData(data.t, markers, force, data.start, data.board, data.sigma_marker,
                          data.sigma_force, data.released, data.creep_min_speed_mps)
        refit = fit_output_error(rep, fit.kinds, fit.values, max_iterations=iterations)
        for key, value in refit.errors().items():
            out.setdefault(key, []).append(value)
    return {k: float(np.mean(v)) for k, v in out.items()}
