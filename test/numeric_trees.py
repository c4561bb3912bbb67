"""Compare computed results whose floats may differ in their last bits from machine to machine.

numpy and numba pick their SIMD kernels by CPU (AVX2 or AVX-512, with or without FMA), so a
computed double is not bit-identical on every x86_64 machine. :func:`assert_trees_close` holds
everything that is exact (structure, keys, lengths, strings, integers, booleans, None) exactly
and floats to a relative tolerance the caller states and justifies.
"""
from __future__ import annotations

from typing import Any

import numpy as np


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_))


def _is_float(x: Any) -> bool:
    return isinstance(x, (float, np.floating))


def assert_arrays_close(actual: Any, expected: Any, rel: float, where: str = '$') -> None:
    """Same shape and the same non-finite entries (NaN, +-inf) at the same places; the finite
    ones within ``rel * max|expected|``: a series is held to its own size, so a sample that
    crosses zero is not asked for a relative precision it cannot have."""
    a, e = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f'{where}: shape {a.shape}, expected {e.shape}'
    finite = np.isfinite(e)
    assert np.array_equal(np.isfinite(a), finite), f'{where}: non-finite entries moved'
    assert np.array_equal(a[~finite], e[~finite], equal_nan=True), \
        f'{where}: non-finite entries differ'
    scale = float(np.abs(e[finite]).max(initial=0.0))
    err = float(np.abs(a[finite] - e[finite]).max(initial=0.0))
    assert err <= rel * scale, \
        f'{where}: differs by {err:.3g}, more than {rel:g} of its scale {scale:.3g}'


def assert_trees_close(actual: Any, expected: Any, rel: float, where: str = '$') -> None:
    """``actual`` is ``expected`` (dicts, lists, tuples, numpy arrays and scalars, nested):
    the same keys in the same order, lengths, strings, integers, booleans and None exactly;
    a list of numbers or a float array as one series (:func:`assert_arrays_close`, its integer
    entries exactly); a lone float within ``rel`` of itself."""
    if isinstance(expected, dict):
        assert isinstance(actual, dict), f'{where}: {type(actual).__name__}, expected a dict'
        assert list(actual) == list(expected), \
            f'{where}: keys {list(actual)}, expected {list(expected)}'
        for key, value in expected.items():
            assert_trees_close(actual[key], value, rel, f'{where}.{key}')
    elif isinstance(expected, np.ndarray):
        assert isinstance(actual, np.ndarray) and actual.dtype == expected.dtype, \
            f'{where}: {getattr(actual, "dtype", type(actual))}, expected {expected.dtype}'
        if np.issubdtype(expected.dtype, np.floating):
            assert_arrays_close(actual, expected, rel, where)
        else:
            assert np.array_equal(actual, expected), f'{where}: values differ'
    elif isinstance(expected, (list, tuple)):
        assert isinstance(actual, (list, tuple)) and len(actual) == len(expected), \
            f'{where}: {type(actual).__name__} of {len(actual)}, expected {len(expected)}'
        if expected and all(map(_is_number, expected)) and all(map(_is_number, actual)):
            kinds = [_is_float(v) for v in expected]
            assert [_is_float(v) for v in actual] == kinds, f'{where}: int/float kinds differ'
            ints = [i for i, k in enumerate(kinds) if not k]
            assert [actual[i] for i in ints] == [expected[i] for i in ints], \
                f'{where}: integer entries differ'
            assert_arrays_close(actual, expected, rel, where)
        else:
            for i, (a, e) in enumerate(zip(actual, expected)):
                assert_trees_close(a, e, rel, f'{where}[{i}]')
    elif _is_float(expected):
        assert _is_float(actual), f'{where}: {actual!r}, expected a float'
        assert_arrays_close([actual], [expected], rel, where)
    else:
        assert type(actual) is type(expected) and actual == expected, \
            f'{where}: {actual!r}, expected {expected!r}'
