"""An independent MuJoCo simulation of Ito's caster board (docs/MUJOCO.md).

``mujoco`` is imported only inside the functions that need it, so this package imports without it.
"""
from __future__ import annotations

from .model import MujocoBoardParams, build_mjcf, build_model, mass_budget
from .record import contact_summary, make_session, truth_dict, write_outputs
from .run import ConstantInputs, MujocoRun, simulate

__all__ = ['MujocoBoardParams', 'build_mjcf', 'build_model', 'mass_budget', 'contact_summary',
           'make_session', 'truth_dict', 'write_outputs', 'ConstantInputs', 'MujocoRun',
           'simulate']
