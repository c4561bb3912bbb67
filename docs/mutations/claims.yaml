# Mutations of the science and the test machinery, each with the test that must fail under it
# (docs/TESTING.md renders every docs/mutations/*.yaml; test/check_mutations.py applies them).
- file: skate_ros/core/estimation/ekf.py
  find: "dm = 2.0 * M * a * ak + 2.0 * I * b * bk"
  replace: "dm = 0.0"
  why: the EKF's process Jacobian loses d(m_eff)/d(alpha) in d(udot)/d(alpha)
  test: test/core/estimation/test_jacobians.py::test_ekf_process_jacobian
- file: skate_ros/core/estimation/ekf.py
  find: "H[r, ITH], H[r + 1, ITH] = -s * bx - c * oy, c * bx - s * oy"
  replace: "H[r, ITH], H[r + 1, ITH] = -s * bx, c * bx"
  why: the marker Jacobian forgets the toe offset's lever arm in d(position)/d(heading)
  test: test/core/estimation/test_jacobians.py::test_ekf_marker_jacobian
- file: skate_ros/core/estimation/ekf.py
  find: "Hrow[IW] = -h / w"
  replace: "Hrow[IW] = 0.0"
  why: the same-phase pseudo-measurement's Jacobian loses its frequency column
  test: test/core/estimation/test_jacobians.py::test_ekf_same_phase_jacobian
- file: skate_ros/core/estimation/sinefit.py
  find: "J[:, :, 0] = sg * amps[:, None] * c * TWO_PI * t[None, :]"
  replace: "J[:, :, 0] = sg * amps[:, None] * c * t[None, :]"
  why: the shared-sine Jacobian's frequency column is off by 2 pi (the bound with it)
  test: test/core/estimation/test_jacobians.py::test_shared_sine_jacobian
- file: skate_ros/core/estimation/window_fit.py
  find: "J[:, :, 0] = tc * (a * c - b * s)"
  replace: "J[:, :, 0] = tc * (a * c + b * s)"
  why: the window fit's Gauss-Newton steps use a wrong frequency derivative
  test: test/core/estimation/test_jacobians.py::test_window_fit_converges_to_the_least_squares_optimum
- file: skate_ros/core/estimation/marker_model.py
  find: "dheading[10] += 1.0"
  replace: "dheading[10] += 0.5"
  why: the marker fit's forward-mode Jacobian has a wrong initial-heading derivative
  test: test/core/estimation/test_marker_fit.py::test_forward_mode_jacobian_is_the_complex_step_derivative
- file: skate_ros/core/wobble/wobble.py
  find: "centripetal = eta * u * u / prm.a"
  replace: "centripetal = eta * u / prm.a"
  why: Model 2's closed form loses a speed in the centripetal stiffness
  test: test/core/wobble/test_wobble_speeds.py::test_critical_wobble_speed_by_a_second_method
- file: test/skip_policy.py
  find: "report.outcome = 'failed'"
  replace: "report.outcome = 'skipped'"
  why: in CI a missing dependency would skip, and a broken install pass
  test: test/test_skip_policy.py::test_in_ci_a_missing_dependency_fails
- file: skate_ros/core/estimation/marker_fit.py
  find: "cov = cov * max(1.0, chi2 / max(w.n_obs - N_PARAMS, 1))"
  replace: "cov = 0.1 * cov * max(1.0, chi2 / max(w.n_obs - N_PARAMS, 1))"
  why: the reported sigmas claim three times the precision the fit has
  test: test/core/estimation/test_crb_ratio.py::test_rms_error_over_the_bound_is_inside_the_chi_square_spread
- file: skate_ros/core/estimation/marker_fit.py
  find: "sigma = np.sqrt(np.maximum(np.diag(G @ cov @ G.T), 0.0))"
  replace: "sigma = 2.0 * np.sqrt(np.maximum(np.diag(G @ cov @ G.T), 0.0))"
  why: the marker fit's sigmas are no longer the Cramer-Rao bound
  test: test/core/estimation/test_crb_ratio.py::test_force_amplitude_bound_is_the_closed_form
