"""Every command in a fenced ``sh`` block of README.md and docs/*.md runs as written.

Each block's lines (backslash continuations joined, comments and blank lines skipped) run with
bash from the root of a copy of the repository (its tracked and untracked, not ignored, files:
what a fresh clone holds) using the environments ``./skate`` built (SKATE_VENV,
SKATE_JAZZY_VENV), so "from a fresh clone, after ./skate built its venv" is what is tested.
A command must exit 0. Commands that stream until stopped (the NatNet simulator, the nodes)
run together for a bounded time, then get Ctrl-C (SIGINT), and must stop within a few seconds
with no traceback. Placeholders (``<MOTIVE_IP>``) belong in ``text`` blocks, never in ``sh``.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
SH_BLOCK = re.compile(r'^```sh\n(.*?)^```', re.M | re.S)
# what streams until stopped: run for STREAM_S, then SIGINT
STREAMING = re.compile(
    r'\b(natnet-server|mocap_bridge|estimator|wobble_monitor|recorder|player)\b')
STREAM_S = 12.0
STOP_S = 20.0          # a node's clean shutdown on Ctrl-C, on a loaded 2-core machine
FINITE_TIMEOUT_S = 300.0
# the test command runs this test: CI runs it (.ci/run), so it is checked there, not here
RUN_ELSEWHERE = {'./skate test': ROOT / '.ci' / 'run'}
# a benchmark's short run: the test command runs every one (benchmarks/run_all.py --short)
SHORT_BENCHMARK = re.compile(r'^\./skate exec python benchmarks/(\w+)\.py --short$')


# the live demo keeps pace with a 120 Hz rider and says INCOMPLETE RUN (exit 1) when it
# cannot: it runs in a test of its own, with the machine to itself (marker `alone`)
LIVE = re.compile(r'^\./skate demo\b')


def run_elsewhere(command: str) -> bool:
    return (command in RUN_ELSEWHERE or bool(SHORT_BENCHMARK.match(command))
            or bool(LIVE.match(command)))


def commands(page: Path) -> list[str]:
    out = []
    for block in SH_BLOCK.findall(page.read_text(encoding='utf-8')):
        for line in block.replace('\\\n', ' ').splitlines():
            line = line.strip()
            if line and not line.startswith('#'):
                out.append(line)
    return out


PAGES_WITH_COMMANDS = [p for p in PAGES if commands(p)]


def test_the_readme_has_its_two_commands():
    readme = commands(ROOT / 'README.md')
    assert './skate demo' in readme and './skate test' in readme


def test_commands_run_elsewhere_are_run_there():
    for command, where in RUN_ELSEWHERE.items():
        assert command in where.read_text().splitlines(), (command, where)
    skate = (ROOT / 'skate').read_text()
    assert 'python benchmarks/run_all.py --short' in skate   # in `./skate test`
    run_all = (ROOT / 'benchmarks' / 'run_all.py').read_text()
    for page in PAGES:
        for command in commands(page):
            match = SHORT_BENCHMARK.match(command)
            if match:
                assert f"['{match.group(1)}.py']" in run_all, f'{page.name}: {command}'


def test_no_placeholder_in_a_command():
    for page in PAGES:
        for command in commands(page):
            assert not re.search(r'<[A-Z_]+>', command), f'{page.name}: {command}'


@pytest.fixture
def clone(tmp_path_factory):
    """A fresh copy for each page: a page's commands may write where another page's do."""
    dest = tmp_path_factory.mktemp('clone')
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.splitlines()
    for rel in files:
        if (ROOT / rel).is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dest / rel)
    return dest


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault('SKATE_VENV', str(ROOT / '.venv'))
    env.setdefault('SKATE_JAZZY_VENV', str(ROOT / '.venv-jazzy'))
    env.pop('CI', None)   # a command run by a user, not the CI rules of the test suite
    return env


def _start(command: str, cwd: Path, log: Path) -> subprocess.Popen:
    return subprocess.Popen(['bash', '-c', command], cwd=cwd, env=_env(),
                            stdout=log.open('w'), stderr=subprocess.STDOUT,
                            start_new_session=True, stdin=subprocess.DEVNULL)


def _run_finite(command: str, cwd: Path, log: Path) -> str | None:
    """Run a command that ends; its failure text, or None."""
    proc = _start(command, cwd, log)
    try:
        code = proc.wait(timeout=FINITE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        code = 'timeout'
    return None if code == 0 else f'{command}: exit {code}\n{log.read_text()[-2000:]}'


@pytest.mark.alone
def test_live_commands_run_as_written(clone, tmp_path):
    live = sorted({c for page in PAGES for c in commands(page) if LIVE.match(c)})
    assert live
    failures = [f for n, c in enumerate(live) if (f := _run_finite(c, clone, tmp_path / f'{n}.log'))]
    assert not failures, '\n\n'.join(failures)


# A page runs all its commands in turn (the README: analyze, warn-eval, bag-repair, replay, the
# streaming dry run...): several minutes on two cores, beyond pytest.ini's 300 s per test.
@pytest.mark.timeout(1200)
@pytest.mark.parametrize('page', PAGES_WITH_COMMANDS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_page_commands_run_as_written(page, clone, tmp_path):
    todo = [c for c in commands(page) if not run_elsewhere(c)]
    failures = []
    streams = []
    for n, command in enumerate(todo):
        log = tmp_path / f'{n}.log'
        if STREAMING.search(command):
            streams.append((command, _start(command, clone, log), log))
            time.sleep(1.0)        # in the order written (a server before its client)
            continue
        failure = _run_finite(command, clone, log)
        if failure:
            failures.append(failure)
    if streams:
        time.sleep(STREAM_S)
        for command, proc, log in streams:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for command, proc, log in streams:
            try:
                code = proc.wait(timeout=STOP_S)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                code = 'no clean stop within %g s' % STOP_S
            text = log.read_text()
            if code not in (0, -signal.SIGINT, 128 + signal.SIGINT) or 'Traceback' in text:
                failures.append(f'{command}: exit {code}\n{text[-2000:]}')
    assert not failures, '\n\n'.join(failures)
