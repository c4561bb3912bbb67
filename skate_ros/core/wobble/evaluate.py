"""The rider warning run offline over a speed series, and what it achieved against a truth.

The same pieces as the live monitor (skate_ros/nodes/wobble_monitor.py): Rosatello's models for
the rider's W_s, tabulated (:class:`WobbleTable`), then :class:`WarningPolicy` frame by frame.
:func:`evaluate_session` feeds it the online estimator's speeds over a whole session, as
``skate-ros warn-eval`` prints it and the archive's ``warn-eval`` job stores it;
``benchmarks/warnings.py`` and the demo's check of the levels it should reach use it too.

Scoring (docs/WOBBLE.md, "Scoring a warning"):

- an *alarm* is a rise from OK (or STALE) to WARN or ERROR; its *episode* lasts while the
  level stays at WARN or above;
- the wobble is *reached* at the first frame whose speed is at or above the wobble speed;
  the *lead time* is that instant minus the start of the episode in effect then; if the level
  is below WARN at that frame the wobble is *missed*;
- a *false alarm* is an alarm raised while the true speed stays more than
  ``warn_speed_margin_mps`` below the wobble speed for the next ``approach_horizon_s``
  (config/wobble_monitor.yaml, ``scoring``): the rider is neither near it nor approaching it.
  Past the end of the reference series its speed is extrapolated at its last second's mean
  acceleration. With no wobble speed, every alarm is false.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.interfaces import Session
from skate_ros.core.params import from_mapping, load_ros_parameters
from skate_ros.core.wobble.warning import (LEVEL_NAMES, STALE, WARN, Assessment,
                                           WarningParams, WarningPolicy)
from skate_ros.core.wobble.wobble import RosatelloParams, WobbleAnalyzer
from skate_ros.core.wobble.wobble_table import WobbleTable

MONITOR_CONFIG = 'wobble_monitor.yaml'
SECONDS_PER_HOUR = 3600.0


@dataclass
class MonitorModels:
    """The monitor's models, table and policy parameters: the node and warn-eval both use it."""

    analyzer: WobbleAnalyzer
    table: WobbleTable
    params: WarningParams

    approach_horizon_s: float

    @classmethod
    def from_config(cls, somatosensory_weight: float | None = None,
                    path: str = MONITOR_CONFIG) -> 'MonitorModels':
        """From ``config/wobble_monitor.yaml`` (or ``path``), W_s overridden if given."""
        return cls.from_parameters(load_ros_parameters(path), somatosensory_weight, path)

    @classmethod
    def from_parameters(cls, p: dict, somatosensory_weight: float | None = None,
                        path: str = MONITOR_CONFIG) -> 'MonitorModels':
        """From the monitor's parameters (the node passes its own): the one place where the
        models, the table and the policy's parameters are built."""
        w_s = p['somatosensory_weight'] if somatosensory_weight is None \
            else somatosensory_weight
        rosatello = RosatelloParams.from_config(p['rosatello_config']).with_overrides(
            W_s=float(w_s))
        analyzer = WobbleAnalyzer(rosatello)
        table = WobbleTable(analyzer, float(p['table_max_speed_mps']),
                            float(p['table_step_mps']))
        horizon = float(p['scoring']['approach_horizon_s'])
        if not horizon > 0.0:
            raise ParameterError(f'{path}: scoring.approach_horizon_s must be positive, got '
                                 f'{horizon}')
        return cls(analyzer, table, from_mapping(WarningParams, p['warning'], f'{path}: warning'),
                   horizon)

    @property
    def wobble_speed_mps(self) -> float | None:
        return self.analyzer.model2_critical_wobble_speed_mps

    def run(self, stamps: Sequence[float], speeds: Sequence[float]) -> list[Assessment]:
        """The policy over frames (stamps on one clock, s; speeds m/s), one assessment each.

        A gap between frames longer than ``stale_after_s`` is a STALE assessment at the
        instant the live monitor's check would have fired, as the node publishes it.
        """
        policy = WarningPolicy(self.params)
        out: list[Assessment] = []
        previous = None
        for stamp, speed in zip(stamps, speeds):
            stamp, speed = float(stamp), float(speed)
            if previous is not None and stamp - previous > self.params.stale_after_s:
                stale = policy.check_stale(previous + self.params.stale_after_s + 1e-9)
                if stale is not None:
                    stale.stamp_s = previous + self.params.stale_after_s
                    out.append(stale)
            if not math.isfinite(speed):
                continue
            out.append(policy.assess(stamp, self.table.at_speed(speed)))
            previous = stamp
        return out


def _episodes(assessments: list[Assessment]) -> list[tuple[float, float | None]]:
    """(start, end) of each stretch at WARN or above; end None if it lasts to the end."""
    out, start = [], None
    for a in assessments:
        alarm = WARN <= a.level < STALE
        if alarm and start is None:
            start = a.stamp_s
        elif not alarm and start is not None:
            out.append((start, a.stamp_s))
            start = None
    if start is not None:
        out.append((start, None))
    return out


def _speed_ahead(t: np.ndarray, speed: np.ndarray, start: float, horizon: float) -> np.ndarray:
    """The reference speeds over ``[start, start + horizon]``, extrapolated past its end."""
    inside = speed[(t >= start) & (t <= start + horizon)]
    end = start + horizon
    if t[-1] >= end or t.size < 2:
        return inside
    last = t >= t[-1] - 1.0
    accel = (speed[-1] - speed[last][0]) / max(t[-1] - t[last][0], 1e-9)
    return np.concatenate([inside, [speed[-1] + accel * (end - t[-1])]])


def score(assessments: list[Assessment], params: WarningParams, wobble_speed_mps: float | None,
          t: np.ndarray, speed: np.ndarray, approach_horizon_s: float,
          t0: float = 0.0) -> dict:
    """Counts per level, first time of each, alarms, lead time, misses and false alarms.

    ``t``, ``speed``: the reference speed series (the truth, or the estimate without one), on
    the assessments' clock; ``t0`` is subtracted from every reported time. ``states`` counts
    each frame's own condition (a held level keeps the level, not the state).
    """
    t, speed = np.asarray(t, float), np.abs(np.asarray(speed, float))
    counts = {name: 0 for name in LEVEL_NAMES.values()}
    first: dict[str, float] = {}
    states: dict[str, int] = {}
    for a in assessments:
        counts[a.level_name] += 1
        states[a.state] = states.get(a.state, 0) + 1
        first.setdefault(a.level_name, a.stamp_s - t0)
    episodes = _episodes(assessments)
    reached = None
    if wobble_speed_mps is not None:
        above = np.nonzero(speed >= wobble_speed_mps)[0]
        reached = float(t[above[0]]) if above.size else None
    lead, missed = None, None
    if reached is not None:
        live = [s for s, e in episodes if s <= reached and (e is None or e > reached)]
        missed = not live
        lead = None if missed else reached - live[0]
    false_alarms = []
    for start, _ in episodes:
        if wobble_speed_mps is None:
            false_alarms.append(start - t0)
            continue
        window = _speed_ahead(t, speed, start, approach_horizon_s)
        if window.size and np.all(window < wobble_speed_mps - params.warn_speed_margin_mps):
            false_alarms.append(start - t0)
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    return {'counts': counts, 'first_s': first, 'states': states,
            'alarms': len(episodes), 'wobble_speed_mps': wobble_speed_mps,
            'wobble_reached_s': None if reached is None else reached - t0,
            'lead_time_s': lead, 'missed': missed,
            'false_alarms': len(false_alarms), 'false_alarm_times_s': false_alarms,
            'duration_s': duration}


def levels_reached(assessments: list[Assessment]) -> set[str]:
    """The levels OK/WARN/ERROR met (STALE aside: that is about the input, not the rider)."""
    return {a.level_name for a in assessments if a.level != STALE}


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


def estimated_speeds(session: Session) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, u) of every estimate the estimator node would publish (finite ones)."""
    # imported here: the monitor node imports this module and runs no estimator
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


def score_session(monitor: MonitorModels, stamps: np.ndarray, speeds: np.ndarray, t0: float,
                  truth: dict | None, first_frame_number: int) -> dict:
    """The policy over the estimated speeds, scored against the truth if given."""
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


def evaluate_session(session: Session, path: str | Path,
                     somatosensory_weight: float | None = None) -> dict:
    """Everything ``skate-ros warn-eval --json`` prints, for ``session`` read from ``path`` (a
    session file or bag; a truth JSON beside it is the reference speed).

    Raises:
        DataError: no frame gives an estimate.
    """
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
