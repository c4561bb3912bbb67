# How the board state and wheel angles are read off the three markers (batch analysis).
/**:
  ros__parameters:
    derivative_window_s: 0.075   # Savitzky-Golay window for marker velocities (9 frames at 120 Hz)
    derivative_order: 3          # polynomial order of that window
    min_speed_mps: 0.15          # below this the no-slip direction (hence alpha_i) is undefined
