# Mutations of the rider-warning policy and the wobble mode behind it, each with the test that
# must fail under it (test/core/wobble/test_warning.py: no ROS).
- file: skate_ros/core/wobble/warning.py
  find: "a.time_to_wobble_s < p.lookahead_s"
  replace: "a.time_to_wobble_s < 0.0"
  why: the lookahead rule is disabled (WARN only once inside the speed margin)
  test: test/core/wobble/test_warning.py::test_warn_when_the_wobble_speed_is_ahead_within_the_lookahead
- file: skate_ros/core/wobble/warning.py
  find: "band_u = p.hysteresis_mps if raised else 0.0"
  replace: "band_u = 0.0"
  why: the speed hysteresis band is removed (a raised WARN clears at its own threshold)
  test: test/core/wobble/test_warning.py::test_speed_hysteresis_band
- file: skate_ros/core/wobble/warning.py
  find: "band_re = p.hysteresis_real_part_per_s if raised else 0.0"
  replace: "band_re = 0.0"
  why: the real-part hysteresis band is removed
  test: test/core/wobble/test_warning.py::test_real_part_hysteresis_band
- file: skate_ros/core/wobble/warning.py
  find: "if stamp_s - self._clear_since >= self.p.hold_s:"
  replace: "if True:"
  why: the hold is ignored (a level falls on the first clear frame)
  test: test/core/wobble/test_warning.py::test_a_level_falls_only_after_the_hold
- file: skate_ros/core/wobble/warning.py
  find: "if not silent > self.p.stale_after_s:"
  replace: "if True:"
  why: stale input is ignored (no level 3 when frames stop)
  test: test/core/wobble/test_warning.py::test_stale_after_the_configured_silence_then_fresh_frames_judge_afresh
- file: skate_ros/core/wobble/wobble_table.py
  find: "return (s.model1.margin, s.model2.margin, nan if pole is None else pole.real,"
  replace: "return (s.model1.margin, s.model2.margin, s.model2.margin if pole is None else pole.real,"
  why: a real pole is taken as the wobble (Model 2's largest real part where there is no wobble mode)
  test: test/core/wobble/test_warning.py::test_a_real_pole_is_never_a_wobble
- file: skate_ros/core/wobble/warning.py
  find: "if real is not None and real > 0.0:"
  replace: "if real is not None and real > 0.01:"
  why: ERROR comes only once the wobble mode grows at 0.01 1/s, not at its onset
  test: test/core/wobble/test_warning.py::test_error_when_the_wobble_mode_grows
- file: skate_ros/core/wobble/warning.py
  find: "a.speed_margin_mps < p.warn_speed_margin_mps + band_u"
  replace: "a.speed_margin_mps < band_u"
  why: the near-wobble-speed margin is dropped
  test: test/core/wobble/test_warning.py::test_warn_near_the_wobble_speed
- file: skate_ros/core/wobble/warning.py
  find: "real > p.warn_real_part_per_s - band_re"
  replace: "real > -band_re"
  why: the lightly-damped threshold is dropped (WARN only at zero real part)
  test: test/core/wobble/test_warning.py::test_warn_when_the_wobble_mode_is_lightly_damped
- file: skate_ros/core/wobble/warning.py
  find: "level = WARN if p.warn_below_self_stable_speed else OK"
  replace: "level = WARN"
  why: the low-speed divergence buzzes although not configured to
  test: test/core/wobble/test_warning.py::test_below_self_stable_speed_is_a_state_that_buzzes_only_if_configured
- file: skate_ros/core/wobble/warning.py
  find: "or stamp_s - self._last_publish >= 1.0 / self.p.max_rate_hz)"
  replace: "or True)"
  why: the rate limit is removed (every frame goes out)
  test: test/core/wobble/test_warning.py::test_rate_limit_boundary
- file: skate_ros/core/wobble/warning.py
  find: "self._clear_since = None   # time went back: the hold starts over, never carries"
  replace: "pass"
  why: time going back leaves the hold counting from a future instant (stuck raised)
  test: test/core/wobble/test_warning.py::test_time_going_back_restarts_the_hold_and_the_rate_limit
- file: skate_ros/core/wobble/warning.py
  find: "if dt <= 0:  # time went backwards or repeated: start the trend afresh"
  replace: "if False:"
  why: time going back feeds a huge negative slope into the trend instead of restarting it
  test: test/core/wobble/test_warning.py::test_time_going_back_restarts_the_trend
- file: skate_ros/core/estimation/estimator.py
  find: "shift = TWO_PI * fit[0] * self.origin.update(frame.frame_number, stamp)"
  replace: "shift = 0.0 * self.origin.update(frame.frame_number, stamp)"
  why: phases referred to frame 0's own stamp (its latency) instead of t = 0 on the settled clock
  test: test/core/estimation/test_session_origin.py::test_phases_within_2_5_sigma_although_frame_0_was_late
- file: skate_ros/core/estimation/clock.py
  find: "period = float(np.median((s[m:] - s[:-m]) / (n[m:] - n[:-m])))"
  replace: "period = float(np.median(np.diff(s) / np.diff(n)))"
  why: the frame period from single intervals, whose stamp round-off the frame count multiplies
  test: test/core/estimation/test_session_origin.py::test_origin_is_frame_0s_instant_on_the_settled_mapping
