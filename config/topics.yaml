# Topic names and marker layout shared by every node, the recorder, the player and the MCAP
# session reader. Message types are documented in docs/TOPICS.md.
/**:
  ros__parameters:
    world_frame: world            # REP-103 world frame (x = goal direction, z up)
    board_frame: board            # board frame (x towards the front wheel, y left)
    marker_labels: [board, front, rear]   # board centre, front and rear toe markers
    force_label: FN               # lateral force channel (along board y), N
    topics:
      markers: /mocap/markers             # sensor_msgs/PointCloud2, visible markers only
      marker_labels: /mocap/marker_labels # std_msgs/String (JSON), transient local
      board_pose: /mocap/board_pose       # geometry_msgs/PoseStamped
      force: /mocap/force                 # geometry_msgs/WrenchStamped, force.y = F_N
      wheel_angles: /board/wheel_angles   # sensor_msgs/JointState
      odometry: /board/odometry           # nav_msgs/Odometry with covariance
      wrench_estimate: /board/wrench_estimate  # geometry_msgs/WrenchStamped (F_N, T)
      sine_fit: /board/sine_fit           # std_msgs/Float64MultiArray, 8 x [value, sigma]
      wobble_margins: /wobble/margins     # std_msgs/Float64MultiArray
      rider_warning: /rider/warning       # diagnostic_msgs/DiagnosticArray (wearable contract)
      diagnostics: /diagnostics           # diagnostic_msgs/DiagnosticArray
      clock: /clock                       # rosgraph_msgs/Clock (player)
