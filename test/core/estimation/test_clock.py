"""Clock mapping: a running minimum of the offset ignores jitter and resets on jumps."""
from __future__ import annotations

import numpy as np
import pytest

from skate_ros.core.errors import ParameterError
from skate_ros.core.estimation.clock import ClockMapper, ClockParams


def test_mid_exposure_is_recovered_from_transmit_stamps_despite_jitter():
    rng = np.random.default_rng(3)
    mapper = ClockMapper(ClockParams(window=240, reset_jump_s=0.5, max_slew=0.5))
    offset, exposure_to_transmit, network = 1000.0, 0.0045, 1e-4
    errors = []
    for k in range(600):
        mid = 5.0 + k / 120
        transmit = mid + exposure_to_transmit
        receive = transmit + offset + network + rng.exponential(5e-4)  # jitter is one-sided
        errors.append(mapper.map(mid, receive, transmit) - (mid + offset + network))
    # After a window, the minimum of 240 exponential(0.5 ms) delays is ~2 us above zero.
    assert np.max(np.abs(errors[240:])) < 2e-5


def test_an_offset_jump_resets_the_mapping():
    mapper = ClockMapper(ClockParams(window=10, reset_jump_s=0.5, max_slew=0.5))
    for k in range(20):
        mapper.map(k / 120, 100 + k / 120)
    stamp = mapper.map(0.0, 200.0)  # the server restarted its clock
    assert mapper.resets == 1 and stamp == 200.0


def test_a_late_first_frame_never_makes_a_stamp_step_back():
    """The first frames of a busy start-up arrive late (here 30 ms, then 0.1 ms): the stamps
    slew to the new minimum offset at most half a frame interval per frame, so they stay
    strictly increasing, and reach the true mapping within 30 / 4.17 ~ 8 frames."""
    mapper = ClockMapper(ClockParams(window=240, reset_jump_s=0.5, max_slew=0.5))
    offset, dt = 1000.0, 1 / 120
    late = [0.030, 0.020, 0.010] + [1e-4] * 30
    stamps = [mapper.map(k * dt, k * dt + offset + d) for k, d in enumerate(late)]
    steps = np.diff(stamps)
    assert np.all(steps >= 0.5 * dt - 1e-9) and np.all(steps <= dt + 1e-9)
    # after the slew: the minimum's mapping exactly
    assert abs(stamps[-1] - (32 * dt + offset + 1e-4)) < 1e-9
    assert abs(stamps[10] - (10 * dt + offset + 1e-4)) < 1e-9


def test_an_early_sample_ageing_out_of_the_window_never_makes_a_stamp_jump():
    """A recorded demo: the simulator sent frame 0 on time, then stalled 104 ms and served the
    rest 104 ms late. Frame 0 held the window's minimum for 240 frames; when it aged out the
    minimum rose by 104 ms at once and the stamps jumped 112 ms in one frame (the estimator
    then rejected 60 marker groups and restarted). The offset rises with the same slew as it
    falls: no step between stamps outside (1 -+ max_slew) of the source interval."""
    mapper = ClockMapper(ClockParams(window=240, reset_jump_s=0.5, max_slew=0.5))
    offset, dt, stall = 1000.0, 1 / 120, 0.104
    late = [1e-4] + [stall] * 599
    stamps = [mapper.map(k * dt, k * dt + offset + d) for k, d in enumerate(late)]
    steps = np.diff(stamps)
    assert np.all(steps >= 0.5 * dt - 1e-9) and np.all(steps <= 1.5 * dt + 1e-9)
    # the new minimum reached within 104 ms / (0.5 dt) ~ 25 frames of frame 0 ageing out
    assert abs(stamps[-1] - (599 * dt + offset + stall)) < 1e-9
    assert abs(stamps[240 + 26] - ((240 + 26) * dt + offset + stall)) < 1e-9


def test_parameters_from_a_mapping_and_the_slew_bounds():
    params = ClockParams.from_mapping({'window': 4, 'reset_jump_s': 0.5, 'max_slew': 0.5})
    assert (params.window, params.reset_jump_s, params.max_slew) == (4, 0.5, 0.5)
    with pytest.raises(ParameterError, match=r'^clock: window must be'):
        ClockParams.from_mapping({'window': 0, 'reset_jump_s': 0.5, 'max_slew': 0.5})
    with pytest.raises(ParameterError, match=r'^bridge\.clock: window'):
        ClockParams.from_mapping({'window': 0, 'reset_jump_s': 0.5, 'max_slew': 0.5},
                                 'bridge.clock')
    for slew in (0.0, 1.0, 1.5):   # the offset may slew, but never stop nor outrun the source
        with pytest.raises(ParameterError,
                           match=rf'^clock\.max_slew must be in \(0, 1\), got {slew}$'):
            ClockMapper(ClockParams(window=4, reset_jump_s=0.5, max_slew=slew))
    ClockMapper(ClockParams(window=4, reset_jump_s=0.5, max_slew=0.999))


def test_a_jump_of_exactly_reset_jump_s_slews_and_each_larger_one_is_counted():
    mapper = ClockMapper(ClockParams(window=4, reset_jump_s=0.5, max_slew=0.5))
    mapper.map(0.0, 100.0)                       # offset 100 s (numbers exact in binary)
    mapper.map(0.25, 100.75)                     # a sample 0.5 s later: not beyond the bound
    assert mapper.resets == 0
    assert mapper.map(0.5, 200.5) == 200.5 and mapper.resets == 1    # 100 s on: reset
    assert mapper.map(0.75, 0.75) == 0.75 and mapper.resets == 2     # and back: again
