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
