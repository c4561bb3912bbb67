"""The residual loop: residual -> missing effect -> augmented model, on one session.

1. Fit Ito's model (sinusoidal inputs, ``T_A``) to the session: the *before* model.
2. Each round, add every candidate effect of the library in turn, re-fit all parameters jointly
   and score it by a likelihood-ratio test (each residual channel's variance estimated from the
   data) at ``significance_level / n_candidates`` and by BIC. The best significant candidate
   joins the model; then every member of the model is tried in exchange for every candidate
   outside it, and the exchange that lowers the BIC most is made, until none does (stepwise
   selection: a greedy first choice that a later effect makes redundant is replaced). The loop
   ends when no candidate is significant.
3. The residual channels are tested for whiteness (Ljung-Box) before and after. A residual that
   is still structured when no candidate is significant is reported as ``unexplained``.
4. Both models are simulated forward (Ito's RK4) and compared with the measured pose.

Candidates whose BIC are within ``distinguishable_bic`` of the winner's are reported as not
distinguishable on this session (e.g. viscous, aerodynamic and yaw damping on a session at
almost constant speed).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy import stats

from skate_ros.core.identification import residual as res
from skate_ros.core.board.caster import BoardParams
from skate_ros.core.identification.identify import (ANALYSIS_CONFIG, CANDIDATE_KINDS, IdentifyParams, Identifier, ModelFit,
                       ResidualParams)
from skate_ros.core.interfaces import Session
from skate_ros.core.board.observe import ObserveParams
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

Progress = Callable[[str], None]


@dataclass(frozen=True)
class SelectionParams:
    significance_level: float = field(metadata=spec('', 'positive'))
    whiteness_level: float = field(metadata=spec('', 'positive'))
    distinguishable_bic: float = field(metadata=spec('', 'nonnegative'))
    max_rounds: int = field(metadata=spec('', 'int>0'))

    def validate(self, where: str) -> None:
        from skate_ros.core.errors import ParameterError
        for name in ('significance_level', 'whiteness_level'):
            if getattr(self, name) >= 1.0:
                raise ParameterError(f'{where}: {name} must be below 1')

    @classmethod
    def from_config(cls, path: str = ANALYSIS_CONFIG, **overrides) -> 'SelectionParams':
        raw = {**load_ros_parameters(path)['selection'], **overrides}
        return from_mapping(cls, raw, f'{path}: selection')


@dataclass
class ModelReport:
    """One model's fit, forward simulation, errors and residual tests."""

    fit: ModelFit
    torque_nm: float
    initial_speed_mps: float
    sim: tuple[np.ndarray, np.ndarray, np.ndarray]
    errors: dict[str, float]
    whiteness: dict[str, res.LjungBox]
    force_residual: np.ndarray
    white: bool


@dataclass
class AnalysisResult:
    """What ``analyze`` found. :meth:`to_json` is the command's JSON contract."""

    before: ModelReport
    after: ModelReport
    unexplained: bool
    rounds: list[dict[str, dict[str, float]]]
    not_distinguishable: list[list[str]]
    identifier: Identifier
    swaps: list[dict[str, Any]] = field(default_factory=list)

    @property
    def effects(self) -> list[dict[str, Any]]:
        out = []
        for kind in self.after.fit.kinds:
            params, sigma = self.after.fit.effect_parameters(kind)
            out.append({'kind': kind, 'parameters': params, 'uncertainty': sigma})
        return out

    def to_json(self) -> dict[str, Any]:
        return {'effects': self.effects, 'error_before': dict(self.before.errors),
                'error_after': dict(self.after.errors),
                'residual_white_before': bool(self.before.white),
                'residual_white_after': bool(self.after.white),
                'unexplained': bool(self.unexplained)}


def whiteness(fit: ModelFit, lags: int) -> dict[str, res.LjungBox]:
    """Ljung-Box on each residual series (the kinematic channel's two halves separately)."""
    half = len(fit.kinematic) // 2
    return {'work': res.ljung_box(fit.work, lags),
            'kinematic_v': res.ljung_box(fit.kinematic[:half], lags),
            'kinematic_omega': res.ljung_box(fit.kinematic[half:], lags)}


def _report(idf: Identifier, fit: ModelFit, sel: SelectionParams) -> ModelReport:
    torque, u0 = idf.refine_by_travel(fit)
    sim = idf.simulate(fit, torque, u0)
    obs = idf.base_obs
    errors = res.trajectory_errors(*sim, obs.x, obs.y, obs.theta)
    force_residual = idf.force_residual(fit)
    finite = force_residual[np.isfinite(force_residual)]
    errors['force_residual_rms_N'] = float(np.sqrt(np.mean(finite ** 2))) if len(finite) else 0.0
    tests = whiteness(fit, idf.residual_params.ljung_box_lags)
    white = all(t.p_value > sel.whiteness_level / len(tests) for t in tests.values())
    return ModelReport(fit, torque, u0, sim, errors, tests, force_residual, white)


class _FitCache:
    """Fits by the set of their effects: the exchange passes and the next round re-try many of
    the same models (a fit does not depend on the order of its effects)."""

    def __init__(self, idf: Identifier):
        self.idf, self.fits = idf, {}

    def __call__(self, kinds) -> ModelFit:
        key = frozenset(kinds)
        if key not in self.fits:
            self.fits[key] = self.idf.fit(tuple(kinds))
        return self.fits[key]


def exchange_effects(idf: Identifier, current: ModelFit, say: Progress, swaps: list,
                     max_exchanges: int, fit=None) -> ModelFit:
    """Exchange members of ``current`` for outside candidates while that lowers the BIC
    (each accepted exchange is appended to ``swaps``). Only models of two or more effects:
    with one, round 1 already compared it with every alternative."""
    fit = fit or idf.fit
    for _ in range(max_exchanges):
        if len(current.kinds) < 2:
            return current
        outside = [k for k in CANDIDATE_KINDS if k not in current.kinds]
        best, best_bic, best_pair = None, current.bic(), None
        for i, member in enumerate(current.kinds):
            for kind in outside:
                say(f'exchange: trying {kind} for {member}')
                trial = fit(current.kinds[:i] + current.kinds[i + 1:] + (kind,))
                if trial.bic() < best_bic:
                    best, best_bic, best_pair = trial, trial.bic(), (member, kind)
        if best is None:
            return current
        swaps.append({'out': best_pair[0], 'in': best_pair[1],
                      'delta_bic': float(current.bic() - best_bic)})
        say(f'exchange: {best_pair[1]} replaces {best_pair[0]} '
            f'(dBIC {current.bic() - best_bic:.1f})')
        current = best
    return current


def select_effects(idf: Identifier, sel: SelectionParams, progress: Progress | None = None,
                   swaps: list | None = None):
    """The stepwise loop of the module docstring. Returns (final fit, rounds, ambiguous
    pairs); accepted exchanges are appended to ``swaps`` if given."""
    say = progress or (lambda _msg: None)
    swaps = [] if swaps is None else swaps
    fit = _FitCache(idf)
    current = fit(())
    rounds, ambiguous = [], []
    for round_no in range(1, sel.max_rounds + 1):
        remaining = [k for k in CANDIDATE_KINDS if k not in current.kinds]
        if not remaining:
            break
        level = sel.significance_level / len(remaining)
        scores, fits = {}, {}
        for kind in remaining:
            say(f'round {round_no}: trying {kind}')
            trial = fit(current.kinds + (kind,))
            lr = max(0.0, 2.0 * (trial.log_likelihood() - current.log_likelihood()))
            dk = trial.n_parameters - current.n_parameters
            p = float(stats.chi2.sf(lr, dk))
            dbic = current.bic() - trial.bic()
            scores[kind] = {'lr': lr, 'p_value': p, 'delta_bic': dbic,
                            'significant': bool(p < level and dbic > 0)}
            fits[kind] = trial
        rounds.append(scores)
        significant = [k for k, s in scores.items() if s['significant']]
        if not significant:
            say(f'round {round_no}: no candidate is significant (level {level:.2g})')
            break
        best = max(significant, key=lambda k: scores[k]['delta_bic'])
        close = [k for k in significant if k != best and
                 scores[best]['delta_bic'] - scores[k]['delta_bic'] < sel.distinguishable_bic]
        if close:
            ambiguous.append([best, *close])
            say(f'round {round_no}: {best} not distinguishable from {close} on this session')
        say(f'round {round_no}: adding {best} (LR {scores[best]["lr"]:.1f}, '
            f'p {scores[best]["p_value"]:.2g}, dBIC {scores[best]["delta_bic"]:.1f})')
        current = exchange_effects(idf, fits[best], say, swaps, sel.max_rounds, fit)
    return current, rounds, ambiguous


def analyze_session(session: Session, board: BoardParams | None = None,
                    config: str = ANALYSIS_CONFIG, progress: Progress | None = None,
                    observe_params: ObserveParams | None = None) -> AnalysisResult:
    """Run the whole loop on ``session`` (markers ``board``, ``front``, ``rear`` and F_N).

    Raises:
        DataError: the session cannot be analysed (no force, too short, markers missing).
        ParameterError: a bad value in ``config``.
    """
    say = progress or (lambda _msg: None)
    sel = SelectionParams.from_config(config)
    idf = Identifier(session, board, IdentifyParams.from_config(config),
                     ResidualParams.from_config(config), observe_params)
    s = idf.sines.inputs
    say(f'inputs: f = {s.f_hz:.3f} Hz, d = {idf.d:.4f} m, marker noise '
        f'{idf.sigma_marker * 1e3:.2f} mm, force noise {idf.sigma_force:.2f} N')
    base = idf.fit(())
    say('simulating the model before')
    before = _report(idf, base, sel)
    swaps: list[dict[str, Any]] = []
    final, rounds, ambiguous = select_effects(idf, sel, progress, swaps)
    say('simulating the model after')
    after = _report(idf, final, sel) if final.kinds else before
    unexplained = not after.white
    if unexplained:
        worst = min(after.whiteness.items(), key=lambda kv: kv[1].p_value)
        say(f'residual still structured ({worst[0]}: Ljung-Box p {worst[1].p_value:.2g}) and no '
            'candidate explains it: unexplained')
    return AnalysisResult(before, after, unexplained, rounds, ambiguous, idf, swaps)


def summary_lines(result: AnalysisResult) -> list[str]:
    """A short human-readable account (used by the CLI and the report)."""
    lines = []
    for eff in result.effects:
        parts = []
        for name, value in eff['parameters'].items():
            sigma = eff['uncertainty'][name]
            if isinstance(value, list):
                parts.append(f'{name} = [' + ', '.join(f'{v:.4g} +- {s:.2g}'
                                                         for v, s in zip(value, sigma)) + ']')
            else:
                parts.append(f'{name} = {value:.4g} +- {sigma:.2g}')
        lines.append(f'effect {eff["kind"]}: ' + ', '.join(parts))
    if not result.effects:
        lines.append('no effect found')
    for pair in result.not_distinguishable:
        lines.append(f'not distinguishable on this session: {", ".join(pair)}')
    for swap in result.swaps:
        lines.append(f'exchanged: {swap["in"]} for {swap["out"]} (dBIC {swap["delta_bic"]:.1f})')
    for label, rep in (('before', result.before), ('after', result.after)):
        e = rep.errors
        lines.append(f'error {label}: travel {e["travel_rms_m"]:.4f} m, position '
                     f'{e["position_rms_m"]:.4f} m, yaw {e["yaw_rms_rad"]:.4f} rad, force '
                     f'residual {e["force_residual_rms_N"]:.3f} N; white: {rep.white}')
    if result.unexplained:
        lines.append('UNEXPLAINED: the residual is structured and no candidate explains it')
    return lines
