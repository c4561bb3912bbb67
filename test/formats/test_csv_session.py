"""The session CSV reader: what it accepts, and each refusal naming the file, line and column."""
from __future__ import annotations

import numpy as np
import pytest

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from skate_ros.formats.csv_session import read_csv, write_csv

MAGIC = '# skate_ros session v1'
COLS = 't_s,frame,a_x,a_y,a_z,FN'


def _write(tmp_path, text: str):
    path = tmp_path / 'c.csv'
    path.write_text(text, encoding='utf-8')
    return path


@pytest.mark.parametrize('text, match', [
    (f'{MAGIC}, rate_hz=120, oops\n{COLS}\n', r"c\.csv:1: header item 'oops' is not key=value"),
    (f'{MAGIC}, rate_hz=abc\n{COLS}\n', r"c\.csv:1: column 'rate_hz': 'abc' is not a number"),
    (f'{MAGIC}, rate_hz=0\n{COLS}\n', r"c\.csv:1: rate_hz '0' is not a positive number"),
    (f'{MAGIC}, rate_hz=120\n', r'c\.csv: no column line'),
    (f'{MAGIC}, rate_hz=120\ntime,frame,a_x,a_y,a_z\n',
     r"c\.csv:2: columns must start with t_s,frame, got \['time', 'frame'\]$"),
    (f'{MAGIC}, rate_hz=120\nt_s,frame,a_x,b_x,b_y,b_z\n', r'c\.csv:2: column a_y missing'),
    (f'{MAGIC}, rate_hz=120\nt_s,frame,a_x,a_y,a_z,a_x\n', r'c\.csv:2: repeated column name'),
    (f'{MAGIC}, rate_hz=120\n{COLS}\nabc,1,0,0,0,1\n',
     r"c\.csv:3: column 't_s': 'abc' is not a number"),
])
def test_each_refusal_names_the_file_line_and_column(tmp_path, text, match):
    with pytest.raises(FormatError, match=match):
        read_csv(_write(tmp_path, text))


def test_an_unreadable_file_is_a_format_error(tmp_path):
    (tmp_path / 'c.csv').mkdir()
    with pytest.raises(FormatError, match=r'c\.csv: cannot read CSV: '):
        read_csv(tmp_path / 'c.csv')


def test_a_force_column_asked_for_must_be_there(tmp_path):
    path = _write(tmp_path, f'{MAGIC}, rate_hz=120\n{COLS}\n0,1,0,0,0,5\n')
    with pytest.raises(FormatError, match=r"c\.csv:2: no force column 'Fz'"):
        read_csv(path, force_label='Fz')
    assert read_csv(path, force_label='FN').force_n.tolist() == [5.0]


def test_what_the_reader_accepts(tmp_path):
    # a rate under 1 Hz, an indented comment, labels with underscores, the header's force label
    # holding '=' (a header value is everything after the first '=')
    path = _write(tmp_path, f'{MAGIC}, rate_hz=0.5, force_label=F=N\n'
                  't_s,frame,front_toe_x,front_toe_y,front_toe_z,F=N\n'
                  '0,9007199254740993,1,2,3,7\n   # an indented note\n'
                  '2,9007199254740994,4,5,6,8\n')
    s = read_csv(path)
    assert s.rate_hz == 0.5 and s.labels == ('front_toe',) and s.force_label == 'F=N'
    assert s.force_n.tolist() == [7.0, 8.0]
    # frame numbers held as int64: 2^53 + 1 is not a float64
    assert s.frame_numbers.dtype == np.int64 and int(s.frame_numbers[0]) == 2 ** 53 + 1
    np.testing.assert_array_equal(s.markers[:, 0], [[1, 2, 3], [4, 5, 6]])


def test_without_a_force_column_the_force_is_nan(tmp_path):
    s = read_csv(_write(tmp_path, f'{MAGIC}, rate_hz=120\nt_s,frame,a_x,a_y,a_z\n0,1,0,0,0\n'))
    assert s.force_n.dtype == np.float64 and np.isnan(s.force_n).all() and s.force_label == 'FN'


def test_frame_numbers_from_zero_to_the_int64_limit_and_a_bad_force_cell(tmp_path):
    head = f'{MAGIC}, rate_hz=120\n{COLS}\n'
    s = read_csv(_write(tmp_path, head + f'0,0,0,0,0,1\n0.25,{2 ** 63 - 1},0,0,0,1\n'))
    assert s.frame_numbers.tolist() == [0, 2 ** 63 - 1]
    assert s.meta == {'source': str(tmp_path / 'c.csv'), 'format': 'csv', 'units_read': 'm'}
    with pytest.raises(FormatError, match=r"c\.csv:3: column 'FN': 'abc' is not a number"):
        read_csv(_write(tmp_path, head + '0,1,0,0,0,abc\n'))


def _session(rate: float = 120.0) -> Session:
    markers = np.array([[[1.5, -2.0, 0.25]], [[np.nan, np.nan, np.nan]]])
    return Session(rate, ('a',), np.array([0.0, 0.25]), np.array([1, 2]), markers,
                   np.array([3.0, np.nan]), 'FN', {})


def test_the_written_text_is_the_documented_layout(tmp_path):
    write_csv(_session(), tmp_path / 'w.csv', units='cm')
    assert (tmp_path / 'w.csv').read_text(encoding='utf-8').splitlines() == [
        f'{MAGIC}, rate_hz=120.0, units=cm, force_label=FN', 't_s,frame,a_x,a_y,a_z,FN',
        '0,1,150,-200,25,3', '0.25,2,,,,']   # positions x 100 (exact here), NaN: empty
    write_csv(_session(), tmp_path / 'm.csv')
    assert (tmp_path / 'm.csv').read_text(encoding='utf-8').splitlines()[2] == '0,1,1.5,-2,0.25,3'
    # 17 significant digits by default: a float64 comes back exactly
    write_csv(_session(rate=1 / 3), tmp_path / 'r.csv')
    assert read_csv(tmp_path / 'r.csv').rate_hz == 1 / 3
    with pytest.raises(FormatError, match=r"CSV units 'km' unknown \(expected one of "
                                          r"\['cm', 'm', 'mm'\]\)"):
        write_csv(_session(), tmp_path / 'k.csv', units='km')
    (tmp_path / 'd.csv').mkdir()
    with pytest.raises(FormatError, match=r'd\.csv: cannot write CSV: '):
        write_csv(_session(), tmp_path / 'd.csv')
