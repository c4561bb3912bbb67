# Mutations of the board's picture and the viewer; each test must FAIL under its mutation.
- file: skate_ros/core/board/drawing.py
  find: "        heading = np.array([np.cos(yaw + alpha), np.sin(yaw + alpha)])"
  replace: "        heading = np.array([np.cos(yaw - alpha), np.sin(yaw - alpha)])"
  why: a caster is drawn along its rolling direction, yaw + alpha_i, not mirrored
  test: test/core/board/test_drawing.py::test_deck_casters_and_velocity_follow_the_pose
- file: skate_ros/nodes/board_markers.py
  find: "        casters.points = _points(picture.casters.reshape(-1, 3))"
  replace: "        casters.points = _points(picture.casters[::-1].reshape(-1, 3))"
  why: the MarkerArray's casters are the front then the rear, as the estimate has them
  test: test/nodes/test_board_markers.py::test_the_board_is_on_its_topic_in_the_world_frame
- file: skate_ros/view/feed.py
  find: "        if level != self.warning_level:"
  replace: "        if level != self.warning_level and level != 3:"
  why: every warning level change reaches the viewer's text pane, STALE too
  test: test/view/test_view_recording.py::test_every_warning_level_change_is_there_at_its_stamp
