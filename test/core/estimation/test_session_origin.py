"""Phases refer to the session's t = 0 on the settled clock mapping, not to frame 0's own stamp.

The live graph stamps frame 0 through the bridge's ClockMapper before the offset estimate has
seen a second frame: that frame's own extra latency (0.4-0.6 ms on a loaded host) put every
phase of the demo's Table 1 row 3.5-10 sigma off, by one common time offset.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.clock import ClockMapper, ClockParams, SessionOrigin
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.estimation.sinefit import row_error

RATE = 120.0
LATE_S = 0.0008          # frame 0 received this much later than every other frame
HOST_OFFSET_S = 1.7e9    # source clock -> host clock (a ROS time)
LATENCY_S = 0.0003       # the network's least latency


def mapped(session):
    """The session's frames stamped as the bridge stamps them (ClockMapper, bridge config)."""
    mapper = ClockMapper(ClockParams(window=240, reset_jump_s=0.5, max_slew=0.5))
    for k, frame in enumerate(session.frames()):
        late = LATE_S if k == 0 else 0.0
        stamp = mapper.map(frame.stamp_s, frame.stamp_s + HOST_OFFSET_S + LATENCY_S + late)
        yield dataclasses.replace(frame, stamp_s=stamp)


def test_origin_is_frame_0s_instant_on_the_settled_mapping():
    origin = SessionOrigin()
    frames = list(mapped(simulate_session(RiderParams.from_config(duration_s=1.0)).session))
    origin.start(frames[0].frame_number, frames[0].stamp_s)
    for f in frames[1:]:
        origin.update(f.frame_number, f.stamp_s)
    # frame 0's own stamp is LATE_S late; the origin is its source instant + offset + latency
    assert frames[0].stamp_s - (HOST_OFFSET_S + LATENCY_S) == pytest.approx(LATE_S, abs=1e-6)
    # 1e-6 s: the float resolution of a 1.7e9 s stamp is 2.4e-7 s
    assert origin.origin_s - (HOST_OFFSET_S + LATENCY_S) == pytest.approx(0.0, abs=1e-6)
    assert origin.correction_s == pytest.approx(-LATE_S, abs=1e-6)


def test_frames_without_numbers_keep_frame_0s_stamp():
    origin = SessionOrigin()
    origin.start(-1, 10.0)
    assert origin.update(-1, 10.0083) == 0.0 and origin.origin_s == 10.0


def test_phases_within_2_5_sigma_although_frame_0_was_late():
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=6.0))
    est = OnlineEstimator.from_config()
    out = None
    for frame in mapped(sim.session):
        out = est.update(frame) or out
    truth = np.array([sim.inputs.f_hz, sim.inputs.phi1_rad, sim.inputs.phi2_rad,
                      sim.inputs.phiF_rad, sim.inputs.A1_rad, sim.inputs.A2_rad,
                      sim.inputs.FA_N, sim.inputs.TA_Nm])
    z = row_error(out.fit, truth)[1:4] / out.fit_sigma[1:4]
    # uncorrected, the common shift is 2 pi f LATE_S = 0.89 deg, 3.6-6 of these sigmas
    shift = 2 * math.pi * sim.inputs.f_hz * LATE_S
    assert np.all(shift / out.fit_sigma[1:4] > 3.0)
    assert np.all(np.abs(z) < 2.5), z


def test_ten_minutes_of_frames_keep_a_bounded_envelope():
    origin = SessionOrigin()
    origin.start(7, 100.0)
    late = 0.0005                           # frame 0 late, as through the mapper
    for k in range(1, 72_000):              # ten minutes at 120 Hz: 7 halvings
        origin.update(7 + k, 100.0 - late + k / RATE)
    assert len(origin._numbers) <= SessionOrigin.SAMPLES
    # 1e-6 s: stamps near 100 s resolve 1.4e-14 s; the median period over long spans is exact
    assert origin.correction_s == pytest.approx(-late, abs=1e-6)
