"""skate-ros warn-eval: the rider warning offline on a session, scored against its truth."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from skate_ros.cli.main import main
from skate_ros.cli.warn_eval import evaluate

BAGS = Path(__file__).resolve().parents[2] / 'bags'


@pytest.fixture(scope='module')
def ramp(tmp_path_factory):
    """Trial 2 (1 m/s^2) for 7.5 s: through W_s = 0.05's wobble speed (6.13 m/s) to ~7 m/s."""
    out = tmp_path_factory.mktemp('warn_eval') / 'trial2.csv'
    assert main(['simulate', '--trial', '2', '--duration', '7.5', '--out', str(out)]) == 0
    assert out.with_name('trial2.truth.json').is_file()
    return out


def test_a_ramp_through_the_wobble_speed_is_warned_ahead_without_false_alarms(ramp, capsys):
    result = evaluate(str(ramp), somatosensory_weight=0.05)
    assert result['truth'] and result['reference_speed'] == 'truth'
    assert result['wobble_speed_mps'] == pytest.approx(6.128, abs=1e-3)   # docs/WOBBLE.md
    assert result['missed'] is False and result['false_alarms'] == 0
    # at 1 m/s^2 the 0.5 m/s margin alone gives 0.5 s; the 1 s lookahead must give more
    assert result['lead_time_s'] >= 1.0
    assert result['first_s']['WARN'] < result['wobble_reached_s'] <= result['first_s']['ERROR'] + 0.05
    assert sum(result['counts'].values()) == result['estimates']
    assert result['session'] == str(ramp) and 'truth_note' not in result
    assert result['model1_critical_speed_mps'] > 0.0
    # the first estimate is at the second frame (the estimator starts from two), 1/120 s
    # after the first; the wobble is reached where the truth first reaches its speed, on
    # the truth's time from the session's first frame (1e-9 s: rounding of those times)
    assert result['first_s']['OK'] == pytest.approx(1 / 120, abs=1e-9)
    traj = json.loads(ramp.with_name('trial2.truth.json').read_text())['trajectory']
    first = next(i for i, u in enumerate(traj['u_mps'])
                 if abs(u) >= result['wobble_speed_mps'])
    assert result['wobble_reached_s'] == pytest.approx(traj['t_s'][first] - traj['t_s'][0],
                                                       abs=1e-9)
    # --json prints exactly evaluate()'s dict
    assert main(['warn-eval', str(ramp), '--somatosensory-weight', '0.05', '--json']) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(result))


def test_table1_rider_never_buzzes_and_without_truth_no_false_alarm_score(ramp, tmp_path, capsys):
    alone = tmp_path / 'alone.csv'
    shutil.copy(ramp, alone)                       # no truth JSON beside this one
    result = evaluate(str(alone), somatosensory_weight=0.5)
    assert result['wobble_speed_mps'] is None and result['truth'] is False
    assert result['counts']['WARN'] == result['counts']['ERROR'] == 0
    assert result['states'].get('below self-stable speed', 0) > 0   # starting from rest
    assert result['false_alarms'] is None and result['lead_time_s'] is None
    assert main(['warn-eval', str(alone), '--somatosensory-weight', '0.5']) == 0
    assert 'no truth JSON' in capsys.readouterr().out
    assert 'truth_note' not in result
    # a truth JSON without the true speed is set aside, and the result says why
    noted = tmp_path / 'noted.csv'
    shutil.copy(ramp, noted)
    noted.with_name('noted.truth.json').write_text('{}', encoding='utf-8')
    result = evaluate(str(noted), somatosensory_weight=0.5)
    assert result['truth'] is False
    assert result['truth_note'].startswith("noted.truth.json not used (no true speed: KeyError")


def test_the_recorded_graph_bag_with_table1_rider_and_a_missing_file(capsys):
    # 0-3.2 m/s with W_s = 0.5: no wobble mode grows, the low-speed real pole is no wobble
    result = evaluate(str(BAGS / 'graph_trial5'), somatosensory_weight=0.5)
    assert result['frames'] == 601 and result['estimates'] == 600 and result['truth']
    assert result['counts']['WARN'] == result['counts']['ERROR'] == 0
    assert result['false_alarms'] == 0
    assert main(['warn-eval', str(BAGS / 'no_such_bag')]) == 2
    assert 'ERROR:' in capsys.readouterr().err
