"""A :class:`Session` as a C3D file (through ezc3d).

Writing: POINT:LABELS = the session labels, POINT:UNITS ``mm``, POINT:RATE; an occluded marker
is NaN with residual -1 (the C3D convention); the force is analog channel ``force_label``
(ANALOG:UNITS ``N``) at ``analog_ratio`` samples per frame (``config/formats.yaml``), each
frame's value repeated. C3D frames are contiguous: dropped frames (gaps in the frame numbers)
are written as occluded frames with no force. The header's first frame is a uint16, so the
first frame number is also kept exactly in SKATE_ROS:FIRST_FRAME as two float words
(``hi * 65536 + lo``, each exact in float32).

Reading: units from POINT:UNITS (mm, cm, m -> m), rate from POINT:RATE, frame numbers from
SKATE_ROS:FIRST_FRAME or else the header's first frame, ``t = (frame - first) / rate``; a
marker is occluded where its residual is negative or a coordinate NaN. The force is the first
analog sample of each frame.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from .settings import C3dParams, TopicsParams, c3d_params, topics_params

UNITS_TO_M = {'mm': 1e-3, 'cm': 1e-2, 'm': 1.0}
WRITE_UNITS = 'mm'
FORCE_UNITS = 'N'
_WORD = 65536
_HEADER_FRAME_MAX = 65535


def _ezc3d():
    try:
        import ezc3d
    except ImportError as exc:  # compiled wheel; say what is missing rather than crash later
        raise FormatError(f'C3D needs the ezc3d package ({exc})') from None
    return ezc3d


def write_c3d(session: Session, path: str | Path, params: C3dParams | None = None) -> None:
    """Write ``session`` to ``path`` (must end in ``.c3d``).

    Raises:
        FormatError: frame numbers not increasing, or the file cannot be written.
    """
    ezc3d = _ezc3d()
    params = params or c3d_params()
    path = Path(path)
    if path.suffix != '.c3d':
        raise FormatError(f'{path}: a C3D file name must end in .c3d')
    fn = session.frame_numbers
    if len(session) and (np.diff(fn) <= 0).any():
        raise FormatError(f'{path}: frame numbers must increase to be written as C3D frames')
    first = int(fn[0]) if len(session) else 0
    n = int(fn[-1]) - first + 1 if len(session) else 0
    slots = (fn - first).astype(np.int64)
    k = len(session.labels)
    scale = 1.0 / UNITS_TO_M[WRITE_UNITS]
    pts = np.full((4, k, n), np.nan)
    pts[3] = 1.0
    pts[:3, :, slots] = np.transpose(session.markers, (2, 1, 0)) * scale
    occluded = np.isnan(pts[:3]).any(axis=0)
    pts[:3, occluded] = np.nan
    residuals = np.where(occluded, -1.0, 0.0)[np.newaxis]
    ratio = params.analog_ratio
    force = np.full(n, np.nan)
    force[slots] = session.force_n

    c = ezc3d.c3d()
    c['parameters']['POINT']['RATE']['value'] = [float(session.rate_hz)]
    c['parameters']['POINT']['LABELS']['value'] = list(session.labels)
    c.add_parameter('POINT', 'UNITS', [WRITE_UNITS])
    c['parameters']['ANALOG']['RATE']['value'] = [float(session.rate_hz) * ratio]
    c['parameters']['ANALOG']['LABELS']['value'] = [session.force_label]
    c.add_parameter('ANALOG', 'UNITS', [FORCE_UNITS])
    c.add_parameter('SKATE_ROS', 'FIRST_FRAME', [float(first // _WORD), float(first % _WORD)])
    c['header']['points']['first_frame'] = first if first + n <= _HEADER_FRAME_MAX else 0
    c['data']['points'] = pts
    c['data']['meta_points'] = {'residuals': residuals}
    c['data']['analogs'] = np.repeat(force, ratio)[np.newaxis, np.newaxis, :]
    try:
        c.write(str(path))
    except (RuntimeError, ValueError, TypeError, OSError) as exc:
        raise FormatError(f'{path}: cannot write C3D: {exc}') from None


def _param(c, group: str, name: str, path: Path):
    try:
        return c['parameters'][group][name]['value']
    except KeyError:
        raise FormatError(f'{path}: C3D has no {group}:{name} parameter') from None


def read_c3d(path: str | Path, labels: Sequence[str] | None = None,
             force_label: str | None = None, topics: TopicsParams | None = None) -> Session:
    """Read the markers ``labels`` (default the config labels) and force from a C3D file.

    Raises:
        FormatError: not a C3D file, a label missing (named), unknown units, a bad rate, or
        ``force_label`` given explicitly but absent.
    """
    ezc3d = _ezc3d()
    topics = topics or topics_params()
    path = Path(path)
    if not path.is_file():
        raise FormatError(f'{path}: no such C3D file')
    try:
        c = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises bare RuntimeError/IOError on malformed files
        raise FormatError(f'{path}: not a readable C3D file ({exc})') from None
    want = tuple(labels) if labels is not None else topics.marker_labels
    have = [str(x).strip() for x in _param(c, 'POINT', 'LABELS', path)]
    i = 2
    while f'LABELS{i}' in c['parameters']['POINT']:
        have += [str(x).strip() for x in c['parameters']['POINT'][f'LABELS{i}']['value']]
        i += 1
    missing = [x for x in want if x not in have]
    if missing:
        raise FormatError(f'{path}: marker label(s) {missing} not in POINT:LABELS {have}')
    units_val = _param(c, 'POINT', 'UNITS', path)
    units = str(units_val[0]).strip().lower() if len(units_val) else ''
    if units not in UNITS_TO_M:
        raise FormatError(f'{path}: POINT:UNITS {units!r} unknown (expected one of '
                          f'{sorted(UNITS_TO_M)})')
    rate = float(np.asarray(_param(c, 'POINT', 'RATE', path)).reshape(-1)[0])
    if not np.isfinite(rate) or rate <= 0:
        raise FormatError(f'{path}: POINT:RATE {rate} is not a positive rate')

    pts = np.asarray(c['data']['points'], dtype=float)
    n = pts.shape[2]
    cols = [have.index(x) for x in want]
    markers = np.transpose(pts[:3, cols, :], (2, 1, 0)) * UNITS_TO_M[units]
    res = np.asarray(c['data']['meta_points']['residuals'], dtype=float)
    if res.shape == (1, len(have), n):
        markers[(res[0][cols].T < 0)] = np.nan
    markers[np.isnan(markers).any(axis=2)] = np.nan

    if 'SKATE_ROS' in c['parameters'] and 'FIRST_FRAME' in c['parameters']['SKATE_ROS']:
        hi, lo = np.asarray(c['parameters']['SKATE_ROS']['FIRST_FRAME']['value']).reshape(-1)[:2]
        first = int(hi) * _WORD + int(lo)
    else:
        first = int(c['header']['points']['first_frame'])
    frames = first + np.arange(n, dtype=np.int64)

    force = np.full(n, np.nan)
    fl = force_label or topics.force_label
    a_labels = [str(x).strip() for x in c['parameters']['ANALOG']['LABELS']['value']]
    if fl in a_labels:
        a_units = c['parameters']['ANALOG'].get('UNITS', {}).get('value', [])
        j = a_labels.index(fl)
        unit = str(a_units[j]).strip() if len(a_units) > j else ''
        if unit != FORCE_UNITS:
            raise FormatError(f'{path}: analog {fl!r} is in {unit!r}, expected {FORCE_UNITS!r}')
        analogs = np.asarray(c['data']['analogs'], dtype=float)[0, j]
        if n and analogs.size % n:
            raise FormatError(f'{path}: {analogs.size} analog samples for {n} frames')
        if n:
            force = analogs[:: analogs.size // n][:n] if analogs.size else force
    elif force_label is not None:
        raise FormatError(f'{path}: analog channel {force_label!r} not in ANALOG:LABELS '
                          f'{a_labels}')
    meta = {'source': str(path), 'format': 'c3d', 'units_read': units}
    return Session(rate, want, np.arange(n) / rate, frames, markers, force, fl, meta)
