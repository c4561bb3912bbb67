# How far the simulated rider is from a metronome (core/board/realism.py, docs/MODEL.md).
# config/rider.yaml's `rider` names the preset; `none` is the paper's sinusoids exactly.
/**:
  ros__parameters:
    presets:
      none:
        phase_wander_deg_per_sqrt_s: 0.0   # stride phase random walk, deg per sqrt(s)
        wander_knot_s: 0.35                 # its increments' spacing: about a stride
        am_depth: 0.0                       # amplitude modulation depth (fraction)
        am_rate_hz: 0.0                     # ... and its rate
        stride_amplitude_sd: 0.0            # stride-to-stride amplitude sd (fraction)
        drift_hz_per_s: 0.0                 # cadence drift (the chirp's)
        step_hz: 0.0                        # cadence step ...
        step_time_s: 0.0                    # ... at this time
        dropout_rate_hz: 0.0                # marker dropout bursts per second (one marker each)
        dropout_min_s: 0.0                  # burst length, uniform between these
        dropout_max_s: 0.0
      mild:
        phase_wander_deg_per_sqrt_s: 8.0
        wander_knot_s: 0.35
        am_depth: 0.06
        am_rate_hz: 0.25
        stride_amplitude_sd: 0.02
        drift_hz_per_s: 0.0
        step_hz: 0.0
        step_time_s: 0.0
        dropout_rate_hz: 0.1
        dropout_min_s: 0.1
        dropout_max_s: 0.3
      realistic:
        phase_wander_deg_per_sqrt_s: 18.0
        wander_knot_s: 0.35
        am_depth: 0.12
        am_rate_hz: 0.3
        stride_amplitude_sd: 0.04
        drift_hz_per_s: 0.01
        step_hz: 0.0
        step_time_s: 0.0
        dropout_rate_hz: 0.2
        dropout_min_s: 0.15
        dropout_max_s: 0.4
      strong:
        phase_wander_deg_per_sqrt_s: 30.0
        wander_knot_s: 0.35
        am_depth: 0.2
        am_rate_hz: 0.35
        stride_amplitude_sd: 0.06
        drift_hz_per_s: -0.02
        step_hz: 0.0
        step_time_s: 0.0
        dropout_rate_hz: 0.3
        dropout_min_s: 0.2
        dropout_max_s: 0.5
