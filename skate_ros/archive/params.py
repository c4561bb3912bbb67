"""The archive's parameters (config/archive.yaml)."""
from __future__ import annotations

from dataclasses import dataclass, field

from skate_ros.core.errors import ParameterError
from skate_ros.core.params import from_mapping, load_ros_parameters, section_from_config, spec

ARCHIVE_CONFIG = 'archive.yaml'
KNOWN_JOBS = ('analyze', 'fit', 'warn-eval')


@dataclass(frozen=True)
class ArchiveParams:
    workers: int = field(metadata=spec('', 'int>=0', '0 = one LocalCluster worker per core'))
    threads_per_worker: int = field(metadata=spec('', 'int>0'))
    dashboard_address: str = field(metadata=spec('', 'any', "'' = no dashboard"))
    jobs: str = field(metadata=spec('', 'any', 'comma-separated default jobs'))
    compact_interval_s: float = field(metadata=spec('s', 'positive'))
    stale_tmp_s: float = field(metadata=spec('s', 'positive'))
    analysis_config: str = field(metadata=spec('', 'any'))
    estimator_config: str = field(metadata=spec('', 'any'))
    progress_interval_s: float = field(metadata=spec('s', 'positive'))
    connect_timeout_s: float = field(metadata=spec('s', 'positive'))

    def validate(self, where: str) -> None:
        parse_jobs(self.jobs, where)

    @classmethod
    def from_config(cls, path: str = ARCHIVE_CONFIG, **overrides) -> 'ArchiveParams':
        raw = {k: v for k, v in load_ros_parameters(path).items() if k != 'report'}
        return from_mapping(cls, {**raw, **overrides}, str(path))


@dataclass(frozen=True)
class ReportParams:
    figure_width_in: float = field(metadata=spec('in', 'positive'))
    row_height_in: float = field(metadata=spec('in', 'positive'))
    min_height_in: float = field(metadata=spec('in', 'positive'))
    dpi: int = field(metadata=spec('', 'int>0'))

    @classmethod
    def from_config(cls, path: str = ARCHIVE_CONFIG, **overrides) -> 'ReportParams':
        return section_from_config(cls, path, 'report', overrides)


def parse_jobs(text: str, where: str = '--jobs') -> tuple[str, ...]:
    """``'analyze,fit'`` -> ``('analyze', 'fit')``, in the given order, each once.

    Raises:
        ParameterError: an empty list or a job name not in :data:`KNOWN_JOBS`.
    """
    names = [n.strip() for n in str(text).split(',') if n.strip()]
    unknown = [n for n in names if n not in KNOWN_JOBS]
    if unknown or not names:
        raise ParameterError(f'{where}: unknown job(s) {unknown or [text]}; '
                             f'known: {", ".join(KNOWN_JOBS)}')
    return tuple(dict.fromkeys(names))
