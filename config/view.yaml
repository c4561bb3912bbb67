# The viewer (`skate-ros view`, Rerun): what it draws and how often (the board is drawn as
# the estimator's MarkerArray is: estimator_node.yaml, board_markers). Every series the tests
# compare (speed, warning levels) is logged at every message; the rest at these periods of
# the messages' stamps, enough for the eye and light on the viewer's machine.
view:
  ros__parameters:
    web_port: 9090                # --web: the web viewer's HTTP port (--port overrides)
    grpc_port: 9877               # the stream the web viewer reads (the next free port if taken)
    bind: 127.0.0.1               # --bind: this machine only; 0.0.0.0 for the lab's network
    board_period_s: 0.0333333     # the board in 3D (30 Hz)
    trace_period_s: 0.1           # a point of the board's trace every 0.1 s
    fit_period_s: 0.1             # the Table 1 row and its band
    poles_period_s: 0.1           # Model 2's poles at the current speed
    marker_radius_m: 0.012        # measured markers drawn as spheres this big
    server_memory_limit: 1GiB     # what the web viewer's stream keeps for late browsers
    nice: 10                      # the viewer's CPU priority below the graph's (os.nice): on a
                                  #   2-core machine it took the warning's 120 Hz p50 from 4 to 127 ms
