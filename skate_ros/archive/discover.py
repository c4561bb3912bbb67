"""Which sessions an archive holds: C3D, CSV and MCAP files and rosbag2 bag directories."""
from __future__ import annotations

import glob
import os
from pathlib import Path
from typing import Iterable

from skate_ros.core.errors import DataError

SESSION_SUFFIXES = ('.c3d', '.csv', '.mcap')
BAG_MARKER = 'metadata.yaml'   # what makes a directory a rosbag2 bag


def is_bag_dir(path: Path) -> bool:
    return path.is_dir() and (path / BAG_MARKER).is_file()


def _walk(root: Path, exclude: tuple[Path, ...]) -> Iterable[Path]:
    """Session files and bag directories under ``root``; a bag is not entered, hidden
    directories (``.git``, ``.venv``) and ``exclude`` are not searched."""
    if is_bag_dir(root):
        yield root
        return
    for here, dirs, files in os.walk(root):
        base = Path(here)
        keep = []
        for name in sorted(dirs):
            sub = base / name
            if name.startswith('.') or sub.resolve() in exclude:
                continue
            if is_bag_dir(sub):
                yield sub
            else:
                keep.append(name)
        dirs[:] = keep
        for name in sorted(files):
            if Path(name).suffix.lower() in SESSION_SUFFIXES:
                yield base / name


def find_sessions(specs: str | Iterable[str], exclude: Iterable[str | Path] = ()) -> list[Path]:
    """Every session named by ``specs``: directories (searched recursively), glob patterns
    (``**`` recursive) or single paths. A file named directly is taken whatever its extension
    (its rows then say why it cannot be read); found by a search or a glob, only ``.c3d``,
    ``.csv``, ``.mcap`` files and bag directories count.

    Raises:
        DataError: nothing found.
    """
    specs = [specs] if isinstance(specs, (str, os.PathLike)) else list(specs)
    excluded = tuple(Path(p).resolve() for p in exclude)
    found: dict[Path, Path] = {}

    def add(path: Path) -> None:
        real = path.resolve()
        if real not in excluded and not any(e in real.parents for e in excluded):
            found.setdefault(real, path)

    for spec in specs:
        spec = str(spec)
        path = Path(spec)
        if path.is_file():
            add(path)
            continue
        if path.is_dir():
            for p in _walk(path, excluded):
                add(p)
            continue
        for match in sorted(glob.glob(spec, recursive=True)):
            m = Path(match)
            if m.is_dir():
                for p in _walk(m, excluded):
                    add(p)
            elif m.suffix.lower() in SESSION_SUFFIXES and not is_bag_dir(m.parent):
                add(m)
    if not found:
        raise DataError(f'no sessions (.c3d, .csv, .mcap, bag directories) in {specs}')
    return sorted(found.values(), key=lambda p: str(p))
