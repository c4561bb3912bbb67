"""``skate-ros fit``: Ito's Table 1 row from a session (C3D, CSV, MCAP) or a simulated trial."""
from __future__ import annotations

import argparse

from skate_ros.core.errors import DataError
from skate_ros.core.estimation.offline import TABLE_KEYS, fit_online, to_table
from skate_ros.core.interfaces import SINE_FIT_KEYS
from .jsonout import print_json

HELP = 'fit the Table 1 row (online estimator or the paper\'s method) to a session'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('input', nargs='?', help='session file (.c3d, .csv, .mcap or bag dir)')
    parser.add_argument('--method', choices=('online', 'paper'), default='online')
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')
    parser.add_argument('--trial', type=int, help='fit a freshly simulated Table 1 trial')
    parser.add_argument('--duration', type=float, help='simulated duration, s (with --trial)')
    parser.add_argument('--rider', help='with --trial: a rider of config/rider_realism.yaml '
                                        '(none, mild, realistic, strong)')
    parser.add_argument('--config', default='estimator.yaml', help='estimator parameters')


def _session(args):
    if args.trial is not None:
        from skate_ros.core.board.rider import RiderParams, simulate_session
        over = {'trial': args.trial}
        if args.duration is not None:
            over['duration_s'] = args.duration
        if args.rider is not None:
            over['rider'] = args.rider
        return simulate_session(RiderParams.from_config(**over)).session
    if not args.input:
        raise DataError('fit: give an INPUT file or --trial N')
    from ..formats import read_session   # lazily: the readers live in the formats layer
    return read_session(args.input)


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
    status = f"   status: {result['status']}" if 'status' in result else ''
    print(f"method: {result['method']}   frames: {len(session)}{status}")
    for key in TABLE_KEYS:
        sig = result['sigma'][key]
        sig_text = f' +- {sig:.3g}' if sig is not None else ''
        print(f"  {key:9s} {result['row'][key]:10.3f}{sig_text}")
    for key, (value, sig) in result.get('relative_phases', {}).items():
        print(f"  {key:19s} {value:8.2f} +- {sig:.3g}")
    spreads = {k: v for k, v in result.get('variability', {}).items() if v is not None}
    if spreads:
        print('  variability between windows: ' + ', '.join(f'{k} {v:.3g}'
                                                         for k, v in spreads.items()))
    return 0


__all__ = ['HELP', 'add_arguments', 'run', 'to_table', 'fit_online', 'TABLE_KEYS',
           'SINE_FIT_KEYS']
