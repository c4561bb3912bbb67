"""The tabulated margins agree with the exact pole computation between grid points."""
from __future__ import annotations

import numpy as np

from skate_ros.core.wobble.wobble import RosatelloParams, WobbleAnalyzer
from skate_ros.core.wobble.wobble_table import WobbleTable


def test_interpolated_margins_match_exact_poles_off_grid():
    analyzer = WobbleAnalyzer(RosatelloParams.from_config().with_overrides(W_s=0.05))
    table = WobbleTable(analyzer, max_speed_mps=8.0, step_mps=0.01)
    for u in np.linspace(0.333, 7.777, 23):
        exact = analyzer.at_speed(u)
        got = table.at_speed(u)
        # linear interpolation over 0.01 m/s: error ~ (h^2/8) |d2 Re/du2|, well below 1e-3 /s
        assert abs(got.model2_margin_per_s - exact.model2.margin) < 1e-3
        assert abs(got.wobble_real_part_per_s - exact.wobble_pole.real) < 1e-3
        assert abs(got.model2_speed_margin_mps - exact.model2_speed_margin_mps) < 1e-12
    beyond = table.at_speed(9.5)  # outside the table: computed exactly
    assert beyond.wobble_real_part_per_s == analyzer.at_speed(9.5).wobble_pole.real
