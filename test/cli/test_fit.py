"""skate-ros fit on real files: a simulated session written as C3D, CSV and MCAP, fitted
through the CLI (--json) and compared with the truth within the fit's own reported sigmas."""
from __future__ import annotations

import json
import math

import pytest

from skate_ros.cli.fit import TABLE_KEYS
from skate_ros.cli.main import main
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.formats import write_session

# |error| <= N_SIGMA * reported sigma per key: two-sided normal tail 6e-5 at 4 sigma, so the
# 24 comparisons below (8 keys x 3 formats) fail by chance with probability < 2e-3.
N_SIGMA = 4.0


@pytest.fixture(scope='module')
def sim():
    return simulate_session(RiderParams.from_config(trial=5, duration_s=8.0))


def _fit(path, capsys) -> dict:
    capsys.readouterr()
    assert main(['fit', str(path), '--json']) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize('name', ['session.c3d', 'session.csv', 'session.mcap'])
def test_fit_of_a_written_session_matches_the_truth_within_its_sigmas(sim, tmp_path, capsys,
                                                                     name):
    path = tmp_path / name
    write_session(sim.session, path)
    out = _fit(path, capsys)
    truth = sim.inputs.table_row()
    assert set(TABLE_KEYS) <= set(out) and {'sigma', 'history'} <= set(out)
    assert out['history'] and out['history'][-1]['status'] == 'ok'
    for key in TABLE_KEYS:
        err = out[key] - truth[key]
        if key.startswith('phi'):
            err = (err + 180.0) % 360.0 - 180.0
        sigma = out['sigma'][key]
        assert math.isfinite(sigma) and sigma > 0, key
        assert abs(err) <= N_SIGMA * sigma, (name, key, out[key], truth[key], sigma)


def test_the_three_formats_give_the_same_fit(sim, tmp_path, capsys):
    fits = []
    for name in ('s.c3d', 's.csv', 's.mcap'):
        write_session(sim.session, tmp_path / name)
        fits.append(_fit(tmp_path / name, capsys))
    for key in TABLE_KEYS:
        # the formats differ only by storage rounding (C3D float32: ~0.2 um at 3 m, 1e-3 of
        # the 0.5 mm marker noise), so the fits agree to a small fraction of their sigma
        spread = max(f[key] for f in fits) - min(f[key] for f in fits)
        assert spread <= 0.05 * fits[0]['sigma'][key], (key, [f[key] for f in fits])


def test_fit_json_of_a_wandering_rider_reports_relative_phases_and_variability(capsys):
    capsys.readouterr()
    assert main(['fit', '--trial', '5', '--duration', '7', '--rider', 'strong', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    # no fit describes this rider's window: the row says so, and it is not called valid
    assert out['status'] == 'nonstationary' and out['fit_valid'] is False
    assert set(out['relative_phases']) == {'phi2_minus_phi1_deg', 'phiF_minus_phi1_deg'}
    nominal = {'phi2_minus_phi1_deg': 19.0 + 15.2, 'phiF_minus_phi1_deg': -5.1 + 15.2}
    for key, (value, sigma) in out['relative_phases'].items():
        # the wander is common to the inputs: the trial's relative phases (config/ito_board.yaml),
        # within 4 of their sigma; a sigma that says a few degrees at most
        assert 0 < sigma < 5.0 and abs(value - nominal[key]) <= 4.0 * sigma, (key, value, sigma)
    assert set(out['variability']) == {'f_hz', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm',
                                       'phi2_minus_phi1_deg', 'phiF_minus_phi1_deg'}
    # 7 s hold three whole 2-s windows: every spread defined, none negative
    assert all(v is not None and v >= 0 for v in out['variability'].values())
    assert all(out['sigma'][k] > 0 for k in TABLE_KEYS)
