"""Deterministic MarkerFrames for the NatNet tests."""
from __future__ import annotations

import numpy as np
from skate_ros.core.interfaces import MarkerFrame

LABELS = ('board', 'front', 'rear')


def make_frames(n: int = 40, first: int = 100, rate_hz: float = 120.0, occlude_every: int = 0,
                labels: tuple[str, ...] = LABELS) -> list[MarkerFrame]:
    """Board-like frames: markers 0.3 m apart moving along x, force a ramp; every
    ``occlude_every``-th frame hides the last marker (NaN row)."""
    frames = []
    for i in range(n):
        t = i / rate_hz
        pos = np.array([[0.5 * t, 0.01 * i, 0.02], [0.5 * t + 0.3, -0.1, 0.03],
                        [0.5 * t - 0.3, 0.1, 0.04]])[:len(labels)]
        if occlude_every and i % occlude_every == 0:
            pos[-1] = np.nan
        frames.append(MarkerFrame(first + i, t, labels, pos, 2.5 * i - 10.0))
    return frames


def float32_world(pos: np.ndarray) -> np.ndarray:
    """What a Z-up-metre position becomes after a float32 trip through a Y-up metre stream
    (the Y-up swap and sign flip are exact, so only the float32 rounding remains)."""
    return np.asarray(pos, dtype=np.float32).astype(float)

