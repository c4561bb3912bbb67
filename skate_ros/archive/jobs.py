"""The jobs an archive runs on each session, and the Dask task that runs them.

Each job calls the function behind its subcommand in-process and returns that subcommand's JSON
dict: ``analyze`` -> :func:`skate_ros.core.identification.analysis.analyze_session`'s
``to_json()`` (``skate-ros analyze --json``), ``fit`` ->
:func:`skate_ros.core.estimation.offline.fit_online` (``skate-ros fit --json``, without its
0.1 s history), ``warn-eval`` -> :func:`skate_ros.core.wobble.evaluate.evaluate_session`
(``skate-ros warn-eval SESSION --json``). An exception in a job becomes that job's row (status
``error``, its class and message); it never stops the session's other jobs or the run.
"""
from __future__ import annotations

import json
import math
import socket
import time
import traceback
from pathlib import Path
from datetime import datetime, timezone
from typing import Any, Callable

from .params import ArchiveParams
from .session_info import code_version, content_hash, session_metadata

# Characters kept of an error's message and traceback in the table.
MESSAGE_CHARS = 2000
TRACEBACK_CHARS = 4000
# Keys of a job's dict that are series over time, not results: left out of the row.
SERIES_KEYS = {'fit': ('history',)}


def _analyze(session, path: str, params: ArchiveParams) -> dict:
    from skate_ros.core.identification.analysis import analyze_session
    return analyze_session(session, config=params.analysis_config).to_json()


def _fit(session, path: str, params: ArchiveParams) -> dict:
    from skate_ros.core.estimation.offline import fit_online
    return fit_online(session, params.estimator_config)


def _warn_eval(session, path: str, params: ArchiveParams) -> dict:
    from skate_ros.core.wobble.evaluate import evaluate_session
    return evaluate_session(session, path)


JOBS: dict[str, Callable[[Any, str, ArchiveParams], dict]] = {
    'analyze': _analyze, 'fit': _fit, 'warn-eval': _warn_eval}


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (for JSON and Arrow)."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def flatten_result(job: str, result: dict) -> dict[str, Any]:
    """A job's dict as table columns ``<job>.<key>[.<subkey>...]``: numbers as float, bools,
    strings; lists (effects, offsets) as JSON text. The whole dict is also kept as JSON in
    ``<job>.json``."""
    out: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, sub in value.items():
                walk(f'{prefix}.{key}', sub)
        elif isinstance(value, bool) or value is None or isinstance(value, str):
            out[prefix] = value
        elif isinstance(value, (int, float)):
            out[prefix] = float(value)
        else:
            out[prefix] = json.dumps(value)

    result = {k: v for k, v in _plain(result).items() if k not in SERIES_KEYS.get(job, ())}
    for key, value in result.items():
        walk(f'{job}.{key}', value)
    out[f'{job}.json'] = json.dumps(result)
    return out


def error_columns(exc: BaseException) -> dict[str, str]:
    """The table's error columns of ``exc``: class, message, traceback (trimmed)."""
    tb = ''.join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return {'error_class': type(exc).__name__, 'error_message': str(exc)[:MESSAGE_CHARS],
            'error_traceback': tb[-TRACEBACK_CHARS:]}


def _now() -> str:
    return datetime.now(timezone.utc).isoformat()


def _where() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f'local:{socket.gethostname()}'


def run_session(path: str, jobs: tuple[str, ...], params: ArchiveParams,
                run_id: str = '') -> list[dict[str, Any]]:
    """Run ``jobs`` on the session at ``path``: one row per job (the Dask task, also callable
    directly). The session is read once and shared by the jobs that take it."""
    from skate_ros.formats import read_session, session_format

    base: dict[str, Any] = {'file': str(path), 'code_version': code_version(), 'run_id': run_id,
                            'worker': _where()}
    rows = []
    try:
        base['content_hash'], base['size_bytes'] = content_hash(path)
        base['format'] = 'bag' if Path(path).is_dir() else session_format(path)
        session = read_session(path)
        base.update(session_metadata(session, path))
    except Exception as exc:   # unreadable: every job's row carries the reason
        stamp = _now()
        return [{**base, 'job': job, 'status': 'error', **error_columns(exc),
                 'started_at': stamp, 'finished_at': stamp, 'wall_s': 0.0} for job in jobs]
    for job in jobs:
        row = {**base, 'job': job, 'started_at': _now()}
        start = time.perf_counter()
        try:
            row.update(flatten_result(job, JOBS[job](session, str(path), params)))
            row['status'] = 'ok'
        except Exception as exc:
            row.update(status='error', **error_columns(exc))
        row['wall_s'] = time.perf_counter() - start
        row['finished_at'] = _now()
        rows.append(row)
    return rows


def lost_rows(path: str, jobs: tuple[str, ...], session: dict[str, Any], exc: BaseException,
              run_id: str = '') -> list[dict[str, Any]]:
    """Rows for a session whose task died outside the jobs (its worker killed, the cluster
    gone): status ``lost``, retried by the next run."""
    stamp = _now()
    return [{'file': str(path), **session, 'code_version': code_version(), 'run_id': run_id,
             'worker': '', 'job': job, 'status': 'lost', **error_columns(exc),
             'started_at': stamp, 'finished_at': stamp, 'wall_s': math.nan} for job in jobs]


__all__ = ['JOBS', 'run_session', 'lost_rows', 'flatten_result', 'error_columns']
