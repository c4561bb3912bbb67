"""Sinusoid fits with one frequency shared by every channel, and their Cramer-Rao bounds.

Ito's eqs. (1)-(4) (Table 1 row, SI, in the order of ``SINE_FIT_KEYS``)::

    alpha_1 = A1 sin(w t + phi_1),  alpha_2 = -A2 sin(w t + phi_2),
    F_N = F_A sin(w t + phi_F),     T = T_A sin(w t + phi_F),   w = 2 pi f, t = 0 at frame 1.

Three ways in: :func:`row_from_oscillators` reads the row off the EKF's oscillator states (the
online estimator), :func:`fit_shared_sines` is a Gauss-Newton least-squares fit of a window (the
reference fit), and :func:`canonical_row` fixes the sign ambiguity ``(A, phi) ~ (-A, phi + pi)``
the way Table 1 does: A1, A2 >= 0, phi_1 and phi_2 in (-pi, pi], phi_F within pi/2 of phi_1
(every row of Table 1 satisfies this), F_A and T_A signed.
"""
from __future__ import annotations

import math

import numpy as np

from skate_ros.core.errors import DataError
from skate_ros.core.interfaces import SINE_FIT_KEYS

TWO_PI = 2.0 * math.pi


def wrap(angle):
    """Angle(s) wrapped to (-pi, pi]."""
    return -((-np.asarray(angle) + math.pi) % TWO_PI - math.pi)


def _wrap1(angle: float) -> float:
    """One angle wrapped to (-pi, pi] (scalar :func:`wrap`, without numpy's overhead)."""
    return -((-angle + math.pi) % TWO_PI - math.pi)


def explained_power(freqs, t, y) -> np.ndarray:
    """Periodogram of unevenly sampled ``y(t)``: at each frequency in ``freqs`` (Hz), the sum of
    squares explained by the least-squares fit of ``p sin(2 pi f t) + q cos(2 pi f t)``."""
    arg = TWO_PI * np.asarray(freqs, dtype=float)[:, None] * np.asarray(t, dtype=float)[None, :]
    s, c = np.sin(arg), np.cos(arg)
    ss, cc, sc = (s * s).sum(1), (c * c).sum(1), (s * c).sum(1)
    sy, cy = s @ y, c @ y
    det = ss * cc - sc * sc
    return (cc * sy * sy - 2.0 * sc * sy * cy + ss * cy * cy) / np.maximum(det, 1e-300)


def canonical_row(row: np.ndarray) -> np.ndarray:
    """The Table 1 form of a row (see module docstring); ``row`` in SINE_FIT_KEYS order, SI."""
    f, p1, p2, pf, a1, a2, fa, ta = (float(v) for v in row)
    if a1 < 0:
        a1, p1 = -a1, p1 + math.pi
    if a2 < 0:
        a2, p2 = -a2, p2 + math.pi
    p1, p2 = _wrap1(p1), _wrap1(p2)
    rel = _wrap1(pf - p1)
    if abs(rel) > 0.5 * math.pi:
        rel, fa, ta = _wrap1(rel + math.pi), -fa, -ta
    return np.array([f, p1, p2, p1 + rel, a1, a2, fa, ta])


def row_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """estimate - truth per parameter, phases wrapped; both canonicalised first."""
    e, t = canonical_row(estimate), canonical_row(truth)
    err = e - t
    err[1:4] = wrap(err[1:4])
    return err


def _raw_row(z: np.ndarray, t: float) -> np.ndarray:
    """Row from ``z = [a1, r1, a2, r2, F, dF, T, dT, w]`` without canonicalisation."""
    a1, r1, a2, r2, F, dF, T, dT, w = z
    th1 = math.atan2(a1, r1 / w)        # a1 = A1 sin th1, r1 = A1 w cos th1
    th2 = math.atan2(-a2, -r2 / w)      # a2 = -A2 sin th2
    thf = math.atan2(F, dF / w)         # F = F_A sin thf
    ta = T * math.sin(thf) + (dT / w) * math.cos(thf)  # T's component in phase with F_N
    wt = w * t
    return np.array([w / TWO_PI, th1 - wt, th2 - wt, thf - wt, math.hypot(a1, r1 / w),
                     math.hypot(a2, r2 / w), math.hypot(F, dF / w), ta])


def _channel(q: float, c: float):
    """theta = atan2(q, c), A = hypot(q, c) and their derivatives wrt (q, c)."""
    a2 = max(q * q + c * c, 1e-300)
    amp = math.sqrt(a2)
    return math.atan2(q, c), amp, (c / a2, -q / a2), (q / amp, c / amp)


def row_from_oscillators(z: np.ndarray, cov: np.ndarray, t: float):
    """Table 1 row and its 1-sigma from oscillator states at time ``t`` since frame 1.

    Args:
        z: (9,) ``[a1, r1, a2, r2, F, dF, T, dT, omega]`` (each pair: value and rate).
        cov: (9, 9) covariance of ``z``.
        t: time of the states since the session's first frame, s.

    Returns:
        (row, sigma): canonical row (8,) and 1-sigma (8,), first-order (analytic Jacobian)
        propagation. A phase referred to t = 0 carries ``t`` times the frequency uncertainty.
    """
    z = z.tolist() if isinstance(z, np.ndarray) else [float(v) for v in z]
    a1, r1, a2, r2, F, dF, T, dT, w = z
    J = [[0.0] * 9 for _ in range(8)]           # built as lists: one flat array at the end
    row = [0.0] * 8
    row[0], J[0][8] = w / TWO_PI, 1.0 / TWO_PI
    # (value col, rate col, sign, phase row, amplitude row): alpha_2 enters with a minus sign
    for qc, rc, sign, pr, ar in ((0, 1, 1.0, 1, 4), (2, 3, -1.0, 2, 5), (4, 5, 1.0, 3, 6)):
        q, c = sign * z[qc], sign * z[rc] / w   # q = A sin th, c = A cos th
        th, amp, dth, damp = _channel(q, c)
        row[pr], row[ar] = th - w * t, amp       # phi = th - w t
        for r_, d in ((pr, dth), (ar, damp)):
            Jr = J[r_]
            Jr[qc] = sign * d[0]
            Jr[rc] = sign * d[1] / w
            Jr[8] = -d[1] * c / w
        J[pr][8] -= t
    thf = row[3] + w * t
    sf, cf = math.sin(thf), math.cos(thf)
    row[7] = T * sf + (dT / w) * cf              # T's component in phase with F_N
    dta_dth = T * cf - (dT / w) * sf
    J[7][6], J[7][7] = sf, cf / w
    J[7][8] = -(dT / (w * w)) * cf + dta_dth * (J[3][8] + t)
    J[7][4], J[7][5] = dta_dth * J[3][4], dta_dth * J[3][5]
    Ja = np.array(J[0] + J[1] + J[2] + J[3] + J[4] + J[5] + J[6] + J[7]).reshape(8, 9)
    var = ((Ja @ cov) * Ja).sum(axis=1)         # diag(J C J')
    return canonical_row(row), np.sqrt(np.maximum(var, 0.0))


def shared_sine_model(params: np.ndarray, t: np.ndarray, signs) -> np.ndarray:
    """Channels (K, N) of ``sign_k A_k sin(2 pi f t + phi_k)``; params = [f, phi..., A...]."""
    k = len(signs)
    f, phis, amps = params[0], params[1:1 + k], params[1 + k:1 + 2 * k]
    arg = TWO_PI * f * t[None, :] + phis[:, None]
    return np.asarray(signs, float)[:, None] * amps[:, None] * np.sin(arg)


def _jacobian(params, t, signs):
    k = len(signs)
    f, phis, amps = params[0], params[1:1 + k], params[1 + k:1 + 2 * k]
    arg = TWO_PI * f * t[None, :] + phis[:, None]
    sg = np.asarray(signs, float)[:, None]
    c, s = np.cos(arg), np.sin(arg)
    n = t.size
    J = np.zeros((k, n, 1 + 2 * k))
    J[:, :, 0] = sg * amps[:, None] * c * TWO_PI * t[None, :]
    for i in range(k):
        J[i, :, 1 + i] = sg[i] * amps[i] * c[i]
        J[i, :, 1 + k + i] = sg[i] * s[i]
    return J


def fit_shared_sines(t: np.ndarray, channels: np.ndarray, sigmas, signs, f0: float,
                     iterations: int = 30):
    """Weighted Gauss-Newton fit of ``sign_k A_k sin(2 pi f t + phi_k)`` with one f.

    Args:
        t: (N,) times, s (phases are referred to t = 0).
        channels: (K, N) samples; NaN samples are ignored.
        sigmas: (K,) white-noise 1-sigma per channel (weights and covariance scale).
        signs: (K,) +1 or -1 per channel (Ito's alpha_2 carries -1).
        f0: starting frequency, Hz (the fit is local: start within ~1/(2 T) of the truth).

    Returns:
        (params, cov): ``[f, phi_1..phi_K, A_1..A_K]`` and their covariance (J'WJ)^-1.

    Raises:
        DataError: too few samples, or the normal equations are singular.
    """
    t = np.asarray(t, float)
    y = np.asarray(channels, float)
    w = 1.0 / np.asarray(sigmas, float) ** 2
    ok = np.isfinite(y)
    k = y.shape[0]
    if ok.sum() < 2 * k + 2:
        raise DataError(f'sine fit: {int(ok.sum())} valid samples for {2 * k + 1} parameters')
    # linear start: amplitudes and phases by least squares at f0
    params = np.zeros(1 + 2 * k)
    params[0] = f0
    for i in range(k):
        m = ok[i]
        basis = np.stack([np.sin(TWO_PI * f0 * t[m]), np.cos(TWO_PI * f0 * t[m])], axis=1)
        (cs, cc), *_ = np.linalg.lstsq(basis, signs[i] * y[i, m], rcond=None)
        params[1 + i], params[1 + k + i] = math.atan2(cc, cs), math.hypot(cs, cc)
    yz = np.where(ok, y, 0.0)
    weight = ok * w[:, None]
    for _ in range(iterations):
        r = (yz - shared_sine_model(params, t, signs)) * ok
        J = _jacobian(params, t, signs).reshape(k * t.size, -1)
        W = weight.reshape(-1)
        JTW = J.T * W
        N = JTW @ J
        try:
            step = np.linalg.solve(N, JTW @ r.reshape(-1))   # (J'WJ) dp = J'W r
        except np.linalg.LinAlgError:
            raise DataError('sine fit: singular normal equations') from None
        params = params + step
        if abs(step[0]) < 1e-12:
            break
    J = _jacobian(params, t, signs).reshape(k * t.size, -1)
    cov = np.linalg.inv((J.T * weight.reshape(-1)) @ J)
    return params, cov


def sinusoid_crb(amplitude: float, noise_sigma: float, n: int, fs: float,
                 channels_eta: float | None = None) -> dict[str, float]:
    """Cramer-Rao 1-sigma bounds for one real sinusoid in white noise (REFERENCE.md).

    Args:
        amplitude, noise_sigma: A and the per-sample noise 1-sigma (same unit).
        n: samples in the window. fs: sample rate, Hz.
        channels_eta: total SNR of all channels sharing the frequency (default: this one).

    Returns:
        sigma of amplitude, of frequency (Hz) and of the newest-sample phase (rad).
    """
    eta = amplitude ** 2 / (2.0 * noise_sigma ** 2)
    eta_f = channels_eta if channels_eta is not None else eta
    var_f = 12.0 / (TWO_PI ** 2 * eta_f * n * (n * n - 1)) * fs ** 2
    var_phi = 2.0 * (2 * n - 1) / (eta * n * (n + 1))
    return {'amplitude': math.sqrt(2.0 * noise_sigma ** 2 / n), 'f_hz': math.sqrt(var_f),
            'phase_rad': math.sqrt(var_phi)}


def fisher_crb(jacobian: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """Cramer-Rao covariance (J' W J)^-1 of a Gaussian measurement model.

    Args:
        jacobian: (N_meas, N_params) d(measurement)/d(parameter) at the truth.
        sigmas: (N_meas,) measurement noise 1-sigma.
    """
    Jw = jacobian / np.asarray(sigmas, float)[:, None]
    # equilibrate the columns first: parameters span many decades of information (f through
    # integrated positions vs. an amplitude), and an unscaled inverse loses the weak ones
    scale = np.linalg.norm(Jw, axis=0)
    scale[scale == 0] = 1.0
    Js = Jw / scale
    return np.linalg.pinv(Js.T @ Js) / np.outer(scale, scale)


__all__ = ['SINE_FIT_KEYS', 'wrap', 'canonical_row', 'row_error', 'row_from_oscillators',
           'shared_sine_model', 'fit_shared_sines', 'explained_power', 'sinusoid_crb', 'fisher_crb']
