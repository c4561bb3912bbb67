"""The README's figures that take under a minute to compute, recomputed and compared with the
text as printed (at its printed precision). The worked example's (analyze on case_b) is checked
in test/core/identification/test_analysis.py, beside that case's cached analysis; the others
are benchmark pages (docs/BENCHMARKS.md), written by the benchmarks themselves."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from skate_ros.core.params import load_ros_parameters
from skate_ros.core.wobble.wobble import (RosatelloParams, model1_critical_speed,
                                          model1_critical_stiffness,
                                          model2_critical_wobble_speed)

README = (Path(__file__).resolve().parents[1] / 'README.md').read_text(encoding='utf-8')


def _row(label: str) -> str:
    """The value cell of the headline-figures row that starts with ``label``."""
    for line in README.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) == 3 and cells[0].startswith(label):
            return cells[1]
    raise AssertionError(f'README has no headline row {label!r}')


def _decimals(text: str) -> int:
    return len(text.split('.')[1]) if '.' in text else 0


def _same_as_printed(value: float, printed: str) -> bool:
    # within half a unit of the last printed digit: a bound, not the formatted text, which a
    # value on a rounding edge could change with the last bits another CPU's kernels give
    return abs(value - float(printed)) <= 0.5 * 10.0 ** -_decimals(printed)


@pytest.fixture(scope='module')
def prm():
    return RosatelloParams.from_config()


def test_model1_figures(prm):
    k_cr, u_cr = re.findall(r'[\d.]+', _row('Model 1 critical truck stiffness'))
    assert _same_as_printed(model1_critical_stiffness(prm), k_cr)
    assert _same_as_printed(model1_critical_speed(prm), u_cr)


def test_model2_wobble_speeds(prm):
    label = 'Model 2 critical wobble speed, W_s = '
    line = next(ln for ln in README.splitlines() if label in ln)
    weights = line.split(label)[1].split('|')[0].split(' / ')
    cell = _row('Model 2 critical wobble speed')
    speeds = cell.split(' m/s')[0].split(' / ')
    assert len(weights) == len(speeds) == 5
    for w, s in zip(weights, speeds):
        assert _same_as_printed(model2_critical_wobble_speed(prm.with_overrides(W_s=float(w))), s)
    threshold = float(re.search(r'none for W_s > ([\d.]+)', cell).group(1))
    for w in (threshold + 0.01, 0.5, 1.0):
        assert model2_critical_wobble_speed(prm.with_overrides(W_s=w)) is None


def test_demo_rider_wobble_speed(prm):
    """'With config/demo.yaml's rider (... W_s = 0.05 ...) Model 2 has a wobble speed of X'."""
    w_s = load_ros_parameters('demo.yaml', 'demo')['somatosensory_weight']
    m = re.search(r'W_s = ([\d.]+), a rider leaning\s+on vision\) Model 2 has a wobble speed '
                  r'of ([\d.]+) m/s', README)
    assert m and float(m.group(1)) == w_s
    assert _same_as_printed(model2_critical_wobble_speed(prm.with_overrides(W_s=w_s)), m.group(2))

