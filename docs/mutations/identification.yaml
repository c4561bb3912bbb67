# Mutations of the whole-session likelihood that a test must catch.
- file: skate_ros/core/identification/likelihood.py
  find: "dth = sixth * (bj * u1 + 2.0 * bm * (u2 + u3) + be * u4)"
  replace: "dth = sixth * (bj * u1 + bm * (u2 + u3) + be * u4)"
  why: the heading must be integrated with the RK4 weights of the speed's stages
  test: test/core/identification/test_likelihood.py::test_batch_simulation_is_the_scalar_rk4_of_the_caster_board
- file: skate_ros/core/identification/likelihood.py
  find: "if stats.ncx2.sf(crit, dof, mid) < power:"
  replace: "if stats.ncx2.sf(crit, dof, mid) > power:"
  why: the detection bound's bisection must move towards the asked power
  test: test/core/identification/test_likelihood.py::test_detection_noncentrality_gives_the_power_asked
- file: skate_ros/core/identification/likelihood.py
  find: "q = q - tau * (n1 * (b[j] * u + da1[j]) / c1[j] + n2 * (b[j] * u + da2[j]) / c2[j])"
  replace: "q = q - tau * (n1 * (b[j] * u + da1[j]) / c1[j] + n2 * (b[j] * u + da1[j]) / c2[j])"
  why: each wheel's slip follows its own turning rate
  test: test/core/identification/test_likelihood.py::test_batch_simulation_is_the_scalar_rk4_of_the_caster_board
