"""Read and write a :class:`Session` in any supported format, chosen by the path.

- ``*.c3d``: C3D (:mod:`.c3d`);
- ``*.csv``: the skate_ros session CSV (:mod:`.csv_session`);
- ``*.mcap``: a single rosbag2-profile MCAP file; a directory, or a path with no extension, a
  rosbag2 bag directory ``X/`` holding ``X_0.mcap`` + ``metadata.yaml`` (:mod:`.session_mcap`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from .c3d import read_c3d, write_c3d
from .csv_session import read_csv, write_csv
from .session_mcap import read_session_bag, write_session_bag
from .settings import SessionParams, session_params

SUFFIXES = ('.c3d', '.csv', '.mcap', '')


def session_format(path: str | Path) -> str:
    """'c3d', 'csv' or 'mcap' for ``path``.

    Raises:
        FormatError: an extension none of the formats uses.
    """
    path = Path(path)
    if path.is_dir():
        return 'mcap'
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise FormatError(f'{path}: unknown session format {suffix!r} '
                          '(use .c3d, .csv, .mcap or a bag directory)')
    return {'.c3d': 'c3d', '.csv': 'csv'}.get(suffix, 'mcap')


def read_session(path: str | Path, labels: Sequence[str] | None = None,
                 force_label: str | None = None) -> Session:
    """Read a session (markers in m, world frame; NaN where occluded) from ``path``.

    Args:
        labels: markers to return, in this order (default: the file's, or config/topics.yaml's
            for C3D).
        force_label: the force channel to read (default: the file's, else ``FN``).

    Raises:
        FormatError: missing file, malformed content, or a requested label not present.
    """
    path = Path(path)
    if not path.exists():
        raise FormatError(f'{path}: no such file or bag directory')
    kind = session_format(path)
    if kind == 'c3d':
        session = read_c3d(path, labels, force_label)
    elif kind == 'csv':
        session = read_csv(path, labels, force_label)
    else:
        session = read_session_bag(path, labels, force_label)
    check_session(session, path)
    return session


def check_session(session: Session, where: str | Path,
                  params: SessionParams | None = None) -> None:
    """Refuse a session no consumer can use: every reader's result passes through here.

    Checks (bounds in ``config/formats.yaml`` ``session.*``): a capture rate; finite times of a
    plausible duration whose typical step matches the rate (rows out of order or repeated are
    left to the consumers); frame numbers that fit the markers topic's uint32; positions and
    force finite or NaN (missing) and of physical size; and the markers' spread that of a
    board (catches millimetres declared as metres and the like).

    Raises:
        FormatError: naming ``where`` and the first thing that is wrong.
    """
    params = params or session_params()
    n = len(session)
    rate = float(session.rate_hz)
    if not (np.isfinite(rate) and 0 < rate <= params.max_rate_hz):
        raise FormatError(f'{where}: capture rate {rate:g} Hz is not plausible '
                          f'(0 < rate <= {params.max_rate_hz:g}, session.max_rate_hz)')
    if n == 0:  # an empty session is valid: its consumers say there is nothing to use
        return
    t = session.t
    if not np.isfinite(t).all():
        raise FormatError(f'{where}: frame time {t[~np.isfinite(t)][0]} is not finite')
    if abs(t[0]) > params.max_duration_s or t[-1] - t[0] > params.max_duration_s:
        raise FormatError(f'{where}: frame times {t[0]:g} .. {t[-1]:g} s span more than '
                          f'{params.max_duration_s:g} s (session.max_duration_s)')
    if n > 1:
        # Rows out of order or repeated are left to the consumers (the bridge's frame gate
        # counts them); times that do not advance at the rate are no capture at all.
        step = float(np.median(np.diff(t)))
        if step <= 0:
            raise FormatError(f'{where}: frame times do not advance (median step {step:g} s '
                              f'over {n} frames)')
        if not 1 / params.step_rate_ratio_max <= step * rate <= params.step_rate_ratio_max:
            raise FormatError(f'{where}: the typical frame step {step:.6g} s does not match '
                              f'the rate {rate:g} Hz (period {1 / rate:.6g} s)')
    fn = session.frame_numbers
    if fn.min() < 0 or fn.max() > _FRAME_NUMBER_MAX:
        raise FormatError(f'{where}: frame numbers {fn.min()} .. {fn.max()} do not fit the '
                          f'markers topic (0 .. {_FRAME_NUMBER_MAX}, uint32)')
    m = session.markers
    bad = np.isinf(m) | (np.abs(np.nan_to_num(m)) > params.max_abs_position_m)
    if bad.any():
        i, k, _ = np.argwhere(bad)[0]
        raise FormatError(f'{where}: frame {i}: marker {session.labels[k]!r} at {m[i, k]} m is '
                          f'beyond {params.max_abs_position_m:g} m (session.max_abs_position_m)')
    f = session.force_n
    bad_f = np.isinf(f) | (np.abs(np.nan_to_num(f)) > params.max_abs_force_n)
    if bad_f.any():
        i = int(np.flatnonzero(bad_f)[0])
        raise FormatError(f'{where}: frame {i}: force {f[i]} N is beyond '
                          f'{params.max_abs_force_n:g} N (session.max_abs_force_n)')
    _check_board_extent(session, where, params)


_FRAME_NUMBER_MAX = 2**32 - 1


def _check_board_extent(session: Session, where: str | Path, params: SessionParams) -> None:
    """The widest distance between two markers, median over the frames that show both, must be
    that of a board: mm data declared as m gives about 600 m."""
    k = len(session.labels)
    if k < 2:
        return
    m = session.markers
    widest = np.full(len(session), np.nan)
    for a in range(k):
        for b in range(a + 1, k):
            d = np.linalg.norm(m[:, a] - m[:, b], axis=1)
            widest = np.fmax(widest, d)
    seen = widest[np.isfinite(widest)]
    if seen.size == 0:
        return
    extent = float(np.median(seen))
    lo, hi = params.board_extent_m
    if not lo <= extent <= hi:
        units = session.meta.get('units_read')
        said = f' (the file says its positions are in {units})' if units else ''
        raise FormatError(f'{where}: the markers span {extent:.4g} m (median widest distance '
                          f'between two markers over {seen.size} frames), not a board '
                          f'({lo:g} .. {hi:g} m, session.board_extent_m){said}: are the units '
                          'right?')


def write_session(session: Session, path: str | Path) -> None:
    """Write ``session`` to ``path`` in the format its extension names.

    Raises:
        FormatError: unknown extension, or the destination cannot be written.
    """
    kind = session_format(path)
    if kind == 'c3d':
        write_c3d(session, path)
    elif kind == 'csv':
        write_csv(session, path)
    else:
        write_session_bag(session, path)
