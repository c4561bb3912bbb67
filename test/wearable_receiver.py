"""The host-built C receiver for the wearable tests: built once, run on bytes or a socket."""
from __future__ import annotations

import subprocess

import pytest

from skate_ros.core.errors import SkateError
from skate_ros.wearable import host


def built_receiver():
    """The receiver's path; a missing compiler is a skip that fails under CI=true."""
    if host.compiler() is None:
        pytest.skip('a C compiler (cc or gcc) is not installed')
    try:
        return host.build_host()
    except SkateError as exc:
        pytest.fail(str(exc))


def run_on_bytes(exe, data: bytes) -> list[tuple[str, dict[str, int]]]:
    """The receiver fed ``data`` on stdin (a byte stream, as from a serial line) until EOF."""
    out = subprocess.run([str(exe), 'stdin'], input=data, capture_output=True, timeout=30)
    assert out.returncode == 0, out.stderr
    return [host.parse_line(line) for line in out.stdout.decode().splitlines()]


def frames(lines) -> list[dict[str, int]]:
    return [f for kind, f in lines if kind == 'frame']


def stats(lines) -> dict[str, int]:
    return next(f for kind, f in lines if kind == 'stats')
