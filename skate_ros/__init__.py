"""skate_ros: real-time estimation on a rider's caster board, and a speed-wobble monitor.

Layers (imports only point down): ``core`` (plain numpy/scipy science, no rclpy) ->
``formats`` and ``natnet`` (files and the wire, no rclpy) -> ``nodes`` (thin rclpy shells) ->
``cli`` (the ``skate-ros`` command).
"""
