"""The caster board with inertial and slip effects in its integration.

:class:`InertialCasterBoard` extends :class:`~skate_ros.core.board.caster.CasterBoard` with the
effects whose generalized force depends on ``du/dt`` (wheel spin inertia) or on the lateral wheel
forces (the slip laws of :mod:`skate_ros.core.board.effects`).
"""
from __future__ import annotations

import numpy as np

from skate_ros.core.board.caster import (BoardParams, CasterBoard, effective_mass,
                                         no_slip_coefficients)
from skate_ros.core.board.effects import (ContactLag, CorneringCompliance, LateralCreep,
                                          WheelInertia, lag_kinematics)


class InertialCasterBoard(CasterBoard):
    """:class:`CasterBoard` that also integrates inertial effects (``wheel_inertia``).

    An inertial effect's generalized force contains ``du/dt`` (an added mass), so it cannot be
    evaluated before ``du/dt`` is known: ``m_eff du/dt = ... + Q_rest - m_add du/dt + Q_vel`` is
    solved as ``(m_eff + m_add) du/dt = ... + Q_rest + Q_vel``. Without such effects this is
    exactly :class:`CasterBoard`.
    """

    def __init__(self, board: BoardParams, effects=(), creep_min_speed_mps: float = 0.0):
        effects = tuple(effects)
        self.inertial = tuple(e for e in effects if isinstance(e, WheelInertia))
        self.slip = tuple(e for e in effects if isinstance(e, (CorneringCompliance,
                                                               LateralCreep, ContactLag)))
        self.creep_min_speed_mps = creep_min_speed_mps
        super().__init__(board, [e for e in effects if not isinstance(
            e, (WheelInertia, CorneringCompliance, LateralCreep, ContactLag))])

    def derivative(self, state: np.ndarray, inp) -> np.ndarray:
        out = super().derivative(state, inp)
        if not (self.inertial or self.slip):
            return out
        kin = self.kinematics(state, inp)
        m_eff = effective_mass(self.board, kin.a, kin.b)
        m_add = sum(e.added_mass(kin) for e in self.inertial)
        q_vel = sum(e.velocity_force(kin, inp.dalpha1, inp.dalpha2) for e in self.inertial)
        mass = m_eff + m_add
        out[3] = (out[3] * m_eff + q_vel) / mass
        if self.slip:
            # The lateral forces depend on du/dt; evaluated with the du/dt without slip (the
            # slip's own share of du/dt changes N_i by O(1/C_alpha): second order in the power).
            _, _, da, db = no_slip_coefficients(inp.alpha1, inp.alpha2, inp.dalpha1,
                                                inp.dalpha2, self.board.half_wheelbase_m)
            tau = sum(e.tau_s for e in self.slip if isinstance(e, ContactLag))
            if tau:
                # the contacts' velocity directions lag by tau omega (lag_kinematics): the
                # power balance with v = a' u, omega = b' u; the other effects keep alpha_i
                # (their change is first order in tau times the effect)
                u, M, inertia = state[3], self.board.mass_kg, self.board.inertia_kgm2
                a_l, b_l, da_l, db_l, ma, mb = lag_kinematics(
                    tau, u, inp.alpha1, inp.alpha2, inp.dalpha1, inp.dalpha2, kin.a, kin.b,
                    da, db, self.board.half_wheelbase_m)
                force = (out[3] * mass + (a_l - kin.a) * inp.force + (b_l - kin.b) * inp.torque
                         - M * u * (a_l * da_l - kin.a * da)
                         - inertia * u * (b_l * db_l - kin.b * db))
                mass = mass + M * (a_l * a_l - kin.a * kin.a + ma) + inertia * (
                    b_l * b_l - kin.b * kin.b + mb)
                out[3] = force / mass
                c, s = np.cos(state[2]), np.sin(state[2])
                out[0], out[1], out[2] = u * c - a_l * u * s, u * s + a_l * u * c, b_l * u
            kin.du, kin.da, kin.db = out[3], da, db
            kin.dalpha1, kin.dalpha2 = inp.dalpha1, inp.dalpha2
            kin.force, kin.torque = inp.force, inp.torque
            q_slip = sum(e.generalized_force(kin, self.creep_min_speed_mps)
                         if isinstance(e, LateralCreep) else e.generalized_force(kin)
                         for e in self.slip)
            out[3] += q_slip / mass
        return out
