"""The cross-session report from table rows: forest-plot figures, the weighted mean and its
scatter (checked against a hand computation), list parameters by component, unexplained and
failed sessions, and keys missing from a job's result tolerated."""
from __future__ import annotations

import json
import math

import pytest
from scipy import stats

from skate_ros.archive.report import consensus, Estimate, write_report


def _analyze_row(file, date, result, status='ok', finished='2026-01-02T00:00:00'):
    return {'file': file, 'job': 'analyze', 'status': status, 'date': date,
            'finished_at': finished, 'analyze.json': json.dumps(result) if result else None}


def _effect(kind, params, sigma):
    return {'kind': kind, 'parameters': params, 'uncertainty': sigma}


ROWS = [
    _analyze_row('/lab/day1/a.c3d', '2026-01-01T10:00:00+00:00', {
        'effects': [_effect('rolling_resistance_viscous', {'c_v': 2.0}, {'c_v': 0.1})],
        'unexplained': False}),
    _analyze_row('/lab/day2/b.c3d', '2026-01-02T10:00:00+00:00', {
        'effects': [_effect('rolling_resistance_viscous', {'c_v': 2.4}, {'c_v': 0.2}),
                    _effect('marker_offset', {'offset_m': [0.03, -0.02]},
                            {'offset_m': [0.001, 0.002]})],
        'unexplained': True, 'residual_white_before': False, 'residual_white_after': False,
        'ambiguous': [['aero_drag', 'rolling_resistance_viscous']]}),
    # an older row of the same file: the later one above is the one reported
    _analyze_row('/lab/day2/b.c3d', '2026-01-02T10:00:00+00:00', {
        'effects': [_effect('yaw_damping', {'c_yaw': 9.0}, {'c_yaw': 1.0})]},
        finished='2026-01-01T00:00:00'),
    # a result with keys missing (no uncertainty, no whiteness): tolerated
    _analyze_row('/lab/day3/c.csv', '2026-01-03T10:00:00+00:00', {
        'effects': [_effect('rolling_resistance_viscous', {'c_v': 2.2, 'note': 'fixed'}, {}),
                    # an unresolved stiffness, as analyze reports it: infinite, infinite sigma
                    _effect('cornering_compliance', {'C_alpha_N_per_rad': math.inf},
                            {'C_alpha_N_per_rad': math.inf})]}),
    {'file': '/lab/day3/d.mcap', 'job': 'fit', 'status': 'error', 'date': None,
     'finished_at': '2026-01-02T00:00:00', 'error_class': 'DataError',
     'error_message': 'fit: no frame with the board | front | rear markers all visible'},
    {'file': '/lab/day1/a.c3d', 'job': 'fit', 'status': 'ok', 'date': '2026-01-01T10:00:00',
     'finished_at': '2026-01-02T00:00:00', 'fit.json': json.dumps({
         'row': {'f_hz': 3.1, 'TA_Nm': -3.8}, 'sigma': {'f_hz': 0.001, 'TA_Nm': 0.02},
         'status': 'nonstationary',
         'relative_phases': {'phi2_minus_phi1_deg': [34.2, 0.9],
                             'phiF_minus_phi1_deg': [10.1, 1.2]}})},
]


def test_weighted_mean_and_scatter_match_a_hand_computation():
    est = [Estimate('a', '', 2.0, 0.1), Estimate('b', '', 2.4, 0.2),
           Estimate('c', '', 2.2, math.nan), Estimate('d', '', 9.0, math.inf)]
    cons = consensus(est)
    # weights 100 and 25: mean (200 + 60) / 125, sigma 1 / sqrt(125)
    assert cons.mean == pytest.approx(2.08, rel=1e-12)
    assert cons.sigma == pytest.approx(1 / math.sqrt(125), rel=1e-12)
    chi2 = 100 * 0.08 ** 2 + 25 * 0.32 ** 2
    assert cons.chi2 == pytest.approx(chi2, rel=1e-12) and cons.dof == 1
    assert cons.p_value == pytest.approx(stats.chi2.sf(chi2, 1), rel=1e-12)
    assert consensus([Estimate('a', '', 1.0, math.nan)]) is None


def test_report_figures_and_page(tmp_path):
    written = write_report(ROWS, tmp_path)
    names = {p.name for p in written}
    assert {'effect_rolling_resistance_viscous_c_v.png', 'effect_marker_offset_offset_m_0.png',
            'effect_marker_offset_offset_m_1.png', 'table1.png', 'report.md',
            'effect_cornering_compliance_C_alpha_N_per_rad.png'} == names
    assert 'effect_yaw_damping_c_yaw.png' not in names   # only in a superseded row
    for p in written:
        if p.suffix == '.png':
            assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    page = (tmp_path / 'report.md').read_text()
    # sessions named relative to their common folder, in date order
    viscous = page.split('### rolling_resistance_viscous: c_v')[1].split('###')[0]
    assert viscous.index('day1/a.c3d') < viscous.index('day2/b.c3d') < \
        viscous.index('day3/c.csv')
    assert 'Found in 3 sessions; weighted mean 2.08 ± 0.089' in viscous
    assert '| day3/c.csv | 2026-01-03T10:00:00 | 2.2 |' in viscous   # no sigma: value only
    offset_y = page.split('### marker_offset: offset_m[1]')[1].split('###')[0]
    assert '| day2/b.c3d | 2026-01-02T10:00:00 | -0.02 ± 0.002 |' in offset_y
    stiffness = page.split('### cornering_compliance: C_alpha_N_per_rad')[1].split('###')[0]
    assert 'Found in 1 session; no finite sigma' in stiffness
    assert '| day3/c.csv | 2026-01-03T10:00:00 | inf |' in stiffness
    assert '1 of 3 analysed sessions keep a structured residual' in page
    unexplained = page.split('## Unexplained')[1].split('## Failed')[0]
    assert '| day2/b.c3d | rolling_resistance_viscous, marker_offset | False / False |' in \
        unexplained
    failed = page.split('## Failed')[1]
    assert 'day3/d.mcap | fit | DataError: fit: no frame with the board \\| front' in failed
    table1 = page.split('## Table 1 row')[1].split('## Unexplained')[0]
    assert '| day1/a.c3d | 2026-01-01T10:00:00 | 3.1 ± 0.001 | - |' in table1
    # one session: its own value is the mean, no degrees of freedom left for a scatter test
    assert '| **weighted mean** | | 3.1 ± 0.001 | - |' in table1
    assert '| chi2 / dof (p) | | 0 / 0 (-) | - |' in table1
    # the row's status and the relative phases a wandering rider still has
    assert '| day1/a.c3d | nonstationary | 34.2 ± 0.9 | 10.1 ± 1.2 |' in table1


def test_an_empty_table_gives_a_page_that_says_so(tmp_path):
    written = write_report([], tmp_path)
    page = (tmp_path / 'report.md').read_text()
    assert [p.name for p in written] == ['report.md']
    assert 'No session has an effect' in page and 'No session has a fit result' in page
