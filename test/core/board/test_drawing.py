"""The board as drawn (core/board/drawing.py): the deck, the casters at their wheel angles and
the velocity, in the world frame, checked against the geometry they come from."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.board.drawing import (LEVEL_COLOURS, BoardShape, board_picture,
                                          level_colour)

SHAPE = BoardShape.from_config(wheel_length_m=0.07, velocity_arrow_s=0.2)
# Every quantity below is a handful of rotations and sums of O(1) numbers: 1e-12 m is far
# above their rounding (~1e-16 relative) and far below anything drawn.
TOL = 1e-12


def test_the_shape_is_the_board_of_ito_board_yaml():
    assert (SHAPE.length_m, SHAPE.width_m, SHAPE.half_wheelbase_m) == (0.8, 0.2, 0.30)


@pytest.mark.parametrize('yaw', [0.0, 0.7, -2.5, math.pi])
def test_deck_casters_and_velocity_follow_the_pose(yaw):
    x, y, u, v, a1, a2 = 1.5, -0.4, 3.0, 0.2, 0.3, -0.25
    pic = board_picture(SHAPE, x, y, yaw, u, v, a1, a2, z=0.05)
    deck = pic.deck
    assert deck.shape == (5, 3)
    np.testing.assert_allclose(deck[0], deck[-1], atol=TOL)          # closed outline
    sides = np.linalg.norm(np.diff(deck[:, :2], axis=0), axis=1)
    np.testing.assert_allclose(sides, [SHAPE.length_m, SHAPE.width_m, SHAPE.length_m,
                                       SHAPE.width_m], atol=TOL)
    np.testing.assert_allclose(deck[:4, :2].mean(axis=0), [x, y], atol=TOL)
    np.testing.assert_allclose(deck[:, 2], 0.05, atol=TOL)
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    np.testing.assert_allclose(pic.caster_centres[0, :2], [x, y] + SHAPE.half_wheelbase_m
                               * heading, atol=TOL)                   # front at +d
    np.testing.assert_allclose(pic.caster_centres[1, :2], [x, y] - SHAPE.half_wheelbase_m
                               * heading, atol=TOL)                   # rear at -d
    for wheel, alpha in zip(pic.casters, (a1, a2)):
        along = wheel[1, :2] - wheel[0, :2]
        assert np.linalg.norm(along) == pytest.approx(SHAPE.wheel_length_m, abs=TOL)
        assert math.atan2(along[1], along[0]) == pytest.approx(
            math.atan2(math.sin(yaw + alpha), math.cos(yaw + alpha)), abs=1e-9)
    world_velocity = np.array([u * math.cos(yaw) - v * math.sin(yaw),
                               u * math.sin(yaw) + v * math.cos(yaw)])
    np.testing.assert_allclose(pic.velocity[:2], world_velocity * SHAPE.velocity_arrow_s,
                               atol=TOL)
    np.testing.assert_allclose(pic.velocity_origin[:2], [x, y], atol=TOL)


def test_each_level_has_its_colour_and_an_unknown_one_is_stale_grey():
    assert [level_colour(k) for k in range(4)] == list(LEVEL_COLOURS)
    assert len(set(LEVEL_COLOURS)) == 4
    assert level_colour(None) == level_colour(7) == LEVEL_COLOURS[3]
