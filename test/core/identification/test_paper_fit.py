"""Ito's offline method reproduced, with its known biases bounded from their causes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.identification.paper_fit import PaperParams, paper_fit, phase_by_correlation
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.sinefit import row_error

FS = 120.0


@pytest.fixture(scope='module')
def trial5():
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=8.0))
    return sim, paper_fit(sim.session)


def _truth(inputs):
    return np.array([inputs.f_hz, inputs.phi1_rad, inputs.phi2_rad, inputs.phiF_rad,
                     inputs.A1_rad, inputs.A2_rad, inputs.FA_N, inputs.TA_Nm])


def test_frequency_within_half_a_periodogram_bin(trial5):
    sim, fit = trial5
    duration = sim.session.t[-1] - sim.session.t[0]
    # the plain periodogram resolves 1/T; the peak is within half a bin of the truth
    assert abs(fit.row[0] - sim.inputs.f_hz) <= 0.5 / duration + 1e-9


def test_phase_errors_explained_by_quantised_lag_and_frequency_error(trial5):
    sim, fit = trial5
    err = row_error(fit.row, _truth(sim.inputs))
    duration = sim.session.t[-1]
    # whole-sample lag: +-pi f/fs; frequency error: the correlation centres the phase mid-
    # session, so 2 pi (T/2) df at t = 0; 2 deg for noise and the filter's small residual shift
    bound = (math.pi * fit.row[0] / FS + 2 * math.pi * 0.5 * duration * abs(err[0])
             + math.radians(2.0))
    assert np.all(np.abs(err[1:4]) <= bound), (np.degrees(err[1:4]), math.degrees(bound))


def test_phase_by_correlation_is_quantised_to_whole_samples():
    t = np.arange(600) / FS
    phi = phase_by_correlation(np.sin(2 * math.pi * 3.0 * t + 0.5), t, 3.0, FS)
    step = 2 * math.pi * 3.0 / FS
    assert abs(phi / step - round(phi / step)) < 1e-9 and abs(phi - 0.5) <= step / 2


def test_torque_is_on_the_grid_and_minimises_the_x_error(trial5):
    _, fit = trial5
    ta = fit.row[7]
    assert abs(ta / 0.1 - round(ta / 0.1)) < 1e-9           # Ito: increments of 0.1 N m
    assert fit.torque_rms_m[np.argmin(fit.torque_rms_m)] == pytest.approx(
        fit.torque_rms_m[np.isclose(fit.torque_grid_nm, ta)].min())


def test_bad_paper_parameters_and_data():
    with pytest.raises(ParameterError, match='torque_max_nm'):
        PaperParams.from_config(torque_max_nm=-20.0)
    sim = simulate_session(RiderParams.from_config(duration_s=1.0))
    sim.session.markers[:, 1, :] = np.nan
    with pytest.raises(DataError):
        paper_fit(sim.session)
