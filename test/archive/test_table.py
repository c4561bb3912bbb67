"""The results table under concurrent writers: real processes writing part files and merging
them at the same time, a reader in between, a writer killed mid-write; nothing lost, nothing
doubled, every file whole."""
from __future__ import annotations

import csv
import multiprocessing
import os

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from archive.table_writer import PARTS_PER_WRITER, WRITERS, write_rows
from skate_ros.archive.table import ResultsTable, concat, latest_rows, rows_to_table

def test_concurrent_writers_and_merges_lose_nothing(tmp_path):
    ctx = multiprocessing.get_context('spawn')
    procs = [ctx.Process(target=write_rows, args=(str(tmp_path), i)) for i in range(WRITERS)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    table = ResultsTable(tmp_path)
    expected = {f'w{i}/s{k}' for i in range(WRITERS) for k in range(PARTS_PER_WRITER)}
    rows = table.rows()
    assert sorted(r['file'] for r in rows) == sorted(expected)
    merged = table.compact()
    assert merged.num_rows == len(expected)
    assert not list((tmp_path / 'parts').glob('*.parquet'))
    on_disk = pq.read_table(tmp_path / 'results.parquet')
    assert sorted(on_disk.column('file').to_pylist()) == sorted(expected)
    with open(tmp_path / 'results.csv', newline='') as fh:
        assert sorted(r['file'] for r in csv.DictReader(fh)) == sorted(expected)
    # each writer's own column holds its values; the other writers' rows are null there
    for i in range(WRITERS):
        values = [r[f'fit.x{i}'] for r in on_disk.to_pylist() if r['file'].startswith(f'w{i}/')]
        assert sorted(values) == [float(k) for k in range(PARTS_PER_WRITER)]


def test_a_half_written_part_is_ignored_and_later_removed(tmp_path):
    table = ResultsTable(tmp_path, stale_tmp_s=0.0)
    table.write_part([{'file': 'a', 'job': 'fit', 'status': 'ok', 'content_hash': 'h',
                       'code_version': 'v', 'finished_at': 't'}])
    # what a writer killed between writing and renaming leaves: a truncated hidden temp file
    stale = tmp_path / 'parts' / '.20260101T000000Z-dead.parquet.123.abcd.tmp'
    stale.write_bytes(b'PAR1\x00\x01')
    assert [r['file'] for r in table.rows()] == ['a']
    table.compact()
    assert not stale.exists()
    assert [r['file'] for r in table.rows()] == ['a']


def test_the_latest_row_of_a_key_wins_and_rows_without_a_hash_stay_apart():
    rows = [
        {'file': 'x', 'job': 'fit', 'content_hash': 'h', 'code_version': 'v',
         'finished_at': '2026-01-01T00:00:01', 'status': 'error'},
        {'file': 'x-copy', 'job': 'fit', 'content_hash': 'h', 'code_version': 'v',
         'finished_at': '2026-01-01T00:00:02', 'status': 'ok'},
        {'file': 'x', 'job': 'fit', 'content_hash': 'h', 'code_version': 'v2',
         'finished_at': '2026-01-01T00:00:00', 'status': 'ok'},
        {'file': 'u1', 'job': 'fit', 'content_hash': None, 'code_version': 'v',
         'finished_at': '2026-01-01T00:00:00', 'status': 'error'},
        {'file': 'u2', 'job': 'fit', 'content_hash': None, 'code_version': 'v',
         'finished_at': '2026-01-01T00:00:00', 'status': 'error'},
    ]
    out = latest_rows(rows_to_table(rows)).to_pylist()
    assert sorted((r['file'], r['code_version'], r['status']) for r in out) == [
        ('u1', 'v', 'error'), ('u2', 'v', 'error'), ('x', 'v2', 'ok'), ('x-copy', 'v', 'ok')]


def test_columns_of_different_kinds_are_merged_as_text():
    a = rows_to_table([{'file': 'a', 'job.k': 1.5}])
    b = rows_to_table([{'file': 'b', 'job.k': 'n/a'}])
    c = rows_to_table([{'file': 'c', 'job.k': None}])
    merged = concat([a, b, c])
    assert merged.schema.field('job.k').type == pa.string()
    assert merged.column('job.k').to_pylist() == ['1.5', 'n/a', None]
    mixed = rows_to_table([{'v': 1.0}, {'v': 'text'}])
    assert mixed.column('v').to_pylist() == ['1.0', 'text']


def test_a_file_where_the_table_should_be_is_refused(tmp_path):
    from skate_ros.core.errors import FormatError
    path = tmp_path / 'results.parquet'
    path.write_bytes(b'')
    with pytest.raises(FormatError, match='must be a directory'):
        ResultsTable(path)


def test_a_damaged_merged_table_is_reported(tmp_path):
    from skate_ros.core.errors import FormatError
    table = ResultsTable(tmp_path)
    (tmp_path / 'results.parquet').write_bytes(b'not parquet')
    with pytest.raises(FormatError, match='not a readable results table'):
        table.read()
    assert os.listdir(tmp_path)
