# Mutations of the wearable link and its firmware decoder; each test must FAIL under its mutation.
- file: firmware/skate_wearable.c
  find: "    if (le16(f + 12) != skw_crc16(f, 12)) { d->crc_errors++; return SKW_ERR_CRC; }"
  replace: "    if (0) { d->crc_errors++; return SKW_ERR_CRC; }"
  why: a frame whose CRC fails is never a level, and every such frame is counted
  test: test/wearable/test_decoder.py::test_every_crc_error_is_counted_and_gives_no_level
- file: firmware/skate_wearable.c
  find: "    if (d->have_seq && diff <= SKW_REORDER_WINDOW) { d->old_frames++; return SKW_OLD; }"
  replace: "    if (d->have_seq && diff == 0) { d->old_frames++; return SKW_OLD; }"
  why: a reordered frame (not only a duplicate) must not bring an old level back
  test: test/wearable/test_decoder.py::test_duplicated_and_reordered_frames_are_not_levels
- file: skate_ros/wearable/link.py
  find: "        if now - self._last_warning > self.upstream_timeout_s:"
  replace: "        if False:"
  why: once the monitor is gone the link says STALE, never repeats the last OK
  test: test/nodes/test_wearable_link.py::test_the_graph_stopping_is_stale_then_silence_never_ok
- file: skate_ros/wearable/link.py
  find: "        self.state = 'up'\n        self.stats.reopens += 1"
  replace: "        self.transport.close()"
  why: an unplugged device is reopened once it is back
  test: test/nodes/test_wearable_link.py::test_unplugged_device_is_reopened_with_backoff
- file: skate_ros/wearable/frame.py
  find: "                      FLAG_REPEAT if f.repeat else 0)"
  replace: "                      0)"
  why: a heartbeat repeat is marked, so that a change is known to come in its own frame
  test: test/nodes/test_wearable_link.py::test_replayed_session_reaches_the_c_receiver
- file: skate_ros/nodes/wobble_monitor.py
  find: "        self.pub_level.publish(UInt8(data=a.level))"
  replace: "        self.pub_level.publish(UInt8(data=min(a.level, 2)))"
  why: /rider/level carries the warning's level, STALE included
  test: test/nodes/test_wearable_link.py::test_replayed_session_reaches_the_c_receiver
