"""The local regression of the reduced-order model on one session (the pre-screen of analyze).

The model ``[T_A] + effects`` is fitted jointly to the whitened work and kinematic residuals of
:mod:`skate_ros.core.identification.residual` with ``scipy.optimize.least_squares``: the dynamic
effects' parameters enter linearly, ``dt_s`` and the toe-marker offset nonlinearly (the markers
are re-read with each offset). 1-sigma uncertainties from the Jacobian, with the residual variance
estimated from the data. The inputs (d, noise levels, sinusoids) come from
:mod:`skate_ros.core.identification.input_fit`.

These fits order the candidates and seed the whole-session likelihood fits of
:mod:`skate_ros.core.identification.likelihood`, which decide.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from skate_ros.core.board.caster import (BoardParams, CasterBoard, Kinematics, SineInputs,
                                         no_slip_coefficients)
from skate_ros.core.board.effects import (EFFECT_TYPES, GRAVITY_MPS2, AeroDrag, ContactLag,
                                          CorneringCompliance, CoulombRolling, Effect, GroundSlope,
                                          LateralCreep, ViscousRolling, WheelInertia, YawDamping,
                                          effect_from_dict)
from skate_ros.core.board.observe import (ObserveParams, Observation, derivative, observe,
                                          resample_to_grid)
from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.identification import residual as res
from skate_ros.core.identification.input_fit import (ANALYSIS_CONFIG, ROLES,  # noqa: F401
                                                     IdentifyParams, fit_sines, half_wheelbase,
                                                     noise_levels)
from skate_ros.core.interfaces import Session
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

# Linear parameters of each dynamic candidate (ground_slope as the downhill force components).
LINEAR_PARAMETERS = {'rolling_resistance_viscous': ('c_v',), 'rolling_resistance_coulomb': ('f_c',),
                     'aero_drag': ('c_d',), 'ground_slope': ('g_x_N', 'g_y_N'),
                     'yaw_damping': ('c_yaw',), 'wheel_inertia': ('m_w_kg',)}
# cornering_compliance is fitted as its compliance 1/C_alpha (rad/N; 0 = no slip), lateral_creep
# as its creep compliance k (m/(N s)): their work is linear in the compliance but quadratic in
# T_A (the lateral wheel forces carry T), so they are solved jointly, nonlinearly.
NONLINEAR_PARAMETERS = {'force_time_offset': ('dt_s',),
                        'marker_offset': ('offset_x_m', 'offset_y_m'),
                        'cornering_compliance': ('compliance_rad_per_N',),
                        'lateral_creep': ('k_creep_m_per_Ns',),
                        'contact_lag': ('tau_s',)}
# The slip laws: compliance parameter -> the dissipated power per unit compliance.
SLIP_POWER = {'compliance_rad_per_N': CorneringCompliance.slip_power_per_compliance,
              'k_creep_m_per_Ns': LateralCreep.creep_power_per_compliance,
              'tau_s': ContactLag.lag_power_per_time}
NONNEGATIVE = ('c_v', 'f_c', 'c_d', 'c_yaw', 'm_w_kg')
CANDIDATE_KINDS = tuple(EFFECT_TYPES)
# Unit-parameter effects whose generalized force is one regressor column each.
_UNIT_EFFECTS = {'c_v': ViscousRolling(1.0), 'f_c': CoulombRolling(1.0), 'c_d': AeroDrag(1.0),
                 'c_yaw': YawDamping(1.0)}


@dataclass(frozen=True)
class ResidualParams:
    window_frames: int = field(metadata=spec('', 'int>0'))
    force_residual_window_s: float = field(metadata=spec('s', 'positive'))
    force_residual_order: int = field(metadata=spec('', 'int>0'))
    ljung_box_lags: int = field(metadata=spec('', 'int>0'))
    spectrum_segment_s: float = field(metadata=spec('s', 'positive'))
    model_relative_error: float = field(metadata=spec('', 'nonnegative'))

    @classmethod
    def from_config(cls, path: str = ANALYSIS_CONFIG, **overrides) -> 'ResidualParams':
        raw = {**load_ros_parameters(path)['residual'], **overrides}
        return from_mapping(cls, raw, f'{path}: residual')


def unit_generalized_forces(name: str, kin: Kinematics) -> np.ndarray:
    """Generalized force per unit of linear parameter ``name`` at every frame, N per unit."""
    if name in _UNIT_EFFECTS:
        return _UNIT_EFFECTS[name].generalized_force(kin)
    unit_angle = math.asin(1.0 / (kin.board.mass_kg * GRAVITY_MPS2))  # a 1 N downhill force
    direction = {'g_x_N': 0.0, 'g_y_N': 0.5 * math.pi}[name]
    return GroundSlope(unit_angle, direction).generalized_force(kin)


def parameter_names(kinds) -> tuple[list[str], list[str]]:
    """(linear names with T_A_Nm first, nonlinear names) of a model made of ``kinds``."""
    lin = ['T_A_Nm'] + [n for k in kinds for n in LINEAR_PARAMETERS.get(k, ())]
    nonlin = [n for k in kinds for n in NONLINEAR_PARAMETERS.get(k, ())]
    return lin, nonlin


@dataclass
class Prepared:
    """Everything the residuals need for one toe-marker offset (see :class:`Identifier`)."""

    offset: tuple[float, float]
    obs: Observation
    kin: Kinematics
    windows: res.WorkWindows
    delta_energy: np.ndarray
    columns: dict[str, np.ndarray]
    whiten: Callable[[np.ndarray], np.ndarray]
    kinematic: np.ndarray  # whitened kinematic residual: [v - a u | d (omega - b u)] / sigma
    rates: dict[str, np.ndarray] = field(default_factory=dict)  # du, da, db (smoothed), 0 if invalid


@dataclass
class ModelFit:
    """A fitted model: ``T_A`` plus the effects ``kinds``, with residuals and uncertainties.

    Attributes:
        kinds: effect kinds in the model (in the order added).
        values, sigma: every parameter (T_A_Nm, c_v, ..., g_x_N, g_y_N, dt_s, offset_x_m, ...)
            and its 1-sigma.
        cov, names: the joint covariance and its row names.
        work, kinematic: the whitened residual channels at the solution.
    """

    kinds: tuple[str, ...]
    values: dict[str, float]
    sigma: dict[str, float]
    cov: np.ndarray
    names: list[str]
    work: np.ndarray
    kinematic: np.ndarray
    board: BoardParams

    @property
    def channels(self) -> dict[str, np.ndarray]:
        return {'work': self.work, 'kinematic': self.kinematic}

    def log_likelihood(self) -> float:
        """Gaussian log-likelihood, each channel's variance profiled out (estimated)."""
        return float(sum(-0.5 * len(r) * math.log(max(np.dot(r, r) / len(r), 1e-300))
                         for r in self.channels.values()))

    @property
    def n_parameters(self) -> int:
        return len(self.names)

    @property
    def n_observations(self) -> int:
        return int(sum(len(r) for r in self.channels.values()))

    def bic(self) -> float:
        return -2.0 * self.log_likelihood() + self.n_parameters * math.log(self.n_observations)

    def effects(self) -> list[Effect]:
        """The fitted effects (a cornering compliance at its bound 0 is no effect: omitted)."""
        return [effect_from_dict({'kind': k, 'parameters': self.effect_parameters(k)[0]})
                for k in self.kinds
                if k != 'cornering_compliance' or self.values['compliance_rad_per_N'] > 0.0]

    def effect_parameters(self, kind: str) -> tuple[dict, dict]:
        """(parameters, 1-sigma) of ``kind`` in the units of analyze's JSON contract."""
        v, s = self.values, self.sigma
        if kind == 'ground_slope':
            gx, gy = v['g_x_N'], v['g_y_N']
            weight = self.board.mass_kg * GRAVITY_MPS2
            f = math.hypot(gx, gy)
            angle = math.asin(min(1.0, f / weight))
            i, j = self.names.index('g_x_N'), self.names.index('g_y_N')
            c2 = self.cov[np.ix_([i, j], [i, j])]
            f_safe = max(f, 1e-300)
            j_angle = np.array([gx, gy]) / f_safe / (weight * max(math.cos(angle), 1e-12))
            j_dir = np.array([-gy, gx]) / f_safe ** 2
            return ({'angle_rad': angle, 'direction_rad': math.atan2(gy, gx)},
                    {'angle_rad': float(math.sqrt(j_angle @ c2 @ j_angle)),
                     'direction_rad': float(math.sqrt(j_dir @ c2 @ j_dir))})
        if kind == 'cornering_compliance':
            # C_alpha = 1 / compliance; sigma by the delta method (inf when not resolved)
            comp, sig = v['compliance_rad_per_N'], s['compliance_rad_per_N']
            if comp <= 0.0:
                return {'C_alpha_N_per_rad': math.inf}, {'C_alpha_N_per_rad': math.inf}
            return {'C_alpha_N_per_rad': 1.0 / comp}, {'C_alpha_N_per_rad': sig / comp ** 2}
        if kind == 'marker_offset':
            return ({'offset_m': [v['offset_x_m'], v['offset_y_m']]},
                    {'offset_m': [s['offset_x_m'], s['offset_y_m']]})
        names = LINEAR_PARAMETERS.get(kind) or NONLINEAR_PARAMETERS[kind]
        return {n: v[n] for n in names}, {n: s[n] for n in names}


def _forward_jacobian(fun, x, f0, lower, upper, rel_step: float = 1e-4) -> np.ndarray:
    """Forward-difference Jacobian of ``fun`` at ``x``, each step inside the bounds. Step
    ``rel_step * max(|x_j|, 1e-3 * width_j)`` (width: the bounded range, else 1): linear
    parameters are exact for any step, the nonlinear ones are fitted to ~1e-4 relative."""
    x = np.asarray(x, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    width = np.where(np.isfinite(upper - lower), upper - lower, 1.0)
    cols = []
    for j in range(len(x)):
        h = rel_step * max(abs(x[j]), 1e-3 * width[j])
        if x[j] + h > upper[j]:
            h = -h
        step = x.copy()
        step[j] += h
        cols.append((fun(step) - f0) / h)
    return np.stack(cols, 1)


class Identifier:
    """Batch fits of the reduced-order model to one session.

    Args:
        session: the recording (markers with roles ``roles``, force channel F_N).
        board: mass and inertia (``half_wheelbase_m`` is replaced by the measured d).
        params, residual_params, observe_params: configuration (``config/analysis.yaml``,
            ``config/observe.yaml``).

    Raises:
        DataError: no force channel, too few usable frames, markers missing.
    """

    def __init__(self, session: Session, board: BoardParams | None = None,
                 params: IdentifyParams | None = None,
                 residual_params: ResidualParams | None = None,
                 observe_params: ObserveParams | None = None, roles=ROLES):
        if not session.has_force:
            raise DataError('session has no force channel: F_N must be measured for analyze')
        self.params = params or IdentifyParams.from_config()
        self.residual_params = residual_params or ResidualParams.from_config()
        self.observe_params = observe_params or ObserveParams.from_config()
        self.roles = roles
        self.session = resample_to_grid(session)
        self.d = half_wheelbase(self.session, roles)
        base = board or BoardParams.from_config()
        self.board = replace(base, half_wheelbase_m=self.d)
        self.sigma_marker, self.sigma_force = noise_levels(self.session, self.params, roles)
        self.dt_frame = 1.0 / self.session.rate_hz
        window = max(self.observe_params.derivative_order + 2,
                     int(round(self.observe_params.derivative_window_s / self.dt_frame)) | 1)
        self.gain = res.derivative_gain(window, self.observe_params.derivative_order,
                                        self.dt_frame)
        self.autocorrelation = res.derivative_autocorrelation(
            window, self.observe_params.derivative_order)
        self.span = self.residual_params.window_frames
        self.t = self.session.t
        self.force = self.session.force_n
        self.base_obs = observe(self.session, self.d, (0.0, 0.0), self.observe_params, roles)
        self.sines = fit_sines(self.t, self.base_obs.alpha1, self.base_obs.alpha2, self.force,
                               self.params)
        self.valid = self._valid_frames(self.base_obs)
        self._cache: dict[tuple[float, float], Prepared] = {}

    def _valid_frames(self, obs: Observation) -> np.ndarray:
        ok = np.ones(len(obs.t), bool)
        for arr in (obs.alpha1, obs.alpha2, obs.u, obs.v, obs.omega, obs.theta, self.force):
            ok &= np.isfinite(arr)
        ok &= np.abs(np.nan_to_num(obs.u)) >= self.params.min_speed_mps
        edge = self.params.max_time_offset_s  # room to shift the force channel either way
        ok &= (obs.t >= obs.t[0] + edge) & (obs.t <= obs.t[-1] - edge)
        return ok

    # ---- residuals at one offset -------------------------------------------------------------
    def prepare(self, offset=(0.0, 0.0)) -> Prepared:
        key = (float(offset[0]), float(offset[1]))
        if key in self._cache:
            return self._cache[key]
        if len(self._cache) > 64:
            self._cache.clear()
        obs = self.base_obs if key == (0.0, 0.0) else observe(
            self.session, self.d, key, self.observe_params, self.roles)
        ok = self.valid
        a1, a2 = np.where(ok, obs.alpha1, 0.0), np.where(ok, obs.alpha2, 0.0)
        # u is the board-x velocity of all three points (the joints share the centre's u).
        u = np.where(ok, np.nanmean(np.stack([obs.u, *self._joint_u(obs, key)]), axis=0), 0.0)
        a, b, _, _ = no_slip_coefficients(a1, a2, 0.0 * a1, 0.0 * a2, self.d)
        kin = Kinematics(u=u, theta=np.where(ok, obs.theta, 0.0), alpha1=a1, alpha2=a2, a=a, b=b,
                         board=self.board)
        windows = res.work_windows(ok, self.span, self.dt_frame)
        m, inertia = self.board.mass_kg, self.board.inertia_kgm2
        m_eff = m * (1 + a * a) + inertia * b * b
        energy = 0.5 * m_eff * u * u
        # Noise model (linearized): u from the centre marker, alpha_i from toe marker i.
        sigma_u = self.sigma_marker * self.gain / math.sqrt(3.0)
        sec1, sec2 = 1 / np.cos(a1) ** 2, 1 / np.cos(a2) ** 2
        speed1 = np.maximum(np.abs(u) * np.sqrt(sec1), 1e-9)
        speed2 = np.maximum(np.abs(u) * np.sqrt(sec2), 1e-9)
        sig_a1, sig_a2 = sigma_u / speed1, sigma_u / speed2
        de1 = u * u * (m * a * 0.5 * sec1 + inertia * b * 0.5 * sec1 / self.d)
        de2 = u * u * (m * a * 0.5 * sec2 - inertia * b * 0.5 * sec2 / self.d)
        eps = self.residual_params.model_relative_error
        ok_force = np.isfinite(self.force)
        f_smooth = np.interp(self.t, self.t[ok_force], self.force[ok_force])
        model_error = eps * (np.abs(windows.difference(energy))
                             + windows.integrate(np.abs(a * f_smooth * u)))
        # Power's sensitivity to each source (T is unknown here; the force term dominates).
        sources = [(m_eff * u * sigma_u, a * f_smooth * sigma_u),
                   (de1 * sig_a1, 0.5 * sec1 * f_smooth * u * sig_a1),
                   (de2 * sig_a2, 0.5 * sec2 * f_smooth * u * sig_a2)]
        whiten = res.work_covariance(windows, sources, self.autocorrelation, a * u,
                                     self.sigma_force, model_error).whiten
        columns = {n: whiten(windows.integrate(unit_generalized_forces(n, kin) * u))
                   for names in LINEAR_PARAMETERS.values() for n in names if n != 'm_w_kg'}
        # Wheel spin inertia: its work over a window is minus the change of the spin energy, so
        # it needs no du/dt (the same reason the work residual uses E and not m_eff du/dt).
        columns['m_w_kg'] = whiten(-windows.difference(WheelInertia(1.0).energy(kin)))
        # Kinematic samples one derivative window apart: their noise is independent.
        samples = np.flatnonzero(ok)[::len(self.autocorrelation)]
        ev, ew = res.kinematic_residual(obs.v[samples], obs.omega[samples], obs.u[samples],
                                        a[samples], b[samples], self.d)
        sigma_omega = self.sigma_marker / (math.sqrt(2.0) * self.d) * self.gain
        sv, sw = res.kinematic_sigma(obs.u[samples], a[samples], a1[samples], a2[samples],
                                     b[samples], self.d, sigma_u * math.sqrt(3.0),
                                     sig_a1[samples], sig_a2[samples], sigma_omega, eps)
        prep = Prepared(key, obs, kin, windows, whiten(windows.difference(energy)), columns,
                        whiten, np.concatenate([ev / sv, ew / sw]), self._smoothed_rates(kin))
        self._cache[key] = prep
        return prep

    def _smoothed_rates(self, kin: Kinematics) -> dict[str, np.ndarray]:
        """du/dt, da/dt, db/dt with the generalized-force residual's smoothing (0 where not
        valid or not differentiable): what the lateral wheel forces need."""
        rp = self.residual_params
        smooth = ObserveParams(rp.force_residual_window_s, rp.force_residual_order,
                               self.observe_params.min_speed_mps)
        masked = [np.where(self.valid, x, np.nan) for x in (kin.u, kin.alpha1, kin.alpha2)]
        du, da1, da2 = (derivative(x, self.dt_frame, smooth) for x in masked)
        _, _, da, db = no_slip_coefficients(kin.alpha1, kin.alpha2, da1, da2, self.d)
        return {n: np.nan_to_num(np.where(self.valid, x, 0.0))
                for n, x in (('du', du), ('da', da), ('db', db), ('dalpha1', da1),
                             ('dalpha2', da2))}

    def slip_column(self, prep: Prepared, torque_amplitude: float, dt: float,
                    name: str = 'compliance_rad_per_N') -> np.ndarray:
        """Whitened work of a slip effect per unit of its compliance ``name``
        (:data:`SLIP_POWER`): ``-integral sum |s_i| N_i^2 dt`` (J per rad/N) for
        ``cornering_compliance``, ``-integral sum N_i^2 dt`` (J per m/(N s)) for
        ``lateral_creep``; the lateral forces with ``T = T_A sin(...)``."""
        kin, t = prep.kin, self.t
        ok = np.isfinite(self.force)
        f_true = np.interp(t + dt, t[ok], self.force[ok])
        torque = torque_amplitude * self.torque_shape(t + dt)
        rates = replace(kin)
        rates.du, rates.da, rates.db = prep.rates['du'], prep.rates['da'], prep.rates['db']
        rates.dalpha1, rates.dalpha2 = prep.rates['dalpha1'], prep.rates['dalpha2']
        rates.force, rates.torque = f_true, torque
        power = np.where(self.valid, SLIP_POWER[name](rates), 0.0)
        return prep.whiten(-prep.windows.integrate(power))

    def _joint_u(self, obs: Observation, offset) -> list[np.ndarray]:
        """Board-x velocity of each caster joint (toe marker minus the rotated offset), m/s."""
        c, s = np.cos(obs.theta), np.sin(obs.theta)
        shift = np.stack([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]], -1)
        out = []
        for role in self.roles[1:]:
            vel = derivative(self.session.marker(role)[:, :2] - shift, self.dt_frame,
                             self.observe_params)
            out.append(vel[:, 0] * c + vel[:, 1] * s)
        return out

    def torque_shape(self, t) -> np.ndarray:
        """``T / T_A`` at times ``t``: the force's sinusoid, times the release envelope if the
        inputs were released (:class:`~skate_ros.core.board.inputs.ReleasedSineInputs`)."""
        s = self.sines.inputs
        g, _ = s.envelope(t)
        return np.sin(2 * np.pi * s.f_hz * np.asarray(t) + s.phiF_rad) * g

    def force_and_torque_columns(self, prep: Prepared, dt: float):
        """Whitened ``integral a F_true u dt`` and ``integral b sin(w (t + dt) + phi_F) u dt``.

        The recorded force is the true one delayed by ``dt`` (``F_true(t) = F_rec(t + dt)``);
        the torque shares the true force's phase (Ito's assumption).
        """
        kin, t = prep.kin, self.t
        ok = np.isfinite(self.force)
        f_true = np.interp(t + dt, t[ok], self.force[ok])
        shape = self.torque_shape(t + dt)
        w = prep.windows
        return (prep.whiten(w.integrate(kin.a * f_true * kin.u)),
                prep.whiten(w.integrate(kin.b * shape * kin.u)))

    def _work(self, prep: Prepared, lin_names, lin_values, dt: float,
              slips: dict | None = None) -> np.ndarray:
        force_col, torque_col = self.force_and_torque_columns(prep, dt)
        r = prep.delta_energy - force_col
        for name, value in zip(lin_names, lin_values):
            r = r - value * (torque_col if name == 'T_A_Nm' else prep.columns[name])
        for name, value in (slips or {}).items():
            if value:
                r = r - value * self.slip_column(prep, lin_values[0], dt, name)
        return r

    def _linear_solve(self, prep: Prepared, lin_names, dt: float, extra=()):
        """Bounded linear least squares of the work residual; ``extra`` are optional
        nonnegative columns appended (their coefficients last)."""
        force_col, torque_col = self.force_and_torque_columns(prep, dt)
        cols = [torque_col if n == 'T_A_Nm' else prep.columns[n] for n in lin_names]
        lower = [0.0 if n in NONNEGATIVE else -np.inf for n in lin_names]
        cols, lower = cols + list(extra), lower + [0.0] * len(extra)
        # columns scaled to unit norm (the slip columns are ~1e4 times the others; bounds at 0
        # and inf are scale-free), the solution scaled back
        design = np.stack(cols, 1)
        norm = np.linalg.norm(design, axis=0)
        norm = np.where(norm > 0.0, norm, 1.0)
        sol = lsq_linear(design / norm, prep.delta_energy - force_col, bounds=(lower, np.inf))
        return sol.x / norm, float(sol.cost * 2.0)

    # ---- the fit ---------------------------------------------------------------------------
    def fit(self, kinds=()) -> ModelFit:
        """Fit ``T_A`` and the parameters of ``kinds`` jointly; see the module docstring."""
        unknown = [k for k in kinds if k not in EFFECT_TYPES]
        if unknown:
            raise ParameterError(f'unknown effect kind(s) {unknown}; known: {CANDIDATE_KINDS}')
        lin_names, nonlin_names = parameter_names(kinds)
        p = self.params
        offset = (0.0, 0.0)
        if 'marker_offset' in kinds:
            sol = least_squares(lambda o: self.prepare(tuple(o)).kinematic, np.zeros(2),
                                bounds=(-p.max_marker_offset_m, p.max_marker_offset_m),
                                diff_step=1e-4)
            offset = (float(sol.x[0]), float(sol.x[1]))
        prep = self.prepare(offset)
        dt = 0.0
        if 'force_time_offset' in kinds:
            grid = np.arange(-p.max_time_offset_s, p.max_time_offset_s + 1e-12,
                             p.time_offset_grid_s)
            costs = [self._linear_solve(prep, lin_names, g)[1] for g in grid]
            dt = float(grid[int(np.argmin(costs))])
        lin0, _ = self._linear_solve(prep, lin_names, dt)
        slip_names = [n for n in nonlin_names if n in SLIP_POWER]
        slip0 = {}
        if slip_names:
            # seed: the slip columns at the no-slip T_A, solved jointly with the linear parameters
            both, _ = self._linear_solve(prep, lin_names, dt, [
                self.slip_column(prep, lin0[0], dt, n) for n in slip_names])
            lin0 = both[:len(lin_names)]
            slip0 = dict(zip(slip_names, map(float, both[len(lin_names):])))

        def unpack(x):
            lin = x[:len(lin_names)]
            nl = dict(zip(nonlin_names, x[len(lin_names):]))
            return (lin, nl.get('dt_s', 0.0), (nl.get('offset_x_m', 0.0), nl.get('offset_y_m', 0.0)),
                    {n: nl[n] for n in slip_names})

        def fun(x):
            lin, dt_x, off, slips = unpack(x)
            pr = self.prepare(off)
            return np.concatenate([self._work(pr, lin_names, lin, dt_x, slips), pr.kinematic])

        bound = {'dt_s': (-p.max_time_offset_s, p.max_time_offset_s),
                 'offset_x_m': (-p.max_marker_offset_m, p.max_marker_offset_m),
                 'offset_y_m': (-p.max_marker_offset_m, p.max_marker_offset_m),
                 'compliance_rad_per_N': (0.0, p.max_cornering_compliance_rad_per_n),
                 'k_creep_m_per_Ns': (0.0, p.max_lateral_creep_m_per_ns),
                 'tau_s': (0.0, p.max_contact_lag_s)}
        start = {'dt_s': dt, 'offset_x_m': offset[0], 'offset_y_m': offset[1], **slip0}
        x0 = np.concatenate([lin0, [start[n] for n in nonlin_names]])
        lower = ([0.0 if n in NONNEGATIVE else -np.inf for n in lin_names]
                 + [bound[n][0] for n in nonlin_names])
        upper = [np.inf] * len(lin_names) + [bound[n][1] for n in nonlin_names]
        x0 = np.clip(x0, lower, upper)
        if nonlin_names:
            sol = least_squares(fun, x0, bounds=(lower, upper), x_scale='jac', diff_step=1e-4)
            # The covariance needs the plain Jacobian: least_squares' own is scaled by the
            # distance to the bounds (Coleman-Li), which zeroes the column of a parameter at its
            # bound and would report it as known exactly.
            x, jac = sol.x, _forward_jacobian(fun, sol.x, sol.fun, lower, upper)
        else:
            x = x0
            _, torque_col = self.force_and_torque_columns(prep, 0.0)
            jac = -np.stack([torque_col if n == 'T_A_Nm' else prep.columns[n] for n in lin_names], 1)
            jac = np.vstack([jac, np.zeros((len(prep.kinematic), len(lin_names)))])
        r = fun(x)
        names = lin_names + nonlin_names
        dof = max(1, len(r) - len(names))
        cov = np.linalg.pinv(jac.T @ jac) * float(r @ r) / dof
        lin, dt_x, off, slips = unpack(x)
        pr = self.prepare(off)
        values = dict(zip(names, map(float, x)))
        sigma = {n: float(math.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(names)}
        return ModelFit(tuple(kinds), values, sigma, cov, names,
                        self._work(pr, lin_names, lin, dt_x, slips), pr.kinematic, self.board)

    def force_residual(self, fit: ModelFit) -> np.ndarray:
        """The generalized-force residual of ``fit`` at every frame (NaN where unusable), N."""
        off = (fit.values.get('offset_x_m', 0.0), fit.values.get('offset_y_m', 0.0))
        prep = self.prepare(off)
        rp = self.residual_params
        smooth = ObserveParams(rp.force_residual_window_s, rp.force_residual_order,
                               self.observe_params.min_speed_mps)
        kin = prep.kin
        u = np.where(self.valid, kin.u, np.nan)
        du = derivative(u, self.dt_frame, smooth)
        a1 = np.where(self.valid, kin.alpha1, np.nan)
        a2 = np.where(self.valid, kin.alpha2, np.nan)
        da1, da2 = derivative(a1, self.dt_frame, smooth), derivative(a2, self.dt_frame, smooth)
        _, _, da, db = no_slip_coefficients(kin.alpha1, kin.alpha2, da1, da2, self.d)
        dt = fit.values.get('dt_s', 0.0)
        ok = np.isfinite(self.force)
        f_true = np.interp(self.t + dt, self.t[ok], self.force[ok])
        torque = fit.values['T_A_Nm'] * self.torque_shape(self.t + dt)
        rates = replace(kin)
        rates.du, rates.dalpha1, rates.dalpha2 = du, da1, da2  # for inertial effects
        rates.da, rates.db, rates.force, rates.torque = da, db, f_true, torque  # lateral forces
        q_model = CasterBoard(self.board, fit.effects()).q_extra(rates)
        out = res.generalized_force_residual(u, du, kin.a, kin.b, da, db, f_true, torque,
                                             q_model, self.board)
        return np.where(self.valid, out, np.nan)

    def initial_speed(self, i0: int) -> float:
        u = self.base_obs.u
        finite = np.flatnonzero(np.isfinite(u[i0:]))
        return float(u[i0 + finite[0]]) if len(finite) else 0.0
