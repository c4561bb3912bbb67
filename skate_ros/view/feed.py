"""The graph's messages as Rerun entities: plain functions from a message to archetypes, and the
:class:`Feed` that keeps what they need between messages (labels, the last odometry, level
changes) and logs them on the message's own stamp.

No rclpy here: a message is read by its fields, so the rclpy messages of the live node and the
rosbags messages of a bag go through the same code (a DiagnosticStatus level is ``bytes`` in
rclpy and an int in rosbags; both are read). Paths are in layout.py.
"""
from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from skate_ros.core.board.drawing import LEVEL_NAMES, BoardShape, board_picture, level_colour
from skate_ros.core.interfaces import SINE_FIT_KEYS
from skate_ros.core.wobble.wobble import RosatelloParams, model2_poles, model2_wobble_pole
from skate_ros.formats import marker_cloud
from . import layout

TIMELINE = 'stamp'      # the messages' own stamps (header, or the frame's odometry stamp)
_DEG = ('phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg')
_TEXT_LEVELS = ('INFO', 'WARN', 'ERROR', 'DEBUG')   # OK, WARN, ERROR, STALE
NO_SPEED = -1.0         # /wobble/margins: "no such speed" (docs/TOPICS.md)
SPEED_PAIRS = 256       # recent odometry (speed -> stamp) kept to stamp /wobble/margins by


def stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def status_level(status: Any) -> int:
    level = status.level
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def status_values(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _number(text: str | None) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def table1_rows(data) -> dict[str, tuple[float, float]]:
    """/board/sine_fit (8 x [value, sigma], SI) -> Table 1 key -> (value, sigma) as a person
    reads them: phases wrapped to (-180, 180] degrees, amplitudes in degrees."""
    values = np.asarray(data, dtype=float).reshape(len(SINE_FIT_KEYS), 2)
    out = {}
    for key, (value, sigma) in zip(layout.TABLE1_KEYS, values):
        if key in _DEG:
            value, sigma = math.degrees(value), math.degrees(sigma)
            if key.startswith('phi'):
                value = -((-value + 180.0) % 360.0 - 180.0)
        out[key] = (value, sigma)
    return out


def pole_points(poles: np.ndarray) -> np.ndarray:
    """Poles (complex, 1/s) as 2D view points: x = Re, y = -Im (the 2D view's y axis points
    down, so the imaginary axis is drawn upwards)."""
    return np.column_stack([poles.real, -poles.imag])


@dataclass
class _Node:
    level: int
    message: str


class Feed:
    """Logs the graph's messages into ``rec``. ``topics``: config/topics.yaml's names by key;
    ``truth``: the truth JSON's Table 1 row, if any; ``rosatello``: Model 2's parameters for the
    pole map, or None until the monitor's /diagnostics says its W_s (``somatosensory_weight``)."""

    def __init__(self, rec: rr.RecordingStream, topics: dict[str, str], shape: BoardShape,
                 settings: dict, truth: dict[str, float] | None = None,
                 rosatello: RosatelloParams | None = None, somatosensory_weight: float | None
                 = None, labels: tuple[str, ...] = ('board', 'front', 'rear')):
        self.rec, self.shape, self.settings = rec, shape, settings
        self.truth = truth
        self.base_params = rosatello
        self.rosatello = (rosatello.with_overrides(W_s=float(somatosensory_weight))
                          if rosatello is not None and somatosensory_weight is not None else None)
        self.fixed_weight = somatosensory_weight is not None
        self.labels = labels
        self.handlers = {topics[k]: getattr(self, f'_on_{k}') for k in (
            'markers', 'marker_labels', 'odometry', 'wheel_angles', 'sine_fit',
            'wobble_margins', 'rider_warning', 'diagnostics') if k in topics}
        self.odom: tuple[int, Any] | None = None      # (stamp ns, message)
        self.wheels: tuple[float, float] = (0.0, 0.0)
        self.speed_stamps: deque[tuple[float, int]] = deque(maxlen=SPEED_PAIRS)
        self.last = {'board': None, 'trace': None, 'fit': None, 'poles': None}
        self.trace: list[list[float]] = []
        self.warning_level: int | None = None
        self.nodes: dict[str, _Node] = {}
        self.counts: dict[str, int] = {}
        self._static()

    # --- plumbing ------------------------------------------------------------------------
    def _static(self) -> None:
        rr.log('world', rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, recording=self.rec)
        rr.log(layout.POLE_AXES, rr.LineStrips2D([[[-60.0, 0.0], [10.0, 0.0]],
                                                  [[0.0, -80.0], [0.0, 80.0]]],
                                                 colors=[(120, 120, 120)], radii=0.15),
               static=True, recording=self.rec)
        for path, name, colour in ((layout.SPEED, 'speed', (40, 110, 220)),
                                   (layout.WOBBLE_SPEED, 'Model 2 wobble speed', (210, 40, 40)),
                                   (layout.CRITICAL_SPEED, 'Model 1 critical speed',
                                    (150, 80, 200)),
                                   (layout.MODEL1_MARGIN, 'Model 1', (150, 80, 200)),
                                   (layout.MODEL2_MARGIN, 'Model 2 wobble mode', (210, 40, 40)),
                                   (layout.TIME_TO_WOBBLE, 'time to wobble speed',
                                    (230, 160, 0))):
            rr.log(path, rr.SeriesLines(names=name, colors=[colour]), static=True,
                   recording=self.rec)
        rr.log(layout.WARNING_LEVEL, rr.SeriesPoints(names='level', marker_sizes=4.0),
               static=True, recording=self.rec)
        for key in layout.TABLE1_KEYS:
            for part, colour, width in (('estimate', (40, 110, 220), 2.0),
                                        ('minus_sigma', (150, 180, 235), 1.0),
                                        ('plus_sigma', (150, 180, 235), 1.0),
                                        ('truth', (46, 160, 67), 1.5)):
                rr.log(layout.table1_path(key, part),
                       rr.SeriesLines(names=f'{key} {part.replace("_", " ")}', colors=[colour],
                                      widths=width), static=True, recording=self.rec)

    def note_missing(self, missing: dict[str, list[str]]) -> None:
        for pane, names in missing.items():
            rr.log(f'{layout.NOTES}/{pane}', rr.TextDocument(layout.missing_note(pane, names)),
                   static=True, recording=self.rec)

    def _at(self, ns: int) -> None:
        self.rec.set_time(TIMELINE, timestamp=np.datetime64(int(ns), 'ns'))

    def _due(self, what: str, ns: int, period_s: float) -> bool:
        last = self.last[what]
        if last is not None and 0 <= ns - last < period_s * 1e9:
            return False
        self.last[what] = ns
        return True

    def _log(self, path: str, *archetypes) -> None:
        rr.log(path, *archetypes, recording=self.rec)

    def message(self, topic: str, msg: Any, log_time_ns: int) -> None:
        """One message of ``topic`` (received or recorded at ``log_time_ns``)."""
        handler = self.handlers.get(topic)
        if handler is not None:
            self.counts[topic] = self.counts.get(topic, 0) + 1
            handler(msg, log_time_ns)

    # --- one handler per topic -----------------------------------------------------------
    def _on_marker_labels(self, msg: Any, _log_ns: int) -> None:
        try:
            self.labels = tuple(json.loads(msg.data)['labels'])
        except (ValueError, KeyError, TypeError):
            pass   # not the bridge's labels: the markers keep the ones they had

    def _on_markers(self, msg: Any, _log_ns: int) -> None:
        try:
            positions, _, _ = marker_cloud.unpack_markers(
                bytes(msg.data), msg.width, msg.point_step, msg.fields, len(self.labels),
                msg.is_bigendian, msg.height)
        except Exception:   # a cloud not in the bridge's layout: not drawn
            return
        seen = np.isfinite(positions).all(axis=1)
        self._at(stamp_ns(msg.header))
        self._log(layout.MARKERS, rr.Points3D(
            positions[seen], radii=float(self.settings['marker_radius_m']),
            labels=[n for n, s in zip(self.labels, seen) if s], colors=[(240, 240, 240)]))

    def _on_wheel_angles(self, msg: Any, _log_ns: int) -> None:
        if len(msg.position) >= 2:
            self.wheels = (float(msg.position[0]), float(msg.position[1]))

    def _on_odometry(self, msg: Any, _log_ns: int) -> None:
        ns = stamp_ns(msg.header)
        self.odom = (ns, msg)
        speed = float(msg.twist.twist.linear.x)
        self.speed_stamps.append((speed, ns))
        self._at(ns)
        self._log(layout.SPEED, rr.Scalars(speed))
        if self._due('board', ns, float(self.settings['board_period_s'])):
            self._board(msg)
        if self._due('trace', ns, float(self.settings['trace_period_s'])):
            p = msg.pose.pose.position
            self.trace.append([float(p.x), float(p.y), 0.0])
            self._log(layout.TRACE, rr.LineStrips3D([self.trace], colors=[(40, 110, 220)],
                                                    radii=0.004))
        if self.rosatello is not None and \
                self._due('poles', ns, float(self.settings['poles_period_s'])):
            self._poles(speed)

    def _board(self, odom: Any) -> None:
        q = odom.pose.pose.orientation
        yaw = 2.0 * math.atan2(float(q.z), float(q.w))
        p, t = odom.pose.pose.position, odom.twist.twist.linear
        pic = board_picture(self.shape, float(p.x), float(p.y), yaw, float(t.x), float(t.y),
                            *self.wheels)
        colour = level_colour(self.warning_level)
        self._log(layout.DECK, rr.LineStrips3D([pic.deck], colors=[colour], radii=0.006))
        self._log(layout.CASTERS, rr.LineStrips3D(list(pic.casters), colors=[(30, 30, 30)],
                                                  radii=0.012, labels=['front', 'rear']))
        self._log(layout.VELOCITY, rr.Arrows3D(origins=[pic.velocity_origin],
                                               vectors=[pic.velocity], colors=[colour]))

    def _poles(self, speed: float) -> None:
        speed = max(speed, 0.0)   # the estimate dithers about 0 at rest; the models need u >= 0
        poles = model2_poles(self.rosatello, speed).poles
        self._log(layout.POLES, rr.Points2D(pole_points(poles), radii=0.8,
                                            colors=[(40, 110, 220)]))
        wobble = model2_wobble_pole(self.rosatello, speed, poles)
        if wobble is None:
            self._log(layout.WOBBLE_POLE, rr.Clear(recursive=False))
        else:
            self._log(layout.WOBBLE_POLE, rr.Points2D(
                pole_points(np.array([wobble])), radii=1.6, colors=[(210, 40, 40)],
                labels=[f'wobble mode {wobble.imag / (2 * math.pi):.1f} Hz']))

    def _frame_stamp(self, log_ns: int) -> int:
        return self.odom[0] if self.odom is not None else log_ns

    def _on_wobble_margins(self, msg: Any, log_ns: int) -> None:
        data = [float(x) for x in msg.data]
        if len(data) < 5:
            return
        speed, m1, m2, crit1, crit2 = data[:5]
        # the monitor's margins of a frame carry that frame's speed: its odometry's stamp
        ns = next((n for s, n in reversed(self.speed_stamps) if s == speed),
                  self._frame_stamp(log_ns))
        self._at(ns)
        self._log(layout.MODEL1_MARGIN, rr.Scalars(m1))
        if math.isfinite(m2) and m2 > -1e6:   # -inf ("no wobble mode") is not drawn
            self._log(layout.MODEL2_MARGIN, rr.Scalars(m2))
        for path, value in ((layout.CRITICAL_SPEED, crit1), (layout.WOBBLE_SPEED, crit2)):
            if value != NO_SPEED:
                self._log(path, rr.Scalars(value))

    def _on_sine_fit(self, msg: Any, log_ns: int) -> None:
        if len(msg.data) != 2 * len(SINE_FIT_KEYS):
            return
        ns = self._frame_stamp(log_ns)
        if not self._due('fit', ns, float(self.settings['fit_period_s'])):
            return
        self._at(ns)
        for key, (value, sigma) in table1_rows(msg.data).items():
            self._log(layout.table1_path(key, 'estimate'), rr.Scalars(value))
            self._log(layout.table1_path(key, 'minus_sigma'), rr.Scalars(value - sigma))
            self._log(layout.table1_path(key, 'plus_sigma'), rr.Scalars(value + sigma))
            if self.truth is not None and key in self.truth:
                self._log(layout.table1_path(key, 'truth'), rr.Scalars(float(self.truth[key])))

    def _on_rider_warning(self, msg: Any, _log_ns: int) -> None:
        if not msg.status:
            return
        status = msg.status[0]
        level = status_level(status)
        values = status_values(status)
        ns = stamp_ns(msg.header)
        self._at(ns)
        name = LEVEL_NAMES[level] if 0 <= level < len(LEVEL_NAMES) else str(level)
        self._log(layout.WARNING_LEVEL, rr.Scalars(float(level)),
                  rr.SeriesPoints(colors=[level_colour(level)]))
        ttw = _number(values.get('time_to_wobble_s'))
        if ttw is not None:
            self._log(layout.TIME_TO_WOBBLE, rr.Scalars(ttw))
        if level != self.warning_level:
            speed = _number(values.get('speed_mps'))
            at = f' at {speed:.2f} m/s' if speed is not None else ''
            self._log(layout.WARNING_EVENTS, rr.TextLog(
                f'rider warning {name}{at}: {status.message}',
                level=_TEXT_LEVELS[level] if 0 <= level < 4 else 'INFO'))
        self.warning_level = level

    def _on_diagnostics(self, msg: Any, _log_ns: int) -> None:
        ns = stamp_ns(msg.header)
        for status in msg.status:
            level = status_level(status)
            if status.name.endswith('wobble_monitor') and not self.fixed_weight:
                self._weight_from(status_values(status))
            old = self.nodes.get(status.name)
            if old is not None and old.level == level:
                continue
            self.nodes[status.name] = _Node(level, status.message)
            name = LEVEL_NAMES[level] if 0 <= level < len(LEVEL_NAMES) else str(level)
            was = f'{LEVEL_NAMES[old.level]} -> ' if old is not None and \
                0 <= old.level < len(LEVEL_NAMES) else ''
            self._at(ns)
            self._log(layout.DIAGNOSTIC_EVENTS, rr.TextLog(
                f'{status.name}: {was}{name}: {status.message}',
                level=_TEXT_LEVELS[level] if 0 <= level < 4 else 'INFO'))

    def _weight_from(self, values: dict[str, str]) -> None:
        w_s = _number(values.get('somatosensory_weight'))
        if w_s is not None and self.base_params is not None and \
                (self.rosatello is None or self.rosatello.W_s != w_s):
            self.rosatello = self.base_params.with_overrides(W_s=w_s)
