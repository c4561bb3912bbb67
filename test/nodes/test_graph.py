"""The whole graph over real DDS: committed bags replayed through the real nodes, and the demo."""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from rosbags.highlevel import AnyReader

from skate_ros.cli.main import main
from skate_ros.formats import BagReader, read_session
from skate_ros.nodes.estimator import Estimator
from skate_ros.nodes.graph import compare_with_truth, fit_row_degrees, run_graph
from skate_ros.nodes.node_params import graph_topics
from skate_ros.nodes.player import Player
from skate_ros.nodes.wobble_monitor import WobbleMonitor

BAGS = Path(__file__).resolve().parents[2] / 'bags'
TOPICS = graph_topics()


def replay(ros, bag: Path, monitor: dict, rate: float = 1.0):
    inputs = ['/mocap/markers', '/mocap/marker_labels', '/mocap/force']
    frames = BagReader(bag).topics['/mocap/markers'].message_count

    progress = {'frames': -1, 'since': 0.0}

    def drained(nodes) -> bool:
        # the player's last frame is not the end: a loaded machine still has a queue to
        # work through (426 of 721 frames seen when the run stopped at the player's end);
        # it ends once the estimator has every frame or has taken none for 2 s
        estimator, player = nodes[0], nodes[-1]
        seen = estimator.counts['frames']
        if seen != progress['frames']:
            progress.update(frames=seen, since=time.monotonic())
        return player.done.is_set() and (seen >= frames or
                                         time.monotonic() - progress['since'] > 2.0)

    # each frame in turn, as `replay` runs it (a backlog drained would publish its newest only)
    return run_graph(ros, [(Estimator, {'drain_queue': False}), (WobbleMonitor, monitor),
                           (Player, {'bag': str(bag), 'rate': rate, 'only_topics': inputs})],
                     TOPICS, done=drained, timeout_s=90.0, settle_s=2.0)


def test_committed_session_replays_through_the_nodes_and_matches_the_truth(ros):
    bag = BAGS / 'session_trial5'
    truth = json.loads((BAGS / 'session_trial5.truth.json').read_text())
    n = BagReader(bag).topics['/mocap/markers'].message_count
    # W_s = 0: a wobble speed of 4.73 m/s (docs/WOBBLE.md), inside this session's speeds
    result = replay(ros, bag, {'somatosensory_weight': 0.0})
    obs = result.observer
    assert n == 721 and obs.first_frame is not None
    # The player starts once each topic has a reader; on a loaded machine this observer may
    # match a few frames later than the estimator. What matters: no frame lost after the
    # first one each received.
    session = read_session(bag)         # t counts from the session's epoch
    bag_stamps = session.t + session.meta['start_epoch_ns'] * 1e-9  # the player keeps them
    first = int(np.argmin(np.abs(bag_stamps - obs.first_frame[1])))
    assert abs(bag_stamps[first] - obs.first_frame[1]) < 1e-6
    assert obs.frames == n - first, f'{n - first - obs.frames} frames lost after the first'
    stamps = np.array(sorted(s for s, *_ in obs.odometry))
    lost = int(np.sum(np.round(np.diff(stamps) * 120) - 1))
    assert lost == 0, f'{lost} frames lost between the estimator\'s first and last'
    for series in (obs.odometry, obs.wheels, obs.wrench):
        assert np.all(np.isfinite(np.array(series)))
    cmp = compare_with_truth(obs, truth)
    # Speed from 0.5 mm markers at 120 Hz: the EKF's own 1-sigma is ~0.01 m/s; 3 sigma.
    assert cmp['speed_rms_error_mps'] < 0.03
    # The yaw moment is never measured: its RMS error must stay well below its size.
    assert cmp['torque_rms_error_nm'] < 0.25 * cmp['torque_rms_true_nm']
    row, sigma = fit_row_degrees(obs.fit[-1][1])
    for key in ('f_hz', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm'):
        # within 3 of the estimator's own 1-sigma (its sigmas are conservative, ESTIMATION.md)
        assert abs(row[key] - truth['table1_row'][key]) < 3 * sigma[key], key
    # Every warning carries the stamp of the mocap frame behind it.
    with obs.lock:
        frame_stamps = {round(s, 6) for s, *_ in obs.odometry}
    assert obs.warnings and all(round(w['stamp'], 6) in frame_stamps for w in obs.warnings)
    levels = {w['level'] for w in obs.warnings}
    assert levels >= {0, 1}  # it starts OK and warns as the speed nears the wobble speed


def test_recorded_graph_bag_reads_everywhere_and_replays(tmp_path, capsys):
    bag = BAGS / 'graph_trial5'
    reader = BagReader(bag)
    assert reader.damage is None
    expected = {'/mocap/markers', '/mocap/force', '/board/odometry', '/board/wheel_angles',
                '/board/wrench_estimate', '/board/sine_fit', '/wobble/margins',
                '/rider/warning', '/diagnostics'}
    assert expected <= set(reader.topics)
    with AnyReader([bag]) as any_reader:
        counts = {}
        for conn, _, raw in any_reader.messages():
            any_reader.deserialize(raw, conn.msgtype)  # every message, every type
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts['/mocap/markers'] == reader.topics['/mocap/markers'].message_count
    from mcap.stream_reader import StreamReader
    with open(bag / 'graph_trial5_0.mcap', 'rb') as f:
        assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > 1000
    out = tmp_path / 'again'
    assert main(['replay', str(bag), '--out', str(out), '--json']) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    # every frame replayed, or the loss counted and said (a loaded machine: 93 of 601)
    lost = summary['frames_in_bag'] - summary['frames_replayed']
    assert lost == 0 or f'{lost} of {summary["frames_in_bag"]} frames were not delivered' \
        in captured.err
    # the recorder has the estimates of the frames that arrived (from the estimator's 2nd)
    assert BagReader(out).topics['/board/odometry'].message_count >= summary['frames_replayed'] - 2


@pytest.mark.alone   # a live 120 Hz run: it keeps pace only with the machine to itself
def test_the_demo_command_runs_the_graph_and_leaves_a_bag(tmp_path, capsys):
    out = tmp_path / 'demo'
    code = main(['demo', '--out', str(out), '--json'])      # the default: 10 s of trial 5
    summary = json.loads(capsys.readouterr().out)
    # the session starts once every node is up: it is served whole however long that took
    assert summary['frames']['served'] == summary['frames']['simulated'] == 1201
    # and the demo's verdict is the truth: exit 0 exactly when nothing was lost on the way
    # (bridge, estimator) and every level the true speed reaches was reached
    assert code == 0, summary['problems']
    assert summary['problems'] == []
    assert summary['frames']['published_by_bridge'] == 1201
    assert summary['frames']['estimated'] >= 1200   # the estimator speaks from its 2nd frame
    # the live Table 1 row's phases are as honest as the offline ones: within 2.5 of their
    # own sigma of the truth (timed by the frame numbers, the clock mapping's wander of about
    # 1 ms over the run cannot move them)
    fit = summary['estimates_vs_truth']['fit']
    for name in ('phi1_deg', 'phi2_deg', 'phiF_deg'):
        z = (fit[name]['estimate'] - fit[name]['truth']) / fit[name]['sigma']
        assert abs(z) < 2.5, (name, fit[name])
    # the session starts once the recorder has matched every publisher: the bag holds every
    # warning that answered a frame, as the observer heard them (STALE ones after the last
    # frame may outlive the recording)
    with AnyReader([out]) as reader:   # (rosbags, a reader this package did not write)
        warnings = [c for c in reader.connections if c.topic == '/rider/warning']
        bag_levels = [int(reader.deserialize(raw, conn.msgtype).status[0].level)
                      for conn, _, raw in reader.messages(warnings)]
    answered = {k: v for k, v in summary['warnings']['count'].items() if k != 'STALE'}
    assert sum(1 for level in bag_levels if level != 3) == sum(answered.values()) > 0
    assert (tmp_path / 'demo.truth.json').is_file()
    lat = summary['latency']['mocap_frame_to_warning']
    assert lat['n'] > 0 and math.isfinite(lat['p99_ms'])


def test_the_demo_summary_reads_the_row_summary_topic_in_degrees():
    from skate_ros.core.estimation.row_summary import SUMMARY_KEYS
    from skate_ros.nodes.graph import summary_degrees
    rows = {'phi2_minus_phi1_rad': (0.6, 0.01, -1.0), 'phiF_minus_phi1_rad': (0.2, 0.02, 0.005),
            'f_hz': (3.0, 0.01, 0.03), 'A1_rad': (0.4, 0.01, 0.02), 'A2_rad': (0.5, 0.01, 0.0),
            'FA_N': (30.0, 1.0, 2.0), 'TA_Nm': (3.0, 0.2, 0.1)}
    data = [v for key in SUMMARY_KEYS for v in rows[key]]
    table = {'phi1_deg': -15.2, 'phi2_deg': 19.0, 'phiF_deg': -5.1}
    out = summary_degrees(data, table)
    rel = out['relative_phases']
    assert rel['phi2_minus_phi1_deg']['estimate'] == pytest.approx(math.degrees(0.6))
    assert rel['phiF_minus_phi1_deg']['sigma'] == pytest.approx(math.degrees(0.02))
    assert rel['phi2_minus_phi1_deg']['truth'] == pytest.approx(34.2)
    # -1 on the topic: not defined yet
    assert out['variability']['phi2_minus_phi1_deg'] is None
    assert out['variability']['A1_deg'] == pytest.approx(math.degrees(0.02))
    assert out['variability']['FA_N'] == pytest.approx(2.0)
