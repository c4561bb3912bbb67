"""skate-ros simulate: a session read back by the independent libraries (ezc3d, rosbags)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from skate_ros.cli.main import main
from skate_ros.core.board.rider import RiderParams, simulate_session


def _truth(path):
    return json.loads(path.read_text())


def test_c3d_reads_back_through_ezc3d_with_labels_units_rate_and_values(tmp_path, capsys):
    out = tmp_path / 'session.c3d'
    assert main(['simulate', '--trial', '5', '--duration', '2', '--out', str(out)]) == 0
    import ezc3d
    c3d = ezc3d.c3d(str(out))
    point = c3d['parameters']['POINT']
    assert point['LABELS']['value'] == ['board', 'front', 'rear']
    assert point['UNITS']['value'] == ['mm']
    assert point['RATE']['value'][0] == pytest.approx(120.0)
    assert 'FN' in c3d['parameters']['ANALOG']['LABELS']['value']
    points = c3d['data']['points'][:3]  # (3, K, N) in mm
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=2.0))
    expected = np.transpose(sim.session.markers, (2, 1, 0)) * 1e3
    # C3D stores float32: 3 m positions to ~0.2 um, i.e. 2e-4 mm
    assert np.allclose(points, expected, atol=1e-3)
    truth = _truth(tmp_path / 'session.truth.json')
    assert truth['table1_row']['f_hz'] == 3.1 and len(truth['trajectory']['t_s']) == 241


def test_mcap_reads_back_through_rosbags(tmp_path):
    out = tmp_path / 'session.mcap'
    assert main(['simulate', '--trial', '2', '--duration', '1', '--out', str(out)]) == 0
    from rosbags.highlevel import AnyReader
    from skate_ros.formats import unpack_markers
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == '/mocap/markers']
        clouds = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    sim = simulate_session(RiderParams.from_config(trial=2, duration_s=1.0))
    assert len(clouds) == len(sim.session)
    first, _, _ = unpack_markers(clouds[0].data, clouds[0].width, clouds[0].point_step,
                                 clouds[0].fields, 3)
    assert np.allclose(first, sim.session.markers[0], atol=1e-12)  # FLOAT64: exact


def test_a_bad_effect_is_an_error_that_names_it(tmp_path, capsys):
    code = main(['simulate', '--out', str(tmp_path / 'x.csv'), '--effect', '{"kind": "wind"}'])
    assert code == 2
    assert "unknown effect kind 'wind'" in capsys.readouterr().err


def test_a_realistic_rider_is_written_with_its_parameters_in_the_truth(tmp_path):
    out = tmp_path / 'rider.csv'
    assert main(['simulate', '--trial', '4', '--duration', '3', '--rider', 'realistic',
                 '--seed', '2', '--out', str(out)]) == 0
    truth = _truth(tmp_path / 'rider.truth.json')
    assert truth['rider']['preset'] == 'realistic'
    assert truth['rider']['phase_wander_deg_per_sqrt_s'] > 0
    from skate_ros.formats import read_session
    session = read_session(out)
    sim = simulate_session(RiderParams.from_config(trial=4, duration_s=3.0, rider='realistic',
                                                   seed=2))
    # the file holds the seeded session (CSV keeps positions to well under the 0.5 mm noise)
    assert np.allclose(session.markers, sim.session.markers, atol=1e-5, equal_nan=True)
    # and it is not the metronome's
    plain = simulate_session(RiderParams.from_config(trial=4, duration_s=3.0, seed=2))
    assert not np.allclose(sim.truth.inputs.alpha1, plain.truth.inputs.alpha1, atol=1e-3)
