"""The frame gate counts and screens what real mocap streams contain."""
from __future__ import annotations

import numpy as np

from skate_ros.core.estimation.frame_gate import DROP, PASS, RESTART, FrameGate
from skate_ros.core.interfaces import MarkerFrame

LABELS = ('board', 'front', 'rear')


def frame(n, t=None, pos=None):
    return MarkerFrame(n, n / 120 if t is None else t, LABELS,
                       np.zeros((3, 3)) if pos is None else np.array(pos, float))


def test_gaps_duplicates_late_frames_and_loops_are_told_apart():
    gate = FrameGate(restart_after_frames=60)
    verdicts = [gate.screen(frame(n)) for n in (100, 101, 102, 105, 105, 104, 106, 0, 1)]
    assert verdicts == [PASS, PASS, PASS, PASS, DROP, DROP, PASS, RESTART, PASS]
    s = gate.stats
    assert (s.dropped_frames, s.duplicates, s.out_of_order, s.restarts) == (2, 1, 1, 1)


def test_time_going_backwards_with_rising_frame_numbers_restarts():
    gate = FrameGate(restart_after_frames=60)
    assert gate.screen(frame(10, t=5.0)) == PASS
    assert gate.screen(frame(11, t=1.0)) == RESTART


def test_nonfinite_and_partial_rows_become_occlusions():
    gate = FrameGate(restart_after_frames=60)
    f = frame(0, pos=[[0, 0, 0], [np.inf, 0, 0], [np.nan, 1, 1]])
    assert gate.screen(f) == PASS
    assert np.all(np.isnan(f.positions[1:])) and np.all(f.positions[0] == 0)
    assert gate.stats.occlusions == {'front': 1, 'rear': 1}
    assert gate.stats.nonfinite_markers == 2


def test_a_step_back_of_exactly_restart_after_frames_restarts_one_less_is_late():
    # the boundary: restart_after_frames behind the last frame is a restart, closer is late
    late = FrameGate(restart_after_frames=60)
    assert late.screen(frame(200)) == PASS
    assert late.screen(frame(141)) == DROP          # 59 behind: a late frame
    assert (late.stats.out_of_order, late.stats.restarts) == (1, 0)
    loop = FrameGate(restart_after_frames=60)
    assert loop.screen(frame(200)) == PASS
    assert loop.screen(frame(140)) == RESTART       # 60 behind: the stream started over
    assert (loop.stats.out_of_order, loop.stats.restarts) == (0, 1)


def test_every_count_adds_up_over_a_stream_with_each_fault_twice():
    gate = FrameGate(restart_after_frames=60)
    occluded = [[0, 0, 0], [np.nan] * 3, [0, 0, 0]]       # an ordinary occlusion: no fault
    half = [[0, 0, 0], [0, 0, 0], [np.inf, np.nan, 0]]   # a non-finite marker
    stream = [frame(100), frame(101, pos=occluded), frame(103), frame(103),
              frame(106, pos=half), frame(106), frame(105), frame(104), frame(107, pos=occluded),
              frame(0), frame(1, pos=half), frame(2, t=0.0), frame(3)]
    verdicts = [gate.screen(f) for f in stream]
    assert verdicts == [PASS, PASS, PASS, DROP, PASS, DROP, DROP, DROP, PASS, RESTART, PASS,
                        RESTART, PASS]
    assert gate.stats.as_dict() == {
        'frames': 13, 'passed': 9, 'dropped_frames': 1 + 2, 'duplicates': 2, 'out_of_order': 2,
        'restarts': 2, 'nonfinite_markers': 2, 'occluded_front': 2, 'occluded_rear': 2}


def test_a_frame_with_the_same_stamp_as_the_last_passes():
    # a source whose clock ticks coarser than its frames: time did not go backwards
    gate = FrameGate(restart_after_frames=60)
    assert gate.screen(frame(5, t=1.0)) == PASS
    assert gate.screen(frame(6, t=1.0)) == PASS
    assert gate.stats.restarts == 0
