"""A MuJoCo run seen by a motion-capture system: the session and its ground-truth JSON.

The session holds what a lab records: the three markers (board centre, toe markers above the
caster joints; Z-up world, m) at the mocap rate with white noise, and the F_N channel with white
noise. The JSON beside it holds what only the simulation knows: pose, velocities, steering
angles, wheel spin and slip, contact forces and the energy book.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from skate_ros.core.board.caster import BoardParams, SineInputs
from skate_ros.core.interfaces import Session
from .model import WHEELS, MujocoBoardParams, mass_budget
from .run import LABELS, MujocoRun

SIGNIFICANT_DIGITS = 7  # JSON numbers: well below the 0.5 mm / 1 N noise, keeps the file small
# A slip angle means something only while the wheel rolls: below this speed it is 0/0.
SLIP_ANGLE_MIN_SPEED_MPS = 0.2


def make_session(run: MujocoRun, params: MujocoBoardParams, trial: int | None = None) -> Session:
    """The mocap view of ``run``: noisy markers and force at the frame times."""
    rec = params.recording
    rng = np.random.default_rng(rec.seed)
    markers = run.markers + rng.normal(0.0, rec.marker_noise_m, run.markers.shape)
    force = run.force_n + rng.normal(0.0, rec.force_noise_n, run.force_n.shape)
    return Session(rate_hz=params.rate_hz, labels=LABELS, t=run.t,
                   frame_numbers=np.arange(len(run.t)), markers=markers, force_n=force,
                   force_label='FN',
                   meta={'source': 'skate_ros.mujoco_board (MuJoCo)', 'trial': trial,
                         'seed': rec.seed, 'marker_noise_m': rec.marker_noise_m,
                         'force_noise_n': rec.force_noise_n})


def _num(x) -> Any:
    """Round floats (and nested lists of them) to SIGNIFICANT_DIGITS for JSON."""
    if isinstance(x, dict):
        return {k: _num(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return _num(x.tolist())
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (list, tuple)):
        return [_num(v) for v in x]
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return float(f'{x:.{SIGNIFICANT_DIGITS}g}') if math.isfinite(x) else None
    return x


def contact_summary(run: MujocoRun) -> dict[str, Any]:
    """Per wheel: normal force range, peak friction use |F_t|/F_N, slip statistics."""
    out = {}
    rolling = np.abs(run.roll_speed) > SLIP_ANGLE_MIN_SPEED_MPS
    for i, name in enumerate(WHEELS):
        use = run.tangential_n[:, i] / np.maximum(run.normal_n[:, i], 1e-12)
        angle = np.abs(run.slip_angle[rolling[:, i], i])
        out[name] = {
            'normal_min_N': float(run.normal_n[:, i].min()),
            'normal_max_N': float(run.normal_n[:, i].max()),
            'friction_use_max': float(use.max()),
            'slip_lateral_rms_mps': float(np.sqrt(np.mean(run.slip_lat[:, i] ** 2))),
            'slip_lateral_max_mps': float(np.abs(run.slip_lat[:, i]).max()),
            'slip_longitudinal_max_mps': float(np.abs(run.slip_long[:, i]).max()),
            'slip_angle_max_rad': float(angle.max()) if angle.size else 0.0,
            'slip_angle_rms_rad': float(np.sqrt(np.mean(angle ** 2))) if angle.size else 0.0,
            'steering_error_max_rad': float(np.abs(run.alpha[:, i] - run.alpha_cmd[:, i]).max()),
        }
    return out


def truth_dict(run: MujocoRun, board: BoardParams, params: MujocoBoardParams,
               inputs: SineInputs | None = None) -> dict[str, Any]:
    """Ground truth for JSON: per-frame series, the contact summary and the energy book."""
    budget = mass_budget(board, params)
    series = {
        't_s': run.t, 'x_m': run.pose[:, 0], 'y_m': run.pose[:, 1], 'z_m': run.pose[:, 2],
        'theta_rad': run.pose[:, 3], 'vx_mps': run.vel_world[:, 0],
        'vy_mps': run.vel_world[:, 1], 'omega_radps': run.vel_world[:, 2],
        'u_mps': run.vel_body[:, 0], 'v_mps': run.vel_body[:, 1],
        'F_N': run.force_n, 'T_Nm': run.torque_nm,
    }
    for i, name in enumerate(WHEELS):
        series[f'alpha_cmd_{name}_rad'] = run.alpha_cmd[:, i]
        series[f'alpha_{name}_rad'] = run.alpha[:, i]
        series[f'spin_{name}_radps'] = run.spin[:, i]
        series[f'slip_long_{name}_mps'] = run.slip_long[:, i]
        series[f'slip_lat_{name}_mps'] = run.slip_lat[:, i]
        series[f'normal_{name}_N'] = run.normal_n[:, i]
        series[f'tangential_{name}_N'] = run.tangential_n[:, i]
    return _num({
        'source': 'skate_ros.mujoco_board (MuJoCo); markers = board, front, rear sites',
        'table1_row': inputs.table_row() if inputs is not None else None,
        # the coast-down (run.ReleasedInputs): inputs released at release_s, faded over ramp_s
        'release': ({'release_s': params.duration_s, 'ramp_s': params.release_ramp_s,
                     'coast_s': params.coast_s} if params.coast_s > 0 else None),
        'board': {'mass_kg': board.mass_kg, 'length_m': board.length_m,
                  'width_m': board.width_m, 'half_wheelbase_m': board.half_wheelbase_m,
                  'yaw_inertia_kgm2': board.inertia_kgm2,
                  'plate_mass_kg': budget.plate_mass_kg,
                  'wheel_spin_inertia_kgm2': budget.wheel_inertia_kgm2[1],
                  'static_wheel_load_N': budget.wheel_load_n},
        'mujoco': {'timestep_s': params.timestep_s, 'rate_hz': params.rate_hz,
                   'contact': vars(params.contact), 'geometry': vars(params.geometry),
                   'steering': vars(params.steering)},
        'contact_summary': contact_summary(run),
        'energy_J': run.ledger,
        'series': series,
    })


def write_outputs(run: MujocoRun, board: BoardParams, params: MujocoBoardParams,
                  session_path: str | Path, inputs: SineInputs | None = None,
                  trial: int | None = None) -> tuple[Path, Path]:
    """Write the session (format by extension, via skate_ros.formats) and ``<stem>.truth.json``
    beside it. Returns both paths."""
    from ..formats import write_session

    session_path = Path(session_path)
    session_path.parent.mkdir(parents=True, exist_ok=True)
    write_session(make_session(run, params, trial), session_path)
    truth_path = session_path.with_name(session_path.stem + '.truth.json')
    truth_path.write_text(json.dumps(truth_dict(run, board, params, inputs)))
    return session_path, truth_path
