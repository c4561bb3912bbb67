"""Clock mapping: a running minimum of the offset ignores jitter and resets on jumps."""
from __future__ import annotations

import numpy as np

from skate_ros.core.clock import ClockMapper, ClockParams


def test_mid_exposure_is_recovered_from_transmit_stamps_despite_jitter():
    rng = np.random.default_rng(3)
    mapper = ClockMapper(ClockParams(window=240, reset_jump_s=0.5))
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
    mapper = ClockMapper(ClockParams(window=10, reset_jump_s=0.5))
    for k in range(20):
        mapper.map(k / 120, 100 + k / 120)
    stamp = mapper.map(0.0, 200.0)  # the server restarted its clock
    assert mapper.resets == 1 and stamp == 200.0
