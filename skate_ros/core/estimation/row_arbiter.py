"""Which source supplies the reported Table 1 row: the marker fit, the window fit or the EKF.

Three estimates of the row exist at every frame:

- ``markers``: the output-error fit to the raw markers and F_N (:mod:`.marker_fit`), the
  maximum-likelihood row of its window, T_A included;
- ``window``: the shared-frequency fit of the EKF's wheel angles and F_N (:mod:`.window_fit`),
  T_A from the EKF;
- ``ekf``: the EKF's oscillators read as sinusoids (:func:`.sinefit.row_from_oscillators`).

Both fits describe windows that ended up to ~0.3 s ago, as an average over them, while the
EKF follows the newest frame. The arbiter takes the most accurate source that is valid and
still describes the present: the marker fit, then the window fit, then the EKF. A fit is
not used while the EKF's frequency is more than ``max_ekf_disagreement`` of its sigmas away
(a step since the window: it shows in the EKF first), and the marker fit not while the EKF
shows a drift the fit's average lags behind (see :func:`fit_lags_a_drift`).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from skate_ros.core.estimation.ekf import IW, IWD
from skate_ros.core.estimation.sinefit import canonical_row

TWO_PI = 2.0 * math.pi


class RowChoice(NamedTuple):
    """The reported row (8,), its 1-sigma (8,) and its source (``markers|window|ekf``)."""

    row: np.ndarray
    sigma: np.ndarray
    source: str


def fit_lags_a_drift(f_ekf: float, f_fit: float, rate_hz: float, rate_sigma_hz: float,
                     lag_s: float, params) -> bool:
    """The cadence drifts and the fit, an average over a window centred ``lag_s`` ago, lags.

    Under a drift the fit lags by ``rate x lag``, and the EKF leads it in the rate's
    direction by about that much. All three must hold: the lag exceeds
    ``max_drift_lag_hz``; the EKF leads by at least half of it and by
    ``drift_lead_share`` of ``rate x lag`` (an EKF settling after a start moves *towards*
    the fit, not away); the rate is ``drift_rate_sigmas`` of its sigma.

    Args:
        params: a :class:`.marker_fit.MarkerFitParams` (the thresholds).
    """
    lead = (f_ekf - f_fit) * math.copysign(1.0, rate_hz)
    lag = abs(rate_hz) * lag_s
    return (lag > params.max_drift_lag_hz
            and lead > max(0.5 * params.max_drift_lag_hz, params.drift_lead_share * lag)
            and abs(rate_hz) > params.drift_rate_sigmas * rate_sigma_hz)


def window_row(win, ekf_row: np.ndarray, ekf_sigma: np.ndarray):
    """The window fit's row with T_A from the EKF (and phi_F, F_A too when the window held no
    F_N), canonical; and its sigma."""
    # the EKF's row is canonical: undo its sign flip of F_A so that T_A refers to F_N's phase
    flip = ekf_row[6] < 0
    ta = -ekf_row[7] if flip else ekf_row[7]
    row = win.row.tolist() + [float(ta)]
    sigma = np.array(win.sigma.tolist() + [float(ekf_sigma[7])])
    if not win.channels[2]:
        row[3] = ekf_row[3] + (math.pi if flip else 0.0)
        row[6] = abs(ekf_row[6])
        sigma[3], sigma[6] = ekf_sigma[3], ekf_sigma[6]
    return canonical_row(row), sigma


def choose_row(ekf_row: np.ndarray, ekf_sigma: np.ndarray, window, marker, x: np.ndarray,
               P: np.ndarray, t: float, params) -> RowChoice:
    """The row to report at session time ``t``.

    Args:
        ekf_row, ekf_sigma: the EKF oscillators' row (canonical) and sigma.
        window: the window fit's latest solution, or None.
        marker: the marker fit's latest solution, or None.
        x, P: the EKF's posterior (its frequency, frequency rate and their variances).
        params: a :class:`.marker_fit.MarkerFitParams` (the thresholds).
    """
    f_ekf = x[IW] / TWO_PI
    f_tol = params.max_ekf_disagreement * math.sqrt(P[IW, IW]) / TWO_PI
    if marker is not None and marker.valid and abs(marker.row[0] - f_ekf) <= f_tol \
            and not fit_lags_a_drift(f_ekf, marker.row[0], x[IWD] / TWO_PI,
                                     math.sqrt(P[IWD, IWD]) / TWO_PI, t - marker.centre_s,
                                     params):
        return RowChoice(canonical_row(marker.row), marker.sigma.copy(), 'markers')
    if window is not None and window.valid and abs(window.row[0] - f_ekf) <= f_tol:
        return RowChoice(*window_row(window, ekf_row, ekf_sigma), 'window')
    return RowChoice(ekf_row, ekf_sigma, 'ekf')
