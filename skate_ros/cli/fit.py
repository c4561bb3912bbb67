"""``skate-ros fit``: Ito's Table 1 row from a session (C3D, CSV, MCAP) or a simulated trial."""
from __future__ import annotations

import argparse
import math

import numpy as np

from skate_ros.core.errors import DataError
from skate_ros.core.interfaces import SINE_FIT_KEYS
from .jsonout import print_json

HELP = 'fit the Table 1 row (online estimator or the paper\'s method) to a session'
TABLE_KEYS = ('f_hz', 'phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm')
HISTORY_PERIOD_S = 0.1   # decimation of the printed history (10 rows per second)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('input', nargs='?', help='session file (.c3d, .csv, .mcap or bag dir)')
    parser.add_argument('--method', choices=('online', 'paper'), default='online')
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')
    parser.add_argument('--trial', type=int, help='fit a freshly simulated Table 1 trial')
    parser.add_argument('--duration', type=float, help='simulated duration, s (with --trial)')
    parser.add_argument('--config', default='estimator.yaml', help='estimator parameters')


def to_table(row: np.ndarray) -> dict[str, float]:
    """SI row (SINE_FIT_KEYS order) -> the paper's units (degrees)."""
    return {key: float(math.degrees(v) if key.endswith('_deg') else v)
            for key, v in zip(TABLE_KEYS, row)}


def _session(args):
    if args.trial is not None:
        from skate_ros.core.board.rider import RiderParams, simulate_session
        over = {'trial': args.trial}
        if args.duration is not None:
            over['duration_s'] = args.duration
        return simulate_session(RiderParams.from_config(**over)).session
    if not args.input:
        raise DataError('fit: give an INPUT file or --trial N')
    from ..formats import read_session   # lazily: the readers live in the formats layer
    return read_session(args.input)


def fit_online(session, config: str) -> dict:
    from skate_ros.core.estimation.estimator import OnlineEstimator
    est = OnlineEstimator.from_config(config)
    last, history, next_t = None, [], -math.inf
    for frame in session.frames():
        out = est.update(frame)
        if out is None:
            continue
        last = out
        if out.stamp_s >= next_t:
            next_t = out.stamp_s + HISTORY_PERIOD_S
            history.append({'t_s': out.stamp_s - float(session.t[0]), 'status': out.status,
                            **to_table(out.fit)})
    if last is None:
        raise DataError('fit: no frame with the board, front and rear markers all visible')
    row = to_table(last.fit)
    return {'method': 'online', **row, 'row': row, 'sigma': to_table(last.fit_sigma),
            'fit_valid': last.fit_valid, 'status': last.status,
            'diagnostics': {k: v for k, v in last.diagnostics.items()
                            if isinstance(v, (int, float))}, 'history': history}


def fit_paper(session) -> dict:
    from skate_ros.core.identification.paper_fit import paper_fit
    res = paper_fit(session)
    row = to_table(res.row)
    return {'method': 'paper', **row, 'row': row,
            'sigma': {k: None for k in TABLE_KEYS},   # the paper's method gives none
            'peaks_hz': list(res.peaks_hz), 'history': []}


def run(args) -> int:
    session = _session(args)
    result = fit_online(session, args.config) if args.method == 'online' \
        else fit_paper(session)
    if args.json:
        print_json(result)
        return 0
    print(f"method: {result['method']}   frames: {len(session)}")
    for key in TABLE_KEYS:
        sig = result['sigma'][key]
        sig_text = f' +- {sig:.3g}' if sig is not None else ''
        print(f"  {key:9s} {result['row'][key]:10.3f}{sig_text}")
    return 0


__all__ = ['HELP', 'add_arguments', 'run', 'to_table', 'SINE_FIT_KEYS']
