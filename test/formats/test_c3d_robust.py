"""Malformed C3D files: an error naming the file and what is wrong, never a crash or a hang.

Every read of a malformed file runs in a worker process (test/fuzz/isolated.py): a reader that
segfaults or hangs fails the test instead of killing pytest."""
from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from skate_ros.core.errors import FormatError
from skate_ros.formats import write_session
from skate_ros.formats.c3d import _read_in_child
from skate_ros.formats.c3d_check import check_c3d
from skate_ros.formats.settings import c3d_params
from skate_ros.core.params import with_overrides

from formats.session_factory import make_session
from fuzz.isolated import IsolatedReader, config_with

# ezc3d's child time limit in these tests; the worker's own limit is well above it, so a
# 'hang' answer means something other than ezc3d ran away
CHILD_LIMIT_S = 3.0
WORKER_LIMIT_S = 30.0


@pytest.fixture(scope='module')
def c3d_file(tmp_path_factory):
    """A real C3D file: the standard synthetic session written by write_c3d (ezc3d)."""
    path = tmp_path_factory.mktemp('c3d') / 'session.c3d'
    write_session(make_session(), path)
    return path


@pytest.fixture(scope='module')
def reader(tmp_path_factory):
    with IsolatedReader(WORKER_LIMIT_S,
                        config_with(tmp_path_factory.mktemp('cfg'), CHILD_LIMIT_S)) as r:
        yield r


def _variant(tmp_path, data: bytes, name: str = 'bad.c3d'):
    path = tmp_path / name
    path.write_bytes(data)
    return path


# 519: inside the parameter section (ezc3d segfaults); 785: mid-record (ezc3d loops for
# ever); 2000: inside the data (ezc3d reads 8 frames without a word); -100: the last frame cut
@pytest.mark.parametrize('cut', [0, 100, 519, 785, 1100, 2000, -100])
def test_truncated_c3d_is_an_error_naming_the_file(reader, c3d_file, tmp_path, cut):
    data = c3d_file.read_bytes()
    layout = check_c3d(c3d_file, 2e4, 10**8)
    end = layout.data_offset + layout.frames * layout.frame_bytes  # then padding to a block
    path = _variant(tmp_path, data[:cut] if cut >= 0 else data[:end + cut])
    answer = reader.read('session', path)
    assert answer['outcome'] == 'error', answer
    assert answer['type'] == 'FormatError' and str(path) in answer['message']


def test_truncated_data_says_how_many_frames_are_whole(c3d_file, tmp_path):
    data = c3d_file.read_bytes()
    layout = check_c3d(c3d_file, 2e4, 10**8)
    keep = layout.data_offset + 10 * layout.frame_bytes + 7  # 10 whole frames and a bit
    path = _variant(tmp_path, data[:keep])
    with pytest.raises(FormatError, match=r'truncated: 240 frames .* \(10 whole frames\)'):
        check_c3d(path, 2e4, 10**8)


def _rewritten(tmp_path, c3d_file, group, name, value):
    """The file with the data of one parameter overwritten in place (same type and size)."""
    data = bytearray(c3d_file.read_bytes())
    offset, dtype, dims = check_c3d(c3d_file, 2e4, 10**8).offsets[f'{group}:{name}']
    if dtype == -1:
        raw = ''.join(v.ljust(dims[0]) for v in value).encode('latin-1')
    else:
        raw = np.asarray(value, dtype={4: '<f4', 2: '<i2', 1: 'i1'}[dtype]).tobytes()
    data[offset:offset + len(raw)] = raw
    out = tmp_path / f'{group}_{name}.c3d'
    out.write_bytes(bytes(data))
    return out


@pytest.mark.parametrize('group, name, value, match', [
    ('SKATE_ROS', 'FIRST_FRAME', [math.nan, 1000.0], 'FIRST_FRAME holds a non-finite value'),
    ('SKATE_ROS', 'FIRST_FRAME', [0.0, 70000.0], 'is not two words'),
    ('SKATE_ROS', 'FIRST_FRAME', [0.5, 1.0], 'is not two words'),
    ('POINT', 'RATE', [1e9], 'POINT:RATE 1e\\+09 Hz is not a capture rate'),
    ('POINT', 'RATE', [math.nan], 'POINT:RATE is nan'),
    ('POINT', 'RATE', [-120.0], 'is not a capture rate'),
    ('POINT', 'UNITS', ['ft'], "POINT:UNITS 'ft' unknown"),
    ('POINT', 'LABELS', ['board', 'front', 'rexr'], r"\['rear'\] not in POINT:LABELS"),
    ('ANALOG', 'UNITS', ['V'], "analog 'FN' is in 'V'"),
])
def test_bad_parameter_is_an_error_naming_it(reader, c3d_file, tmp_path, group, name, value,
                                             match):
    path = _rewritten(tmp_path, c3d_file, group, name, value)
    answer = reader.read('session', path)
    assert answer['outcome'] == 'error', answer
    assert str(path) in answer['message']
    assert re.search(match, answer['message']), answer['message']


def test_a_single_value_first_frame_is_an_error(reader, c3d_file, tmp_path):
    import ezc3d
    c = ezc3d.c3d(str(c3d_file))
    c.add_parameter('SKATE_ROS', 'FIRST_FRAME', [1000.0])
    path = tmp_path / 'single.c3d'
    c.write(str(path))
    answer = reader.read('session', path)
    assert answer['outcome'] == 'error', answer
    assert re.search(r'FIRST_FRAME holds 1 value\(s\), expected 2', answer['message'])


def test_the_check_reads_what_ezc3d_reads(c3d_file):
    """Oracle: the Python parameter parser against ezc3d on a valid file."""
    import ezc3d
    c = ezc3d.c3d(str(c3d_file))
    layout = check_c3d(c3d_file, 2e4, 10**8)
    assert layout.processor == 'intel'
    assert layout.frames == c['data']['points'].shape[2] == 240
    assert layout.points == c['data']['points'].shape[1] == 3
    for group in ('POINT', 'ANALOG', 'SKATE_ROS'):
        for name, param in c['parameters'][group].items():
            if name.startswith('__'):
                continue
            mine, theirs = layout.params[group][name], param['value']
            if isinstance(mine, list):
                assert mine == [str(v).strip() for v in theirs], (group, name)
            else:
                np.testing.assert_allclose(mine, np.asarray(theirs, float).reshape(-1),
                                           rtol=1e-7, err_msg=f'{group}:{name}')


def test_a_crash_or_hang_of_ezc3d_is_an_error(c3d_file, tmp_path):
    """The safety net behind the check: ezc3d itself, in its child, on files the check refuses
    (cut at 519 bytes it segfaults, at 785 it never returns)."""
    data = c3d_file.read_bytes()
    params = with_overrides(c3d_params(), read_timeout_s=2.0)
    crash = _variant(tmp_path, data[:519], 'crash.c3d')
    with pytest.raises(FormatError, match=r'crash\.c3d: the C3D reader \(ezc3d\) died with '
                                          r'SIGSEGV'):
        _read_in_child(crash, params)
    hang = _variant(tmp_path, data[:785], 'hang.c3d')
    start = time.monotonic()
    with pytest.raises(FormatError, match=r'hang\.c3d: the C3D reader \(ezc3d\) did not finish '
                                          r'within 2 s'):
        _read_in_child(hang, params)
    # the child is killed at its limit (2 s), plus its start-up on a loaded machine
    assert time.monotonic() - start < 15.0


def test_bridge_on_a_malformed_c3d_exits_with_an_error(c3d_file, tmp_path):
    """The bridge's file source on the file ezc3d loops on: a clear error and exit code 2,
    no traceback, within seconds (the process used to spin, deaf to SIGINT)."""
    path = _variant(tmp_path, c3d_file.read_bytes()[:785], 'hang.c3d')
    proc = subprocess.Popen([sys.executable, '-m', 'skate_ros.nodes.mocap_bridge', '--ros-args',
                             '-p', 'source:=file', '-p', f'file:={path}'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        pytest.fail(f'the bridge did not exit on a malformed C3D file: {out[-500:]}')
    assert proc.returncode == 2, out
    assert f'ERROR: {path}' in out and 'Traceback' not in out, out
