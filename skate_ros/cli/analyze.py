"""``skate-ros analyze INPUT``: find the residual, trace it to a missing effect, add it, report.

Reads a C3D, CSV or MCAP session (skate_ros.formats), runs :mod:`skate_ros.core.identification.analysis` and
prints the summary; :func:`analyze_file` returns the JSON dict (for callers that run many
sessions); ``--json OUT`` writes the result in the JSON contract of docs/ANALYSIS.md,
``--report DIR`` the figures (Ito's Figs. 11-13 before/after, residual spectra) and summary.md.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable

from skate_ros.core.errors import DataError
from .jsonout import write_json

HELP = 'residual analysis of a session: missing effects, error before and after'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('input', help='session file (.c3d, .csv or .mcap / rosbag2 directory)')
    parser.add_argument('--json', metavar='OUT', help='write the result as JSON to OUT')
    parser.add_argument('--report', metavar='DIR', help='write PNG figures and summary.md here')
    parser.add_argument('--config', default='analysis.yaml',
                        help='analysis parameters (ros__parameters YAML; default: shipped)')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')


def load_session(path: str):
    """The session in ``path`` through skate_ros.formats (imported here: it is optional)."""
    if not Path(path).exists():
        raise DataError(f'{path}: no such file or directory')
    try:
        from ..formats import read_session
    except ImportError as exc:
        raise DataError(f'cannot read {path}: the session readers are not available ({exc})')
    return read_session(path)


def analyze_path(path: str, config: str = 'analysis.yaml',
                 progress: Callable[[str], None] | None = None):
    """The :class:`~skate_ros.core.identification.analysis.AnalysisResult` of the session in
    ``path``.

    Raises:
        DataError: the file cannot be read or the session cannot be analysed.
        ParameterError: a bad value in ``config``.
    """
    from skate_ros.core.identification.analysis import analyze_session

    say = progress or (lambda _msg: None)
    session = load_session(path)
    say(f'{path}: {len(session)} frames at {session.rate_hz:g} Hz')
    return analyze_session(session, config=config, progress=say)


def analyze_file(path: str, config: str = 'analysis.yaml',
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The analysis JSON dict (the ``--json`` contract of docs/ANALYSIS.md) of the session in
    ``path``; ``progress`` receives one line per stage.

    Raises:
        DataError: the file cannot be read or the session cannot be analysed.
        ParameterError: a bad value in ``config``.
    """
    return analyze_path(path, config, progress).to_json()


def run(args: argparse.Namespace) -> int:
    from skate_ros.core.identification.analysis import summary_lines

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f'analyze: {msg}', file=sys.stderr, flush=True)

    result = analyze_path(args.input, args.config, progress)
    for line in summary_lines(result):
        print(line)
    if args.json:
        write_json(args.json, result.to_json(), indent=2)
        progress(f'wrote {args.json}')
    if args.report:
        from .report import write_report
        for path in write_report(result, args.report, source=args.input):
            progress(f'wrote {path}')
    return 0
