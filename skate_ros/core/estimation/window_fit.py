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

from skate_ros.core.errors import ParameterError
from skate_ros.core.params import section_from_config, spec
from skate_ros.core.estimation.ring import SampleRing
from skate_ros.core.estimation.staged import StagedFit

TWO_PI = 2.0 * math.pi
N_CHANNELS = 3               # alpha_1, -alpha_2, F_N
COLUMNS = 2 + 2 * N_CHANNELS  # t, three values, three reference variances, the EKF's f
STAGES_MAX = 64               # a staged fit's frames, at most (its data view must survive)


@dataclass(frozen=True)
class WindowFitParams:
    """``config/estimator.yaml`` section ``window_fit`` (see the comments there)."""

    fit_every_frames: int = field(metadata=spec('', 'int>0'))
    fit_max_rate_hz: float = field(metadata=spec('Hz', 'positive'))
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
        return section_from_config(cls, path, 'window_fit', overrides)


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


class WindowFit(StagedFit):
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
        self._ring = SampleRing(params.fit_max_samples, COLUMNS)
        k = N_CHANNELS
        self._ia, self._ib = 1 + 2 * np.arange(k), 2 + 2 * np.arange(k)
        self.clear()

    def clear(self) -> None:
        """Forget the samples and the warm start (a restart of the filter)."""
        self._ring.clear()
        self._frames = 0         # pushes since the last fit
        self._fit_t: float | None = None  # the newest sample's t when the last fit started
        self._t_newest: float | None = None
        self._first_t: float | None = None
        self._warm: tuple[float, np.ndarray] | None = None   # (w, (K, 2) amplitudes at t = 0)
        self.solution: WindowSolution | None = None
        self._job = None                # a staged fit in progress (a generator)
        self._last: WindowSolution | None = None

    def push(self, t: float, alpha1: float, alpha2: float, force: float,
             var1: float, var2: float, var_force: float, ekf_frequency_hz: float) -> bool:
        """Store one sample (NaN values are left out of the fit); True when a fit is due.

        Args:
            t: s since the session's first frame. alpha1, alpha2: wheel angles, rad.
            force: F_N, N. var1, var2, var_force: their reference variances.
            ekf_frequency_hz: the EKF's frequency at this frame (the stationarity check).
        """
        row = (t, alpha1, -alpha2, force, var1, var2, var_force, ekf_frequency_hz)
        self._ring.push(row)
        if self._first_t is None:
            self._first_t = t
        self._frames += 1
        return self._fit_due(t)

    def samples(self) -> np.ndarray:
        """(n, COLUMNS) the stored samples inside the window, oldest first (a view)."""
        data = self._ring.newest()
        if not len(data):
            return data
        return self._ring.since(data[-1, 0] - self.window_s, strict=True)

    def fit(self, w_guess: float) -> WindowSolution | None:
        """Fit the window now (warm-started; cold from ``w_guess``, rad/s).

        Returns:
            the new solution, or None if too few data (``solution`` is then unchanged).
        """
        self._run_now(w_guess)
        return self._last

    def _fit_steps(self, w_guess: float):
        """The fit as a generator: it yields between stages; at the end ``solution`` (and
        ``_last``) hold the result (``_last`` None if too few data). Few numpy calls: each
        costs microseconds here, the arithmetic does not. The window's samples are a view
        of the buffer, not overwritten for capacity - n pushes."""
        self._frames = 0
        self._fit_t = self._t_newest       # the newest sample when this fit took its window
        self._last = None
        data = self.samples()
        p, k = self.p, N_CHANNELS
        n = len(data)
        if n < 2 * COLUMNS or n > self._ring.capacity - STAGES_MAX:
            return
        t = data[:, 0]
        t0, t1 = float(t[0]), float(t[-1])
        t_mid = 0.5 * (t0 + t1)
        tc = t - t_mid
        Y = data[:, 1:1 + k].T                              # (3, n)
        M = np.isfinite(Y)
        counts_l = M.sum(axis=1).tolist()
        chan = [c >= 2 * COLUMNS for c in counts_l]
        if not (chan[0] or chan[1]):
            return
        if all(c == n for c in counts_l):                   # the common case: no gaps
            Mf = None
            ref_l = data[:, 1 + k:1 + 2 * k].mean(axis=0).tolist()
        else:
            M &= np.array(chan)[:, None]
            Mf = M.astype(float)
            Y = np.where(M, Y, 0.0)
            ref_l = (np.where(M, data[:, 1 + k:1 + 2 * k].T, 0.0).sum(axis=1)
                     / np.maximum(counts_l, 1)).tolist()
        ref_l = [r if (ok and r > 0) else 1.0 for r, ok in zip(ref_l, chan)]
        if self._warm is None:
            w, amps = w_guess, np.zeros((k, 2))
            iterations = p.fit_cold_iterations
        else:
            w, ab0 = self._warm
            th = w * t_mid                                   # the phase at t = 0 moved to t_mid
            rot = np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])
            amps = ab0 @ rot                                 # (a, b) rotated to the centre
            iterations = p.fit_iterations
        ia, ib = self._ia, self._ib
        free = np.zeros(1 + 2 * k)                           # unused channel: identity rows
        free[1:] = np.repeat([0.0 if c else 1.0 for c in chan], 2)
        wsel = np.array([1.0 / r if c else 0.0 for r, c in zip(ref_l, chan)])
        J = np.zeros((k, n, 1 + 2 * k))                      # d model / d (w, a_k, b_k)
        rows = np.arange(k)
        yield
        for it in range(iterations + 1):
            arg = w * tc
            s, c = np.sin(arg), np.cos(arg)
            a, b = amps[:, :1], amps[:, 1:]
            R = Y - a * s - b * c                            # residuals (3, n)
            if Mf is not None:
                R *= Mf
            if it == iterations:
                break
            J[:, :, 0] = tc * (a * c - b * s)
            J[rows, :, ia] = s
            J[rows, :, ib] = c
            if Mf is not None:
                J *= Mf[:, :, None]
            yield
            Jw = J.reshape(-1, 1 + 2 * k)
            JtW = Jw.T * np.repeat(wsel, n)
            Nm = JtW @ Jw
            Nm.flat[::2 + 2 * k] += free
            if not Nm[0, 0] > 0.0:
                Nm[0, 0] = 1.0          # amplitudes all zero (cold start): no w step yet
            try:
                step = np.linalg.solve(Nm, JtW @ R.ravel())
            except np.linalg.LinAlgError:
                return
            w = min(max(w + float(step[0]), self.w_min), self.w_max)
            amps = amps + step[1:].reshape(k, 2)
            yield
        yield
        # noise model: residual variance and AR(1) rho per channel (J from the last step)
        rss_l = (R * R).sum(axis=1).tolist()
        lag_l = (R[:, 1:] * R[:, :-1]).sum(axis=1).tolist()
        n_used = max(sum(chan), 1)
        cw = math.cos(w * (t1 - t0) / (n - 1))
        s2_l, rho_l, weff = [], [], []
        for rss, lag, cnt, ok in zip(rss_l, lag_l, counts_l, chan):
            s2 = rss / max(cnt - 2 - 1.0 / n_used, 1.0)
            rho = min(max(lag / rss, 0.0), p.fit_max_correlation) if rss > 0 else 0.0
            # AR(1) spectrum at the fitted frequency relative to white noise of the same
            # variance: a sinusoid's parameters see the noise density at w
            v = s2 * (1.0 - rho * rho) / (1.0 - 2.0 * rho * cw + rho * rho)
            s2_l.append(s2)
            rho_l.append(rho)
            weff.append(1.0 / v if ok and v > 0 else 0.0)
        Jw = J.reshape(-1, 1 + 2 * k)
        Nm = (Jw.T * np.repeat(weff, n)) @ Jw
        Nm.flat[::2 + 2 * k] += free
        try:
            cov = np.linalg.inv(Nm)
        except np.linalg.LinAlgError:
            return
        yield
        # (w, a_k, b_k) -> (f, theta_k at the centre, A_k): theta = atan2(b, a), A = hypot;
        # then phi_0 = theta - w t_c (phases at t = 0): var grows by (2 pi t_c sigma_f)^2
        ab = amps.tolist()
        G = np.zeros((1 + 2 * k, 1 + 2 * k))
        G0 = np.zeros((1 + 2 * k, 1 + 2 * k))
        G[0, 0] = G0[0, 0] = 1.0 / TWO_PI
        amp, theta = [], []
        for i, (ai, bi) in enumerate(ab):
            A2 = max(ai * ai + bi * bi, 1e-300)
            A = math.sqrt(A2)
            amp.append(A)
            theta.append(math.atan2(bi, ai))
            G[1 + i, ia[i]], G[1 + i, ib[i]] = -bi / A2, ai / A2
            G[1 + k + i, ia[i]], G[1 + k + i, ib[i]] = ai / A, bi / A
        G0[:] = G
        G0[1:1 + k, 0] = -t_mid                              # d(phi_0)/dw = -t_c
        both = np.vstack((G, G0[1:1 + k]))
        var = ((both @ cov) * both).sum(axis=1).tolist()     # diag(G C G')
        sd = [math.sqrt(max(v, 0.0)) for v in var]
        row = np.array([w / TWO_PI, *(th - w * t_mid for th in theta), *amp])
        sigma = np.array([sd[0], *sd[1 + 2 * k:], *sd[1 + k:1 + 2 * k]])
        ratio = [s2 / r if ok else 0.0 for s2, r, ok in zip(s2_l, ref_l, chan)]
        # full: spans the window since the (re)start and holds fit_min_fill of its frames
        # (at the buffer's mean frame interval)
        span_ok = t1 - self._first_t >= self.window_s and \
            max(counts_l[:2]) >= p.fit_min_fill * self.window_s * (n - 1) / max(t1 - t0, 1e-9)
        # stationarity: the EKF's own frequency must not have moved over the window (a step
        # or a drift inside it: one sinusoid does not describe the window, and the EKF's
        # wheel-angle series carries its re-locking transient)
        spread = float(data[:, -1].std())
        valid = bool(span_ok and max(ratio) <= p.fit_max_residual_ratio
                     and spread <= p.fit_max_frequency_spread_hz)
        # warm start: amplitudes at t = 0, so a later window can rotate them to its centre
        th = -w * t_mid
        rot = np.array([[math.cos(th), math.sin(th)], [-math.sin(th), math.cos(th)]])
        self._warm = (w, amps @ rot)
        self.solution = WindowSolution(
            row=row, sigma=sigma, centre_s=float(t_mid), centre_phase=np.array(theta),
            centre_phase_sigma=np.array(sd[1:1 + k]), residual_ratio=np.array(ratio),
            correlation=np.array(rho_l), channels=np.array(chan),
            frequency_spread_hz=spread, valid=valid)
        self._last = self.solution
