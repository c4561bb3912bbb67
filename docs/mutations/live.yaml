# Mutations of the live path's rules (bridge, node parameters); each test must fail under it.
- file: skate_ros/nodes/mocap_bridge.py
  find: "except FRAME_ERRORS as exc:"
  replace: "except ZeroDivisionError as exc:"
  why: bad per-frame data must be dropped and counted as bad frames, not taken for a bug
  test: test/nodes/test_mocap_bridge.py::test_bad_frames_are_dropped_counted_and_reported_and_the_stream_goes_on
- file: skate_ros/nodes/mocap_bridge.py
  find: "elif now - self.last_publish > stale:"
  replace: "elif False:"
  why: a stream that stopped must not be reported as streaming
  test: test/nodes/test_mocap_bridge.py::test_a_stopped_stream_is_not_reported_as_streaming
- file: skate_ros/nodes/convert.py
  find: "return int(number) & _UINT32"
  replace: "return int(number)"
  why: NatNet's int32 frame counter wraps negative; read as UINT32 it runs on
  test: test/nodes/test_mocap_bridge.py::test_bad_frames_are_dropped_counted_and_reported_and_the_stream_goes_on
- file: skate_ros/nodes/node_params.py
  find: "PERIOD = _f(1e-3, 86400.0, 's')"
  replace: "PERIOD = _f(0.0, 86400.0, 's')"
  why: a zero timer period spins a core at 100 %
  test: "test/nodes/test_parameters.py::test_known_bad_parameters_are_refused_at_start[MocapBridge-diagnostics_period_s-0.0]"
- file: skate_ros/nodes/convert.py
  find: "        twist[self._dst] = flat[self._src_twist]"
  replace: "        twist[self._dst] = flat[self._src_pose]"
  why: the odometry's twist covariance is the EKF's velocity block, not its pose block
  test: test/nodes/test_convert.py::test_odometry_covariances_are_the_ekfs_pose_and_velocity_blocks
