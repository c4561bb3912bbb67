"""``--report DIR``: the archive across sessions, as PNG forest plots and one Markdown page.

- ``effect_<kind>_<parameter>.png``: each effect analyze found, its parameter with 1-sigma per
  session (sessions in date order), the inverse-variance weighted mean and the chi-square of
  the sessions about it (is the parameter one property across sessions, or does it move?);
- ``table1.png``: Ito's Table 1 row per session from ``fit``, one panel per parameter;
- ``report.md``: those figures, the Table 1 row per session, the sessions analyze leaves
  unexplained (residual still structured), and every failed session with its error.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .params import ReportParams

TABLE1_KEYS = ('f_hz', 'phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm')


@dataclass
class Estimate:
    session: str
    date: str
    value: float
    sigma: float


@dataclass
class Consensus:
    """Inverse-variance weighted mean of the sessions with a finite sigma, and their scatter."""

    mean: float
    sigma: float
    chi2: float
    dof: int

    @property
    def p_value(self) -> float:
        return float(stats.chi2.sf(self.chi2, self.dof)) if self.dof > 0 else math.nan


def consensus(estimates: list[Estimate]) -> Consensus | None:
    use = [e for e in estimates if math.isfinite(e.value) and math.isfinite(e.sigma)
           and e.sigma > 0]
    if not use:
        return None
    x = np.array([e.value for e in use])
    w = 1.0 / np.array([e.sigma for e in use]) ** 2
    mean = float(np.sum(w * x) / np.sum(w))                  # sum(w x) / sum(w)
    return Consensus(mean, float(1.0 / math.sqrt(np.sum(w))),  # 1 / sqrt(sum(w))
                     float(np.sum(w * (x - mean) ** 2)), len(use) - 1)


def _latest(rows: list[dict[str, Any]], job: str) -> dict[str, dict[str, Any]]:
    """file -> its most recently finished row of ``job``."""
    out: dict[str, dict[str, Any]] = {}
    for row in rows:
        if row.get('job') != job:
            continue
        old = out.get(row['file'])
        if old is None or (row.get('finished_at') or '') >= (old.get('finished_at') or ''):
            out[row['file']] = row
    return out


def _result(row: dict[str, Any]) -> dict[str, Any]:
    text = row.get(f"{row['job']}.json")
    try:
        return json.loads(text) if text else {}
    except (TypeError, ValueError):
        return {}


def _names(files: list[str]) -> dict[str, str]:
    """Each file as a path relative to the files' common folder (short labels for plots)."""
    if not files:
        return {}
    root = os.path.commonpath(files) if len(files) > 1 else os.path.dirname(files[0])
    if root in files:   # one file, or one file is the common path: use its folder
        root = os.path.dirname(root)
    return {f: os.path.relpath(f, root) for f in files}


def _number(value: Any) -> float:
    """``value`` as a float; NaN when it is missing or not a number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return math.nan
    return float(value)


def _fmt(value: Any, sigma: Any = None) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    text = f'{value:.4g}' if isinstance(value, (int, float)) else str(value)
    if isinstance(sigma, (int, float)) and math.isfinite(sigma):
        text += f' ± {sigma:.2g}'
    return text


def _count(n: int) -> str:
    return f'{n} session' + ('' if n == 1 else 's')


def _md(text: Any) -> str:
    return str(text).replace('|', '\\|').replace('\n', ' ')


def effect_estimates(rows: list[dict[str, Any]], names: dict[str, str]
                     ) -> dict[tuple[str, str], list[Estimate]]:
    """(effect kind, parameter) -> one estimate per session whose analyze found it. A list
    parameter (a marker offset's [x, y]) gives one entry per component, ``name[i]``."""
    out: dict[tuple[str, str], list[Estimate]] = {}
    for file, row in _latest(rows, 'analyze').items():
        if row.get('status') != 'ok':
            continue
        for effect in _result(row).get('effects') or []:
            kind = effect.get('kind', '?')
            sigmas = effect.get('uncertainty') or {}
            for name, value in (effect.get('parameters') or {}).items():
                sigma = sigmas.get(name)
                values = value if isinstance(value, list) else [value]
                sig = sigma if isinstance(sigma, list) else [sigma] * len(values)
                for i, (v, s) in enumerate(zip(values, sig)):
                    if math.isnan(_number(v)):
                        continue   # not a number (a newer key of another kind): not plotted
                    key = (kind, f'{name}[{i}]' if isinstance(value, list) else name)
                    out.setdefault(key, []).append(Estimate(
                        names[file], str(row.get('date') or ''), _number(v), _number(s)))
    for estimates in out.values():
        estimates.sort(key=lambda e: (e.date, e.session))
    return out


def _forest(ax, estimates: list[Estimate], label: str) -> Consensus | None:
    y = np.arange(len(estimates))[::-1]
    x = np.array([e.value for e in estimates])
    s = np.array([e.sigma if math.isfinite(e.sigma) else 0.0 for e in estimates])
    shown = np.isfinite(x)   # an unresolved value (inf) is in the page's table, not the plot
    ax.errorbar(x[shown], y[shown], xerr=s[shown], fmt='o', ms=4, capsize=2, color='C0')
    cons = consensus(estimates)
    if cons is not None:
        ax.axvline(cons.mean, color='C3', lw=1)
        ax.axvspan(cons.mean - cons.sigma, cons.mean + cons.sigma, color='C3', alpha=0.2, lw=0)
    ax.set_yticks(y, [e.session for e in estimates], fontsize=7)
    ax.set_xlabel(label)
    ax.grid(axis='x', alpha=0.3)
    return cons


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def write_report(rows: list[dict[str, Any]], directory: str | Path,
                 params: ReportParams | None = None) -> list[Path]:
    """Write the figures and ``report.md`` for the table ``rows``; returns the paths written."""
    params = params or ReportParams.from_config()
    plt = _pyplot()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    names = _names(sorted({r['file'] for r in rows if r.get('file')}))
    written: list[Path] = []

    def height(n: int) -> float:
        return max(params.min_height_in, 1.0 + params.row_height_in * n)

    lines = ['# Archive report', '',
             f'{_count(len(names))}; parameters with 1-sigma as analyze and fit report them. '
             'Weighted mean: inverse-variance over the sessions with a finite sigma; '
             'chi2 / dof about it (p small: the parameter differs between sessions).', '']

    lines += ['## Effects found', '']
    effects = effect_estimates(rows, names)
    if not effects:
        lines += ['No session has an effect beyond the reduced model.', '']
    for (kind, name), estimates in sorted(effects.items()):
        fig, ax = plt.subplots(figsize=(params.figure_width_in, height(len(estimates))))
        cons = _forest(ax, estimates, f'{kind}: {name}')
        ax.set_title(f'{kind}: {name} ({_count(len(estimates))})', fontsize=9)
        fig.tight_layout()
        path = out / f'effect_{kind}_{name.replace("[", "_").replace("]", "")}.png'
        fig.savefig(path, dpi=params.dpi)
        plt.close(fig)
        written.append(path)
        summary = (f'weighted mean {_fmt(cons.mean, cons.sigma)}, chi2/dof '
                   f'{cons.chi2:.3g}/{cons.dof}, p {_fmt(cons.p_value)}') if cons else \
            'no finite sigma'
        lines += [f'### {kind}: {name}', '',
                  f'Found in {_count(len(estimates))}; {summary}.', '',
                  f'![{kind} {name}]({path.name})', '',
                  '| session | date | value ± 1 sigma |', '| --- | --- | --- |']
        lines += [f'| {_md(e.session)} | {e.date[:19]} | {_fmt(e.value, e.sigma)} |'
                  for e in estimates]
        lines.append('')

    fits = {f: r for f, r in _latest(rows, 'fit').items() if r.get('status') == 'ok'}
    lines += ['## Table 1 row per session (fit)', '']
    if fits:
        ordered = sorted(fits.items(), key=lambda kv: (str(kv[1].get('date')), names[kv[0]]))
        per_key = {k: [] for k in TABLE1_KEYS}
        for file, row in ordered:
            res = _result(row)
            value, sigma = res.get('row') or {}, res.get('sigma') or {}
            for k in TABLE1_KEYS:
                v, s = value.get(k), sigma.get(k)
                per_key[k].append(Estimate(names[file], str(row.get('date') or ''),
                                           _number(v), _number(s)))
        fig, axes = plt.subplots(2, 4, figsize=(2 * params.figure_width_in,
                                                2 * height(len(ordered))), sharey=True)
        for ax, key in zip(axes.flat, TABLE1_KEYS):
            _forest(ax, per_key[key], key)
        fig.tight_layout()
        path = out / 'table1.png'
        fig.savefig(path, dpi=params.dpi)
        plt.close(fig)
        written.append(path)
        lines += [f'![Table 1 row per session]({path.name})', '',
                  '| session | date | ' + ' | '.join(TABLE1_KEYS) + ' |',
                  '| --- | --- |' + ' --- |' * len(TABLE1_KEYS)]
        for i, (file, row) in enumerate(ordered):
            cells = [_fmt(per_key[k][i].value, per_key[k][i].sigma) for k in TABLE1_KEYS]
            lines.append(f'| {_md(names[file])} | {str(row.get("date"))[:19]} | '
                         + ' | '.join(cells) + ' |')
        means = [consensus(per_key[k]) for k in TABLE1_KEYS]
        lines.append('| **weighted mean** | | ' + ' | '.join(
            _fmt(c.mean, c.sigma) if c else '-' for c in means) + ' |')
        lines.append('| chi2 / dof (p) | | ' + ' | '.join(
            f'{c.chi2:.3g} / {c.dof} ({_fmt(c.p_value)})' if c else '-' for c in means) + ' |')
        lines.append('')
        # what a rider who is not a metronome still has: the row's status (ok: a valid fit;
        # nonstationary: the window's online estimate), the relative phases (deg, 1-sigma)
        lines += ['| session | row status | phi2 - phi1 deg | phiF - phi1 deg |',
                  '| --- | --- | --- | --- |']
        for file, row in ordered:
            res = _result(row)
            rel = res.get('relative_phases') or {}
            cells = [_fmt(*(rel.get(k) or [None, None])[:2])
                     for k in ('phi2_minus_phi1_deg', 'phiF_minus_phi1_deg')]
            lines.append(f'| {_md(names[file])} | {res.get("status", "-")} | '
                         + ' | '.join(cells) + ' |')
        lines.append('')
    else:
        lines += ['No session has a fit result.', '']

    analyses = {f: r for f, r in _latest(rows, 'analyze').items() if r.get('status') == 'ok'}
    lines += ['## Unexplained sessions (analyze)', '']
    unexplained = []
    for file, row in sorted(analyses.items(), key=lambda kv: names[kv[0]]):
        res = _result(row)
        if res.get('unexplained'):
            unexplained.append((file, res))
    lines.append(f'{len(unexplained)} of {len(analyses)} analysed sessions keep a structured '
                 'residual that no candidate effect explains.')
    lines.append('')
    if unexplained:
        lines += ['| session | effects found | white before / after | ambiguous |',
                  '| --- | --- | --- | --- |']
        for file, res in unexplained:
            kinds = ', '.join(e.get('kind', '?') for e in res.get('effects') or []) or 'none'
            white = f"{res.get('residual_white_before', '-')} / " \
                    f"{res.get('residual_white_after', '-')}"
            lines.append(f'| {_md(names[file])} | {kinds} | {white} | '
                         f'{_md(res.get("ambiguous", "-"))} |')
        lines.append('')

    jobs = sorted({r.get('job') for r in rows if r.get('job')})
    failed = sorted((r for job in jobs for r in _latest(rows, job).values()
                     if r.get('status') != 'ok'),
                    key=lambda r: (names.get(r['file'], r['file']), r['job']))
    lines += ['## Failed', '']
    if failed:
        lines += ['| session | job | error |', '| --- | --- | --- |']
        lines += [f"| {_md(names.get(r['file'], r['file']))} | {r['job']} | "
                  f"{_md(r.get('error_class'))}: {_md(r.get('error_message'))} |" for r in failed]
    else:
        lines.append('None.')
    lines.append('')
    page = out / 'report.md'
    page.write_text('\n'.join(lines))
    written.append(page)
    return written
