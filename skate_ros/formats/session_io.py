"""Read and write a :class:`Session` in any supported format, chosen by the path.

- ``*.c3d``: C3D (:mod:`.c3d`);
- ``*.csv``: the skate_ros session CSV (:mod:`.csv_session`);
- ``*.mcap``: a single rosbag2-profile MCAP file; a directory, or a path with no extension, a
  rosbag2 bag directory ``X/`` holding ``X_0.mcap`` + ``metadata.yaml`` (:mod:`.session_mcap`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from .c3d import read_c3d, write_c3d
from .csv_session import read_csv, write_csv
from .session_mcap import read_session_bag, write_session_bag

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
        return read_c3d(path, labels, force_label)
    if kind == 'csv':
        return read_csv(path, labels, force_label)
    return read_session_bag(path, labels, force_label)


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
