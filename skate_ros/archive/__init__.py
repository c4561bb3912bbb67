"""A lab's archive of sessions through analyze, fit and warn-eval on Dask, into one table.

Plain Python (no rclpy). It sits beside :mod:`skate_ros.cli`: its jobs call the functions
behind the subcommands. Modules: :mod:`.discover` (which sessions), :mod:`.session_info`
(content hash, metadata, code version), :mod:`.jobs` (the per-session Dask task),
:mod:`.table` (the Parquet/CSV results table, safe for concurrent runs), :mod:`.runner` (a run
on a Dask client), :mod:`.progress`, :mod:`.report` (forest plots and the Markdown page).
"""
from .discover import find_sessions
from .jobs import JOBS, run_session
from .params import KNOWN_JOBS, ArchiveParams, ReportParams, parse_jobs
from .runner import RunSummary, run_archive
from .session_info import code_version, content_hash
from .table import ResultsTable

__all__ = ['find_sessions', 'JOBS', 'run_session', 'KNOWN_JOBS', 'ArchiveParams',
           'ReportParams', 'parse_jobs', 'RunSummary', 'run_archive', 'code_version',
           'content_hash', 'ResultsTable']
