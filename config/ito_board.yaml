# Ito, Takeuchi, Sasaki: the two-wheeled caster board (section 3.4) and its inputs (Table 1).
# Units: SI; angles in degrees only where the paper prints them (Table 1), converted on load.
/**:
  ros__parameters:
    board:
      mass_kg: 5.0              # M_b
      length_m: 0.8             # l, board length (inertia only)
      width_m: 0.2              # w, board width (inertia only)
      half_wheelbase_m: 0.30    # d: caster joints at board x = +d (front) and -d (rear)
    integration:
      step_s: 0.008333333333333333   # RK4 step 1/120 s, as in the paper
      initial_speed_mps: 0.0    # "propel the board from the rest state"
    # Table 1 rows: f (Hz); phases phi_1, phi_2, phi_F (deg); amplitudes A1, A2 (deg),
    # F_A (N), T_A (N m). alpha_1 = A1 sin(2 pi f t + phi_1), alpha_2 = -A2 sin(2 pi f t + phi_2),
    # F_N = F_A sin(2 pi f t + phi_F), T = T_A sin(2 pi f t + phi_F).
    trials:
      trial_1: {f_hz: 2.9, phi1_deg: 138.4, phi2_deg: 147.7, phiF_deg: 190.4, A1_deg: 15.0, A2_deg: 32.1, FA_N: 105.5, TA_Nm: -10.1}
      trial_2: {f_hz: 2.9, phi1_deg: 114.3, phi2_deg: 140.8, phiF_deg: 132.3, A1_deg: 23.3, A2_deg: 32.9, FA_N: -34.1, TA_Nm: 4.7}
      trial_3: {f_hz: 2.9, phi1_deg: 0.0, phi2_deg: 43.3, phiF_deg: 8.7, A1_deg: 21.5, A2_deg: 19.6, FA_N: -33.4, TA_Nm: 3.0}
      trial_4: {f_hz: 2.5, phi1_deg: 51.8, phi2_deg: 29.5, phiF_deg: 37.5, A1_deg: 11.6, A2_deg: 12.4, FA_N: 13.8, TA_Nm: 6.7}
      trial_5: {f_hz: 3.1, phi1_deg: -15.2, phi2_deg: 19.0, phiF_deg: -5.1, A1_deg: 22.4, A2_deg: 27.8, FA_N: -33.8, TA_Nm: 3.8}
