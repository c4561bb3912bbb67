"""The MJCF of Ito's caster board: a rigid board on two steered casters, each with a wheel.

The board moves on a planar-joint chain ``x, y, z, yaw`` (slides along world x, y, z, then a hinge
about z). Roll and pitch are not degrees of freedom: a caster board has one wheel per end and
tips over about its long axis unless the rider balances it, which Ito's reduced model takes as
given. Keeping the height free (instead of fixing it) lets the wheels carry the weight through
their contacts, so the normal forces, hence the friction limits, are physical.

Each caster hangs below the board at board ``x = +-d`` on a hinge about the board's z axis (the
steering angle ``alpha_i``), driven by a stiff PD servo. Its wheel spins on an axle along the
caster's y axis and touches the ground through a sphere of the wheel radius (a single contact
point; a rounded urethane wheel). Nothing keeps a wheel from sliding sideways but contact
friction. The parts' masses are taken out of the plate so that total mass and yaw inertia about
the centre equal Ito's ``M`` and ``I``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.errors import ParameterError
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

MUJOCO_CONFIG = 'mujoco_board.yaml'
GRAVITY_MPS2 = 9.81
WHEELS = ('front', 'rear')       # wheel 1 (board x = +d) and wheel 2 (board x = -d)
BOARD_JOINTS = ('x', 'y', 'z', 'yaw')


@dataclass(frozen=True)
class Geometry:
    wheel_radius_m: float = field(metadata=spec('m', 'positive'))
    fork_drop_m: float = field(metadata=spec('m', 'positive', 'steering joint to axle'))
    caster_trail_m: float = field(metadata=spec('m', 'nonnegative'))
    board_thickness_m: float = field(metadata=spec('m', 'positive'))


@dataclass(frozen=True)
class Inertia:
    caster_mass_kg: float = field(metadata=spec('kg', 'positive'))
    caster_size_m: tuple = field(metadata=spec('m', 'list:positive'))
    wheel_mass_kg: float = field(metadata=spec('kg', 'positive'))
    wheel_width_m: float = field(metadata=spec('m', 'positive'))

    def validate(self, where: str) -> None:
        if len(self.caster_size_m) != 3:
            raise ParameterError(f'{where}: caster_size_m must be [x, y, z]')


@dataclass(frozen=True)
class Contact:
    sliding_friction: float = field(metadata=spec('', 'positive'))
    rolling_resistance: float = field(metadata=spec('', 'nonnegative', 'Crr'))
    steering_friction_nm: float = field(metadata=spec('N m', 'nonnegative'))
    solref_timeconst_s: float = field(metadata=spec('s', 'positive'))
    solref_dampratio: float = field(metadata=spec('', 'positive'))
    impratio: float = field(metadata=spec('', 'positive'))
    rider_load_n: float = field(metadata=spec('N', 'nonnegative'))


@dataclass(frozen=True)
class Steering:
    kp_nm_per_rad: float = field(metadata=spec('N m/rad', 'positive'))
    kv_nms_per_rad: float = field(metadata=spec('N m s/rad', 'nonnegative'))


@dataclass(frozen=True)
class Recording:
    marker_heights_m: dict = field(metadata=spec('m', 'any'))
    marker_noise_m: float = field(metadata=spec('m', 'nonnegative'))
    force_noise_n: float = field(metadata=spec('N', 'nonnegative'))
    seed: int = field(metadata=spec('', 'int>=0'))

    def validate(self, where: str) -> None:
        if sorted(self.marker_heights_m) != ['board', 'front', 'rear']:
            raise ParameterError(f'{where}: marker_heights_m needs keys board, front, rear')
        for key, value in self.marker_heights_m.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ParameterError(f'{where}: marker_heights_m.{key} must be a positive '
                                     f'number, got {value!r}')


_SECTIONS = {'geometry': Geometry, 'inertia': Inertia, 'contact': Contact,
             'steering': Steering, 'recording': Recording}


@dataclass(frozen=True)
class MujocoBoardParams:
    """Everything in ``config/mujoco_board.yaml``, validated by name."""

    trial: int
    duration_s: float
    settle_s: float
    rate_hz: float
    substeps_per_frame: int
    coast_s: float
    release_ramp_s: float
    geometry: Geometry
    inertia: Inertia
    contact: Contact
    steering: Steering
    recording: Recording

    _TOP = {'trial': 'int>0', 'duration_s': 'positive', 'settle_s': 'nonnegative',
            'rate_hz': 'positive', 'substeps_per_frame': 'int>0', 'coast_s': 'nonnegative',
            'release_ramp_s': 'positive'}

    @property
    def timestep_s(self) -> float:
        """MuJoCo step: an integer number of steps per mocap frame."""
        return 1.0 / (self.rate_hz * self.substeps_per_frame)

    @classmethod
    def from_mapping(cls, raw: dict, where: str = MUJOCO_CONFIG) -> 'MujocoBoardParams':
        """Validate ``raw`` (the ``ros__parameters`` mapping) section by section.

        Raises:
            ParameterError: unknown, missing or out-of-range keys, named with their section.
        """
        known = set(cls._TOP) | set(_SECTIONS)
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ParameterError(f'{where}: unknown parameter(s) {unknown}; '
                                 f'known: {sorted(known)}')
        top = {}
        for key, check in cls._TOP.items():
            if key not in raw:
                raise ParameterError(f'{where}: missing parameter {key!r}')
            value = raw[key]
            if check.startswith('int'):
                if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                    raise ParameterError(f'{where}: {key} must be a positive integer, got '
                                         f'{value!r}')
            elif isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0 or (check == 'positive'
                                                                 and value == 0):
                raise ParameterError(f'{where}: {key} must be {check}, got {value!r}')
            top[key] = value
        sections = {}
        for name, kind in _SECTIONS.items():
            if name not in raw:
                raise ParameterError(f'{where}: missing section {name!r}')
            sections[name] = from_mapping(kind, raw[name], f'{where}: {name}')
        return cls(**top, **sections)

    @classmethod
    def from_config(cls, path: str = MUJOCO_CONFIG, **overrides) -> 'MujocoBoardParams':
        """Load ``path``; ``overrides`` replace top-level keys or whole sections' keys
        (``contact={'rolling_resistance': 0.0}`` merges into the contact section)."""
        raw = dict(load_ros_parameters(path))
        for key, value in overrides.items():
            if key in _SECTIONS and isinstance(value, dict):
                raw[key] = {**raw.get(key, {}), **value}
            else:
                raw[key] = value
        return cls.from_mapping(raw, str(path))

    def replace(self, **overrides) -> 'MujocoBoardParams':
        """A validated copy with top-level keys or section keys (as dicts) replaced."""
        raw = dataclasses.asdict(self)
        for key, value in overrides.items():
            raw[key] = {**raw[key], **value} if key in _SECTIONS else value
        return self.from_mapping(raw, f'{MUJOCO_CONFIG} (overridden)')


@dataclass(frozen=True)
class MassBudget:
    """How Ito's M and I are split over plate, casters and wheels."""

    plate_mass_kg: float
    plate_inertia_kgm2: tuple[float, float, float]
    caster_inertia_kgm2: tuple[float, float, float]
    wheel_inertia_kgm2: tuple[float, float, float]   # (about x, about the axle y, about z)
    wheel_load_n: float                              # static normal load on one wheel
    rolling_load_n: float                            # the load rolling resistance scales with


def mass_budget(board: BoardParams, p: MujocoBoardParams) -> MassBudget:
    """Plate mass and inertia such that the whole assembly has mass M and yaw inertia I.

    Raises:
        ParameterError: the casters and wheels alone outweigh M or exceed I.
    """
    g, inr = p.geometry, p.inertia
    d, r = board.half_wheelbase_m, g.wheel_radius_m
    mc, mw = inr.caster_mass_kg, inr.wheel_mass_kg
    cx, cy, cz = inr.caster_size_m
    caster = (mc * (cy ** 2 + cz ** 2) / 12, mc * (cx ** 2 + cz ** 2) / 12,
              mc * (cx ** 2 + cy ** 2) / 12)
    # Solid cylinder with its axis along the caster's y axis.
    perp = mw * (3 * r ** 2 + inr.wheel_width_m ** 2) / 12
    wheel = (perp, 0.5 * mw * r ** 2, perp)
    plate_mass = board.mass_kg - 2 * (mc + mw)
    if plate_mass <= 0:
        raise ParameterError(f'{MUJOCO_CONFIG}: inertia: casters and wheels ({2 * (mc + mw)} kg) '
                             f'leave no mass for the plate of a {board.mass_kg} kg board')
    wheel_arm = d - g.caster_trail_m  # wheel centre's distance from the board centre, straight
    parts_yaw = 2 * (caster[2] + mc * d ** 2 + wheel[2] + mw * wheel_arm ** 2)
    izz = board.inertia_kgm2 - parts_yaw
    if izz <= 0:
        raise ParameterError(f'{MUJOCO_CONFIG}: inertia: casters and wheels alone exceed the '
                             f'yaw inertia {board.inertia_kgm2:.4f} kg m^2')
    l, w, t = board.length_m, board.width_m, g.board_thickness_m
    plate = (plate_mass * (w ** 2 + t ** 2) / 12, plate_mass * (l ** 2 + t ** 2) / 12, izz)
    load = (board.mass_kg * GRAVITY_MPS2 + p.contact.rider_load_n) / 2
    # Rolling resistance is sized on the board's own weight: the model moves only the board's
    # mass, so this keeps the coast-down deceleration at Crr g, as for a real board and rider.
    rolling_load = board.mass_kg * GRAVITY_MPS2 / 2
    return MassBudget(plate_mass, plate, caster, wheel, load, rolling_load)


def _v(*values: float) -> str:
    return ' '.join(f'{float(v):.10g}' for v in values)


def build_mjcf(board: BoardParams, p: MujocoBoardParams) -> str:
    """The MJCF text of the board model (see the module docstring for what it contains)."""
    g, c, s = p.geometry, p.contact, p.steering
    budget = mass_budget(board, p)
    d, r, t = board.half_wheelbase_m, g.wheel_radius_m, g.board_thickness_m
    z0 = r + g.fork_drop_m + t / 2   # board centre height with the wheels just touching
    heights = p.recording.marker_heights_m
    solref = _v(c.solref_timeconst_s, c.solref_dampratio)
    # Rolling resistance as dry friction on the axle: torque Crr * N * r (force Crr * N).
    axle_friction = c.rolling_resistance * budget.rolling_load_n * r
    casters = []
    for name, sign in zip(WHEELS, (1.0, -1.0)):
        casters.append(f'''
      <site name="{name}_marker" pos="{_v(sign * d, 0, heights[name] - z0)}" size="0.01"/>
      <body name="caster_{name}" pos="{_v(sign * d, 0, -t / 2)}">
        <joint name="steer_{name}" type="hinge" axis="0 0 1"
               frictionloss="{_v(c.steering_friction_nm)}"/>
        <inertial pos="0 0 {_v(-g.fork_drop_m / 2)}" mass="{_v(p.inertia.caster_mass_kg)}"
                  diaginertia="{_v(*budget.caster_inertia_kgm2)}"/>
        <geom type="box" size="{_v(*(x / 2 for x in p.inertia.caster_size_m))}"
              pos="0 0 {_v(-g.fork_drop_m / 2)}" contype="0" conaffinity="0" mass="0"/>
        <body name="wheel_{name}" pos="{_v(-g.caster_trail_m, 0, -g.fork_drop_m)}">
          <joint name="spin_{name}" type="hinge" axis="0 1 0"
                 frictionloss="{_v(axle_friction)}"/>
          <inertial pos="0 0 0" mass="{_v(p.inertia.wheel_mass_kg)}"
                    diaginertia="{_v(*budget.wheel_inertia_kgm2)}"/>
          <geom name="wheel_{name}" type="sphere" size="{_v(r)}" condim="3"
                friction="{_v(c.sliding_friction)} 0 0" solref="{solref}"/>
        </body>
      </body>''')
    actuators = []
    for name in WHEELS:
        actuators.append(f'''
    <position name="steer_{name}_p" joint="steer_{name}" kp="{_v(s.kp_nm_per_rad)}"/>
    <velocity name="steer_{name}_v" joint="steer_{name}" kv="{_v(s.kv_nms_per_rad)}"/>''')
    return f'''<mujoco model="ito_caster_board">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_v(p.timestep_s)}" gravity="0 0 {_v(-GRAVITY_MPS2)}"
          integrator="implicitfast" cone="elliptic" jacobian="dense" impratio="{_v(c.impratio)}">
    <flag energy="enable"/>
  </option>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" condim="3"
          friction="{_v(c.sliding_friction)} 0 0" solref="{solref}"/>
    <body name="board" pos="{_v(0, 0, z0)}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{_v(budget.plate_mass_kg)}"
                diaginertia="{_v(*budget.plate_inertia_kgm2)}"/>
      <geom type="box" size="{_v(board.length_m / 2, board.width_m / 2, t / 2)}"
            contype="0" conaffinity="0" mass="0"/>
      <site name="board_marker" pos="{_v(0, 0, heights['board'] - z0)}" size="0.01"/>
{''.join(casters)}
    </body>
  </worldbody>
  <actuator>{''.join(actuators)}
  </actuator>
</mujoco>
'''


def build_model(board: BoardParams, p: MujocoBoardParams):
    """Compile the MJCF into an ``mujoco.MjModel``."""
    import mujoco  # heavy optional dependency: imported where it is used
    return mujoco.MjModel.from_xml_string(build_mjcf(board, p))
