"""The project's text speaks of the software as it is: no development history.

README, docs, code, tests, config and scripts must not narrate how or when the software was
written (a numbered work session, a change or commit referred to, a target set elsewhere): git
log holds that.
"session" alone is a domain word (a recorded motion-capture session), so the patterns target
the history phrasings: a numbered session, the code of a run, a change or commit referred to.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HISTORY = re.compile('|'.join([
    r"\bsessions? \d+\b",                         # a numbered session or range of them
    r"\b(session|run|clone)'s code\b",            # the code of a numbered session
    r"\bof (this|the) (session|run)'s\b",
    r"\b(before|after|since|until) (this|the|that) (change|fix|commit|rewrite)\b",
    r"\b(before|since|in) (the )?(last|previous|earlier) (session|version|commit|design)\b",
    r"\b(earlier|previous|old|older) (design|version|code|commit)\b",
    r"\b(fails?|failed) on (the previous commit|[0-9a-f]{7,40})\b",
    r"\bthe (issue|brief)('s)?\b", r"\bissue #?\d+\b",
    r"\bnot (built|written|implemented) yet\b",
    r"\bre-?measured (on|with|after)\b",
    r"\bfresh clone of\b",
    r"\bno longer (comes|finds|uses|has|does|gives|needs|misses|passes)\b",
    r"\b(engineer|helper session|the session that)\b",
]), re.IGNORECASE)

TEXT_GLOBS = ('README.md', 'docs/**/*.md', 'skate_ros/**/*.py', 'test/**/*.py',
              'benchmarks/**/*.py', 'bags/*.py', 'config/*.yaml', 'requirements*.txt',
              'setup.py', 'package.xml', 'skate', '.ci/run', 'pytest.ini')
SELF = Path(__file__).resolve()


def _project_files() -> list[Path]:
    seen = set()
    for pattern in TEXT_GLOBS:
        for path in ROOT.glob(pattern):
            if path.is_file() and path.resolve() != SELF and '.venv' not in path.parts:
                seen.add(path)
    return sorted(seen)


def test_the_scan_covers_the_tree():
    files = {p.relative_to(ROOT).as_posix() for p in _project_files()}
    assert {'README.md', 'skate', 'skate_ros/core/estimation/ekf.py'} <= files
    assert any(f.startswith('docs/') for f in files) and any(f.startswith('test/') for f in files)


def test_the_patterns_catch_history_and_spare_the_domain_word():
    # the examples are assembled, so that this file holds no history phrase of its own
    s, n = 'session', ' 3'
    for text in (f"on a fresh clone of {s}{n}'s code", 'before ' + 'this change: 2.3 s',
                 "the " + "issue's target", 'fails on ' + '5a5a30a', f'{s}{n} measured 3.1 ms'):
        assert HISTORY.search(text), text
    for text in ('a recorded session as .mcap', 'the session starts at rest',
                 'steps no longer than max_step_s', 'sessions of trial 5'):
        assert not HISTORY.search(text), text


@pytest.mark.parametrize('path', _project_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_development_history(path):
    hits = [f'{path.relative_to(ROOT)}:{n}: {line.strip()}'
            for n, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1)
            if HISTORY.search(line)]
    assert not hits, 'development history in the project text:\n' + '\n'.join(hits)


DOC_NAME = re.compile(r'\b([A-Z][A-Z_]+\.md)\b')
LINK = re.compile(r'\]\(([^)#\s]+)(?:#[^)]*)?\)')


@pytest.mark.parametrize('path', _project_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_cited_pages_and_links_exist(path):
    """Every ``NAME.md`` the text cites is in the repository (at the root or in docs/), and
    every relative Markdown link resolves."""
    text = path.read_text(encoding='utf-8')
    missing = [name for name in sorted(set(DOC_NAME.findall(text)))
               if not ((ROOT / name).is_file() or (ROOT / 'docs' / name).is_file())]
    if path.suffix == '.md':
        missing += [link for link in LINK.findall(text) if '://' not in link
                    and not (path.parent / link).exists()]
    assert not missing, f'{path.relative_to(ROOT)} cites what the repository lacks: {missing}'
