# Mutations of the estimation package and the executor; each must make its test FAIL.
- file: skate_ros/core/estimation/estimator.py
  find: "        if stamp - self.last_fix > p.max_coast_s:"
  replace: "        if False:"
  why: coasting without markers is bounded in time, then no fix
  test: test/core/estimation/test_estimator.py::test_full_occlusion_coasts_for_a_bounded_time_then_reports_no_fix
- file: skate_ros/core/estimation/estimator.py
  find: "        if coasting and self.ekf.position_sigma() > p.max_coast_position_sigma_m:"
  replace: "        if False:"
  why: coasting is bounded by the position covariance too
  test: test/core/estimation/test_estimator.py::test_no_fix_while_the_position_sigma_exceeds_its_bound
- file: skate_ros/core/estimation/estimator.py
  find: "            elif max(row) > limit or min(row) < -limit:"
  replace: "            elif False:"
  why: implausible coordinates are dropped before they reach the EKF
  test: test/core/estimation/test_estimator.py::test_implausible_coordinates_are_dropped_never_fatal[1e+300]
- file: skate_ros/core/estimation/pairing.py
  find: "        if stamp_ns in self.forces:"
  replace: "        if False:"
  why: a frame whose F_N came first goes out at once with it
  test: test/core/estimation/test_pairing.py::test_force_first_pairs_at_once
- file: skate_ros/core/estimation/pairing.py
  find: "            self.force_missing += 1"
  replace: "            pass"
  why: a frame released without its F_N is counted
  test: test/core/estimation/test_pairing.py::test_a_missing_force_releases_the_frame_at_the_next_one_counted
- file: skate_ros/core/estimation/tracking_bandpass.py
  find: "            theta = math.atan2(y, quad) - cmath.phase(h)"
  replace: "            theta = math.atan2(y, quad)"
  why: the band-pass's phase at the tracked frequency is compensated
  test: test/core/estimation/test_tracking_bandpass.py::test_an_off_centre_sinusoid_is_recovered_with_its_phase[2.7]
- file: config/executor.yaml
  find: "    executor: single_threaded"
  replace: "    executor: events"
  why: the recorder's message-info callbacks need the single-threaded executor
  test: test/nodes/test_executor.py::test_message_info_nodes_get_the_single_threaded_executor_in_a_graph
- file: skate_ros/core/estimation/frame_gate.py
  find: "            if -self.restart_after_frames < step < 0:"
  replace: "            if -self.restart_after_frames <= step < 0:"
  why: a frame exactly restart_after_frames behind the last is a restart, not a late frame
  test: test/core/estimation/test_frame_gate.py::test_a_step_back_of_exactly_restart_after_frames_restarts_one_less_is_late
