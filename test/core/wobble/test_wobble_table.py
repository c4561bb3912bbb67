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
    # (beyond the last grid speed np.interp holds the last row, and so does the lookup)
    speeds = np.concatenate([rng.uniform(0.0, 20.0, 400), table.speeds[::7], [0.0, 20.0],
                             [20.1, 23.0]])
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


class CountingAnalyzer(WobbleAnalyzer):
    """The real analyzer, counting its pole evaluations."""

    evaluations = 0

    def at_speed(self, u):
        self.evaluations += 1
        return super().at_speed(u)


def test_the_grid_spans_zero_to_the_max_speed_and_lookups_in_it_evaluate_no_poles():
    analyzer = CountingAnalyzer(RosatelloParams.from_config())
    table = WobbleTable(analyzer, max_speed_mps=3.0, step_mps=0.25)
    assert len(table.speeds) == 13 and analyzer.evaluations == 13
    np.testing.assert_allclose(table.speeds, 0.25 * np.arange(13), rtol=0, atol=1e-12)
    for u in (0.0, 0.3, 2.8, 2.9, 3.0, -3.0):
        table.at_speed(u)
    assert analyzer.evaluations == 13          # the table's own rows, nothing more
    table.at_speed(3.1)                        # beyond it: evaluated exactly
    assert analyzer.evaluations == 14
    with pytest.raises(ValueError, match='speed must be finite, got nan'):
        table.at_speed(float('nan'))


@pytest.mark.parametrize('overrides', [{'W_s': 0.05}, {}])   # the latter: a self-stable speed
def test_every_margin_of_the_table_is_the_exact_states(overrides):
    analyzer = WobbleAnalyzer(RosatelloParams.from_config().with_overrides(**overrides))
    table = WobbleTable(analyzer, max_speed_mps=8.0, step_mps=0.01)
    freq_checked = divergence_checked = 0
    for u in np.linspace(0.013, 7.777, 29):
        exact = analyzer.at_speed(u)
        got = table.at_speed(u)
        # the constants are the analyzer's (copied, not computed here)
        assert got.model1_critical_speed_mps == pytest.approx(exact.model1_critical_speed_mps,
                                                              rel=1e-15)
        crw = exact.model2_critical_wobble_speed_mps   # None: no wobble onset up to u_max
        assert got.model2_critical_speed_mps == (None if crw is None else
                                                 pytest.approx(crw, rel=1e-15))
        assert got.self_stable_speed_mps == pytest.approx(exact.model2_self_stable_speed_mps,
                                                          rel=1e-15)
        # linear interpolation over 0.01 m/s: as in the real part, well below 1e-3
        if exact.wobble_pole is not None and got.wobble_freq_hz is not None:
            assert abs(got.wobble_freq_hz - exact.wobble_pole.imag / (2 * np.pi)) < 1e-3
            freq_checked += 1
        if exact.divergence_rate_per_s is not None and got.divergence_rate_per_s is not None:
            assert abs(got.divergence_rate_per_s - exact.divergence_rate_per_s) < 1e-3
            divergence_checked += 1
        assert (got.divergence_rate_per_s is None) <= (exact.divergence_rate_per_s is None) or \
            abs(u - exact.model2_self_stable_speed_mps) < 0.01   # the edge, to a grid step
    assert freq_checked > 10
    assert divergence_checked > 2 or analyzer.model2_self_stable_speed_mps == 0.0
