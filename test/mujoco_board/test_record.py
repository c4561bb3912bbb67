"""The MuJoCo run as a mocap session: labels, rate, units, noise; the committed recording."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from skate_ros.formats import read_session
from skate_ros.mujoco_board.record import make_session, write_outputs
from skate_ros.mujoco_board.run import LABELS

DATA = Path(__file__).resolve().parents[1] / 'data' / 'mujoco'
COMMITTED = DATA / 'trial5.c3d'
# C3D stores float32 millimetres: ~5e-4 mm resolution at 5 m, far below the noise.
C3D_TOLERANCE_M = 1e-6


def test_session_has_mocap_labels_rate_and_noise(trial5, params):
    _, run = trial5
    session = make_session(run, params, trial=5)
    assert session.labels == LABELS == ('board', 'front', 'rear')
    assert session.rate_hz == 120.0
    assert np.allclose(np.diff(session.t), 1.0 / 120.0)
    noise = session.markers - run.markers
    # 481 frames x 9 coordinates: the sample std is within ~1.1 % of 0.5 mm (1-sigma); 10 %.
    assert np.std(noise) == pytest.approx(params.recording.marker_noise_m, rel=0.1)
    # 481 samples: std within ~3.2 % of 1 N (1-sigma); 15 %.
    assert np.std(session.force_n - run.force_n) == pytest.approx(
        params.recording.force_noise_n, rel=0.15)
    # Toe markers above the caster joints: d from the board marker in the plane.
    planar = np.linalg.norm(run.markers[:, 1, :2] - run.markers[:, 0, :2], axis=1)
    assert np.allclose(planar, 0.30, atol=1e-9)


def test_written_session_reads_back_in_metres(trial5, board, params, tmp_path):
    inputs, run = trial5
    session_path, truth_path = write_outputs(run, board, params, tmp_path / 's.c3d', inputs, 5)
    back = read_session(session_path)
    assert back.labels == LABELS and back.rate_hz == pytest.approx(120.0)
    assert np.allclose(back.markers, make_session(run, params).markers, atol=C3D_TOLERANCE_M)
    truth = json.loads(truth_path.read_text())
    assert truth['series']['x_m'][-1] == pytest.approx(run.pose[-1, 0], rel=1e-6)


def test_committed_recording_reads_back_with_labels_rate_and_units():
    session = read_session(COMMITTED)
    assert session.labels == LABELS
    assert session.rate_hz == pytest.approx(120.0)
    assert 3.0 <= session.t[-1] <= 10.0  # "a few seconds"
    assert COMMITTED.stat().st_size + (DATA / 'trial5.truth.json').stat().st_size < 1_000_000
    # Units: metres, Z-up. At t = 0 the board marker sits at its configured 0.10 m height
    # at the origin, the toe markers 0.30 m ahead and behind (noise 0.5 mm; 5 sigma = 2.5 mm).
    first = session.markers[0]
    assert np.allclose(first, [[0, 0, 0.10], [0.30, 0, 0.18], [-0.30, 0, 0.18]], atol=2.5e-3)
    truth = json.loads((DATA / 'trial5.truth.json').read_text())
    residual = session.marker('board')[:, :2] - np.column_stack(
        [truth['series']['x_m'], truth['series']['y_m']])
    assert np.abs(residual).max() < 2.5e-3  # the noise, 5 sigma: truth and session agree
    assert session.has_force
