"""Shared MuJoCo runs (each a few seconds of wall time, so simulated once per test session)."""
from __future__ import annotations

import pytest

from skate_ros.core.board.caster import BoardParams, SineInputs
from skate_ros.mujoco_board.model import MujocoBoardParams
from skate_ros.mujoco_board.run import simulate

pytest.importorskip('mujoco')


@pytest.fixture(scope='session')
def board() -> BoardParams:
    return BoardParams.from_config()


@pytest.fixture(scope='session')
def params() -> MujocoBoardParams:
    return MujocoBoardParams.from_config()


@pytest.fixture(scope='session')
def trial5(board, params):
    """(inputs, run) of Table 1 trial 5 over the configured duration."""
    inputs = SineInputs.from_trial(5)
    return inputs, simulate(board, params, inputs)
