"""The measurement model of the marker output-error fit (:mod:`.marker_fit`): Ito's row and the
board state at a window's start -> the markers and F_N over the window, with the Jacobian.

Model (MODEL.md section 1, ``Q_extra = 0``): with ``m = m_eff(a, b)``, ``dm/dt = 2 (M a a' + I
b b')``, so the power balance ``m u' = a F_N + b T - (M a a' + I b b') u`` is exactly
``d(sqrt(m) u)/dt = (a F_N + b T) / sqrt(m)``. Given the row, every input is known at every
instant, so ``u``, ``theta``, ``x``, ``y`` are cumulative integrals: cumulative Simpson on a
uniform grid of ``grid_substeps`` points per frame interval, vectorised over time (a few dozen
numpy calls per evaluation, no per-step loop), read at the frame times by linear interpolation.

Parameters (14): ``f``, the phases ``theta_1, theta_2, theta_F`` at the window centre ``t_c``
(uncorrelated there with ``f``), ``A1, A2, F_A, T_A``, the board state ``x, y, heading, u``
at the window's first sample and the toe-marker offset ``(ox, oy)``. Jacobian: forward mode
written out (:func:`jacobian_stages`), checked against the complex-step derivative of
:func:`predict`.

Measurement model: the centre marker at (x, y); each toe marker at its joint ``(+-d, 0)`` plus
the offset rotated by the heading; F_N when present, each weighted by its noise.
"""
from __future__ import annotations

import math

import numpy as np

from skate_ros.core.board.caster import BoardParams, effective_mass, no_slip_coefficients
from skate_ros.core.estimation.staged import drain

TWO_PI = 2.0 * math.pi
N_DYN = 12                  # row (8) and board state at the window start (4)
N_PARAMS = N_DYN + 2        # and the toe-marker offset (ox, oy), board frame


def predict(board: BoardParams, params: np.ndarray, t_grid: np.ndarray, t_centre: float):
    """The model's board state on ``t_grid`` for each column of ``params``.

    Args:
        params: (12+, K) real or complex (the parameter vector per column).
        t_grid: (n,) uniform times (s since t = 0), ``t_grid[0]`` the state's instant.
        t_centre: the instant the phases refer to.

    Returns:
        (x, y, heading, u, force), each (K, n).
    """
    return drain(predict_stages(board, params, t_grid, t_centre))


def predict_stages(board: BoardParams, params: np.ndarray, t_grid: np.ndarray,
                   t_centre: float):
    """Generator form of :func:`predict` (two stages)."""
    f, th1, th2, thf, a1, a2, fa, ta, x0, y0, h0, u0 = (params[i][:, None] for i in range(12))
    w = TWO_PI * f
    tc = (t_grid - t_centre)[None, :]
    al1, al2 = a1 * np.sin(w * tc + th1), -a2 * np.sin(w * tc + th2)
    sf = np.sin(w * tc + thf)
    force = fa * sf
    # only a, b enter the sqrt(m) u form (the angles' rates are inside d(sqrt m)/dt)
    a, b, _, _ = no_slip_coefficients(al1, al2, 0.0, 0.0, board.half_wheelbase_m)
    root_m = np.sqrt(effective_mass(board, a, b))
    h = float(t_grid[1] - t_grid[0])
    # d(sqrt(m) u)/dt = (a F + b T) / sqrt(m): the power balance, exactly
    mom = root_m[:, :1] * u0 + cumulative_simpson_uniform((a * force + b * ta * sf) / root_m, h)
    u = mom / root_m
    yield
    heading = h0 + cumulative_simpson_uniform(b * u, h)
    c, s = np.cos(heading), np.sin(heading)
    k = len(u)
    xy = cumulative_simpson_uniform(np.concatenate([u * (c - a * s), u * (s + a * c)]), h)
    return x0 + xy[:k], y0 + xy[k:], heading, u, force


def predict_with_jacobian(board: BoardParams, p: np.ndarray, t_grid: np.ndarray,
                          t_centre: float):
    """:func:`predict` for one real parameter vector, with its derivatives (forward mode).

    Returns:
        (values, derivatives): values (5, n) x, y, heading, u, force; derivatives (5, 12, n).
    """
    return drain(jacobian_stages(board, p, t_grid, t_centre))


def jacobian_stages(board: BoardParams, p: np.ndarray, t_grid: np.ndarray, t_centre: float):
    """Generator form of :func:`predict_with_jacobian`: yields between sections (each about a
    fifth of the cost), returns ``(values, derivatives)``.

    Each quantity ``z`` (n,) carries ``dz`` (12, n), its derivative with respect to the 12
    parameters, through the same chain as :func:`predict` (whose complex-step derivative
    checks it in test/core/estimation/test_marker_fit.py). Real arithmetic: ~10x cheaper than the
    complex step, whose complex transcendentals dominated (measured). Value and derivatives
    are integrated in one call per stage (calls, not flops, cost here).
    """
    f, th1, th2, thf, A1, A2, fa, ta, x0, y0, h0, u0 = (float(v) for v in p[:N_DYN])
    M, I, d = board.mass_kg, board.inertia_kgm2, board.half_wheelbase_m
    n = len(t_grid)
    w = TWO_PI * f
    tc = t_grid - t_centre
    h = float(t_grid[1] - t_grid[0])
    z = np.zeros((N_DYN, n))
    # the sinusoids: d arg/d f = 2 pi tc, d arg_k/d theta_k = 1
    arg1, arg2, argf = w * tc + th1, w * tc + th2, w * tc + thf
    s1, c1, s2, c2 = np.sin(arg1), np.cos(arg1), np.sin(arg2), np.cos(arg2)
    sf, cf = np.sin(argf), np.cos(argf)
    al1, al2 = A1 * s1, -A2 * s2
    dal1, dal2 = z.copy(), z.copy()
    dal1[0], dal1[1], dal1[4] = A1 * c1 * TWO_PI * tc, A1 * c1, s1
    dal2[0], dal2[2], dal2[5] = -A2 * c2 * TWO_PI * tc, -A2 * c2, -s2
    yield
    # a = (tan a1 + tan a2)/2, b = (tan a1 - tan a2)/(2d); in the sqrt(m) u form only the
    # angles enter (their rates are inside d(sqrt m)/dt)
    t1, t2 = np.tan(al1), np.tan(al2)
    dt1, dt2 = (1.0 + t1 * t1) * dal1, (1.0 + t2 * t2) * dal2
    a, b = 0.5 * (t1 + t2), (t1 - t2) / (2.0 * d)
    da, db = 0.5 * (dt1 + dt2), (dt1 - dt2) / (2.0 * d)
    root = np.sqrt(M * (1.0 + a * a) + I * b * b)
    droot = (M * a * da + I * b * db) / root
    force, torque = fa * sf, ta * sf
    dforce, dtorque = z.copy(), z.copy()
    dforce[0], dforce[3], dforce[6] = fa * cf * TWO_PI * tc, fa * cf, sf
    dtorque[0], dtorque[3], dtorque[7] = ta * cf * TWO_PI * tc, ta * cf, sf
    q = (a * force + b * torque) / root
    dq = (da * force + a * dforce + db * torque + b * dtorque - q * droot) / root
    yield
    both = cumulative_simpson_uniform(np.vstack([q, dq]), h)       # row 0: q, then dq
    mom = root[0] * u0 + both[0]
    dmom = droot[:, :1] * u0 + both[1:]
    dmom[11] += root[0]
    u = mom / root
    du = (dmom - u * droot) / root
    both = cumulative_simpson_uniform(np.vstack([b * u, db * u + b * du]), h)
    heading = h0 + both[0]
    dheading = both[1:]
    dheading[10] += 1.0
    yield
    c, s = np.cos(heading), np.sin(heading)
    ex, ey = c - a * s, s + a * c              # d(x, y)/dt over u
    k = N_DYN + 1
    rates = np.empty((2 * k, n))
    rates[0], rates[k] = u * ex, u * ey
    rates[1:k] = du * ex - u * (ey * dheading + da * s)
    rates[k + 1:] = du * ey + u * (ex * dheading + da * c)
    pos = cumulative_simpson_uniform(rates, h)
    pos[0] += x0
    pos[k] += y0
    pos[1 + 8] += 1.0
    pos[k + 1 + 9] += 1.0
    return (np.stack([pos[0], pos[k], heading, u, force]),
            np.stack([pos[1:k], pos[k + 1:], dheading, du, dforce]))


def cumulative_simpson_uniform(z: np.ndarray, h: float) -> np.ndarray:
    """scipy's ``cumulative_simpson(z, dx=h, axis=-1, initial=0)`` for a uniform grid, in
    O(n) numpy calls without its per-call overhead (~0.25 ms each, four or more per
    evaluation, measured; equal to it to round-off, test/core/estimation/test_marker_fit.py). Interval
    [i, i+1]: the quadratic through i, i+1, i+2 for even i, through i-1, i, i+1 for odd i and
    the last."""
    n = z.shape[-1]
    sub = np.empty(z.shape[:-1] + (n - 1,), dtype=z.dtype)
    lo, mid, hi = z[..., :-2], z[..., 1:-1], z[..., 2:]
    sub[..., 0:n - 2:2] = (5.0 * lo + 8.0 * mid - hi)[..., 0::2]
    back = -lo + 8.0 * mid + 5.0 * hi               # interval j + 1
    sub[..., 1::2] = back[..., 0::2]
    sub[..., -1] = back[..., -1]
    out = np.zeros(z.shape, dtype=z.dtype)
    np.cumsum(sub, axis=-1, out=out[..., 1:])
    out *= h / 12.0
    return out


class Grid:
    """A uniform integration grid over a window and the frames' places on it."""

    def __init__(self, t: np.ndarray, substeps: int):
        t_s, t_e = float(t[0]), float(t[-1])
        h = (t_e - t_s) / (len(t) - 1) / substeps
        n_grid = int(math.ceil((t_e - t_s) / h - 1e-9)) + 1
        self.t = t_s + h * np.arange(n_grid)
        pos = np.clip((t - t_s) / h, 0.0, n_grid - 1 - 1e-9)
        self.i0 = pos.astype(int)
        self.i1 = np.minimum(self.i0 + 1, n_grid - 1)
        self.w1 = pos - self.i0

    def at(self, z: np.ndarray) -> np.ndarray:
        """Grid values (..., n_grid) at the frame times (linear interpolation)."""
        return z[..., self.i0] * (1.0 - self.w1) + z[..., self.i1] * self.w1


class WindowModel:
    """One window's data, grids and measurement model (the residual and its Jacobian).

    The residual is evaluated on the fine grid (``substeps`` per frame), the Jacobian on the
    frame grid: a Jacobian only steers the steps and sets the sigmas, and there the 1-substep
    quadrature's error (~1e-4 relative, measured as 0.015 in chi^2/dof) does not matter,
    while its cost is halved (measured: the Jacobian is most of a fit).
    """

    def __init__(self, data: np.ndarray, substeps: int, board: BoardParams,
                 sig_m: float, sig_f: float):
        self.board = board
        t = data[:, 0]
        n = len(t)
        self.t_s, self.t_e = float(t[0]), float(t[-1])
        self.t_c = 0.5 * (self.t_s + self.t_e)
        self.frame_dt = (self.t_e - self.t_s) / (n - 1)
        self.fine = Grid(t, substeps)
        self.coarse = Grid(t, 1)
        self.grid = self.fine.t
        meas, force = data[:, 1:7], data[:, 7]
        self.force = force
        self.meas = meas
        self.tc_frames = t - self.t_c
        self.mmask = np.isfinite(meas)
        self.fmask = np.isfinite(force)
        self.n_markers = int(self.mmask.sum())
        self.n_centre = int(self.mmask[:, 0].sum())
        # too few force samples to weigh (a dropout window): the markers alone
        self.n_force = int(self.fmask.sum()) if self.fmask.sum() >= 2 * N_PARAMS else 0
        self.n_obs = self.n_markers + self.n_force
        # each observation's time from the centre, in the order of the residual
        self.tc_rows = np.concatenate(
            [np.repeat(self.tc_frames[:, None], 6, axis=1)[self.mmask],
             self.tc_frames[self.fmask] if self.n_force else []])
        self.y = np.concatenate([meas[self.mmask] / sig_m,
                                 force[self.fmask] / sig_f if self.n_force else []])
        self.sig_m, self.sig_f = sig_m, sig_f
        self.d = board.half_wheelbase_m
        self._last = None                     # (p, chi2 result, residual) of the last point
        self._all_markers = bool(self.mmask.all())

    def inputs_from_speed(self, p: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """``p`` with phi_F, F_A, T_A and u at the start solved from a speed series (the
        EKF's) and the force samples, given p's frequency, wheel-angle phases and amplitudes
        (needs F_N in the window).

        F_A and theta_F: linear least squares of F_N on sin/cos(w tc). Then, with
        ``sf = sin(w tc) cos theta_F + cos(w tc) sin theta_F``, the power balance
        ``sqrt(m) u = sqrt(m_0) u_0 + int (a F_N + b T) / sqrt(m)`` is linear in
        ``sqrt(m_0) u_0`` and T_A: a second least-squares solve.
        """
        terms, target, ok = self._speed_regression(p, speed)
        w = TWO_PI * p[0]
        out = p.copy()
        fm = self.fmask
        basis = np.stack([np.sin(w * self.tc_frames), np.cos(w * self.tc_frames)], axis=1)[fm]
        (c1, c2), *_ = np.linalg.lstsq(basis, self.force[fm], rcond=None)
        fa, thf = math.hypot(c1, c2), math.atan2(c2, c1)
        rest = target - c1 * terms[0] - c2 * terms[1]
        X = np.stack([np.ones_like(rest),
                      math.cos(thf) * terms[2] + math.sin(thf) * terms[3]], axis=1)
        (m0u0, ta), *_ = np.linalg.lstsq(X[ok], rest[ok], rcond=None)
        out[3], out[6], out[7] = thf, fa, ta
        out[11] = m0u0 / self._root0
        return out

    def frequency_from_force(self, f_guess: float, span_hz: float, f_min: float,
                             f_max: float) -> float:
        """The frequency within ``span_hz`` of ``f_guess`` whose sinusoid explains most of
        the force samples (least squares in sin/cos at each f: the periodogram peak of an
        unevenly complete window), on a grid of an eighth of the window's resolution 1/T,
        refined by the parabola through the best three points."""
        fm = self.fmask
        tc, y = self.tc_frames[fm], self.force[fm]
        step = 1.0 / (8.0 * (self.t_e - self.t_s))
        lo, hi = max(f_guess - span_hz, f_min), min(f_guess + span_hz, f_max)
        grid = np.arange(lo, hi + 0.5 * step, step)
        if len(grid) < 3:
            return f_guess
        arg = TWO_PI * grid[:, None] * tc[None, :]
        s, c = np.sin(arg), np.cos(arg)
        ss, cc, sc = (s * s).sum(1), (c * c).sum(1), (s * c).sum(1)
        sy, cy = s @ y, c @ y
        det = ss * cc - sc * sc
        # explained sum of squares of the 2-parameter least-squares fit at each f
        power = (cc * sy * sy - 2.0 * sc * sy * cy + ss * cy * cy) / np.maximum(det, 1e-300)
        k = int(np.clip(np.argmax(power), 1, len(grid) - 2))
        p0, p1, p2 = power[k - 1:k + 2]
        curv = p0 - 2.0 * p1 + p2
        shift = 0.5 * (p0 - p2) / curv if curv < 0 else 0.0
        return float(grid[k] + np.clip(shift, -1.0, 1.0) * step)

    def wheel_angles_from_markers(self, p: np.ndarray, offset) -> np.ndarray | None:
        """``p`` with A1, A2 and the wheel-angle phases at the centre solved, given p's
        frequency, from the toe markers' velocities (None: too few samples).

        No slip: a caster joint moves along its wheel, so in the board frame its velocity is
        ``u (1, tan alpha_i)``. ``tan alpha_i`` is taken as the sinusoid itself (a guess:
        tan 0.37 rad is 5 % above 0.37), and ``v_lat = v_long (c sin + c' cos)(w tc)`` is
        linear in (c, c'): the slow samples weigh little there, so rest is not singular.
        The EKF's angles, the alternative, were 2-4 deg against a true 12 deg at 1 s into
        trial 4 (measured); a cold fit from them ended in a wrong basin (chi^2/dof 3.6).
        """
        t = self.tc_frames
        front, rear = self.meas[:, 2:4], self.meas[:, 4:6]
        axis = front - rear
        heading = np.arctan2(axis[:, 1], axis[:, 0])
        c, s = np.cos(heading), np.sin(heading)
        ox, oy = offset
        # the joints: markers minus the rotated offset
        shift = np.stack([c * ox - s * oy, s * ox + c * oy], axis=1)
        k = 2                                      # central difference over +-2 frames
        if len(t) < 4 * k + 4:
            return None
        dt = t[2 * k:] - t[:-2 * k]
        e_long = np.stack([c, s], axis=1)[k:-k]
        e_lat = np.stack([-s, c], axis=1)[k:-k]
        arg = TWO_PI * p[0] * t[k:-k]
        basis = np.stack([np.sin(arg), np.cos(arg)], axis=1)
        out = p.copy()
        for joint, (ia, ith, sign) in ((front - shift, (4, 1, 1.0)), (rear - shift, (5, 2, -1.0))):
            v = (joint[2 * k:] - joint[:-2 * k]) / dt[:, None]
            v_long, v_lat = (v * e_long).sum(1), (v * e_lat).sum(1)
            ok = np.isfinite(v_long) & np.isfinite(v_lat)
            if ok.sum() < 8:
                return None
            (c1, c2), *_ = np.linalg.lstsq(basis[ok] * v_long[ok, None], v_lat[ok], rcond=None)
            # alpha_1 = A1 sin(w tc + th1); alpha_2 = -A2 sin(w tc + th2)
            out[ia] = math.hypot(c1, c2)
            out[ith] = math.atan2(sign * c2, sign * c1)
        return out

    def _speed_regression(self, p: np.ndarray, speed: np.ndarray):
        """The power balance's regressors at the frames: ``int (a, b) x (sin, cos)(w tc) /
        sqrt(m)`` (4, n), the target ``sqrt(m) u`` (n,) and where it is finite."""
        f, th1, th2, _, A1, A2 = p[:6]
        tc = self.grid - self.t_c
        w = TWO_PI * f
        al1, al2 = A1 * np.sin(w * tc + th1), -A2 * np.sin(w * tc + th2)
        a, b, _, _ = no_slip_coefficients(al1, al2, 0.0, 0.0, self.board.half_wheelbase_m)
        root = np.sqrt(effective_mass(self.board, a, b))
        self._root0 = float(root[0])
        sw, cw = np.sin(w * tc), np.cos(w * tc)
        h = float(self.grid[1] - self.grid[0])
        terms = self.fine.at(cumulative_simpson_uniform(
            np.stack([a * sw, a * cw, b * sw, b * cw]) / root, h))
        target = self.fine.at(root) * speed
        return terms, target, np.isfinite(target)

    def _model(self, xs, ys, hs, fs, offset):
        """Weighted model of the observations from the board state at the frame times: the
        centre marker at (x, y), each toe marker at its joint (+-d, 0) plus ``offset``
        (board frame) rotated by the heading."""
        c, s = np.cos(hs), np.sin(hs)
        ox, oy = offset
        b0, b1 = self.d + ox, -self.d + ox
        model = np.stack([xs, ys, xs + c * b0 - s * oy, ys + s * b0 + c * oy,
                          xs + c * b1 - s * oy, ys + s * b1 + c * oy], axis=-1)   # (n, 6)
        out = model[self.mmask] / self.sig_m
        return np.concatenate([out, fs[self.fmask] / self.sig_f]) if self.n_force else out

    def _chi2(self, r: np.ndarray):
        nm = self.n_markers
        cm, cf = float(r[:nm] @ r[:nm]), float(r[nm:] @ r[nm:])
        return cm + cf, (cm, cf)

    def chi2(self, p: np.ndarray):
        """chi^2 at ``p``: (total, (markers, force), the (4, grid) trajectory x y heading u).
        Sets ``residual``; the last point's result is reused (Gauss-Newton asks again for the
        point it just accepted)."""
        return drain(self.chi2_stages(p))

    def chi2_stages(self, p: np.ndarray):
        """Generator form of :meth:`chi2` (two stages: the trajectory, then the residual)."""
        if self._last is not None and np.array_equal(self._last[0], p):
            self.residual = self._last[2]
            return self._last[1]
        traj = yield from predict_stages(self.board, p[:, None], self.grid, self.t_c)
        x, y, hd, u, fg = (z[0] for z in traj)
        yield
        at = self.fine.at
        r = self.y - self._model(at(x), at(y), at(hd), at(fg), p[N_DYN:])
        self.residual = r
        out = (*self._chi2(r), np.stack([x, y, hd, u]))
        self._last = (p.copy(), out, r)
        return out

    def linearise(self, p: np.ndarray):
        """Generator (yields between stages): returns ``(J, r, chi2, parts)``, the weighted
        Jacobian (n_obs, 12) and the residual and chi^2 at ``p`` (fine grid)."""
        chi2, parts, _ = yield from self.chi2_stages(p)
        r = self.residual
        yield
        values, deriv = yield from jacobian_stages(self.board, p, self.coarse.t, self.t_c)
        yield
        dx, dy, dh, _, df = self.coarse.at(deriv)                  # (12, n) each
        hs = self.coarse.at(values[2])
        c, s = np.cos(hs), np.sin(hs)
        ox, oy = p[N_DYN:]
        b0, b1 = self.d + ox, -self.d + ox
        # toe markers: d/d(ox, oy) = R(heading) e_x, R(heading) e_y; the centre: 0
        n = len(hs)
        jac = np.empty((N_PARAMS, n, 6))                          # d(marker coordinate)/dp
        jac[:N_DYN, :, 0], jac[:N_DYN, :, 1] = dx, dy
        jac[:N_DYN, :, 2] = dx - (s * b0 + c * oy) * dh
        jac[:N_DYN, :, 3] = dy + (c * b0 - s * oy) * dh
        jac[:N_DYN, :, 4] = dx - (s * b1 + c * oy) * dh
        jac[:N_DYN, :, 5] = dy + (c * b1 - s * oy) * dh
        yield
        jac[N_DYN:, :, :2] = 0.0
        jac[N_DYN, :, 2::2], jac[N_DYN, :, 3::2] = c[:, None], s[:, None]
        jac[N_DYN + 1, :, 2::2], jac[N_DYN + 1, :, 3::2] = -s[:, None], c[:, None]
        jac *= 1.0 / self.sig_m
        J = np.empty((self.n_obs, N_PARAMS))
        J[:self.n_markers] = (jac.reshape(N_PARAMS, -1) if self._all_markers
                              else jac[:, self.mmask]).T
        if self.n_force:
            J[self.n_markers:, :N_DYN] = df[:, self.fmask].T / self.sig_f
            J[self.n_markers:, N_DYN:] = 0.0
        return J, r, chi2, parts
