"""The MJCF: parameters by name, Ito's total mass and yaw inertia, planar degrees of freedom."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from skate_ros.core.errors import ParameterError
from skate_ros.mujoco_board.model import build_model, mass_budget


def test_bad_parameters_name_their_key(params):
    with pytest.raises(ParameterError, match='sliding_friction'):
        params.replace(contact={'sliding_friction': -1.0})
    with pytest.raises(ParameterError, match='substeps_per_frame'):
        params.replace(substeps_per_frame=0)
    with pytest.raises(ParameterError, match="unknown parameter.*'wheel_colour'"):
        params.replace(geometry={'wheel_colour': 1.0})


def test_parts_heavier_than_the_board_are_refused(board, params):
    with pytest.raises(ParameterError, match='no mass for the plate'):
        mass_budget(board, params.replace(inertia={'wheel_mass_kg': 3.0}))


def test_total_mass_and_yaw_inertia_are_itos(board, params):
    model = build_model(board, params)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    board_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, 'board')
    # Both are sums of exact numbers: only float rounding separates them from Ito's M and I.
    assert model.body_subtreemass[board_id] == pytest.approx(board.mass_kg, rel=1e-12)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    yaw = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, 'yaw')]
    # The yaw entry of the joint-space mass matrix is the whole assembly's inertia about the
    # board centre's vertical (casters straight at qpos 0).
    assert full[yaw, yaw] == pytest.approx(board.inertia_kgm2, rel=1e-9)


def test_board_has_no_roll_or_pitch_freedom(board, params):
    model = build_model(board, params)
    names = [model.joint(i).name for i in range(model.njnt)]
    assert names == ['x', 'y', 'z', 'yaw', 'steer_front', 'spin_front', 'steer_rear',
                     'spin_rear']
    assert model.nv == 8  # 4 board + 2 x (steer, spin): no ball or free joint anywhere
    assert model.neq == 0  # no equality (no-slip) constraint: the wheels grip by friction only
