# Mutations of the file-format and recording rules: each must make its test fail.
- file: skate_ros/formats/c3d_check.py
  find: "    if needed > len(data):"
  replace: "    if needed > len(data) + 10**9:"
  why: a C3D whose data section the file cannot hold must be refused as truncated
  test: test/formats/test_c3d_robust.py::test_truncated_data_says_how_many_frames_are_whole
- file: skate_ros/formats/c3d.py
  find: "    hi, lo = par.numbers('SKATE_ROS', 'FIRST_FRAME', count=2)"
  replace: "    hi, lo = par.numbers('SKATE_ROS', 'FIRST_FRAME')[:2]"
  why: SKATE_ROS:FIRST_FRAME must hold exactly two words, else a FormatError (not a ValueError)
  test: test/formats/test_c3d_robust.py::test_a_single_value_first_frame_is_an_error
- file: skate_ros/formats/session_io.py
  find: "    if not lo <= extent <= hi:"
  replace: "    if False:"
  why: millimetres declared as metres (a 600 m board) must be refused in every format
  test: test/formats/test_session_check.py::test_millimetres_declared_as_metres_in_every_format
- file: skate_ros/cli/jsonout.py
  find: "        return None\n"
  replace: "        return x\n"
  why: the CLI's JSON must never hold NaN or Infinity
  test: test/cli/test_jsonout.py::test_non_finite_numbers_become_null_with_the_reason
- file: skate_ros/formats/bag_repair.py
  find: "({type(exc).__name__}: {exc})')\n                    continue"
  replace: "({type(exc).__name__}: {exc})')\n                    break"
  why: a corrupt chunk is skipped and the chunks after it are kept
  test: test/formats/test_bag_repair.py::test_a_corrupt_chunk_is_skipped_and_the_rest_kept
- file: skate_ros/nodes/recorder.py
  find: "                                     offered or fallback_qos):"
  replace: "                                     fallback_qos):"
  why: offered_qos_profiles must be the publishers' QoS, as rosbag2 stores it
  test: test/nodes/test_record_replay.py::test_recorder_stores_the_publishers_offered_qos
- file: skate_ros/formats/csv_session.py
  find: "'cm': 1e-2"
  replace: "'cm': 1e-3"
  why: a CSV in centimetres is read in metres, not ten times too small
  test: test/formats/test_session_io.py::test_csv_in_cm_reads_in_metres
