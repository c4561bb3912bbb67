"""A :class:`Session` as a documented CSV file.

Line 1: ``# skate_ros session v1, rate_hz=120, units=m, force_label=FN`` (``units`` m, cm or mm
for the positions; the force is in N and ``t_s`` in s either way). Line 2: the columns
``t_s,frame,<label>_x,<label>_y,<label>_z,...[,<force_label>]``. One row per frame; an empty or
``nan`` cell is a missing value (any missing coordinate makes the marker occluded). Further
lines starting with ``#`` and blank lines are ignored.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from .settings import CsvParams, csv_params

MAGIC = '# skate_ros session v1'
UNITS_TO_M = {'m': 1.0, 'cm': 1e-2, 'mm': 1e-3}
AXES = ('x', 'y', 'z')
FRAME_MAX = 2**63 - 1  # frame numbers are held as int64


def write_csv(session: Session, path: str | Path, units: str = 'm',
              params: CsvParams | None = None) -> None:
    """Write ``session`` to ``path`` with positions in ``units`` (m, cm or mm).

    Raises:
        FormatError: unknown units, or the file cannot be written.
    """
    params = params or csv_params()
    if units not in UNITS_TO_M:
        raise FormatError(f'CSV units {units!r} unknown (expected one of {sorted(UNITS_TO_M)})')
    digits = params.float_digits
    scale = 1.0 / UNITS_TO_M[units]

    def cell(v: float) -> str:
        return '' if math.isnan(v) else f'{v:.{digits}g}'

    cols = ['t_s', 'frame'] + [f'{lab}_{a}' for lab in session.labels for a in AXES]
    cols.append(session.force_label)
    lines = [f'{MAGIC}, rate_hz={session.rate_hz!r}, units={units}, '
             f'force_label={session.force_label}', ','.join(cols)]
    for i in range(len(session)):
        row = [cell(float(session.t[i])), str(int(session.frame_numbers[i]))]
        row += [cell(float(v) * scale) for v in session.markers[i].reshape(-1)]
        row.append(cell(float(session.force_n[i])))
        lines.append(','.join(row))
    try:
        Path(path).write_text('\n'.join(lines) + '\n', encoding='utf-8')
    except OSError as exc:
        raise FormatError(f'{path}: cannot write CSV: {exc}') from None


def _header(path: Path, line: str) -> dict[str, str]:
    if not line.startswith(MAGIC):
        raise FormatError(f'{path}:1: not a skate_ros session CSV (expected {MAGIC!r})')
    out = {}
    for part in line[len(MAGIC):].split(','):
        part = part.strip()
        if not part:
            continue
        key, sep, value = part.partition('=')
        if not sep:
            raise FormatError(f'{path}:1: header item {part!r} is not key=value')
        out[key.strip()] = value.strip()
    return out


def _number(path: Path, lineno: int, column: str, text: str) -> float:
    text = text.strip()
    if text == '' or text.lower() == 'nan':
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise FormatError(f'{path}:{lineno}: column {column!r}: {text!r} is not a number') \
            from None
    if not math.isfinite(value):
        raise FormatError(f'{path}:{lineno}: column {column!r}: {text!r} is not finite')
    return value


def read_csv(path: str | Path, labels: Sequence[str] | None = None,
             force_label: str | None = None) -> Session:
    """Read a session CSV; ``labels`` selects and orders markers (default all in the file).

    Raises:
        FormatError: bad header, unknown units, a label missing (named), or a malformed row
        (with its line number).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f'{path}: cannot read CSV: {exc}') from None
    lines = text.splitlines()
    if not lines:
        raise FormatError(f'{path}: empty file')
    head = _header(path, lines[0])
    if 'rate_hz' not in head:
        raise FormatError(f'{path}:1: header has no rate_hz')
    rate = _number(path, 1, 'rate_hz', head['rate_hz'])
    if not rate > 0:
        raise FormatError(f'{path}:1: rate_hz {head["rate_hz"]!r} is not a positive number')
    units = head.get('units', 'm')
    if units not in UNITS_TO_M:
        raise FormatError(f'{path}:1: units {units!r} unknown (expected one of '
                          f'{sorted(UNITS_TO_M)})')
    body = [(i + 1, ln) for i, ln in enumerate(lines[1:], start=1)
            if ln.strip() and not ln.lstrip().startswith('#')]
    if not body:
        raise FormatError(f'{path}: no column line')
    col_line, col_text = body[0]
    cols = [c.strip() for c in col_text.split(',')]
    if cols[:2] != ['t_s', 'frame']:
        raise FormatError(f'{path}:{col_line}: columns must start with t_s,frame, got {cols[:2]}')
    file_labels = []
    for c in cols[2:]:
        lab, _, axis = c.rpartition('_')
        if axis in AXES and lab and lab not in file_labels:
            file_labels.append(lab)
    for lab in file_labels:
        for a in AXES:
            if f'{lab}_{a}' not in cols:
                raise FormatError(f'{path}:{col_line}: column {lab}_{a} missing')
    fl = force_label or head.get('force_label', 'FN')
    want = tuple(labels) if labels is not None else tuple(file_labels)
    missing = [x for x in want if x not in file_labels]
    if missing:
        raise FormatError(f'{path}: marker label(s) {missing} not in the columns {file_labels}')
    index = {c: j for j, c in enumerate(cols)}
    if len(index) != len(cols):
        raise FormatError(f'{path}:{col_line}: repeated column name')
    if force_label is not None and force_label not in index:
        raise FormatError(f'{path}:{col_line}: no force column {force_label!r}')

    n = len(body) - 1
    t = np.empty(n)
    frames = np.empty(n, dtype=np.int64)
    markers = np.empty((n, len(want), 3))
    force = np.full(n, np.nan)
    scale = UNITS_TO_M[units]
    for r, (lineno, ln) in enumerate(body[1:]):
        cells = ln.split(',')
        if len(cells) != len(cols):
            raise FormatError(f'{path}:{lineno}: {len(cells)} cells, expected {len(cols)}')
        t[r] = _number(path, lineno, 't_s', cells[0])
        if math.isnan(t[r]):
            raise FormatError(f'{path}:{lineno}: t_s is empty')
        try:
            frame = int(cells[1].strip())
        except ValueError:
            raise FormatError(f'{path}:{lineno}: frame {cells[1]!r} is not an integer') from None
        if not 0 <= frame <= FRAME_MAX:
            raise FormatError(f'{path}:{lineno}: frame {frame} is outside 0 .. {FRAME_MAX}')
        frames[r] = frame
        for k, lab in enumerate(want):
            for a, axis in enumerate(AXES):
                name = f'{lab}_{axis}'
                markers[r, k, a] = _number(path, lineno, name, cells[index[name]]) * scale
        if fl in index:
            force[r] = _number(path, lineno, fl, cells[index[fl]])
    markers[np.isnan(markers).any(axis=2)] = np.nan
    meta = {'source': str(path), 'format': 'csv', 'units_read': units}
    return Session(rate, want, t, frames, markers, force, fl, meta)
