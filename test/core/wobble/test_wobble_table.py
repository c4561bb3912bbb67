"""The tabulated margins agree with the exact pole computation between grid points."""
from __future__ import annotations

import numpy as np
import pytest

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
        if exact.wobble_pole is None:   # below the mode's band (under ~1.9 m/s here)
            assert got.wobble_real_part_per_s is None
        else:
            assert abs(got.wobble_real_part_per_s - exact.wobble_pole.real) < 1e-3
        assert abs(got.model2_speed_margin_mps - exact.model2_speed_margin_mps) < 1e-12
    beyond = table.at_speed(9.5)  # outside the table: computed exactly
    assert beyond.wobble_real_part_per_s == analyzer.at_speed(9.5).wobble_pole.real


def test_no_wobble_mode_below_its_band_and_the_edge_to_a_grid_step():
    # W_s = 0.05: the tracked mode leaves the 1 Hz lower band edge near 1.9 m/s
    analyzer = WobbleAnalyzer(RosatelloParams.from_config().with_overrides(W_s=0.05))
    table = WobbleTable(analyzer, max_speed_mps=3.0, step_mps=0.01)
    speeds = np.arange(0.0, 3.0, 0.005)
    exact = [analyzer.at_speed(u).wobble_pole is not None for u in speeds]
    got = [table.at_speed(u).wobble_real_part_per_s is not None for u in speeds]
    edge = speeds[exact.index(True)]
    assert 1.5 < edge < 2.5 and not any(exact[:exact.index(True)])
    # the table has no mode wherever the exact track has none, and agrees one grid step on
    assert not any(g and not e for g, e in zip(got, exact))
    assert all(g for g, u in zip(got, speeds) if u >= edge + 0.01)


def test_the_lookup_is_numpy_interp_of_each_column():
    # The per-frame lookup is plain Python; np.interp per column is its definition, NaN
    # neighbours (no wobble mode) and grid speeds included. Same arithmetic: equal to 1 ulp.
    table = WobbleTable(WobbleAnalyzer(RosatelloParams.from_config()), 20.0, 0.25)
    rng = np.random.default_rng(3)
    speeds = np.concatenate([rng.uniform(0.0, 20.0, 400), table.speeds[::7], [0.0, 20.0]])
    nan_neighbours = 0
    for u in speeds:
        want = [np.interp(u, table.speeds, table.table[:, k]) for k in range(5)]
        got = table.interpolated(float(u))
        np.testing.assert_allclose(got, want, rtol=4e-16, atol=0.0)
        assert np.array_equal(np.isnan(got), np.isnan(want))
        nan_neighbours += int(np.isnan(want).any())
    assert nan_neighbours > 0      # the wobble columns' NaN edge was crossed


def test_a_board_ridden_backwards_gets_the_margins_of_its_speed():
    # Table 1's trial 1 drives with T_A < 0 from rest: the board's forward speed u is negative,
    # and its margins are those of |u| (the table holds 0 .. max speed)
    analyzer = WobbleAnalyzer(RosatelloParams.from_config().with_overrides(W_s=0.05))
    table = WobbleTable(analyzer, max_speed_mps=8.0, step_mps=0.01)
    for u in (0.737, 2.513, 5.291):
        exact = analyzer.at_speed(u)
        got = table.at_speed(-u)
        assert got.speed_mps == pytest.approx(u, rel=1e-15)
        # the interpolation tolerance of test_interpolated_margins_match_exact_poles_off_grid
        assert abs(got.model1_margin_per_s - exact.model1.margin) < 1e-3
        assert abs(got.model2_margin_per_s - exact.model2.margin) < 1e-3
        if exact.wobble_pole is None:
            assert got.wobble_real_part_per_s is None
        else:
            assert abs(got.wobble_real_part_per_s - exact.wobble_pole.real) < 1e-3
