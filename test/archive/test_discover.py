"""Which sessions an archive holds, the content hash, the job list and the command's refusals;
and the archive package stays free of ROS."""
from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

from archive.sessions import BAD, SESSIONS
from skate_ros.archive import content_hash, find_sessions, parse_jobs
from skate_ros.cli.main import main
from skate_ros.core.errors import DataError, ParameterError

PACKAGE = Path(__file__).resolve().parents[2] / 'skate_ros' / 'archive'


def _rel(paths, root):
    return sorted(p.relative_to(root).as_posix() for p in paths)


def test_a_folder_gives_its_files_and_bags_not_what_lies_inside_a_bag(archive_dir):
    assert _rel(find_sessions(str(archive_dir)), archive_dir) == sorted([*SESSIONS, BAD])


def test_globs_files_and_exclusions(archive_dir, tmp_path):
    assert _rel(find_sessions(str(archive_dir / '**' / '*.c3d')), archive_dir) == \
        sorted(n for n in [*SESSIONS, BAD] if n.endswith('.c3d'))
    assert _rel(find_sessions(str(archive_dir / 'rider_*' / 'bag*')), archive_dir) == \
        ['rider_a/bag4', 'rider_b/bag8']
    # a results table inside the archive is not a session when it is the run's --out
    out = archive_dir / 'rider_a' / 'results'
    out.mkdir()
    try:
        (out / 'results.csv').write_text('file,job\n')
        assert len(find_sessions(str(archive_dir), exclude=[out])) == len(SESSIONS) + 1
        assert 'rider_a/results/results.csv' in _rel(find_sessions(str(archive_dir)),
                                                     archive_dir)
    finally:
        shutil.rmtree(out)
    # a file named directly counts whatever its extension (its row says why it cannot be read)
    odd = tmp_path / 'notes.txt'
    odd.write_text('x')
    assert find_sessions(str(odd)) == [odd]
    with pytest.raises(DataError, match='no sessions'):
        find_sessions(str(tmp_path / 'nothing*'))


def test_a_bag_keeps_its_hash_when_renamed_and_changes_with_a_byte(archive_dir, tmp_path):
    bag = tmp_path / 'renamed'
    shutil.copytree(archive_dir / 'rider_a' / 'bag4', bag)
    digest, size = content_hash(archive_dir / 'rider_a' / 'bag4')
    assert content_hash(bag) == (digest, size)
    assert size == sum(f.stat().st_size for f in bag.iterdir())
    mcap = next(bag.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2] ^= 0x01
    mcap.write_bytes(bytes(data))
    assert content_hash(bag)[0] != digest


def test_jobs_are_parsed_by_name():
    assert parse_jobs('fit, analyze,fit') == ('fit', 'analyze')
    with pytest.raises(ParameterError, match="unknown job.*'fitt'"):
        parse_jobs('analyze,fitt')
    with pytest.raises(ParameterError):
        parse_jobs(' , ')


def test_the_command_refuses_bad_arguments_with_a_clear_error(archive_dir, tmp_path, capsys):
    assert main(['archive', str(archive_dir), '--out', str(tmp_path), '--jobs', 'nope']) == 2
    assert "unknown job(s) ['nope']" in capsys.readouterr().err
    table_file = tmp_path / 'table.parquet'
    table_file.write_bytes(b'')
    assert main(['archive', str(archive_dir), '--out', str(table_file)]) == 2
    assert 'must be a directory' in capsys.readouterr().err
    assert main(['archive', str(tmp_path / 'empty*'), '--out', str(tmp_path / 'r')]) == 2
    assert 'no sessions' in capsys.readouterr().err
    # a scheduler that is not there: refused within the configured connect timeout
    config = tmp_path / 'archive.yaml'
    shipped = (Path(__file__).resolve().parents[2] / 'config' / 'archive.yaml').read_text()
    config.write_text(shipped.replace('connect_timeout_s: 30.0', 'connect_timeout_s: 2.0'))
    assert main(['archive', str(archive_dir / 'rider_a' / 's1.c3d'), '--out',
                 str(tmp_path / 'r'), '--scheduler', 'tcp://127.0.0.1:9', '--config',
                 str(config)]) == 2
    assert 'cannot reach the Dask scheduler at tcp://127.0.0.1:9' in capsys.readouterr().err
    # a scheduler with no worker: refused after the same timeout, not waited on for ever
    from distributed import LocalCluster
    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as empty:
        assert main(['archive', str(archive_dir / 'rider_a' / 's1.c3d'), '--out',
                     str(tmp_path / 'r'), '--scheduler', empty.scheduler_address, '--config',
                     str(config)]) == 2
    assert 'has no worker after 2 s' in capsys.readouterr().err


def test_the_archive_package_does_not_import_ros():
    ros = {'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs'}
    for path in PACKAGE.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ''] if isinstance(node, ast.ImportFrom) else []
            assert not {n.split('.')[0] for n in names} & ros, (path, names)
