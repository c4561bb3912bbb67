# How each process spins its nodes' callbacks (skate_ros/nodes/runner.py, docs/TOPICS.md).
/**:
  ros__parameters:
    # events: rclpy.experimental.EventsExecutor (callbacks dispatched from the middleware's
    # events, ~0.2 ms per hop); single_threaded: rclpy's SingleThreadedExecutor (a wait set
    # rebuilt per spin, ~0.5 ms per hop and queueing above ~200 Hz, benchmarks/graph_latency.py)
    executor: events
    # Pin the process to these CPUs (os.sched_setaffinity; [] = leave it to the scheduler)
    # and run it at this SCHED_FIFO priority (0 = the normal scheduler; needs CAP_SYS_NICE
    # or an rtprio limit, else a warning and the normal scheduler).
    cpu_affinity: []
    fifo_priority: 0
    # Once the nodes are built, collect and freeze the heap (gc.freeze, skate_ros/process.py):
    # a full collection then walks only what the session allocated, not start-up's tens of
    # thousands of objects, whose walk stopped callbacks mid-session (benchmarks/gc_pauses.py)
    gc_freeze: true
# The recorder's callbacks take the message info (receive and source stamps), which rclpy
# 9.1.2's EventsExecutor cannot deliver (spin_once raises SystemError: null argument to
# internal routine; test/nodes/test_executor.py). Recording is off the warning's path: the
# recorder is spun by the single-threaded executor (in a process of its own, or on a second
# thread of a one-process graph).
recorder:
  ros__parameters:
    executor: single_threaded
