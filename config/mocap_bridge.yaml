# Mocap bridge node: frames in (NatNet, a file, or the simulated rider), labelled markers out.
mocap_bridge:
  ros__parameters:
    source: simulated            # simulated | natnet | file
    file: ''                     # C3D, CSV or MCAP session, for source = file
    rider_config: rider.yaml     # the simulated rider, for source = simulated
    realtime: true               # pace file/simulated frames at their capture times
    loop: false                  # start a file over at its end (stamps then jump back);
                                 # false: report the end of the file and exit 0
    start_delay_s: 0.5           # file/simulated: wait this long for subscribers to discover us
    natnet:
      server_host: 127.0.0.1     # Motive (or skate-ros natnet-server) address
      command_port: 1510
      up_axis: y                 # Motive streams Y-up by default; z if set to Z-up
      length_unit: m             # m, or mm if Motive streams millimetres
      multicast: false           # receive on 239.255.42.99:1511 instead of unicast
      marker_set: skateboard     # Motive's marker set holding the labels (can change live)
      # Markers of the set absent from every frame this long: ask for the model again (a
      # marker set renamed in Motive)
      recheck_model_after_s: 1.0
    clock:                       # camera mid-exposure stamps -> ROS clock
      window: 240                # running-minimum window (2 s at 120 Hz)
      reset_jump_s: 0.5          # an offset jump this large resets the mapping
      max_slew: 0.5              # the offset moves by at most half the frame interval per
                                 # frame, either way: stamps never step back after a late
                                 # first frame, nor jump when an early one leaves the window
    wait_for_subscribers: 0      # >0: start the source once the markers have this many readers
    wait_for_subscribers_timeout_s: 20.0
    restart_after_frames: 60     # a frame number this far back = a new take / looped file
    poll_timeout_s: 0.05         # source poll granularity (also the shutdown latency)
    diagnostics_period_s: 1.0
    # No frame published for this long: /diagnostics says the stream stopped (WARN), not OK
    # (10 frame intervals of a 10 Hz stream; Motive streams at 100-360 Hz).
    stale_after_s: 1.0
    # A label absent from every frame this long (capture time; its marker set renamed, or the
    # marker occluded or unlabelled): /diagnostics says so at once (WARN, naming it), and OK
    # again when it is back. A few frames' occlusion is normal; 60 frames at 120 Hz are not,
    # and a marker set renamed in Motive is reported within a second of capture time (at the
    # first frame past this window).
    missing_after_s: 0.5
    console_period_s: 10.0       # the console gets rate, drops and errors this often
    # The markers and F_N go out every frame; the pose, which people read, at most this often
    # (on the frames' stamps: every frame of a camera up to this rate, docs/TOPICS.md)
    publish_max_rate_hz: 300.0
