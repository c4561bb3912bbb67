# Mutations of what the nodes publish at high frame rates; each test must FAIL under its mutation.
- file: skate_ros/nodes/outputs.py
  find: "        if self.tokens >= 1.0:"
  replace: "        if True:"
  why: the rest of the frame goes out at most publish_max_rate_hz, whatever the frame rate
  test: test/nodes/test_rate_bounds.py::test_a_1khz_source_is_estimated_every_frame_and_bounded_on_the_rest
- file: skate_ros/nodes/estimator.py
  find: "            taken, ready = self._queued_frame() if n < self.depth else (False, [])"
  replace: "            taken, ready = False, []"
  why: a backlog of queued frames is taken from the queue and estimated at once, each frame published within the bounds
  test: test/nodes/test_rate_bounds.py::test_a_backlog_is_taken_from_the_queue_and_each_frame_published_within_the_bounds
- file: config/estimator_node.yaml
  find: "    publish_max_rate_hz: 300.0    #"
  replace: "    publish_max_rate_hz: 100.0    #"
  why: the default bound lets a 120-250 Hz camera's every estimate through
  test: test/nodes/test_rate_bounds.py::test_a_120hz_source_gets_every_message_of_every_topic
- file: skate_ros/core/estimation/staged.py
  find: "            self._fit_t is None or t - self._fit_t >= 1.0 / self.p.fit_max_rate_hz - 0.5 * dt)"
  replace: "            True)"
  why: at 1 kHz the marker fits start at most fit_max_rate_hz (frames come 8x as often as at 120 Hz, each fit costs more)
  test: test/core/estimation/test_fit_schedule.py::test_at_1khz_the_fits_start_at_most_fit_max_rate_hz
