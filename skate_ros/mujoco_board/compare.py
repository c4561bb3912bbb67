"""The MuJoCo board against Ito's reduced model: same inputs, differences over time, and
ablations that switch the MuJoCo world's extra effects off one at a time to find which one
dominates the difference.

This is the only module of the package that imports the reduced model's dynamics
(:class:`~skate_ros.core.board.caster.CasterBoard`); the simulation in :mod:`.run` does not.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from skate_ros.core.board.caster import BoardParams, CasterBoard, InputSample
from .model import MujocoBoardParams
from .run import MujocoRun, simulate

REPORT_TIMES_S = (1.0, 2.0, 3.0, 4.0)
# Near-massless parts for the inertia ablation: small, but well above MuJoCo's mjMINVAL.
ABLATION_PART_MASS_KG = 1e-3
# Stiffest contact MuJoCo integrates stably: solref time constant = 2 steps (MuJoCo's guidance).
STIFF_CONTACT_STEPS = 2


def ablation_overrides(params: MujocoBoardParams) -> dict[str, dict[str, Any]]:
    """Ablation name -> parameter overrides: each switches one extra effect off."""
    no_rolling = {'rolling_resistance': 0.0, 'steering_friction_nm': 0.0}
    massless = {'wheel_mass_kg': ABLATION_PART_MASS_KG, 'caster_mass_kg': ABLATION_PART_MASS_KG}
    stiff = {'solref_timeconst_s': STIFF_CONTACT_STEPS * params.timestep_s}
    return {
        'mujoco': {},
        'no_rolling_resistance': {'contact': no_rolling},
        'massless_wheels_casters': {'inertia': massless},
        'stiff_contact': {'contact': stiff},
        'all_three_off': {'contact': {**no_rolling, **stiff}, 'inertia': massless},
    }


ABLATIONS = ('mujoco', 'no_rolling_resistance', 'massless_wheels_casters', 'stiff_contact',
             'all_three_off')


@dataclass
class Comparison:
    """MuJoCo minus reduced model at the mocap frame times.

    Attributes:
        t: (N,) s. dx, dy: (N,) centre position differences (world), m. dtheta: (N,) heading
            difference, rad. x_mujoco, x_reduced: (N,) travelled distance along the goal x.
    """

    t: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    dtheta: np.ndarray
    x_mujoco: np.ndarray
    x_reduced: np.ndarray
    y_mujoco: np.ndarray
    y_reduced: np.ndarray
    theta_mujoco: np.ndarray
    theta_reduced: np.ndarray

    def at(self, t_s: float) -> dict[str, float]:
        """The figures at the frame nearest ``t_s``."""
        i = int(np.argmin(np.abs(self.t - t_s)))
        return {'t_s': float(self.t[i]), 'x_mujoco_m': float(self.x_mujoco[i]),
                'x_reduced_m': float(self.x_reduced[i]), 'dx_m': float(self.dx[i]),
                'y_mujoco_m': float(self.y_mujoco[i]), 'y_reduced_m': float(self.y_reduced[i]),
                'dy_m': float(self.dy[i]),
                'theta_mujoco_deg': math.degrees(self.theta_mujoco[i]),
                'theta_reduced_deg': math.degrees(self.theta_reduced[i]),
                'dtheta_deg': math.degrees(self.dtheta[i])}

    def table(self, times=REPORT_TIMES_S) -> list[dict[str, float]]:
        return [self.at(t) for t in times if t <= self.t[-1] + 1e-9]


def reduced_run(board: BoardParams, params: MujocoBoardParams,
                inputs: Callable[[Any], InputSample], duration_s: float):
    """Ito's model under the same inputs, RK4 at the MuJoCo step, sampled at the frame times."""
    traj = CasterBoard(board).simulate(inputs, duration_s, params.timestep_s)
    return traj, slice(None, None, params.substeps_per_frame)


def compare(run: MujocoRun, board: BoardParams, params: MujocoBoardParams,
            inputs: Callable[[Any], InputSample]) -> Comparison:
    """Differences between ``run`` and the reduced model under the same inputs."""
    traj, every = reduced_run(board, params, inputs, float(run.t[-1]))
    xr, yr, thr = traj.x[every], traj.y[every], traj.theta[every]
    n = min(len(xr), len(run.t))
    xm, ym, thm = run.pose[:n, 0], run.pose[:n, 1], run.pose[:n, 3]
    return Comparison(t=run.t[:n], dx=xm - xr[:n], dy=ym - yr[:n],
                      dtheta=np.angle(np.exp(1j * (thm - thr[:n]))),
                      x_mujoco=xm, x_reduced=xr[:n], y_mujoco=ym, y_reduced=yr[:n],
                      theta_mujoco=thm, theta_reduced=thr[:n])


def ablations(board: BoardParams, params: MujocoBoardParams,
              inputs: Callable[[Any], InputSample], duration_s: float | None = None,
              names=ABLATIONS) -> dict[str, dict[str, Any]]:
    """Run each ablation and report its end-of-run differences and energy book.

    Returns:
        name -> {'end': Comparison.at(end), 'energy_J': ledger, 'slip_lat_rms_mps': ...}.
    """
    duration = params.duration_s if duration_s is None else duration_s
    out = {}
    table = ablation_overrides(params)
    for name in names:
        variant = params.replace(**table[name])
        run = simulate(board, variant, inputs, duration)
        cmp = compare(run, board, variant, inputs)
        out[name] = {'end': cmp.at(float(run.t[-1])), 'energy_J': dict(run.ledger),
                     'slip_lat_rms_mps': float(np.sqrt(np.mean(run.slip_lat ** 2))),
                     'rms_dx_m': float(np.sqrt(np.mean(cmp.dx ** 2))),
                     'rms_dy_m': float(np.sqrt(np.mean(cmp.dy ** 2))),
                     'rms_dtheta_deg': math.degrees(float(np.sqrt(np.mean(cmp.dtheta ** 2))))}
    return out
