"""docs/BENCHMARKS.md indexes exactly the pages the benchmarks wrote, each stamped with its date,
machine and the command that re-runs it."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# loaded from its file, not by putting benchmarks/ on sys.path: its archive.py and warnings.py
# would then shadow test/archive and the standard library's warnings in this process and in
# every process it spawns
_spec = importlib.util.spec_from_file_location('benchmark_record', ROOT / 'benchmarks' / 'record.py')
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)


def test_index_is_current():
    assert record.INDEX.read_text() == record.index_text(), \
        'docs/BENCHMARKS.md is out of date: it is rewritten by any full benchmark run'


def test_each_page_names_its_date_machine_and_a_command_that_exists():
    pages = sorted(record.DOCS.glob('*.md'))
    assert pages
    for page in pages:
        text = page.read_text()
        assert re.search(r'^Measured \d{4}-\d\d-\d\d \d\d:\d\d UTC on \d+ cores', text, re.M), page
        command = re.search(r'^Command: `\./skate exec python (benchmarks/\S+\.py)', text, re.M)
        assert command and (ROOT / command.group(1)).is_file(), page
