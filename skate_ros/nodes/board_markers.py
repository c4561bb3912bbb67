"""The estimated board as a visualization_msgs/MarkerArray (Foxglove's and RViz's 3D panels).

Three markers in the world frame, namespace ``board``, coloured by the last rider warning level
(core/board/drawing.py): the deck outline (LINE_STRIP, id 0), both casters along their
rolling directions (LINE_LIST, id 1: front then rear) and the velocity (ARROW, id 2, from the
board centre, its length the distance covered in ``velocity_arrow_s``). Built once and
refilled, as the estimator's other messages.
"""
from __future__ import annotations

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from skate_ros.core.board.drawing import BoardPicture, level_colour
from .convert import to_time

NAMESPACE = 'board'
LINE_WIDTH_M = 0.01          # deck and wheels: thin lines, visible at a room's scale
ARROW_SCALE_M = (0.02, 0.04, 0.05)   # shaft diameter, head diameter, head length


def _points(rows) -> list[Point]:
    return [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in rows]


class BoardMarkers:
    def __init__(self, world_frame: str):
        self.msg = MarkerArray()
        kinds = ((0, Marker.LINE_STRIP), (1, Marker.LINE_LIST), (2, Marker.ARROW))
        for marker_id, kind in kinds:
            m = Marker(ns=NAMESPACE, id=marker_id, type=kind, action=Marker.ADD)
            m.header.frame_id = world_frame
            m.pose.orientation.w = 1.0     # identity: the points are in the world frame
            if kind == Marker.ARROW:
                m.scale.x, m.scale.y, m.scale.z = ARROW_SCALE_M
            else:
                m.scale.x = LINE_WIDTH_M
            self.msg.markers.append(m)

    def fill(self, stamp_s: float, picture: BoardPicture, level: int | None) -> MarkerArray:
        r, g, b = (c / 255.0 for c in level_colour(level))
        stamp = to_time(stamp_s)
        deck, casters, arrow = self.msg.markers
        deck.points = _points(picture.deck)
        casters.points = _points(picture.casters.reshape(-1, 3))
        arrow.points = _points([picture.velocity_origin,
                                picture.velocity_origin + picture.velocity])
        for m in self.msg.markers:
            m.header.stamp = stamp
            m.color = ColorRGBA(r=r, g=g, b=b, a=1.0)
        return self.msg
