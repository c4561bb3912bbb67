"""File formats (no rclpy): rosbag2-compatible MCAP, the marker PointCloud2 layout, C3D, CSV."""
from __future__ import annotations

from .marker_cloud import FIELDS, POINT_STEP, pack_markers, unpack_markers
from .rosbag2_mcap import BagMessage, BagReader, BagWriter, TopicInfo, qos_profile_yaml
from .session_io import read_session, session_format, write_session

__all__ = ['FIELDS', 'POINT_STEP', 'pack_markers', 'unpack_markers', 'BagMessage', 'BagReader',
           'BagWriter', 'TopicInfo', 'qos_profile_yaml', 'read_session', 'session_format',
           'write_session']
