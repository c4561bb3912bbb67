"""Extended Kalman filter of the caster board fed by the three markers and the force channel.

State (16,), SI units::

    0 x, 1 y, 2 theta       world pose of the centre (theta unwrapped)
    3 u                     longitudinal speed, board frame
    4 a1, 5 r1              alpha_1 and its rate      \
    6 a2, 7 r2              alpha_2 and its rate       | harmonic oscillators at omega_f
    8 F, 9 dF               lateral force F_N, rate    | (x'' = -omega_f^2 x + noise)
    10 T, 11 dT             yaw moment T, rate        /
    12 omega_f              the shared angular frequency 2 pi f, rad/s
    13 ox, 14 oy            toe-marker offset from the joints, board frame, m
    15 omega_f'             rate of change of omega_f (the rider changing cadence), rad/s^2

Process (MODEL.md section 1): ``x' = u (cos th - a sin th)``, ``y' = u (sin th + a cos th)``,
``th' = b u``, ``m_eff u' = a F + b T - (M a a' + I b b') u``, ``omega_f' = omega_f'`` (a
constant-rate cadence model: a drift is followed without lag, a step re-locks through the rate).
Measurements: the positions of the three markers (centre; joint i plus the rotated offset) and
F. Positions, not angles, are measured, so the no-slip relation is never inverted and rest
(u = 0) is not singular: there the wheel angles are simply unobserved.

Adaptive process noise: the per-dof NIS of the fused markers and force is averaged over
``nis_time_constant_s``; when that average exceeds ``nis_threshold`` (the model no longer
explains the measurements) the frequency and frequency-rate noise variances are scaled up by
(average / threshold)^2, at most ``nis_max_q_scale``. Measured: it does not fire on a 0.3 Hz
step (the oscillators absorb the phase error frame by frame, so the per-frame innovations stay
white; the rate state does the re-locking); it is a guard against gross mismatch.

The covariance steps are filterpy's (``filterpy.kalman.predict`` for ``P = F P F' + Q`` and
``filterpy.kalman.update``, Joseph form, for the batch update, fed the linearised measurement
``z - h(x) + H x``). Its ``ExtendedKalmanFilter`` class is not used: its per-call overhead
(argument handling, ``eye``/``diag`` re-allocations) is about a third of the per-frame cost,
while these two functions cost 16 and 63 us against 9 and 45 us written out (measured, 16
states, 7 rows). The mean is propagated by RK4 and the Jacobian is analytic; the
gates share one ``P H'``.

Because every input is an oscillator at the one tracked frequency, this filter is also the
sinusoid fit: ``(a1, r1/omega_f)`` is ``A1 (sin th1, cos th1)`` and so on (see sinefit.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import predict as kalman_predict
from filterpy.kalman import update as kalman_update

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.estimation.online_params import OnlineParams

N_STATE = 16
(IX, IY, ITH, IU, IA1, IR1, IA2, IR2, IF, IDF, IT, IDT, IW, IOX, IOY,
 IWD) = range(N_STATE)
OSCILLATORS = ((IA1, IR1), (IA2, IR2), (IF, IDF), (IT, IDT))
MAX_ROWS = 7   # 3 markers x 2 axes + force (or the same-phase pseudo-measurement)


@dataclass
class FilterState:
    """The posterior: ``x`` (16,) and ``P`` (16, 16) (read-only for users)."""

    x: np.ndarray
    P: np.ndarray


class BoardEKF:
    """The board EKF (state layout in the module docstring).

    Attributes:
        kf: the posterior (``kf.x``, ``kf.P``).
        rejected: count of gated-out measurement groups since construction.
        consecutive_rejections: marker groups rejected in a row (reset by an accepted one).
        nis_avg: running per-dof NIS of markers and force (expected 1 when the model fits).
        q_scale: the current multiplier of the frequency and frequency-rate noise variance.
    """

    def __init__(self, board: BoardParams, params: OnlineParams):
        self.board, self.p = board, params
        self.d = board.half_wheelbase_m
        self.M, self.I = board.mass_kg, board.inertia_kgm2
        self.kf = FilterState(np.zeros(N_STATE), np.eye(N_STATE))
        self.rejected = 0
        self.consecutive_rejections = 0
        self.singular_updates = 0
        self.w_min = 2.0 * math.pi * params.frequency_min_hz
        self.w_max = 2.0 * math.pi * params.frequency_max_hz
        self.wd_max = 2.0 * math.pi * params.frequency_rate_max_hz_per_s
        self.nis_avg, self.q_scale = 1.0, 1.0
        self._dt_last = params.max_step_s
        self.r_marker = params.marker_noise_m ** 2
        self.r_force = params.force_noise_n ** 2
        # preallocated work arrays
        self._eye = np.eye(N_STATE)
        self._Q = np.zeros((N_STATE, N_STATE))              # process noise (diagonal)
        self._A = np.zeros((N_STATE, N_STATE))
        for i, j in OSCILLATORS:
            self._A[i, j] = 1.0                     # q' = r
        self._A[IW, IWD] = 1.0                      # omega_f' = omega_f rate
        self._H = np.zeros((MAX_ROWS, N_STATE))
        self._H[0, IX] = self._H[1, IY] = 1.0
        for r in (2, 4):
            self._H[r, IX] = self._H[r + 1, IY] = 1.0
        self._y = np.zeros(MAX_ROWS)
        self._r = np.zeros(MAX_ROWS)
        self._qp = None

    # ---- initialisation ------------------------------------------------------------------
    def initialise(self, centre: np.ndarray, front: np.ndarray, rear: np.ndarray,
                   force: float, speed: float = 0.0, speed_sigma: float | None = None) -> None:
        """Start at the pose the markers show (all three finite), by default from rest.

        Args:
            centre, front, rear: (2,) marker positions, m.
            force: the F_N sample, N (NaN if missing).
            speed: initial u, m/s; speed_sigma its 1-sigma (default initial_speed_sigma_mps).
        """
        p = self.p
        ox, oy = p.toe_marker_offset_m
        axis = front - rear
        th = math.atan2(axis[1], axis[0])  # a common toe offset does not turn this axis
        x = np.zeros(N_STATE)
        x[IX], x[IY], x[ITH], x[IU] = centre[0], centre[1], th, speed
        x[IW] = 2.0 * math.pi * p.initial_frequency_hz
        x[IOX], x[IOY] = ox, oy
        w = x[IW]
        sig = np.zeros(N_STATE)
        sig[IX] = sig[IY] = p.marker_noise_m
        sig[ITH] = 2.0 * p.marker_noise_m / (2.0 * self.d)
        sig[IU] = p.initial_speed_sigma_mps if speed_sigma is None else speed_sigma
        sig[IA1] = sig[IA2] = p.initial_wheel_angle_sigma_rad
        sig[IR1] = sig[IR2] = p.initial_wheel_angle_sigma_rad * w
        if math.isfinite(force):
            x[IF] = force
            sig[IF] = p.force_noise_n
        else:
            sig[IF] = p.initial_force_sigma_n
        sig[IDF] = p.initial_force_sigma_n * w
        sig[IT], sig[IDT] = p.initial_torque_sigma_nm, p.initial_torque_sigma_nm * w
        sig[IW] = 2.0 * math.pi * p.initial_frequency_sigma_hz
        sig[IWD] = 2.0 * math.pi * p.initial_frequency_rate_sigma_hz_per_s
        sig[IOX] = sig[IOY] = p.toe_marker_offset_sigma_m
        self.kf.x = x
        self.kf.P = np.diag(sig ** 2)
        self.consecutive_rejections = 0
        self.nis_avg, self.q_scale = 1.0, 1.0

    # ---- process model -------------------------------------------------------------------
    def _f(self, s: list) -> list:
        """Continuous-time derivative of the state ``s`` (a list of 16 floats)."""
        th, u, a1, r1, a2, r2 = s[ITH], s[IU], s[IA1], s[IR1], s[IA2], s[IR2]
        t1, t2 = math.tan(a1), math.tan(a2)
        s1, s2 = 1.0 + t1 * t1, 1.0 + t2 * t2
        d2 = 2.0 * self.d
        a, b = 0.5 * (t1 + t2), (t1 - t2) / d2
        da, db = 0.5 * (s1 * r1 + s2 * r2), (s1 * r1 - s2 * r2) / d2
        c, sn = math.cos(th), math.sin(th)
        w2 = s[IW] * s[IW]
        # m_eff du/dt = a F_N + b T - (M a a' + I b b') u,  m_eff = M (1 + a^2) + I b^2
        udot = ((a * s[IF] + b * s[IT] - (self.M * a * da + self.I * b * db) * u)
                / (self.M * (1.0 + a * a) + self.I * b * b))
        return [u * (c - a * sn),   # x' = u cos th - v sin th, v = a u
                u * (sn + a * c),   # y' = u sin th + v cos th
                b * u,              # th' = omega = b u
                udot,
                r1, -w2 * a1,       # q' = r, r' = -omega_f^2 q (each oscillator)
                r2, -w2 * a2,
                s[IDF], -w2 * s[IF],
                s[IDT], -w2 * s[IT],
                s[IWD],             # omega_f' = omega_f rate
                0.0, 0.0, 0.0]

    def propagate(self, x: np.ndarray, dt: float) -> np.ndarray:
        """One RK4 step of the process model (the board, the oscillators, the cadence)."""
        s = x.tolist()
        h2 = 0.5 * dt
        k1 = self._f(s)
        k2 = self._f([v + h2 * k for v, k in zip(s, k1)])
        k3 = self._f([v + h2 * k for v, k in zip(s, k2)])
        k4 = self._f([v + dt * k for v, k in zip(s, k3)])
        h6 = dt / 6.0
        return np.array([v + h6 * (p + 2.0 * q + 2.0 * r + z)
                         for v, p, q, r, z in zip(s, k1, k2, k3, k4)])

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """A = df/dx, analytic (written into a preallocated array: do not keep it)."""
        th, u, a1, r1, a2, r2, F, T, w = (x[ITH], x[IU], x[IA1], x[IR1], x[IA2], x[IR2],
                                          x[IF], x[IT], x[IW])
        t1, t2 = math.tan(a1), math.tan(a2)
        s1, s2 = 1.0 + t1 * t1, 1.0 + t2 * t2
        d, M, I = self.d, self.M, self.I
        a, b = 0.5 * (t1 + t2), (t1 - t2) / (2.0 * d)
        da = 0.5 * (s1 * r1 + s2 * r2)
        db = (s1 * r1 - s2 * r2) / (2.0 * d)
        c, s = math.cos(th), math.sin(th)
        m = M * (1.0 + a * a) + I * b * b
        udot = (a * F + b * T - (M * a * da + I * b * db) * u) / m
        A = self._A
        A[IX, ITH], A[IX, IU] = u * (-s - a * c), c - a * s
        A[IX, IA1], A[IX, IA2] = -u * s * 0.5 * s1, -u * s * 0.5 * s2
        A[IY, ITH], A[IY, IU] = u * (c - a * s), s + a * c
        A[IY, IA1], A[IY, IA2] = u * c * 0.5 * s1, u * c * 0.5 * s2
        A[ITH, IU], A[ITH, IA1], A[ITH, IA2] = b, u * s1 / (2 * d), -u * s2 / (2 * d)
        A[IU, IU] = -(M * a * da + I * b * db) / m
        A[IU, IR1] = -(M * a * 0.5 * s1 + I * b * s1 / (2 * d)) * u / m
        A[IU, IR2] = -(M * a * 0.5 * s2 - I * b * s2 / (2 * d)) * u / m
        A[IU, IF], A[IU, IT] = a / m, b / m
        # d(udot)/d(alpha_k) = (dN/d alpha_k - udot dm/d alpha_k) / m, with N the numerator;
        # d tan/d alpha = s, d s/d alpha = 2 t s
        for col, ak, bk, dak, dbk in (
                (IA1, 0.5 * s1, s1 / (2 * d), t1 * s1 * r1, t1 * s1 * r1 / d),
                (IA2, 0.5 * s2, -s2 / (2 * d), t2 * s2 * r2, -t2 * s2 * r2 / d)):
            dN = F * ak + T * bk - u * (M * (ak * da + a * dak) + I * (bk * db + b * dbk))
            dm = 2.0 * M * a * ak + 2.0 * I * b * bk
            A[IU, col] = (dN - udot * dm) / m
        for i, j in OSCILLATORS:
            A[j, i] = -w * w              # r' = -w^2 q
            A[j, IW] = -2.0 * w * x[i]
        return A

    def predict(self, dt: float) -> None:
        """Propagate the posterior by ``dt`` (split into steps no longer than max_step_s)."""
        p, kf = self.p, self.kf
        steps = max(1, math.ceil(dt / p.max_step_s - 1e-9))
        h = dt / steps
        self._dt_last = dt
        q_const, q_w2 = self._q_parts()
        qs = self.q_scale
        for _ in range(steps):
            Ah = self.jacobian(kf.x) * h
            F = self._eye + Ah + 0.5 * (Ah @ Ah)                 # F = exp(A dt), 2nd order
            kf.x = self.propagate(kf.x, h)                      # x = f(x)
            w = kf.x[IW]
            # Q = diag(q^2) dt; each oscillator's amplitude diffuses alike in (q, r/omega_f)
            q = q_const + (w * w) * q_w2
            if qs != 1.0:
                q[IW] *= qs
                q[IWD] *= qs
            self._Q.flat[::N_STATE + 1] = q * h
            _, kf.P = kalman_predict(kf.x, kf.P, F, self._Q)   # P = F P F' + Q
            self._clamp()

    def _q_parts(self):
        """Process-noise densities q^2 = q_const + omega_f^2 q_w2 (per state, cached)."""
        if self._qp is None:
            p = self.p
            qc, qw = np.zeros(N_STATE), np.zeros(N_STATE)
            qc[IX] = qc[IY] = p.q_position_m ** 2
            qc[ITH], qc[IU] = p.q_heading_rad ** 2, p.q_speed_mps ** 2
            for (i, j), qi in zip(OSCILLATORS, (p.q_wheel_angle_rad, p.q_wheel_angle_rad,
                                                p.q_force_n, p.q_torque_nm)):
                qc[i], qw[j] = qi * qi, qi * qi      # rate: (q omega_f)^2
            qc[IW] = (2.0 * math.pi * p.q_frequency_hz) ** 2
            qc[IWD] = (2.0 * math.pi * p.q_frequency_rate_hz_per_s) ** 2
            self._qp = (qc, qw)
        return self._qp

    def plausible(self) -> bool:
        """The state is inside the physical envelope: |u| below ``max_plausible_speed_mps``,
        wheel angles below 90 deg (the no-slip tan is singular there); NaN fails too. Outside,
        the filter has diverged (a time jump it integrated across, measured: u 1112 m/s two
        frames after one) and must restart, not coast on. (A non-finite P is the estimator's
        per-frame check, which runs first.)"""
        x = self.kf.x
        return bool(abs(x[IU]) <= self.p.max_plausible_speed_mps
                    and abs(x[IA1]) < 0.5 * math.pi and abs(x[IA2]) < 0.5 * math.pi)

    def finite(self) -> bool:
        """No NaN or infinity in the state or its covariance."""
        return math.isfinite(float(self.kf.x.sum()) + float(self.kf.P.sum()))

    def position_sigma(self) -> float:
        """1-sigma of the centre's position, m (the root of the trace of its 2x2 block)."""
        P = self.kf.P
        return math.sqrt(max(P[IX, IX] + P[IY, IY], 0.0))

    def _clamp(self) -> None:
        x = self.kf.x
        x[IW] = min(max(x[IW], self.w_min), self.w_max)
        x[IWD] = min(max(x[IWD], -self.wd_max), self.wd_max)

    # ---- measurement model ---------------------------------------------------------------
    def marker_model(self, x: np.ndarray):
        """Predicted (3, 2) marker positions and their (6, 16) Jacobian (a view of a
        preallocated array)."""
        th, ox, oy, px, py = x[ITH], x[IOX], x[IOY], x[IX], x[IY]
        c, s = math.cos(th), math.sin(th)
        H = self._H
        z = [px, py, 0.0, 0.0, 0.0, 0.0]
        for r, sign in ((2, 1.0), (4, -1.0)):
            bx = sign * self.d + ox
            z[r], z[r + 1] = px + c * bx - s * oy, py + s * bx + c * oy
            H[r, ITH], H[r + 1, ITH] = -s * bx - c * oy, c * bx - s * oy
            H[r, IOX], H[r, IOY] = c, -s
            H[r + 1, IOX], H[r + 1, IOY] = s, c
        return np.array(z).reshape(3, 2), H[:6]

    def update(self, markers: np.ndarray, force: float, same_phase: bool) -> dict:
        """Gate and fuse one frame.

        Args:
            markers: (3, 2) centre, front-toe, rear-toe positions; NaN rows are occluded.
            force: the F_N sample, NaN if missing.
            same_phase: add the paper's F_N / T same-phase pseudo-measurement.

        Returns:
            counts of the groups used and rejected in this frame, and the per-dof NIS.
        """
        kf, p = self.kf, self.p
        x, P = kf.x, kf.P
        zhat, _ = self.marker_model(x)
        H, yv, rv = self._H, self._y, self._r
        H[6] = 0.0
        hval = sigma = 0.0
        if not math.isfinite(force) and same_phase:
            hval, sigma = self._same_phase(x, H[6])
        else:
            H[6, IF] = 1.0
        PHt = P @ H.T                                       # P H' (all 7 rows, once)
        S_all = H @ PHt                                     # H P H'
        S_m = S_all.tolist()
        zl = zhat.ravel().tolist()
        rows: list[int] = []
        used = rejected = dof = 0
        nis = nis_all = 0.0
        r_m = self.r_marker
        ml = markers.tolist()
        for k in range(3):
            mx, my = ml[k]
            if not (math.isfinite(mx) and math.isfinite(my)):
                continue
            r = 2 * k
            yx, yy = mx - zl[r], my - zl[r + 1]
            sxx, sxy, syy = S_m[r][r] + r_m, S_m[r][r + 1], S_m[r + 1][r + 1] + r_m
            # d^2 = y' S^-1 y with the 2x2 inverse written out
            det = sxx * syy - sxy * sxy
            # (det > r^2 in exact arithmetic; 0 or NaN only when P has blown up: rejected, and
            # the estimator's envelope check restarts the filter)
            d2 = (syy * yx * yx - 2.0 * sxy * yx * yy + sxx * yy * yy) / det if det > 0.0 \
                else math.inf
            if not d2 <= p.gate_chi2_marker:
                rejected += 1
                continue
            used += 1
            nis += d2
            rows += [r, r + 1]
            yv[r], yv[r + 1] = yx, yy
            rv[r] = rv[r + 1] = r_m
        if math.isfinite(force):
            y = force - x[IF]
            S = S_m[6][6] + self.r_force
            if y * y / S > p.gate_chi2_force:
                rejected += 1
            else:
                nis_all += y * y / S
                dof += 1
                yv[6], rv[6] = y, self.r_force
                rows.append(6)
        elif same_phase:
            yv[6], rv[6] = -hval, sigma ** 2                # z = 0
            rows.append(6)
        self.rejected += rejected
        nis_all += nis
        dof += 2 * used
        if dof:
            self._adapt(nis_all / dof)
        if used:
            self.consecutive_rejections = 0
        elif rejected:
            self.consecutive_rejections += rejected
        if rows:
            # one batch update (filterpy, Joseph form) of the linearised measurement:
            # z - h(x) = (z - h(x) + H x) - H x
            Hs = H[rows]
            z_lin = yv[rows] + Hs @ x
            with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
                # (filterpy divides elementwise when inv fails: caught just below)
                x_new, P_new = kalman_update(x, P, z_lin, np.diag(rv[rows]), Hs)
            # (a NaN or an inf anywhere makes the sum non-finite: one check, not two scans)
            if not math.isfinite(float(x_new.sum()) + float(P_new.sum())):
                # a degenerate covariance (filterpy divides elementwise when inv fails):
                # keep the prior, say so
                self.singular_updates += 1
                return {'markers_used': 0, 'rejected': rejected, 'nis': float('nan'),
                        'singular': True}
            kf.x = x_new
            kf.P = 0.5 * (P_new + P_new.T)
            self._clamp()
        return {'markers_used': used, 'rejected': rejected,
                'nis': nis / (2 * used) if used else float('nan')}

    def _adapt(self, nis_dof: float) -> None:
        """Running per-dof NIS of markers and force (first-order filter with time constant
        nis_time_constant_s) and the frequency-noise scale it implies: 1 while the average is
        below nis_threshold, (average / threshold)^2 above, at most nis_max_q_scale."""
        p = self.p
        gain = min(1.0, self._dt_last / p.nis_time_constant_s)
        self.nis_avg += gain * (nis_dof - self.nis_avg)
        excess = self.nis_avg / p.nis_threshold
        self.q_scale = min(max(excess * excess, 1.0), p.nis_max_q_scale) if excess > 1.0 \
            else 1.0

    def _same_phase(self, x: np.ndarray, Hrow: np.ndarray):
        """h = (F dT/w - dF/w T) / A_F = A_T sin(phase_T - phase_F), wanted 0; H; sigma.

        Divided by A_F (held constant in H) so that shrinking F_N's amplitude cannot satisfy
        it; only T's phase is pulled onto F_N's. Writes H into ``Hrow``.
        """
        w = x[IW]
        F, dF, T, dT = x[IF], x[IDF], x[IT], x[IDT]
        amp_f = max(math.hypot(F, dF / w), self.p.force_noise_n)
        h = (F * dT - dF * T) / (w * amp_f)
        g = 1.0 / (w * amp_f)
        Hrow[IF], Hrow[IDT], Hrow[IDF], Hrow[IT] = dT * g, F * g, -T * g, -dF * g
        Hrow[IW] = -h / w
        amp_t = max(math.hypot(T, dT / w), 0.1 * self.p.initial_torque_sigma_nm)
        return h, self.p.same_phase_sigma * amp_t

    # ---- outputs ---------------------------------------------------------------------------
    def board_state(self):
        """``[x, y, theta, u, v, omega]`` (theta wrapped) and its (6, 6) covariance."""
        x = self.kf.x
        u, a1, a2 = x[IU], x[IA1], x[IA2]
        t1, t2 = math.tan(a1), math.tan(a2)
        s1, s2 = 1.0 + t1 * t1, 1.0 + t2 * t2
        a, b = 0.5 * (t1 + t2), (t1 - t2) / (2.0 * self.d)
        th = math.atan2(math.sin(x[ITH]), math.cos(x[ITH]))
        state = np.array([x[IX], x[IY], th, u, a * u, b * u])
        d2 = 2.0 * self.d
        J = np.array([[1.0, 0, 0, 0, 0, 0, 0],      # columns: states 0..6 (x .. alpha_2)
                      [0, 1.0, 0, 0, 0, 0, 0],
                      [0, 0, 1.0, 0, 0, 0, 0],
                      [0, 0, 0, 1.0, 0, 0, 0],
                      [0, 0, 0, a, 0.5 * s1 * u, 0, 0.5 * s2 * u],     # v = a u
                      [0, 0, 0, b, s1 * u / d2, 0, -s2 * u / d2]])    # omega = b u
        sub = self.kf.P[:IA2 + 1, :IA2 + 1]
        return state, J @ sub @ J.T
