"""``skate-ros archive DIR_OR_GLOB --out RESULTS``: every session of an archive through
analyze / fit / warn-eval on Dask, one row per session and job in a Parquet + CSV table.

The default cluster is a :class:`distributed.LocalCluster` on this machine; ``--scheduler
tcp://HOST:PORT`` runs the same tasks on an existing cluster (whose workers must see the
session files at the same paths). Reruns skip what the table already holds (same content
hash, same code version). docs/ARCHIVE.md.
"""
from __future__ import annotations

import argparse
import importlib.util
import logging
import os
import sys
from pathlib import Path

from skate_ros.core.errors import DataError

HELP = 'analyze / fit / warn-eval a whole archive of sessions on Dask into one results table'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('inputs', nargs='+', metavar='DIR_OR_GLOB',
                        help='folders (searched recursively), glob patterns (quote them; ** '
                             'recursive) or session files')
    parser.add_argument('--out', required=True, metavar='RESULTS',
                        help='results table directory (results.parquet, results.csv, parts/)')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 '
                             '(default: a LocalCluster on this machine)')
    parser.add_argument('--workers', type=int, metavar='N',
                        help='LocalCluster worker processes (default: config, 0 = one per core)')
    parser.add_argument('--jobs', help='comma-separated: analyze, fit, warn-eval '
                                       '(default: config/archive.yaml)')
    parser.add_argument('--report', metavar='DIR',
                        help='write forest plots (PNG) and report.md across the sessions')
    parser.add_argument('--retry-failed', action='store_true',
                        help='run again the jobs whose rows hold an error')
    parser.add_argument('--config', default='archive.yaml',
                        help='archive parameters (ros__parameters YAML; default: shipped)')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')


def _client(args, params, say):
    """(client, cluster): the given scheduler's, or a new LocalCluster (closed by the caller)."""
    from distributed import Client, LocalCluster
    if args.scheduler:
        if args.workers is not None:
            say(f'--workers {args.workers} ignored: the cluster at {args.scheduler} has its own')
        # a cluster just started: its scheduler may not listen yet, its workers not be in
        try:
            client = Client(args.scheduler, timeout=params.connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise DataError(f'cannot reach the Dask scheduler at {args.scheduler}: {exc}') \
                from None
        try:
            client.wait_for_workers(1, timeout=params.connect_timeout_s)
        except (OSError, TimeoutError):
            client.close()
            raise DataError(f'the Dask scheduler at {args.scheduler} has no worker after '
                            f'{params.connect_timeout_s:g} s') from None
        return client, None
    workers = args.workers if args.workers is not None else params.workers
    if workers < 0:
        raise DataError(f'--workers must be 0 (one per core) or more, got {workers}')
    workers = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=workers, threads_per_worker=params.threads_per_worker,
                           processes=True, dashboard_address=params.dashboard_address or None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run(args: argparse.Namespace) -> int:
    from skate_ros.archive import (ArchiveParams, ReportParams, ResultsTable, find_sessions,
                                   parse_jobs, run_archive)

    def say(msg: str) -> None:
        if not args.quiet:
            print(f'archive: {msg}', file=sys.stderr, flush=True)

    params = ArchiveParams.from_config(args.config)
    jobs = parse_jobs(args.jobs if args.jobs is not None else params.jobs)
    out = Path(args.out)
    ResultsTable(out)   # a file where the table should be fails here, before any cluster
    sessions = find_sessions(args.inputs, exclude=[out] + ([args.report] if args.report else []))
    say(f'{len(sessions)} sessions, jobs {", ".join(jobs)}, table {out}')
    client, cluster = _client(args, params, say)
    try:
        workers = len(client.scheduler_info(n_workers=-1).get('workers', {}))
        say(f'cluster {client.scheduler.address}: {workers} workers')
        if 'dashboard' in client.scheduler_info().get('services', {}):
            link = client.dashboard_link
            note = '' if importlib.util.find_spec('bokeh') else \
                ' (bokeh is not installed here: no task plots; the worker pages are at ' \
                f'{link.rsplit("/", 1)[0]}/info/main/workers.html)'
            say(f'dashboard {link}{note}')
        summary = run_archive(sessions, out, client, jobs, params, args.retry_failed,
                              quiet=args.quiet)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    odd = {a: v for a, v in summary.worker_versions.items() if v != summary.code_version}
    if odd:
        say(f'WARNING: workers {sorted(odd)} run code {sorted(set(odd.values()))}, this client '
            f'{summary.code_version}: their rows carry their version, and a rerun from here '
            'does not skip them')
    say(f'{summary.done} sessions done, {summary.failed} failed, {summary.skipped} skipped'
        + (f', {summary.duplicates} duplicates of another session' if summary.duplicates else '')
        + f'; {summary.rows} rows written in {summary.wall_s:.1f} s -> '
          f'{out / "results.parquet"}, {out / "results.csv"}')
    if args.report:
        from skate_ros.archive.report import write_report
        for path in write_report(ResultsTable(out).rows(), args.report,
                                 ReportParams.from_config(args.config)):
            say(f'wrote {path}')
    return 0
