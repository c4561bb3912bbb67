"""``skate-ros warn-eval``: the rider warning run offline on a session, and how well it did.

The session (C3D, CSV, MCAP or bag) goes through the online estimator (core.estimation, as the
estimator node runs it) and the wobble monitor's table and policy (core.wobble, as the monitor
node builds them), frame by frame. Printed: the count of each level, the first time of each,
the lead time of the warning in effect when the speed reaches the wobble speed and, where a
truth JSON lies beside the session (``<name>.truth.json``, as ``simulate`` and ``demo`` write),
the false alarms against the true speed (docs/WOBBLE.md, "Scoring a warning").
"""
from __future__ import annotations

import argparse
import json

HELP = 'run the rider warning offline on a session and score it (lead time, false alarms)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('session', help='session file (.c3d, .csv, .mcap) or bag directory')
    p.add_argument('--somatosensory-weight', type=float,
                   help="the rider's W_s for Model 2 (default: config/wobble_monitor.yaml)")
    p.add_argument('--json', action='store_true', help='print the result as JSON')


def evaluate(path: str, somatosensory_weight: float | None = None) -> dict:
    """Everything ``warn-eval --json`` prints, for ``path`` (a session file or bag).

    Raises:
        FormatError: the session cannot be read.
        DataError: no frame gives an estimate.
    """
    from skate_ros.core.wobble.evaluate import evaluate_session
    from ..formats import read_session
    return evaluate_session(read_session(path), path, somatosensory_weight)


def _fmt(x, unit: str = '', digits: int = 2) -> str:
    return 'none' if x is None else f'{x:.{digits}f}{unit}'


def run(args: argparse.Namespace) -> int:
    result = evaluate(args.session, args.somatosensory_weight)
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    print(f"warn-eval: {result['session']}: {result['frames']} frames, "
          f"{result['estimates']} estimates, speeds up to {result['max_speed_mps']:.2f} m/s")
    print(f"  rider W_s = {result['somatosensory_weight']:g}: wobble speed "
          f"{_fmt(result['wobble_speed_mps'], ' m/s')}, self-stable above "
          f"{_fmt(result['self_stable_speed_mps'], ' m/s')}")
    print(f"  levels: {result['counts']}")
    for level, t in result['first_s'].items():
        print(f'  first {level:5s} at t = {t:.2f} s')
    print(f"  states: {result['states']}")
    if result['wobble_reached_s'] is None:
        print('  the wobble speed is not reached')
    elif result['missed']:
        print(f"  MISSED: wobble speed reached at t = {result['wobble_reached_s']:.2f} s "
              'with no warning in effect')
    else:
        print(f"  wobble speed reached at t = {result['wobble_reached_s']:.2f} s "
              f"({result['reference_speed']} speed), warned {result['lead_time_s']:.2f} s before")
    if result['false_alarms'] is None:
        print('  false alarms: no truth JSON beside the session')
    else:
        print(f"  false alarms: {result['false_alarms']} "
              f"({_fmt(result['false_alarms_per_hour'], ' per hour', 1)})")
    return 0
