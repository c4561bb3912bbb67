"""The board EKF against the simulator's truth (trial 5, the paper's best trial)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.estimation.ekf import IU, BoardEKF
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.board.rider import RiderParams, simulate_session


@pytest.fixture(scope='module')
def run():
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=6.0))
    est = OnlineEstimator.from_config()
    return sim, [est.update(f) for f in sim.session.frames()]


def _series(outs, get):
    return np.array([get(o) for o in outs])


@pytest.mark.parametrize('name', ['alpha1', 'alpha2', 'torque', 'speed'])
def test_wheel_angles_torque_and_speed_track_the_truth(run, name):
    sim, outs = run
    tr = sim.truth
    pick = {'alpha1': (lambda o: o.wheel_angles[0], lambda o: o.wheel_angle_sigma[0],
                       tr.inputs.alpha1),
            'alpha2': (lambda o: o.wheel_angles[1], lambda o: o.wheel_angle_sigma[1],
                       tr.inputs.alpha2),
            'torque': (lambda o: o.torque_nm, lambda o: o.torque_sigma_nm, tr.inputs.torque),
            'speed': (lambda o: o.state[3], lambda o: math.sqrt(o.state_cov[3, 3]), tr.u)}
    value, sigma, truth = pick[name]
    k = slice(240, None)  # after the 2 s fit window (cold start from rest before)
    err = _series(outs[k], value) - truth[k]
    sig = _series(outs[k], sigma)
    # The filter's own 1-sigma is the claim: the normalised error must not exceed it (rms 1.5
    # allows sampling scatter of ~500 correlated samples and the linearisation).
    assert np.sqrt(np.mean((err / sig) ** 2)) < 1.5
    # and absolute levels measured on this session (0.25 deg, 0.23 N m, 4.5 mm/s) with 2x margin
    limit = {'alpha1': math.radians(0.5), 'alpha2': math.radians(0.5), 'torque': 0.5,
             'speed': 0.01}[name]
    assert np.sqrt(np.mean(err ** 2)) < limit


def test_start_from_rest_is_not_singular(run):
    sim, outs = run
    assert outs[0] is None  # the speed needs two frames
    first = outs[1:12]  # the first 0.1 s: u ~ 0, the no-slip directions undefined
    for o in first:
        assert np.all(np.isfinite(o.state)) and np.all(np.isfinite(o.wheel_angles))
    # the speed starts at the prior (rest) and stays within its sigma of the truth
    errs = [abs(o.state[3] - u) for o, u in zip(first, sim.truth.u[1:12])]
    sigmas = [math.sqrt(o.state_cov[3, 3]) for o in first]
    assert all(e < 3 * s for e, s in zip(errs, sigmas))


def test_rest_keeps_the_wheel_angles_at_the_prior():
    params = OnlineEstimator.from_config().params
    ekf = BoardEKF(BoardParams.from_config(), params)
    d = ekf.d
    markers = np.array([[0.0, 0.0], [d, 0.0], [-d, 0.0]])
    ekf.initialise(*markers, float('nan'))
    for _ in range(120):  # one second standing still, no force channel
        ekf.predict(1 / 120)
        ekf.update(markers, float('nan'), same_phase=True)
    x, P = ekf.kf.x, ekf.kf.P
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(P))
    assert abs(x[IU]) < 3 * math.sqrt(P[IU, IU])
    # nothing moves, so nothing is learnt about the wheel angles: their variance stays put
    assert P[4, 4] >= 0.5 * params.initial_wheel_angle_sigma_rad ** 2


def test_frequency_is_shared_and_tracked(run):
    sim, outs = run
    f = outs[-1].fit[0]
    sigma = outs[-1].fit_sigma[0]
    # the tracked frequency within 3 of its own sigma of the true 3.1 Hz
    assert abs(f - sim.inputs.f_hz) < 3 * sigma

