"""In CI (``CI=true``) a test skipped for a missing dependency fails instead.

``pytest.importorskip`` and "is not installed" skips keep a partial developer install usable,
but in CI they would turn a broken install into a green run. Loaded by test/conftest.py.
"""
from __future__ import annotations

import os
import re

import pytest

# importorskip's own wording, and the project's "X is not installed" skips
DEPENDENCY_SKIP = re.compile(r"could not import|No module named|is not installed")


def strict() -> bool:
    return os.environ.get('CI', '').strip().lower() in ('true', '1', 'yes')


def _reason(report) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def _fail_if_dependency_skip(report) -> None:
    if report.skipped and strict() and not hasattr(report, 'wasxfail'):
        reason = _reason(report)
        if DEPENDENCY_SKIP.search(reason):
            report.outcome = 'failed'
            report.longrepr = f'CI=true: a missing dependency is a failure, not a skip: {reason}'


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _fail_if_dependency_skip(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _fail_if_dependency_skip(outcome.get_result())
