"""The results table: one Parquet part file per finished session, merged on read.

Layout of ``RESULTS/``:

- ``parts/<utc>-<uuid>.parquet``: the rows of one session, written when it finishes (to a
  hidden temporary name, then renamed: a part is either whole or absent, so a killed run loses
  only the sessions in flight);
- ``results.parquet`` and ``results.csv``: every row, merged from the parts; rewritten (again by
  rename) during and at the end of a run, after which the merged parts are removed;
- ``.lock``: ``flock`` serialising the merges with each other and with readers.

Part names never collide, so any number of runs may write into one table at once; a row is
identified by (content hash, job, code version), and where two runs produced the same one the
later finished wins. A reader always merges ``results.parquet`` with the parts present, so it
sees every finished session whether or not a merge has happened.
"""
from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import time
import uuid
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Iterator

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from skate_ros.core.errors import FormatError

LOG = logging.getLogger(__name__)

# Columns in this order first (the rest, the jobs' results, sorted by name after them).
LEADING_COLUMNS = (
    'file', 'job', 'status', 'error_class', 'error_message', 'content_hash', 'size_bytes',
    'format', 'date', 'date_source', 'rate_hz', 'duration_s', 'n_frames', 'labels',
    'force_label', 'has_force', 'code_version', 'run_id', 'worker', 'started_at', 'finished_at',
    'wall_s', 'error_traceback')
KEY_COLUMNS = ('content_hash', 'job', 'code_version')


def rows_to_table(rows: Iterable[dict[str, Any]]) -> pa.Table:
    """Rows (dicts with possibly different keys) as one Arrow table; a key absent from a row is
    null there. A column whose values do not share one type is stored as text."""
    rows = list(rows)
    names = list(dict.fromkeys(k for row in rows for k in row))
    names = [c for c in LEADING_COLUMNS if c in names] + \
        sorted(c for c in names if c not in LEADING_COLUMNS)
    arrays = {}
    for name in names:
        values = [row.get(name) for row in rows]
        try:
            arrays[name] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays[name] = pa.array([None if v is None else str(v) for v in values], pa.string())
    return pa.table(arrays)


def concat(tables: list[pa.Table]) -> pa.Table:
    """Tables with different columns as one (missing columns null; numbers widened; a column
    of different kinds in different tables becomes text)."""
    tables = [t for t in tables if t.num_rows]
    if not tables:
        return pa.table({})
    try:
        return pa.concat_tables(tables, promote_options='permissive')
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        kinds: dict[str, set] = {}
        for t in tables:
            for f in t.schema:
                if not pa.types.is_null(f.type):
                    kinds.setdefault(f.name, set()).add(f.type)
        mixed = {name for name, types in kinds.items() if len(types) > 1}
        fixed = []
        for t in tables:
            for name in mixed & set(t.column_names):
                i = t.column_names.index(name)
                t = t.set_column(i, name, t.column(name).cast(pa.string()))
            fixed.append(t)
        return pa.concat_tables(fixed, promote_options='permissive')


def latest_rows(table: pa.Table) -> pa.Table:
    """One row per (content hash, job, code version): the last finished. Rows without a hash
    (their file could not be read) are keyed by their file instead."""
    if not table.num_rows:
        return table
    cols = {c: table.column(c).to_pylist() if c in table.column_names else [None] * table.num_rows
            for c in ('file', *KEY_COLUMNS, 'finished_at')}
    best: dict[tuple, int] = {}
    for i in range(table.num_rows):
        key = (cols['content_hash'][i] or f"file:{cols['file'][i]}", cols['job'][i],
               cols['code_version'][i])
        j = best.get(key)
        if j is None or (cols['finished_at'][i] or '') >= (cols['finished_at'][j] or ''):
            best[key] = i
    order = sorted(best.values(), key=lambda i: (str(cols['file'][i]), str(cols['job'][i]),
                                                 str(cols['finished_at'][i])))
    return table.take(order)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: Path, write) -> None:
    """``write(tmp)`` then rename onto ``path``: readers see the old file or the new, whole."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp')
    try:
        write(tmp)
        with open(tmp, 'rb') as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    _fsync_dir(path.parent)


class ResultsTable:
    """The results table in directory ``root`` (created on first write).

    Args:
        stale_tmp_s: temporary files older than this are a killed writer's: a merge removes them.
    """

    def __init__(self, root: str | Path, stale_tmp_s: float = 3600.0):
        self.root = Path(root)
        self.parts_dir = self.root / 'parts'
        self.parquet_path = self.root / 'results.parquet'
        self.csv_path = self.root / 'results.csv'
        self.stale_tmp_s = stale_tmp_s
        if self.root.exists() and not self.root.is_dir():
            raise FormatError(f'{self.root}: --out must be a directory (the results table), '
                              'and this is a file')

    @contextlib.contextmanager
    def _lock(self, exclusive: bool) -> Iterator[None]:
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / '.lock', 'a+') as fh:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
            try:
                yield
            finally:
                fcntl.flock(fh.fileno(), fcntl.LOCK_UN)

    def write_part(self, rows: list[dict[str, Any]]) -> Path:
        """Store one session's rows; returns the part's path."""
        self.parts_dir.mkdir(parents=True, exist_ok=True)
        stamp = datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%S%fZ')
        path = self.parts_dir / f'{stamp}-{uuid.uuid4().hex}.parquet'
        table = rows_to_table(rows)
        _atomic_write(path, lambda tmp: pq.write_table(table, tmp))
        return path

    def _parts(self) -> list[Path]:
        if not self.parts_dir.is_dir():
            return []
        return sorted(p for p in self.parts_dir.glob('*.parquet') if not p.name.startswith('.'))

    def _read_unlocked(self) -> tuple[pa.Table, list[Path]]:
        tables, read = [], []
        if self.parquet_path.exists():
            try:
                tables.append(pq.read_table(self.parquet_path))
            except (OSError, pa.ArrowException) as exc:
                raise FormatError(f'{self.parquet_path}: not a readable results table '
                                  f'({exc})') from None
        for part in self._parts():
            try:
                tables.append(pq.read_table(part))
            except FileNotFoundError:   # merged and removed by another run meanwhile
                continue
            except (OSError, pa.ArrowException) as exc:
                LOG.warning('%s: unreadable part file left in place (%s)', part, exc)
                continue
            read.append(part)
        return latest_rows(concat(tables)), read

    def read(self) -> pa.Table:
        """Every row: the merged file and all parts, one row per (hash, job, code version)."""
        with self._lock(exclusive=False):
            return self._read_unlocked()[0]

    def rows(self) -> list[dict[str, Any]]:
        return self.read().to_pylist()

    def compact(self) -> pa.Table:
        """Merge the parts into ``results.parquet`` and ``results.csv``; returns the table."""
        with self._lock(exclusive=True):
            table, parts = self._read_unlocked()
            if table.num_columns:
                _atomic_write(self.parquet_path, lambda tmp: pq.write_table(table, tmp))
                _atomic_write(self.csv_path, lambda tmp: pacsv.write_csv(table, tmp))
            for part in parts:
                part.unlink(missing_ok=True)
            self._remove_stale_tmp()
            return table

    def _remove_stale_tmp(self) -> None:
        now = time.time()
        for folder in (self.root, self.parts_dir):
            if not folder.is_dir():
                continue
            for tmp in folder.glob('.*.tmp'):
                with contextlib.suppress(FileNotFoundError):
                    if now - tmp.stat().st_mtime > self.stale_tmp_s:
                        tmp.unlink()
