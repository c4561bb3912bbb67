"""Figures and summary of ``skate-ros analyze --report DIR`` (the only matplotlib user).

Writes ``travel.png``, ``lateral.png``, ``orientation.png`` (measured vs. the model before and
after, as Ito's Figs. 11-13), ``spectra.png`` (generalized-force residual spectra before and
after) and ``summary.md``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from skate_ros.core.identification.analysis import AnalysisResult, summary_lines
from skate_ros.core.params import load_ros_parameters
from skate_ros.core.identification.residual import spectrum


def _figure(params):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(params['figure_width_in'], params['figure_height_in']))
    return plt, fig, ax


def write_report(result: AnalysisResult, directory: str | Path, source: str = '',
                 config: str = 'analysis.yaml') -> list[Path]:
    """Write the figures and summary.md into ``directory``; returns the paths written."""
    params = load_ros_parameters(config)['report']
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    idf = result.identifier
    obs = idf.base_obs
    t = obs.t
    written = []
    panels = (('travel', 'travelled distance x [m]', obs.x, 0),
              ('lateral', 'lateral deviation y [m]', obs.y, 1),
              ('orientation', 'board orientation theta [rad]', obs.theta, 2))
    for name, label, measured, index in panels:
        plt, fig, ax = _figure(params)
        ax.plot(t, measured, 'k-', lw=1.5, label='measured')
        ax.plot(t, result.before.sim[index], 'C0--', lw=1, label='model before')
        if result.after.fit.kinds:
            # a residual still structured: the effects are the candidates' best try, not findings
            status = 'PARTIAL, residual structured: ' if result.unexplained else ''
            ax.plot(t, result.after.sim[index], 'C3-', lw=1,
                    label=f'model after ({status}+' + ', '.join(result.after.fit.kinds) + ')')
        ax.set_xlabel('time [s]')
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / f'{name}.png'
        fig.savefig(path, dpi=params['dpi'])
        plt.close(fig)
        written.append(path)

    plt, fig, ax = _figure(params)
    seg = idf.residual_params.spectrum_segment_s
    for rep, style, label in ((result.before, 'C0-', 'before'), (result.after, 'C3-', 'after')):
        finite = np.isfinite(rep.force_residual)
        if finite.sum() < 16:
            continue
        freq, psd = spectrum(rep.force_residual, idf.session.rate_hz, seg)
        ax.semilogy(freq, psd, style, lw=1, label=label)
    f0 = idf.sines.inputs.f_hz
    for harmonic in (1, 2, 3):
        ax.axvline(harmonic * f0, color='0.7', lw=0.8, ls=':')
    ax.set_xlabel('frequency [Hz] (dotted: stride harmonics)')
    ax.set_ylabel('generalized-force residual PSD [N^2/Hz]')
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / 'spectra.png'
    fig.savefig(path, dpi=params['dpi'])
    plt.close(fig)
    written.append(path)

    s = idf.sines.inputs
    lines = [f'# Residual analysis{": " + source if source else ""}', '',
             f'- frames: {len(t)} at {idf.session.rate_hz:g} Hz; d = {idf.d:.4f} m; '
             f'marker noise {idf.sigma_marker * 1e3:.2f} mm; force noise {idf.sigma_force:.2f} N',
             f'- stride frequency {s.f_hz:.3f} Hz; T_A before {result.before.torque_nm:.3f} N m, '
             f'after {result.after.torque_nm:.3f} N m', '']
    lines += [f'- {line}' for line in summary_lines(result)]
    lines += ['', '| round | step | candidate | score | local LR | LR (whole session) | p | '
              'significant | outcome |', '|---|---|---|---|---|---|---|---|---|']
    for r in result.rounds:
        for kind, sc in r['candidates'].items():
            lr = f'{sc["lr"]:.1f}' if sc.get('fitted', True) else 'not fitted'
            score = f'{sc["score"]:.1f}' if 'score' in sc else '-'
            local = f'{sc["local_lr"]:.1f}' if 'local_lr' in sc else '-'
            outcome = ('added' if r.get('added') == kind else
                       'removed' if r.get('removed') == kind else '')
            lines.append(f'| {r["round"]} | {r["step"]} | {kind} | {score} | {local} | {lr} | '
                         f'{sc["p_value"]:.2g} | {sc["significant"]} | {outcome} |')
    lines += ['', 'Figures: travel.png, lateral.png, orientation.png, spectra.png', '']
    path = out / 'summary.md'
    path.write_text('\n'.join(lines))
    written.append(path)
    return written
