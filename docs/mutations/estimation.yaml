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
- file: skate_ros/core/estimation/row_summary.py
  find: "        if status == 'ok' and source not in FIT_SOURCES:"
  replace: "        if False:"
  why: a row no fit describes is reported as the online estimate of a non-stationary rider, not as ok
  test: test/cli/test_fit.py::test_fit_json_of_a_wandering_rider_reports_relative_phases_and_variability
- file: skate_ros/core/estimation/row_summary.py
  find: "        lrv += 2.0 * (1.0 - k / (lags + 1.0)) * (dev[k:] * dev[:-k]).sum(axis=0) / n"
  replace: "        lrv += 0.0 * (dev[k:] * dev[:-k]).sum(axis=0) / n"
  why: the mean of autocorrelated rows has their long-run variance, not their variance, over n
  test: test/core/estimation/test_row_summary.py::test_newey_west_gives_the_long_run_variance_of_an_ar1_series
- file: skate_ros/core/estimation/row_summary.py
  find: "    share = (TWO_PI * t_ref * sigma[0]) ** 2"
  replace: "    share = 0.0"
  why: the frequency's share of the phases at t = 0 cancels in a relative phase
  test: test/core/estimation/test_row_summary.py::test_relative_phases_drop_the_frequency_share_of_the_phases_at_t0
- file: skate_ros/core/estimation/frame_gate.py
  find: "            if -self.restart_after_frames < step < 0:"
  replace: "            if -self.restart_after_frames <= step < 0:"
  why: a frame exactly restart_after_frames behind the last is a restart, not a late frame
  test: test/core/estimation/test_frame_gate.py::test_a_step_back_of_exactly_restart_after_frames_restarts_one_less_is_late
- file: skate_ros/core/estimation/row_summary.py
  find: "        return mean, lrv / n + own, own"
  replace: "        return mean, 100.0 * (lrv / n + own), own"
  why: the non-stationary row's sigma must not be grossly wide (f's and T_A's are calibrated)
  test: test/core/estimation/test_row_summary.py::test_the_nonstationary_f_and_TA_sigmas_are_not_grossly_wide
- file: skate_ros/core/estimation/marker_fit.py
  find: "        sigma = np.sqrt(np.maximum(np.diag(G @ cov @ G.T), 0.0))"
  replace: "        sigma = 10.0 * np.sqrt(np.maximum(np.diag(G @ cov @ G.T), 0.0))"
  why: the metronome's row sigma is the fit's covariance, not a wide margin
  test: test/core/estimation/test_row_summary.py::test_the_metronomes_sigmas_are_not_grossly_wide
