# Estimator node (the estimator itself is configured in estimator.yaml, section `online`).
estimator:
  ros__parameters:
    estimator_config: estimator.yaml
    force_absent_after_s: 1.0     # no F_N for this long: stop waiting, F_N is estimated
    force_buffer_frames: 16       # F_N samples held for their markers (they come first)
    diagnostics_period_s: 1.0
    stale_after_s: 1.0            # no markers for this long: /diagnostics says input stopped
    console_period_s: 10.0        # the console gets frames, estimates and errors this often
    queue_depth: 100              # frames held while a callback runs (0.8 s at 120 Hz); a
                                  #   longer backlog is dropped oldest first, as live a late
                                  #   frame is worth less than the next (replay raises it)
    # Float64MultiArray: the reported row of a rider who is not a metronome, its relative
    # phases and spread between windows (core/estimation/row_summary.py, docs/TOPICS.md)
    summary_topic: /board/sine_fit_summary
    denoised_topics:              # the band-passed inputs (docs/TOPICS.md)
      wheel_angles: /board/denoised/wheel_angles   # sensor_msgs/JointState
      force: /board/denoised/force                 # geometry_msgs/WrenchStamped, force.y
    board_markers:                # the board drawn for 3D panels (topics.board_markers)
      period_s: 0.05              # one MarkerArray per 50 ms of stamps (20 Hz: smooth to the eye)
      wheel_length_m: 0.07        # a caster wheel is drawn this long along its rolling direction
      velocity_arrow_s: 0.2       # the velocity arrow spans the distance covered in this time
    # Every frame is estimated; what goes out is bounded on the frames' stamps (docs/TOPICS.md):
    drain_queue: true             # frames queued behind a callback are taken from the queue
                                  #   and estimated at once, each published within the bounds
                                  #   and the newest's odometry in any case; false: each in
                                  #   turn through the executor (replay into a bag)
    odometry_max_rate_hz: 300.0   # the monitor's input: every frame up to this rate (120-250 Hz
                                  #   cameras), above it this many a second and the newest of
                                  #   each burst (a level change: within a few frames' stamps)
    publish_max_rate_hz: 300.0    # wheel angles, wrench, sine fit, band-passed inputs: every
                                  #   frame of a source up to this rate (120-250 Hz cameras);
                                  #   above it the newest estimate at this rate (a 1 kHz
                                  #   bag holds 300 of them a second), for 1/3 of their cost
