# Wobble-monitor node: Rosatello's models at the estimated speed, and the rider warning.
wobble_monitor:
  ros__parameters:
    rosatello_config: rosatello.yaml  # the parameter set of Rosatello's models
    somatosensory_weight: 0.5         # the rider's W_s (Model 2): the parameter that decides
                                      #   whether a wobble exists at all (none above 0.3)
    table_max_speed_mps: 15.0         # margins are tabulated up to this speed (exact beyond)
    table_step_mps: 0.01              # ... every this many m/s, interpolated in between
    diagnostics_period_s: 1.0
    stale_check_period_s: 0.05        # how often the monitor checks that frames still come
    queue_depth: 100                  # estimates held while a callback runs (as the estimator's)
    publish_max_rate_hz: 300.0        # /wobble/margins every frame up to this rate, else the
                                      #   newest at it (the warning is evaluated every frame)
    compact_topics:                   # the warning's compact form for firmware, sent with it
      level: /rider/level             # std_msgs/UInt8: 0 OK, 1 WARN, 2 ERROR, 3 STALE
      time_to_wobble: /rider/time_to_wobble  # std_msgs/Float32, s; -1 when not approaching
    warning:
      warn_speed_margin_mps: 0.5      # WARN within this of the critical wobble speed
      lookahead_s: 1.2                # WARN when the current acceleration reaches it this soon
                                      #   (1.0 s would leave a lead of only 1.03 s at trial 1's
                                      #   2.4 m/s^2: docs/benchmarks/warnings.md)
      warn_real_part_per_s: -0.3      # WARN when the wobble pole's real part rises above this
                                      #   (-0.5 would fire 1.6 m/s early for W_s = 0.2: 9 s
                                      #   ahead at trial 3's 0.17 m/s^2, a false alarm)
      hysteresis_mps: 0.2             # a raised level clears only this far beyond its threshold
      hysteresis_real_part_per_s: 0.2
      hold_s: 0.5                     # and only after staying clear this long
      max_rate_hz: 20.0               # at most this many messages per second (changes: at once)
      accel_time_constant_s: 0.3      # smoothing of the speed trend behind the lookahead
      stale_after_s: 0.2              # no frame for this long: level 3 (STALE), and why;
                                      #   24 frames at 120 Hz, under the wearable's 0.5 s
      warn_below_self_stable_speed: false  # Model 2's slow real divergence at walking pace is
                                      #   balanced by every rider: reported, not buzzed
    scoring:                          # offline scoring only (warn-eval, benchmarks/warnings.py)
      approach_horizon_s: 5.0         # an alarm is false if the true speed stays more than
                                      #   warn_speed_margin_mps below the wobble speed this long
