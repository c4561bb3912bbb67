"""A :class:`Session` as a rosbag2 bag: the markers, marker_labels and force topics.

Writing (topic names, frames and default labels from ``config/topics.yaml``):
- ``/mocap/marker_labels`` std_msgs/String, one JSON message at the first frame, offered as
  transient-local;
- ``/mocap/markers`` sensor_msgs/PointCloud2 per frame (layout of :mod:`.marker_cloud`);
- ``/mocap/force`` geometry_msgs/WrenchStamped per frame with a finite force, ``force.y = F_N``,
  ``frame_id`` = the board frame.
Every header stamp, log time and publish time = ``start_epoch_ns + round(t * 1e9)``; the rate and
the epoch go to ``custom_data`` (``skate_ros.rate_hz``, ``skate_ros.start_epoch_ns``).

Reading takes the same topics and ignores any other (a bag recorded from the live graph works):
without ``custom_data`` the rate is estimated from frame numbers and stamps, and ``t`` starts at
the first frame's stamp.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from . import cdr, marker_cloud
from .rosbag2_mcap import BagReader, BagWriter, qos_profile_yaml
from .settings import SessionParams, TopicsParams, session_params, topics_params

POINT_CLOUD2 = 'sensor_msgs/msg/PointCloud2'
STRING = 'std_msgs/msg/String'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
KEY_RATE = 'skate_ros.rate_hz'
KEY_EPOCH = 'skate_ros.start_epoch_ns'
# Estimated rates are rounded to this many decimals (ns stamps give ~1e-7 relative error).
RATE_DECIMALS = 3


def labels_json(labels: Sequence[str], force_label: str, world_frame: str) -> str:
    """The ``/mocap/marker_labels`` JSON (docs/TOPICS.md)."""
    return json.dumps({'labels': list(labels), 'force_label': force_label,
                       'world_frame': world_frame})


def write_session_bag(session: Session, path: str | Path, topics: TopicsParams | None = None,
                      params: SessionParams | None = None) -> None:
    """Write ``session`` as a bag directory or, for a ``.mcap`` path, a single MCAP file.

    Raises:
        FormatError: the destination exists (directory not empty) or cannot be written.
    """
    topics = topics or topics_params()
    params = params or session_params()
    start_ns = int(session.meta.get('start_epoch_ns', params.start_epoch_ns))
    stamps = start_ns + np.round(session.t * 1e9).astype(np.int64)
    custom = {KEY_RATE: repr(float(session.rate_hz)), KEY_EPOCH: str(start_ns)}
    t_markers = topics.topics['markers']
    t_labels = topics.topics['marker_labels']
    t_force = topics.topics['force']
    with BagWriter(path, custom_data=custom) as bag:
        bag.add_topic(t_labels, STRING, qos_profile_yaml(durability='transient_local', depth=1))
        bag.add_topic(t_markers, POINT_CLOUD2)
        bag.add_topic(t_force, WRENCH_STAMPED)
        first = int(stamps[0]) if len(session) else start_ns
        text = labels_json(session.labels, session.force_label, topics.world_frame)
        bag.write(t_labels, cdr.serialize(STRING, cdr.string_msg(text)), first, first)
        for i in range(len(session)):
            stamp = int(stamps[i])
            data, width = marker_cloud.pack_markers(session.markers[i],
                                                    int(session.frame_numbers[i]))
            msg = cdr.point_cloud2(stamp, topics.world_frame, data, width, marker_cloud.FIELDS,
                                   marker_cloud.POINT_STEP)
            bag.write(t_markers, cdr.serialize(POINT_CLOUD2, msg), stamp, stamp)
            force = float(session.force_n[i])
            if np.isfinite(force):
                wrench = cdr.wrench_stamped(stamp, topics.board_frame, (0.0, force, 0.0))
                bag.write(t_force, cdr.serialize(WRENCH_STAMPED, wrench), stamp, stamp)


def _bag_labels(bag: BagReader, topic: str) -> dict[str, Any] | None:
    if topic not in bag.topics:
        return None
    for msg in bag.messages([topic]):
        text = cdr.deserialize(msg.msg_type, msg.data).data
        try:
            doc = json.loads(text)
            labels = doc['labels']
            if isinstance(labels, list) and all(isinstance(x, str) for x in labels):
                return doc
        except (ValueError, KeyError, TypeError):
            pass
        raise FormatError(f'{bag.path}: {topic} holds {text[:80]!r}, not the labels JSON')
    return None


def _estimate_rate(stamps: np.ndarray, frames: np.ndarray) -> float:
    """Median of frame-number steps over stamp steps, for consecutive frames that carry both."""
    ok = frames >= 0
    s, f = stamps[ok], frames[ok]
    if s.size < 2:
        raise FormatError('cannot tell the capture rate: fewer than two numbered marker frames '
                          f'and no {KEY_RATE} in the bag')
    dt = np.diff(s) * 1e-9
    df = np.diff(f).astype(float)
    good = (dt > 0) & (df > 0)
    if not good.any():
        raise FormatError('cannot tell the capture rate: stamps or frame numbers never increase')
    return round(float(np.median(df[good] / dt[good])), RATE_DECIMALS)


def read_session_bag(path: str | Path, labels: Sequence[str] | None = None,
                     force_label: str | None = None,
                     topics: TopicsParams | None = None,
                     params: SessionParams | None = None) -> Session:
    """Read a session from a bag directory or MCAP file.

    Args:
        labels: markers to return, in this order (default: all in the bag's label list, or the
            config labels if the bag has no marker_labels topic).
        force_label: name of the force channel (default: the bag's, else the config's).

    Raises:
        FormatError: no markers topic, a requested label absent, a malformed message.
    """
    topics = topics or topics_params()
    params = params or session_params()
    bag = BagReader(path)
    t_markers = topics.topics['markers']
    if t_markers not in bag.topics:
        raise FormatError(f'{bag.path}: no {t_markers} topic (has {sorted(bag.topics)})')
    if bag.topics[t_markers].msg_type != POINT_CLOUD2:
        raise FormatError(f'{bag.path}: {t_markers} is {bag.topics[t_markers].msg_type}, '
                          f'not {POINT_CLOUD2}')
    doc = _bag_labels(bag, topics.topics['marker_labels'])
    bag_labels = tuple(doc['labels']) if doc else tuple(labels or topics.marker_labels)
    force_label = force_label or (doc or {}).get('force_label') or topics.force_label
    want = tuple(labels) if labels is not None else bag_labels
    missing = [x for x in want if x not in bag_labels]
    if missing:
        raise FormatError(f'{bag.path}: label(s) {missing} not in the bag labels '
                          f'{list(bag_labels)}')
    cols = [bag_labels.index(x) for x in want]

    stamps, frames, rows = [], [], []
    for k, msg in enumerate(bag.messages([t_markers])):
        cloud = cdr.deserialize(msg.msg_type, msg.data)
        try:
            pos, fn, _ = marker_cloud.unpack_markers(
                cloud.data, cloud.width, cloud.point_step, cloud.fields, len(bag_labels),
                cloud.is_bigendian, cloud.height)
        except FormatError as exc:
            raise FormatError(f'{bag.path}: {t_markers} message {k} '
                              f'(log time {msg.log_time_ns} ns): {exc}') from None
        stamps.append(cdr.stamp_ns(cloud.header.stamp))
        frames.append(-1 if fn is None else fn)  # -1: empty cloud, number filled in below
        rows.append(pos[cols])
    stamp_arr = np.asarray(stamps, dtype=np.int64)
    order = np.argsort(stamp_arr, kind='stable')
    stamp_arr = stamp_arr[order]
    frame_arr = np.asarray(frames, dtype=np.int64)[order]
    markers = np.asarray(rows, dtype=float).reshape(len(rows), len(want), 3)[order]

    rate = _custom_number(bag, KEY_RATE, float) if KEY_RATE in bag.custom_data else \
        _estimate_rate(stamp_arr, frame_arr)
    if not np.isfinite(rate) or rate <= 0:
        raise FormatError(f'{bag.path}: capture rate {rate} is not positive')
    frame_arr = _fill_frame_numbers(stamp_arr, frame_arr, rate)
    if KEY_EPOCH in bag.custom_data:
        start_ns = _custom_number(bag, KEY_EPOCH, int)
    else:
        start_ns = int(stamp_arr[0]) if stamp_arr.size else 0
    t = (stamp_arr - start_ns) * 1e-9
    force = _match_force(bag, topics.topics['force'], stamp_arr,
                         params.force_match_periods / rate)
    meta = {'source': str(path), 'format': 'rosbag2-mcap', 'start_epoch_ns': start_ns,
            'damage': bag.damage}
    return Session(rate, want, t, frame_arr, markers, force, force_label, meta)


def _custom_number(bag: BagReader, key: str, kind: type) -> Any:
    text = bag.custom_data[key]
    try:
        return kind(text)
    except (TypeError, ValueError):
        raise FormatError(f'{bag.path}: custom_data {key} = {text!r:.40} is not a number') \
            from None


def _fill_frame_numbers(stamps: np.ndarray, frames: np.ndarray, rate: float) -> np.ndarray:
    """Empty clouds carry no frame number: take it from the nearest numbered frame's stamp."""
    known = np.flatnonzero(frames >= 0)
    if known.size == len(frames):
        return frames
    out = frames.copy()
    if known.size == 0:
        return np.round((stamps - stamps[0]) * 1e-9 * rate).astype(np.int64) if stamps.size \
            else out
    for i in np.flatnonzero(frames < 0):
        j = known[np.argmin(np.abs(stamps[known] - stamps[i]))]
        out[i] = frames[j] + int(round((stamps[i] - stamps[j]) * 1e-9 * rate))
    return out


def _match_force(bag: BagReader, topic: str, stamps: np.ndarray, tol_s: float) -> np.ndarray:
    """F_N per marker frame: the force message whose stamp is nearest, within ``tol_s``."""
    force = np.full(stamps.shape, np.nan)
    if topic not in bag.topics or stamps.size == 0:
        return force
    f_stamps, f_vals = [], []
    for msg in bag.messages([topic]):
        if msg.msg_type != WRENCH_STAMPED:
            raise FormatError(f'{bag.path}: {topic} is {msg.msg_type}, not {WRENCH_STAMPED}')
        w = cdr.deserialize(msg.msg_type, msg.data)
        f_stamps.append(cdr.stamp_ns(w.header.stamp))
        f_vals.append(float(w.wrench.force.y))
    if not f_stamps:
        return force
    fs = np.asarray(f_stamps, dtype=np.int64)
    order = np.argsort(fs, kind='stable')
    fs, fv = fs[order], np.asarray(f_vals)[order]
    idx = np.clip(np.searchsorted(fs, stamps), 1, max(fs.size - 1, 1))
    lo = np.clip(idx - 1, 0, fs.size - 1)
    hi = np.clip(idx, 0, fs.size - 1)
    pick = np.where(np.abs(fs[hi] - stamps) < np.abs(fs[lo] - stamps), hi, lo)
    ok = np.abs(fs[pick] - stamps) * 1e-9 <= tol_s
    force[ok] = fv[pick[ok]]
    return force
