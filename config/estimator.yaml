# The board estimator (docs/ESTIMATION.md): the online EKF (section `online`) and Ito's offline
# method (section `paper`). SI units, radians inside.
/**:
  ros__parameters:
    online:
      marker_roles: [board, front, rear]   # labels of centre, front-toe, rear-toe markers
      # Measurement noise (R): white noise per marker axis and on the force channel.
      marker_noise_m: 0.0005
      force_noise_n: 1.0
      # Toe markers' offset from their caster joints, board frame [x, y]; its prior 1-sigma.
      # With sigma > 0 the offset is a state, estimated from the marker geometry; 0 fixes it.
      toe_marker_offset_m: [0.0, 0.0]
      toe_marker_offset_sigma_m: 0.05
      # Prior at (re)start: the board starts from rest ("propel the board from the rest state").
      initial_speed_sigma_mps: 0.3
      initial_frequency_hz: 2.9            # Ito: the motion is "commonly 3 Hz"
      initial_frequency_sigma_hz: 0.4
      initial_frequency_rate_sigma_hz_per_s: 0.3  # a rider's cadence change (see q_frequency_rate)
      initial_wheel_angle_sigma_rad: 0.5
      initial_force_sigma_n: 60.0
      initial_torque_sigma_nm: 8.0
      # Process noise densities (Q = q^2 dt): how fast each quantity may change beyond the model.
      q_position_m: 0.002                  # m/sqrt(s): unmodelled slip of the centre
      q_heading_rad: 0.01                  # rad/sqrt(s)
      q_speed_mps: 0.05                    # m/s/sqrt(s): unmodelled longitudinal forces
      q_wheel_angle_rad: 0.05              # rad/sqrt(s): amplitude/phase wander of alpha_i
      q_force_n: 6.0                       # N/sqrt(s): of F_N
      q_torque_nm: 1.0                     # N m/sqrt(s): of T
      # Cadence: f' = fdot, fdot a random walk. Physics, not the test cases: a rider changes
      # cadence by a few tenths of a Hz within about a second (Ito's riders: 2.5-3.1 Hz), so
      # the rate wanders by ~0.1 Hz/s per sqrt(s) (a 0.3 Hz change builds up over ~2 s);
      # |fdot| is capped at 2 Hz/s.
      q_frequency_hz: 0.02                 # Hz/sqrt(s): frequency random walk (steps)
      q_frequency_rate_hz_per_s: 0.1       # Hz/s/sqrt(s): random walk of the cadence rate
      frequency_min_hz: 0.5                # the tracked frequency is kept inside these bounds
      frequency_max_hz: 8.0
      frequency_rate_max_hz_per_s: 2.0
      # Adaptive process noise: per-dof marker NIS averaged over nis_time_constant_s (~30
      # frames x 6 dof: mean 1, 1-sigma ~0.1 when the model fits); above nis_threshold
      # (5 sigma) the frequency and rate noise variances are scaled by (NIS/threshold)^2.
      nis_time_constant_s: 0.25
      nis_threshold: 1.5
      nis_max_q_scale: 100.0
      # Paper's assumption F_N and T in phase, applied as a pseudo-measurement when the force
      # channel is missing: 1-sigma of sin(phase difference).
      same_phase_sigma: 0.05
      # Innovation gating: Mahalanobis distance squared per marker (2 dof) and force (1 dof).
      gate_chi2_marker: 16.0               # chi2(2) tail 3.4e-4
      gate_chi2_force: 12.0                # chi2(1) tail 5.3e-4
      max_consecutive_rejections: 60       # then restart (0.5 s at 120 Hz)
      # A speed above this (or a wheel angle at 90 deg, or a non-finite state) means the filter
      # diverged, not that the rider is fast (Rosatello's highest wobble speed is 14.8 m/s): it
      # restarts. Seen after a 0.36-s time jump forward: u 1112 m/s, then P overflowed.
      max_plausible_speed_mps: 30.0
      # Timing.
      restart_gap_s: 1.0                   # a gap longer than this restarts the filter cleanly
      reorder_tolerance_s: 0.5             # an older frame within this is dropped; beyond, restart
      # The filter and the fits run on frame numbers x the source's period, which the stamps'
      # clock mapping cannot stretch; a frame whose number and stamp disagree by more than this
      # is timed by its stamp instead (a restarted counter)
      frame_clock_tolerance_s: 0.05
      max_step_s: 0.05                     # coasting is integrated in steps no longer than this
      fit_window_s: 2.0                    # fit_valid once this long since the (re)start
      # Coasting without usable markers: the model alone carries the state (speed, heading)
      # for at most max_coast_s, and only while the centre's position sigma stays below
      # max_coast_position_sigma_m; then "no fix": no estimates until two complete frames.
      max_coast_s: 1.0
      max_coast_position_sigma_m: 0.05     # 100 marker sigmas; see docs/ESTIMATION.md
      # Input plausibility: a coordinate or an F_N beyond these is a corrupt sample, not a
      # measurement (a mocap volume is tens of metres; a rider's push is hundreds of N).
      max_coordinate_m: 1000.0
      max_force_n: 10000.0
      # A stamp this far past the session's t = 0 starts a new session (phases are referred
      # to t = 0; 2 pi f t must stay exact in float64: 1e-6 rad at 3 Hz over a day).
      max_session_s: 86400.0
    window_fit:
      # Sliding-window fit of alpha_1, alpha_2, F_N with one shared frequency over the last
      # online.fit_window_s (core/estimation/window_fit.py); it supplies the Table 1 row once valid.
      fit_every_frames: 12                 # fit every N frames (10 Hz at 120 Hz): cost, not accuracy
      fit_max_rate_hz: 10.0                # and at most this often at higher frame rates
      fit_iterations: 1                    # Gauss-Newton steps from the previous solution
      fit_cold_iterations: 6               # from the EKF's frequency (amplitudes from zero)
      fit_max_samples: 1024                # ring buffer: fit_window_s x the highest frame rate
      fit_min_fill: 0.8                    # fraction of the window's frames present to be valid
      # residual variance / reference variance above this: the window does not hold one
      # sinusoid (a step or drift inside it) and the EKF's row is reported instead. 240
      # samples: the ratio's sd for a good fit is sqrt(2/240) = 0.09, so 2 is ~11 sd away.
      fit_max_residual_ratio: 2.0
      fit_max_correlation: 0.99            # cap of the residuals' AR(1) rho (noise-model limit)
      # sd of the EKF's frequency over the window above this: the frequency moved inside the
      # window (step, drift). The EKF's frequency noise is 3.5-4.8 mHz RMS (docs/ESTIMATION.md),
      # so 10 mHz is ~2x it; a 0.05 Hz/s drift spreads it by 0.1/sqrt(12) = 29 mHz over 2 s.
      fit_max_frequency_spread_hz: 0.01
    marker_fit:
      # Output-error fit of the row and the board state to the raw markers and F_N over the
      # last online.fit_window_s (core/estimation/marker_fit.py): the maximum-likelihood row, at the
      # Cramer-Rao bound of the window (benchmarks/accuracy.py); it supplies the Table 1 row
      # (T_A included) once valid, else the window fit's or the EKF's row is reported.
      fit_every_frames: 24                 # 5 Hz at 120 Hz: cost, not accuracy (staged per frame)
      fit_max_rate_hz: 5.0                 # and at most this often at higher frame rates (a 1 kHz
                                           #   window holds 8x the samples: each fit costs more)
      # A fit on a window a k-th of fit_window_s (after a start or a change) runs k stages per
      # frame, at most this many: its stages cost about a k-th each, plus a fixed part (numpy
      # calls). Measured (trial 3, 20 seeds, worst cold start): 1 -> 2.02 s, 2 -> see README
      max_stages_per_frame: 2
      # Shortest window fitted: after a (re)start, or after a window the model did not fit
      # (a step: the next windows start this far back and grow to fit_window_s). 1 s holds 3
      # cycles at Ito's 3 Hz; its bound is 2^1.5 = 2.8x the 2-s one for f, 1.4x for amplitudes.
      min_window_s: 1.0
      grid_substeps: 2                     # integration points per frame interval; 1 leaves a
                                           # model error of 0.015 in chi^2/dof, 2 and 4 agree
      max_samples: 1024                    # ring buffer: fit_window_s x the highest frame rate
      min_fill: 0.8                        # fraction of the window's frames with the centre marker
      cold_iterations: 12                  # Gauss-Newton steps at most from the guess (6 stopped
                                           # 2 deg short at low speed after a start, measured)
      # Cold fits with F_N take f from the force samples' periodogram peak within this of the
      # reported f: the EKF's f was 0.05-0.3 Hz off in the first second (trials 3, 4, measured);
      # 0.6 Hz covers Ito's 2.5-3.1 Hz from the EKF's 2.9 Hz start
      cold_frequency_span_hz: 0.6
      warm_iterations: 4                   # ... from the previous window's solution (usually 1)
      stop_step_sigma: 0.1                 # stop once a step is below 0.1 sigma everywhere
      damping: 0.0                         # Levenberg damping (x diag of J^T J): none (Gauss-Newton)
                                           # until a step fails, then 1e-3 and up by 10x per failure
      # chi^2/dof (markers; force) above 1 + chi2_floor + max_chi2_sigmas sqrt(2/dof): one
      # sinusoid does not describe the window (a step, a drift, an effect the model lacks) and
      # the fit is not used. At 2 s x 120 Hz: markers 1434 dof (sd 0.037) -> 1.24, force 241
      # dof (sd 0.091) -> 1.51; a fixed 1.25 rejected good 1-s windows on the force's noise
      # (1.24 at the truth, measured). Converged fits give 0.95-1.0 on simulated sessions;
      # real markers: set online.marker_noise_m to the system's noise (Motive reports it).
      max_chi2_sigmas: 5.0
      chi2_floor: 0.05                     # quadrature, interpolation and timing (~0.015 measured)
      max_step_sigma: 0.5                  # converged (valid): last step below 0.5 sigma everywhere
      # A fit that only ran out of iterations (it fits, no drift) keeps the last valid row for
      # at most this many fits in a row (0.2 s each at 24 frames): windows growing after a start
      # move their optimum by a few sigma, and warm_iterations fell short there (trial 3)
      max_held_fits: 2
      # The fits (window and markers) describe windows that ended up to ~0.3 s ago, as an
      # average over them. Not used while the EKF's frequency is more than this many of its
      # sigmas away (a step since: it shows in the EKF first) ...
      max_ekf_disagreement: 4.0
      # ... or while the EKF's frequency rate times (now - window centre), the average's lag
      # under a drift, exceeds this: the rate's noise at a constant cadence is 0.007-0.008
      # Hz/s RMS (measured, trials 1, 3, 4), i.e. ~10 mHz RMS over the ~1.2 s, so 35 mHz is
      # ~3.5 sd (20 mHz dropped to the EKF's row on 5 % of frames); 0.05 Hz/s gives 40-60 mHz.
      max_drift_lag_hz: 0.035
      # (and the EKF leads the fit by half of it in the rate's direction, and its rate is this
      # many of its sigmas: an EKF settling after a start, or overshooting, moves like a drift
      # but is unsure of its rate)
      drift_rate_sigmas: 2.0
      # ... and the EKF leads by at least this share of rate x (now - centre): a drift makes the
      # two agree (lead/lag ~1 +- 0.2 at 0.05 Hz/s from the rate's 0.007 Hz/s and the EKF's
      # 4 mHz noise); an EKF overshooting after a start showed 21 mHz against 170 (trial 4)
      drift_lead_share: 0.5
      # Score test for a frequency rate in the window (chi^2(1) at a constant cadence) above
      # this: the cadence drifts and one sinusoid would lag by fdot T / 2. 10.8 = the 0.1 %
      # tail; a 0.05 Hz/s drift scores in the thousands.
      max_drift_chi2: 10.8
      # f of successive converged windows (they share most of their data) differing by more
      # than this many of their sigmas combined: the cadence moves (a drift the score test
      # misses on small-amplitude windows). At a constant cadence the largest of 875 pairs was
      # 1.8 (trials 1, 3, 4, 5, 5 seeds); a 0.05 Hz/s drift gave a median of 4-36 (measured)
      max_frequency_move_sigmas: 3.0
      # A window that does not fit restarts the window min_window_s back (a step), unless a
      # frequency rate explains this share of its excess chi^2 (a drift: restarting would give
      # short windows, which hide a drift from the score test, measured 0.4-2 at 1.2-1.4 s).
      drift_share: 0.5
    bandpass:
      # Band-pass of alpha_1, alpha_2 and F_N centred on the EKF's frequency
      # (core/estimation/tracking_bandpass.py): the denoised inputs, and a row from them.
      relative_bandwidth: 0.5              # -3 dB band f (1 +- 0.25): Ito's riders 2.5-3.1 Hz
      retune_tolerance: 0.01               # re-centre when f (or the frame rate) moves by 1 %
      # settled after this many cycles since the start: a 2nd-order band-pass of relative
      # bandwidth 0.5 has Q = 2, an envelope time constant Q / (pi f) = 0.64 cycles; 5 of them
      settle_cycles: 3.2
    row_summary:
      # The reported row of a rider who is not a metronome (core/estimation/row_summary.py):
      # the row sampled every sample_period_s over online.fit_window_s; while no fit is valid
      # its mean, with the Newey-West variance of that mean over lags up to newey_west_lag_s
      # (about two strides at 3 Hz: the EKF's row errors correlate over a stride or two; 0.375
      # s left T_A at 85 % within 2 sigma on the strong rider, 0.75 s at 90 %, measured)
      sample_period_s: 0.025
      newey_west_lag_s: 0.75
    paper:
      fft_pad_factor: 1                    # 1 = the plain periodogram of the session
      bandpass_relative_bandwidth: 0.5     # 2nd-order band-pass: -3 dB band = f (1 +- bw/2)
      min_speed_mps: 0.15                  # wheel angles below this speed are interpolated
      torque_min_nm: -15.0                 # grid search range for T_A
      torque_max_nm: 15.0
      torque_step_nm: 0.1                  # Ito 3.4: increments of 0.1 N m
      torque_coarse_step_nm: 2.0           # coarse pass, then the 0.1 N m grid around its best
