"""Shared by the archive tests: the sessions of :mod:`archive.sessions`, and one 2-worker
Dask LocalCluster for the whole module (worker start-up costs seconds)."""
from __future__ import annotations

import logging
from pathlib import Path

import pytest

from archive.sessions import make_archive


@pytest.fixture(scope='module')
def archive_dir(tmp_path_factory) -> Path:
    return make_archive(tmp_path_factory.mktemp('archive'))


@pytest.fixture(scope='module')
def cluster():
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as lc, \
            Client(lc) as client:
        yield lc, client
