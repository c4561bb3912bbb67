"""Residuals of the reduced-order caster-board model and the tests run on them.

Three residual channels, each built so that it is white noise of unit variance when the model and
its noise model are right (docs/ANALYSIS.md derives each):

- **work residual** (dynamic): the power balance of MODEL.md integrated over short windows,
  ``w_k = E(t_k+1) - E(t_k) - integral (a F_N + b T + Q_extra) u dt`` with the kinetic energy
  ``E = m_eff u^2 / 2``. It needs only first derivatives of the markers (no du/dt), and its noise
  is known: the energy samples' noise (independent once the windows are as long as the
  derivative filter) enters each window twice with opposite signs, the force noise once. The
  residual is whitened with that covariance.
- **kinematic residual** (measurement): the no-slip consistency ``v - a u`` and
  ``d (omega - b u)``, each divided by its predicted standard deviation. A toe-marker offset
  breaks it; the dynamics do not enter.
- **generalized-force residual** (for spectra and ``force_residual_rms_N``): MODEL.md's equation
  solved for the missing ``Q_extra`` from smoothed ``u, du/dt, a, b, da/dt, db/dt``, N.

Also here: the Ljung-Box whiteness test, a Welch spectrum, the trajectory error of a forward
simulation against the measurement.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.linalg import cholesky_banded, solve_banded
from scipy.signal import savgol_coeffs, welch

from skate_ros.core.errors import DataError


@dataclass(frozen=True)
class LjungBox:
    """Ljung-Box portmanteau test: ``q`` ~ chi2(lags - dof) when the series is white."""

    q: float
    p_value: float
    lags: int
    n: int


def ljung_box(x, lags: int, dof: int = 0) -> LjungBox:
    """Ljung-Box statistic ``Q = n (n + 2) sum_k rho_k^2 / (n - k)`` over ``k = 1..lags``.

    Args:
        x: the residual series (NaNs are dropped, which is only right if they are few).
        lags: number of autocorrelation lags; capped at ``n // 4`` so every lag has support.
        dof: parameters fitted to an ARMA model of ``x`` (0 for regression residuals).

    Raises:
        DataError: fewer than 8 finite samples.
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 8:
        raise DataError(f'Ljung-Box test needs at least 8 samples, got {n}')
    lags = int(max(1, min(lags, n // 4)))
    x = x - x.mean()
    denom = float(np.dot(x, x))
    if denom <= 0.0:
        return LjungBox(0.0, 1.0, lags, n)
    rho = np.array([np.dot(x[:-k], x[k:]) / denom for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, lags + 1))))
    return LjungBox(q, float(stats.chi2.sf(q, max(1, lags - dof))), lags, n)


def spectrum(x, rate_hz: float, segment_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density of the longest finite run of ``x`` (units^2/Hz).

    Raises:
        DataError: the longest finite run has fewer than 16 samples.
    """
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if len(starts) == 0 or np.max(stops - starts) < 16:
        raise DataError('spectrum needs a gap-free run of at least 16 samples')
    i = int(np.argmax(stops - starts))
    run = x[starts[i]:stops[i]]
    nperseg = int(min(len(run), max(16, round(segment_s * rate_hz))))
    return welch(run - run.mean(), fs=rate_hz, nperseg=nperseg)


def derivative_gain(window: int, order: int, dt: float) -> float:
    """Noise gain of the centre tap of a Savitzky-Golay first derivative (per unit white noise)."""
    return float(np.linalg.norm(savgol_coeffs(window, order, deriv=1, delta=dt, use='dot')))


@dataclass
class WorkWindows:
    """Windows ``[start_k, start_k + span]`` (frame indices) of the work residual.

    Attributes:
        start, stop: (K,) frame indices of each window's end samples (sorted).
        weights: (span + 1,) closed Newton-Cotes weights, s: ``integral g dt`` over window k is
            ``weights @ g[start_k:stop_k + 1]`` (exact for polynomials of degree span; the
            trapezoid rule's ``dt^2/12`` error is ~1 % of a 6 Hz power at 120 Hz, enough to fake
            a small dissipation).
        n_frames: N.
    """

    start: np.ndarray
    stop: np.ndarray
    weights: np.ndarray
    n_frames: int

    @property
    def span(self) -> int:
        return len(self.weights) - 1

    @property
    def samples(self) -> np.ndarray:
        """The frame indices where the energy is sampled (window ends), sorted, unique."""
        return np.unique(np.concatenate([self.start, self.stop]))

    def gather(self, values: np.ndarray) -> np.ndarray:
        """(K, span + 1) values at each window's frames."""
        return values[self.start[:, None] + np.arange(self.span + 1)[None, :]]

    def integrate(self, values: np.ndarray) -> np.ndarray:
        return self.gather(values) @ self.weights

    def difference(self, values: np.ndarray) -> np.ndarray:
        return values[self.stop] - values[self.start]


def newton_cotes(span: int, dt: float) -> np.ndarray:
    """Closed Newton-Cotes weights on ``span + 1`` equispaced points, step ``dt``."""
    nodes = np.arange(span + 1, dtype=float)
    vander = np.vander(nodes, increasing=True).T
    moments = np.array([span ** (k + 1) / (k + 1) for k in range(span + 1)])
    return np.linalg.solve(vander, moments) * dt


def work_windows(valid: np.ndarray, span: int, dt: float) -> WorkWindows:
    """Tile every run of ``valid`` frames with windows of ``span`` frames.

    Raises:
        DataError: no run is long enough for one window.
    """
    valid = np.asarray(valid, dtype=bool)
    edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
    start = []
    for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        start.extend(range(s, e - span, span))
    if not start:
        raise DataError(f'no stretch of {span + 1} valid frames for the work residual')
    start = np.array(start)
    return WorkWindows(start, start + span, newton_cotes(span, dt), len(valid))


def derivative_autocorrelation(window: int, order: int) -> np.ndarray:
    """Normalized autocorrelation ``R(lag)``, lag = 0..window-1, of Savitzky-Golay derivative
    noise: two derivatives from overlapping windows share marker noise."""
    g = savgol_coeffs(window, order, deriv=1, use='dot')
    full = np.correlate(g, g, mode='full')[len(g) - 1:]
    return full / full[0]


@dataclass
class BandedCovariance:
    """A symmetric positive-definite banded matrix kept as its lower Cholesky factor (LAPACK band
    storage ``factor[i - j, j] = L[i, j]``). Banded on purpose: small dense BLAS calls spin
    threads and run 20x slower on a loaded machine."""

    factor: np.ndarray

    def whiten(self, r: np.ndarray) -> np.ndarray:
        """``L^-1 r``: unit variance and uncorrelated if ``r`` has this covariance."""
        return solve_banded((self.factor.shape[0] - 1, 0), self.factor, r, check_finite=False)

    def dense(self) -> np.ndarray:
        k = self.factor.shape[1]
        lower = np.zeros((k, k))
        for m in range(self.factor.shape[0]):
            lower += np.diag(self.factor[m, :k - m], -m)
        return lower @ lower.T


def work_covariance(windows: WorkWindows, sources, autocorrelation: np.ndarray,
                    force_weight: np.ndarray, force_sigma: float,
                    model_error: np.ndarray | None = None) -> BandedCovariance:
    """Covariance of the work residual under the (linearized) noise model.

    Each noise source is a derivative-filtered marker noise ``sigma_k n_k`` at every frame,
    where ``n`` has unit variance and autocorrelation ``R(lag)``; it enters the residual through
    the energy at the window ends and through the power inside each window:
    ``delta w_k = delta E(stop_k) - delta E(start_k) - integral dP/dx delta x dt``.

    Args:
        sources: ``(dE/dx * sigma, dP/dx * sigma)`` pairs of (N,) arrays, one per independent
            source (the speed u, each wheel angle).
        autocorrelation: ``R(lag)`` of the derivative noise, lag = 0..len-1 (zero beyond).
        force_weight: (N,) factor multiplying the white force noise in the power, ``a u`` (m/s).
        force_sigma: white force-channel noise, N.
        model_error: (K,) optional independent 1-sigma per window, J: the model's own error
            (derivative truncation, quadrature), which noise-free data would otherwise expose.

    Returns:
        The (K, K) covariance, banded (windows further apart than the filter share no noise).
    """
    k, span, h = len(windows.start), windows.span, len(autocorrelation) - 1
    band = min(k - 1, 1 + int(np.ceil(h / span)))
    kernel = np.concatenate([autocorrelation[:0:-1], autocorrelation])
    width = span + 1 + 2 * h
    diag = np.zeros((band + 1, k))  # diag[m, i] = cov[i + m, i]
    for e_coef, p_coef in sources:
        op = -windows.gather(p_coef) * windows.weights[None, :]
        op[:, 0] -= e_coef[windows.start]
        op[:, -1] += e_coef[windows.stop]
        # R op at frames start_i - h .. stop_i + h, zero-padded for the offsets below
        conv = np.zeros((k, width + span + 1))
        for j in range(span + 1):
            conv[:, j:j + 2 * h + 1] += op[:, j:j + 1] * kernel[None, :]
        for m in range(band + 1):
            offset = windows.start[m:] - windows.start[:k - m] + h
            idx = np.minimum(offset[:, None] + np.arange(span + 1)[None, :], conv.shape[1] - 1)
            vals = np.sum(np.take_along_axis(conv[:k - m], idx, axis=1) * op[m:], axis=1)
            diag[m, :k - m] += np.where(offset <= width, vals, 0.0)
    white = force_sigma ** 2 * np.sum((windows.gather(force_weight) * windows.weights) ** 2, 1)
    if model_error is not None:
        white = white + np.asarray(model_error) ** 2
    diag[0] += white
    return BandedCovariance(cholesky_banded(diag, lower=True, check_finite=False))


def kinematic_residual(v, omega, u, a, b, d: float):
    """No-slip consistency at each frame: ``(v - a u, d (omega - b u))``, m/s."""
    return v - a * u, d * (omega - b * u)


def kinematic_sigma(u, a, alpha1, alpha2, b, d: float, sigma_u: float, sigma_alpha1,
                    sigma_alpha2, sigma_omega: float, relative_error: float = 0.0):
    """Predicted 1-sigma of the two kinematic residuals from the marker noise (linearized),
    plus ``relative_error`` times the size of each term (the derivative filter's own error)."""
    s1, s2 = 1.0 / np.cos(alpha1) ** 2, 1.0 / np.cos(alpha2) ** 2
    da = np.hypot(0.5 * s1 * sigma_alpha1, 0.5 * s2 * sigma_alpha2)
    db = np.hypot(0.5 * s1 * sigma_alpha1, 0.5 * s2 * sigma_alpha2) / d
    sig_v = np.sqrt(sigma_u ** 2 * (1.0 + a ** 2) + (u * da) ** 2
                    + (relative_error * a * u) ** 2)
    sig_w = d * np.sqrt(sigma_omega ** 2 + (b * sigma_u) ** 2 + (u * db) ** 2
                        + (relative_error * b * u) ** 2)
    return sig_v, sig_w


def generalized_force_residual(u, du, a, b, da, db, force, torque, q_model, board):
    """MODEL.md's equation solved for the missing generalized force, N (per frame).

    ``Q_missing = m_eff du/dt + (M a da/dt + I b db/dt) u - a F_N - b T - Q_model``.
    """
    m, inertia = board.mass_kg, board.inertia_kgm2
    m_eff = m * (1.0 + a * a) + inertia * b * b
    return m_eff * du + (m * a * da + inertia * b * db) * u - a * force - b * torque - q_model


def trajectory_errors(sim_x, sim_y, sim_theta, x, y, theta) -> dict[str, float]:
    """RMS errors of a forward simulation against the measured pose (finite frames only).

    ``travel_rms_m`` is Ito's metric: the error of the travelled distance along world x.
    """
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(theta) & np.isfinite(sim_x)
    if ok.sum() < 2:
        raise DataError('fewer than two frames to compare the simulation with')
    ex, ey, et = sim_x[ok] - x[ok], sim_y[ok] - y[ok], sim_theta[ok] - theta[ok]
    return {'travel_rms_m': float(np.sqrt(np.mean(ex ** 2))),
            'lateral_rms_m': float(np.sqrt(np.mean(ey ** 2))),
            'position_rms_m': float(np.sqrt(np.mean(ex ** 2 + ey ** 2))),
            'yaw_rms_rad': float(np.sqrt(np.mean(et ** 2)))}

