# An independent MuJoCo simulation of Ito's caster board (skate_ros/mujoco_board, docs/MUJOCO.md).
# Board mass, size and half wheelbase d come from config/ito_board.yaml (the same board); this file
# holds what the reduced model lacks. SI units, radians.
/**:
  ros__parameters:
    trial: 5                     # Table 1 row of config/ito_board.yaml driving the inputs
    duration_s: 4.0              # length of the recorded session ("a few seconds", < 1 MB)
    settle_s: 0.3                # before t = 0: wheels settle into the ground, inputs off
    # Coast-down after duration_s (mujoco-session --coast): the rider lets go, the casters return
    # straight and F_N, T fade out (all four inputs times a raised cosine over release_ramp_s,
    # about one stride), then the board rolls on its own for the rest of coast_s.
    coast_s: 0.0
    release_ramp_s: 0.3
    rate_hz: 120.0               # mocap frame rate (Ito 2.3: 120 fps)
    substeps_per_frame: 40       # MuJoCo step = 1/(rate * substeps) = 0.208 ms (docs/MUJOCO.md: the book)
    geometry:
      wheel_radius_m: 0.035      # a 70 mm urethane caster wheel
      fork_drop_m: 0.04          # steering joint (board underside) to wheel axle, vertical
      caster_trail_m: 0.0        # axle behind the steering axis (0: reduced-model kinematics)
      board_thickness_m: 0.015
    inertia:
      # The board + casters + wheels together have Ito's total mass M and yaw inertia I about the
      # centre, so every difference from the reduced model comes from the parts' own dynamics.
      caster_mass_kg: 0.20       # fork, bearing and plate of one caster
      caster_size_m: [0.06, 0.05, 0.04]   # box the caster inertia is computed from (x, y, z)
      wheel_mass_kg: 0.15        # one wheel with its bearings
      wheel_width_m: 0.03        # solid-cylinder inertia of the wheel
    contact:
      sliding_friction: 0.8      # urethane on concrete, dry
      # Rolling resistance (Crr) applied as dry friction on each axle, sized Crr * N * r with N
      # the board's own weight per wheel (the model moves the board's mass only, so the coast-down
      # deceleration stays Crr g as for board + rider). MuJoCo's contact rolling friction shares
      # the friction cone with sliding and would take lateral grip from a rolling wheel.
      rolling_resistance: 0.005  # Crr, hard urethane wheel on smooth concrete
      steering_friction_nm: 0.01 # dry friction in each caster's steering bearing
      solref_timeconst_s: 0.005  # contact stiffness: >= 2 MuJoCo steps, about 0.2 mm sink
      solref_dampratio: 1.0
      impratio: 10.0             # friction impedance / normal: limits soft-contact creep
      # The rider's weight on the board centre (Ito 2.3: a 65 kg subject): it gives the wheels
      # their grip. Not his mass: Ito's model, and this one, accelerate the board's mass only.
      rider_load_n: 637.65
    steering:
      # PD servo with velocity feed-forward: kp as a position actuator, kv as a velocity actuator
      # fed with d(alpha)/dt (implicit in MuJoCo's implicitfast integrator).
      kp_nm_per_rad: 50.0        # sqrt(kp/I_steer) * step = 0.125 < 1: explicit part stable
      kv_nms_per_rad: 0.5
    recording:
      marker_heights_m: {board: 0.10, front: 0.18, rear: 0.18}  # deck marker; toe markers
      marker_noise_m: 0.0005     # white noise per axis, 0.5 mm
      force_noise_n: 1.0         # white noise on the F_N channel
      seed: 7
