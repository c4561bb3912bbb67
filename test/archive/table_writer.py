"""A writer process of test_table.py (a module of its own: spawned processes import it)."""
from __future__ import annotations

from skate_ros.archive.table import ResultsTable

WRITERS = 3
PARTS_PER_WRITER = 12


def write_rows(root: str, index: int) -> None:
    table = ResultsTable(root)
    for k in range(PARTS_PER_WRITER):
        # different columns per writer (as different jobs have), one row per part
        table.write_part([{'file': f'w{index}/s{k}', 'job': 'fit', 'status': 'ok',
                           'content_hash': f'{index}-{k}', 'code_version': 'v1',
                           'finished_at': f'2026-01-01T00:00:{k:02d}', f'fit.x{index}': float(k)}])
        if k % 3 == 2:
            table.compact()
        else:
            assert len(table.read()) >= k + 1
