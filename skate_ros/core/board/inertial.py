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
                                          WheelInertia)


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
        out[3] = (out[3] * m_eff + q_vel) / (m_eff + m_add)
        if self.slip:
            # The lateral forces depend on du/dt; evaluated with the du/dt without slip (the
            # slip's own share of du/dt changes N_i by O(1/C_alpha): second order in the power).
            _, _, da, db = no_slip_coefficients(inp.alpha1, inp.alpha2, inp.dalpha1,
                                                inp.dalpha2, self.board.half_wheelbase_m)
            kin.du, kin.da, kin.db = out[3], da, db
            kin.dalpha1, kin.dalpha2 = inp.dalpha1, inp.dalpha2
            kin.force, kin.torque = inp.force, inp.torque
            q_slip = sum(e.generalized_force(kin, self.creep_min_speed_mps)
                         if isinstance(e, LateralCreep) else e.generalized_force(kin)
                         for e in self.slip)
            out[3] += q_slip / (m_eff + m_add)
        return out
