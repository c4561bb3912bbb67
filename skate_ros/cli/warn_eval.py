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
import math
from pathlib import Path

import numpy as np

from skate_ros.core.errors import DataError
from skate_ros.core.params import load_ros_parameters

HELP = 'run the rider warning offline on a session and score it (lead time, false alarms)'
SECONDS_PER_HOUR = 3600.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('session', help='session file (.c3d, .csv, .mcap) or bag directory')
    p.add_argument('--somatosensory-weight', type=float,
                   help="the rider's W_s for Model 2 (default: config/wobble_monitor.yaml)")
    p.add_argument('--json', action='store_true', help='print the result as JSON')


def truth_beside(path: Path) -> tuple[dict | None, str]:
    """``<stem>.truth.json`` next to a session file or bag directory, if there is one that
    holds the true speed; and, where one is there but cannot be used, why (else '')."""
    stem = path.name[:-len(path.suffix)] if path.suffix else path.name
    candidate = path.with_name(stem + '.truth.json')
    if not candidate.is_file():
        return None, ''
    try:
        truth = json.loads(candidate.read_text(encoding='utf-8'))
        traj = truth['trajectory']
        if len(traj['t_s']) != len(traj['u_mps']) or not traj['t_s']:
            raise ValueError('t_s and u_mps differ in length or are empty')
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        # a truth file without the true speed scores nothing: the estimate is the reference
        return None, (f'{candidate.name} not used (no true speed: '
                      f'{type(exc).__name__}: {exc})')
    return truth, ''


def estimated_speeds(session) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, u) of every estimate the estimator node would publish (finite ones)."""
    from skate_ros.core.estimation.estimator import OnlineEstimator
    config = load_ros_parameters('estimator_node.yaml', 'estimator')['estimator_config']
    est = OnlineEstimator.from_config(config)
    stamps, speeds = [], []
    for frame in session.frames():
        # the window and marker fits' stage (advance_fits) never touches the EKF's state, so
        # the speed is the same without it (to the bit: trial 2, 4 s), at 1/2.7 of the cost
        out = est.update(frame, defer_fits=True)
        if out is None:
            continue
        u = float(out.state[3])
        if math.isfinite(u) and math.isfinite(out.stamp_s):
            stamps.append(out.stamp_s)
            speeds.append(u)
    return np.asarray(stamps), np.asarray(speeds)


def score_session(monitor, stamps: np.ndarray, speeds: np.ndarray, t0: float,
                  truth: dict | None, first_frame_number: int) -> dict:
    """The policy over the estimated speeds, scored against the truth if given."""
    from skate_ros.core.wobble.evaluate import score
    assessments = monitor.run(stamps, speeds)
    if truth is not None:
        traj = truth['trajectory']
        t_truth = np.asarray(traj['t_s'], float)
        # the truth's t = 0 on the session's clock: its first frame's stamp, by frame number
        origin = t0 - t_truth[min(first_frame_number, len(t_truth) - 1)]
        ref_t, ref_u, reference = t_truth + origin, np.asarray(traj['u_mps'], float), 'truth'
    else:
        ref_t, ref_u, reference = stamps, speeds, 'estimate'
    result = score(assessments, monitor.params, monitor.wobble_speed_mps, ref_t, ref_u,
                   monitor.approach_horizon_s, t0)
    hours = result['duration_s'] / SECONDS_PER_HOUR
    if truth is None:   # false alarms need the true speed
        result['false_alarms'] = result['false_alarm_times_s'] = None
        result['false_alarms_per_hour'] = None
    else:
        result['false_alarms_per_hour'] = result['false_alarms'] / hours if hours > 0 else None
    result['reference_speed'] = reference
    return result


def evaluate(path: str, somatosensory_weight: float | None = None) -> dict:
    """Everything ``warn-eval --json`` prints, for ``path`` (a session file or bag).

    Raises:
        FormatError: the session cannot be read.
        DataError: no frame gives an estimate.
    """
    from skate_ros.core.wobble.evaluate import MonitorModels
    from ..formats import read_session
    session = read_session(path)
    stamps, speeds = estimated_speeds(session)
    if stamps.size == 0:
        raise DataError(f'{path}: no frame with the board, front and rear markers all visible')
    monitor = MonitorModels.from_config(somatosensory_weight)
    truth, truth_note = truth_beside(Path(path))
    t0 = float(session.t[0])
    result = score_session(monitor, stamps, speeds, t0, truth, int(session.frame_numbers[0]))
    an = monitor.analyzer
    return {'session': str(path), 'frames': len(session), 'estimates': int(stamps.size),
            'somatosensory_weight': an.params.W_s,
            'self_stable_speed_mps': an.model2_self_stable_speed_mps,
            'model1_critical_speed_mps': an.model1_critical_speed_mps,
            'max_speed_mps': float(np.max(np.abs(speeds))),
            'truth': truth is not None, **({'truth_note': truth_note} if truth_note else {}),
            **result}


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
