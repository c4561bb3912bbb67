"""The one place the CLI writes JSON: never NaN or Infinity, which are not JSON.

A non-finite number becomes ``null``, and the document (when it is a mapping) lists where and
what it was under ``"non_finite"``, e.g. ``{"sigma.f_hz": "nan"}``, so a reader can tell a value
that was not computed from one that is missing.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

NON_FINITE_KEY = 'non_finite'


def _clean(value: Any, where: str, found: dict[str, str]) -> Any:
    if isinstance(value, dict):
        return {str(k): _clean(v, f'{where}.{k}' if where else str(k), found)
                for k, v in value.items()}
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_clean(v, f'{where}[{i}]', found) for i, v in enumerate(value)]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if math.isfinite(x):
            return x
        found[where or '.'] = repr(x)
        return None
    return value


def dumps(doc: Any, indent: int | None = 1) -> str:
    """``doc`` as strict JSON (non-finite numbers -> null, listed under ``non_finite``)."""
    found: dict[str, str] = {}
    clean = _clean(doc, '', found)
    if found and isinstance(clean, dict):
        clean[NON_FINITE_KEY] = found
    return json.dumps(clean, indent=indent, allow_nan=False)


def print_json(doc: Any, indent: int | None = 1) -> None:
    print(dumps(doc, indent))


def write_json(path: str | Path, doc: Any, indent: int | None = 1) -> None:
    Path(path).write_text(dumps(doc, indent) + '\n', encoding='utf-8')
