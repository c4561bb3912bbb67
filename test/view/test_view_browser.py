"""The live web view as a person sees it: `skate-ros view --web` beside `skate-ros demo`,
opened in headless Chromium (Debian's package, driven through chromedriver): the page loads
the viewer (no error text, a canvas that is not blank) and the same session, saved with
`--save`, holds the board, the speed against the wobble speed and the warning band."""
from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip('rerun')   # the extra 'view' (./skate test installs it)
pytest.importorskip('datafusion')

from rerun.chunk import RrdReader  # noqa: E402

import chromium  # noqa: E402
from skate_ros.view import layout  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SHOT = os.environ.get('SKATE_VIEW_SCREENSHOT')   # where to keep the screenshot (docs/VIEW.md)
# A page still loading, or a viewer that failed, says so in its text.
NOT_LOADED = re.compile(r'error|failed|panic|loading|starting viewer|welcome to rerun', re.I)
# The viewer's panes are lines, text and plots on a flat background: the grey levels of a
# blank (one-colour) page vary by 0; the loaded layout's by more than 100 (of 255^2).
MIN_VARIANCE = 100.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _skate(*args: str, out=subprocess.PIPE) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
    return subprocess.Popen([sys.executable, '-m', 'skate_ros.cli.main', *args], cwd=ROOT,
                            env=env, stdout=out, stderr=subprocess.STDOUT, text=True)


def _url(viewer: subprocess.Popen, deadline_s: float) -> str:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        line = viewer.stdout.readline()
        m = re.search(r'serving the web viewer at (\S+)', line)
        if m:
            return m.group(1)
        if not line and viewer.poll() is not None:
            break
    raise AssertionError('the viewer never said where it serves')


@pytest.mark.alone
@pytest.mark.timeout(1200)
def test_the_live_view_of_a_demo_in_chromium(tmp_path):
    reason = chromium.missing()
    if reason:
        pytest.skip(reason)            # "is not installed": a failure under CI=true
    web, grpc = _free_port(), _free_port()
    rrd = tmp_path / 'live.rrd'
    viewer = _skate('view', '--web', '--port', str(web), '--grpc-port', str(grpc),
                    '--save', str(rrd), '--duration', '240')
    demo = None
    try:
        url = _url(viewer, 120.0)
        assert url.startswith(f'http://127.0.0.1:{web}/') and 'analytics=off' in url
        demo_log = (tmp_path / 'demo.log').open('w')
        demo = _skate('demo', '--duration', '20', '--out', str(tmp_path / 'demo'), out=demo_log)
        with chromium.Browser(1280, 800) as page:
            # software rendering in a headless browser: WebGL (the page's own switch)
            page.open(url + '&renderer=webgl')
            # 0, or 1 for an INCOMPLETE RUN on a busy machine: the view shows what was sent
            assert demo.wait(timeout=600) in (0, 1), (tmp_path / 'demo.log').read_text()
            shot = tmp_path / 'live.png'
            deadline = time.monotonic() + 400.0
            while True:   # the first frame comes once the viewer has started (slow on a CPU)
                page.screenshot(shot)
                text = page.script('return document.body.innerText')
                if not NOT_LOADED.search(text) or time.monotonic() > deadline:
                    break
                time.sleep(10.0)
            canvases = page.script("return document.querySelectorAll('canvas').length")
        assert not NOT_LOADED.search(text), text[:500]
        assert canvases >= 1
        from matplotlib.image import imread
        grey = imread(shot)[..., :3].mean(axis=2) * 255.0
        assert float(np.var(grey)) > MIN_VARIANCE, np.var(grey)
        if SHOT:
            Path(SHOT).write_bytes(shot.read_bytes())
    finally:
        for proc in (demo, viewer):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)    # Ctrl-C: the viewer closes its .rrd
                try:
                    proc.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    proc.kill()
    # the recording of what was shown: the board, the speed, the wobble speed, the band
    store = RrdReader(rrd).stream().collect()
    for entity in (layout.DECK, layout.CASTERS, layout.SPEED, layout.WOBBLE_SPEED,
                   layout.WARNING_LEVEL, layout.MARKERS):
        rows = store.reader(index='stamp', contents=f'/{entity}').to_arrow_table().num_rows
        assert rows > 0, entity
