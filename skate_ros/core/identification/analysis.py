"""The residual loop: residual -> missing effect -> augmented model, on one session.

The decision is the likelihood of the raw markers and force over the whole session
(:mod:`skate_ros.core.identification.likelihood`):

1. Fit Ito's model (sinusoidal inputs, ``T_A``, initial state) to the raw data by output error:
   the *before* model.
2. Each round, every candidate effect outside the model is scored twice: by the local regression
   of :mod:`skate_ros.core.identification.identify` (the pre-screen, which also seeds the
   parameters) and by Rao's score test of the whole-session likelihood at the current model.
   The ``full_fit_candidates`` best by either are fitted jointly with the model to the raw data;
   each gets a likelihood-ratio test at ``significance_level / n_candidates`` (Bonferroni) with
   both noise variances profiled out; the significant ones are iterated to convergence and
   tested again (their ranking compares likelihoods). The significant candidate of largest penalised ratio
   ``LR - 2 k`` joins the model; candidates within ``distinguishable_lr`` of it are reported as
   ``ambiguous`` with their likelihood ratio. The loop ends when no candidate is significant.
   Then the backward check: every effect of the final model is dropped in turn, the model
   without it refitted and the likelihood ratio tested at the level at which that effect would
   be added to it; the weakest that fails is removed (an early effect that later ones have
   displaced), and the check repeats on the smaller model until every effect earns its place.
3. Whiteness: Ljung-Box on each channel's output-error residual (six marker coordinates, the
   force), before and after. A residual still structured after the loop is ``unexplained``, and
   its effects are then ``partial`` (:mod:`skate_ros.core.identification.findings`), not findings.
4. For every candidate, the smallest magnitude the session could have detected (50 % power at
   the test's level) from the Fisher information at the final model (``detectable``), and the
   errors of the final model on noise alone (``floor``, a parametric bootstrap).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy import stats

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.board.observe import ObserveParams
from skate_ros.core.identification import likelihood as lk
from skate_ros.core.identification import residual as res
from skate_ros.core.identification.findings import FOUND, PARTIAL, PlausibleRanges
from skate_ros.core.identification.input_fit import fit_sines
from skate_ros.core.identification.identify import (ANALYSIS_CONFIG, CANDIDATE_KINDS,
                                                    IdentifyParams, Identifier, ModelFit,
                                                    ResidualParams)
from skate_ros.core.interfaces import Session
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

Progress = Callable[[str], None]


@dataclass(frozen=True)
class SelectionParams:
    significance_level: float = field(metadata=spec('', 'positive'))
    whiteness_level: float = field(metadata=spec('', 'positive'))
    distinguishable_lr: float = field(metadata=spec('', 'nonnegative'))
    max_rounds: int = field(metadata=spec('', 'int>0'))
    full_fit_candidates: int = field(metadata=spec('', 'int>0'))
    max_iterations: int = field(metadata=spec('', 'int>0'))
    give_up_factor: float = field(metadata=spec('', 'positive'))
    floor_replicates: int = field(metadata=spec('', 'int>=0'))
    detection_power: float = field(metadata=spec('', 'positive'))

    def validate(self, where: str) -> None:
        from skate_ros.core.errors import ParameterError
        for name in ('significance_level', 'whiteness_level', 'detection_power'):
            if getattr(self, name) >= 1.0:
                raise ParameterError(f'{where}: {name} must be below 1')

    @classmethod
    def from_config(cls, path: str = ANALYSIS_CONFIG, **overrides) -> 'SelectionParams':
        raw = {**load_ros_parameters(path)['selection'], **overrides}
        return from_mapping(cls, raw, f'{path}: selection')


@dataclass
class ModelReport:
    """One model's whole-session fit, errors and residual tests.

    ``fit`` carries the fitted values in the local regression's names and units (T_A_Nm, c_v,
    g_x_N, ...), with the whole-session fit's covariance; ``output`` is that fit itself.
    """

    fit: ModelFit
    output: lk.OutputFit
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
    rounds: list[dict[str, Any]]
    ambiguous: list[dict[str, Any]]
    identifier: Identifier
    detectable: dict[str, dict[str, float]] = field(default_factory=dict)
    floor: dict[str, float] = field(default_factory=dict)
    plausible: PlausibleRanges | None = None

    @property
    def not_distinguishable(self) -> list[list[str]]:
        return [list(a['kinds']) for a in self.ambiguous]

    @property
    def effects(self) -> list[dict[str, Any]]:
        """Each effect of the final model: ``status`` partial when the residual stays
        structured; ``implausible`` the parameters outside their physical range (with it)."""
        out = []
        for kind in self.after.fit.kinds:
            params, sigma = self.after.fit.effect_parameters(kind)
            out.append({'kind': kind, 'parameters': params, 'uncertainty': sigma,
                        'status': PARTIAL if self.unexplained else FOUND,
                        'implausible': self.plausible.outside(params) if self.plausible else {}})
        return out

    def to_json(self) -> dict[str, Any]:
        return {'effects': self.effects, 'error_before': dict(self.before.errors),
                'error_after': dict(self.after.errors),
                'residual_white_before': bool(self.before.white),
                'residual_white_after': bool(self.after.white),
                'unexplained': bool(self.unexplained),
                'detectable': {k: dict(v) for k, v in self.detectable.items()},
                'floor': dict(self.floor),
                'ambiguous': [dict(a) for a in self.ambiguous],
                'rounds': [_plain(r) for r in self.rounds]}


def _plain(value):
    """``value`` with numpy scalars and tuples made JSON types."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return value


def session_data(idf: Identifier) -> lk.SessionData:
    """The raw markers and force of ``idf``'s session, for the whole-session likelihood."""
    g = idf.session
    markers = np.stack([g.marker(r)[:, :2] for r in idf.roles], axis=1)
    complete = np.isfinite(markers).all(axis=(1, 2))
    if not complete.any():
        from skate_ros.core.errors import DataError
        raise DataError('no frame shows all three markers: no initial state for the fit')
    start = int(np.argmax(complete))
    released = math.isfinite(idf.sines.inputs.release_s)
    return lk.SessionData(idf.t, markers, idf.force, start, idf.board, idf.sigma_marker,
                          idf.sigma_force, released, idf.params.lateral_creep_min_speed_mps)


def initial_values(idf: Identifier, data: lk.SessionData, local: ModelFit) -> dict[str, float]:
    """Starting point of the whole-session fit: the sinusoid fit, the local regression's T_A and
    effect parameters, the pose at the first complete frame, the speed there."""
    s = idf.sines.inputs
    off = (local.values.get('offset_x_m', 0.0), local.values.get('offset_y_m', 0.0))
    if off != (0.0, 0.0):  # the wheel angles read with the fitted toe offset
        obs = idf.prepare(off).obs
        s = fit_sines(idf.t, obs.alpha1, obs.alpha2, idf.force, idf.params).inputs
    x0 = {n: float(getattr(s, n)) for n in lk.INPUT_NAMES}
    if data.released:
        x0.update(release_s=float(s.release_s), ramp_s=float(s.ramp_s))
    c = data.markers[data.start]
    gap = c[1] - c[2]
    x0.update(x0_m=float(c[0, 0]), y0_m=float(c[0, 1]),
              theta0_rad=float(math.atan2(gap[1], gap[0])),
              u0_mps=float(idf.initial_speed(data.start)))
    x0.update({n: float(v) for n, v in local.values.items()})
    return x0


def as_model_fit(out: lk.OutputFit, board: BoardParams) -> ModelFit:
    """The whole-session fit in the local regression's record (names, effect parameters)."""
    return ModelFit(out.kinds, out.values, out.sigma, out.cov, out.names, np.zeros(0),
                    np.zeros(0), board)


def whiteness(out: lk.OutputFit, lags: int) -> dict[str, res.LjungBox]:
    """Ljung-Box on each measured channel's output-error residual."""
    return {name: res.ljung_box(r, lags) for name, r in out.residual_series().items()}


def _report(idf: Identifier, out: lk.OutputFit, sel: SelectionParams) -> ModelReport:
    fit = as_model_fit(out, idf.board)
    errors = out.errors()
    force_residual = idf.force_residual(fit)
    finite = force_residual[np.isfinite(force_residual)]
    errors['force_residual_rms_N'] = float(np.sqrt(np.mean(finite ** 2))) if len(finite) else 0.0
    tests = whiteness(out, idf.residual_params.ljung_box_lags)
    white = all(t.p_value > sel.whiteness_level / len(tests) for t in tests.values())
    sim = (out.state[:, 0], out.state[:, 1], out.state[:, 2])
    return ModelReport(fit, out, fit.values['T_A_Nm'], fit.values['u0_mps'], sim, errors, tests,
                       force_residual, white)


class WholeSession:
    """Whole-session fits of one session, cached by their set of effects, each seeded by the
    local regression of the same model (its T_A and effect parameters)."""

    def __init__(self, idf: Identifier, sel: SelectionParams, say: Progress):
        self.idf, self.sel, self.say = idf, sel, say
        self.data = session_data(idf)
        self.local: dict[frozenset, ModelFit] = {}
        self.fits: dict[frozenset, lk.OutputFit] = {}

    def polish(self, fit: lk.OutputFit, give_up=None) -> lk.OutputFit:
        """``fit`` iterated on to convergence (a model that becomes the null of the next
        round: an unconverged null would inflate every candidate's likelihood ratio), or until
        ``give_up`` (:func:`~skate_ros.core.identification.likelihood.fit_output_error`)."""
        if fit.converged:
            return fit
        out = lk.fit_output_error(self.data, fit.kinds, fit.values, 4 * self.sel.max_iterations,
                                  give_up=give_up)
        self.fits[frozenset(fit.kinds)] = out
        return out

    def local_fit(self, kinds) -> ModelFit:
        key = frozenset(kinds)
        if key not in self.local:
            self.local[key] = self.idf.fit(tuple(kinds))
        return self.local[key]

    def __call__(self, kinds, start: lk.OutputFit | None = None) -> lk.OutputFit:
        """The fit of ``kinds``. Seeds: ``start`` (a smaller model's optimum) with the added
        effects' parameters from the local regression (and T_A moved by the change they make
        to the local regression's T_A), and the sinusoid fit with the local
        regression's T_A and effects (first when ``start`` is the model without effects, whose
        inputs absorbed what the effect does); the second seed runs only if the first ends
        below ``start``, and the better fit is kept."""
        key = frozenset(kinds)
        if key not in self.fits:
            local = self.local_fit(kinds)
            fresh = initial_values(self.idf, self.data, local)
            seeds = [fresh]
            if start is not None:
                near = dict(fresh)
                near.update(start.values)
                # T_A's mean propulsion is collinear with a constant force along the travel (a
                # Coulomb resistance, a slope along it), so the smaller model's T_A has taken
                # up what the added effect does: it is moved by the change that fitting the
                # effect jointly makes to the local regression's T_A
                near['T_A_Nm'] += (local.values['T_A_Nm']
                                   - self.local_fit(start.kinds).values['T_A_Nm'])
                seeds = [fresh, near] if not start.kinds else [near, fresh]
            fit = None
            for x0 in seeds:
                trial = lk.fit_output_error(self.data, tuple(kinds), x0, self.sel.max_iterations)
                if fit is None or trial.log_likelihood() > fit.log_likelihood():
                    fit = trial
                if start is None or fit.log_likelihood() >= start.log_likelihood():
                    break
            self.fits[key] = fit
        return self.fits[key]


def select_effects(ws: WholeSession, sel: SelectionParams):
    """The loop of the module docstring. Returns (final fit, rounds, ambiguous)."""
    say = ws.say
    current = ws.polish(ws(()))
    rounds, ambiguous = [], []
    for round_no in range(1, sel.max_rounds + 1):
        remaining = [k for k in CANDIDATE_KINDS if k not in current.kinds]
        if not remaining:
            break
        level = sel.significance_level / len(remaining)
        null_local = ws.local_fit(current.kinds)
        local_lr = {}
        for kind in remaining:
            say(f'round {round_no}: pre-screen {kind}')
            trial = ws.local_fit(current.kinds + (kind,))
            local_lr[kind] = max(0.0, 2.0 * (trial.log_likelihood() - null_local.log_likelihood()))
        score = lk.score_tests(current, remaining).statistic
        k = sel.full_fit_candidates
        by_score = sorted(remaining, key=lambda c: -score[c])[:k]
        by_local = sorted(remaining, key=lambda c: -local_lr[c])[:k]
        chosen = list(dict.fromkeys(by_score + by_local))
        scores = {}
        for kind in remaining:
            entry = {'score': float(score[kind]), 'local_lr': float(local_lr[kind]),
                     'lr': 0.0, 'p_value': 1.0, 'significant': False, 'fitted': False}
            if kind in chosen:
                say(f'round {round_no}: whole-session fit with {kind}')
                alt = ws(current.kinds + (kind,), current)
                lr = lk.likelihood_ratio(current, alt)
                dk = len(lk.kind_names(kind))
                p = float(stats.chi2.sf(lr, dk))
                entry.update(lr=float(lr), p_value=p, significant=bool(p < level),
                             fitted=True, penalised=float(lr - 2 * dk))
            scores[kind] = entry
        # the choice compares likelihoods: an unconverged fit understates its candidate's LR by
        # however far its optimiser stopped short, so the significant candidates are iterated
        # to convergence before they are ranked (rank_significant)
        rank_significant(ws, current, scores, level, round_no)
        record = {'step': 'forward', 'round': round_no, 'level': level, 'candidates': scores,
                  'added': None}
        rounds.append(record)
        significant = [c for c, e in scores.items() if e['significant']]
        if not significant:
            say(f'round {round_no}: no candidate is significant (level {level:.2g})')
            break
        best = max(significant, key=lambda c: scores[c]['penalised'])
        record['added'] = best
        for other in significant:
            gap = scores[best]['penalised'] - scores[other]['penalised']
            if other != best and gap < sel.distinguishable_lr:
                ambiguous.append({'kinds': [best, other], 'lr': float(gap),
                                  'likelihood_ratio': float(math.exp(0.5 * gap))})
                say(f'round {round_no}: {best} not distinguishable from {other} '
                    f'(penalised LR {gap:.1f} apart)')
        say(f'round {round_no}: adding {best} (LR {scores[best]["lr"]:.1f}, '
            f'p {scores[best]["p_value"]:.2g})')
        current = ws(current.kinds + (best,), current)
    current = backward_check(ws, current, sel, rounds)
    kept = set(current.kinds)
    ambiguous = [a for a in ambiguous if a['kinds'][0] in kept]
    return current, rounds, ambiguous


def rank_significant(ws: WholeSession, current: lk.OutputFit, scores: dict[str, dict],
                     level: float, round_no: int) -> None:
    """Iterate ``scores``' significant candidates to convergence, best penalised LR first, and
    update their entries. Only the best and those within ``distinguishable_lr`` of it matter
    to the choice: a candidate stops iterating (``converged`` false in its entry, its LR where
    it stopped) once its penalised LR plus ``give_up_factor`` times the gain a Gauss-Newton
    step would still make (:func:`~skate_ros.core.identification.likelihood.remaining_gain`)
    stays below the best's less ``distinguishable_lr``. (Iterating lowers the fit's cost at
    the fixed noise weights; its LR, with both variances profiled, can also fall.)"""
    sel, null_ll = ws.sel, current.log_likelihood()
    order = sorted((c for c, e in scores.items() if e['significant']),
                   key=lambda c: -scores[c]['penalised'])
    best = -math.inf
    for kind in order:
        dk = len(lk.kind_names(kind))

        def hopeless(ll: float, remaining: float, dk: int = dk) -> bool:
            reach = 2.0 * (ll - null_ll) - 2 * dk + sel.give_up_factor * remaining
            return reach < best - sel.distinguishable_lr

        ws.say(f'round {round_no}: whole-session fit with {kind} to convergence')
        alt = ws.polish(ws(current.kinds + (kind,), current), hopeless)
        lr = lk.likelihood_ratio(current, alt)
        p = float(stats.chi2.sf(lr, dk))
        scores[kind].update(lr=float(lr), p_value=p, significant=bool(p < level),
                            penalised=float(lr - 2 * dk), converged=bool(alt.converged))
        if scores[kind]['significant']:
            best = max(best, scores[kind]['penalised'])


def backward_check(ws: WholeSession, current: lk.OutputFit, sel: SelectionParams,
                   rounds: list[dict[str, Any]]) -> lk.OutputFit:
    """Every effect of ``current`` against ``current`` itself: dropped, the rest refitted (to
    convergence, or until the LR is above the critical value by more than the refit could
    still take off it), the likelihood ratio tested at the level at which the effect would be added
    to the smaller model (``significance_level`` over that round's number of candidates). The
    weakest effect that fails is removed and the check repeats; each pass is appended to
    ``rounds`` (step ``backward``). Returns the model in which every effect earns its place."""
    say = ws.say
    while current.kinds:
        level = sel.significance_level / (len(CANDIDATE_KINDS) - len(current.kinds) + 1)
        members = {}
        full_ll = current.log_likelihood()
        for kind in current.kinds:
            dk = len(lk.kind_names(kind))
            critical = float(stats.chi2.isf(level, dk))

            # the smaller model's refit stops (the effect kept) once even give_up_factor times
            # the Gauss-Newton gain it could still make leaves the LR above the critical value
            def kept(ll: float, remaining: float, critical: float = critical) -> bool:
                return 2.0 * (full_ll - ll) - sel.give_up_factor * remaining > critical

            say(f'backward: whole-session fit without {kind}')
            reduced = ws.polish(ws(tuple(k for k in current.kinds if k != kind), current), kept)
            lr = lk.likelihood_ratio(reduced, current)
            p = float(stats.chi2.sf(lr, dk))
            members[kind] = {'lr': float(lr), 'p_value': p, 'significant': bool(p < level),
                             'penalised': float(lr - 2 * dk)}
        weakest = min(members, key=lambda c: (members[c]['significant'], -members[c]['p_value'],
                                              members[c]['penalised']))
        removed = None if members[weakest]['significant'] else weakest
        rounds.append({'step': 'backward', 'round': len(rounds) + 1, 'level': level,
                       'candidates': members, 'removed': removed})
        if removed is None:
            break
        say(f'backward: removing {removed} (LR {members[removed]["lr"]:.1f} against the model '
            f'with it, p {members[removed]["p_value"]:.2g}, level {level:.2g})')
        current = ws.polish(ws(tuple(k for k in current.kinds if k != removed), current))
    return current


def detectable_effects(final: lk.OutputFit, sel: SelectionParams) -> dict[str, dict[str, float]]:
    """Per candidate, the smallest magnitude detected with ``detection_power`` at the first
    round's level, from the Fisher information at ``final`` (members: their own block)."""
    level = sel.significance_level / len(CANDIDATE_KINDS)
    outside = [k for k in CANDIDATE_KINDS if k not in final.kinds]
    info = dict(lk.score_tests(final, outside).information) if outside else {}
    for kind in final.kinds:
        idx = [final.names.index(n) for n in lk.kind_names(kind)]
        info[kind] = np.linalg.pinv(final.cov[np.ix_(idx, idx)])
    return {k: lk.detectable(k, info[k], level, final.data.board, sel.detection_power)
            for k in CANDIDATE_KINDS}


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
    plausible = PlausibleRanges.from_config(config)
    idf = Identifier(session, board, IdentifyParams.from_config(config),
                     ResidualParams.from_config(config), observe_params)
    s = idf.sines.inputs
    say(f'inputs: f = {s.f_hz:.3f} Hz, d = {idf.d:.4f} m, marker noise '
        f'{idf.sigma_marker * 1e3:.2f} mm, force noise {idf.sigma_force:.2f} N')
    ws = WholeSession(idf, sel, say)
    say('whole-session fit of the model before')
    base = ws.polish(ws(()))
    before = _report(idf, base, sel)
    final, rounds, ambiguous = select_effects(ws, sel)
    after = _report(idf, final, sel) if final.kinds else before
    say('detectable magnitudes (Fisher information at the final model)')
    detect = detectable_effects(final, sel)
    floor: dict[str, float] = {}
    if sel.floor_replicates:
        say(f'floor: {sel.floor_replicates} sessions of noise alone (parametric bootstrap)')
        floor = lk.bootstrap_floor(final, sel.floor_replicates)
    unexplained = not after.white
    if unexplained:
        worst = min(after.whiteness.items(), key=lambda kv: kv[1].p_value)
        say(f'residual still structured ({worst[0]}: Ljung-Box p {worst[1].p_value:.2g}) and no '
            'candidate explains it: unexplained')
    return AnalysisResult(before, after, unexplained, rounds, ambiguous, idf, detect, floor,
                          plausible)


def summary_lines(result: AnalysisResult) -> list[str]:
    """A short human-readable account (used by the CLI and the report)."""
    lines = []
    for eff in result.effects:
        parts = []
        for name, value in eff['parameters'].items():
            sigma = eff['uncertainty'][name]
            if isinstance(value, list):
                part = f'{name} = [' + ', '.join(f'{v:.4g} +- {s:.2g}'
                                                 for v, s in zip(value, sigma)) + ']'
            else:
                part = f'{name} = {value:.4g} +- {sigma:.2g}'
            if name in eff['implausible']:
                lo, hi = eff['implausible'][name]
                part += f' (IMPLAUSIBLE: outside {lo:.4g} to {hi:.4g})'
            parts.append(part)
        label = ('partial effect' if eff['status'] == PARTIAL else 'effect')
        lines.append(f'{label} {eff["kind"]}: ' + ', '.join(parts))
    if not result.effects:
        lines.append('no effect found')
    for r in result.rounds:
        if r['step'] == 'backward' and r['removed']:
            e = r['candidates'][r['removed']]
            lines.append(f'removed {r["removed"]} (backward check): LR {e["lr"]:.3g} against the '
                         f'final model, p {e["p_value"]:.2g} above {r["level"]:.2g}')
    for amb in result.ambiguous:
        lines.append(f'not distinguishable on this session: {", ".join(amb["kinds"])} '
                     f'(likelihood ratio {amb["likelihood_ratio"]:.3g})')
    for label, rep in (('before', result.before), ('after', result.after)):
        e = rep.errors
        lines.append(f'error {label}: travel {e["travel_rms_m"]:.4f} m, position '
                     f'{e["position_rms_m"]:.4f} m, yaw {e["yaw_rms_rad"]:.4f} rad, force '
                     f'residual {e["force_residual_rms_N"]:.3f} N; white: {rep.white}')
    if result.floor:
        f = result.floor
        lines.append(f'floor (noise alone): travel {f["travel_rms_m"]:.4f} m, position '
                     f'{f["position_rms_m"]:.4f} m, yaw {f["yaw_rms_rad"]:.4f} rad')
    for kind, sizes in result.detectable.items():
        lines.append(f'detectable {kind}: ' + ', '.join(f'{n} {v:.3g}' for n, v in sizes.items()))
    if result.unexplained:
        lines.append('UNEXPLAINED: the residual is structured and no candidate explains it'
                     + ('; the effects above are partial, not findings' if result.effects
                        else ''))
    return lines
