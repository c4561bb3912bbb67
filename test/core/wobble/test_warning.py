"""The rider-warning policy without ROS: every rule, each with its boundary on both sides.

Frame times are multiples of 1/64 s (exact in binary) so that a boundary such as ``hold_s`` is
met exactly, not by a rounding accident; the margins are built by hand (the Margins a table
would give), except where the table itself is the subject (a real pole is never a wobble).
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from skate_ros.core.errors import ParameterError

from skate_ros.core.wobble.warning import (AHEAD, BELOW_SELF_STABLE, CLEAR, ERROR, GROWING,
                                           LIGHTLY_DAMPED, NEAR, OK, STALE, STALE_STATE, WARN,
                                           WarningParams, WarningPolicy)
from skate_ros.core.wobble.wobble import RosatelloParams, WobbleAnalyzer
from skate_ros.core.wobble.wobble_table import Margins, WobbleTable

DT = 1.0 / 64.0
U_CRW = 6.0        # a wobble speed for the hand-made margins
# the rules' parameters, given here so that a change of config/wobble_monitor.yaml's tuning
# does not move these boundaries
PARAMS = dict(warn_speed_margin_mps=0.5, lookahead_s=1.0, warn_real_part_per_s=-0.5,
              hysteresis_mps=0.2, hysteresis_real_part_per_s=0.2, hold_s=0.5, max_rate_hz=16.0,
              accel_time_constant_s=0.25, stale_after_s=0.25, warn_below_self_stable_speed=False)
EPS = 1e-3         # on either side of a boundary: far above round-off, far below the rules'


def policy(**over) -> WarningPolicy:
    return WarningPolicy(WarningParams.from_config(**{**PARAMS, **over}))


def margins(speed: float, real: float | None = -5.0, u_crw: float | None = U_CRW,
            self_stable: float = 0.0, divergence: float | None = None) -> Margins:
    return Margins(speed_mps=speed, model1_margin_per_s=0.0, model2_margin_per_s=-1.0,
                   wobble_real_part_per_s=real, wobble_freq_hz=None if real is None else 4.5,
                   divergence_rate_per_s=divergence, model1_critical_speed_mps=1.284,
                   model2_critical_speed_mps=u_crw, self_stable_speed_mps=self_stable)


def steady(pol: WarningPolicy, t0: float, seconds: float, m: Margins):
    """Frames every DT from t0 for ``seconds`` with the same margins; the assessments."""
    return [pol.assess(t0 + k * DT, m) for k in range(int(round(seconds / DT)))]


# ------------------------------------------------------------------------------ each reason

@pytest.mark.parametrize('real, level', [(EPS, ERROR), (0.0, WARN), (-EPS, WARN)])
def test_error_when_the_wobble_mode_grows(real, level):
    a = policy().assess(0.0, margins(4.0, real=real))
    assert a.level == level
    assert (a.state == GROWING) == (level == ERROR)


@pytest.mark.parametrize('margin, level', [(0.5 - EPS, WARN), (0.5 + EPS, OK)])
def test_warn_near_the_wobble_speed(margin, level):
    a = policy().assess(0.0, margins(U_CRW - margin))
    assert a.level == level and a.state == (NEAR if level == WARN else CLEAR)
    assert a.speed_margin_mps == pytest.approx(margin)


def _ramp(pol: WarningPolicy, accel: float, end_speed: float, seconds: float = 3.0):
    """A constant acceleration for ``seconds`` ending at ``end_speed``; the last assessment.
    After 12 time constants the smoothed trend equals ``accel`` to exp(-12) = 6e-6."""
    n = int(round(seconds / DT))
    out = None
    for k in range(n + 1):
        out = pol.assess(k * DT, margins(end_speed - accel * (n - k) * DT))
    return out


@pytest.mark.parametrize('time_left, level', [(1.0 - 0.01, WARN), (1.0 + 0.01, OK)])
def test_warn_when_the_wobble_speed_is_ahead_within_the_lookahead(time_left, level):
    accel = 1.5          # m/s^2: the margin (1.5 m/s) is far outside warn_speed_margin_mps
    a = _ramp(policy(), accel, U_CRW - accel * time_left)
    assert a.accel_mps2 == pytest.approx(accel, rel=1e-4)
    assert a.time_to_wobble_s == pytest.approx(time_left, rel=1e-3)
    assert a.level == level and a.state == (AHEAD if level == WARN else CLEAR)


def test_no_lookahead_while_slowing_down():
    a = _ramp(policy(), -1.5, U_CRW - 3.0, seconds=1.5)   # from 0.75 m/s below it
    assert a.time_to_wobble_s is None and a.level == OK


@pytest.mark.parametrize('real, level', [(-0.5 + EPS, WARN), (-0.5 - EPS, OK)])
def test_warn_when_the_wobble_mode_is_lightly_damped(real, level):
    a = policy().assess(0.0, margins(3.0, real=real))
    assert a.level == level and a.state == (LIGHTLY_DAMPED if level == WARN else CLEAR)


@pytest.mark.parametrize('speed, state', [(0.95 - EPS, BELOW_SELF_STABLE), (0.95 + EPS, CLEAR)])
@pytest.mark.parametrize('buzz', [False, True])
def test_below_self_stable_speed_is_a_state_that_buzzes_only_if_configured(speed, state, buzz):
    m = margins(speed, real=None, u_crw=None, self_stable=0.95,
                divergence=1.8 if state == BELOW_SELF_STABLE else None)
    a = policy(warn_below_self_stable_speed=buzz).assess(0.0, m)
    assert a.state == state
    assert a.level == (WARN if buzz and state == BELOW_SELF_STABLE else OK)
    assert a.values()['state'] == state and a.values()['divergence_rate_per_s'] == m.divergence_rate_per_s


def test_a_real_pole_is_never_a_wobble():
    # Rosatello's Table 1 rider (W_s = 0.5) at 0.35 m/s: Model 2's only unstable pole is real
    # (+1.8 1/s), the board below its self-stable speed; no oscillatory mode is in the band
    table = WobbleTable(WobbleAnalyzer(RosatelloParams.from_config().with_overrides(W_s=0.5)),
                        max_speed_mps=1.0, step_mps=0.01)
    m = table.at_speed(0.35)
    assert m.model2_margin_per_s == pytest.approx(1.80, abs=0.01)   # the real pole
    assert m.divergence_rate_per_s == pytest.approx(1.80, abs=0.01)
    assert m.wobble_real_part_per_s is None and m.wobble_freq_hz is None
    assert m.below_self_stable_speed
    a = policy().assess(0.0, m)
    assert (a.level, a.state) == (OK, BELOW_SELF_STABLE)
    assert 'wobble' not in a.message


# ------------------------------------------------------------------ hysteresis, hold, rate

@pytest.mark.parametrize('margin, stays', [(0.7 - EPS, True), (0.7 + EPS, False)])
def test_speed_hysteresis_band(margin, stays):
    pol = policy()
    assert pol.assess(0.0, margins(U_CRW - 0.4)).level == WARN
    after = steady(pol, DT, 2.0, margins(U_CRW - margin))   # four times hold_s
    assert (after[-1].level == WARN) == stays


@pytest.mark.parametrize('real, stays', [(-0.7 + EPS, True), (-0.7 - EPS, False)])
def test_real_part_hysteresis_band(real, stays):
    pol = policy()
    assert pol.assess(0.0, margins(3.0, real=-0.4)).level == WARN
    after = steady(pol, DT, 2.0, margins(3.0, real=real))
    assert (after[-1].level == WARN) == stays


def test_a_level_falls_only_after_the_hold():
    pol = policy()
    assert pol.assess(0.0, margins(4.0, real=0.1)).level == ERROR
    clear = margins(3.0)
    # clear from t = DT: still held up to DT + hold_s, exactly down at it
    held = steady(pol, DT, 0.5, clear)
    assert all(a.level == ERROR and a.message.startswith('ERROR held') for a in held)
    down = pol.assess(DT + 0.5, clear)
    assert down.level == OK and down.publish


def test_a_raise_is_immediate_and_goes_out_inside_the_rate_limit():
    pol = policy()
    assert pol.assess(0.0, margins(3.0)).publish
    a = pol.assess(DT, margins(4.0, real=0.2))
    assert a.level == ERROR and a.publish       # 1/64 s after the last message: at once


def test_rate_limit_boundary():
    pol = policy()                               # max_rate_hz 16: one message per 1/16 s
    published = [a.publish for a in steady(pol, 0.0, 1.0, margins(3.0))]
    # 64 frames: the first, then every fourth (1/16 s = 4 frames later, not 3)
    assert published == [k % 4 == 0 for k in range(64)]


# --------------------------------------------------------------------------------- stale

def test_stale_after_the_configured_silence_then_fresh_frames_judge_afresh():
    pol = policy()
    assert pol.check_stale(100.0) is None         # before the first frame: nothing to go stale
    pol.assess(10.0, margins(4.0, real=0.1), received_s=100.0)
    assert pol.level == ERROR
    assert pol.check_stale(100.25 - EPS) is None
    a = pol.check_stale(100.25 + EPS)
    assert a is not None and a.level == STALE and a.state == STALE_STATE and a.publish
    assert 'no odometry' in a.message and a.stamp_s == 10.0   # the last frame behind it
    assert pol.check_stale(100.25 + EPS + 1 / 16 - 2 * EPS) is None   # rate-limited
    assert pol.check_stale(100.25 + 2 * EPS + 1 / 16).level == STALE
    back = pol.assess(10.5, margins(3.0), received_s=100.4)
    assert back.level == OK and back.publish      # no hold carried over from before the gap


# --------------------------------------------------------------------------- time going back

def test_time_going_back_restarts_the_trend():
    pol = policy()
    a = _ramp(pol, 1.5, U_CRW - 1.2)
    assert a.level == WARN and a.state == AHEAD
    back = pol.assess(-50.0, margins(U_CRW - 1.2))
    assert back.accel_mps2 == 0.0 and back.time_to_wobble_s is None


def test_time_going_back_restarts_the_hold_and_the_rate_limit():
    pol = policy()
    pol.assess(100.0, margins(4.0, real=0.1))
    steady(pol, 100.0 + DT, 0.25, margins(3.0))  # half-way through the hold
    # a new session from t = 50 (a looped file): the hold counts from its first frame
    first = pol.assess(50.0, margins(3.0))
    assert first.level == ERROR and first.publish  # the rate limit starts over too
    held = steady(pol, 50.0 + DT, 0.5 - DT, margins(3.0))
    assert all(a.level == ERROR for a in held)
    assert pol.assess(50.5, margins(3.0)).level == OK


# ------------------------------------------------------------ exact boundaries and the values
# (every number below is exact in binary: the boundary is met exactly, not by rounding)

def test_a_margin_of_exactly_the_warning_margin_is_not_near():
    assert policy().assess(0.0, margins(U_CRW - 0.5)).state == CLEAR


def test_a_time_to_wobble_of_exactly_the_lookahead_is_not_ahead():
    # accel_time_constant_s = DT: the trend is the last slope, 1 m/s^2 from 4.0 to 4 + DT m/s
    pol = policy(accel_time_constant_s=DT, lookahead_s=U_CRW - 4.0 - DT)
    pol.assess(0.0, margins(4.0))
    a = pol.assess(DT, margins(4.0 + DT))
    assert a.accel_mps2 == 1.0 and a.time_to_wobble_s == U_CRW - 4.0 - DT
    assert a.state == CLEAR


def test_a_gap_longer_than_the_time_constant_takes_the_slope_whole():
    pol = policy()                                     # accel_time_constant_s 0.25
    pol.assess(0.0, margins(2.0))
    a = pol.assess(1.0, margins(3.0))                  # dt = 4 time constants
    assert a.accel_mps2 == pytest.approx(1.0, rel=1e-15)   # k = 1, not more


def test_a_repeated_stamp_restarts_the_trend():
    pol = policy()
    pol.assess(1.0, margins(2.0))
    a = pol.assess(1.0, margins(3.0))
    assert a.accel_mps2 == 0.0 and a.time_to_wobble_s is None


def test_exactly_stale_after_s_of_silence_is_not_stale_yet():
    pol = policy()                                     # stale_after_s 0.25
    pol.assess(10.0, margins(3.0), received_s=100.0)
    assert pol.check_stale(100.25) is None
    assert pol.check_stale(100.25 + DT).level == STALE


def test_stale_messages_are_rate_limited_to_the_exact_period():
    pol = policy(max_rate_hz=4.0)                      # one STALE message per 0.25 s
    pol.assess(10.0, margins(3.0), received_s=100.0)
    assert pol.check_stale(100.5).publish
    assert pol.check_stale(100.5) is None              # the same timer instant again
    assert pol.check_stale(100.75 - DT) is None
    assert pol.check_stale(100.75).publish             # a full period later


def test_going_stale_again_inside_the_rate_limit_goes_out_at_once():
    pol = policy(max_rate_hz=0.5)                      # a 2 s rate limit
    pol.assess(10.0, margins(3.0), received_s=100.0)
    assert pol.check_stale(100.5).publish
    pol.assess(10.5, margins(3.0), received_s=100.75)  # frames again: judged afresh
    again = pol.check_stale(101.25)                    # silent 0.5 s: STALE again, a change
    assert again is not None and again.publish


def test_reset_gives_a_fresh_policy_with_the_same_parameters():
    pol = policy()
    pol.assess(0.0, margins(4.0, real=0.1))
    pol.reset()
    a = pol.assess(50.0, margins(3.0))
    assert pol.level == OK and a.level == OK and a.publish


def test_nonfinite_margins_go_out_as_none():
    m = Margins(speed_mps=3.0, model1_margin_per_s=0.0, model2_margin_per_s=-1.0,
                wobble_real_part_per_s=float('nan'), wobble_freq_hz=float('nan'),
                divergence_rate_per_s=float('inf'), model1_critical_speed_mps=1.284,
                model2_critical_speed_mps=U_CRW, self_stable_speed_mps=0.0)
    v = policy().assess(0.0, m).values()
    assert (v['wobble_real_part_per_s'], v['wobble_freq_hz'], v['divergence_rate_per_s']) == \
        (None, None, None)


def test_the_values_are_the_keys_docs_wearable_md_lists():
    text = (Path(__file__).resolve().parents[3] / 'docs' / 'WEARABLE.md').read_text()
    # the table of the section on what each message holds (the link's parameters have one too)
    section = text.split('## What each message holds', 1)[1].split('\n## ', 1)[0]
    documented = re.findall(r'^\| `(\w+)` \|', section, re.M)
    a = policy().assess(0.0, margins(4.0, self_stable=0.5, divergence=0.25))
    v = a.values()
    # latency_ms is the node's (the policy does not know when a message leaves)
    assert list(v) == [k for k in documented if k != 'latency_ms']
    assert v == {'level': 'OK', 'state': CLEAR, 'speed_mps': 4.0, 'accel_mps2': 0.0,
                 'wobble_speed_mps': U_CRW, 'speed_margin_mps': U_CRW - 4.0,
                 'time_to_wobble_s': None, 'wobble_real_part_per_s': -5.0,
                 'wobble_freq_hz': 4.5,
                 'model1_speed_margin_mps': pytest.approx(4.0 - 1.284, rel=1e-15),
                 'self_stable_speed_mps': 0.5, 'divergence_rate_per_s': 0.25}


def test_a_bad_parameter_names_the_file_and_section():
    with pytest.raises(ParameterError, match=r'wobble_monitor\.yaml: warning'):
        WarningParams.from_config(**{**PARAMS, 'hold_s': -1.0})


def test_exact_boundaries_of_the_damping_and_the_self_stable_speed():
    assert policy().assess(0.0, margins(3.0, real=-0.5)).state == CLEAR   # not above -0.5
    a = policy().assess(0.0, margins(3.0, self_stable=3.0))               # not below it
    assert a.state == CLEAR and a.message == 'ok' and a.stamp_s == 0.0


def test_the_time_to_wobble_is_the_margin_over_a_slow_acceleration():
    # 0.5 m/s^2 over a margin under 1 m/s (both below the unit: a threshold of 1 is wrong)
    pol = policy(accel_time_constant_s=DT, lookahead_s=2.0)
    pol.assess(0.0, margins(5.25))
    a = pol.assess(DT, margins(5.25 + DT / 2))
    assert a.accel_mps2 == 0.5 and a.speed_margin_mps == 0.75 - DT / 2
    assert a.time_to_wobble_s == pytest.approx((0.75 - DT / 2) / 0.5, rel=1e-15)
    assert a.level == WARN and a.state == AHEAD


def test_at_the_wobble_speed_there_is_no_time_to_it():
    pol = policy(accel_time_constant_s=DT)
    pol.assess(0.0, margins(U_CRW - DT))
    a = pol.assess(DT, margins(U_CRW))                 # accelerating, margin exactly 0
    assert a.accel_mps2 == 1.0 and a.time_to_wobble_s is None and a.state == NEAR


def test_a_repeated_stamp_is_not_published_twice_inside_the_rate_limit():
    pol = policy()
    assert pol.assess(1.0, margins(3.0)).publish
    assert not pol.assess(1.0, margins(3.0)).publish


def test_the_stale_check_uses_the_stamp_when_no_arrival_time_is_given():
    pol = policy()
    pol.assess(10.0, margins(3.0))
    assert pol.check_stale(10.25) is None
    assert pol.check_stale(10.25 + DT).level == STALE


def test_the_condition_coming_back_during_the_hold_restarts_it():
    pol = policy()                                     # hold_s 0.5
    assert pol.assess(0.0, margins(U_CRW - 0.25)).level == WARN   # near: raised
    steady(pol, DT, 0.25, margins(3.0))                # clear for half the hold
    back = pol.assess(0.25 + DT, margins(U_CRW - 0.25))
    assert back.level == WARN and back.message.startswith('near wobble speed')
    held = steady(pol, 0.25 + 2 * DT, 0.5, margins(3.0))   # the hold counts from here
    assert all(a.level == WARN and a.message == 'WARN held: ok' for a in held)
    assert pol.assess(0.75 + 2 * DT, margins(3.0)).level == OK


def test_a_repeated_stamp_during_the_hold_does_not_restart_it():
    pol = policy()
    pol.assess(0.0, margins(U_CRW - 0.25))
    steady(pol, DT, 0.25, margins(3.0))
    pol.assess(0.25, margins(3.0))                     # the last frame's stamp again
    steady(pol, 0.25 + DT, 0.25 - DT, margins(3.0))
    assert pol.assess(0.5 + DT, margins(3.0)).level == OK   # hold_s after the first clear frame
