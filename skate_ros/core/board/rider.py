"""The simulated rider: Ito's caster-board model seen by a motion-capture system.

It integrates :class:`~skate_ros.core.board.caster.CasterBoard` under a Table 1 trial and produces what
a lab records: three markers (board centre, toe markers above the front and rear caster joints)
in the world frame at the capture rate, the lateral force channel, with marker noise, toe-marker
offset, occlusion gaps, dropped frames and any effects; plus the ground truth of every state and
input.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skate_ros.core.board.caster import BoardParams, CasterBoard, IntegrationParams, SineInputs, Trajectory
from skate_ros.core.board.effects import Effect, effect_from_dict, find_effect
from skate_ros.core.board.realism import RealismParams, RealisticInputs, dropout_mask
from skate_ros.core.errors import ParameterError
from skate_ros.core.interfaces import Session
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

RIDER_CONFIG = 'rider.yaml'
LABELS = ('board', 'front', 'rear')  # marker roles; display names come from config/topics.yaml


@dataclass(frozen=True)
class Occlusion:
    label: str
    start_s: float
    duration_s: float

    @classmethod
    def parse(cls, text: str, labels, where: str) -> 'Occlusion':
        parts = str(text).split(':')
        try:
            label, start, duration = parts[0], float(parts[1]), float(parts[2])
        except (IndexError, ValueError):
            raise ParameterError(f'{where}: occlusion {text!r} is not "label:start_s:duration_s"')
        if label not in labels:
            raise ParameterError(f'{where}: occlusion label {label!r} not in {list(labels)}')
        if duration < 0 or not math.isfinite(start + duration):
            raise ParameterError(f'{where}: occlusion {text!r} needs a finite, non-negative gap')
        return cls(label, start, duration)


@dataclass(frozen=True)
class RiderParams:
    trial: int = field(metadata=spec('', 'int>0'))
    duration_s: float = field(metadata=spec('s', 'positive'))
    rate_hz: float = field(metadata=spec('Hz', 'positive'))
    seed: int = field(metadata=spec('', 'int>=0'))
    start: dict = field(metadata=spec('', 'any'))
    marker_heights_m: dict = field(metadata=spec('m', 'any'))
    toe_marker_offset_m: tuple = field(metadata=spec('m', 'list:finite'))
    marker_noise_m: float = field(metadata=spec('m', 'nonnegative'))
    force_noise_n: float = field(metadata=spec('N', 'nonnegative'))
    drop_probability: float = field(metadata=spec('', 'nonnegative'))
    occlusions: tuple = field(metadata=spec('', 'list'))
    effects: tuple = field(metadata=spec('', 'list'))
    rider: str = field(default='none', metadata=spec('', 'any'))  # config/rider_realism.yaml

    def validate(self, where: str) -> None:
        if self.drop_probability >= 1.0:
            raise ParameterError(f'{where}: drop_probability must be below 1, got '
                                 f'{self.drop_probability}')
        if sorted(self.marker_heights_m) != sorted(LABELS):
            raise ParameterError(f'{where}: marker_heights_m needs keys {list(LABELS)}')
        if sorted(self.start) != ['theta_rad', 'x_m', 'y_m']:
            raise ParameterError(f'{where}: start needs keys x_m, y_m, theta_rad')
        if len(self.toe_marker_offset_m) != 2:
            raise ParameterError(f'{where}: toe_marker_offset_m must be [x, y]')

    @classmethod
    def from_config(cls, path: str = RIDER_CONFIG, **overrides: Any) -> 'RiderParams':
        raw = {**load_ros_parameters(path), **overrides}
        return from_mapping(cls, raw, f'{path}')

    def realism(self) -> RealismParams:
        """The rider preset (``config/rider_realism.yaml``) this session's rider pumps as."""
        return RealismParams.preset(str(self.rider))

    def effect_objects(self) -> list[Effect]:
        """Effects given as JSON strings or mappings, validated."""
        out = []
        for i, item in enumerate(self.effects):
            obj = json.loads(item) if isinstance(item, str) else item
            out.append(effect_from_dict(obj, f'rider effects[{i}]'))
        return out


@dataclass
class SimulatedSession:
    """A simulated session and its ground truth."""

    session: Session
    truth: Trajectory
    inputs: SineInputs
    effects: list[Effect]
    params: RiderParams
    board: BoardParams

    def truth_dict(self) -> dict[str, Any]:
        """Ground truth for JSON: the states and inputs at every frame time, the Table 1 row
        (degrees, as printed), the effects and the rider parameters."""
        out = {'table1_row': self.inputs.table_row(),
                'effects': [e.as_dict() for e in self.effects],
                'board': {'mass_kg': self.board.mass_kg, 'length_m': self.board.length_m,
                          'width_m': self.board.width_m,
                          'half_wheelbase_m': self.board.half_wheelbase_m},
                'rate_hz': self.params.rate_hz, 'trial': self.params.trial,
                'marker_noise_m': self.params.marker_noise_m,
                'force_noise_n': self.params.force_noise_n,
                'trajectory': self.truth.as_dict()}
        if isinstance(self.inputs, RealisticInputs):   # not a metronome: who, and how
            out['rider'] = {'preset': str(self.params.rider),
                            **dataclasses.asdict(self.inputs.params)}
        return out

    def write_truth(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.truth_dict()))


def joint_positions(x, y, theta, d: float, offset=(0.0, 0.0)):
    """World (x, y) of points at board-frame ``(+-d, 0) + offset``: (front, rear), each (N, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    out = []
    for sign in (1.0, -1.0):
        bx, by = sign * d + offset[0], offset[1]
        out.append(np.stack([x + c * bx - s * by, y + s * bx + c * by], axis=-1))
    return out


def simulate_session(params: RiderParams, board: BoardParams | None = None,
                     inputs: SineInputs | None = None, labels=LABELS,
                     force_label: str = 'FN') -> SimulatedSession:
    """Simulate a session as a mocap system would record it.

    The model is integrated with RK4 at the largest step no longer than the configured one that
    divides the frame period, so every frame is an integration instant.
    """
    board = board or BoardParams.from_config()
    realism = params.realism()
    if inputs is None:
        inputs = SineInputs.from_trial(params.trial)
        if not realism.is_metronome:
            inputs = RealisticInputs(inputs, realism, params.duration_s, params.seed)
    integ = IntegrationParams.from_config()
    effects = params.effect_objects()
    frame_period = 1.0 / params.rate_hz
    substeps = max(1, math.ceil(frame_period / integ.step_s - 1e-9))
    model = CasterBoard(board, effects)
    start = params.start
    traj = model.simulate(inputs, params.duration_s, frame_period / substeps,
                          (start['x_m'], start['y_m'], start['theta_rad'],
                           integ.initial_speed_mps))
    idx = np.arange(0, len(traj.t), substeps)
    truth = Trajectory(t=traj.t[idx], x=traj.x[idx], y=traj.y[idx], theta=traj.theta[idx],
                       u=traj.u[idx], v=traj.v[idx], omega=traj.omega[idx],
                       inputs=inputs(traj.t[idx]))
    rng = np.random.default_rng(params.seed)
    n = len(truth.t)

    offset = tuple(params.toe_marker_offset_m)
    marker_offset = find_effect(effects, 'marker_offset')
    if marker_offset is not None:
        offset = tuple(marker_offset.offset_m)
    front, rear = joint_positions(truth.x, truth.y, truth.theta, board.half_wheelbase_m, offset)
    heights = params.marker_heights_m
    markers = np.empty((n, 3, 3))
    markers[:, 0, :2] = np.stack([truth.x, truth.y], axis=-1)
    markers[:, 1, :2] = front
    markers[:, 2, :2] = rear
    for k, role in enumerate(LABELS):
        markers[:, k, 2] = heights[role]
    markers += rng.normal(0.0, params.marker_noise_m, markers.shape)

    time_offset = find_effect(effects, 'force_time_offset')
    force_true = inputs(truth.t - time_offset.dt_s).force if time_offset else truth.inputs.force
    force = np.asarray(force_true) + rng.normal(0.0, params.force_noise_n, n)

    for i, text in enumerate(params.occlusions):
        gap = Occlusion.parse(text, LABELS, f'{RIDER_CONFIG}: occlusions[{i}]')
        hidden = (truth.t >= gap.start_s) & (truth.t < gap.start_s + gap.duration_s)
        markers[hidden, LABELS.index(gap.label), :] = np.nan

    markers[dropout_mask(truth.t, len(LABELS), realism, params.seed)] = np.nan

    keep = rng.random(n) >= params.drop_probability
    keep[0] = True  # the session starts at its first frame
    session = Session(rate_hz=params.rate_hz, labels=tuple(labels), t=truth.t[keep],
                      frame_numbers=np.arange(n)[keep], markers=markers[keep],
                      force_n=force[keep], force_label=force_label,
                      meta={'source': 'simulated rider', 'trial': params.trial,
                            'seed': params.seed, 'dropped_frames': int(n - keep.sum())})
    return SimulatedSession(session, truth, inputs, effects, params, board)
