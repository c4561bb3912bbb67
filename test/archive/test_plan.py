"""What a run still has to do, from the table's rows: skipped only with the same content, job
and code version and a final status; 'lost' always retried, 'error' with --retry-failed."""
from __future__ import annotations

import hashlib

from skate_ros.archive.runner import plan


def _files(tmp_path, n):
    paths = []
    for i in range(n):
        p = tmp_path / f's{i}.csv'
        p.write_bytes(b'x' * (10 + i))   # different sizes: the plan puts the largest first
        paths.append(p)
    return paths


def _row(path, job, status='ok', version='v1'):
    return {'file': str(path), 'job': job, 'status': status, 'code_version': version,
            'content_hash': hashlib.sha256(path.read_bytes()).hexdigest()}


def test_only_what_the_table_lacks_is_planned(tmp_path):
    a, b, c, d = _files(tmp_path, 4)
    rows = [_row(a, 'fit'), _row(a, 'analyze'),              # a: complete
            _row(b, 'fit'), _row(b, 'analyze', 'lost'),      # b: analyze lost -> again
            _row(c, 'fit', 'error'), _row(c, 'analyze', version='v0'),   # c: another code version
            ]
    tasks, skipped, duplicates = plan([a, b, c, d], ('analyze', 'fit'), rows, 'v1')
    assert skipped == 1 and duplicates == 0
    assert [(t.path.name, t.jobs) for t in tasks] == [
        ('s3.csv', ('analyze', 'fit')), ('s2.csv', ('analyze',)), ('s1.csv', ('analyze',))]
    tasks, skipped, _ = plan([a, b, c, d], ('analyze', 'fit'), rows, 'v1', retry_failed=True)
    assert ('s2.csv', ('analyze', 'fit')) in [(t.path.name, t.jobs) for t in tasks]
    # another code version: nothing is skipped
    tasks, skipped, _ = plan([a, b, c, d], ('analyze', 'fit'), rows, 'v2')
    assert skipped == 0 and all(t.jobs == ('analyze', 'fit') for t in tasks)


def test_a_copy_of_a_session_is_run_once(tmp_path):
    a, = _files(tmp_path, 1)
    copy = tmp_path / 'copy.csv'
    copy.write_bytes(a.read_bytes())
    tasks, skipped, duplicates = plan([a, copy], ('fit',), [], 'v1')
    assert [t.path for t in tasks] == [a] and duplicates == 1 and skipped == 0
