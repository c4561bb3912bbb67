"""The estimator's time axis is the frame numbers at the source's period, not the stamps.

The bridge's ClockMapper stamps frame 0 before its offset estimate has seen a second frame,
and its least latency wanders afterwards with the host's load (one demo bag, relative to frame
0: -1.31 ms at frame 60, -1.55 ms at frame 600, -1.21 ms at frame 1200). On the stamps' axis
a wander is a stretch of time: the fitted frequency is biased, and the phase carried back to
t = 0 from seconds later is off by 2 pi f t times the stretch.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.errors import ParameterError
from skate_ros.core.estimation.clock import ClockMapper, ClockParams, SessionClock
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.estimation.sinefit import row_error

RATE = 120.0
TOLERANCE_S = 0.05       # config/estimator.yaml online.frame_clock_tolerance_s
LATE_S = 0.0008          # frame 0 received this much later than the frames after it
RAMP_S_PER_S = 0.0003    # from 2 s on, the least latency rises this fast (a host getting busy)
HOST_OFFSET_S = 1.7e9    # source clock -> host clock (a ROS time)
LATENCY_S = 0.0003       # the network's least latency


def receive_delay(t: float, first: bool, rng) -> float:
    """The receive latency at source time t: frame 0 late, a floor that ramps up from 2 s,
    jitter above the floor (exponential, mean 0.2 ms)."""
    floor = RAMP_S_PER_S * max(0.0, t - 2.0)
    return LATENCY_S + (LATE_S if first else 0.0) + floor + rng.exponential(0.0002)


def mapped(session, seed=0, numbered=True):
    """The session's frames stamped as the bridge stamps them (ClockMapper, bridge config);
    ``numbered=False`` takes their frame numbers away (-1: unknown)."""
    mapper = ClockMapper(ClockParams(window=240, reset_jump_s=0.5, max_slew=0.5))
    rng = np.random.default_rng(seed)
    for k, frame in enumerate(session.frames()):
        receive = frame.stamp_s + HOST_OFFSET_S + receive_delay(frame.stamp_s, k == 0, rng)
        yield dataclasses.replace(frame, stamp_s=mapper.map(frame.stamp_s, receive),
                                  frame_number=frame.frame_number if numbered else -1)


def clock_times(frames):
    clock = SessionClock(TOLERANCE_S)
    clock.start(frames[0].frame_number, frames[0].stamp_s)
    return clock, np.array([clock.time(f.frame_number, f.stamp_s) for f in frames])


def test_time_is_the_frame_number_times_the_period():
    frames = list(mapped(simulate_session(RiderParams.from_config(duration_s=6.0)).session))
    clock, times = clock_times(frames)
    stamps = np.array([f.stamp_s for f in frames]) - frames[0].stamp_s
    true = np.array([f.frame_number for f in frames]) / RATE
    # the case is one the stamps get wrong: frame 0 is 0.8 ms late, and the mapper follows
    # the ramp 2 s behind (its window), 0.6 ms by 6 s
    assert np.ptp(stamps - true) > 0.8e-3
    # 2e-6 s: 1.7e9 s stamps resolve 2.4e-7 s, 1.5e-8 s per frame over a 16-frame span;
    # the mean over the central spans is good to a fraction of that, times 720 frames
    timed = SessionClock.SPAN + SessionClock.MIN_SAMPLES - 1    # the frame of the 8th span
    assert np.abs(times[timed:] - true[timed:]).max() < 2e-6
    # before the period is known the stamps are the time (offset 0 at frame 0)
    assert np.array_equal(times[:timed], stamps[:timed])
    assert clock.period_s == pytest.approx(1.0 / RATE, rel=1e-6) and clock.mismatches == 0


def test_a_step_of_the_mapping_leaves_the_period_exact():
    """Spans across a step of the offset are outliers to the median."""
    clock = SessionClock(TOLERANCE_S)
    clock.start(0, 50.0)
    for k in range(1, 1200):
        step = -0.0004 if k >= 300 else 0.0     # the mapper found a lower latency at frame 300
        step += 0.0002 if k >= 800 else 0.0     # its window forgot it at frame 800
        t = clock.time(k, 50.0 + k / RATE + step)
    # stamps near 60 s resolve 7e-15 s: the period is exact to rounding
    assert clock.period_s == pytest.approx(1.0 / RATE, rel=1e-9)
    assert t == pytest.approx(1199 / RATE, abs=1e-9)
    assert clock.offset_s == pytest.approx(-0.0002, abs=1e-9)


def test_dropped_and_repeated_frames():
    clock = SessionClock(TOLERANCE_S)
    clock.start(10, 5.0)
    numbers = [k for k in range(11, 500) if k % 7]          # every seventh frame dropped
    numbers[100:100] = [numbers[99]]                          # one sent twice
    for n in numbers:
        t = clock.time(n, 5.0 - 0.0003 + (n - 10) / RATE)
        if n > 10 + 2 * SessionClock.SPAN:
            assert t == pytest.approx((n - 10) / RATE, abs=1e-9)
    assert clock.period_s == pytest.approx(1.0 / RATE, rel=1e-9)


def test_frames_without_numbers_are_timed_by_their_stamps():
    clock = SessionClock(TOLERANCE_S)
    clock.start(-1, 10.0)
    for k in range(1, 100):
        assert clock.time(-1, 10.0 + k / RATE + 0.001) == pytest.approx(k / RATE + 0.001)


def test_a_restarted_counter_is_timed_by_its_stamps_and_counted():
    clock = SessionClock(TOLERANCE_S)
    clock.start(5000, 20.0)
    for k in range(1, 240):
        t = clock.time(5000 + k, 20.0 + 0.0004 + k / RATE)
    # the server restarted its counter at frame 240; the stamps go on
    after = [clock.time(k - 240, 20.0 + 0.0004 + k / RATE) for k in range(240, 480)]
    # continuous: the last offset measured (0.4 ms) is kept; 1e-9: rounding near 22 s
    assert after[0] - t == pytest.approx(1.0 / RATE, abs=1e-9)
    assert after[-1] == pytest.approx(479 / RATE, abs=1e-9)
    assert clock.mismatches == 240


def test_a_counter_restarted_from_the_first_number_is_timed_by_its_stamps():
    clock = SessionClock(TOLERANCE_S)
    clock.start(0, 20.0)
    for k in range(1, 240):
        clock.time(k, 20.0 + k / RATE)
    after = np.array([clock.time(k - 240, 20.0 + k / RATE) for k in range(240, 480)])
    # 1e-9: rounding near 24 s
    assert np.abs(after - np.arange(240, 480) / RATE).max() < 1e-9
    assert clock.mismatches == 240


def test_numbers_far_from_their_stamps_are_timed_by_the_stamps():
    clock = SessionClock(TOLERANCE_S)
    clock.start(0, 20.0)
    for k in range(1, 240):
        t = clock.time(k, 20.0 + k / RATE)
    # the counter jumps 6000 frames (50 s) ahead while the stamps go on by one frame
    after = [clock.time(k + 6000, 20.0 + k / RATE) for k in range(240, 300)]
    assert after[0] - t == pytest.approx(1.0 / RATE, abs=1e-9)
    assert after[-1] == pytest.approx(299 / RATE, abs=1e-9)
    assert clock.mismatches == 60


def test_numbers_going_back_on_advancing_stamps_keep_time_advancing():
    clock = SessionClock(TOLERANCE_S)
    clock.start(0, 20.0)
    numbers = list(range(1, 100))
    numbers[60], numbers[61] = numbers[61], numbers[60]      # two frames numbered swapped
    times = np.array([clock.time(n, 20.0 + k / RATE) for k, n in zip(range(1, 100), numbers)])
    # the one behind is put half a period after the frame before it; every other frame
    # keeps its number's time (1e-9: rounding near 21 s)
    assert np.all(np.diff(times) > 0.25 / RATE)
    assert times[61] - times[60] == pytest.approx(0.5 / RATE, abs=1e-9)
    others = np.delete(np.arange(99), 61)
    assert np.abs(times[others] - np.delete(np.array(numbers), 61) / RATE).max() < 1e-9
    assert clock.mismatches == 1


def test_tolerance_must_be_positive():
    with pytest.raises(ParameterError, match='positive'):
        SessionClock(0.0)


def final_row_z(sim, frames):
    est = OnlineEstimator.from_config()
    out = None
    for frame in frames:
        out = est.update(frame) or out
    truth = np.array([sim.inputs.f_hz, sim.inputs.phi1_rad, sim.inputs.phi2_rad,
                      sim.inputs.phiF_rad, sim.inputs.A1_rad, sim.inputs.A2_rad,
                      sim.inputs.FA_N, sim.inputs.TA_Nm])
    return row_error(out.fit, truth)[1:4] / out.fit_sigma[1:4]


@pytest.mark.parametrize('seed', [0, 1])
def test_phases_within_2_5_sigma_although_the_mapping_stretched(seed):
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=6.0))
    z = final_row_z(sim, mapped(sim.session, seed))
    assert np.all(np.abs(z) < 2.5), z
    # the same frames timed by their stamps (no frame numbers) are more than 3 sigma off:
    # the case is one the stamps' axis gets wrong
    z_stamps = final_row_z(sim, mapped(sim.session, seed, numbered=False))
    assert np.all(np.abs(z_stamps) > 3.0), z_stamps


def test_ten_minutes_of_frames_keep_a_bounded_sample():
    clock = SessionClock(TOLERANCE_S)
    clock.start(7, 100.0)
    for k in range(1, 72_000):              # ten minutes at 120 Hz
        t = clock.time(7 + k, 100.0 - 0.0005 + k / RATE)
    assert len(clock._periods) <= SessionClock.SAMPLES
    # a sample per frame once the ring spans SPAN numbers (from the 17th frame after the first)
    assert clock._seen == 71_999 - SessionClock.SPAN
    # SAMPLES + 1 kept -> halved, the spacing doubled: after h halvings 513 + 257 (2^h - 2)
    # samples have been seen, so 8 halvings by 71 983; then each 256th seen is kept
    last_halving = 513 + 257 * (2 ** 8 - 2)
    assert clock._spacing == 2 ** 8
    assert len(clock._periods) == 256 + clock._seen // 256 - last_halving // 256
    # 1e-6 s: stamps near 700 s resolve 1.1e-13 s, times 72 000 frames
    assert t == pytest.approx(71_999 / RATE, abs=1e-6)


def test_a_frame_delivered_twice_adds_no_period_sample():
    once, twice = SessionClock(TOLERANCE_S), SessionClock(TOLERANCE_S)
    for clock in (once, twice):
        clock.start(0, 50.0)
    for k in range(1, 400):
        stamp = 50.0 + k / RATE
        once.time(k, stamp)
        twice.time(k, stamp)
        twice.time(k, stamp)                # the same frame again (a duplicated datagram)
    assert twice._seen == once._seen == 399 - SessionClock.SPAN
    assert twice.period_s == pytest.approx(once.period_s, rel=1e-12)
    assert once.period_s == pytest.approx(1 / RATE, rel=1e-9)   # stamps near 50 s: 7e-15 s


def test_a_slow_source_finds_its_period_from_the_frame_numbers():
    # 0.5 Hz: the stamps' seconds run ahead of the frame numbers; spans are counted in numbers
    clock = SessionClock(TOLERANCE_S)
    clock.start(0, 20.0)
    for k in range(1, 60):
        clock.time(k, 20.0 + 2.0 * k)
    assert clock.period_s == pytest.approx(2.0, rel=1e-12)


def test_a_clock_not_started_counts_no_mismatch():
    clock = SessionClock(TOLERANCE_S)
    # no session: no first stamp to measure from, so no time; nor is any frame a mismatch
    for n in (0, 1, 5):
        assert math.isnan(clock.time(n, 10.0 + n / RATE))
    assert clock.mismatches == 0


def test_a_session_started_without_a_number_is_timed_by_the_stamps():
    clock = SessionClock(TOLERANCE_S)
    clock.start(-1, 10.0)
    # later frames carry numbers, but there is no first number to count from: stamps time
    # them (1 ms ahead of their numbers' times, so either axis would show; 1e-9: rounding)
    for k in range(1, 100):
        assert clock.time(k, 10.0 + k / RATE + 0.001) == pytest.approx(k / RATE + 0.001,
                                                                      abs=1e-9)
    assert clock.mismatches == 0


def test_frames_without_a_number_in_a_numbered_session_are_no_mismatch():
    clock = SessionClock(TOLERANCE_S)
    clock.start(0, 10.0)
    for k in range(1, 100):
        t = clock.time(-1 if k % 10 == 0 else k, 10.0 + k / RATE)
        assert t == pytest.approx(k / RATE, abs=1e-9)         # 1e-9: rounding near 11 s
    assert clock.mismatches == 0


def test_a_number_repeated_on_advancing_stamps_moves_half_a_period_each_time():
    clock = SessionClock(TOLERANCE_S)
    clock.start(0, 20.0)
    numbers = list(range(1, 100))
    numbers[60] = numbers[61] = numbers[59]          # frames 61 and 62 both numbered 60
    times = np.array([clock.time(n, 20.0 + k / RATE) for k, n in zip(range(1, 100), numbers)])
    # each repeat half a period after the time before it (1e-9: rounding near 21 s)
    assert times[60] - times[59] == pytest.approx(0.5 / RATE, abs=1e-9)
    assert times[61] - times[60] == pytest.approx(0.5 / RATE, abs=1e-9)
    assert np.all(np.diff(times) > 0.25 / RATE)
    assert clock.mismatches == 2


def test_a_frame_exactly_at_the_tolerance_is_timed_by_its_number():
    # binary fractions throughout (a 128 Hz source, tolerance 1/16 s): stamps, period and
    # their difference are exact, so the frame sits on the tolerance itself
    clock = SessionClock(0.0625)
    clock.start(0, 0.0)
    for k in range(1, 100):
        assert clock.time(k, k / 128.0) == pytest.approx(k / 128.0, abs=1e-12)
    assert clock.period_s == pytest.approx(1 / 128.0, rel=1e-12)
    assert clock.time(100, 100 / 128.0 + 0.0625) == pytest.approx(100 / 128.0, abs=1e-12)
    assert clock.mismatches == 0
    # beyond it, the stamp times the frame, less the last offset measured (the 1/16 s of
    # frame 100), and it is counted
    assert clock.time(101, 101 / 128.0 + 0.0626) == pytest.approx(101 / 128.0 + 0.0001,
                                                                  abs=1e-12)
    assert clock.mismatches == 1


def off_period(clock, frames=400, gap=1, step_at=200):
    """Period samples further than rounding from the period, for frames ``gap`` numbers apart
    whose stamps step by -0.4 ms at frame ``step_at``. Stamps near 50 s resolve 7e-15 s:
    1e-9 s separates the exact spans from those across the step (0.4 ms / span)."""
    clock.start(0, 50.0)
    for n in range(gap, frames, gap):
        clock.time(n, 50.0 + n / RATE - (0.0004 if n >= step_at else 0.0))
    return sum(abs(p - 1 / RATE) > 1e-9 for p in clock._periods)


@pytest.mark.parametrize('gap, across', [(1, SessionClock.SPAN), (20, 1)])
def test_each_period_sample_spans_the_latest_frame_at_least_span_numbers_back(gap, across):
    # consecutive frames: spans of exactly SPAN numbers, so SPAN of them cross the step;
    # frames 20 numbers apart: each span is one gap, one of them crosses it
    assert off_period(SessionClock(TOLERANCE_S), gap=gap) == across


def drifting(clock, frames):
    """Frames 0..frames-1 whose stamps drift by 1e-9 s k^2: every span of SPAN frames has its
    own period, (2k - 16) 1e-9 s above 1/RATE, 2e-9 s from the next."""
    clock.start(0, 50.0)
    for k in range(frames):                           # frame 0 timed too, as the estimator does
        clock.time(k, 50.0 + k / RATE + 1e-9 * k * k)
        yield k


def span_period(seen: int) -> float:
    k = seen + SessionClock.SPAN - 1                  # the frame ending the seen-th span
    return 1 / RATE + 1e-9 * (2 * k - SessionClock.SPAN)


def test_period_samples_are_kept_at_an_even_spacing_through_each_decimation():
    clock = SessionClock(TOLERANCE_S)
    for _ in drifting(clock, SessionClock.SAMPLES + SessionClock.SPAN):
        pass
    # exactly SAMPLES seen: all kept
    assert clock._seen == len(clock._periods) == SessionClock.SAMPLES and clock._spacing == 1
    for _ in drifting(clock, 1100):
        pass
    # two decimations: every 4th sample seen is kept, as if the spacing had been 4 from the
    # start (1e-12 s: rounding of the stamps near 50 s over a span, well under the 2e-9 s
    # between neighbouring samples)
    assert clock._spacing == 4
    kept = [span_period(j) for j in range(1, clock._seen + 1) if j % 4 == 0]
    assert len(clock._periods) == len(kept)
    assert np.abs(np.array(clock._periods) - np.array(kept)).max() < 1e-12


def test_after_64_samples_the_period_is_updated_every_span_th_sample():
    clock = SessionClock(TOLERANCE_S)
    updated, before = [], clock.period_s
    for _ in drifting(clock, 400):
        # each update moves the period by at least 1e-11 s (the drift of the samples); a
        # frame without one leaves it as it was
        if before == before and abs(clock.period_s - before) > 1e-13:
            updated.append(clock._seen)
        before = clock.period_s
    late = [s for s in updated if s > 64]
    assert late == list(range(80, clock._seen + 1, SessionClock.SPAN))
    assert list(range(SessionClock.MIN_SAMPLES + 1, 65)) == [s for s in updated if s <= 64]


def test_the_central_mean_keeps_a_sample_exactly_at_the_boundary():
    # binary fractions: median 0, median deviation 0.25, so the boundary is 1 + 1e-12 exactly,
    # and the sample there is kept (a sample beyond it would be an outlier)
    clock = SessionClock(TOLERANCE_S)
    edge = 4 * 0.25 + 1e-12
    clock._periods = [0.0, 0.0, 0.0, 0.25, 0.25, -0.25, -0.25, -0.25, edge]
    assert clock._central_mean() == pytest.approx((edge - 0.25) / 9, rel=1e-12)
    clock._periods[-1] = 1.01
    assert clock._central_mean() == pytest.approx(-0.25 / 8, rel=1e-12)
