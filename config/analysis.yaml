# Residual analysis (skate-ros analyze): input identification, residual tests and the
# effect-selection loop. Units SI; see docs/ANALYSIS.md for what each stage does.
/**:
  ros__parameters:
    identify:
      # Ito's rider strides at 2.5-3.1 Hz (Table 1); the shared frequency is searched in this band.
      min_frequency_hz: 0.5
      max_frequency_hz: 8.0
      frequency_grid_hz: 0.002        # grid step of the first (coarse) frequency search
      # The toe markers are at most this far from their joints (a shoe is ~0.1 m wide).
      max_marker_offset_m: 0.15
      # A force channel delayed by more than this is a wiring fault, not a time offset.
      max_time_offset_s: 0.15
      time_offset_grid_s: 0.002       # step of the profile scan that seeds the dt_s fit
      # Below this speed the kinetic-energy balance is dominated by noise in u (m/s).
      min_speed_mps: 0.3
      # Numerical floors of the estimated noise (a noise-free simulation would make the noise
      # covariance singular): far below any real mocap (~1e-4 m) or force channel (~0.1 N).
      noise_floor_m: 1.0e-6
      noise_floor_n: 1.0e-4
      # Upper bound of the cornering compliance 1/C_alpha: 0.01 rad/N is a slip angle of 0.57 deg
      # per newton of lateral force (C_alpha = 100 N/rad), far softer than any wheel on the
      # ground (a urethane caster: ~1e3-1e4 N/rad); the bound only keeps the fit finite.
      max_cornering_compliance_rad_per_n: 0.01
      # Upper bound of the lateral creep compliance k (slip velocity per newton of lateral
      # force): 0.01 m/(N s) creeps 0.5 m/s sideways under 50 N, far beyond any contact that
      # still rolls (the MuJoCo board: ~8e-4); the bound only keeps the fit finite.
      max_lateral_creep_m_per_ns: 0.01
      # Upper bound of contact_lag's relaxation time: at 0.1 s a wheel turning at 5 rad/s would
      # slip at 0.5 rad (29 deg), sliding, not rolling; the bound only keeps the fit finite.
      max_contact_lag_s: 0.1
      # The forward simulation scales lateral_creep's power by (u / this)^2 below this speed:
      # a finite creep power over u -> 0 has no one-degree-of-freedom meaning (the board would
      # creep sideways at rest). The fit never sees it: it uses frames above min_speed_mps.
      lateral_creep_min_speed_mps: 0.3
      # Released inputs (a coast-down at the end of a session): when every input channel's RMS
      # over the last stride is below this fraction of its RMS over the first half, the rider let
      # go; the sinusoids are then fitted times a raised-cosine fade-out whose start and length
      # (up to max_release_ramp_s) are fitted with them. Noise-only channels sit at ~0.05 of the
      # driven level (1 N against trial 5's 24 N RMS), a driven one at ~1.
      release_activity_threshold: 0.3
      max_release_ramp_s: 2.0
    residual:
      # The work residual is taken over windows of this many frames. Short windows resolve the
      # stride's second harmonic, which separates T_A from constant forces; the energy noise of
      # overlapping derivative windows is correlated and that is in the covariance.
      window_frames: 3
      # Savitzky-Golay window for the generalized-force residual's du/dt, da/dt, db/dt (spectrum).
      force_residual_window_s: 0.15
      force_residual_order: 4
      # Relative error of the model's own arithmetic (a 9-frame cubic Savitzky-Golay derivative
      # is off by ~(2 pi f h)^4 ~ 3e-3 at the stride's 2nd harmonic): it sets the floor of the
      # residuals' predicted sigma, so noise-free data does not turn that error into "effects".
      model_relative_error: 0.003
      ljung_box_lags: 10              # lags of the whiteness test (capped at n/4)
      spectrum_segment_s: 2.0         # Welch segment length of the residual spectra
    selection:
      # Family-wise significance of the loop: each round tests every candidate with a
      # likelihood-ratio test at significance_level / (number of candidates) (Bonferroni), and an
      # effect is added only if its BIC also improves. The residual is called white when the
      # Ljung-Box p-value of every channel exceeds whiteness_level / (number of channels).
      significance_level: 0.001
      whiteness_level: 0.001
      # Two significant candidates whose penalised likelihood ratios (LR - 2 k) differ by less
      # than this (a likelihood ratio below e^3 = 20: Kass & Raftery's "strong" evidence) are
      # reported as ambiguous on this session, with their likelihood ratio.
      distinguishable_lr: 6.0
      max_rounds: 4                   # a safety stop; the loop normally ends by the tests
      # Candidates fitted to the whole session each round: this many best by the score test at
      # the current model, and this many best by the local pre-screen (the union).
      full_fit_candidates: 3
      # Levenberg-Marquardt iterations of one whole-session fit (it converges in 4-8 from the
      # local regression's seed).
      max_iterations: 15
      # A significant candidate that cannot reach the best one's penalised LR less
      # distinguishable_lr stops iterating: its penalised LR plus this many times the gain a
      # Gauss-Newton step would still make stays below it (the step's gain is exact for a
      # quadratic cost; the factor covers the curvature the quadratic misses).
      give_up_factor: 10.0
      # Sessions of noise alone simulated from the final model for the floor (parametric
      # bootstrap); 0 skips the floor.
      floor_replicates: 3
      # The power at which `detectable` is quoted (0.5: the 50 % detection threshold).
      detection_power: 0.5
    plausible:
      # The physical range of each effect analyze reports, [low, high] in the unit of its JSON
      # (docs/ANALYSIS.md, "Physical ranges"); a fitted value outside it is flagged implausible
      # beside its value. Sizes for the 5 kg board of config/ito_board.yaml (M g = 49 N).
      # Viscous rolling, per wheel: 5 N s/m at 3 m/s is 30 N on both wheels, a deceleration of
      # 6 m/s^2 that would stop the board within a second (lab sizes: 1-3 N s/m).
      c_v: [0.0, 5.0]
      # Dry rolling, per wheel: f_c = Crr M g / 2; 2.5 N is Crr 0.1, ten times a hard wheel on
      # a lab floor and a soft tyre's on sand (MuJoCo's axle: 0.12 N).
      f_c: [0.0, 2.5]
      # Air drag 0.5 rho Cd A: 1.0 kg/m is Cd A = 1.7 m^2 at rho 1.2 kg/m^3, twice a standing
      # adult's (0.5-0.8 m^2; lab sizes 0.3-0.6 kg/m).
      c_d: [0.0, 1.0]
      # Ground slope: 3 deg (5 %) is steeper than any floor built level (within ~0.3 deg) and
      # more than half of an accessibility ramp's 1:12 (4.8 deg); one would see it.
      angle_rad: [0.0, 0.0524]
      # Yaw damping: 2 N m s/rad at a 2 rad/s turn is a 4 N m moment, as large as Ito's whole
      # yaw input T_A (3.8 N m) (lab sizes 0.2-1).
      c_yaw: [0.0, 2.0]
      # Wheel spin inertia J / r^2 per wheel is at most the wheel's mass (a thin ring); a
      # skateboard or caster wheel weighs 0.05-0.5 kg (MuJoCo's: 0.15 kg, m_w 0.075 kg).
      m_w_kg: [0.0, 1.0]
      # Force-channel delay: a force plate on the mocap's sync is within a frame (8 ms); a
      # separately clocked wireless system a few tens of ms (lab sizes 20-50 ms). 0.1 s is
      # beyond any of them (0.15 s, identify.max_time_offset_s, is a wiring fault).
      dt_s: [-0.1, 0.1]
      # Toe-marker offset from its caster joint (its length): a shoe is ~0.1 m wide, so a
      # marker 8 cm off the joint is off the shoe (lab sizes 2-4 cm).
      offset_m: [0.0, 0.08]
      # Cornering stiffness of one wheel: a urethane caster 1e3-1e4 N/rad; 300 is a third of
      # the softest, a rigid wheel has no upper limit that matters (1e9).
      C_alpha_N_per_rad: [300.0, 1000000000.0]
      # Lateral creep compliance: 5e-3 m/(N s) creeps 0.25 m/s sideways under 50 N, a wheel
      # that slides rather than rolls (MuJoCo's soft contact: ~8e-4).
      k_creep_m_per_Ns: [0.0, 0.005]
      # Contact lag: a wheel's relaxation length is about its contact patch (mm), ~1-5 ms at
      # 1-4 m/s (MuJoCo's: 2.1 ms); 20 ms is a pneumatic tyre's 4-8 cm.
      tau_s: [0.0, 0.02]
    report:
      dpi: 110
      figure_width_in: 7.0
      figure_height_in: 3.2
