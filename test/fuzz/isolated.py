"""Reading untrusted files in a separate Python process, so that a segfault or a hang of a
reader (ezc3d is C++) is a test failure, never a dead or stuck pytest.

:class:`IsolatedReader` keeps one worker process (``reader_worker.py``) and sends it one request
a line; each answer says what came out: ``ok``, ``error`` (one of the project's error classes,
with its message), ``unexpected`` (any other exception, with its traceback), ``crash`` (the
worker died, e.g. SIGSEGV) or ``hang`` (no answer within the time limit: the worker is killed).
A new worker replaces a dead one.
"""
from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

WORKER = Path(__file__).with_name('reader_worker.py')
REPO = Path(__file__).resolve().parents[2]


def config_with(tmp: Path, c3d_timeout_s: float) -> Path:
    """A copy of config/ whose ezc3d child time limit is ``c3d_timeout_s``."""
    out = tmp / 'config'
    if not out.exists():
        shutil.copytree(REPO / 'config', out)
    doc = yaml.safe_load((out / 'formats.yaml').read_text())
    c3d = doc['/**']['ros__parameters']['c3d']
    if 'read_timeout_s' in c3d:
        c3d['read_timeout_s'] = float(c3d_timeout_s)
    (out / 'formats.yaml').write_text(yaml.safe_dump(doc))
    return out


class IsolatedReader:
    """One worker process answering read requests; see the module docstring."""

    def __init__(self, limit_s: float, config_dir: Path | None = None):
        self.limit_s = limit_s
        # this tree's skate_ros, whatever the environment has installed
        self.env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
        if config_dir is not None:
            self.env['SKATE_ROS_CONFIG_DIR'] = str(config_dir)
        self.proc: subprocess.Popen | None = None

    def _start(self) -> subprocess.Popen:
        if self.proc is None or self.proc.poll() is not None:
            self.proc = subprocess.Popen([sys.executable, '-u', str(WORKER)], cwd=str(REPO),
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL, env=self.env, text=True)
            self._ask({'kind': 'ping'})  # imports done before the first timed request
        return self.proc

    def _ask(self, request: dict) -> dict:
        proc = self.proc
        proc.stdin.write(json.dumps(request) + '\n')
        proc.stdin.flush()
        deadline = time.monotonic() + self.limit_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                proc.kill()
                proc.wait()
                return {'outcome': 'hang', 'limit_s': self.limit_s}
            ready, _, _ = select.select([proc.stdout], [], [], left)
            if ready:
                line = proc.stdout.readline()
                if not line:
                    proc.wait()
                    return {'outcome': 'crash', 'returncode': proc.returncode}
                try:
                    answer = json.loads(line)
                except ValueError:  # something a library printed: not an answer
                    continue
                if isinstance(answer, dict) and 'outcome' in answer:
                    return answer

    def read(self, kind: str, path: str | Path, **extra) -> dict:
        """kind: 'session' (read_session), 'bag' (BagReader + every message), 'repair'
        (repair_bag to ``out``), 'bag_info' (the CLI command)."""
        self._start()
        start = time.monotonic()
        answer = self._ask({'kind': kind, 'path': str(path), **extra})
        answer['elapsed_s'] = time.monotonic() - start
        return answer

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> IsolatedReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
