"""Extended Kalman filter of the caster board fed by the three markers and the force channel.

State (15,), SI units::

    0 x, 1 y, 2 theta       world pose of the centre (theta unwrapped)
    3 u                     longitudinal speed, board frame
    4 a1, 5 r1              alpha_1 and its rate      \
    6 a2, 7 r2              alpha_2 and its rate       | harmonic oscillators at omega_f
    8 F, 9 dF               lateral force F_N, rate    | (x'' = -omega_f^2 x + noise)
    10 T, 11 dT             yaw moment T, rate        /
    12 omega_f              the shared angular frequency 2 pi f, rad/s
    13 ox, 14 oy            toe-marker offset from the joints, board frame, m

Process (MODEL.md section 1): ``x' = u (cos th - a sin th)``, ``y' = u (sin th + a cos th)``,
``th' = b u``, ``m_eff u' = a F + b T - (M a a' + I b b') u``. Measurements: the positions of the
three markers (centre; joint i plus the rotated offset) and F. Positions, not angles, are
measured, so the no-slip relation is never inverted and rest (u = 0) is not singular: there the
wheel angles are simply unobserved and their covariance stays at the prior.

Because every input is an oscillator at the one tracked frequency, this filter is also the
sinusoid fit: ``(a1, r1/omega_f)`` is ``A1 (sin th1, cos th1)`` and so on (see sinefit.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from .caster import BoardParams
from .errors import ParameterError
from .params import spec

N_STATE = 15
IX, IY, ITH, IU, IA1, IR1, IA2, IR2, IF, IDF, IT, IDT, IW, IOX, IOY = range(N_STATE)
OSCILLATORS = ((IA1, IR1), (IA2, IR2), (IF, IDF), (IT, IDT))


@dataclass(frozen=True)
class OnlineParams:
    """``config/estimator.yaml`` section ``online`` (see the comments there)."""

    marker_roles: tuple = field(metadata=spec('', 'list'))
    marker_noise_m: float = field(metadata=spec('m', 'positive'))
    force_noise_n: float = field(metadata=spec('N', 'positive'))
    toe_marker_offset_m: tuple = field(metadata=spec('m', 'list:finite'))
    toe_marker_offset_sigma_m: float = field(metadata=spec('m', 'nonnegative'))
    initial_speed_sigma_mps: float = field(metadata=spec('m/s', 'positive'))
    initial_frequency_hz: float = field(metadata=spec('Hz', 'positive'))
    initial_frequency_sigma_hz: float = field(metadata=spec('Hz', 'positive'))
    initial_wheel_angle_sigma_rad: float = field(metadata=spec('rad', 'positive'))
    initial_force_sigma_n: float = field(metadata=spec('N', 'positive'))
    initial_torque_sigma_nm: float = field(metadata=spec('N m', 'positive'))
    q_position_m: float = field(metadata=spec('m/sqrt(s)', 'nonnegative'))
    q_heading_rad: float = field(metadata=spec('rad/sqrt(s)', 'nonnegative'))
    q_speed_mps: float = field(metadata=spec('m/s/sqrt(s)', 'nonnegative'))
    q_wheel_angle_rad: float = field(metadata=spec('rad/sqrt(s)', 'nonnegative'))
    q_force_n: float = field(metadata=spec('N/sqrt(s)', 'nonnegative'))
    q_torque_nm: float = field(metadata=spec('N m/sqrt(s)', 'nonnegative'))
    q_frequency_hz: float = field(metadata=spec('Hz/sqrt(s)', 'nonnegative'))
    frequency_min_hz: float = field(metadata=spec('Hz', 'positive'))
    frequency_max_hz: float = field(metadata=spec('Hz', 'positive'))
    same_phase_sigma: float = field(metadata=spec('', 'positive'))
    gate_chi2_marker: float = field(metadata=spec('', 'positive'))
    gate_chi2_force: float = field(metadata=spec('', 'positive'))
    max_consecutive_rejections: int = field(metadata=spec('', 'int>0'))
    restart_gap_s: float = field(metadata=spec('s', 'positive'))
    reorder_tolerance_s: float = field(metadata=spec('s', 'nonnegative'))
    max_step_s: float = field(metadata=spec('s', 'positive'))
    fit_window_s: float = field(metadata=spec('s', 'positive'))

    def validate(self, where: str) -> None:
        if len(self.marker_roles) != 3 or not all(isinstance(r, str) for r in self.marker_roles):
            raise ParameterError(f'{where}: marker_roles must be 3 labels [board, front, rear], '
                                 f'got {list(self.marker_roles)}')
        if len(self.toe_marker_offset_m) != 2:
            raise ParameterError(f'{where}: toe_marker_offset_m must be [x, y]')
        if not self.frequency_min_hz < self.initial_frequency_hz < self.frequency_max_hz:
            raise ParameterError(f'{where}: initial_frequency_hz must lie inside '
                                 f'(frequency_min_hz, frequency_max_hz)')


class _Filter(ExtendedKalmanFilter):
    """filterpy's EKF with the nonlinear state propagation of the board (predict_x)."""

    def __init__(self, owner: 'BoardEKF'):
        super().__init__(dim_x=N_STATE, dim_z=7)
        self.owner = owner
        self.x = np.zeros(N_STATE)

    def predict_x(self, u=0):
        # x = x + RK4 step of f(x) over dt (F, the Jacobian, is set by the owner beforehand)
        self.x = self.owner.propagate(self.x, self.owner.dt)


class BoardEKF:
    """The board EKF (state layout in the module docstring).

    Attributes:
        kf: the filterpy ExtendedKalmanFilter; ``kf.x`` (15,) and ``kf.P`` (15, 15) are the
            current posterior (read-only for users).
        rejected: count of gated-out measurement groups since construction.
        consecutive_rejections: marker groups rejected in a row (reset by an accepted one).
    """

    def __init__(self, board: BoardParams, params: OnlineParams):
        self.board, self.p = board, params
        self.d = board.half_wheelbase_m
        self.M, self.I = board.mass_kg, board.inertia_kgm2
        self.kf = _Filter(self)
        self.dt = 0.0
        self.rejected = 0
        self.consecutive_rejections = 0
        self.w_min = 2.0 * math.pi * params.frequency_min_hz
        self.w_max = 2.0 * math.pi * params.frequency_max_hz

    # ---- initialisation ------------------------------------------------------------------
    def initialise(self, centre: np.ndarray, front: np.ndarray, rear: np.ndarray,
                   force: float, speed: float = 0.0, speed_sigma: float | None = None) -> None:
        """Start at the pose the markers show (all three finite), by default from rest."""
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
        sig[IOX] = sig[IOY] = p.toe_marker_offset_sigma_m
        self.kf.x = x
        self.kf.P = np.diag(sig ** 2)
        self.consecutive_rejections = 0

    # ---- process model -------------------------------------------------------------------
    def _udot(self, u, a1, r1, a2, r2, F, T):
        t1, t2 = math.tan(a1), math.tan(a2)
        s1, s2 = 1.0 + t1 * t1, 1.0 + t2 * t2
        a, b = 0.5 * (t1 + t2), (t1 - t2) / (2.0 * self.d)
        da, db = 0.5 * (s1 * r1 + s2 * r2), (s1 * r1 - s2 * r2) / (2.0 * self.d)
        # m_eff du/dt = a F_N + b T - (M a a' + I b b') u
        return ((a * F + b * T - (self.M * a * da + self.I * b * db) * u)
                / (self.M * (1.0 + a * a) + self.I * b * b))

    def f(self, x: np.ndarray) -> np.ndarray:
        """Continuous-time state derivative."""
        th, u, a1, a2 = x[ITH], x[IU], x[IA1], x[IA2]
        t1, t2 = math.tan(a1), math.tan(a2)
        a, b = 0.5 * (t1 + t2), (t1 - t2) / (2.0 * self.d)
        c, s = math.cos(th), math.sin(th)
        w2 = x[IW] * x[IW]
        out = np.zeros(N_STATE)
        out[IX] = u * (c - a * s)  # x' = u cos th - v sin th, v = a u
        out[IY] = u * (s + a * c)  # y' = u sin th + v cos th
        out[ITH] = b * u           # th' = omega = b u
        out[IU] = self._udot(u, a1, x[IR1], a2, x[IR2], x[IF], x[IT])
        for i, j in OSCILLATORS:
            out[i] = x[j]          # q' = r
            out[j] = -w2 * x[i]    # r' = -omega_f^2 q
        return out

    def propagate(self, x: np.ndarray, dt: float) -> np.ndarray:
        """One RK4 step of the process model (the board and the oscillators)."""
        k1 = self.f(x)
        k2 = self.f(x + 0.5 * dt * k1)
        k3 = self.f(x + 0.5 * dt * k2)
        k4 = self.f(x + dt * k3)
        return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """A = df/dx, analytic except the speed row's wheel-angle columns (differenced)."""
        th, u, a1, a2 = x[ITH], x[IU], x[IA1], x[IA2]
        t1, t2 = math.tan(a1), math.tan(a2)
        s1, s2 = 1.0 + t1 * t1, 1.0 + t2 * t2
        a, b = 0.5 * (t1 + t2), (t1 - t2) / (2.0 * self.d)
        da = 0.5 * (s1 * x[IR1] + s2 * x[IR2])
        db = (s1 * x[IR1] - s2 * x[IR2]) / (2.0 * self.d)
        c, s = math.cos(th), math.sin(th)
        d, M, I = self.d, self.M, self.I
        m = M * (1.0 + a * a) + I * b * b
        A = np.zeros((N_STATE, N_STATE))
        A[IX, ITH], A[IX, IU] = u * (-s - a * c), c - a * s
        A[IX, IA1], A[IX, IA2] = -u * s * 0.5 * s1, -u * s * 0.5 * s2
        A[IY, ITH], A[IY, IU] = u * (c - a * s), s + a * c
        A[IY, IA1], A[IY, IA2] = u * c * 0.5 * s1, u * c * 0.5 * s2
        A[ITH, IU], A[ITH, IA1], A[ITH, IA2] = b, u * s1 / (2 * d), -u * s2 / (2 * d)
        A[IU, IU] = -(M * a * da + I * b * db) / m
        A[IU, IR1] = -(M * a * 0.5 * s1 + I * b * s1 / (2 * d)) * u / m
        A[IU, IR2] = -(M * a * 0.5 * s2 - I * b * s2 / (2 * d)) * u / m
        A[IU, IF], A[IU, IT] = a / m, b / m
        h = 1e-6
        args = [u, a1, x[IR1], a2, x[IR2], x[IF], x[IT]]
        for col, k in ((IA1, 1), (IA2, 3)):
            hi, lo = list(args), list(args)
            hi[k] += h
            lo[k] -= h
            A[IU, col] = (self._udot(*hi) - self._udot(*lo)) / (2 * h)
        w = x[IW]
        for i, j in OSCILLATORS:
            A[i, j] = 1.0
            A[j, i] = -w * w
            A[j, IW] = -2.0 * w * x[i]
        return A

    def process_noise(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Q = diag(q^2) dt; each oscillator's amplitude diffuses alike in (q, r/omega_f)."""
        p, w = self.p, x[IW]
        q = np.zeros(N_STATE)
        q[IX] = q[IY] = p.q_position_m
        q[ITH], q[IU] = p.q_heading_rad, p.q_speed_mps
        for (i, j), qi in zip(OSCILLATORS, (p.q_wheel_angle_rad, p.q_wheel_angle_rad,
                                            p.q_force_n, p.q_torque_nm)):
            q[i], q[j] = qi, qi * w
        q[IW] = 2.0 * math.pi * p.q_frequency_hz
        return np.diag(q * q * dt)

    def predict(self, dt: float) -> None:
        """Propagate the posterior by ``dt`` (split into steps no longer than max_step_s)."""
        steps = max(1, math.ceil(dt / self.p.max_step_s - 1e-9))
        h = dt / steps
        for _ in range(steps):
            self.dt = h
            A = self.jacobian(self.kf.x)
            Ah = A * h
            self.kf.F = np.eye(N_STATE) + Ah + 0.5 * Ah @ Ah  # F = exp(A dt), 2nd order
            self.kf.Q = self.process_noise(self.kf.x, h)
            self.kf.predict()                                  # x = f(x); P = FPF' + Q
            self.kf.x[IW] = min(max(self.kf.x[IW], self.w_min), self.w_max)

    # ---- measurement model ---------------------------------------------------------------
    def marker_model(self, x: np.ndarray):
        """Predicted (3, 2) marker positions and their (6, 15) Jacobian."""
        c, s = math.cos(x[ITH]), math.sin(x[ITH])
        ox, oy = x[IOX], x[IOY]
        z = np.empty((3, 2))
        H = np.zeros((6, N_STATE))
        z[0] = x[IX], x[IY]
        H[0, IX] = H[1, IY] = 1.0
        for k, sign in ((1, 1.0), (2, -1.0)):
            bx = sign * self.d + ox
            z[k] = x[IX] + c * bx - s * oy, x[IY] + s * bx + c * oy
            r = 2 * k
            H[r, IX] = H[r + 1, IY] = 1.0
            H[r, ITH], H[r + 1, ITH] = -s * bx - c * oy, c * bx - s * oy
            H[r, IOX], H[r, IOY] = c, -s
            H[r + 1, IOX], H[r + 1, IOY] = s, c
        return z, H

    def update(self, markers: np.ndarray, force: float, same_phase: bool) -> dict:
        """Gate and fuse one frame.

        Args:
            markers: (3, 2) centre, front-toe, rear-toe positions; NaN rows are occluded.
            force: the F_N sample, NaN if missing.
            same_phase: add the paper's F_N / T same-phase pseudo-measurement.

        Returns:
            counts of the groups used and rejected in this frame.
        """
        kf, p = self.kf, self.p
        x, P = kf.x, kf.P
        zhat, Hm = self.marker_model(x)
        rows, zs, hs, rs = [], [], [], []
        used = rejected = 0
        nis = 0.0
        r_m = p.marker_noise_m ** 2
        S_all = Hm @ P @ Hm.T                               # S = HPH' + R, all markers
        for k in range(3):
            mx, my = markers[k]
            if not (math.isfinite(mx) and math.isfinite(my)):
                continue
            r = 2 * k
            yx, yy = mx - zhat[k, 0], my - zhat[k, 1]
            sxx, sxy, syy = S_all[r, r] + r_m, S_all[r, r + 1], S_all[r + 1, r + 1] + r_m
            # d^2 = y' S^-1 y with the 2x2 inverse written out
            d2 = (syy * yx * yx - 2.0 * sxy * yx * yy + sxx * yy * yy) / (sxx * syy - sxy * sxy)
            if not d2 <= p.gate_chi2_marker:
                rejected += 1
                continue
            used += 1
            nis += d2
            rows.append(Hm[r:r + 2])
            zs.append(markers[k])
            hs.append(zhat[k])
            rs += [r_m, r_m]
        if math.isfinite(force):
            Hf = np.zeros((1, N_STATE))
            Hf[0, IF] = 1.0
            y = force - x[IF]
            S = P[IF, IF] + p.force_noise_n ** 2
            if y * y / S > p.gate_chi2_force:
                rejected += 1
            else:
                rows.append(Hf)
                zs.append([force])
                hs.append([x[IF]])
                rs.append(p.force_noise_n ** 2)
        elif same_phase:
            Hs, hval, sigma = self._same_phase(x)
            rows.append(Hs)
            zs.append([0.0])
            hs.append([hval])
            rs.append(sigma ** 2)
        self.rejected += rejected
        if used:
            self.consecutive_rejections = 0
        elif rejected:
            self.consecutive_rejections += rejected
        if rows:
            H = np.vstack(rows)
            z = np.concatenate([np.ravel(v) for v in zs])
            hx = np.concatenate([np.ravel(v) for v in hs])
            # K = PH'(HPH' + R)^-1; x = x + K(z - h(x)); P = (I-KH)P(I-KH)' + KRK'
            kf.update(z, lambda _x: H, lambda _x: hx, R=np.diag(rs))
            kf.x[IW] = min(max(kf.x[IW], self.w_min), self.w_max)
        return {'markers_used': used, 'rejected': rejected,
                'nis': nis / (2 * used) if used else float('nan')}

    def _same_phase(self, x: np.ndarray):
        """h = (F dT/w - dF/w T) / A_F = A_T sin(phase_T - phase_F), wanted 0; H; sigma.

        Divided by A_F (held constant in H) so that shrinking F_N's amplitude cannot satisfy
        it; only T's phase is pulled onto F_N's.
        """
        w = x[IW]
        F, dF, T, dT = x[IF], x[IDF], x[IT], x[IDT]
        amp_f = max(math.hypot(F, dF / w), self.p.force_noise_n)
        h = (F * dT - dF * T) / (w * amp_f)
        H = np.zeros((1, N_STATE))
        H[0, IF], H[0, IDT], H[0, IDF], H[0, IT] = dT, F, -T, -dF
        H /= w * amp_f
        H[0, IW] = -h / w
        amp_t = max(math.hypot(T, dT / w), 0.1 * self.p.initial_torque_sigma_nm)
        return H, h, self.p.same_phase_sigma * amp_t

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
        J = np.zeros((6, N_STATE))
        J[0, IX] = J[1, IY] = J[2, ITH] = J[3, IU] = 1.0
        J[4, IU], J[4, IA1], J[4, IA2] = a, 0.5 * s1 * u, 0.5 * s2 * u   # v = a u
        J[5, IU], J[5, IA1], J[5, IA2] = b, s1 * u / (2 * self.d), -s2 * u / (2 * self.d)
        return state, J @ self.kf.P @ J.T
