"""Write a benchmark's figures to docs/benchmarks/<name>.md, stamped with date, machine, command.

Full runs record; `--short` runs (the test command) only print, so the test command never
rewrites the docs. Each record also rewrites docs/BENCHMARKS.md, the index of every page
(test/test_benchmark_pages.py checks it lists exactly the pages there are).
"""
from __future__ import annotations

import os
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / 'docs' / 'benchmarks'
INDEX = DOCS.parent / 'BENCHMARKS.md'


def machine() -> str:
    """One line naming the machine the figures were measured on."""
    model = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = f', load average {os.getloadavg()[0]:.1f} at the end (other processes count)'
    except OSError:
        load = ''
    return (f'{os.cpu_count()} cores{", " + model if model else ""}, {platform.system()} '
            f'{platform.release()}, CPython {platform.python_version()}{load}')


def record(name: str, title: str, body: str, argv: list[str] | None = None) -> Path:
    """Write docs/benchmarks/<name>.md: a header (date, machine, command) and the Markdown body."""
    argv = sys.argv if argv is None else argv
    command = ' '.join(['./skate exec python', f'benchmarks/{Path(argv[0]).name}', *argv[1:]])
    stamp = datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    DOCS.mkdir(parents=True, exist_ok=True)
    path = DOCS / f'{name}.md'
    path.write_text(f'# {title}\n\nMeasured {stamp} on {machine()}.\n\nCommand: `{command}`\n\n'
                    f'{body.rstrip()}\n')
    INDEX.write_text(index_text())
    return path


def pages() -> list[tuple[str, str, str]]:
    """(file name, title, "Measured ..." line) of every recorded page, sorted by name."""
    out = []
    for page in sorted(DOCS.glob('*.md')):
        lines = page.read_text().splitlines()
        title = lines[0].lstrip('# ').strip() if lines else page.stem
        measured = next((ln for ln in lines if ln.startswith('Measured ')), '')
        out.append((page.name, title, measured))
    return out


def index_text() -> str:
    """docs/BENCHMARKS.md: one line per page, as the pages themselves say."""
    lines = ['# Benchmarks', '',
             'Each page is written by its benchmark script on a full run',
             '(`benchmarks/record.py`), with the date, the machine and the command; the test',
             'command runs them in short mode, which prints and records nothing. Re-run a page',
             'with its command.', '',
             '| page | what | measured |', '|---|---|---|']
    for name, title, measured in pages():
        lines.append(f'| [{name[:-3]}](benchmarks/{name}) | {title} | '
                     f'{measured.removeprefix("Measured ").rstrip(".")} |')
    return '\n'.join(lines) + '\n'
