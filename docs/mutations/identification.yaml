# Mutations of the whole-session likelihood that a test must catch.
- file: skate_ros/core/identification/trajectory.py
  find: "dth = sixth * (bj * u1 + 2.0 * (b2 * u2 + b3 * u3) + be * u4)"
  replace: "dth = sixth * (bj * u1 + (b2 * u2 + b3 * u3) + be * u4)"
  why: the heading must be integrated with the RK4 weights of the speed's stages
  test: test/core/identification/test_likelihood.py::test_batch_simulation_is_the_scalar_rk4_of_the_caster_board
- file: skate_ros/core/identification/likelihood.py
  find: "if stats.ncx2.sf(crit, dof, mid) < power:"
  replace: "if stats.ncx2.sf(crit, dof, mid) > power:"
  why: the detection bound's bisection must move towards the asked power
  test: test/core/identification/test_likelihood.py::test_detection_noncentrality_gives_the_power_asked
- file: skate_ros/core/identification/trajectory.py
  find: "q -= tau * (n1 * (bj * u + da1) / cc1 + n2 * (bj * u + da2) / cc2)"
  replace: "q -= tau * (n1 * (bj * u + da1) / cc1 + n2 * (bj * u + da1) / cc2)"
  why: each wheel's slip follows its own turning rate
  test: test/core/identification/test_likelihood.py::test_batch_simulation_is_the_scalar_rk4_of_the_caster_board
- file: skate_ros/core/identification/trajectory.py
  find: "beta = h / 6.0 * (d0 + 2.0 * (2.0 * dm + lm * (e2 + e3)) + de + le * e4)"
  replace: "beta = h / 6.0 * (d0 + 2.0 * (2.0 * dm + lm * (e2 + e3)) + de)"
  why: the affine RK4 step is the four-stage RK4, its last slope included
  test: test/core/identification/test_likelihood.py::test_affine_step_is_the_scalar_rk4_of_the_caster_board
- file: skate_ros/core/identification/analysis.py
  find: "level = sel.significance_level / len(remaining)"
  replace: "level = sel.significance_level"
  why: a round tests its n candidates at the family-wise level (Bonferroni)
  test: test/core/identification/test_analysis.py::test_each_round_tests_at_the_family_wise_level
- file: skate_ros/core/board/effects.py
  find: "    b_l = b - tu * b * dd"
  replace: "    b_l = b"
  why: the contact lag's turn of the velocity directions left out of the yaw kinematics
  test: test/core/board/test_effects.py::test_lag_kinematics_are_the_exact_ones_of_the_lagged_angles_to_first_order
- file: skate_ros/core/board/effects.py
  find: "    da_l = da - 0.5 * tu * (db * s + b * ds)"
  replace: "    da_l = da - 0.5 * tu * db * s"
  why: the lagged coefficient's time derivative without the wheel angles' own change
  test: test/core/board/test_effects.py::test_lag_kinematics_derivatives_by_finite_differences
- file: skate_ros/core/board/effects.py
  find: "    return np.tanh(np.asarray(u, dtype=float) / speed)"
  replace: "    return np.sign(np.asarray(u, dtype=float))"
  why: dry friction turns through rest smoothly (differentiable at u = 0)
  test: test/core/board/test_effects.py::test_dry_friction_turns_smoothly_through_rest
- file: skate_ros/core/identification/trajectory.py
  find: "        du -= coulomb * math.tanh(u / SIGN_SPEED_MPS)   # effects.smooth_sign"
  replace: "        du -= coulomb * np.sign(u)"
  why: the likelihood's Coulomb force turns through rest smoothly, so a fit from rest is differentiable in f_c and u0
  test: test/core/identification/test_likelihood.py::test_coulomb_resistance_from_rest_reaches_the_likelihood_its_score_predicts[1]
- file: skate_ros/core/identification/analysis.py
  find: "                near['T_A_Nm'] += (local.values['T_A_Nm']"
  replace: "                near['T_A_Nm'] += 0.0 * (local.values['T_A_Nm']"
  why: a candidate's seed moves T_A by the share of the effect that the smaller model's T_A took up
  test: test/core/identification/test_likelihood.py::test_coulomb_resistance_from_rest_reaches_the_likelihood_its_score_predicts[2]
- file: skate_ros/core/identification/analysis.py
  find: "removed = None if members[weakest]['significant'] else weakest"
  replace: "removed = None"
  why: an effect the final model does not need (displaced by later ones) is removed by the backward check
  test: test/core/identification/test_analysis.py::test_backward_check_removes_an_effect_the_final_model_does_not_need
- file: skate_ros/core/identification/analysis.py
  find: "level = sel.significance_level / (len(CANDIDATE_KINDS) - len(current.kinds) + 1)"
  replace: "level = sel.significance_level"
  why: the backward check tests each effect at the family-wise level at which it would be added
  test: test/core/identification/test_analysis.py::test_backward_check_removes_an_effect_the_final_model_does_not_need
- file: skate_ros/core/identification/analysis.py
  find: "'status': PARTIAL if self.unexplained else FOUND,"
  replace: "'status': FOUND,"
  why: the effects of a residual that stays structured are partial fits, not findings
  test: test/core/identification/test_analysis.py::test_effects_of_a_structured_residual_are_partial
- file: skate_ros/core/identification/findings.py
  find: "if not pair[0] <= size <= pair[1]:"
  replace: "if not pair[0] <= size:"
  why: a fitted value above its physical range is flagged implausible
  test: test/core/identification/test_analysis.py::test_a_value_outside_its_physical_range_is_flagged_beside_it
- file: skate_ros/core/identification/likelihood.py
  find: "return ll, max(0.0, 2.0 * (_profiled_log_likelihood(data, r - jac @ step) - ll))"
  replace: "return ll, max(0.0, 2.0 * (_profiled_log_likelihood(data, r + jac @ step) - ll))"
  why: the gain still to make is that of the Gauss-Newton step towards the optimum
  test: test/core/identification/test_likelihood.py::test_remaining_gain_predicts_the_likelihood_a_fit_has_still_to_gain
- file: skate_ros/core/identification/analysis.py
  find: "            best = max(best, scores[kind]['penalised'])"
  replace: "            best = best"
  why: a ranked candidate that cannot come within distinguishable_lr of the best stops iterating
  test: test/core/identification/test_analysis.py::test_a_ranked_candidate_stops_iterating_only_where_it_could_not_have_been_chosen
