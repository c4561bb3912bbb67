"""`skate-ros archive` on Dask: wall time of N simulated sessions with 1 and 2 LocalCluster
workers, against the same jobs called directly in this process, and Dask's per-session overhead.

Sessions: Ito's trial 5, 120 Hz, 0.5 mm / 1 N noise, seeds 1..N, as C3D; jobs analyze + fit
(--short: fit only, fewer and shorter sessions). Measured: (1) every session through
``run_session`` in this process, one after another (the direct call); (2) ``run_archive`` on a
LocalCluster of 1 worker and (3) of 2 workers, each into a fresh table (cluster start-up timed
apart). Overhead per session = (1-worker wall - fixed cost - direct wall) / N: task
scheduling, moving the rows back, the part file written per session (the fixed cost of a run,
timed as a rerun that skips every session, taken out). Every worker runs one session first,
untimed, as the direct call does (the first imports the jobs' modules). Also a no-op task's
round trip and one part write on their own. Figures only, nothing asserted; the machine is
shared (its load is printed).
Usage: python benchmarks/archive.py [--short]
"""
from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

# One BLAS thread in this process too, as Dask gives its workers (distributed's
# nanny.pre-spawn-environ): the direct call and the workers then do the same work per core.
for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')


def _sessions(root: Path, n: int, duration_s: float) -> list[Path]:
    from skate_ros.core.board.rider import RiderParams, simulate_session
    from skate_ros.formats import write_session
    root.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in range(1, n + 1):
        path = root / f'session_{seed:03d}.c3d'
        write_session(simulate_session(RiderParams.from_config(
            trial=5, duration_s=duration_s, seed=seed)).session, path)
        paths.append(path)
    return paths


def _noop(x):
    return x


def _on_cluster(workers: int, paths, out: Path, jobs, params) -> dict:
    from distributed import Client, LocalCluster
    from skate_ros.archive import run_archive, run_session
    start = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        up = time.perf_counter() - start
        # warm, as the direct call is: each worker's first session imports the jobs' modules
        client.run(run_session, str(paths[0]), jobs, params)
        trips = []
        for i in range(20):
            t = time.perf_counter()
            client.submit(_noop, i, pure=False).result()
            trips.append(time.perf_counter() - t)
        summary = run_archive(paths, out, client, jobs, params, quiet=True)
        # the same again: everything skipped, what remains is the run's fixed cost (code
        # version from the workers, reading the table, hashing, the final merge)
        rerun = run_archive(paths, out, client, jobs, params, quiet=True)
        if rerun.skipped != len(paths):   # the code changed during the benchmark
            print(f'WARNING: the rerun skipped {rerun.skipped} of {len(paths)} sessions: '
                  'its time is not the fixed cost alone', file=sys.stderr)
    return {'startup_s': up, 'wall_s': summary.wall_s, 'noop_ms': 1e3 * statistics.median(trips),
            'done': summary.done, 'failed': summary.failed, 'fixed_s': rerun.wall_s}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='3 sessions of 3 s, fit only')
    args = ap.parse_args(argv)
    from skate_ros.archive import ArchiveParams, ResultsTable, run_session

    n, duration, jobs = (3, 3.0, ('fit',)) if args.short else (24, 3.0, ('analyze', 'fit'))
    params = ArchiveParams.from_config()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix='skate-archive-bench-') as tmp:
        root = Path(tmp)
        paths = _sessions(root / 'sessions', n, duration)
        run_session(str(paths[0]), jobs, params)   # imports and caches warm, as on a worker
        start = time.perf_counter()
        direct = [run_session(str(p), jobs, params) for p in paths]
        direct_s = time.perf_counter() - start
        bad = [r for rows in direct for r in rows if r['status'] != 'ok']
        assert not bad, bad[0]['error_traceback']
        table = ResultsTable(root / 'write-test')
        writes = []
        for rows in direct:
            t = time.perf_counter()
            table.write_part(rows)
            writes.append(time.perf_counter() - t)
        one = _on_cluster(1, paths, root / 'one', jobs, params)
        two = _on_cluster(2, paths, root / 'two', jobs, params)
    load1 = os.getloadavg()[0]
    per_direct = direct_s / n
    overhead_ms = 1e3 * (one['wall_s'] - one['fixed_s'] - direct_s) / n
    lines = [
        f'{n} sessions of {duration:g} s (trial 5, 120 Hz, C3D), jobs {", ".join(jobs)}; '
        f'{os.cpu_count()} cores, load average {load0:.2f} at the start, {load1:.2f} at the end '
        '(the machine is shared: figures are noisy).',
        '',
        '| run | wall s | per session s | sessions ok / failed | cluster start-up s |',
        '| --- | --- | --- | --- | --- |',
        f'| direct call, this process | {direct_s:.1f} | {per_direct:.2f} | {n} / 0 | - |',
        f'| LocalCluster, 1 worker | {one["wall_s"]:.1f} | {one["wall_s"] / n:.2f} | '
        f'{one["done"]} / {one["failed"]} | {one["startup_s"]:.1f} |',
        f'| LocalCluster, 2 workers | {two["wall_s"]:.1f} | {two["wall_s"] / n:.2f} | '
        f'{two["done"]} / {two["failed"]} | {two["startup_s"]:.1f} |',
        '',
        f'- 1 worker / 2 workers wall: **{one["wall_s"] / two["wall_s"]:.2f}x** '
        '(2 cores: 2.0 at best).',
        f'- Dask overhead per session (1-worker wall - fixed cost - direct wall) / {n}: '
        f'**{overhead_ms:.0f} ms** ({100 * overhead_ms / 1e3 / per_direct:.1f} % of a session\'s '
        f'direct cost); fixed cost of a run (a rerun that skips every session): '
        f'{one["fixed_s"]:.2f} s (1 worker), {two["fixed_s"]:.2f} s (2 workers).',
        f'- A no-op task\'s round trip (median of 20): {one["noop_ms"]:.1f} ms (1 worker), '
        f'{two["noop_ms"]:.1f} ms (2 workers); one part file written (Parquet, fsync, rename): '
        f'median {1e3 * statistics.median(writes):.1f} ms.',
    ]
    body = '\n'.join(lines)
    print(body)
    if not args.short:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from record import record
        print(f'recorded to {record("archive", "Archive runs on Dask: 1 and 2 workers", body)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
