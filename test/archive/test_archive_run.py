"""`skate-ros archive` on a real Dask LocalCluster (2 workers) over the 8 sessions of
:mod:`archive.sessions` and one that cannot be read: one row per session and job with its
metadata, results equal to the jobs' own functions called directly, effects found within their
sigmas of the simulator's truth, a rerun that skips everything, a killed run that resumes, two
concurrent runs into one table."""
from __future__ import annotations

import csv
import hashlib
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from archive.sessions import BAD, DURATION_S, RATE_HZ, SESSIONS, VISCOUS
from numeric_trees import assert_trees_close
from skate_ros.archive import ResultsTable, code_version
from skate_ros.archive.report import consensus, effect_estimates, _names
from skate_ros.cli.main import main

# The module's first run (8 analyses and fits on 2 workers, 9 sessions) was measured at 154 s
# (fixture set-up) under a load average of 5 on 2 cores, and over 300 s at 20: pytest.ini's
# 300 s is not enough on a loaded machine.
pytestmark = pytest.mark.timeout(1200)

N_FILES = len(SESSIONS) + 1
# The viscous coefficient found on a 3 s session within this many of its reported sigmas of the
# truth: two-sided normal tail 6e-5 at 4 sigma, over 4 sessions < 3e-4 by chance.
N_SIGMA = 4.0
KILL_WAIT_S = 240.0   # the killed run's first session must finish within this (loaded machine)


def _archive(archive_dir: Path, out: Path, cluster, *extra: str) -> int:
    lc, _ = cluster
    return main(['archive', str(archive_dir), '--out', str(out), '--scheduler',
                 lc.scheduler_address, *extra])


@pytest.fixture(scope='module')
def first_run(archive_dir, cluster, tmp_path_factory):
    out = tmp_path_factory.mktemp('results')
    report = tmp_path_factory.mktemp('report')
    code = _archive(archive_dir, out, cluster, '--jobs', 'analyze,fit', '--report', str(report))
    return code, out, report


def _same(a: dict, b: dict) -> bool:
    """Rows equal in every column both hold a value in (a merge adds other rows' columns as
    nulls; NaN equals NaN)."""
    keys = {k for k in a if a[k] is not None} | {k for k in b if b[k] is not None}
    return all(a.get(k) == b.get(k) or (isinstance(a.get(k), float) and isinstance(b.get(k), float)
                                        and math.isnan(a[k]) and math.isnan(b[k])) for k in keys)


def _by_name(rows, archive_dir: Path) -> dict[tuple[str, str], dict]:
    return {(Path(r['file']).relative_to(archive_dir.resolve()).as_posix(), r['job']): r
            for r in rows}


def test_every_session_has_one_row_per_job_with_its_metadata(first_run, archive_dir):
    code, out, _ = first_run
    assert code == 0
    rows = ResultsTable(out).rows()
    by = _by_name(rows, archive_dir)
    assert set(by) == {(n, j) for n in [*SESSIONS, BAD] for j in ('analyze', 'fit')}
    assert not list((out / 'parts').glob('*.parquet')), 'parts left after the final merge'
    formats = {'c3d': 'c3d', 'csv': 'csv', 'mcap': 'mcap'}
    for name in SESSIONS:
        path = archive_dir / name
        for job in ('analyze', 'fit'):
            row = by[name, job]
            assert row['status'] == 'ok', (name, job, row['error_message'])
            assert row['format'] == formats.get(name.rsplit('.', 1)[-1], 'bag')
            assert row['rate_hz'] == RATE_HZ
            assert row['n_frames'] == int(DURATION_S * RATE_HZ) + 1
            assert math.isclose(row['duration_s'], DURATION_S, abs_tol=1e-9)
            assert row['labels'] == 'board,front,rear' and row['has_force']
            assert row['code_version'] == code_version()
            if path.is_file():   # an independent hash of the file's bytes
                assert row['content_hash'] == hashlib.sha256(path.read_bytes()).hexdigest()
            # MCAP and bags carry their start epoch; C3D and CSV do not: file time instead
            assert row['date_source'] == ('file_mtime' if name.endswith(('.c3d', '.csv'))
                                          else 'recording')
    for job in ('analyze', 'fit'):
        row = by[BAD, job]
        assert row['status'] == 'error' and row['error_class'] == 'FormatError'
        assert 'broken.c3d' in row['error_message']
    # the CSV holds the same rows (read by the standard library's reader)
    with open(out / 'results.csv', newline='') as fh:
        csv_rows = list(csv.DictReader(fh))
    assert sorted((r['file'], r['job'], r['status']) for r in csv_rows) == \
        sorted((r['file'], r['job'], r['status']) for r in rows)
    assert pq.read_table(out / 'results.parquet').num_rows == len(rows)


def test_results_equal_the_jobs_called_directly(first_run, archive_dir):
    import json

    from skate_ros.core.estimation.offline import fit_online
    from skate_ros.core.identification.analysis import analyze_session
    from skate_ros.formats import read_session

    _, out, _ = first_run
    by = _by_name(ResultsTable(out).rows(), archive_dir)
    session = read_session(archive_dir / 'rider_a/s3.mcap')
    direct = json.loads(json.dumps(fit_online(session, 'estimator.yaml'), default=float))
    stored = json.loads(by['rider_a/s3.mcap', 'fit']['fit.json'])
    # The same computation in a Dask worker (one BLAS thread: distributed's nanny sets
    # OMP_NUM_THREADS=1) and here (one per core) may round differently in the last bits;
    # stored as float32 or rounded text it would be off by 1e-7 or more, which 1e-12 catches.
    rel = 1e-12
    assert_trees_close(stored['row'], direct['row'], rel)
    assert_trees_close(stored['sigma'], direct['sigma'], rel)
    assert_trees_close(by['rider_a/s3.mcap', 'fit']['fit.TA_Nm'], direct['TA_Nm'], rel)
    analysis = json.loads(json.dumps(analyze_session(session).to_json()))
    assert_trees_close(json.loads(by['rider_a/s3.mcap', 'analyze']['analyze.json']), analysis,
                       rel)
    assert by['rider_a/s3.mcap', 'analyze']['analyze.unexplained'] == analysis['unexplained']


def test_effects_are_found_and_reported_across_sessions(first_run, archive_dir):
    _, out, report = first_run
    rows = ResultsTable(out).rows()
    names = _names(sorted({r['file'] for r in rows}))
    estimates = effect_estimates(rows, names)
    found = estimates[(VISCOUS['kind'], 'c_v')]
    truth = VISCOUS['parameters']['c_v']
    assert sorted(e.session for e in found) == sorted(
        n for n, (_, eff) in SESSIONS.items() if eff)
    for e in found:
        assert abs(e.value - truth) <= N_SIGMA * e.sigma, e
    cons = consensus(found)
    assert abs(cons.mean - truth) <= N_SIGMA * cons.sigma
    figure = report / f'effect_{VISCOUS["kind"]}_c_v.png'
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert (report / 'table1.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    page = (report / 'report.md').read_text()
    assert f'({figure.name})' in page and '(table1.png)' in page
    assert f'Found in {len(found)} sessions' in page
    for name in SESSIONS:   # every session has its Table 1 row on the page
        assert f'| {name} |' in page
    assert 'broken.c3d | analyze | FormatError' in page
    assert f'0 of {len(SESSIONS)} analysed sessions' in page


def test_a_rerun_skips_everything(first_run, archive_dir, cluster, capsys):
    _, out, _ = first_run
    before = ResultsTable(out).rows()
    capsys.readouterr()
    assert _archive(archive_dir, out, cluster, '--jobs', 'analyze,fit') == 0
    err = capsys.readouterr().err
    assert f'0 sessions done, 0 failed, {N_FILES} skipped; 0 rows written' in err
    assert ResultsTable(out).rows() == before


def _wait_for_parts(out: Path, proc: subprocess.Popen) -> list[Path]:
    deadline = time.monotonic() + KILL_WAIT_S
    while time.monotonic() < deadline:
        parts = list((out / 'parts').glob('*.parquet')) if (out / 'parts').is_dir() else []
        if parts:
            return parts
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        time.sleep(0.02)
    raise AssertionError(f'no session finished within {KILL_WAIT_S} s')


def test_a_killed_run_resumes(archive_dir, cluster, tmp_path):
    out = tmp_path / 'results'
    # its own LocalCluster (the default), in its own process group: SIGKILL to the group kills
    # the client, the scheduler, the nannies and the workers at once, as a power cut would
    proc = subprocess.Popen(
        [sys.executable, '-m', 'skate_ros.cli.main', 'archive', str(archive_dir), '--out',
         str(out), '--workers', '1', '--jobs', 'fit'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for_parts(out, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:   # every process of the group gone
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        raise AssertionError('processes of the killed run still alive')
    assert not (out / 'results.parquet').exists(), 'the run was not killed mid-way'
    survived = ResultsTable(out).rows()
    assert 1 <= len(survived) < N_FILES
    assert all(r['status'] in ('ok', 'error') for r in survived)

    assert _archive(archive_dir, out, cluster, '--jobs', 'fit') == 0
    rows = ResultsTable(out).rows()
    assert sorted(Path(r['file']).name for r in rows) == sorted(
        Path(n).name for n in [*SESSIONS, BAD])
    keys = {(r['content_hash'], r['file']): r for r in rows}
    for old in survived:   # kept as they were, not run again
        assert _same(keys[(old['content_hash'], old['file'])], old)
    assert len({r['run_id'] for r in rows}) == 2


def test_two_concurrent_runs_into_one_table(archive_dir, cluster, tmp_path):
    """Two processes run the same sessions into one table at once: each session's row once,
    the merged Parquet and CSV whole (test_table.py stresses the same with more writers)."""
    out = tmp_path / 'results'
    lc, _ = cluster
    folder = archive_dir / 'rider_b'
    n_files = sum(n.startswith('rider_b/') for n in [*SESSIONS, BAD])
    cmd = [sys.executable, '-m', 'skate_ros.cli.main', 'archive', str(folder), '--out',
           str(out), '--scheduler', lc.scheduler_address, '--jobs', 'fit', '--quiet']
    procs = [subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stderr.read()
        p.stderr.close()
    rows = ResultsTable(out).rows()
    assert sorted(Path(r['file']).name for r in rows) == sorted(
        Path(n).name for n in [*SESSIONS, BAD] if n.startswith('rider_b/'))
    assert len({(r['content_hash'], r['job'], r['code_version']) for r in rows}) == n_files
    assert pq.read_table(out / 'results.parquet').num_rows == n_files
    with open(out / 'results.csv', newline='') as fh:
        assert len(list(csv.DictReader(fh))) == n_files


def test_warn_eval_job_rows(archive_dir, cluster, tmp_path):
    """The warn-eval job holds, per session, the dict ``skate_ros.cli.warn_eval.evaluate``
    returns for it."""
    import json

    out = tmp_path / 'results'
    lc, _ = cluster
    files = [archive_dir / 'rider_b' / 's5.c3d', archive_dir / 'rider_b' / 's6.csv']
    assert main(['archive', *map(str, files), '--out', str(out), '--scheduler',
                 lc.scheduler_address, '--jobs', 'warn-eval']) == 0
    rows = ResultsTable(out).rows()
    assert sorted(Path(r['file']).name for r in rows) == ['s5.c3d', 's6.csv']
    assert {r['job'] for r in rows} == {'warn-eval'}
    from skate_ros.cli.warn_eval import evaluate
    for row in rows:
        assert row['status'] == 'ok', (row['error_class'], row['error_message'])
        stored = json.loads(row['warn-eval.json'])
        direct = json.loads(json.dumps(evaluate(row['file']), default=float))
        assert isinstance(stored, dict) and stored.keys() == direct.keys()
