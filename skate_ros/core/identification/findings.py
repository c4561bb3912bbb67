"""What the effects analyze reports mean: found or partial, and inside a physical range or not.

An effect is ``found`` when the model with it explains the session to white residuals; when the
residual stays structured (``unexplained``) the effects are ``partial``: the best the library's
candidates do with a session they do not describe, not findings. Every fitted value is compared
with the candidate's physical range (config/analysis.yaml, section ``plausible``; the ranges and
their reasons are in docs/ANALYSIS.md), and one outside it is flagged ``implausible``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from skate_ros.core.errors import ParameterError
from skate_ros.core.identification.input_fit import ANALYSIS_CONFIG
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

FOUND, PARTIAL = 'found', 'partial'


def _range(unit: str):
    return field(metadata=spec(unit, 'list:finite'))


@dataclass(frozen=True)
class PlausibleRanges:
    """[low, high] of each reported parameter, in the unit of analyze's JSON (``offset_m``: the
    offset's length; ``angle_rad``: the slope's steepest angle)."""

    c_v: tuple = _range('N s/m')
    f_c: tuple = _range('N')
    c_d: tuple = _range('kg/m')
    angle_rad: tuple = _range('rad')
    c_yaw: tuple = _range('N m s/rad')
    m_w_kg: tuple = _range('kg')
    dt_s: tuple = _range('s')
    offset_m: tuple = _range('m')
    C_alpha_N_per_rad: tuple = _range('N/rad')
    k_creep_m_per_Ns: tuple = _range('m/(N s)')
    tau_s: tuple = _range('s')

    def validate(self, where: str) -> None:
        for f in fields(self):
            pair = getattr(self, f.name)
            if len(pair) != 2 or not pair[0] < pair[1]:
                raise ParameterError(f'{where}: {f.name} must be [low, high] with low < high, '
                                     f'got {list(pair)}')

    @classmethod
    def from_config(cls, path: str = ANALYSIS_CONFIG, **overrides) -> 'PlausibleRanges':
        raw = {**load_ros_parameters(path)['plausible'], **overrides}
        return from_mapping(cls, raw, f'{path}: plausible')

    def outside(self, parameters: dict[str, Any]) -> dict[str, list[float]]:
        """The parameters of one effect whose value lies outside its range, with the range."""
        out = {}
        for name, value in parameters.items():
            pair = getattr(self, name, None)
            if pair is None:       # a direction has no physical range
                continue
            size = math.hypot(*value) if isinstance(value, list) else value
            if not pair[0] <= size <= pair[1]:
                out[name] = [float(pair[0]), float(pair[1])]
        return out
