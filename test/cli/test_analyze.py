"""``skate-ros analyze``: the JSON file, the importable per-session function, bad input."""
from __future__ import annotations

import json

import pytest

from skate_ros.cli.analyze import analyze_file
from skate_ros.cli.main import main
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.errors import DataError
from skate_ros.formats import write_session


def test_json_file_is_the_dict_analyze_file_returns(tmp_path, capsys):
    session = simulate_session(RiderParams.from_config(trial=3, duration_s=2.0, seed=8)).session
    path = tmp_path / 'clean.c3d'
    write_session(session, path)
    out = tmp_path / 'out.json'
    assert main(['analyze', str(path), '--json', str(out)]) == 0
    written = json.loads(out.read_text())
    assert written == json.loads(json.dumps(analyze_file(str(path))))
    assert written['effects'] == [] and written['unexplained'] is False
    assert 'detectable' in written and 'floor' in written and written['ambiguous'] == []
    err = capsys.readouterr().err
    assert 'analyze: whole-session fit of the model before' in err  # progress on stderr


def test_missing_file_is_a_clear_error(tmp_path, capsys):
    missing = tmp_path / 'nothing.c3d'
    with pytest.raises(DataError, match='no such file'):
        analyze_file(str(missing))
    assert main(['analyze', str(missing)]) != 0
    assert 'ERROR:' in capsys.readouterr().err
