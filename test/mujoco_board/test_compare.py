"""MuJoCo against the reduced model: what differs, and that the difference is the extra effects."""
from __future__ import annotations

import numpy as np

from skate_ros.mujoco_board.compare import ablation_overrides, compare
from skate_ros.mujoco_board.run import simulate


def test_mujoco_board_travels_less_but_keeps_its_course(trial5, board, params):
    inputs, run = trial5
    cmp = compare(run, board, params, inputs)
    end = cmp.at(cmp.t[-1])
    # Rolling resistance, wheel spin inertia and contact slip all take energy: measured 4.04 m
    # against 4.91 m after 4 s (-18 %). Band: the board must travel forward, and less.
    assert 0.70 * end['x_reduced_m'] < end['x_mujoco_m'] < 0.95 * end['x_reduced_m']
    # Course: lateral deviation differs by mm (measured 6 mm), heading by ~2 deg.
    assert np.abs(cmp.dy).max() < 0.05
    assert np.degrees(np.abs(cmp.dtheta)).max() < 5.0


def test_without_the_extra_effects_mujoco_approaches_the_reduced_model(trial5, board, params):
    inputs, _ = trial5
    ideal = params.replace(**ablation_overrides(params)['all_three_off'])
    run = simulate(board, ideal, inputs)
    end = compare(run, board, ideal, inputs).at(run.t[-1])
    # Measured: -0.37 % (18 mm of 4.91 m) once rolling resistance and the parts' inertia are
    # off and the contact is as stiff as the step allows (solref 2 steps = 0.42 ms, about a
    # tenth of the configured contact lag); 2.0 mm/s rms slip remains. 1 %.
    assert abs(end['dx_m']) < 0.01 * end['x_reduced_m']
