"""Run the MuJoCo caster board under a Table 1 trial and record it as a mocap system would.

The inputs are applied each MuJoCo step: the steering servos track ``alpha_i(t)`` (position target
and velocity feed-forward), and ``F_N`` (along the board's y axis, at its centre) and ``T`` (about
z) are written to ``xfrc_applied`` rotated with the board's current heading. Nothing of the
reduced model's dynamics is used here; only its input record types and the board's parameters.

Energy is booked at every step with the post-step velocities (what the semi-implicit integrator
moves the positions with): input work of F_N and T, work of the steering servos, and the power
of every constraint force (contact normal, contact friction, axle and steering dry friction).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from skate_ros.core.board.caster import BoardParams, InputSample
from skate_ros.core.errors import DataError
from .model import BOARD_JOINTS, WHEELS, MujocoBoardParams, build_model

LABELS = ('board', 'front', 'rear')


@dataclass(frozen=True)
class ConstantInputs:
    """Fixed wheel angles and constant F_N, T (for push and circle experiments)."""

    alpha1_rad: float
    alpha2_rad: float
    force_n: float = 0.0
    torque_nm: float = 0.0

    def __call__(self, t) -> InputSample:
        one = np.ones_like(np.asarray(t, dtype=float))
        return InputSample(alpha1=self.alpha1_rad * one, alpha2=self.alpha2_rad * one,
                           dalpha1=0.0 * one, dalpha2=0.0 * one, force=self.force_n * one,
                           torque=self.torque_nm * one)


@dataclass(frozen=True)
class ReleasedInputs:
    """A rider who lets go at ``release_s``: every input (both steering angles, F_N, T) times a
    raised cosine falling from 1 to 0 over ``ramp_s``, so the casters return straight and the
    forces fade out smoothly; after that the board coasts. The steering rates include the
    envelope's own derivative."""

    inputs: Callable[[Any], InputSample]
    release_s: float
    ramp_s: float

    def envelope(self, t):
        x = np.clip((np.asarray(t, dtype=float) - self.release_s) / self.ramp_s, 0.0, 1.0)
        inside = (x > 0.0) & (x < 1.0)
        return (0.5 * (1.0 + np.cos(np.pi * x)),
                np.where(inside, -0.5 * np.pi / self.ramp_s * np.sin(np.pi * x), 0.0))

    def __call__(self, t) -> InputSample:
        s = self.inputs(t)
        g, dg = self.envelope(t)
        return InputSample(alpha1=s.alpha1 * g, alpha2=s.alpha2 * g,
                           dalpha1=s.dalpha1 * g + s.alpha1 * dg,
                           dalpha2=s.dalpha2 * g + s.alpha2 * dg,
                           force=s.force * g, torque=s.torque * g)


def session_inputs(params: 'MujocoBoardParams', inputs):
    """(inputs, total duration): with ``params.coast_s > 0`` the inputs are released at
    ``duration_s`` and the session runs ``coast_s`` longer."""
    if params.coast_s <= 0.0:
        return inputs, params.duration_s
    return (ReleasedInputs(inputs, params.duration_s, params.release_ramp_s),
            params.duration_s + params.coast_s)


@dataclass
class MujocoRun:
    """What the MuJoCo board did, at the mocap frame times (arrays have N rows).

    Attributes:
        t: (N,) s. pose: (N, 4) ``x, y, z, yaw`` (m, m, m, rad) of the board centre.
        vel_world: (N, 3) ``vx, vy, omega``; vel_body: (N, 2) ``u, v`` in the board frame.
        alpha_cmd, alpha: (N, 2) commanded and actual steering angles, rad.
        spin: (N, 2) wheel spin rates about their axles, rad/s.
        roll_speed: (N, 2) wheel-centre speed along the wheel's rolling direction, m/s.
        slip_long, slip_lat: (N, 2) velocity of the wheel's material contact point along and
            across its rolling direction, m/s (0 and 0 for pure rolling).
        normal_n, tangential_n: (N, 2) contact force on each wheel, N (0 when airborne).
        markers: (N, 3, 3) true marker positions (board, front, rear), m.
        force_n, torque_nm: (N,) the applied F_N and T.
        ledger: energy book over the run, J (see :func:`simulate`).
    """

    t: np.ndarray
    pose: np.ndarray
    vel_world: np.ndarray
    vel_body: np.ndarray
    alpha_cmd: np.ndarray
    alpha: np.ndarray
    spin: np.ndarray
    roll_speed: np.ndarray
    slip_long: np.ndarray
    slip_lat: np.ndarray
    normal_n: np.ndarray
    tangential_n: np.ndarray
    markers: np.ndarray
    force_n: np.ndarray
    torque_nm: np.ndarray
    ledger: dict[str, float]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def slip_angle(self) -> np.ndarray:
        """(N, 2) angle between each wheel's velocity and its rolling direction, rad."""
        lateral = self.slip_lat  # the wheel centre and its contact point share the lateral part
        return np.arctan2(lateral, np.abs(self.roll_speed))


class _Ids:
    """Joint, dof, actuator, body and site indices of the compiled model."""

    def __init__(self, mujoco, model):
        def jid(name):
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        self.qpos = {n: model.jnt_qposadr[jid(n)] for n in BOARD_JOINTS}
        self.dof = {n: model.jnt_dofadr[jid(n)] for n in BOARD_JOINTS}
        self.steer_q = [model.jnt_qposadr[jid(f'steer_{w}')] for w in WHEELS]
        self.steer_dof = [model.jnt_dofadr[jid(f'steer_{w}')] for w in WHEELS]
        self.spin_dof = [model.jnt_dofadr[jid(f'spin_{w}')] for w in WHEELS]
        act = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)  # noqa: E731
        self.act_p = [act(f'steer_{w}_p') for w in WHEELS]
        self.act_v = [act(f'steer_{w}_v') for w in WHEELS]
        body = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
        self.board = body('board')
        self.caster = [body(f'caster_{w}') for w in WHEELS]
        self.wheel = [body(f'wheel_{w}') for w in WHEELS]
        self.wheel_geom = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f'wheel_{w}')
                           for w in WHEELS]
        self.sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f'{n}_marker')
                      for n in LABELS]
        self.spin_dofs = set(self.spin_dof)
        self.steer_dofs = set(self.steer_dof)


def initial_rolling_state(alpha1: float, alpha2: float, speed_mps: float,
                          d: float) -> tuple[float, float]:
    """Lateral speed ``v`` and yaw rate of a board rolling at ``speed_mps`` along its x axis
    without side slip at wheels steered to ``alpha1``, ``alpha2`` (rigid-body geometry, used
    only to start push and circle runs without an impulsive transient)."""
    t1, t2 = math.tan(alpha1), math.tan(alpha2)
    return 0.5 * (t1 + t2) * speed_mps, (t1 - t2) / (2.0 * d) * speed_mps


def simulate(board: BoardParams, params: MujocoBoardParams,
             inputs: Callable[[Any], InputSample], duration_s: float | None = None,
             initial_speed_mps: float = 0.0) -> MujocoRun:
    """Simulate the MuJoCo board from rest (or rolling at ``initial_speed_mps``) at the origin,
    heading +x, for ``duration_s`` (default: the configured one).

    The wheels first settle into the ground for ``settle_s`` with the casters at their t = 0
    angles and no forces; then the planar pose and velocities are reset and the clock starts.

    Raises:
        DataError: the simulation produced non-finite numbers.
    """
    import mujoco

    duration = params.duration_s if duration_s is None else duration_s
    model = build_model(board, params)
    data = mujoco.MjData(model)
    ids = _Ids(mujoco, model)
    dt = model.opt.timestep
    sub = params.substeps_per_frame
    n_frames = int(round(duration * params.rate_hz)) + 1
    n_steps = (n_frames - 1) * sub
    t_steps = np.arange(n_steps + 1) * dt
    u = inputs(t_steps)
    alpha_cmd = np.stack([np.asarray(u.alpha1, float), np.asarray(u.alpha2, float)], axis=-1)
    dalpha = np.stack([np.asarray(u.dalpha1, float), np.asarray(u.dalpha2, float)], axis=-1)
    force = np.asarray(u.force, float) * np.ones(n_steps + 1)
    torque = np.asarray(u.torque, float) * np.ones(n_steps + 1)
    load = params.contact.rider_load_n

    def command(k: int, f: float, tq: float) -> None:
        for i in range(2):
            data.ctrl[ids.act_p[i]] = alpha_cmd[k, i]
            data.ctrl[ids.act_v[i]] = dalpha[k, i]
        yaw = data.qpos[ids.qpos['yaw']]
        data.xfrc_applied[ids.board] = (-f * math.sin(yaw), f * math.cos(yaw), -load,
                                        0.0, 0.0, tq)

    # Settle: casters at their t = 0 angles, wheels sinking into their contact equilibrium.
    for i in range(2):
        data.qpos[ids.steer_q[i]] = alpha_cmd[0, i]
    settle_dalpha, dalpha = dalpha, np.zeros_like(dalpha)
    for _ in range(int(round(params.settle_s / dt))):
        command(0, 0.0, 0.0)
        mujoco.mj_step(model, data)
    dalpha = settle_dalpha
    for name in ('x', 'y', 'yaw'):
        data.qpos[ids.qpos[name]] = 0.0
    data.qvel[:] = 0.0
    v0, w0 = initial_rolling_state(alpha_cmd[0, 0], alpha_cmd[0, 1], initial_speed_mps,
                                   board.half_wheelbase_m)
    data.qvel[ids.dof['x']], data.qvel[ids.dof['y']] = initial_speed_mps, v0
    data.qvel[ids.dof['yaw']] = w0
    r = params.geometry.wheel_radius_m
    for i, sign in enumerate((1.0, -1.0)):
        a = alpha_cmd[0, i]
        joint_v = (initial_speed_mps, v0 + sign * w0 * board.half_wheelbase_m)
        data.qvel[ids.spin_dof[i]] = (joint_v[0] * math.cos(a) + joint_v[1] * math.sin(a)) / r
        data.qvel[ids.steer_dof[i]] = dalpha[0, i]
    data.time = 0.0
    mujoco.mj_forward(model, data)
    energy0 = float(data.energy[0] + data.energy[1])

    rec = _Recorder(mujoco, model, data, ids, n_frames, r)
    rec.frame(0)
    book = dict.fromkeys(('work_FN_J', 'work_T_J', 'work_rider_load_J', 'work_steering_J',
                          'contact_normal_J', 'contact_friction_J', 'axle_friction_J',
                          'steering_friction_J'), 0.0)
    xd, yd, zd, wd = (ids.dof[n] for n in BOARD_JOINTS)
    kv = params.steering.kv_nms_per_rad
    for k in range(n_steps):
        command(k, force[k], torque[k])
        fx, fy = data.xfrc_applied[ids.board][:2]
        mujoco.mj_step(model, data)
        qv = data.qvel
        book['work_FN_J'] += (fx * qv[xd] + fy * qv[yd]) * dt
        book['work_T_J'] += torque[k] * qv[wd] * dt
        book['work_rider_load_J'] += -load * qv[zd] * dt
        for i in range(2):
            # Position part explicit (force at the old state); the velocity part is integrated
            # implicitly by implicitfast, so its force acts with the new velocity.
            w = qv[ids.steer_dof[i]]
            servo = data.actuator_force[ids.act_p[i]] + kv * (data.ctrl[ids.act_v[i]] - w)
            book['work_steering_J'] += servo * w * dt
        _book_constraints(mujoco, model, data, ids, book, dt)
        if (k + 1) % sub == 0:
            mujoco.mj_forward(model, data)  # kinematics and contact forces at the new state
            if not np.all(np.isfinite(data.qpos)) or not np.all(np.isfinite(data.qvel)):
                raise DataError(f'MuJoCo board diverged at t = {data.time:.4f} s')
            rec.frame((k + 1) // sub)
    mujoco.mj_forward(model, data)
    energy1 = float(data.energy[0] + data.energy[1])
    work_in = (book['work_FN_J'] + book['work_T_J'] + book['work_rider_load_J']
               + book['work_steering_J'])
    dissipated = {k: -v for k, v in book.items() if not k.startswith('work')}
    ledger = {**{k: v for k, v in book.items() if k.startswith('work')},
              **{k.replace('_J', '_dissipated_J'): v for k, v in dissipated.items()},
              'energy_start_J': energy0, 'energy_end_J': energy1,
              'dissipated_total_J': work_in - (energy1 - energy0),
              'wheel_spin_energy_end_J': 0.5 * float(sum(
                  _spin_inertia(model, ids, i) * data.qvel[j] ** 2
                  for i, j in enumerate(ids.spin_dof)))}
    ledger['book_closure_J'] = ledger['dissipated_total_J'] - sum(dissipated.values())
    out = rec.result(params.rate_hz, alpha_cmd[::sub], force[::sub], torque[::sub], ledger)
    # Frames where a wheel carried no load (it hopped): worth knowing, not an error.
    out.meta['airborne_frames'] = int(np.count_nonzero(out.normal_n.min(axis=1) <= 0.0))
    return out


def _spin_inertia(model, ids: _Ids, i: int) -> float:
    return float(model.body_inertia[ids.wheel[i]][1])


def _book_constraints(mujoco, model, data, ids: _Ids, book: dict, dt: float) -> None:
    """Add each constraint force's work over the step just taken: efc force (solved at the
    step's start) times the constraint-space velocity ``J qvel`` with the post-step qvel."""
    if data.nefc == 0:
        return
    jac = np.asarray(data.efc_J).reshape(data.nefc, model.nv)
    power = np.asarray(data.efc_force) * (jac @ np.asarray(data.qvel))
    types = np.asarray(data.efc_type)
    contact = types == int(mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC)
    if contact.any():
        # Elliptic contact rows: the normal first, then the two friction directions.
        first = np.zeros_like(contact)
        for c in range(data.ncon):
            adr = data.contact[c].efc_address
            if adr >= 0:
                first[adr] = True
        book['contact_normal_J'] += float(power[contact & first].sum()) * dt
        book['contact_friction_J'] += float(power[contact & ~first].sum()) * dt
    dof = types == int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
    for row in np.flatnonzero(dof):
        key = 'axle_friction_J' if data.efc_id[row] in ids.spin_dofs else 'steering_friction_J'
        book[key] += float(power[row]) * dt


class _Recorder:
    """Per-frame samples of the board, wheels and contacts."""

    def __init__(self, mujoco, model, data, ids: _Ids, n: int, radius: float):
        self.mj, self.model, self.data, self.ids, self.r = mujoco, model, data, ids, radius
        self.t = np.empty(n)
        self.pose = np.empty((n, 4))
        self.vel_world = np.empty((n, 3))
        self.alpha = np.empty((n, 2))
        self.spin = np.empty((n, 2))
        self.roll_speed = np.empty((n, 2))
        self.slip_long = np.empty((n, 2))
        self.slip_lat = np.empty((n, 2))
        self.normal = np.zeros((n, 2))
        self.tangential = np.zeros((n, 2))
        self.markers = np.empty((n, 3, 3))
        self._vel6 = np.zeros(6)
        self._f6 = np.zeros(6)

    def frame(self, j: int) -> None:
        mj, data, ids = self.mj, self.data, self.ids
        self.t[j] = data.time
        self.pose[j] = [data.qpos[ids.qpos[n]] for n in BOARD_JOINTS]
        self.vel_world[j] = [data.qvel[ids.dof[n]] for n in ('x', 'y', 'yaw')]
        for i in range(2):
            self.alpha[j, i] = data.qpos[ids.steer_q[i]]
            self.spin[j, i] = data.qvel[ids.spin_dof[i]]
            mj.mj_objectVelocity(self.model, data, mj.mjtObj.mjOBJ_BODY, ids.wheel[i],
                                 self._vel6, 0)
            rot, lin = self._vel6[:3], self._vel6[3:]
            contact_v = lin + np.cross(rot, (0.0, 0.0, -self.r))
            frame = data.xmat[ids.caster[i]].reshape(3, 3)
            e_roll, e_lat = frame[:, 0], frame[:, 1]
            self.roll_speed[j, i] = lin @ e_roll
            self.slip_long[j, i] = contact_v @ e_roll
            self.slip_lat[j, i] = contact_v @ e_lat
        for c in range(data.ncon):
            con = data.contact[c]
            for i, gid in enumerate(ids.wheel_geom):
                if gid in (con.geom1, con.geom2):
                    mj.mj_contactForce(self.model, data, c, self._f6)
                    self.normal[j, i] += self._f6[0]
                    self.tangential[j, i] += math.hypot(self._f6[1], self._f6[2])
        self.markers[j] = data.site_xpos[ids.sites]

    def result(self, rate_hz, alpha_cmd, force, torque, ledger) -> MujocoRun:
        yaw = self.pose[:, 3]
        c, s = np.cos(yaw), np.sin(yaw)
        vx, vy = self.vel_world[:, 0], self.vel_world[:, 1]
        body = np.stack([c * vx + s * vy, -s * vx + c * vy], axis=-1)
        return MujocoRun(t=self.t, pose=self.pose, vel_world=self.vel_world, vel_body=body,
                         alpha_cmd=alpha_cmd, alpha=self.alpha, spin=self.spin,
                         roll_speed=self.roll_speed, slip_long=self.slip_long,
                         slip_lat=self.slip_lat, normal_n=self.normal,
                         tangential_n=self.tangential, markers=self.markers.copy(),
                         force_n=force, torque_nm=torque, ledger=ledger,
                         meta={'rate_hz': rate_hz})
