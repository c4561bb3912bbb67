"""The warning's offline scoring (core/wobble/evaluate.py) on series whose answers are known.

Times and speeds are binary fractions (multiples of 0.25 / 0.5), so the boundaries the
scoring names (at or above the wobble speed, the horizon's end, the stale gap) are met exactly.
"""
from __future__ import annotations

import copy
import dataclasses
import json

import numpy as np
import pytest

import yaml

from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.params import load_ros_parameters
from skate_ros.core.wobble.evaluate import (MonitorModels, _episodes, _speed_ahead,
                                            evaluate_session, levels_reached, score,
                                            score_session, truth_beside)
from formats.session_factory import make_session
from skate_ros.core.wobble.warning import ERROR, OK, STALE, WARN, Assessment

HORIZON_S = 5.0      # config/wobble_monitor.yaml scoring.approach_horizon_s
MARGIN = 0.5         # ... warning.warn_speed_margin_mps


@pytest.fixture(scope='module')
def monitor():
    return MonitorModels.from_config()


def at(stamp: float, level: int, state: str = 'x') -> Assessment:
    return Assessment(stamp, level, state, '', None, None, None, None, None, None, None, None,
                      None, None)


def series(levels, t0=0.0):
    return [at(t0 + k, lv, f's{lv}') for k, lv in enumerate(levels)]


def test_episodes_run_from_warn_or_above_to_the_next_ok_or_stale():
    runs = series([OK, WARN, ERROR, OK, WARN, STALE, ERROR])
    assert _episodes(runs) == [(1.0, 3.0), (4.0, 5.0), (6.0, None)]
    assert _episodes(series([OK, STALE, OK])) == []
    assert levels_reached(runs) == {'OK', 'WARN', 'ERROR'}


def test_without_a_wobble_speed_every_alarm_is_false(monitor):
    runs = series([OK, WARN, ERROR, OK, WARN, STALE, ERROR], t0=10.0)
    t = 10.0 + np.arange(7.0)
    r = score(runs, monitor.params, None, t, np.ones(7), HORIZON_S, t0=10.0)
    assert r['counts'] == {'OK': 2, 'WARN': 2, 'ERROR': 2, 'STALE': 1}
    assert r['first_s'] == {'OK': 0.0, 'WARN': 1.0, 'ERROR': 2.0, 'STALE': 5.0}
    assert r['states'] == {'s0': 2, 's1': 2, 's2': 2, 's3': 1}
    assert r['alarms'] == 3 and r['false_alarms'] == 3
    assert r['false_alarm_times_s'] == [1.0, 4.0, 6.0]
    assert r['wobble_reached_s'] is None and r['lead_time_s'] is None and r['missed'] is None
    assert r['duration_s'] == 6.0
    one = score(runs[:1], monitor.params, None, t[:1], np.ones(1), HORIZON_S)
    assert one['duration_s'] == 0.0 and one['alarms'] == 0
    two = score(runs[:2], monitor.params, None, t[:2], np.ones(2), HORIZON_S)
    assert two['duration_s'] == 1.0 and two['alarms'] == 1
    empty = score([], monitor.params, None, np.zeros(0), np.zeros(0), HORIZON_S)
    assert empty['duration_s'] == 0.0 and sum(empty['counts'].values()) == 0


RAMP_T = np.arange(21) * 0.5          # 0 .. 10 s
RAMP_U = RAMP_T.copy()                 # 1 m/s^2: the speed in m/s is the time in s


@pytest.mark.parametrize('sign', [1.0, -1.0])     # riding backwards is the same speed
def test_the_wobble_is_reached_at_the_first_speed_at_or_above_it(monitor, sign):
    # an alarm from 4.5 s on; the speed reaches 6 m/s exactly at 6 s
    levels = [WARN if t >= 4.5 else OK for t in RAMP_T]
    runs = [at(t + 100.0, lv) for t, lv in zip(RAMP_T, levels)]
    r = score(runs, monitor.params, 6.0, RAMP_T + 100.0, sign * RAMP_U, HORIZON_S, t0=100.0)
    assert r['wobble_reached_s'] == 6.0 and r['wobble_speed_mps'] == 6.0
    assert r['missed'] is False and r['lead_time_s'] == 1.5
    never = score(runs, monitor.params, 20.0, RAMP_T, RAMP_U, HORIZON_S)
    assert never['wobble_reached_s'] is None and never['missed'] is None


def test_an_alarm_over_before_the_wobble_is_a_miss(monitor):
    # WARN from 2 s to 6 s (OK again at 6 s, when the wobble speed is reached): missed
    runs = [at(t, WARN if 2.0 <= t < 6.0 else OK) for t in RAMP_T]
    r = score(runs, monitor.params, 6.0, RAMP_T, RAMP_U, HORIZON_S)
    assert r['missed'] is True and r['lead_time_s'] is None
    # raised at the very frame the wobble speed is reached: in time, no lead
    runs = [at(t, WARN if t >= 6.0 else OK) for t in RAMP_T]
    r = score(runs, monitor.params, 6.0, RAMP_T, RAMP_U, HORIZON_S)
    assert r['missed'] is False and r['lead_time_s'] == 0.0


def test_an_alarm_is_false_only_if_the_speed_stays_below_the_margin_to_the_horizon(monitor):
    wobble = 6.0          # the margin 0.5: an alarm is justified by a speed of 5.5 by then
    assert monitor.params.warn_speed_margin_mps == MARGIN
    for start, false in ((0.0, True),     # up to 5 s: 5 m/s at most, below 5.5
                         (0.5, False)):   # up to 5.5 s, where the speed is 5.5: not below
        runs = [at(t, WARN if t >= start else OK) for t in RAMP_T]
        r = score(runs, monitor.params, wobble, RAMP_T, RAMP_U, HORIZON_S)
        assert r['false_alarms'] == int(false), start
        assert r['false_alarm_times_s'] == ([start] if false else [])


def same(got, want):
    """Equal length and values (1e-12: sums of binary fractions, exact but for rounding)."""
    return np.shape(got) == np.shape(want) and np.allclose(got, want, atol=1e-12)


def test_the_speed_past_the_series_end_is_extrapolated_at_the_last_seconds_acceleration():
    t = np.arange(9) * 0.5                                   # 0 .. 4 s
    u = np.array([1.0] * 7 + [1.5, 3.0])                     # 1.5 at 3.5 s, 3 at 4 s
    # the last second runs from 3 s (included): (3 - 1) / 1 = 2 m/s^2; inside [3, 8]: 1,
    # 1.5, 3; at 8 s: 3 + 2 * (8 - 4) = 11
    assert same(_speed_ahead(t, u, 3.0, 5.0), [1.0, 1.5, 3.0, 11.0])
    # a horizon ending at the series' last frame needs nothing past it
    assert same(_speed_ahead(t, u, 1.0, 3.0), [1.0, 1.0, 1.0, 1.0, 1.0, 1.5, 3.0])
    # one frame: nothing to extrapolate from
    assert same(_speed_ahead(t[:1], u[:1], 0.0, 5.0), [1.0])
    # two frames half a second apart: 2 m/s^2, 2 + 2 * (5.5 - 0.5) = 12 at the end
    assert same(_speed_ahead(np.array([0.0, 0.5]), np.array([1.0, 2.0]), 0.5, 5.0),
                [2.0, 12.0])
    # the last second holds frames 0.75 s apart: (2.5 - 1.75) / 0.75 = 1 m/s^2
    assert same(_speed_ahead(np.array([0.0, 1.5, 2.25, 3.0]), np.array([1.0, 1.0, 1.75, 2.5]),
                             2.0, 5.0), [1.75, 2.5, 6.5])
    # frames more than a second apart: no acceleration measured, the last speed held
    assert same(_speed_ahead(np.array([0.0, 2.0]), np.array([1.0, 3.0]), 2.0, 5.0),
                [3.0, 3.0])


def test_an_alarm_near_the_series_end_is_judged_on_the_extrapolated_speed(monitor):
    t = np.arange(9) * 0.5
    u = 1.0 + t                      # 1 m/s^2 up to 5 m/s at 4 s; 10 m/s at 9 s
    runs = [at(x, WARN if x >= 3.0 else OK) for x in t]
    r = score(runs, monitor.params, 6.0, t, u, HORIZON_S)
    assert r['false_alarms'] == 0 and r['missed'] is None


def test_a_gap_longer_than_stale_after_is_a_stale_assessment_where_the_monitor_fires(monitor):
    stale_after = monitor.params.stale_after_s
    assert stale_after == 0.2                       # config/wobble_monitor.yaml
    stamps = [0.0, 0.25, 0.5, 1.0, 1.25, 1.5]
    speeds = [1.0, 1.0, float('nan'), 1.0, 1.0, 1.0]   # no speed at 0.5 s: nothing assessed
    out = monitor.run(stamps, speeds)
    # 0.25 -> 1.0 (0.5 s skipped): STALE at 0.25 + 0.2 = 0.45; gaps of 0.25 s are STALE too
    assert [a.level for a in out] == [OK, STALE, OK, STALE, OK, STALE, OK, STALE, OK]
    assert np.allclose([a.stamp_s for a in out],
                       [0.0, 0.2, 0.25, 0.45, 1.0, 1.2, 1.25, 1.45, 1.5], atol=1e-12)
    # the STALE says how long the input has been silent: stale_after_s at its instant
    assert out[1].message.startswith('stale: no odometry for 0.20 s')
    # a gap of exactly stale_after_s is not yet stale
    out = monitor.run([0.0, 0.2, 0.4], [1.0, 1.0, 1.0])
    assert [a.level for a in out] == [OK, OK, OK]


def test_the_models_take_the_configs_weight_or_the_one_given(monitor):
    assert monitor.analyzer.params.W_s == 0.5         # config/wobble_monitor.yaml
    assert monitor.wobble_speed_mps is None           # W_s = 0.5: no wobble (docs/WOBBLE.md)
    given = MonitorModels.from_config(0.05)
    assert given.analyzer.params.W_s == 0.05
    assert given.wobble_speed_mps == pytest.approx(6.128, abs=1e-3)    # docs/WOBBLE.md
    assert given.approach_horizon_s == HORIZON_S


def test_a_horizon_not_positive_is_refused(tmp_path):
    p = copy.deepcopy(load_ros_parameters('wobble_monitor.yaml'))
    p['scoring']['approach_horizon_s'] = 0.5                  # short, but positive
    assert MonitorModels.from_parameters(p).approach_horizon_s == 0.5
    p['scoring']['approach_horizon_s'] = 0.0
    with pytest.raises(ParameterError,
                       match=r'^here.yaml: scoring.approach_horizon_s must be positive, got 0.0'):
        MonitorModels.from_parameters(p, path='here.yaml')
    # from a file: the error names it
    path = tmp_path / 'monitor.yaml'
    path.write_text(yaml.safe_dump({'wobble_monitor': {'ros__parameters': p}}), encoding='utf-8')
    with pytest.raises(ParameterError, match=f'^{path}: scoring.approach_horizon_s'):
        MonitorModels.from_config(path=str(path))


def test_a_bad_warning_section_or_model_file_is_an_error_naming_it():
    p = copy.deepcopy(load_ros_parameters('wobble_monitor.yaml'))
    del p['warning']['hold_s']
    with pytest.raises(ParameterError, match=r'^here.yaml: warning'):
        MonitorModels.from_parameters(p, path='here.yaml')
    p = copy.deepcopy(load_ros_parameters('wobble_monitor.yaml'))
    p['rosatello_config'] = 'no_such_rosatello.yaml'
    with pytest.raises(ParameterError, match='no_such_rosatello.yaml'):
        MonitorModels.from_parameters(p)


@pytest.mark.parametrize('content, why', [
    ('{"trajectory": {"t_s": [0, 1], "u_mps": [0]}}', 'ValueError: t_s and u_mps differ'),
    ('{"trajectory": {"t_s": [], "u_mps": []}}', 'ValueError: t_s and u_mps differ'),
    ('{"trajectory": {"t_s": [0]}}', "KeyError: 'u_mps'"),
    ('{"speed": 1}', "KeyError: 'trajectory'"),
    ('[1, 2]', 'TypeError'),
    ('{not json', 'JSONDecodeError'),
])
def test_a_truth_without_the_true_speed_is_not_used_and_says_why(tmp_path, content, why):
    (tmp_path / 'ride.truth.json').write_text(content, encoding='utf-8')
    truth, note = truth_beside(tmp_path / 'ride.csv')
    assert truth is None
    assert note.startswith('ride.truth.json not used (no true speed: ') and why in note


def test_the_truth_beside_a_file_or_a_bag_directory(tmp_path):
    assert truth_beside(tmp_path / 'ride.csv') == (None, '')
    body = {'trajectory': {'t_s': [0.0, 1.0], 'u_mps': [0.0, 1.0]}}
    (tmp_path / 'ride.truth.json').write_text(json.dumps(body), encoding='utf-8')
    assert truth_beside(tmp_path / 'ride.csv') == (body, '')
    assert truth_beside(tmp_path / 'ride') == (body, '')          # a bag directory


def test_a_session_is_scored_on_the_truth_from_its_first_frame_number():
    near = MonitorModels.from_config(0.05)       # wobble speed 6.128 m/s (docs/WOBBLE.md)
    stamps = 50.0 + np.arange(33) * 0.125        # 8 Hz: gaps under stale_after_s
    speeds = np.full(33, 6.0)                    # estimated within the margin: WARN throughout
    t_s = list(np.arange(11) * 0.5 - 1.0)        # the truth starts 2 frames before frame 2
    slow = {'trajectory': {'t_s': t_s, 'u_mps': [1.0] * 11}}
    alone = score_session(near, stamps, speeds, 50.0, None, 2)
    assert alone['reference_speed'] == 'estimate' and alone['alarms'] == 1
    assert alone['false_alarms'] is None and alone['false_alarm_times_s'] is None
    assert alone['false_alarms_per_hour'] is None
    r = score_session(near, stamps, speeds, 50.0, slow, 2)
    # the truth's t_s[2] = 0 is the session's t0: it spans 50 - 1 .. 50 + 4 s
    assert r['reference_speed'] == 'truth' and r['duration_s'] == 5.0
    assert r['false_alarms'] == 1 and r['false_alarm_times_s'] == [0.0]
    assert r['false_alarms_per_hour'] == pytest.approx(3600.0 / 5.0, rel=1e-12)
    ramp = {'trajectory': {'t_s': t_s, 'u_mps': list(np.arange(11) * 1.0)}}
    r = score_session(near, stamps, speeds, 50.0, ramp, 2)
    # 7 m/s (the first at or above 6.128) at t_s = 2.5: reached 2.5 s into the session
    assert r['wobble_reached_s'] == 2.5 and r['lead_time_s'] == 2.5 and r['missed'] is False
    # a first frame number beyond the truth takes its last sample as the origin: reached
    # 1.5 s before the session, when no alarm was up
    late = score_session(near, stamps, speeds, 50.0, ramp, 99)
    assert late['wobble_reached_s'] == -1.5 and late['missed'] is True
    # a truth of one sample spans no time: no rate per hour
    point = {'trajectory': {'t_s': [0.0], 'u_mps': [1.0]}}
    r = score_session(near, stamps, speeds, 50.0, point, 0)
    assert r['duration_s'] == 0.0 and r['false_alarms_per_hour'] is None


def test_a_session_without_an_estimate_is_an_error_naming_it():
    session = make_session(n=60)
    session = dataclasses.replace(session, markers=np.full_like(session.markers, np.nan))
    with pytest.raises(DataError, match=r'^ride.csv: no frame with the board, front and rear'):
        evaluate_session(session, 'ride.csv')
