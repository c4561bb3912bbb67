"""ForcePairing: each frame goes out once, with the F_N of its stamp when there is one."""
from __future__ import annotations

import math

import numpy as np

from skate_ros.core.estimation.pairing import ForcePairing
from skate_ros.core.interfaces import MarkerFrame

LABELS = ('board', 'front', 'rear')


def frame(k: int) -> MarkerFrame:
    return MarkerFrame(k, k / 120.0, LABELS, np.zeros((3, 3)))


def test_force_first_pairs_at_once():
    p = ForcePairing(1.0, 16)
    assert p.add_force(10, 5.0, now_s=0.0) == []
    out = p.add_frame(frame(1), 10, now_s=0.001)
    assert [f.force_n for f in out] == [5.0]


def test_markers_first_wait_for_their_force():
    p = ForcePairing(1.0, 16)
    p.add_force(5, 1.0, now_s=0.0)                # a force channel exists
    assert p.add_frame(frame(1), 10, now_s=0.01) == []
    out = p.add_force(10, 7.0, now_s=0.011)
    assert len(out) == 1 and out[0].force_n == 7.0 and p.force_missing == 0


def test_a_missing_force_releases_the_frame_at_the_next_one_counted():
    p = ForcePairing(1.0, 16)
    p.add_force(5, 1.0, now_s=0.0)
    assert p.add_frame(frame(1), 10, now_s=0.01) == []
    p.add_force(20, 3.0, now_s=0.015)
    out = p.add_frame(frame(2), 20, now_s=0.02)
    assert [f.frame_number for f in out] == [1, 2]
    assert math.isnan(out[0].force_n) and out[1].force_n == 3.0
    assert p.force_missing == 1


def test_without_a_force_channel_frames_never_wait():
    p = ForcePairing(1.0, 16)
    for k in range(5):
        out = p.add_frame(frame(k), k, now_s=2.0 + k)
        assert len(out) == 1 and math.isnan(out[0].force_n)
    assert p.force_missing == 0


def test_force_samples_are_held_a_bounded_number_of_frames():
    p = ForcePairing(1.0, 4)
    for k in range(10):
        p.add_force(k, float(k), now_s=0.0)
    assert list(p.forces) == [6, 7, 8, 9]
