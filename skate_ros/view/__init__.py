"""The viewer (`skate-ros view`) on Rerun: layout, message conversion, bag playback, outputs.
No rclpy here (the live node is skate_ros/nodes/viewer.py); Rerun is the extra 'view'."""
