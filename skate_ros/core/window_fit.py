"""Sliding-window sinusoid fit with one frequency shared by alpha_1, alpha_2 and F_N.

The online estimator pushes one sample per frame, ``(t, alpha_1, alpha_2, F_N)`` plus each
channel's reference variance, into a ring buffer of the last ``fit_window_s``; every
``fit_every_frames`` frames a Gauss-Newton fit of ::

    alpha_1 = A1 sin(w t + phi_1),  -alpha_2 = A2 sin(w t + phi_2),  F_N = F_A sin(w t + phi_F)

(Ito's eqs. 1-3, one shared ``w = 2 pi f``) is run on the window, warm-started from the
previous solution (the first one from the EKF's frequency). Internally each channel is
``a_k sin(w tc) + b_k cos(w tc)`` with ``tc`` the time from the window centre, where the
phase and frequency estimates are uncorrelated.

Noise model (the sigmas): per channel, additive zero-mean Gaussian errors of unknown variance,
estimated from the fit's residuals, with an AR(1) correlation ``rho`` also estimated from the
residuals (lag-1 autocorrelation, clipped to [0, fit_max_correlation]). A sinusoid's
parameters see the noise spectral density at its own frequency, so the effective white
variance is ``s2 (1 - rho^2) / (1 - 2 rho cos(w dt) + rho^2)`` (the AR(1) spectrum at w over
its white-noise level); it weights the channels in the shared frequency and scales the
covariance ``(J' W J)^-1``. For F_N, which is the measured force sample, the errors are the
sensor's white noise (rho ~ 0). For the wheel angles, which are not measured directly (the
markers give positions; a wheel angle from a single frame does not exist, and one differenced
from two frames has ~5 deg of noise at 1 m/s), the series is the EKF's a-posteriori angle:
far less noisy, but smoothed, so its errors are correlated over the filter's time constant and
the AR(1) correction is what keeps their sigmas honest (measured: rho 0-0.35, so it is small).

Validity: the window must span ``fit_window_s``; every channel's residual variance must be
within ``fit_max_residual_ratio`` of its reference (F_N: ``force_noise_n^2``; alpha_i: the
EKF's mean posterior variance over the window); and the EKF's own frequency must have stayed
put over the window (standard deviation below ``fit_max_frequency_spread_hz``). A frequency
step or drift inside the window fails these, and the estimator then reports the EKF's row.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError
from .params import from_mapping, load_ros_parameters, spec

TWO_PI = 2.0 * math.pi
N_CHANNELS = 3               # alpha_1, -alpha_2, F_N
COLUMNS = 2 + 2 * N_CHANNELS  # t, three values, three reference variances, the EKF's f


@dataclass(frozen=True)
class WindowFitParams:
    """``config/estimator.yaml`` section ``window_fit`` (see the comments there)."""

    fit_every_frames: int = field(metadata=spec('', 'int>0'))
    fit_iterations: int = field(metadata=spec('', 'int>0'))
    fit_cold_iterations: int = field(metadata=spec('', 'int>0'))
    fit_max_samples: int = field(metadata=spec('', 'int>0'))
    fit_min_fill: float = field(metadata=spec('', 'positive'))
    fit_max_residual_ratio: float = field(metadata=spec('', 'positive'))
    fit_max_correlation: float = field(metadata=spec('', 'positive'))
    fit_max_frequency_spread_hz: float = field(metadata=spec('Hz', 'positive'))

    def validate(self, where: str) -> None:
        if not self.fit_max_correlation < 1.0:
            raise ParameterError(f'{where}: fit_max_correlation must be < 1, got '
                                 f'{self.fit_max_correlation}')
        if not self.fit_min_fill <= 1.0:
            raise ParameterError(f'{where}: fit_min_fill must be <= 1, got {self.fit_min_fill}')

    @classmethod
    def from_config(cls, path: str = 'estimator.yaml', **overrides) -> 'WindowFitParams':
        """Section ``window_fit`` of ``path`` with keyword overrides."""
        raw = load_ros_parameters(path)
        if 'window_fit' not in raw:
            raise ParameterError(f'{path}: no section window_fit')
        return from_mapping(cls, {**raw['window_fit'], **overrides}, f'{path}: window_fit')


@dataclass
class WindowSolution:
    """One window fit.

    Attributes:
        row: (7,) ``[f, phi_1, phi_2, phi_F, A1, A2, F_A]`` (Hz, rad, rad, N), phases referred
            to t = 0 (the session's first frame), *not* canonicalised (amplitudes >= 0).
        sigma: (7,) their 1-sigma; a phase at t = 0 carries ``2 pi t_c sigma_f``.
        centre_s: the window centre ``t_c`` (s since t = 0).
        centre_phase, centre_phase_sigma: (3,) phases at the window centre and 1-sigma.
        residual_ratio: (3,) residual variance / reference variance per channel.
        correlation: (3,) lag-1 autocorrelation of the residuals (rho).
        channels: (3,) bool, the channels that entered the fit.
        frequency_spread_hz: standard deviation of the EKF's frequency over the window.
        valid: the window spans fit_window_s and every residual ratio is within the limit.
    """

    row: np.ndarray
    sigma: np.ndarray
    centre_s: float
    centre_phase: np.ndarray
    centre_phase_sigma: np.ndarray
    residual_ratio: np.ndarray
    correlation: np.ndarray
    channels: np.ndarray
    frequency_spread_hz: float
    valid: bool


class WindowFit:
    """Ring buffer of the last ``window_s`` of samples and the shared-frequency fit.

    Args:
        params: the ``window_fit`` section.
        window_s: the window length (the estimator's ``fit_window_s``).
        min_frequency_hz, max_frequency_hz: the fit's frequency is kept inside these.
    """

    def __init__(self, params: WindowFitParams, window_s: float,
                 min_frequency_hz: float, max_frequency_hz: float):
        self.p, self.window_s = params, window_s
        self.w_min, self.w_max = TWO_PI * min_frequency_hz, TWO_PI * max_frequency_hz
        self._buf = np.full((params.fit_max_samples, COLUMNS), np.nan)
        self.clear()

    def clear(self) -> None:
        """Forget the samples and the warm start (a restart of the filter)."""
        self._n = 0              # samples stored (<= capacity)
        self._head = 0           # next write position
        self._frames = 0         # pushes since the last fit
        self._first_t: float | None = None
        self._warm: tuple[float, np.ndarray] | None = None   # (w, (K, 2) amplitudes at t = 0)
        self.solution: WindowSolution | None = None

    def push(self, t: float, alpha1: float, alpha2: float, force: float,
             var1: float, var2: float, var_force: float, ekf_frequency_hz: float) -> bool:
        """Store one sample (NaN values are left out of the fit); True when a fit is due.

        Args:
            t: s since the session's first frame. alpha1, alpha2: wheel angles, rad.
            force: F_N, N. var1, var2, var_force: their reference variances.
            ekf_frequency_hz: the EKF's frequency at this frame (the stationarity check).
        """
        self._buf[self._head] = (t, alpha1, -alpha2, force, var1, var2, var_force,
                                 ekf_frequency_hz)
        self._head = (self._head + 1) % len(self._buf)
        self._n = min(self._n + 1, len(self._buf))
        if self._first_t is None:
            self._first_t = t
        self._frames += 1
        return self._frames >= self.p.fit_every_frames

    def samples(self) -> np.ndarray:
        """(n, COLUMNS) the stored samples inside the window, oldest first."""
        cap = len(self._buf)
        idx = (np.arange(self._n) + (self._head - self._n)) % cap
        data = self._buf[idx]
        return data[data[:, 0] > data[-1, 0] - self.window_s] if self._n else data

    def fit(self, w_guess: float) -> WindowSolution | None:
        """Fit the window (warm-started; cold from ``w_guess``, rad/s). None if too few data."""
        self._frames = 0
        data = self.samples()
        p = self.p
        if len(data) < 2 * COLUMNS:
            return None
        t = data[:, 0]
        t_mid = 0.5 * (t[0] + t[-1])
        tc = t - t_mid
        Y = data[:, 1:1 + N_CHANNELS].T                      # (3, n)
        M = np.isfinite(Y)
        counts = M.sum(axis=1)
        channels = counts >= 2 * COLUMNS
        if not channels[0] and not channels[1]:
            return None
        M &= channels[:, None]
        Mf = M.astype(float)
        Y = np.where(M, Y, 0.0)
        ref = (np.where(M, data[:, 1 + N_CHANNELS:1 + 2 * N_CHANNELS].T, 0.0).sum(axis=1)
               / np.maximum(counts, 1))                    # mean reference variance
        ref = np.where(channels & (ref > 0), ref, 1.0)
        if self._warm is None:
            w, amps = w_guess, np.zeros((N_CHANNELS, 2))
            iterations = p.fit_cold_iterations
        else:
            w, ab0 = self._warm
            th = w * t_mid                                   # the phase at t = 0 moved to t_mid
            c0, s0 = math.cos(th), math.sin(th)
            # a sin(w t + p) = A cos(p) ..., rotate the (a, b) of t = 0 to the centre
            amps = np.stack([ab0[:, 0] * c0 - ab0[:, 1] * s0,
                             ab0[:, 0] * s0 + ab0[:, 1] * c0], axis=1)
            iterations = p.fit_iterations
        k = N_CHANNELS
        ia, ib = 1 + 2 * np.arange(k), 2 + 2 * np.arange(k)
        wvec = np.repeat(channels / ref, len(t))            # per-sample weights (3n,)
        J = np.zeros((k, len(t), 1 + 2 * k))                # d model / d (w, a_k, b_k)
        free = np.zeros(1 + 2 * k)                          # unused channel: identity rows
        free[ia], free[ib] = ~channels, ~channels
        for it in range(iterations + 1):
            arg = w * tc
            s, c = np.sin(arg), np.cos(arg)
            a, b = amps[:, :1], amps[:, 1:]
            R = (Y - a * s - b * c) * Mf                      # residuals (3, n)
            if it == iterations:
                break
            J[:, :, 0] = tc * (a * c - b * s) * Mf
            J[ia // 2, :, ia], J[ib // 2 - 1, :, ib] = Mf * s, Mf * c
            Jw = J.reshape(-1, 1 + 2 * k)
            JtW = Jw.T * wvec
            Nm = JtW @ Jw
            Nm.flat[::2 + 2 * k] += free
            if not Nm[0, 0] > 0.0:
                Nm[0, 0] = 1.0          # amplitudes all zero (cold start): no w step yet
            try:
                step = np.linalg.solve(Nm, JtW @ R.ravel())
            except np.linalg.LinAlgError:
                return None
            w = min(max(w + step[0], self.w_min), self.w_max)
            amps = amps + step[1:].reshape(k, 2)
        # noise model: residual variance and AR(1) rho per channel (J from the last step)
        rss = (R * R).sum(axis=1)
        dof = np.maximum(counts - 2 - 1.0 / max(int(channels.sum()), 1), 1.0)
        s2 = rss / dof
        lag1 = (R[:, 1:] * R[:, :-1]).sum(axis=1)
        rho = np.clip(lag1 / np.maximum(rss, 1e-300), 0.0, p.fit_max_correlation)
        # AR(1) spectrum at the fitted frequency relative to white noise of the same variance:
        # a sinusoid's parameters see the noise density at w, not the long-run variance
        cw = math.cos(w * (t[-1] - t[0]) / max(len(t) - 1, 1))
        v_eff = np.where(channels, s2 * (1.0 - rho * rho) / (1.0 - 2.0 * rho * cw + rho * rho),
                         1.0)
        Jw = J.reshape(-1, 1 + 2 * k)
        Nm = (Jw.T * np.repeat(channels / np.maximum(v_eff, 1e-300), len(t))) @ Jw
        Nm.flat[::2 + 2 * k] += free
        try:
            cov = np.linalg.inv(Nm)
        except np.linalg.LinAlgError:
            return None
        # (w, a_k, b_k) -> (f, theta_k at the centre, A_k): theta = atan2(b, a), A = hypot
        amp = np.hypot(amps[:, 0], amps[:, 1])
        theta = np.arctan2(amps[:, 1], amps[:, 0])
        a2 = np.maximum(amp * amp, 1e-300)
        G = np.zeros((1 + 2 * k, 1 + 2 * k))
        G[0, 0] = 1.0 / TWO_PI
        for i in range(k):
            G[1 + i, ia[i]], G[1 + i, ib[i]] = -amps[i, 1] / a2[i], amps[i, 0] / a2[i]
            G[1 + k + i, ia[i]] = amps[i, 0] / max(amp[i], 1e-150)
            G[1 + k + i, ib[i]] = amps[i, 1] / max(amp[i], 1e-150)
        cov_c = G @ cov @ G.T                                # centre phases
        centre_sigma = np.sqrt(np.maximum(np.diag(cov_c)[1:1 + k], 0.0))
        G0 = np.eye(1 + 2 * k)
        G0[1:1 + k, 0] = -TWO_PI * t_mid                     # phi_0 = theta_c - w t_c
        cov0 = G0 @ cov_c @ G0.T
        phi0 = theta - w * t_mid
        row = np.r_[w / TWO_PI, phi0, amp]
        sigma = np.sqrt(np.maximum(np.diag(cov0), 0.0))
        ratio = np.where(channels, s2 / ref, 0.0)
        # full: spans the window since the (re)start, and holds fit_min_fill of its frames
        # at the mean frame interval of the whole buffer
        span_ok = t[-1] - self._first_t >= self.window_s and \
            counts[:2].max() >= p.fit_min_fill * self.window_s * (len(t) - 1) / max(
                t[-1] - t[0], 1e-9)
        # stationarity: the EKF's own frequency must not have moved over the window (a step
        # or a drift inside it: one sinusoid does not describe the window, and the EKF's
        # wheel-angle series carries its re-locking transient)
        spread = float(np.std(data[:, -1]))
        valid = bool(span_ok and np.all(ratio <= p.fit_max_residual_ratio)
                     and spread <= p.fit_max_frequency_spread_hz)
        # warm start: amplitudes at t = 0, so a later window can rotate them to its centre
        c0, s0 = math.cos(-w * t_mid), math.sin(-w * t_mid)
        ab0 = np.stack([amps[:, 0] * c0 - amps[:, 1] * s0,
                        amps[:, 0] * s0 + amps[:, 1] * c0], axis=1)
        self._warm = (w, ab0)
        self.solution = WindowSolution(row=row, sigma=sigma, centre_s=float(t_mid),
                                       centre_phase=theta, centre_phase_sigma=centre_sigma,
                                       residual_ratio=ratio, correlation=rho,
                                       channels=channels, frequency_spread_hz=spread,
                                       valid=valid)
        return self.solution
