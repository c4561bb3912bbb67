# The built-in simulated rider: Ito's model driven by a Table 1 trial, seen by a mocap system.
/**:
  ros__parameters:
    trial: 5                    # Table 1 row of config/ito_board.yaml (trial 5: the paper's best)
    duration_s: 10.0
    rate_hz: 120.0              # capture rate (Ito: 120 fps)
    seed: 1
    start: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
    marker_heights_m: {board: 0.10, front: 0.18, rear: 0.18}  # deck marker; toe markers on shoes
    toe_marker_offset_m: [0.0, 0.0]   # toe markers' offset from the caster joints, board frame
    marker_noise_m: 0.0005      # white noise per axis (0.5 mm, a typical calibrated volume)
    force_noise_n: 1.0          # white noise on the force channel
    drop_probability: 0.0       # chance that a frame is dropped (its number is skipped)
    # Occlusion gaps: "label:start_s:duration_s" entries (ROS parameters cannot be lists of maps)
    occlusions: []
    # Effects the simulated world has, as JSON objects {"kind": ..., "parameters": {...}}
    effects: []
    # How far from a metronome the rider pumps: a preset of config/rider_realism.yaml
    rider: none
