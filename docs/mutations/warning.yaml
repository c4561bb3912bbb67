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
  find: "t = self.clock.time(frame.frame_number, stamp)\n        self.ekf.predict"
  replace: "t = stamp - self.t0\n        self.ekf.predict"
  why: the filter timed by the stamps, whose clock mapping stretches, not by the frame numbers
  test: test/core/estimation/test_session_clock.py::test_phases_within_2_5_sigma_although_the_mapping_stretched
- file: skate_ros/core/estimation/clock.py
  find: "return float(x[np.abs(x - mid) <= spread].mean())"
  replace: "return float(x.mean())"
  why: the period averaged over every span, the ones across a step of the mapping included
  test: test/core/estimation/test_session_clock.py::test_a_step_of_the_mapping_leaves_the_period_exact
- file: skate_ros/core/estimation/clock.py
  find: "        if abs(since_stamp - t) > self.tolerance_s:"
  replace: "        if False:"
  why: frame numbers that jumped ahead of the stamps time the frames 50 s away
  test: test/core/estimation/test_session_clock.py::test_numbers_far_from_their_stamps_are_timed_by_the_stamps
- file: skate_ros/core/estimation/clock.py
  find: "        if t <= self._last_t:"
  replace: "        if False:"
  why: a frame numbered behind the last one times the filter backwards
  test: test/core/estimation/test_session_clock.py::test_numbers_going_back_on_advancing_stamps_keep_time_advancing
- file: skate_ros/core/wobble/wobble_table.py
  find: "        u = abs(float(u))"
  replace: "        u = float(u)"
  why: a board ridden backwards (u < 0) gets the margins of |u|, not an interpolation off the table's end
  test: test/core/wobble/test_wobble_table.py::test_a_board_ridden_backwards_gets_the_margins_of_its_speed
