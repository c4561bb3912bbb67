# Mutations of the archive's rules; each test must FAIL under its mutation.
- file: skate_ros/archive/runner.py
  find: "if r.get('code_version') == version and r.get('status') in final}"
  replace: "if r.get('status') in final}"
  why: a row of other code must not make a session count as done
  test: test/archive/test_plan.py::test_only_what_the_table_lacks_is_planned
- file: skate_ros/archive/runner.py
  find: "FINAL = ('ok', 'error')"
  replace: "FINAL = ('ok', 'error', 'lost')"
  why: a task lost with its worker is retried, never skipped
  test: test/archive/test_plan.py::test_only_what_the_table_lacks_is_planned
- file: skate_ros/archive/runner.py
  find: "        if digest is not None and digest in seen:"
  replace: "        if False:"
  why: two files of the same bytes are one session (one row per content hash and job)
  test: test/archive/test_plan.py::test_a_copy_of_a_session_is_run_once
- file: skate_ros/archive/table.py
  find: "(cols['finished_at'][i] or '') >= (cols['finished_at'][j] or '')"
  replace: "(cols['finished_at'][i] or '') <= (cols['finished_at'][j] or '')"
  why: of two rows of one key the later finished is kept
  test: test/archive/test_table.py::test_the_latest_row_of_a_key_wins_and_rows_without_a_hash_stay_apart
- file: skate_ros/archive/table.py
  find: "        key = (cols['content_hash'][i] or f\"file:{cols['file'][i]}\", cols['job'][i],"
  replace: "        key = (cols['content_hash'][i], cols['job'][i],"
  why: rows without a hash (unreadable files) must not collapse into one
  test: test/archive/test_table.py::test_the_latest_row_of_a_key_wins_and_rows_without_a_hash_stay_apart
- file: skate_ros/archive/table.py
  find: "if now - tmp.stat().st_mtime > self.stale_tmp_s:"
  replace: "if False:"
  why: a killed writer's leftover temporary file is removed by a later merge
  test: test/archive/test_table.py::test_a_half_written_part_is_ignored_and_later_removed
- file: skate_ros/archive/discover.py
  find: "            if is_bag_dir(sub):\n                yield sub\n            else:\n                keep.append(name)"
  replace: "            if is_bag_dir(sub):\n                yield sub\n            keep.append(name)"
  why: a bag directory is one session; its own .mcap is not a second
  test: test/archive/test_discover.py::test_a_folder_gives_its_files_and_bags_not_what_lies_inside_a_bag
- file: skate_ros/archive/report.py
  find: "    w = 1.0 / np.array([e.sigma for e in use]) ** 2"
  replace: "    w = 1.0 / np.array([e.sigma for e in use])"
  why: the consensus weights sessions by inverse variance
  test: test/archive/test_report.py::test_weighted_mean_and_scatter_match_a_hand_computation
