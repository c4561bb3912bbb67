"""Poles of linear time-invariant models and the speeds at which they cross into instability.

Two routes to the same poles:

- second-order matrix form ``M q'' + C q' + K q = 0``: the state-space companion matrix
  ``[[0, I], [-M^-1 K, -M^-1 C]]`` and its eigenvalues (:func:`second_order_poles`);
- a characteristic polynomial (highest power first) and its roots (:func:`polynomial_poles`),
  with :func:`second_order_charpoly` giving ``det(M s^2 + C s + K)`` as such a polynomial.

:class:`PoleMargin` summarises a pole set; :func:`critical_speeds` finds where a margin
function of speed changes sign (a grid scan for brackets, then Brent's method in each).
"""
from __future__ import annotations

import cmath
import dataclasses
import math
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from skate_ros.core.errors import DataError

__all__ = ['PoleMargin', 'companion_matrix', 'second_order_poles', 'state_space_poles',
           'polynomial_poles', 'polymatrix_det', 'second_order_charpoly', 'critical_speeds']


@dataclasses.dataclass(frozen=True)
class PoleMargin:
    """A set of poles and the numbers that say how close it is to instability.

    Attributes:
        poles: complex array (1/s), sorted by real part, largest first (read-only).
        margin: largest real part (1/s); > 0 means an unstable mode.
        least_damped_ratio: smallest damping ratio ``-Re(s)/|s|`` over the poles (1 for a
            stable real pole, -1 for an unstable one, 0 for a pole at the origin or on the
            imaginary axis).
        least_damped_frequency_rad_s: oscillation frequency ``|Im(s)|`` of that pole (rad/s).
    """

    poles: np.ndarray
    margin: float
    least_damped_ratio: float
    least_damped_frequency_rad_s: float

    @classmethod
    def from_poles(cls, poles: Sequence[complex] | np.ndarray) -> PoleMargin:
        """Summarise ``poles``.

        Raises:
            DataError: no poles, or a pole that is not finite.
        """
        s = np.asarray(poles, dtype=complex).ravel()
        if s.size == 0:
            raise DataError('pole set is empty')
        if not np.all(np.isfinite(s)):
            raise DataError(f'pole set holds non-finite values: {s}')
        # lexsort keys: last is primary -> real part descending, then imaginary part descending
        s = s[np.lexsort((-s.imag, -s.real))]
        s.setflags(write=False)
        modulus = np.abs(s)
        # a pole at the origin has no damping ratio of its own; count it as undamped (0)
        zeta = -s.real / np.where(modulus > 0.0, modulus, 1.0)
        i = int(np.argmin(zeta))
        # + 0.0 turns a -0.0 margin (round-off on the imaginary axis) into 0.0
        return cls(s, float(s.real.max()) + 0.0, float(zeta[i]) + 0.0, float(abs(s[i].imag)))

    @property
    def least_damped_frequency_hz(self) -> float:
        """Oscillation frequency of the least damped pole (Hz)."""
        return self.least_damped_frequency_rad_s / (2.0 * math.pi)

    def is_stable(self, tol: float = 0.0) -> bool:
        """True when every pole has real part below ``-tol`` (1/s)."""
        return self.margin < -tol

    def pairs(self) -> list[list[float]]:
        """The poles as ``[re, im]`` pairs (JSON-friendly)."""
        return [[float(p.real), float(p.imag)] for p in self.poles]


def _matrix(name: str, value, n: int | None = None) -> np.ndarray:
    arr = value if isinstance(value, np.ndarray) and value.dtype == float else \
        np.asarray(value, dtype=float)
    if arr.ndim < 2:
        arr = arr.reshape(1, 1) if arr.size == 1 else arr
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise DataError(f'{name} must be a square matrix, got shape {arr.shape}')
    if n is not None and arr.shape[0] != n:
        raise DataError(f'{name} must be {n}x{n} like M, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise DataError(f'{name} holds non-finite entries: {arr.tolist()}')
    return arr


def companion_matrix(M, C, K) -> np.ndarray:
    """State matrix ``A`` of ``M q'' + C q' + K q = 0`` for the state ``[q, q']``.

    Raises:
        DataError: shapes disagree, entries are not finite, or ``M`` is singular.
    """
    M = _matrix('M', M)
    n = M.shape[0]
    C = _matrix('C', C, n)
    K = _matrix('K', K, n)
    try:
        lower = np.linalg.solve(M, np.concatenate([K, C], axis=1))
    except np.linalg.LinAlgError:
        raise DataError(f'mass matrix M is singular: {M.tolist()}') from None
    if not np.all(np.isfinite(lower)):
        raise DataError(f'mass matrix M is singular: {M.tolist()}')
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :] = -lower
    return a


def state_space_poles(A) -> PoleMargin:
    """Eigenvalues of a square state matrix ``A``."""
    return PoleMargin.from_poles(np.linalg.eigvals(_matrix('A', A)))


def second_order_poles(M, C, K) -> PoleMargin:
    """Poles of ``M q'' + C q' + K q = 0`` (eigenvalues of :func:`companion_matrix`)."""
    return PoleMargin.from_poles(np.linalg.eigvals(companion_matrix(M, C, K)))


def polynomial_poles(coefficients: Sequence[float]) -> PoleMargin:
    """Roots of a characteristic polynomial, coefficients highest power first.

    ``numpy.roots`` (companion-matrix eigenvalues); a quadratic uses the closed form, which
    is exact to round-off and about ten times faster.

    Raises:
        DataError: fewer than two coefficients, non-finite ones, or a zero leading one (the
            degree, hence the number of modes, would silently drop).
    """
    c = np.asarray(coefficients, dtype=float).ravel()
    if c.size < 2:
        raise DataError(f'characteristic polynomial needs degree >= 1, got {c.tolist()}')
    if not np.all(np.isfinite(c)):
        raise DataError(f'characteristic polynomial has non-finite coefficients: {c.tolist()}')
    if c[0] == 0.0:
        raise DataError(f'characteristic polynomial has a zero leading coefficient: {c.tolist()}')
    if c.size == 3:
        # quadratic: closed form, with the root of larger modulus first (no cancellation)
        a, b, q = c
        disc = cmath.sqrt(b * b - 4.0 * a * q)
        big = -(b + (disc if b >= 0 else -disc)) / 2.0
        if big == 0:
            return PoleMargin.from_poles([0j, 0j])
        return PoleMargin.from_poles([big / a, q / big])
    return PoleMargin.from_poles(np.roots(c))


def polymatrix_det(P: Sequence[Sequence[Sequence[float]]]) -> np.ndarray:
    """Determinant of a square matrix of polynomials (each highest power first).

    Laplace expansion along the first row; meant for the small (2x2, 3x3) systems here.
    """
    n = len(P)
    if any(len(row) != n for row in P):
        raise DataError(f'polynomial matrix must be square, got rows of {[len(r) for r in P]}')
    if n == 1:
        return np.atleast_1d(np.asarray(P[0][0], dtype=float))
    total = np.zeros(1)
    for j in range(n):
        minor = [[P[i][k] for k in range(n) if k != j] for i in range(1, n)]
        term = np.polymul(P[0][j], polymatrix_det(minor))
        total = np.polyadd(total, term if j % 2 == 0 else -term)
    return total


def second_order_charpoly(M, C, K) -> np.ndarray:
    """Coefficients (highest power first) of ``det(M s^2 + C s + K)``, degree ``2n``."""
    M = _matrix('M', M)
    n = M.shape[0]
    C = _matrix('C', C, n)
    K = _matrix('K', K, n)
    P = [[[M[i, j], C[i, j], K[i, j]] for j in range(n)] for i in range(n)]
    coeffs = polymatrix_det(P)
    # np.polyadd trims leading zeros; pad back to degree 2n so callers see the full degree
    return np.concatenate([np.zeros(2 * n + 1 - coeffs.size), coeffs])


def critical_speeds(margin: Callable[[float], float], u_min: float, u_max: float, step: float,
                    *, direction: int = 0, xtol: float = 1e-13) -> list[float]:
    """Speeds in ``[u_min, u_max]`` where ``margin(u)`` changes sign.

    The interval is scanned on a grid of spacing ``step`` (about) for sign changes; each bracket
    is refined with Brent's method. Grid points where ``margin`` is not finite (e.g. a mode
    that does not exist there) never form a bracket. A crossing narrower than ``step`` can be
    missed, so choose ``step`` below the spacing of neighbouring crossings.

    Args:
        margin: a function of speed (m/s), e.g. the largest real part of the poles.
        u_min, u_max, step: scan range and grid spacing (m/s).
        direction: +1 keeps only crossings from negative to positive (onset of instability),
            -1 only positive to negative, 0 both.
        xtol: absolute tolerance on each speed (m/s).

    Raises:
        DataError: a bad range or step.
    """
    if not all(math.isfinite(v) for v in (u_min, u_max, step)) or step <= 0 or u_max <= u_min:
        raise DataError(f'bad speed scan: u_min={u_min}, u_max={u_max}, step={step}')
    n = max(2, int(math.ceil((u_max - u_min) / step)) + 1)
    grid = np.linspace(u_min, u_max, n)
    values = [float(margin(float(u))) for u in grid]
    found = []
    for (u0, m0), (u1, m1) in zip(zip(grid, values), zip(grid[1:], values[1:])):
        if not (math.isfinite(m0) and math.isfinite(m1)):
            continue
        # a zero at a grid point belongs to the bracket it ends, so it is counted once
        rising, falling = m0 < 0.0 <= m1, m0 > 0.0 >= m1
        if (rising and direction >= 0) or (falling and direction <= 0):
            found.append(float(brentq(margin, u0, u1, xtol=xtol, rtol=4 * np.finfo(float).eps)))
    return found
