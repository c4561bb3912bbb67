"""The model's trajectory over the whole session: Ito's reduced-order board (MODEL.md section 1)
driven by its sinusoidal inputs, integrated for many parameter vectors at once.

:func:`simulate_batch` evaluates every time-dependent term for all parameter vectors (columns)
at once, then runs the speed's RK4 loop, in closed form where the equation is affine in the
speed (:func:`_integrate_affine`) and compiled with numba where it is not
(:func:`_integrate_speed`); x, y and theta follow from the speed's stages (:func:`_pose`). The
predicted measurements are the three markers and the recorded force. The likelihood built on
them is :mod:`skate_ros.core.identification.likelihood`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.board.effects import SIGN_SPEED_MPS, lagged_coefficients
from skate_ros.core.errors import DataError

INPUT_NAMES = ('f_hz', 'A1_rad', 'phi1_rad', 'A2_rad', 'phi2_rad', 'FA_N', 'phiF_rad')
RELEASE_NAMES = ('release_s', 'ramp_s')
STATE_NAMES = ('x0_m', 'y0_m', 'theta0_rad', 'u0_mps')

# parameters the speed (and, without a slope, the heading) does not depend on
SPEED_FREE = ('x0_m', 'y0_m', 'offset_x_m', 'offset_y_m')
# smooth_sign(u) = tanh(u / SIGN_SPEED_MPS) is +-1 to double precision beyond this many
# SIGN_SPEED_MPS (1 - tanh(20) = 8.5e-18, below half the spacing of doubles at 1)
SATURATED = 20.0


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
            # the speed of columns that differ only in what it does not depend on (the start
            # position, the marker offsets, without a slope the start heading: a Jacobian's
            # probes of those) is integrated once: each column's arithmetic is its own
            speed_rows = [i for i, name in enumerate(names)
                          if name not in SPEED_FREE and (slope or name != 'theta0_rad')]
            _, first, copy = np.unique(cols[speed_rows], axis=1, return_index=True,
                                       return_inverse=True)
            # one memory layout for every array: one compiled signature
            grid = lambda x: np.ascontiguousarray(np.broadcast_to(x, a.shape)[:, first],  # noqa
                                                  float)
            col = lambda x: np.ascontiguousarray(np.broadcast_to(x, (nb,))[first], float)  # noqa
            unique = np.empty((n, 4, len(first)))
            _integrate_speed(unique, *map(grid, (drive_m, lin_m, coulomb, aero, gxm, gym, a, b,
                                                 da, db, da1, da2, force, torque, c1, c2,
                                                 inv_mass)),
                             *map(col, (comp, creep, tau, p['u0_mps'], p['theta0_rad'])),
                             float(h), float(M), float(inertia), float(d), float(umin),
                             use_coulomb, use_aero, slope, slip)
            stages = unique[:, :, np.ravel(copy)]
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
            j1, j2 = j + 1, j + 2
            k1 = _accel(u, th, drive[j, col], lin[j, col], coulomb[j, col], aero[j, col],
                        gx[j, col], gy[j, col], a[j, col], b[j, col], da[j, col], db[j, col],
                        da1[j, col], da2[j, col], force[j, col], torque[j, col], c1[j, col],
                        c2[j, col], inv_mass[j, col], comp[col], creep[col], tau[col], M, inertia,
                        d, umin, use_coulomb, use_aero, slope, slip)
            u2 = u + half * k1
            lag = slip and tau[col] != 0.0
            bw = (_lag_b(tau[col], u, c1[j, col], c2[j, col], b[j, col], d) if lag
                  else b[j, col])
            th2 = th + half * bw * u if slope else th
            k2 = _accel(u2, th2, drive[j1, col], lin[j1, col], coulomb[j1, col], aero[j1, col],
                        gx[j1, col], gy[j1, col], a[j1, col], b[j1, col], da[j1, col], db[j1, col],
                        da1[j1, col], da2[j1, col], force[j1, col], torque[j1, col], c1[j1, col],
                        c2[j1, col], inv_mass[j1, col], comp[col], creep[col], tau[col], M,
                        inertia, d, umin, use_coulomb, use_aero, slope, slip)
            u3 = u + half * k2
            bw2 = (_lag_b(tau[col], u2, c1[j + 1, col], c2[j + 1, col], b[j + 1, col], d)
                   if lag else b[j + 1, col])
            th3 = th + half * bw2 * u2 if slope else th
            k3 = _accel(u3, th3, drive[j1, col], lin[j1, col], coulomb[j1, col], aero[j1, col],
                        gx[j1, col], gy[j1, col], a[j1, col], b[j1, col], da[j1, col], db[j1, col],
                        da1[j1, col], da2[j1, col], force[j1, col], torque[j1, col], c1[j1, col],
                        c2[j1, col], inv_mass[j1, col], comp[col], creep[col], tau[col], M,
                        inertia, d, umin, use_coulomb, use_aero, slope, slip)
            u4 = u + h * k3
            bw3 = (_lag_b(tau[col], u3, c1[j + 1, col], c2[j + 1, col], b[j + 1, col], d)
                   if lag else b[j + 1, col])
            th4 = th + h * bw3 * u3 if slope else th
            k4 = _accel(u4, th4, drive[j2, col], lin[j2, col], coulomb[j2, col], aero[j2, col],
                        gx[j2, col], gy[j2, col], a[j2, col], b[j2, col], da[j2, col], db[j2, col],
                        da1[j2, col], da2[j2, col], force[j2, col], torque[j2, col], c1[j2, col],
                        c2[j2, col], inv_mass[j2, col], comp[col], creep[col], tau[col], M,
                        inertia, d, umin, use_coulomb, use_aero, slope, slip)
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
def _accel(u, th, drive, lin, coulomb, aero, gx, gy, a, b, da, db, da1, da2, force, torque, c1,
           c2, inv_mass, comp, creep, tau, M, inertia, d, umin, use_coulomb, use_aero, slope,
           slip):
    """du/dt = drive + lin u - coulomb sign(u) - aero |u| u + slope(theta) + slip, over the
    mass, from one column's time-dependent terms at one instant, given as numbers: a call with
    arrays would count references to each of them on every call (sign(u) as
    effects.smooth_sign)."""
    du = drive + lin * u
    if use_coulomb:
        du -= coulomb * math.tanh(u / SIGN_SPEED_MPS)   # effects.smooth_sign
    if use_aero:
        du -= aero * abs(u) * u
    if slope:
        ct, st = math.cos(th), math.sin(th)
        du += gx * (ct - a * st) + gy * (st + a * ct)
    if slip:
        aj, bj, cc1, cc2 = a, b, c1, c2
        mass = 1.0 / inv_mass
        if tau != 0.0:
            # the contacts' velocity directions lag by tau omega: v = a' u, omega = b' u
            # (lag_kinematics), the power balance with the other forces as they are
            al, bl, dal, dbl, ma, mb = _lag(tau, u, cc1, cc2, da1, da2, aj, bj, da, db, d)
            fsum = (du * mass + (al - aj) * force + (bl - bj) * torque
                    - M * u * (al * dal - aj * da)
                    - inertia * u * (bl * dbl - bj * db))
            mass = mass + M * (al * al - aj * aj + ma) + inertia * (bl * bl - bj * bj + mb)
            du = fsum / mass
        lat = M * (aj * du + u * da + bj * u * u) - force
        yaw = (inertia * (bj * du + u * db) - torque) / d
        n1 = 0.5 * (lat + yaw) / cc1
        n2 = 0.5 * (lat - yaw) / cc2
        q = -comp * math.tanh(u / SIGN_SPEED_MPS) * (n1 * n1 / abs(cc1) + n2 * n2 / abs(cc2))
        scale = max(abs(u), umin)
        q -= creep * (n1 * n1 + n2 * n2) * u / (scale * scale)
        q -= tau * (n1 * (bj * u + da1) / cc1 + n2 * (bj * u + da2) / cc2)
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
