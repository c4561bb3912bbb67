"""The board as drawn: deck outline, both casters at their wheel angles, the velocity.

One picture for every 3D panel (the estimator's visualization_msgs/MarkerArray for Foxglove and
RViz, and the Rerun viewer), from the estimated planar state in the world frame (REP-103:
x, y in metres, z up; yaw about z). The casters sit at board x = +d (front, alpha_1) and
x = -d (rear, alpha_2), each wheel drawn along its rolling direction yaw + alpha_i
(docs/MODEL.md section 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skate_ros.core.params import load_ros_parameters

# The warning levels (diagnostic_msgs/DiagnosticStatus, docs/WEARABLE.md) and the colour each
# is drawn in (RGB, 0-255): green, amber, red, grey.
LEVEL_NAMES = ('OK', 'WARN', 'ERROR', 'STALE')
LEVEL_COLOURS = ((46, 160, 67), (230, 160, 0), (210, 40, 40), (140, 140, 140))


def level_colour(level: int | None) -> tuple[int, int, int]:
    """The colour of a warning level; an unknown level (none heard yet) is STALE's grey."""
    if level is None or not 0 <= int(level) < len(LEVEL_COLOURS):
        return LEVEL_COLOURS[3]
    return LEVEL_COLOURS[int(level)]


@dataclass(frozen=True)
class BoardShape:
    """What the drawing needs of the board (metres): deck length and width (ito_board.yaml),
    the half wheelbase d, the length a wheel is drawn with, and the time the velocity arrow
    spans (its length is the distance covered in that time)."""

    length_m: float
    width_m: float
    half_wheelbase_m: float
    wheel_length_m: float
    velocity_arrow_s: float

    @classmethod
    def from_config(cls, wheel_length_m: float, velocity_arrow_s: float,
                    board_config: str = 'ito_board.yaml') -> BoardShape:
        board = load_ros_parameters(board_config)['board']
        return cls(float(board['length_m']), float(board['width_m']),
                   float(board['half_wheelbase_m']), float(wheel_length_m),
                   float(velocity_arrow_s))


@dataclass(frozen=True)
class BoardPicture:
    """World-frame geometry (metres): ``deck`` (5, 3), the closed outline; ``casters`` (2, 2, 3),
    each wheel's two end points (front, rear); ``caster_centres`` (2, 3); ``velocity_origin``
    and ``velocity`` (3,), the arrow's start and its vector."""

    deck: np.ndarray
    casters: np.ndarray
    caster_centres: np.ndarray
    velocity_origin: np.ndarray
    velocity: np.ndarray


def _rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def board_picture(shape: BoardShape, x: float, y: float, yaw: float, u: float, v: float,
                  alpha1: float, alpha2: float, z: float = 0.0) -> BoardPicture:
    """The picture of the board at pose (x, y, yaw) with body velocity (u, v) and wheel angles
    (alpha1, alpha2) relative to the board axis (rad), drawn in the plane at height ``z``."""
    rot = _rotation(yaw)
    centre = np.array([x, y])
    half_l, half_w = 0.5 * shape.length_m, 0.5 * shape.width_m
    corners = np.array([[half_l, half_w], [-half_l, half_w], [-half_l, -half_w],
                        [half_l, -half_w], [half_l, half_w]])
    deck = corners @ rot.T + centre
    d = shape.half_wheelbase_m
    centres = np.array([[d, 0.0], [-d, 0.0]]) @ rot.T + centre
    half = 0.5 * shape.wheel_length_m
    casters = np.empty((2, 2, 2))
    for i, alpha in enumerate((alpha1, alpha2)):
        heading = np.array([np.cos(yaw + alpha), np.sin(yaw + alpha)])
        casters[i] = (centres[i] - half * heading, centres[i] + half * heading)
    velocity = rot @ np.array([u, v]) * shape.velocity_arrow_s

    def lift(points: np.ndarray) -> np.ndarray:
        return np.concatenate([points, np.full(points.shape[:-1] + (1,), z)], axis=-1)

    return BoardPicture(lift(deck), lift(casters), lift(centres), lift(centre), lift(velocity))
