"""An archive run on a Dask cluster: plan what the table lacks, submit one task per session,
store each session's rows as it finishes."""
from __future__ import annotations

import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .jobs import lost_rows, run_session
from .params import ArchiveParams
from .progress import Progress
from .session_info import code_version, content_hash
from .table import ResultsTable

# Rows of these statuses count as done: a rerun skips them. 'lost' (the task died outside the
# jobs: a killed worker, a lost cluster) is always retried.
FINAL = ('ok', 'error')


@dataclass
class Task:
    """A session and the jobs it still needs."""

    path: Path
    content_hash: str | None
    size_bytes: int
    jobs: tuple[str, ...]


@dataclass
class RunSummary:
    sessions: int = 0          # found
    skipped: int = 0           # every job already in the table
    duplicates: int = 0        # same content as another session of this run
    done: int = 0              # every job ok
    failed: int = 0            # at least one job with an error (or lost)
    rows: int = 0              # rows written by this run
    wall_s: float = 0.0
    run_id: str = ''
    code_version: str = ''
    worker_versions: dict[str, str] = field(default_factory=dict)


def plan(sessions: list[Path], jobs: tuple[str, ...], existing: list[dict[str, Any]],
         version: str, retry_failed: bool = False) -> tuple[list[Task], int, int]:
    """The tasks to run, and how many sessions are skipped (all their jobs already in the table
    with this content and code version) and left out as duplicates of another's content."""
    final = ('ok',) if retry_failed else FINAL
    have = {(r.get('content_hash'), r.get('job')) for r in existing
            if r.get('code_version') == version and r.get('status') in final}
    tasks, skipped, duplicates, seen = [], 0, 0, set()
    for path in sessions:
        try:
            digest, size = content_hash(path)
        except OSError:   # unreadable: the worker's read gives the row its reason
            digest, size = None, 0
        if digest is not None and digest in seen:
            duplicates += 1
            continue
        seen.add(digest)
        todo = tuple(j for j in jobs if digest is None or (digest, j) not in have)
        if todo:
            tasks.append(Task(path, digest, size, todo))
        else:
            skipped += 1
    # Largest first: the long sessions start early and the run ends with short ones.
    tasks.sort(key=lambda t: -t.size_bytes)
    return tasks, skipped, duplicates


def run_archive(sessions: list[Path], out: str | Path, client, jobs: tuple[str, ...],
                params: ArchiveParams, retry_failed: bool = False,
                progress: Progress | None = None, quiet: bool = False) -> RunSummary:
    """Run ``jobs`` on every session not yet in the table at ``out``, on ``client``'s cluster.

    Each finished session's rows are stored at once (one part file); a failing job gives an
    error row; a task that dies (worker killed) gives 'lost' rows, retried next time.
    """
    from distributed import as_completed

    start = time.monotonic()
    table = ResultsTable(out, params.stale_tmp_s)
    version = code_version()
    summary = RunSummary(sessions=len(sessions), run_id=uuid.uuid4().hex[:12],
                         code_version=version)
    try:
        summary.worker_versions = dict(client.run(code_version))
    except Exception as exc:   # workers without this package: every task will say so too
        summary.worker_versions = {'?': f'unknown ({type(exc).__name__}: {exc})'}
    tasks, summary.skipped, summary.duplicates = plan(
        [Path(p) for p in sessions], jobs, table.rows(), version, retry_failed)
    progress = progress or Progress(len(tasks), summary.skipped, enabled=not quiet,
                                    interval_s=params.progress_interval_s)
    futures = {}
    for task in tasks:
        fut = client.submit(run_session, str(task.path.resolve()), task.jobs, params,
                            summary.run_id, pure=False,
                            key=f'skate-archive-{task.path.name}-{uuid.uuid4().hex[:8]}')
        futures[fut] = task
    progress.show()
    last_merge = time.monotonic()
    try:
        for fut in as_completed(list(futures)):
            task = futures.pop(fut)
            try:
                rows = fut.result()
            except Exception as exc:   # the task died outside the jobs (e.g. KilledWorker)
                rows = lost_rows(str(task.path.resolve()), task.jobs,
                                 {'content_hash': task.content_hash,
                                  'size_bytes': task.size_bytes}, exc, summary.run_id)
            fut.release()
            table.write_part(rows)
            summary.rows += len(rows)
            failed = any(r['status'] != 'ok' for r in rows)
            summary.failed += failed
            summary.done += not failed
            progress.update(failed)
            if time.monotonic() - last_merge >= params.compact_interval_s:
                table.compact()
                last_merge = time.monotonic()
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        table.compact()
        summary.wall_s = time.monotonic() - start
    progress.show(final=True)
    return summary
