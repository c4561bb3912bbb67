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
analog sample of each frame. The header and parameter section are checked in Python first
(:mod:`.c3d_check`), and ezc3d reads the file in a child process with a time and memory limit:
a malformed file is a FormatError naming it and what is wrong, never a crash or a hang.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from .c3d_check import check_c3d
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


def _read_in_child(path: Path, params: C3dParams) -> dict[str, np.ndarray]:
    """ezc3d's view of ``path``, read in a child process with a time and memory limit."""
    _ezc3d()  # a missing ezc3d is said here, not as a child's exit code
    child = Path(__file__).with_name('_ezc3d_child.py')
    with tempfile.TemporaryDirectory(prefix='skate_c3d_') as tmp:
        out = Path(tmp) / 'c3d.npz'
        env = dict(os.environ, OMP_NUM_THREADS='1', OPENBLAS_NUM_THREADS='1')
        cmd = [sys.executable, str(child), str(path), str(out), repr(params.read_timeout_s),
               str(int(params.reader_memory_mb) * 2**20)]
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, env=env)
        try:
            _, err = proc.communicate(timeout=params.read_timeout_s)
        except subprocess.TimeoutExpired:
            raise FormatError(f'{path}: the C3D reader (ezc3d) did not finish within '
                              f'{params.read_timeout_s:g} s (c3d.read_timeout_s): the file is '
                              'malformed') from None
        finally:  # also on Ctrl-C: never leave the child behind
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        code = proc.returncode
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f'signal {-code}'
            raise FormatError(f'{path}: the C3D reader (ezc3d) died with {name} on this file: '
                              'it is malformed')
        if code != 0:
            reason = err.decode('utf-8', 'replace').strip().splitlines()
            raise FormatError(f'{path}: not a readable C3D file '
                              f'({reason[-1] if reason else f"exit code {code}"})')
        try:
            with np.load(out, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise FormatError(f'{path}: the C3D reader gave no usable output ({exc})') from None


class _Params:
    """The C3D parameters as read, each access checked: a missing, empty, non-finite or
    wrongly typed value is a FormatError naming it."""

    def __init__(self, raw: dict[str, np.ndarray], path: Path):
        self.path = path
        self.values = {k[len('param/'):]: v for k, v in raw.items() if k.startswith('param/')}

    def has(self, group: str, name: str) -> bool:
        return f'{group}/{name}' in self.values

    def _get(self, group: str, name: str) -> np.ndarray:
        if not self.has(group, name):
            raise FormatError(f'{self.path}: C3D has no {group}:{name} parameter')
        return self.values[f'{group}/{name}']

    def texts(self, group: str, name: str) -> list[str]:
        v = self._get(group, name)
        if v.dtype.kind != 'U':
            raise FormatError(f'{self.path}: C3D {group}:{name} holds numbers, expected text')
        return [str(x).strip() for x in v.reshape(-1)]

    def numbers(self, group: str, name: str, count: int | None = None) -> np.ndarray:
        v = self._get(group, name)
        if v.dtype.kind == 'U':
            raise FormatError(f'{self.path}: C3D {group}:{name} holds text, expected numbers')
        v = v.astype(float).reshape(-1)
        if count is not None and v.size != count:
            raise FormatError(f'{self.path}: C3D {group}:{name} holds {v.size} value(s), '
                              f'expected {count}')
        if v.size == 0:
            raise FormatError(f'{self.path}: C3D {group}:{name} is empty')
        if not np.isfinite(v).all():
            raise FormatError(f'{self.path}: C3D {group}:{name} holds a non-finite value {v}')
        return v


def _first_frame(par: _Params, header_first: int, path: Path) -> int:
    if not par.has('SKATE_ROS', 'FIRST_FRAME'):
        return header_first
    hi, lo = par.numbers('SKATE_ROS', 'FIRST_FRAME', count=2)
    if hi != int(hi) or lo != int(lo) or hi < 0 or not 0 <= lo < _WORD:
        raise FormatError(f'{path}: C3D SKATE_ROS:FIRST_FRAME [{hi}, {lo}] is not two words '
                          f'[hi, lo] (0 <= lo < {_WORD})')
    return int(hi) * _WORD + int(lo)


def read_c3d(path: str | Path, labels: Sequence[str] | None = None,
             force_label: str | None = None, topics: TopicsParams | None = None,
             params: C3dParams | None = None) -> Session:
    """Read the markers ``labels`` (default the config labels) and force from a C3D file.

    The header and parameter section are checked first (:func:`.c3d_check.check_c3d`); ezc3d
    then reads the file in a child process with a time and memory limit
    (``config/formats.yaml`` ``c3d.*``), so a file ezc3d cannot handle is an error, never a
    crash or a hang of the caller.

    Raises:
        FormatError: naming the file and what is wrong: not a C3D file, a truncated or corrupt
        header, parameter or data section, a label missing (named), unknown units, a bad rate
        or first frame, or ``force_label`` given explicitly but absent.
    """
    topics = topics or topics_params()
    params = params or c3d_params()
    path = Path(path)
    if not path.is_file():
        raise FormatError(f'{path}: no such C3D file')
    layout = check_c3d(path, params.max_rate_hz, params.max_frames)
    raw = _read_in_child(path, params)
    par = _Params(raw, path)
    want = tuple(labels) if labels is not None else topics.marker_labels
    have = par.texts('POINT', 'LABELS')
    i = 2
    while par.has('POINT', f'LABELS{i}'):
        have += par.texts('POINT', f'LABELS{i}')
        i += 1
    missing = [x for x in want if x not in have]
    if missing:
        raise FormatError(f'{path}: marker label(s) {missing} not in POINT:LABELS {have}')
    units_val = par.texts('POINT', 'UNITS')
    units = units_val[0].lower() if units_val else ''
    if units not in UNITS_TO_M:
        raise FormatError(f'{path}: POINT:UNITS {units!r} unknown (expected one of '
                          f'{sorted(UNITS_TO_M)})')
    rate = float(par.numbers('POINT', 'RATE')[0])
    if not 0 < rate <= params.max_rate_hz:
        raise FormatError(f'{path}: POINT:RATE {rate:g} Hz is not a capture rate '
                          f'(0 < rate <= {params.max_rate_hz:g}, c3d.max_rate_hz)')

    pts = raw['points']
    if pts.ndim != 3 or pts.shape[0] < 3:
        raise FormatError(f'{path}: C3D point data has shape {pts.shape}, expected (4, points, '
                          'frames)')
    n = pts.shape[2]
    cols = [have.index(x) for x in want]
    if cols and max(cols) >= pts.shape[1]:
        raise FormatError(f'{path}: POINT:LABELS names {len(have)} markers but the data holds '
                          f'{pts.shape[1]} points')
    if n != layout.frames:
        raise FormatError(f'{path}: ezc3d read {n} frames, the header says {layout.frames}')
    markers = np.transpose(pts[:3, cols, :], (2, 1, 0)) * UNITS_TO_M[units]
    res = raw['residuals']
    if res.shape == (1, pts.shape[1], n):
        markers[(res[0][cols].T < 0)] = np.nan
    markers[~np.isfinite(markers).all(axis=2)] = np.nan

    first = _first_frame(par, int(raw['header_first_frame']), path)
    frames = first + np.arange(n, dtype=np.int64)

    force = np.full(n, np.nan)
    fl = force_label or topics.force_label
    a_labels = par.texts('ANALOG', 'LABELS') if par.has('ANALOG', 'LABELS') else []
    if fl in a_labels:
        a_units = par.texts('ANALOG', 'UNITS') if par.has('ANALOG', 'UNITS') else []
        j = a_labels.index(fl)
        unit = a_units[j] if len(a_units) > j else ''
        if unit != FORCE_UNITS:
            raise FormatError(f'{path}: analog {fl!r} is in {unit!r}, expected {FORCE_UNITS!r}')
        all_analogs = raw['analogs']
        if all_analogs.ndim != 3 or all_analogs.shape[1] <= j:
            raise FormatError(f'{path}: ANALOG:LABELS names {len(a_labels)} channels but the '
                              f'data has shape {all_analogs.shape}')
        analogs = all_analogs[0, j]
        if n and analogs.size % n:
            raise FormatError(f'{path}: {analogs.size} analog samples for {n} frames')
        if n and analogs.size:
            force = analogs[:: analogs.size // n][:n].astype(float)
            force[~np.isfinite(force)] = np.nan
    elif force_label is not None:
        raise FormatError(f'{path}: analog channel {force_label!r} not in ANALOG:LABELS '
                          f'{a_labels}')
    meta = {'source': str(path), 'format': 'c3d', 'units_read': units}
    return Session(rate, want, np.arange(n) / rate, frames, markers, force, fl, meta)
