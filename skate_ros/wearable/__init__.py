"""The wearable link without ROS: the frame a device decodes, its COBS framing, and the link.

``frame``: the fixed 14-byte frame (docs/WEARABLE.md, "The frame byte by byte"), encoded and
checked here and by firmware/skate_wearable.c. ``link``: the transports (serial, UDP) and the
state machine that reopens a lost port with backoff. No rclpy: the node
(skate_ros/nodes/wearable_link.py) is a thin shell over these.
"""
