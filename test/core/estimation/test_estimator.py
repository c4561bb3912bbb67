"""OnlineEstimator: the frame stream's faults, occlusions, drift, missing force, never NaN."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from skate_ros.core.board.caster import SineInputs
from skate_ros.core.board.chirp import ChirpInputs
from skate_ros.core.errors import ParameterError
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.interfaces import BoardEstimate, MarkerFrame
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.sinefit import row_error


def _finite(est: BoardEstimate | None) -> bool:
    if est is None:
        return True  # nothing said (only before the first two complete frames)
    parts = [est.state, est.state_cov, est.wheel_angles, est.wheel_rates, est.wheel_angle_sigma,
             est.fit, est.fit_sigma, [est.force_n, est.force_sigma_n, est.torque_nm,
                                      est.torque_sigma_nm, est.stamp_s]]
    return all(np.all(np.isfinite(np.asarray(p, dtype=float))) for p in parts)


def _truth_row(inputs: SineInputs) -> np.ndarray:
    return np.array([inputs.f_hz, inputs.phi1_rad, inputs.phi2_rad, inputs.phiF_rad,
                     inputs.A1_rad, inputs.A2_rad, inputs.FA_N, inputs.TA_Nm])


def _run(sim, **over):
    est = OnlineEstimator.from_config(**over)
    return est, [est.update(f) for f in sim.session.frames()]


def test_occlusion_gap_of_half_a_second_coasts_and_recovers():
    sim = simulate_session(RiderParams.from_config(
        duration_s=6.0, occlusions=['board:3.0:0.5', 'front:3.0:0.5', 'rear:3.0:0.5']))
    est, outs = _run(sim)
    t = sim.session.t
    gap = (t >= 3.0) & (t < 3.5)
    assert {o.status for o, g in zip(outs, gap) if g} == {'coasting'}
    assert all(_finite(o) for o in outs)
    # 0.5 s < restart_gap_s: no restart, and the uncertainty grows while coasting
    assert est.counts['restarts'] == 0
    i0, i1 = np.flatnonzero(gap)[[0, -1]]
    assert outs[i1].wheel_angle_sigma[0] > outs[i0].wheel_angle_sigma[0]
    # recovered one second later: wheel angle back within 3 of its own sigma
    k = np.searchsorted(t, 4.5)
    err = abs(outs[k].wheel_angles[0] - sim.truth.inputs.alpha1[k])
    assert outs[k].status == 'ok' and err < 3 * outs[k].wheel_angle_sigma[0]


def test_long_gap_restarts_cleanly():
    sim = simulate_session(RiderParams.from_config(
        duration_s=6.0, occlusions=['board:2.0:1.5', 'front:2.0:1.5', 'rear:2.0:1.5']))
    est, outs = _run(sim)
    after = [o for o, tt in zip(outs, sim.session.t) if tt >= 3.5 and o is not None]
    assert after[0].status == 'restarted' and est.counts['restarts'] == 1
    assert after[1].status == 'converging' and not after[1].fit_valid
    assert all(_finite(o) for o in outs)


@pytest.mark.parametrize('trial', [3, 4, 5])
def test_frequency_drift_is_followed_without_lag(trial):
    # trials 3 and 4 (small amplitudes): drifting marker-fit windows passed the score test and
    # lagged by 47-59 mHz until the between-fits frequency test (benchmarks/accuracy.py)
    base = SineInputs.from_trial(trial)
    inputs = ChirpInputs(base, drift_hz_per_s=0.05)
    sim = simulate_session(RiderParams.from_config(trial=trial, duration_s=10.0), inputs=inputs)
    _, outs = _run(sim)
    t = sim.session.t
    late = [(inputs.frequency(tt) - o.fit[0], o.fit_sigma[0]) for o, tt in zip(outs, t)
            if tt > 4.0]
    lag_hz, sigma = np.array(late).T
    # every sample within 3 of the filter's own 1-sigma
    assert np.all(np.abs(lag_hz) < 3 * sigma)
    # the frequency-rate state follows a ramp without a steady lag: mean lag below 5 mHz,
    # i.e. 0.1 s of this drift (the random-walk model it replaces lagged 0.6 s = 31 mHz)
    assert abs(np.mean(lag_hz)) < 0.005


@pytest.mark.parametrize('trial', [1, 4, 5])
def test_frequency_step_relocks_within_two_seconds(trial):
    step_t, step_hz = 4.0, 0.3
    inputs = ChirpInputs(SineInputs.from_trial(trial), step_time_s=step_t, step_hz=step_hz)
    sim = simulate_session(RiderParams.from_config(trial=trial, duration_s=8.0), inputs=inputs)
    _, outs = _run(sim)
    after = [(tt, inputs.frequency(tt) - o.fit[0], o.fit_sigma[0])
             for o, tt in zip(outs, sim.session.t) if tt >= step_t]
    t, err, sigma = np.array(after).T
    # the target: re-locked (within 3 of its own sigma, and staying there) 2 s after
    assert np.all(np.abs(err[t >= step_t + 2.0]) < 3 * sigma[t >= step_t + 2.0])
    # and the step was seen at all: right after it the error is most of the step
    assert abs(err[0]) > 0.5 * step_hz


def _no_force_run():
    sim = simulate_session(RiderParams.from_config(duration_s=6.0))
    sim.session.force_n[:] = np.nan
    return sim, _run(sim)[1]


def test_missing_force_channel_keeps_the_rest_working():
    sim, outs = _no_force_run()
    last = outs[-1]
    assert not last.force_measured and all(_finite(o) for o in outs)
    err = row_error(last.fit, _truth_row(sim.inputs))
    # frequency, wheel-angle amplitudes and phases do not need the force: same 3-sigma claims
    for k in (0, 1, 2, 4, 5):
        assert abs(err[k]) < 3 * last.fit_sigma[k], (k, err[k], last.fit_sigma[k])
    assert abs(last.wheel_angles[0] - sim.truth.inputs.alpha1[-1]) < math.radians(0.5)


@pytest.mark.parametrize('trial', [1, 3, 5])
def test_missing_force_reports_the_force_amplitude_as_unobserved(trial):
    """Honest, not recovered: without F_N, F_A and T_A carry their prior sigma, which covers
    the error (the old EKF sigma claimed 5-10 N while F_A collapsed by 35-50 N)."""
    sim = simulate_session(RiderParams.from_config(trial=trial, duration_s=6.0))
    sim.session.force_n[:] = np.nan
    est, outs = _run(sim)
    p = est.params
    last = outs[-1]
    err = row_error(last.fit, _truth_row(sim.inputs))
    assert last.diagnostics['force_observed'] is False
    assert last.fit_sigma[6] >= p.initial_force_sigma_n
    assert last.fit_sigma[7] >= p.initial_torque_sigma_nm
    assert last.fit_sigma[3] >= math.pi / math.sqrt(3)   # phi_F: a uniform phase's sd
    assert last.force_sigma_n >= p.initial_force_sigma_n
    # the prior 1-sigma is the claim; 3 sigma covers the error (F_A up to 105 N in trial 1)
    assert abs(err[6]) < 3 * last.fit_sigma[6] and abs(err[7]) < 3 * last.fit_sigma[7]


def test_force_dropout_longer_than_a_window_turns_the_claim_off_and_back_on():
    sim = simulate_session(RiderParams.from_config(duration_s=8.0))
    t = sim.session.t
    sim.session.force_n[(t >= 3.0) & (t < 6.0)] = np.nan
    est, outs = _run(sim)
    p = est.params
    by_t = dict(zip(t, outs))
    # within fit_window_s of the last sample the measured-force sigma stands
    assert by_t[t[np.searchsorted(t, 4.0)]].diagnostics['force_observed']
    assert by_t[t[np.searchsorted(t, 5.5)]].fit_sigma[6] >= p.initial_force_sigma_n
    back = outs[-1]
    assert back.diagnostics['force_observed'] and back.fit_sigma[6] < p.initial_force_sigma_n
    err = row_error(back.fit, _truth_row(sim.inputs))
    assert abs(err[6]) < 3 * back.fit_sigma[6]


def test_out_of_order_duplicate_and_backwards_frames():
    sim = simulate_session(RiderParams.from_config(duration_s=3.0))
    frames = list(sim.session.frames())
    est = OnlineEstimator.from_config()
    assert est.update(frames[0]) is None  # the speed needs two frames
    for f in frames[1:100]:
        assert est.update(f) is not None
    assert est.update(frames[99]) is None                  # duplicate
    assert est.update(frames[90]) is None                  # late (75 ms old)
    assert est.counts['dropped_duplicate'] == 1 and est.counts['dropped_out_of_order'] == 1
    out = est.update(frames[100])
    assert out.status != 'restarted'
    # the clock jumps back by more than reorder_tolerance_s: a new session
    back = dataclasses.replace(frames[0], frame_number=10_000)
    assert est.update(back) is None and est.counts['restarts'] == 1
    later = dataclasses.replace(frames[1], frame_number=10_001)
    assert est.update(later).status == 'restarted'  # emitted once the filter is placed again
    again = dataclasses.replace(frames[2], frame_number=10_002)
    assert est.update(again).status == 'converging'


def test_nan_and_junk_markers_never_give_nan():
    sim = simulate_session(RiderParams.from_config(duration_s=3.0))
    rng = np.random.default_rng(5)
    est = OnlineEstimator.from_config()
    outs = []
    for f in sim.session.frames():
        pos = f.positions.copy()
        r = rng.random()
        if r < 0.1:
            pos[rng.integers(3)] = np.nan                   # one marker occluded
        elif r < 0.12:
            pos[rng.integers(3)] += 0.3                     # a 30 cm outlier: gated
        force = np.nan if rng.random() < 0.1 else f.force_n
        o = est.update(MarkerFrame(f.frame_number, f.stamp_s, f.labels, pos, force))
        if o is not None:
            outs.append(o)
    assert all(_finite(o) for o in outs)
    assert est.counts['rejected'] > 0
    assert est.update(MarkerFrame(99999, float('nan'), f.labels, pos, 0.0)) is None
    assert est.counts['dropped_invalid'] == 1


def test_nothing_before_the_first_complete_frame():
    est = OnlineEstimator.from_config()
    labels = ('board', 'front', 'rear')
    pos = np.array([[0, 0, 0.1], [0.3, 0, 0.2], [np.nan] * 3])
    assert est.update(MarkerFrame(0, 0.0, labels, pos)) is None


def test_toe_marker_offset_is_estimated():
    sim = simulate_session(RiderParams.from_config(duration_s=4.0,
                                                   toe_marker_offset_m=[0.03, -0.02]))
    est, outs = _run(sim)
    d = outs[-1].diagnostics
    # geometry gives it directly: ~0.5 mm noise averaged over 480 frames; 2 mm is generous
    assert abs(d['toe_offset_x_m'] - 0.03) < 0.002 and abs(d['toe_offset_y_m'] + 0.02) < 0.002


@pytest.mark.parametrize('key, value', [('marker_noise_m', -1.0), ('marker_roles', ['a']),
                                        ('initial_frequency_hz', 20.0)])
def test_bad_parameters_name_the_key(key, value):
    with pytest.raises(ParameterError, match=key):
        OnlineEstimator.from_config(**{key: value})


def test_table_row_comes_from_the_marker_fit_once_valid():
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=6.0))
    est, outs = _run(sim)
    t = sim.session.t
    # before a full window the row is the EKF's; at constant frequency the marker fit's after
    early = [o.diagnostics['row_source'] for o, tt in zip(outs, t) if o is not None and tt < 0.9]
    assert set(early) == {'ekf'}
    last = outs[-1]
    assert last.diagnostics['row_source'] == 'markers' and last.diagnostics['marker_fit_valid']
    err = row_error(last.fit, _truth_row(sim.inputs))
    # every entry, T_A and the phases included, within 3 of the fit's own sigma (its
    # covariance is the window's Cramer-Rao bound: known white noise, converged ML fit)
    assert np.all(np.abs(err) < 3 * last.fit_sigma), (err, last.fit_sigma)
    # the window fit is still there as the fallback, and valid on this session
    assert last.diagnostics['window_valid']


@pytest.mark.parametrize('trial, seed', [(3, 5), (3, 13), (4, 3), (4, 5)])
def test_cold_start_from_rest_converges_within_two_seconds(trial, seed):
    """The target, on the sessions that are hardest to lock (traced: the EKF's row of
    the first second puts the marker fit's cold start in a wrong basin, or its warm fits run
    out of iterations while the window grew)."""
    sim = simulate_session(RiderParams.from_config(trial=trial, seed=seed, duration_s=5.0))
    _, outs = _run(sim)
    truth = _truth_row(sim.inputs)
    t = sim.session.t - sim.session.t[0]
    late = [o for o, tt in zip(outs, t) if o is not None and tt >= 2.0]
    # from 2 s on, every frame reports the marker fit's row (the maximum-likelihood one) ...
    assert {o.diagnostics['row_source'] for o in late} == {'markers'}
    # ... within 4.5 of its own sigma (the window's bound): ~15 distinct solutions x 5
    # entries, so the largest of ~75 normal draws (4.5 sd: 5e-4 for any of them)
    cols = [0, 4, 5, 6, 7]                  # f, A1, A2, F_A, T_A (the phases carry f's error)
    z = np.array([np.abs(row_error(o.fit, truth)[cols]) / o.fit_sigma[cols] for o in late])
    assert z.max() < 4.5, z.max(axis=0)


@pytest.mark.parametrize('back_s', [0.354, 0.2])
def test_stamps_that_jump_back_then_forward_never_diverge(back_s):
    """A clock that jumps back by less than the reorder tolerance for 0.6 s and then forward
    again (a mocap PC's clock corrected twice): the frames in between carry wrong stamps. The
    filter rejects, restarts, and must never integrate across the jump into a diverged state
    (measured before the envelope check: u 1112 m/s two frames after the jump, then P
    overflowed and a gate divided by zero)."""
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=8.0))
    rng = np.random.default_rng(0)
    est = OnlineEstimator.from_config()
    outs = []
    for f, tt in zip(sim.session.frames(), sim.session.t):
        if rng.random() < 0.3:
            continue                                   # drops, as on an overloaded link
        if 3.0 <= tt < 3.6:
            f.stamp_s -= back_s
        outs.append((tt, est.update(f)))
    assert all(_finite(o) for _, o in outs)
    limit = est.params.max_plausible_speed_mps
    assert all(abs(o.state[3]) <= limit for _, o in outs if o is not None)
    # and it has found the board again: the speed within 5 of its own sigma for the last 2 s
    # (truth from the simulation; the sigma is the filter's)
    truth_u = np.interp([tt for tt, _ in outs], sim.truth.t, sim.truth.u)
    late = [(o.state[3] - u, math.sqrt(o.state_cov[3, 3])) for (tt, o), u in zip(outs, truth_u)
            if o is not None and tt >= 6.0]
    err, sd = np.array(late).T
    assert np.all(np.abs(err) < 5 * sd), np.max(np.abs(err) / sd)


def test_deferred_fit_stages_give_the_marker_row():
    """The live node runs the fits' stage after publishing (update(defer_fits=True), then
    advance_fits()). The order within a frame moves which frame a fit starts on, so the
    windows differ by a few frames from the offline ones (the rows by up to 1.4 sigma,
    measured); the row must still be the marker fit's, within 3 of its sigma of the truth."""
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=6.0))
    est = OnlineEstimator.from_config()
    live = []
    for f in sim.session.frames():
        live.append(est.update(f, defer_fits=True))
        est.advance_fits()
    last = live[-1]
    assert all(_finite(o) for o in live)
    assert last.diagnostics['row_source'] == 'markers' and last.diagnostics['marker_fit_valid']
    err = row_error(last.fit, _truth_row(sim.inputs))
    assert np.all(np.abs(err) < 3 * last.fit_sigma), (err / last.fit_sigma)


def test_full_occlusion_coasts_for_a_bounded_time_then_reports_no_fix():
    """Five seconds without a marker: the model alone would carry the speed away (it drifted
    from 1.87 to 4.98 m/s over 600 estimates); the estimator coasts for at most max_coast_s,
    then returns nothing and says no_fix until the markers are back."""
    sim = simulate_session(RiderParams.from_config(
        duration_s=9.0, occlusions=['board:2.0:5.0', 'front:2.0:5.0', 'rear:2.0:5.0']))
    # the time bound alone (the position-sigma bound has its own test below)
    est, outs = _run(sim, max_coast_position_sigma_m=1e3)
    t = sim.session.t
    p = est.params
    gap = (t >= 2.0) & (t < 7.0)
    coasted = [o for o, g in zip(outs, gap) if g and o is not None]
    # at most max_coast_s of estimates, one frame of slack for the frame grid
    assert 0 < len(coasted) <= p.max_coast_s * sim.session.rate_hz + 1
    assert {o.status for o in coasted} == {'coasting'}
    assert all(o.stamp_s - sim.session.t[0] <= 2.0 + p.max_coast_s + 1e-9 for o in coasted)
    assert est.counts['no_fix'] >= (5.0 - p.max_coast_s) * sim.session.rate_hz - 2
    # what was said while coasting stayed near the truth: within 4 of its own sigma
    k = np.searchsorted(t, coasted[-1].stamp_s - 1e-9)
    u_sigma = math.sqrt(coasted[-1].state_cov[3, 3])
    assert abs(coasted[-1].state[3] - sim.truth.u[k]) < 4 * u_sigma
    back = [o for o, tt in zip(outs, t) if tt >= 7.0 and o is not None]
    assert back and back[0].status == 'restarted'
    assert all(_finite(o) for o in outs)


def test_no_fix_while_the_position_sigma_exceeds_its_bound():
    sim = simulate_session(RiderParams.from_config(
        duration_s=4.0, occlusions=['board:2.0:1.5', 'front:2.0:1.5', 'rear:2.0:1.5']))
    # a bound the first coasting frame already exceeds: no coasting estimate at all
    est, outs = _run(sim, max_coast_position_sigma_m=1e-4)
    t = sim.session.t
    gap = (t >= 2.0) & (t < 3.5)
    assert all(o is None for o, g in zip(outs, gap) if g)
    assert est.counts['no_fix'] > 0 and est.counts['coasted'] == 0


@pytest.mark.parametrize('value', [1e300, -1e300, 1e30, 1e6])
def test_implausible_coordinates_are_dropped_never_fatal(value):
    """A corrupt coordinate anywhere (the first frames, after a restart, mid-stream): never an
    exception, never a non-finite estimate. 1e300 at the start made the EKF overflow and the
    restart path read a cleared start stamp (TypeError)."""
    sim = simulate_session(RiderParams.from_config(duration_s=3.0))
    frames = list(sim.session.frames())
    est = OnlineEstimator.from_config()
    bad = {0, 1, 2, 100, 101, 200, 250}
    outs = []
    for i, f in enumerate(frames):
        pos = f.positions.copy()
        if i in bad:
            pos[:] = value
        if i == 150:                   # a stamp far back: a restart, then the corrupt frames
            est.update(MarkerFrame(10 ** 6, f.stamp_s - 10.0, f.labels, f.positions))
        outs.append(est.update(MarkerFrame(f.frame_number, f.stamp_s, f.labels, pos,
                                           value if i in bad else f.force_n)))
    assert all(_finite(o) for o in outs)
    assert est.counts['implausible_markers'] >= 3 * len(bad) - 3
    assert sum(o is not None for o in outs) > len(frames) // 2
