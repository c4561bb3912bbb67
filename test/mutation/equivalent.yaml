# Surviving mutants examined and found equivalent (no input tells them from the code), per
# module of test/mutation/run_mutmut.py, by their change as docs/mutations/mutmut.md shows it.
frame_gate:
  "- pos[bad_rows] = np.nan  # an inf or half-NaN row is no measurement / + pos[bad_rows] = None  # an inf or half-NaN row is no measurement": >-
    positions are a float64 array, where numpy stores None as NaN
  "- if -self.restart_after_frames < step < 0: / + if -self.restart_after_frames < step <= 0:": >-
    a step of 0 has already returned DROP (a duplicate) two lines above
  "- if -self.restart_after_frames < step < 0: / + if -self.restart_after_frames < step < 1:": >-
    frame numbers are integers, and a step of 0 has already returned DROP
  "- if step < 0 or frame.stamp_s < last.stamp_s: / + if step <= 0 or frame.stamp_s < last.stamp_s:": >-
    a step of 0 has already returned DROP (a duplicate)
  "- if step < 0 or frame.stamp_s < last.stamp_s: / + if step < 1 or frame.stamp_s < last.stamp_s:": >-
    frame numbers are integers, and a step of 0 has already returned DROP
  "- elif step > 1: / + elif step >= 1:": >-
    a step of 1 adds step - 1 = 0 dropped frames
wobble_table:
  "- return list(rows[min(j, len(speeds) - 1)]) / + return list(rows[min(j, len(speeds) + 1)])": >-
    j is bisect_right(...) - 1, never above len(speeds) - 1: both minima are j
