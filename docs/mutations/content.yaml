# Mutations of what /diagnostics says about a node's output (frames without their labels,
# markers without odometry, a bag without data); each test must fail under it.
- file: skate_ros/nodes/mocap_bridge.py
  find: "if self.watch.changed:"
  replace: "if False:"
  why: labels lost or back are said at once, not at the next tick of the diagnostics timer
  test: test/nodes/test_mocap_bridge.py::test_labels_dropping_out_are_named_and_their_return_is_reported
- file: skate_ros/nodes/mocap_bridge.py
  find: "elif self.watch.missing:"
  replace: "elif False:"
  why: frames that no longer hold the labels must not be reported as streaming (OK)
  test: test/nodes/test_mocap_bridge.py::test_a_marker_set_renamed_mid_stream_is_reported_within_a_second_and_its_return
- file: skate_ros/nodes/label_watch.py
  find: "elif stamp_s - self._seen[i] > self.window_s:"
  replace: "elif False:"
  why: a label absent from every frame for the window is missing
  test: test/nodes/test_mocap_bridge.py::test_labels_dropping_out_are_named_and_their_return_is_reported
- file: skate_ros/nodes/label_watch.py
  find: "if tuple(missing) != self.missing:"
  replace: "if missing and tuple(missing) != self.missing:"
  why: labels seen again are no longer missing (the bridge recovers by itself)
  test: test/nodes/test_mocap_bridge.py::test_labels_dropping_out_are_named_and_their_return_is_reported
- file: skate_ros/nodes/sources.py
  find: "if seen and self.marker_set not in seen:"
  replace: "if False:"
  why: a renamed marker set is named with the sets the frames hold and what to set
  test: test/nodes/test_mocap_bridge.py::test_a_marker_set_renamed_mid_stream_is_reported_within_a_second_and_its_return
- file: skate_ros/nodes/sources.py
  find: "            return frames\n        now = time.monotonic()"
  replace: "            return []\n        now = time.monotonic()"
  why: frames under a refused model go on without markers; dropped, the bridge would call a flowing stream stopped
  test: test/nodes/test_mocap_bridge.py::test_a_marker_set_renamed_mid_stream_is_reported_within_a_second_and_its_return
- file: skate_ros/natnet/client.py
  find: "        else:   # the set is gone from the frames (renamed in Motive): learn the model again\n            self.needs_modeldef = True\n"
  replace: "\n"
  why: a frame without the marker set asks for the model at once, so the report names the new set's labels
  test: test/nodes/test_mocap_bridge.py::test_a_marker_set_renamed_mid_stream_is_reported_within_a_second_and_its_return
- file: skate_ros/nodes/estimator.py
  find: "if level == 0 and idle > float(self.p['stale_after_s']):"
  replace: "if False:"
  why: markers that yield no odometry must not be reported OK
  test: test/nodes/test_diagnostics_truth.py::test_markers_that_yield_no_odometry_are_not_reported_ok
- file: skate_ros/nodes/recorder.py
  find: "elif self.last_data is None:"
  replace: "elif False:"
  why: a bag of nothing but /diagnostics is not a recording
  test: test/nodes/test_diagnostics_truth.py::test_a_recorder_writing_nothing_is_not_reported_ok
- file: skate_ros/nodes/recorder.py
  find: "elif time.monotonic() - self.last_data > float(self.p['stale_after_s']):"
  replace: "elif False:"
  why: a recorder that has stopped getting data says so
  test: test/nodes/test_diagnostics_truth.py::test_a_recorder_writing_nothing_is_not_reported_ok
