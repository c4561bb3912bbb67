"""A session's identity and metadata: content hash, date, rate, duration, labels; and the
version of the code that produced a result."""
from __future__ import annotations

import functools
import hashlib
from datetime import datetime, timezone
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from skate_ros.core.interfaces import Session
from skate_ros.core.params import config_dir

CHUNK = 1 << 20
PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def _files(path: Path) -> list[Path]:
    if path.is_dir():
        return sorted((p for p in path.rglob('*') if p.is_file()),
                      key=lambda p: p.relative_to(path).as_posix())
    return [path]


def content_hash(path: str | Path) -> tuple[str, int]:
    """SHA-256 of a session's bytes, and their count. A bag directory hashes each file's
    relative name, size and bytes in name order, so a rename of the directory keeps its hash."""
    path = Path(path)
    digest, total = hashlib.sha256(), 0
    for f in _files(path):
        if path.is_dir():
            digest.update(f.relative_to(path).as_posix().encode() + b'\0')
            digest.update(str(f.stat().st_size).encode() + b'\0')
        with open(f, 'rb') as fh:
            while chunk := fh.read(CHUNK):
                digest.update(chunk)
                total += len(chunk)
    return digest.hexdigest(), total


def session_metadata(session: Session, path: str | Path) -> dict[str, Any]:
    """The table's session columns from a read session.

    ``duration_s`` is the time from the first frame to the last (``simulate --duration``'s).
    ``date`` is the recording's start when the file says it (MCAP/bag start
    epoch), else the file's modification time (``date_source`` says which).
    """
    path = Path(path)
    epoch = session.meta.get('start_epoch_ns')
    if epoch is not None:
        date, source = datetime.fromtimestamp(int(epoch) * 1e-9, timezone.utc), 'recording'
    else:
        date, source = datetime.fromtimestamp(path.stat().st_mtime, timezone.utc), 'file_mtime'
    n = len(session)
    duration = float(session.t[-1] - session.t[0]) if n else 0.0
    return {'date': date.isoformat(),
            'date_source': source, 'rate_hz': float(session.rate_hz), 'duration_s': duration,
            'n_frames': n, 'labels': ','.join(session.labels),
            'force_label': session.force_label, 'has_force': session.has_force}


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """The package version plus a hash of every module and shipped config file: any change to
    the code or the parameters that produced a result gives a new version."""
    try:
        version = importlib_metadata.version('skate_ros')
    except importlib_metadata.PackageNotFoundError:
        version = '0'
    digest = hashlib.sha256()
    sources = sorted(PACKAGE_ROOT.rglob('*.py'))
    configs = sorted(config_dir().glob('*.yaml'))
    for f in sources + configs:
        rel = f.relative_to(PACKAGE_ROOT if f in sources else f.parent.parent)
        digest.update(rel.as_posix().encode() + b'\0' + f.read_bytes() + b'\0')
    return f'{version}+{digest.hexdigest()[:12]}'
