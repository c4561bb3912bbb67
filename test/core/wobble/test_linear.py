"""Generic pole tools against the Whipple bicycle benchmark (Meijaard et al. 2007) and by hand."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.errors import DataError
from skate_ros.core.wobble.linear import PoleMargin, companion_matrix, critical_speeds, \
    polynomial_poles, polymatrix_det, second_order_charpoly, second_order_poles, \
    state_space_poles

# MODEL.md section 3 (Meijaard et al. 2007, Table 2 values to 14 digits)
G = 9.81
M = np.array([[80.81722, 2.31941332208709], [2.31941332208709, 0.29784188199686]])
C1 = np.array([[0.0, 33.86641391492494], [-0.85035641456978, 1.68540397397560]])
K0 = np.array([[-80.95, -2.59951685249872], [-2.59951685249872, -0.80329488458618]])
K2 = np.array([[0.0, 76.59734589573222], [0.0, 2.65431523794604]])
EIG_5 = np.array([-14.07838969279820, -0.32286642900409,
                  -0.77534188219585 + 4.46486771378823j, -0.77534188219585 - 4.46486771378823j])
WEAVE, CAPSIZE = 4.29238253634111, 6.02426201538837
# The benchmark publishes 14 significant digits; 1e-10 leaves room for eigen-solver round-off
TOL = 1e-10


def by_imag(z) -> np.ndarray:
    """Sort by imaginary then real part: conjugates never swap on round-off in the real part."""
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.real, z.imag))]


def bicycle(v: float) -> PoleMargin:
    return second_order_poles(M, v * C1, G * K0 + v * v * K2)


def test_benchmark_eigenvalues_at_5_mps():
    got = by_imag(bicycle(5.0).poles)
    assert np.allclose(got, by_imag(EIG_5), rtol=0, atol=TOL)


def test_polynomial_route_equals_state_space_route():
    coeffs = second_order_charpoly(M, 5.0 * C1, G * K0 + 25.0 * K2)
    assert coeffs.shape == (5,)
    by_roots = by_imag(polynomial_poles(coeffs).poles)
    # np.roots on a quartic with coefficients ~1e3 loses a few digits more than eig
    assert np.allclose(by_roots, by_imag(EIG_5), rtol=0, atol=1e-9)


def test_weave_and_capsize_speeds():
    found = critical_speeds(lambda v: bicycle(v).margin, 0.5, 10.0, 0.1, xtol=1e-14)
    # in [0.5, 10] m/s the benchmark is stable only between weave and capsize speeds
    assert len(found) == 2
    assert found[0] == pytest.approx(WEAVE, abs=TOL)
    assert found[1] == pytest.approx(CAPSIZE, abs=TOL)
    rising = critical_speeds(lambda v: bicycle(v).margin, 0.5, 10.0, 0.1, direction=+1)
    falling = critical_speeds(lambda v: bicycle(v).margin, 0.5, 10.0, 0.1, direction=-1)
    assert rising == pytest.approx([CAPSIZE], abs=1e-9)
    assert falling == pytest.approx([WEAVE], abs=1e-9)


def test_margin_and_least_damped_mode():
    pm = bicycle(5.0)
    assert pm.margin == pytest.approx(-0.32286642900409, abs=TOL)
    assert pm.is_stable()
    # the weave pair has zeta = 0.775/|s| = 0.171, smaller than the real poles' 1
    zeta = 0.77534188219585 / abs(EIG_5[2])
    assert pm.least_damped_ratio == pytest.approx(zeta, abs=TOL)
    assert pm.least_damped_frequency_hz == pytest.approx(4.46486771378823 / (2 * math.pi),
                                                         abs=TOL)
    assert pm.poles.real[0] == pm.margin       # sorted, largest real part first
    assert pm.pairs()[0] == [pm.poles[0].real, pm.poles[0].imag]
    assert not bicycle(3.0).is_stable()


def test_harmonic_oscillator_by_hand():
    # m x'' + c x' + k x with m=2, c=0.4, k=8: s = -0.1 +/- j sqrt(4 - 0.01)
    pm = second_order_poles([[2.0]], [[0.4]], [[8.0]])
    assert np.allclose(by_imag(pm.poles), [-0.1 - 1j * math.sqrt(3.99),
                                                   -0.1 + 1j * math.sqrt(3.99)], atol=1e-14)
    assert pm.least_damped_ratio == pytest.approx(0.1 / 2.0, rel=1e-14)   # zeta = c/(2 sqrt(mk))
    quad = polynomial_poles([2.0, 0.4, 8.0])
    assert np.allclose(by_imag(quad.poles), by_imag(pm.poles), atol=1e-14)


def test_quadratic_closed_form_matches_numpy_roots():
    rng = np.random.default_rng(3)
    for coeffs in [*rng.normal(size=(50, 3)), [1.0, 1e8, 1.0], [1.0, 0.0, 4.0], [3.0, -1.0, 0.0]]:
        got = by_imag(polynomial_poles(coeffs).poles)
        want = by_imag(np.roots(coeffs))
        # relative to the root size; np.roots itself is only good to ~1e-12 here
        assert np.allclose(got, want, rtol=1e-9, atol=1e-12), coeffs
    # on the imaginary axis the closed form gives exactly zero real parts
    assert polynomial_poles([1.0, 0.0, 4.0]).margin == 0.0


def test_polymatrix_det_and_companion():
    P = [[[1.0, 0.0], [2.0]], [[3.0], [1.0, 1.0]]]   # [[s, 2], [3, s + 1]] -> s^2 + s - 6
    assert np.allclose(polymatrix_det(P), [1.0, 1.0, -6.0])
    A = companion_matrix(np.eye(2), np.zeros((2, 2)), np.diag([4.0, 9.0]))
    assert np.allclose(np.sort(np.abs(state_space_poles(A).poles.imag)), [2, 2, 3, 3])


@pytest.mark.parametrize('args, match', [
    (([[0.0]], [[1.0]], [[1.0]]), 'singular'),
    (([[1.0, 0.0], [0.0, 1.0]], [[1.0]], [[1.0]]), 'C must be 2x2'),
    (([[1.0]], [[math.nan]], [[1.0]]), 'non-finite'),
    (([[1.0, 2.0]], [[1.0]], [[1.0]]), 'square'),
])
def test_bad_matrices_raise(args, match):
    with pytest.raises(DataError, match=match):
        second_order_poles(*args)


def test_bad_polynomials_and_scans_raise():
    with pytest.raises(DataError, match='zero leading'):
        polynomial_poles([0.0, 1.0, 2.0])
    with pytest.raises(DataError, match='non-finite'):
        polynomial_poles([1.0, math.inf])
    with pytest.raises(DataError, match='degree'):
        polynomial_poles([1.0])
    with pytest.raises(DataError, match='bad speed scan'):
        critical_speeds(lambda v: v, 1.0, 0.0, 0.1)
    with pytest.raises(DataError, match='empty'):
        PoleMargin.from_poles([])


def test_scan_skips_brackets_with_missing_modes():
    # a margin that does not exist (-inf) below 1 m/s and crosses zero at 2 m/s
    margin = lambda v: -math.inf if v < 1.0 else v - 2.0   # noqa: E731
    assert critical_speeds(margin, 0.0, 3.0, 0.25) == pytest.approx([2.0], abs=1e-12)
    assert critical_speeds(lambda v: -1.0, 0.0, 3.0, 0.25) == []
