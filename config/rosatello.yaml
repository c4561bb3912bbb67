# Rosatello et al., "The skateboard speed wobble" (DETC2015-47326): Table 1 (average
# skateboard-rider), the Model 2 ankle-torque controller of eq. (26) and the analysis set-up.
# SI units; pivot angles in degrees as Table 1 prints them (radians inside the code).
# Section names only group keys; every leaf key is a RosatelloParams field.
/**:
  ros__parameters:
    environment:
      g: 9.81                   # m/s^2 (gives k_cr = 568.59 N m/rad, u_cr = 1.2841 m/s)
    board:
      m_B: 3.0                  # kg, skateboard mass
      h: 0.07                   # m, board height above the axle plane
      I_Bx: 0.025               # kg m^2, board roll inertia
      a: 0.6                    # m, wheelbase
    trucks:
      lambda_f_deg: 45.0        # deg, front pivot angle
      lambda_r_deg: 45.0        # deg, rear pivot angle
      k_gamma: 250.0            # N m/rad, overall truck torsional stiffness
      mu: 1.0                   # k_gamma_f / k_gamma_r
    rider:
      m_R: 75.0                 # kg, rider mass
      l: 0.7                    # m, rider COM height above the board
      p: 0.0                    # m, rider COM ahead of the board centre (p > 0: forward)
      I_Rx: 12.0                # kg m^2, rider roll inertia about the COM (Table 1 "I_Bx = 12")
      m_f: 3.0                  # kg, feet mass, moved to the board in Model 2 (eq. 15)
      I_fx: 0.45                # kg m^2, feet roll inertia, moved to the board (eq. 16)
    controller:                 # Model 2, eq. (26); Peterka 2002 and Casadio 2005 values
      K_p: 1000.0               # N m/rad, active proportional gain
      K_d: 100.0                # N m s/rad, active derivative gain
      K: 94.0                   # N m/rad, passive ankle stiffness
      C: 5.8                    # N m s/rad, passive ankle damping
      W_s: 0.5                  # somatosensory weight (W_v = 1 - W_s); 0.5 at small sway
      delay_s: 0.0              # s, neural delay of the active torque (paper: none; ~0.1 s
                                #   in identified human balance loops), an extension
      pade_order: 3             # order of the Pade approximation of that delay
    analysis:
      u_max: 20.0               # m/s, top of the speed scan (paper's figures: 72 km/h)
      u_step: 0.05              # m/s, scan spacing for bracketing the wobble onset
      wobble_f_min_hz: 1.0      # Hz, band of the wobble mode (Rosatello: 4-9 Hz at onset):
      wobble_f_max_hz: 12.0     #   a pole outside it, or a real pole, is never the wobble
      u_report: 5.0             # m/s, speed `skate-ros wobble` reports without --speed
      u_valid_max: 45.0         # m/s, fastest speed evaluated: the downhill skateboard record
                                #   is about 40 m/s; a faster estimate is bad input (refused)
