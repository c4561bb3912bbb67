"""Headless Chromium driven through chromedriver's W3C WebDriver protocol (HTTP + JSON, no
client library): open a page, read its text, take a screenshot. Debian's packages
(``chromium``, ``chromium-driver``); no browser is downloaded."""
from __future__ import annotations

import base64
import json
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader',
        '--use-angle=swiftshader', '--disable-background-networking',
        '--disable-component-update', '--disable-sync', '--no-first-run',
        '--disable-dev-shm-usage']


def missing() -> str | None:
    """Why a browser cannot run here, or None."""
    for tool in ('chromium', 'chromedriver'):
        if shutil.which(tool) is None:
            return f'{tool} is not installed (apt-get install -y chromium chromium-driver)'
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Browser:
    def __init__(self, width: int = 1600, height: int = 1000):
        self.port = _free_port()
        self.profile = tempfile.mkdtemp(prefix='skate_view_chromium_')
        self.driver = subprocess.Popen(['chromedriver', f'--port={self.port}'],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.base = f'http://127.0.0.1:{self.port}'
        deadline = time.monotonic() + 30.0
        while True:
            try:
                self._call('GET', '/status')
                break
            except (urllib.error.URLError, ConnectionError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        caps = {'capabilities': {'alwaysMatch': {
            'browserName': 'chrome',
            'goog:chromeOptions': {'binary': shutil.which('chromium'), 'args': ARGS + [
                f'--user-data-dir={self.profile}', f'--window-size={width},{height}']}}}}
        self.session = self._call('POST', '/session', caps)['sessionId']

    def _call(self, method: str, path: str, body: dict | None = None, timeout: float = 300.0):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={'Content-Type': 'application/json'})
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return json.loads(r.read())['value']

    def open(self, url: str) -> None:
        self._call('POST', f'/session/{self.session}/url', {'url': url})

    def script(self, source: str):
        return self._call('POST', f'/session/{self.session}/execute/sync',
                          {'script': source, 'args': []})

    def screenshot(self, path: Path) -> bytes:
        png = base64.b64decode(self._call('GET', f'/session/{self.session}/screenshot'))
        Path(path).write_bytes(png)
        return png

    def close(self) -> None:
        try:
            self._call('DELETE', f'/session/{self.session}', timeout=30.0)
        except Exception:   # the browser may be gone already; the driver is stopped below
            pass
        self.driver.terminate()
        try:
            self.driver.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.driver.kill()
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
