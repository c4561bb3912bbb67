"""CDR (de)serialization of standard ROS 2 messages without rclpy, through rosbags' typestore.

The typestore is rosbags' ``ros2_kilted`` store, the distribution of the installed wheels.
rosbags 0.11.9 also has the newer ``ros2_lyrical``, but its sensor_msgs/PointField carries
constants (INT64, UINT64, BOOL) the Kilted wheels lack; ``ros2_kilted`` parses identically to
the wheels' schema text for every topic type and hashes to the same RIHS01 (checked in
``test/formats/test_msgdefs.py``). Messages are rosbags dataclasses; the
constructors below build the ones of ``config/topics.yaml`` from plain numbers.
"""
from __future__ import annotations

import functools
from typing import Any, Sequence

import numpy as np
from rosbags.typesys import Stores, get_typestore

from skate_ros.core.errors import FormatError
from . import msgdefs

STORE = Stores.ROS2_KILTED

NS_PER_S = 1_000_000_000


@functools.lru_cache(maxsize=1)
def typestore():
    """The shared rosbags typestore (built once)."""
    return get_typestore(STORE)


def msg_class(msg_type: str) -> type:
    """The rosbags dataclass of ``msg_type`` (``pkg/msg/Type`` or ``pkg/Type``).

    Raises:
        FormatError: the store does not know the type.
    """
    name = msgdefs.full_name(msg_type)
    try:
        return typestore().types[name]
    except KeyError:
        raise FormatError(f'message type {name!r} is not in the rosbags {STORE.value} store') \
            from None


def serialize(msg_type: str, obj: Any) -> bytes:
    """CDR bytes (little-endian, with encapsulation header) of message ``obj``.

    Raises:
        FormatError: ``obj`` does not fit ``msg_type``.
    """
    name = msgdefs.full_name(msg_type)
    try:
        return bytes(typestore().serialize_cdr(obj, name))
    except Exception as exc:  # rosbags raises several kinds; the caller needs one
        raise FormatError(f'cannot serialize {type(obj).__name__} as {name}: {exc}') from None


def deserialize(msg_type: str, data: bytes | memoryview) -> Any:
    """Message object from CDR ``data``.

    Raises:
        FormatError: ``data`` is not a valid ``msg_type`` (truncated, trailing bytes...).
    """
    name = msgdefs.full_name(msg_type)
    try:
        return typestore().deserialize_cdr(data, name)
    except Exception as exc:  # rosbags raises SerdeError, struct.error, IndexError...
        raise FormatError(f'cannot deserialize {len(data)} bytes as {name}: {exc}') from None


def split_ns(stamp_ns: int) -> tuple[int, int]:
    """Integer ns -> (sec, nanosec) with 0 <= nanosec < 1e9 (ROS Time convention)."""
    sec, nsec = divmod(int(stamp_ns), NS_PER_S)
    return sec, nsec


def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer ns."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def time_msg(stamp_ns_: int) -> Any:
    """builtin_interfaces/msg/Time."""
    return msg_class('builtin_interfaces/msg/Time')(*split_ns(stamp_ns_))


def header(stamp_ns_: int, frame_id: str) -> Any:
    """std_msgs/msg/Header."""
    return msg_class('std_msgs/msg/Header')(stamp=time_msg(stamp_ns_), frame_id=frame_id)


def string_msg(text: str) -> Any:
    """std_msgs/msg/String."""
    return msg_class('std_msgs/msg/String')(data=text)


def vector3(xyz: Sequence[float]) -> Any:
    """geometry_msgs/msg/Vector3."""
    x, y, z = (float(v) for v in xyz)
    return msg_class('geometry_msgs/msg/Vector3')(x=x, y=y, z=z)


def wrench_stamped(stamp_ns_: int, frame_id: str, force: Sequence[float],
                   torque: Sequence[float] = (0.0, 0.0, 0.0)) -> Any:
    """geometry_msgs/msg/WrenchStamped (force N, torque N m, in ``frame_id``)."""
    wrench = msg_class('geometry_msgs/msg/Wrench')(force=vector3(force), torque=vector3(torque))
    return msg_class('geometry_msgs/msg/WrenchStamped')(header=header(stamp_ns_, frame_id),
                                                        wrench=wrench)


def point_field(name: str, offset: int, datatype: int, count: int) -> Any:
    """sensor_msgs/msg/PointField."""
    return msg_class('sensor_msgs/msg/PointField')(name=name, offset=offset, datatype=datatype,
                                                   count=count)


def point_cloud2(stamp_ns_: int, frame_id: str, data: bytes, width: int,
                 fields: Sequence[tuple[str, int, int, int]], point_step: int,
                 is_dense: bool = True) -> Any:
    """sensor_msgs/msg/PointCloud2, unordered (height 1), little-endian.

    Args:
        fields: (name, offset, datatype, count) rows, e.g. ``marker_cloud.FIELDS``.
    """
    return msg_class('sensor_msgs/msg/PointCloud2')(
        header=header(stamp_ns_, frame_id), height=1, width=int(width),
        fields=[point_field(*f) for f in fields], is_bigendian=False,
        point_step=int(point_step), row_step=int(point_step) * int(width),
        data=np.frombuffer(bytes(data), dtype=np.uint8), is_dense=bool(is_dense))
