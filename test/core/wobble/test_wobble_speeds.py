"""Model 2's critical wobble speed at each somatosensory weight, by a second method.

The code's closed forms (``model2_matrices``) are hand-written; here ``M, C, K`` come from the
sympy derivation instead (energies -> Euler-Lagrange -> constraints -> linearisation), the
state matrix is assembled afresh, the wobble pole is taken as the least-damped pole oscillating
faster than ``wobble_f_min_hz``, and the onset is found by a plain grid scan and bisection
(no scipy root finder, no shared helper). The two must agree, and agree with the figures
docs/WOBBLE.md and the README print.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from skate_ros.core.wobble import wobble_derivation as wd
from skate_ros.core.wobble.wobble import RosatelloParams, model2_critical_wobble_speed

# W_s -> critical wobble speed (m/s) as docs/WOBBLE.md and the README print it (2 decimals)
PRINTED = {0.0: 4.73, 0.05: 6.13, 0.1: 7.86, 0.15: 10.32, 0.2: 14.77}


@pytest.fixture(scope='module')
def derived_numeric():
    prm = RosatelloParams.from_config()
    m, c, k = wd.derive_model2()
    names = [n for n in wd.SYMBOLS if n not in ('W_s', 'u')]
    values = {wd.SYMBOLS[n]: getattr(prm, n) for n in names}
    args = (wd.SYMBOLS['W_s'], wd.SYMBOLS['u'])
    fns = [sp.lambdify(args, mat.subs(values), 'numpy') for mat in (m, c, k)]
    return prm, fns


def _wobble_real_part(fns, f_min_hz: float, w_s: float, u: float) -> float:
    m, c, k = (np.array(f(w_s, u), dtype=float) for f in fns)
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-minv @ k, -minv @ c]])
    poles = np.linalg.eigvals(a)
    osc = poles[poles.imag >= 2 * math.pi * f_min_hz]
    return -math.inf if osc.size == 0 else float(osc.real.max())


def _onset_by_bisection(fns, f_min_hz: float, w_s: float, u_max: float = 20.0) -> float | None:
    grid = np.arange(0.1, u_max + 1e-9, 0.1)
    margins = [_wobble_real_part(fns, f_min_hz, w_s, u) for u in grid]
    for lo, hi, m_lo, m_hi in zip(grid[:-1], grid[1:], margins[:-1], margins[1:]):
        if m_lo <= 0.0 < m_hi:
            for _ in range(60):       # 0.1 m/s / 2^60: far below the 1e-6 compared
                mid = 0.5 * (lo + hi)
                if _wobble_real_part(fns, f_min_hz, w_s, mid) > 0.0:
                    hi = mid
                else:
                    lo = mid
            return 0.5 * (lo + hi)
    return None


@pytest.mark.parametrize('w_s', sorted(PRINTED))
def test_critical_wobble_speed_by_a_second_method(derived_numeric, w_s):
    prm, fns = derived_numeric
    independent = _onset_by_bisection(fns, prm.wobble_f_min_hz, w_s)
    assert independent is not None
    code = model2_critical_wobble_speed(prm.with_overrides(W_s=w_s))
    # both are roots of the same real part to ~1e-9 m/s (Brent's xtol there, 60 halvings
    # here); the derivation and the closed forms agree to round-off, so 1e-6 m/s is loose
    assert code == pytest.approx(independent, abs=1e-6)
    assert independent == pytest.approx(PRINTED[w_s], abs=5e-3)   # as printed, 2 decimals


def test_no_wobble_above_the_somatosensory_threshold(derived_numeric):
    prm, fns = derived_numeric
    # the paper: no wobble for W_s > 0.3, at any speed it plots (up to 20 m/s, 72 km/h)
    assert _onset_by_bisection(fns, prm.wobble_f_min_hz, 0.35) is None
    assert model2_critical_wobble_speed(prm.with_overrides(W_s=0.35)) is None
