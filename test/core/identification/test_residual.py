"""Residual statistics: Ljung-Box, the banded work covariance, kinematic consistency, spectra."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_coeffs

from skate_ros.core.identification import residual as res
from skate_ros.core.errors import DataError


def test_ljung_box_accepts_white_noise_and_rejects_ar1():
    rng = np.random.default_rng(0)
    white = rng.normal(size=400)
    ar = np.zeros(400)
    for k in range(1, 400):
        ar[k] = 0.5 * ar[k - 1] + white[k]
    # Under H0 p is uniform: p < 1e-3 has chance 1e-3 for this fixed seed's white series.
    assert res.ljung_box(white, 10).p_value > 1e-3
    # AR(1) with rho = 0.5 over 400 samples: Q ~ 400 * 0.25 = 100 at lag 1 alone.
    assert res.ljung_box(ar, 10).p_value < 1e-10


def test_ljung_box_statistic_matches_its_formula():
    x = np.array([1.0, -2.0, 0.5, 3.0, -1.0, 0.0, 2.0, -0.5, 1.5, -2.5])
    y = x - x.mean()
    rho1 = np.dot(y[:-1], y[1:]) / np.dot(y, y)
    rho2 = np.dot(y[:-2], y[2:]) / np.dot(y, y)
    q = 10 * 12 * (rho1 ** 2 / 9 + rho2 ** 2 / 8)
    assert res.ljung_box(x, 2).q == pytest.approx(q, rel=1e-12)


def test_ljung_box_refuses_too_few_samples():
    with pytest.raises(DataError, match='at least 8 samples'):
        res.ljung_box([1.0, 2.0, np.nan], 5)


def test_newton_cotes_integrates_cubics_exactly():
    w = res.newton_cotes(3, 0.1)
    t = np.arange(4) * 0.1
    assert w @ (t ** 3) == pytest.approx(0.3 ** 4 / 4, rel=1e-12)


def test_banded_work_covariance_matches_monte_carlo():
    """Simulate the noise model literally (filtered noise through E and P) and compare."""
    rng = np.random.default_rng(1)
    n, span = 120, 3
    window, order = 9, 3
    windows = res.work_windows(np.ones(n, bool), span, 1 / 120)
    g = savgol_coeffs(window, order, deriv=1, use='dot')
    e_coef, p_coef = 1.0 + 0.5 * np.sin(np.arange(n) / 7), 3.0 * np.cos(np.arange(n) / 5)
    cov = res.work_covariance(windows, [(e_coef, p_coef)], res.derivative_autocorrelation(
        window, order), np.zeros(n), 0.0).dense()
    draws = []
    for _ in range(4000):
        noise = np.convolve(rng.normal(size=n + window - 1), g, mode='valid') / np.linalg.norm(g)
        draws.append(windows.difference(e_coef * noise) - windows.integrate(p_coef * noise))
    mc = np.cov(np.array(draws).T)
    # 4000 draws: sample covariances are within ~3/sqrt(4000) = 5 % of the diagonal scale.
    scale = np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
    assert np.max(np.abs(mc - cov) / scale) < 0.08


def test_kinematic_residual_vanishes_without_slip():
    u = np.array([1.0, 2.0])
    a, b = np.array([0.1, -0.2]), np.array([0.5, 1.0])
    ev, ew = res.kinematic_residual(a * u, b * u, u, a, b, 0.3)
    assert np.allclose(ev, 0) and np.allclose(ew, 0)


def test_spectrum_peaks_at_the_signal_frequency():
    t = np.arange(1200) / 120
    x = np.sin(2 * np.pi * 6.2 * t)
    x[:100] = np.nan  # the longest finite run is used
    f, p = res.spectrum(x, 120.0, 2.0)
    # Welch with 2 s segments: 0.5 Hz bins
    assert abs(f[np.argmax(p)] - 6.2) <= 0.5


def test_trajectory_errors_are_rms():
    z = np.zeros(4)
    err = res.trajectory_errors(z + 1.0, z, z, z, z, z + 0.5)
    assert err['travel_rms_m'] == 1.0 and err['yaw_rms_rad'] == 0.5
    with pytest.raises(DataError, match='fewer than two frames'):
        res.trajectory_errors(z * np.nan, z, z, z, z, z)
