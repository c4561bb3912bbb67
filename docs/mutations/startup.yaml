# Mutations of a session's start (frozen heap, inputs matched); each test must FAIL under its mutation.
- file: skate_ros/nodes/graph.py
  find: "        return all(r is not None and r.get('inputs_waiting') == ''"
  replace: "        return all(r is not None"
  why: a session starts only once every node's inputs are matched on the reader's side
  test: test/nodes/test_connection.py::test_the_session_waits_for_the_estimators_inputs_not_the_graph_view
- file: skate_ros/nodes/runner.py
  find: "        if (need_publisher and matched == 0) or matched < node.count_publishers(sub.topic_name):"
  replace: "        if need_publisher and matched == 0:"
  why: an input with a publisher in the graph view that it has not matched is still connecting
  test: test/nodes/test_connection.py::test_inputs_waiting_names_an_input_until_its_publisher_is_matched
- file: skate_ros/process.py
  find: "    gc.collect()\n    gc.freeze()"
  replace: "    gc.freeze()"
  why: garbage is collected before the heap is frozen, or it stays for the process's life
  test: test/test_process.py::test_freeze_heap_collects_first_so_garbage_is_not_frozen
- file: skate_ros/process.py
  find: "        gc.unfreeze()"
  replace: "        pass"
  why: a graph run inside a longer process gives its frozen heap back to the collector
  test: test/test_process.py::test_a_frozen_heap_is_not_walked_and_is_given_back_afterwards
- file: skate_ros/nodes/graph.py
  find: "                   and all(matched >= observer.count_publishers(topic)   # by this view too"
  replace: "                   and all(True"
  why: a node whose graph view lags reports nothing waiting; its matched counts are held against the session's view
  test: test/nodes/test_connection.py::test_the_session_waits_until_a_node_has_matched_every_publisher_this_view_shows
