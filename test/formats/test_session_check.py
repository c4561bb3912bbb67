"""Every session read passes one check (formats.session_io.check_session): what no consumer can
use is a FormatError naming the file, before the estimator, the fit or the residual analysis
see it. Also the bag metadata a reader trusts (metadata.yaml, custom_data)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from skate_ros.formats import read_session, write_session
from skate_ros.formats.csv_session import write_csv

from formats.session_factory import make_session

HEAD = '# skate_ros session v1, rate_hz=120, units=m\nt_s,frame,a_x,a_y,a_z,b_x,b_y,b_z\n'


def _csv(tmp_path, rows: list[str], head: str = HEAD):
    path = tmp_path / 's.csv'
    path.write_text(head + ''.join(r + '\n' for r in rows))
    return path


def _rows(n=5, t=None, frames=None, spacing=0.6):
    t = np.arange(n) / 120.0 if t is None else t
    frames = np.arange(1, n + 1) if frames is None else frames
    return [f'{float(t[i])!r},{int(frames[i])},0,0,0.1,{spacing},0,0.1' for i in range(n)]


@pytest.mark.parametrize('rows, match', [
    (_rows(frames=[1, 2, 3, 4, 2**63]), r's\.csv:7: frame 9223372036854775808 is outside'),
    (_rows(frames=[1, 2, 3, 4, 2**40]), r'frame numbers 1 \.\. 1099511627776 do not fit'),
    (_rows(frames=[-5, 2, 3, 4, 5]), r'frame -5 is outside|frame numbers -5'),
    (_rows(t=np.zeros(5)), r'frame times do not advance \(median step 0 s over 5 frames\)'),
    (_rows(t=np.array([0, 1, 2, 3, 1e300])), r'span more than'),
    (_rows(t=np.arange(5) * 8.333), r'typical frame step 8\.333 s does not match the rate 120'),
    (_rows(spacing=600.0), r'the markers span 600 m .* in m\): are the units right\?'),
    (_rows(spacing=0.0006), r'the markers span 0\.0006 m'),
    (_rows(spacing=1e300), r"marker 'b' at .* m is beyond 10000 m"),
])
def test_unusable_csv_sessions_are_refused(tmp_path, rows, match):
    path = _csv(tmp_path, rows)
    with pytest.raises(FormatError, match=match) as info:
        read_session(path)
    assert str(path) in str(info.value)


def test_millimetres_declared_as_metres_in_every_format(tmp_path):
    """The session in mm written as if it were m (a factor 1000 in the data): refused by name
    whatever the format (C3D, CSV, bag)."""
    s = make_session()
    wrong = Session(s.rate_hz, s.labels, s.t, s.frame_numbers, s.markers * 1000.0, s.force_n,
                    s.force_label, {})
    for name in ('x.c3d', 'x.csv', 'x.mcap'):
        write_session(wrong, tmp_path / name)
        with pytest.raises(FormatError, match=r'the markers span 6\d\d(\.\d+)? m .*units'):
            read_session(tmp_path / name)
    write_csv(s, tmp_path / 'right_mm.csv', units='mm')  # the same data declared right
    assert len(read_session(tmp_path / 'right_mm.csv')) == len(s)


def test_force_beyond_physics_is_refused(tmp_path):
    s = make_session()
    s.force_n[3] = 1e12
    write_session(s, tmp_path / 'f.csv')
    with pytest.raises(FormatError, match=r'frame 3: force 1000000000000.0 N is beyond'):
        read_session(tmp_path / 'f.csv')


def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, '-m', 'skate_ros.cli.main', *args],
                          capture_output=True, text=True, timeout=timeout)


def test_analysis_of_a_1e9_hz_session_is_an_error_not_a_crash(tmp_path):
    """POINT:RATE 1e9 made the residual analysis segfault: the reader refuses it."""
    s = make_session()
    path = tmp_path / 'fast.csv'
    write_session(Session(1e9, s.labels, s.t * 120 / 1e9, s.frame_numbers, s.markers, s.force_n,
                          s.force_label, {}), path)
    for command in ('analyze', 'fit'):
        result = _cli(command, str(path))
        assert result.returncode == 2, (command, result.stderr[-2000:])
        assert f'ERROR: {path}: capture rate 1e+09 Hz is not plausible' in result.stderr
        assert 'Traceback' not in result.stderr


def test_identification_of_constant_times_is_an_error_not_a_traceback(tmp_path):
    path = _csv(tmp_path, _rows(n=400, t=np.full(400, 5.0)))
    result = _cli('analyze', str(path))
    assert result.returncode == 2 and 'frame times do not advance' in result.stderr, \
        result.stderr[-2000:]
    assert 'Traceback' not in result.stderr


def _bag(tmp_path):
    path = tmp_path / 'bag'
    write_session(make_session(), path)
    return path


def _edit_metadata(bag, edit):
    meta = bag / 'metadata.yaml'
    doc = yaml.safe_load(meta.read_text())
    edit(doc['rosbag2_bagfile_information'])
    meta.write_text(yaml.safe_dump(doc))


@pytest.mark.parametrize('edit, match', [
    (lambda info: info.update(relative_file_paths=5), 'relative_file_paths must be a list'),
    (lambda info: info.update(relative_file_paths=[5]), 'relative_file_paths must be a list'),
    (lambda info: info.update(relative_file_paths='bag_0.mcap'),
     'relative_file_paths must be a list'),
    (lambda info: info.update(relative_file_paths=['../../etc/passwd']),
     'relative_file_paths must be a list of file names'),
    (lambda info: info.update(custom_data=[1, 2]), 'custom_data must map strings to strings'),
    (lambda info: info.update(custom_data={'skate_ros.rate_hz': 120.0}),
     'custom_data must map strings to strings'),
    (lambda info: info['custom_data'].update({'skate_ros.rate_hz': 'fast'}),
     "custom_data skate_ros.rate_hz = 'fast' is not a number"),
    (lambda info: info['custom_data'].update({'skate_ros.start_epoch_ns': '1.5e9x'}),
     "custom_data skate_ros.start_epoch_ns = '1.5e9x' is not a number"),
])
def test_metadata_yaml_of_the_wrong_types_is_an_error(tmp_path, edit, match):
    bag = _bag(tmp_path)
    _edit_metadata(bag, edit)
    with pytest.raises(FormatError, match=match):
        read_session(bag)


@pytest.mark.parametrize('text', [b'\xff\xfe not utf-8', b'- just\n- a list\n', b'{a: [1,',
                                  b'rosbag2_bagfile_information: 7\n'])
def test_metadata_yaml_that_is_not_metadata_is_an_error(tmp_path, text):
    bag = _bag(tmp_path)
    (bag / 'metadata.yaml').write_bytes(text)
    with pytest.raises(FormatError, match='metadata.yaml'):
        read_session(bag)
