"""The fits' schedule at high frame rates: at most fit_max_rate_hz fits a second (a 1 kHz
window holds 8x the samples of a 120 Hz one, and frames come 8x as often), while at 120 Hz
the frame count decides as before (every fit_every_frames frames)."""
from __future__ import annotations

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.estimator import OnlineEstimator


def fits_started(rate_hz: float, duration_s: float) -> tuple[int, int, OnlineEstimator]:
    """(marker fits, window fits) started over a simulated session, run as the live node
    runs it (update_state, feed, advance_fits per frame)."""
    est = OnlineEstimator.from_config()
    marker, window = set(), set()
    for frame in simulate_session(RiderParams.from_config(
            duration_s=duration_s, rate_hz=rate_hz)).session.frames():
        if est.update_state(frame) is not None:
            est.feed()
        est.advance_fits()
        # a fit takes its window at its first stage and notes the newest sample's time then
        marker.add(est.marker_fit._fit_t)
        window.add(est.window._fit_t)
    return len(marker - {None}), len(window - {None}), est


def test_at_1khz_the_fits_start_at_most_fit_max_rate_hz():
    duration = 4.0
    markers, windows, est = fits_started(1000.0, duration)
    # the first fit starts once fit_every_frames have come (s after the filter's start)
    assert 2 <= markers <= est.marker_fit_params.fit_max_rate_hz * duration + 1, markers
    assert 2 <= windows <= est.window_params.fit_max_rate_hz * duration + 1, windows


def test_at_120hz_the_frame_count_decides():
    duration = 4.0
    markers, windows, est = fits_started(120.0, duration)
    frames = int(duration * 120)
    # fit_every_frames (24, 12) at 120 Hz is the rate bound (5, 10 Hz) itself: a fit starts
    # every fit_every_frames frames unless the previous one is still running
    assert markers <= frames // est.marker_fit_params.fit_every_frames
    assert windows <= frames // est.window_params.fit_every_frames
    assert windows >= 0.8 * frames // est.window_params.fit_every_frames, windows
