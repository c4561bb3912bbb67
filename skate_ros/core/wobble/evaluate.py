"""The rider warning run offline over a speed series, and what it achieved against a truth.

The same pieces as the live monitor (skate_ros/nodes/wobble_monitor.py): Rosatello's models for
the rider's W_s, tabulated (:class:`WobbleTable`), then :class:`WarningPolicy` frame by frame.
``skate-ros warn-eval`` feeds it the online estimator's speeds; ``benchmarks/warnings.py``
and the demo's check of the levels it should reach use it too.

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

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from skate_ros.core.errors import ParameterError
from skate_ros.core.params import from_mapping, load_ros_parameters
from skate_ros.core.wobble.warning import (LEVEL_NAMES, STALE, WARN, Assessment,
                                           WarningParams, WarningPolicy)
from skate_ros.core.wobble.wobble import RosatelloParams, WobbleAnalyzer
from skate_ros.core.wobble.wobble_table import WobbleTable

MONITOR_CONFIG = 'wobble_monitor.yaml'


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
