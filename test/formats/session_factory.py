"""Small synthetic sessions shared by the format tests (no simulator needed).

A plain module (not conftest.py: that name is taken by test/conftest.py on sys.path)."""
from __future__ import annotations

import numpy as np
import pytest

from skate_ros.core.interfaces import Session

RATE_HZ = 120.0
LABELS = ('board', 'front', 'rear')


def make_session(n: int = 240, first_frame: int = 1000, seed: int = 7,
                 with_force: bool = True) -> Session:
    """A board moving along x with a 2.9 Hz sway, markers 0.3 m fore and aft, some occlusions."""
    rng = np.random.default_rng(seed)
    frames = first_frame + np.arange(n)
    t = (frames - first_frame) / RATE_HZ
    centre = np.stack([1.5 * t, 0.05 * np.sin(2 * np.pi * 2.9 * t), np.full(n, 0.08)], axis=1)
    centre += rng.normal(0.0, 1e-3, centre.shape)
    markers = np.stack([centre, centre + [0.3, 0.0, 0.02], centre - [0.3, 0.0, -0.02]], axis=1)
    # occlusions: a few random marker-frames plus one frame with every marker hidden
    hidden = rng.random((n, 3)) < 0.05
    hidden[n // 2, :] = True
    markers[hidden] = np.nan
    force = 30.0 * np.sin(2 * np.pi * 2.9 * t + 1.0) if with_force else np.full(n, np.nan)
    if with_force:
        force[rng.random(n) < 0.03] = np.nan
    return Session(RATE_HZ, LABELS, t, frames, markers, force, 'FN', {})




def assert_same_session(a: Session, b: Session, pos_atol: float = 0.0, t_atol: float = 0.0,
                        force_atol: float = 0.0) -> None:
    """Same labels, rate, frames, NaN pattern; values within the given tolerances."""
    assert b.labels == a.labels
    assert b.rate_hz == pytest.approx(a.rate_hz, rel=1e-12)
    assert b.force_label == a.force_label
    np.testing.assert_array_equal(b.frame_numbers, a.frame_numbers)
    np.testing.assert_array_equal(np.isnan(b.markers), np.isnan(a.markers))
    np.testing.assert_allclose(b.markers, a.markers, rtol=0, atol=pos_atol, equal_nan=True)
    np.testing.assert_allclose(b.t, a.t, rtol=0, atol=t_atol)
    np.testing.assert_array_equal(np.isnan(b.force_n), np.isnan(a.force_n))
    np.testing.assert_allclose(b.force_n, a.force_n, rtol=0, atol=force_atol, equal_nan=True)
