"""JSON the CLI prints or writes is strict JSON: no NaN or Infinity; `fit` refuses a session
whose units are wrong instead of printing a +-0-sigma row."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from skate_ros.cli.jsonout import dumps
from skate_ros.core.interfaces import Session
from skate_ros.formats.csv_session import write_csv

from formats.session_factory import make_session


def strict_loads(text: str):
    def refuse(name):
        raise ValueError(f'{name} is not JSON')
    return json.loads(text, parse_constant=refuse)


def test_non_finite_numbers_become_null_with_the_reason():
    doc = {'row': {'f_hz': 2.9, 'A1_deg': math.nan}, 'poles': [[1.0, math.inf]],
           'n': np.int64(3), 'x': np.float32(-math.inf), 'ok': np.bool_(True)}
    back = strict_loads(dumps(doc))
    assert back['row'] == {'f_hz': 2.9, 'A1_deg': None}
    assert back['poles'] == [[1.0, None]] and back['x'] is None
    assert back['n'] == 3 and back['ok'] is True
    assert back['non_finite'] == {'row.A1_deg': 'nan', 'poles[0][1]': 'inf', 'x': '-inf'}
    assert 'non_finite' not in strict_loads(dumps({'a': 1.0}))


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'skate_ros.cli.main', *args],
                          capture_output=True, text=True, timeout=300)


def test_fit_refuses_millimetres_declared_as_metres(tmp_path):
    s = make_session()
    path = tmp_path / 'mm_as_m.csv'
    write_csv(Session(s.rate_hz, s.labels, s.t, s.frame_numbers, s.markers * 1000.0, s.force_n,
                      s.force_label, {}), path, units='m')
    result = _cli('fit', str(path), '--json')
    assert result.returncode == 2, result.stdout[-2000:]
    assert result.stdout == ''
    assert 'the markers span' in result.stderr and 'are the units right?' in result.stderr
    assert 'Traceback' not in result.stderr


@pytest.mark.parametrize('method', ['online', 'paper'])
def test_fit_json_is_strict_json(method):
    result = _cli('fit', '--trial', '5', '--duration', '3', '--method', method, '--json')
    assert result.returncode == 0, result.stderr[-2000:]
    doc = strict_loads(result.stdout)
    assert doc['method'] == method and math.isfinite(doc['row']['f_hz'])
