"""The host-built receiver: firmware/skate_wearable.c and firmware/host/skw_host.c compiled with
the system C compiler (cc or gcc), and the lines it prints read back.

The build is cached by the sources' hash in the temporary directory, so the tests and
``skate-ros wearable-sim`` compile once per change of the firmware.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from skate_ros.core.errors import SkateError

FIRMWARE = Path(__file__).resolve().parents[2] / 'firmware'
SOURCES = ('skate_wearable.c', 'skate_wearable.h', 'host/skw_host.c')
CFLAGS = ('-std=c99', '-O2', '-Wall', '-Wextra', '-Wpedantic', '-Werror')


def compiler() -> str | None:
    """The system C compiler: $CC, else cc, else gcc (None if there is none)."""
    for name in (os.environ.get('CC'), 'cc', 'gcc'):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def build_host(out_dir: str | Path | None = None) -> Path:
    """The receiver's executable, compiled if its sources changed.

    Raises:
        SkateError: no C compiler, the firmware sources are missing (a source checkout is
            needed: they are not installed with the package), or the build failed.
    """
    cc = compiler()
    if cc is None:
        raise SkateError('no C compiler (cc or gcc) is installed: the wearable receiver is '
                         'built from firmware/ with it (apt-get install gcc)')
    missing = [s for s in SOURCES if not (FIRMWARE / s).is_file()]
    if missing:
        raise SkateError(f'firmware sources not found under {FIRMWARE}: {missing} (the '
                         'receiver builds from a source checkout)')
    digest = hashlib.sha256(b''.join((FIRMWARE / s).read_bytes() for s in SOURCES)
                            + ' '.join(CFLAGS).encode()).hexdigest()[:16]
    out = Path(out_dir or Path(tempfile.gettempdir()) / 'skate_ros_firmware')
    out.mkdir(parents=True, exist_ok=True)
    exe = out / f'skw_host-{digest}'
    if exe.is_file():
        return exe
    tmp = out / f'.skw_host-{digest}-{os.getpid()}'
    cmd = [cc, *CFLAGS, '-o', str(tmp), str(FIRMWARE / 'host/skw_host.c'),
           str(FIRMWARE / 'skate_wearable.c')]
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        raise SkateError(f'building the wearable receiver failed: {" ".join(cmd)}\n'
                         f'{run.stderr.strip()}')
    os.replace(tmp, exe)   # atomic: parallel builds never see half a file
    return exe


_FIELDS = re.compile(r'(\w+)=(-?\d+)')


def parse_line(line: str) -> tuple[str, dict[str, int]]:
    """One line the receiver printed -> (kind, its integer fields): ``frame``, ``motor``,
    ``drop``, ``silence``, ``stats``, ``listening``."""
    kind, _, rest = line.strip().partition(' ')
    return kind, {k: int(v) for k, v in _FIELDS.findall(rest)}


class Receiver:
    """The host-built receiver playing the device, on the far side of a pseudo-terminal pair
    (the link writes to its tty side; the receiver reads the other) or on a UDP port.

    ``lines`` holds (kind, fields, raw line) in arrival order; ``on_line`` sees each raw line
    as it comes (``skate-ros wearable-sim`` prints them).
    """

    def __init__(self, cmd: list[str], stdin=None, on_line=None):
        import threading
        self.on_line = on_line
        self.lines: list[tuple[str, dict[str, int], str]] = []
        self._lock = threading.Lock()
        self.proc = subprocess.Popen(cmd, stdin=stdin if stdin is not None else
                                     subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
        self.port: int | None = None
        self.path: str | None = None
        self._fds: list[int] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    @classmethod
    def pty(cls, exe: Path, baud: int = 115200, link_path: str | Path | None = None,
            on_line=None) -> 'Receiver':
        """A new pty pair: its tty side (``path``; ``link_path`` is made a symlink to it, as
        /dev/serial/by-id names a device) set raw at ``baud``, the receiver on the other."""
        import termios
        import tty
        master, slave = os.openpty()
        tty.setraw(slave)
        attrs = termios.tcgetattr(slave)
        speed = getattr(termios, f'B{baud}')
        attrs[4] = attrs[5] = speed   # ispeed, ospeed
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        r = cls([str(exe), 'stdin'], stdin=master, on_line=on_line)
        r._fds = [master, slave]   # the slave held open: a pty with no tty side reads EIO
        r.path = os.ttyname(slave)
        if link_path is not None:
            tmp = Path(f'{link_path}.new')
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(r.path)
            os.replace(tmp, link_path)
        return r

    @classmethod
    def udp(cls, exe: Path, port: int = 0, address: str = '127.0.0.1',
            on_line=None) -> 'Receiver':
        import time
        r = cls([str(exe), 'udp', str(port), address], on_line=on_line)
        deadline = time.monotonic() + 10.0
        while r.port is None and r.proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if r.port is None:
            r.close()
            raise SkateError(f'the receiver could not listen on UDP {address}:{port}')
        return r

    def _read(self) -> None:
        for raw in self.proc.stdout:
            kind, fields = parse_line(raw)
            if kind == 'listening':
                self.port = fields['port']
            with self._lock:
                self.lines.append((kind, fields, raw.rstrip('\n')))
            if self.on_line is not None:
                self.on_line(raw.rstrip('\n'))

    def of_kind(self, kind: str) -> list[dict[str, int]]:
        with self._lock:
            return [f for k, f, _ in self.lines if k == kind]

    def close(self) -> dict[str, int]:
        """Stop the receiver (its device unplugged); its final counts."""
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._thread.join(timeout=10)
        for fd in self._fds:
            os.close(fd)
        self._fds = []
        stats = self.of_kind('stats')
        return stats[-1] if stats else {}
