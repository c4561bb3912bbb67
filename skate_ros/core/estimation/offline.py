"""The online estimator run over a whole recorded session: ``skate-ros fit --json``'s dict.

:func:`fit_online` feeds every frame to :class:`~skate_ros.core.estimation.estimator.
OnlineEstimator` and a :class:`~skate_ros.core.estimation.row_summary.RowTracker`, and returns
the last frame's row in the paper's units (degrees), its sigma and status, the relative phases,
the rider's variability, the estimator's numeric diagnostics and a history every
``HISTORY_PERIOD_S``. The ``fit`` command and the archive's ``fit`` job both call it.
"""
from __future__ import annotations

import math

import numpy as np

from skate_ros.core.errors import DataError
from skate_ros.core.estimation.row_summary import RowTracker, VARIABILITY_KEYS

TABLE_KEYS = ('f_hz', 'phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm')
RELATIVE_KEYS = ('phi2_minus_phi1_deg', 'phiF_minus_phi1_deg')
HISTORY_PERIOD_S = 0.1   # decimation of the history (10 rows per second)


def to_table(row: np.ndarray) -> dict[str, float]:
    """SI row (SINE_FIT_KEYS order) -> the paper's units (degrees)."""
    return {key: float(math.degrees(v) if key.endswith('_deg') else v)
            for key, v in zip(TABLE_KEYS, row)}


def _variability(spread: np.ndarray) -> dict[str, float | None]:
    """Spreads in VARIABILITY_KEYS order (SI) -> degrees where a person reads them; None
    where undefined (fewer than two whole windows)."""
    out = {}
    for key, v in zip(VARIABILITY_KEYS, spread):
        if not math.isfinite(v):
            out[key] = None
        else:
            out[key] = float(math.degrees(v) if key.endswith('_deg') else v)
    return out


def fit_online(session, config: str) -> dict:
    """The online estimator's Table 1 row of ``session`` (``fit --json``'s dict).

    Raises:
        DataError: no frame held the board, front and rear markers together.
    """
    from skate_ros.core.estimation.estimator import OnlineEstimator
    est = OnlineEstimator.from_config(config)
    tracker = RowTracker.from_config(config)
    t0 = float(session.t[0])
    last, history, next_t = None, [], -math.inf
    for frame in session.frames():
        out = est.update(frame)
        if out is None:
            continue
        last = out
        tracker.push(out, est.last_t)   # session time, as the fits' centres
        if out.stamp_s >= next_t:
            next_t = out.stamp_s + HISTORY_PERIOD_S
            now = tracker.summary()
            history.append({'t_s': out.stamp_s - t0, 'status': now.status,
                            **to_table(now.row)})
    if last is None:
        raise DataError('fit: no frame with the board, front and rear markers all visible')
    s = tracker.summary()
    row = to_table(s.row)
    return {'method': 'online', **row, 'row': row, 'sigma': to_table(s.sigma),
            'fit_valid': s.status == 'ok', 'status': s.status,
            'relative_phases': {key: [float(math.degrees(v)), float(math.degrees(sd))]
                                for key, v, sd in zip(RELATIVE_KEYS, s.relative,
                                                      s.relative_sigma)},
            'variability': _variability(s.variability),
            'diagnostics': {k: v for k, v in last.diagnostics.items()
                            if isinstance(v, (int, float))}, 'history': history}


__all__ = ['fit_online', 'to_table', 'TABLE_KEYS', 'RELATIVE_KEYS', 'HISTORY_PERIOD_S']
