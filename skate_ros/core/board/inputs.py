"""Ito's sinusoidal inputs (eqs. 1-4) with the fade-out of a rider who lets go.

:class:`ReleasedSineInputs` is :class:`~skate_ros.core.board.caster.SineInputs` times
:func:`release_envelope`: 1 before ``release_s``, a raised cosine down to 0 over ``ramp_s``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skate_ros.core.board.caster import InputSample, SineInputs
from skate_ros.core.params import spec


def release_envelope(t, release_s: float, ramp_s: float):
    """The inputs' amplitude when the rider lets go: 1 before ``release_s``, a raised cosine
    down to 0 over ``ramp_s``, 0 after. Returns ``(g, dg/dt)`` (arrays like ``t``; floats for a
    scalar ``t``)."""
    ramp = max(ramp_s, 1e-9)
    if np.ndim(t) == 0:  # the forward simulation's scalar steps: plain floats are 10x faster
        if not math.isfinite(release_s):
            return 1.0, 0.0
        x = min(max((float(t) - release_s) / ramp, 0.0), 1.0)
        dg = -0.5 * math.pi / ramp * math.sin(math.pi * x) if 0.0 < x < 1.0 else 0.0
        return 0.5 * (1.0 + math.cos(math.pi * x)), dg
    t = np.asarray(t, dtype=float)
    if not math.isfinite(release_s):
        return np.ones_like(t), np.zeros_like(t)
    x = np.clip((t - release_s) / ramp, 0.0, 1.0)
    inside = (x > 0.0) & (x < 1.0)
    g = 0.5 * (1.0 + np.cos(np.pi * x))
    dg = np.where(inside, -0.5 * np.pi / ramp * np.sin(np.pi * x), 0.0)
    return g, dg


@dataclass(frozen=True)
class ReleasedSineInputs(SineInputs):
    """Ito's sinusoids (eqs. 1-4), all four multiplied by :func:`release_envelope`: a rider who
    lets go at ``release_s`` (casters return straight, F_N and T fade out over ``ramp_s``) and
    lets the board coast. ``release_s = inf`` is Ito's inputs unchanged."""

    release_s: float = field(default=math.inf, metadata=spec('s', 'any'))
    ramp_s: float = field(default=0.0, metadata=spec('s', 'nonnegative'))

    def envelope(self, t):
        return release_envelope(t, self.release_s, self.ramp_s)

    def __call__(self, t):
        out = super().__call__(t)
        if not math.isfinite(self.release_s):
            return out
        g, dg = self.envelope(t)
        return InputSample(alpha1=out.alpha1 * g, alpha2=out.alpha2 * g,
                           dalpha1=out.dalpha1 * g + out.alpha1 * dg,
                           dalpha2=out.dalpha2 * g + out.alpha2 * dg,
                           force=out.force * g, torque=out.torque * g)
