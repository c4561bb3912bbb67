"""Write a benchmark's figures into docs/benchmarks/<name>.md, stamped with date, machine and command.

Full runs record; `--short` runs (the test command) only print, so the test command never
rewrites the docs. docs/BENCHMARKS.md links every recorded page.
"""
from __future__ import annotations

import os
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / 'docs' / 'benchmarks'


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
    return (f'{os.cpu_count()} cores{", " + model if model else ""}, {platform.system()} '
            f'{platform.release()}, CPython {platform.python_version()}')


def record(name: str, title: str, body: str, argv: list[str] | None = None) -> Path:
    """Write docs/benchmarks/<name>.md: a header (date, machine, command) and the Markdown body."""
    argv = sys.argv if argv is None else argv
    command = ' '.join(['./skate exec python', f'benchmarks/{Path(argv[0]).name}', *argv[1:]])
    stamp = datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    DOCS.mkdir(parents=True, exist_ok=True)
    path = DOCS / f'{name}.md'
    path.write_text(f'# {title}\n\nMeasured {stamp} on {machine()}.\n\nCommand: `{command}`\n\n'
                    f'{body.rstrip()}\n')
    return path
