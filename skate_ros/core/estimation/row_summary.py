"""The Table 1 row a lab reports, with a sigma that holds for a rider who is not a metronome.

The estimator's row (:mod:`.row_arbiter`) is the marker or window fit's when one is valid, and
the EKF's oscillators otherwise. A fit is valid only when one sinusoid explains its window; for
a rider whose stride phase wanders, whose amplitudes breathe or whose cadence moves, none is,
and the EKF's row follows the present stride with a sigma that covers only the noise (measured
on the ``strong`` rider of ``config/rider_realism.yaml``: its amplitude off the window's truth
by 3-4 of its sigmas, its frequency by 5). :class:`RowTracker` keeps the row every
``sample_period_s`` over the last ``fit_window_s`` and reports:

- ``status``: ``ok`` when the row is a valid fit's; ``nonstationary`` when no fit is valid
  (the row is then the online estimate of a rider the model does not describe); otherwise the
  estimator's own state (``converging``, ``coasting``, ``restarted``);
- the row: a valid fit's as it is; when ``nonstationary``, the mean of the rows over the window
  (an estimate of the rider's row averaged over it), with the Newey-West (Bartlett kernel,
  ``newey_west_lag_s``) variance of that mean: autocorrelated rows of a moving rider, not
  independent draws, so the variance of their mean is their long-run variance over n, plus the
  rows' own mean sigma^2 over the same effective number of samples;
- the relative phases ``phi_2 - phi_1``, ``phi_F - phi_1``, which a common phase wander leaves
  alone, with their sigmas (a fit's: from the phases' sigmas at the fit's reference time, the
  frequency's share carried to t = 0 taken out, the phases' positive correlation neglected);
- the variability: the spread of the row between successive, non-overlapping windows of the
  session beyond what the rows' own sigmas explain (sd^2 of the window means minus the mean
  of the rows' sigma^2 over each window's effective number of samples, floored at 0): the
  rider's own swings, separate from the estimation sigma.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from skate_ros.core.params import section_from_config, spec

TWO_PI = 2.0 * math.pi
# The tracked entries, in this order: f, A1, A2, F_A, T_A (values), phi_1, phi_2 - phi_1,
# phi_F - phi_1 (angles, averaged on the circle).
ENTRY_ROW = (0, 4, 5, 6, 7)
N_ENTRIES = 8
ANGLES = slice(5, 8)
VARIABILITY_KEYS = ('f_hz', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm', 'phi2_minus_phi1_deg',
                    'phiF_minus_phi1_deg')
SUMMARY_KEYS = ('phi2_minus_phi1_rad', 'phiF_minus_phi1_rad', 'f_hz', 'A1_rad', 'A2_rad',
                'FA_N', 'TA_Nm')
FIT_SOURCES = ('markers', 'window')


def wrap(a):
    """Angle(s) into (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), TWO_PI)


@dataclass(frozen=True)
class RowSummaryParams:
    """``config/estimator.yaml`` section ``row_summary`` (see the comments there)."""

    sample_period_s: float = field(metadata=spec('s', 'positive'))
    newey_west_lag_s: float = field(metadata=spec('s', 'positive'))

    @classmethod
    def from_config(cls, path: str = 'estimator.yaml', **overrides) -> 'RowSummaryParams':
        return section_from_config(cls, path, 'row_summary', overrides)


@dataclass
class RowSummary:
    """What :meth:`RowTracker.summary` reports (SI, radians).

    Attributes:
        status: ``ok`` | ``nonstationary`` | the estimator's (``converging``, ...).
        row, sigma: (8,) SINE_FIT_KEYS order and 1-sigma.
        relative, relative_sigma: (2,) ``phi_2 - phi_1``, ``phi_F - phi_1`` and 1-sigma.
        variability: (7,) spreads in VARIABILITY_KEYS order (SI: Hz, rad, N, N m), NaN
            before two whole windows.
        samples: the rows in the last window.
    """

    status: str
    row: np.ndarray
    sigma: np.ndarray
    relative: np.ndarray
    relative_sigma: np.ndarray
    variability: np.ndarray
    samples: int


def relative_phases(row: np.ndarray, sigma: np.ndarray, t_ref: float):
    """``(phi_2 - phi_1, phi_F - phi_1)`` and their sigmas from one row.

    The phases at t = 0 carry the frequency's share ``(2 pi t_ref sigma_f)^2`` (the same for
    all three, so it cancels in a difference): it is taken out of each variance first.
    """
    share = (TWO_PI * t_ref * sigma[0]) ** 2
    # (a linearised share can exceed what it is taken from: a tenth of the sigma is kept)
    var = np.maximum(sigma[1:4] ** 2 - share, 0.01 * sigma[1:4] ** 2)
    rel = wrap(np.array([row[2] - row[1], row[3] - row[1]]))
    return rel, np.sqrt(var[0] + var[1:])


def _entries(row: np.ndarray, sigma: np.ndarray, t_ref: float) -> tuple[np.ndarray, np.ndarray]:
    rel, rel_sigma = relative_phases(row, sigma, t_ref)
    values = np.concatenate([row[list(ENTRY_ROW)], [row[1]], rel])
    sig = np.concatenate([sigma[list(ENTRY_ROW)], [sigma[1]], rel_sigma])
    return values, sig


def _mean(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column means (angles on the circle) and the deviations from them."""
    mean = values.mean(axis=0)
    mean[ANGLES] = np.angle(np.exp(1j * values[:, ANGLES]).mean(axis=0))
    dev = values - mean
    dev[:, ANGLES] = wrap(dev[:, ANGLES])
    return mean, dev


def newey_west(dev: np.ndarray, lags: int) -> tuple[np.ndarray, np.ndarray]:
    """Per column: (long-run variance, variance) of the series ``dev`` (deviations from the
    mean), Bartlett weights ``1 - k/(lags+1)`` (Newey & West 1987)."""
    n = len(dev)
    gamma0 = (dev * dev).sum(axis=0) / n
    lrv = gamma0.copy()
    for k in range(1, min(lags, n - 1) + 1):
        lrv += 2.0 * (1.0 - k / (lags + 1.0)) * (dev[k:] * dev[:-k]).sum(axis=0) / n
    return np.maximum(lrv, gamma0 / n), gamma0


class RowTracker:
    """Rows over the last window and over the session (module docstring).

    Args:
        params: the ``row_summary`` section.
        window_s: the fit window (``online.fit_window_s``).
    """

    def __init__(self, params: RowSummaryParams, window_s: float):
        self.p, self.window_s = params, window_s
        self.lags = max(1, int(round(params.newey_west_lag_s / params.sample_period_s)))
        self.reset()

    @classmethod
    def from_config(cls, path: str = 'estimator.yaml') -> 'RowTracker':
        from skate_ros.core.params import load_ros_parameters
        window = float(load_ros_parameters(path)['online']['fit_window_s'])
        return cls(RowSummaryParams.from_config(path), window)

    def reset(self) -> None:
        self._rows: deque = deque()       # (t, values (8,), sigmas (8,))
        self._next_t = -math.inf
        self._block: list = []            # this session window's samples
        self._block_end = math.nan
        self._blocks: list = []           # (mean (8,), the rows' own share of its variance)
        self._last = None

    def push(self, est, t: float) -> bool:
        """Take the estimate ``est`` (a BoardEstimate) at session time ``t``; True when it was
        sampled (every ``sample_period_s``)."""
        source = est.diagnostics.get('row_source', 'ekf')
        t_ref = t
        if source == 'markers':
            t_ref = float(est.diagnostics.get('marker_fit_centre_s', t))
        elif source == 'window':
            t_ref = float(est.diagnostics.get('window_centre_s', t))
        self._last = (est, t, source, t_ref)
        if self._rows and t < self._rows[-1][0]:   # a new session: its clock starts again
            self.reset()
            self._last = (est, t, source, t_ref)
        if t < self._next_t:
            return False
        self._next_t = t + self.p.sample_period_s
        if not est.fit_valid or est.status != 'ok':
            return True   # not yet a row of a whole window: not averaged
        values, sig = _entries(np.asarray(est.fit), np.asarray(est.fit_sigma), t_ref)
        self._rows.append((t, values, sig))
        while self._rows and self._rows[0][0] <= t - 2.0 * self.window_s:
            self._rows.popleft()
        self._add_to_block(t, values, sig)
        return True

    def _add_to_block(self, t: float, values: np.ndarray, sig: np.ndarray) -> None:
        if not math.isfinite(self._block_end):
            self._block_end = t + self.window_s
        if t >= self._block_end:
            if len(self._block) > 2 * self.lags:
                mean, _, est_var = self._window_mean(self._block)
                self._blocks.append((mean, est_var))
            self._block, self._block_end = [], t + self.window_s
        self._block.append((t, values, sig))

    def _recent(self, t: float) -> list:
        return [r for r in self._rows if r[0] > t - self.window_s]

    def _window_mean(self, rows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(mean, variance of the mean, the rows' own sigmas' share of it) of the entries of
        ``rows``."""
        values = np.array([r[1] for r in rows])
        sig2 = np.mean(np.array([r[2] for r in rows]) ** 2, axis=0)
        mean, dev = _mean(values)
        # (the rider's own swings inside the window stay in the series: taking them out by a
        # quadratic in time left T_A's slow errors, which look the same, uncovered: 55 % within
        # 2 sigma on the strong rider against 90 % with them in, 40 sessions, docs/ESTIMATION.md)
        lrv, gamma0 = newey_west(dev, self.lags)
        n = len(values)
        # the rows' own sigma over the effective number of samples, n gamma0 / lrv
        own = sig2 * np.minimum(lrv / np.maximum(gamma0 * n, 1e-300), 1.0)
        return mean, lrv / n + own, own

    def variability(self) -> np.ndarray:
        """(7,) the rider's spread between successive windows (VARIABILITY_KEYS order)."""
        out = np.full(7, np.nan)
        if len(self._blocks) < 2:
            return out
        means = np.array([b[0] for b in self._blocks])
        var = np.mean(np.array([b[1] for b in self._blocks]), axis=0)
        _, dev = _mean(means)
        spread2 = np.maximum((dev * dev).sum(axis=0) / (len(means) - 1) - var, 0.0)
        keep = [0, 1, 2, 3, 4, 6, 7]      # phi_1 itself has no meaning as a spread
        return np.sqrt(spread2[keep])

    def summary(self) -> RowSummary | None:
        """The row to report now (None before any estimate)."""
        if self._last is None:
            return None
        est, t, source, t_ref = self._last
        row, sigma = np.asarray(est.fit, dtype=float), np.asarray(est.fit_sigma, dtype=float)
        rel, rel_sigma = relative_phases(row, sigma, t_ref)
        status = est.status
        if status == 'ok' and source not in FIT_SOURCES:
            status = 'nonstationary'
        if status != 'ok':   # no valid fit now: the window's rows, when it has them
            recent = self._recent(t)
            if len(recent) > 2 * self.lags:   # the rows of the window (the fit's own as well)
                row, sigma, rel, rel_sigma = self._nonstationary_row(recent)
        return RowSummary(status, row, sigma, rel, rel_sigma, self.variability(),
                          len(self._rows))

    def _nonstationary_row(self, rows):
        # phi_1 averaged where the window knows it, at its centre t_c (each row's phase at t = 0
        # carried there by its own f), then referred to t = 0 with the mean f: its sigma then
        # carries (2 pi t_c sigma_f)^2, which is most of it ten seconds in
        t_c = float(np.mean([r[0] for r in rows]))
        centred = []
        for t, values, sig in rows:
            v = values.copy()
            v[5] = wrap(v[5] + TWO_PI * v[0] * t_c)
            centred.append((t, v, sig))
        mean, var, _ = self._window_mean(centred)
        sd = np.sqrt(var)
        f, a1, a2, fa, ta, phi_c, d21, df1 = mean
        phi1 = wrap(phi_c - TWO_PI * f * t_c)
        sd_phi1 = math.hypot(sd[5], TWO_PI * t_c * sd[0])
        row = np.array([f, phi1, wrap(phi1 + d21), wrap(phi1 + df1), a1, a2, fa, ta])
        sigma = np.array([sd[0], sd_phi1, math.hypot(sd_phi1, sd[6]), math.hypot(sd_phi1, sd[7]),
                          sd[1], sd[2], sd[3], sd[4]])
        return row, sigma, mean[6:8].copy(), sd[6:8].copy()


__all__ = ['RowTracker', 'RowSummary', 'RowSummaryParams', 'relative_phases', 'newey_west',
           'VARIABILITY_KEYS', 'SUMMARY_KEYS']
