"""Screening a stream of mocap frames before anything uses them.

Counts what real streams contain (dropped frames from frame-number gaps, duplicates, frames out
of order, time going backwards as when a recorded file loops, occluded and non-finite markers)
and decides per frame: pass, drop, or restart (time went backwards by more than a frame: the
downstream filters must start over rather than integrate backwards).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skate_ros.core.interfaces import MarkerFrame

PASS, DROP, RESTART = 'pass', 'drop', 'restart'


@dataclass
class GateStats:
    frames: int = 0
    passed: int = 0
    dropped_frames: int = 0        # missing frame numbers (gaps in the sequence)
    duplicates: int = 0
    out_of_order: int = 0
    restarts: int = 0              # time/frame number jumped backwards by more than a frame
    nonfinite_markers: int = 0     # inf or partial-NaN coordinates, treated as occluded
    occlusions: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k != 'occlusions'}
        out.update({f'occluded_{k}': v for k, v in self.occlusions.items()})
        return out


class FrameGate:
    """Stateful screen of MarkerFrames in arrival order.

    Args:
        restart_after_frames: a frame number this far *behind* the last one means the stream
            restarted (a loop, a new take); smaller steps back are late frames, dropped.
    """

    def __init__(self, restart_after_frames: int):
        self.restart_after_frames = restart_after_frames
        self.stats = GateStats()
        self._last: MarkerFrame | None = None

    def screen(self, frame: MarkerFrame) -> str:
        """PASS, DROP or RESTART for ``frame``; cleans non-finite markers to NaN in place."""
        s = self.stats
        s.frames += 1
        pos = frame.positions
        finite_rows = np.isfinite(pos).all(axis=1)
        if not finite_rows.all():   # (the usual frame, every marker seen, skips this)
            bad_rows = ~finite_rows
            partial = bad_rows & ~np.isnan(pos).all(axis=1)
            if partial.any():
                s.nonfinite_markers += int(partial.sum())
            pos[bad_rows] = np.nan  # an inf or half-NaN row is no measurement
            for label, hidden in zip(frame.labels, bad_rows.tolist()):
                if hidden:
                    s.occlusions[label] = s.occlusions.get(label, 0) + 1
        last = self._last
        verdict = PASS
        if last is not None:
            step = frame.frame_number - last.frame_number
            if step == 0:
                s.duplicates += 1
                return DROP
            if -self.restart_after_frames < step < 0:
                s.out_of_order += 1  # a late frame: its successors were already used
                return DROP
            if step < 0 or frame.stamp_s < last.stamp_s:
                s.restarts += 1      # a looped file, a new take, a server restart
                verdict = RESTART
            elif step > 1:
                s.dropped_frames += step - 1
        self._last = frame
        s.passed += 1
        return verdict
