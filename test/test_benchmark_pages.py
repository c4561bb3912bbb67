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


def test_no_benchmark_script_shadows_a_module():
    """`python benchmarks/x.py` puts benchmarks/ first on sys.path, so a script named like an
    installed or standard module hides it from every benchmark (a coverage.py once hid
    coverage.py's package from numba, which imports it). Modules Python loads at start-up,
    before sys.path is read (warnings), cannot be hidden so."""
    import importlib.machinery
    import sys
    loaded_at_start = set(sys.builtin_module_names) | {'warnings'}
    # the installed and standard modules: sys.path without this tree (pytest puts test/ on it)
    installed = [p for p in sys.path if not Path(p or '.').resolve().is_relative_to(ROOT)]
    shadowing = []
    for script in sorted((ROOT / 'benchmarks').glob('*.py')):
        name = script.stem
        if name in loaded_at_start:
            continue
        if name in sys.stdlib_module_names or \
                importlib.machinery.PathFinder.find_spec(name, installed) is not None:
            shadowing.append(script.name)
    assert not shadowing, f'benchmark scripts named like a module: {shadowing}'
