"""Rosatello's wobble models: Table 1, the derivation, the paper's claims, errors, the CLI."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

from skate_ros.cli.main import main as cli_main
from skate_ros.core.wobble import wobble_derivation as wd
from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.wobble.linear import critical_speeds, polynomial_poles, second_order_poles
from skate_ros.core.wobble.wobble import RosatelloParams, WobbleAnalyzer, _pade, model1_coefficients, \
    model1_critical_speed, model1_critical_stiffness, model1_matrices, model1_poles, \
    model1_stability, model2_charpoly, model2_critical_wobble_speed, model2_matrices, \
    model2_poles, model2_state_matrix, model2_wobble_pole

DEG = math.pi / 180
KMH = 1 / 3.6                   # m/s per km/h
PAPER_SPEED = 18 * KMH          # Figs. 8-10 are drawn at u = 18 km/h


@pytest.fixture(scope='module')
def prm() -> RosatelloParams:
    return RosatelloParams.from_config()


def by_imag(z) -> np.ndarray:
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.real, z.imag))]


# --------------------------------------------------------------------- Table 1 facts (MODEL.md)

def test_table1_critical_stiffness_and_speed(prm):
    # k_cr = 9.81 * (75 * 0.77 + 3 * 0.07) exactly; u_cr printed to 4 decimals in MODEL.md
    assert model1_critical_stiffness(prm) == pytest.approx(568.5876, abs=1e-9)
    u_cr = model1_critical_speed(prm)
    assert u_cr == pytest.approx(1.2841, abs=5e-5)
    assert u_cr / KMH == pytest.approx(4.62, abs=5e-3)
    a0, b0, c0 = model1_coefficients(prm, u_cr)
    assert abs(c0) < 1e-12 * prm.k_gamma      # round-off of the closed form only
    assert model1_critical_speed(prm.with_overrides(k_gamma=600.0)) == 0.0


def test_roll_frequency_at_speed(prm):
    # MODEL.md: 1.42 Hz at 5 m/s and 2.92 Hz at 10 m/s (two printed decimals)
    for u, f in ((5.0, 1.42), (10.0, 2.92)):
        assert model1_poles(prm, u).least_damped_frequency_hz == pytest.approx(f, abs=5e-3)


@pytest.mark.parametrize('u', [0.3, 1.0, 5.0, 12.0])
@pytest.mark.parametrize('w_s', [0.0, 0.15, 0.5])
def test_polynomial_poles_equal_state_space_eigenvalues(prm, u, w_s):
    q = prm.with_overrides(W_s=w_s, p=0.03, lambda_r=40 * DEG)   # asymmetric: all terms live
    m1_poly = polynomial_poles(model1_coefficients(q, u)).poles
    m1_ss = second_order_poles(*model1_matrices(q, u)).poles
    assert np.allclose(by_imag(m1_poly), by_imag(m1_ss), rtol=1e-10, atol=1e-10)
    quartic = polynomial_poles(model2_charpoly(q, u)).poles
    ss = model2_poles(q, u).poles
    # np.roots on a quartic with coefficients up to ~1e7: ~1e-9 relative agreement
    assert np.allclose(by_imag(quartic), by_imag(ss), rtol=1e-8, atol=1e-8)


# ---------------------------------------------------------------------------- the derivation

def _numeric(expr_matrix: sp.Matrix, q: RosatelloParams, u: float) -> np.ndarray:
    values = {sym: getattr(q, name) for name, sym in wd.SYMBOLS.items() if name != 'u'}
    values[wd.SYMBOLS['u']] = u
    return np.array(expr_matrix.subs(values).evalf(), dtype=float)


@pytest.fixture(scope='module')
def derived():
    return {1: wd.derive(1), 2: wd.derive(2)}


def test_derived_model1_is_printed_eq23(derived):
    m, c, k = derived[1]
    for got, printed in zip((m[0, 0], c[0, 0], k[0, 0]), wd.printed_model1()):
        assert sp.simplify(got - printed) == 0


def test_derived_model2_vs_printed_eq25(derived):
    m, c, k = derived[2]
    pr = wd.printed_model2()
    S = wd.SYMBOLS
    same = {'gMg': m[0, 0], 'gMf': m[0, 1], 'gKg': k[0, 0], 'fMf': m[1, 1], 'fCg': c[1, 0],
            'fKf': k[1, 1], 'fKg': k[1, 0]}
    for key, got in same.items():
        assert sp.simplify(got - pr[key]) == 0, key
    # correction 1: the m'_R h l term of the rider row is a gamma'' term (symmetric M) ...
    assert sp.simplify(m[1, 0] - pr['fCg_hl']) == 0
    assert sp.simplify(c[1, 0] - (pr['fCg'] + pr['fCg_hl'])) != 0
    # correction 2: the p term of the board row carries the rider's mass m'_R, not m'_B
    _, eta = wd.eps_eta()
    shift = (S['m_R'] - S['m_f'] - S['m_B'] - S['m_f']) * eta * S['p'] / S['a'] * S['h'] * S['u']
    assert sp.simplify(c[0, 0] - pr['gCg'] - shift) == 0
    # no velocity coupling on phi' and no cross stiffness gamma-phi without the ankle torque
    assert c[0, 1] == 0 and c[1, 1] == 0 and k[0, 1] == 0


@pytest.mark.parametrize('overrides', [{}, {'p': 0.04, 'lambda_r': 38 * DEG, 'mu': 0.7,
                                            'W_s': 0.2, 'h': 0.1}])
def test_closed_forms_equal_the_derivation(prm, derived, overrides):
    q = prm.with_overrides(**overrides)
    m_t = wd.derive_model2()
    for u in (0.0, 3.0, 11.0):
        for got, want in zip(model2_matrices(q, u), m_t):
            # exact rational arithmetic against floats: only round-off differences
            assert np.allclose(got, _numeric(want, q, u), rtol=1e-12, atol=1e-10)
        a0, b0, c0 = model1_coefficients(q, u)
        m, c, k = (_numeric(x, q, u)[0, 0] for x in derived[1])
        assert np.allclose([a0, b0, c0], [m, c, k], rtol=1e-12, atol=1e-10)


def test_printed_torque_sign_destabilizes(prm):
    # With Q_2 = [.., -T_B, T_B] as printed, W_s = 0.5 is unstable at every speed, against
    # Fig. 12a ("stable at every speed"); the restoring sign used here reproduces Fig. 12a.
    printed = wd.derive_model2(sign=-1)
    for u in (2.0, 5.0, 10.0, 20.0):
        pm = second_order_poles(*(_numeric(x, prm, u) for x in printed))
        assert pm.margin > 0.0
        assert model2_poles(prm, u).margin < 0.0


# --------------------------------------------------------------- Model 1 claims (paper, MODEL.md)

def test_speed_removes_static_instability_but_adds_no_damping(prm):
    u_cr = model1_critical_speed(prm)
    for u in (0.2, 0.8, 0.99 * u_cr):
        pm = model1_poles(prm, u)
        assert pm.margin > 0 and np.all(pm.poles.imag == 0)   # a real unstable pole
        assert model1_stability(prm, u) == 'unstable'
    for u in (1.01 * u_cr, 5.0, 20.0):
        pm = model1_poles(prm, u)
        # symmetric board: B0 = 0 exactly, so the roots are exactly imaginary (marginal)
        assert np.all(pm.poles.real == 0) and model1_stability(prm, u) == 'marginal'


def test_rider_forward_stable_backward_unstable_at_every_speed(prm):
    forward, backward = prm.with_overrides(p=0.05), prm.with_overrides(p=-0.05)
    u_cr = model1_critical_speed(prm)
    # the stability boundary found by root finding on the margin is C0 = 0 for p > 0
    boundary = critical_speeds(lambda u: model1_poles(forward, u).margin, 0.05, 20.0, 0.05,
                               direction=-1)
    assert boundary == pytest.approx([u_cr], abs=1e-9)
    for u in np.linspace(0.05, 20.0, 60):
        assert model1_poles(backward, u).margin > 0
        assert (model1_poles(forward, u).margin < 0) == (u > u_cr)
    for p in np.linspace(-0.1, 0.1, 9):                 # Fig. 10 range at 18 km/h
        if p != 0:
            want = 'stable' if p > 0 else 'unstable'
            assert model1_stability(prm.with_overrides(p=float(p)), PAPER_SPEED) == want


def test_pivot_angles_and_truck_tightening(prm):
    for lam_r in np.arange(25, 76, 5):                  # Fig. 8: lambda_f = 45 deg
        if lam_r != 45:
            want = 'stable' if lam_r < 45 else 'unstable'
            got = model1_stability(prm.with_overrides(lambda_r=float(lam_r) * DEG), PAPER_SPEED)
            assert got == want, lam_r
    for mu in (0.5, 0.7, 0.9, 1.1, 1.5, 2.0):            # Fig. 9
        want = 'stable' if mu < 1 else 'unstable'
        assert model1_stability(prm.with_overrides(mu=mu), PAPER_SPEED) == want, mu


def test_discriminant_is_not_the_stability_boundary(prm):
    def disc(q, u):
        a0, b0, c0 = model1_coefficients(q, u)
        return b0 * b0 - 4 * a0 * c0

    u_cr = model1_critical_speed(prm)
    forward = prm.with_overrides(p=0.05)
    u_disc = brentq(lambda u: disc(forward, u), u_cr, 20.0, xtol=1e-12)
    # with damping the discriminant vanishes later: here by 1.4 mm/s (B0 is small), far above
    # the 1e-12 m/s root-finding tolerance and the closed form's round-off
    assert u_disc - u_cr > 1e-4
    between = 0.5 * (u_cr + u_disc)  # real, negative roots: stable though the discriminant > 0
    pm = model1_poles(forward, between)
    assert pm.margin < 0 and np.all(pm.poles.imag == 0)
    backward = prm.with_overrides(p=-0.05)
    u_disc_b = brentq(lambda u: disc(backward, u), u_cr, 20.0, xtol=1e-12)
    assert model1_poles(backward, u_disc_b + 1.0).margin > 0   # complex roots, still unstable
    # only without damping (B0 = 0) do the two speeds coincide
    assert disc(prm, u_cr) == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------- Model 2 claims

def test_no_wobble_above_30_percent_somatosensory(prm):
    for w_s in (0.31, 0.4, 0.5, 0.75, 1.0):
        q = prm.with_overrides(W_s=w_s)
        assert model2_critical_wobble_speed(q) is None
        assert model2_critical_wobble_speed(q, u_max=60.0) is None   # nor far beyond 72 km/h


def test_critical_wobble_speed_falls_with_somatosensory_weight(prm):
    speeds = [model2_critical_wobble_speed(prm.with_overrides(W_s=w)) for w in
              (0.2, 0.15, 0.1, 0.05, 0.0)]
    assert all(s is not None for s in speeds)
    assert all(a > b for a, b in zip(speeds, speeds[1:]))
    # Fig. 12b: W_s = 0.15 turns unstable inside 0-72 km/h; the real part crosses zero there
    u15 = speeds[1]
    q = prm.with_overrides(W_s=0.15)
    assert 0 < u15 < 20.0
    assert model2_wobble_pole(q, u15 - 0.1).real < 0
    assert model2_wobble_pole(q, u15 + 0.1).real > 0


@pytest.mark.parametrize('name, low, high, rises', [
    ('k_gamma', 200.0, 300.0, True), ('a', 0.5, 0.7, True),
    ('I_fx', 0.4, 0.6, False), ('lambda', 40 * DEG, 50 * DEG, False)])
def test_critical_wobble_speed_sensitivities(prm, name, low, high, rises):
    base = prm.with_overrides(W_s=0.15)

    def u_crw(v):
        kw = {'lambda_f': v, 'lambda_r': v} if name == 'lambda' else {name: v}
        return model2_critical_wobble_speed(base.with_overrides(**kw))

    lo, hi = u_crw(low), u_crw(high)
    assert lo is not None and hi is not None
    assert (hi > lo) == rises


def test_wobble_frequency_4_to_9_hz(prm):
    onset = []
    for w_s in (0.05, 0.1, 0.15, 0.2):
        q = prm.with_overrides(W_s=w_s)
        u = model2_critical_wobble_speed(q)
        f = model2_wobble_pole(q, u).imag / (2 * math.pi)
        assert 4.0 <= f <= 9.0, (w_s, f)
        onset.append((u, f))
    # "higher the critical wobble speed, higher the oscillation frequency"
    assert sorted(onset) == sorted(onset, key=lambda uf: uf[1])


# ------------------------------------------------------------------ neural delay (extension)

def test_pade_is_all_pass_with_linear_phase():
    a, b, c, d = _pade(0.1, 3)
    for x in (0.1, 0.5):                       # x = omega * delay
        s = 1j * x / 0.1
        g = c @ np.linalg.solve(s * np.eye(3) - a, b) + d
        assert abs(g) == pytest.approx(1.0, abs=1e-12)   # all-pass by construction
        # order-3 Pade phase error grows like x^7: 8e-8 rad at x = 0.5
        assert np.angle(g) == pytest.approx(-x, abs=1e-6)


def test_delayed_poles_solve_the_delayed_characteristic_equation(prm):
    q = prm.with_overrides(W_s=0.15, delay_s=0.004)
    u = 8.0
    a, b, c, d = _pade(q.delay_s, q.pade_order)
    mass, damp, stiff = model2_matrices(q, u)
    bvec = np.array([1.0, -1.0])
    active_k = np.array([-q.K_p * q.W_s, q.K_p])
    active_c = np.array([-q.K_d * q.W_s, q.K_d])
    poles = model2_poles(q, u).poles
    assert poles.size == 4 + q.pade_order
    for s in poles:
        g = c @ np.linalg.solve(s * np.eye(3) - a, b) + d
        # closed loop with the undelayed active torque swapped for its delayed version
        P = mass * s * s + damp * s + stiff + np.outer(bvec, active_k + s * active_c) * (1 - g)
        scale = np.abs(mass * s * s).max() + np.abs(stiff).max() + np.abs(damp * s).max()
        assert abs(np.linalg.det(P)) < 1e-9 * scale ** 2


def test_small_delay_converges_to_paper_model(prm):
    q = prm.with_overrides(W_s=0.15)
    base = model2_poles(q, 10.0).poles
    shifts = []
    for tau in (1e-5, 1e-4):
        slow = model2_poles(q.with_overrides(delay_s=tau), 10.0).poles[:4]
        shifts.append(np.abs(by_imag(slow) - by_imag(base)).max())
    assert shifts[0] < 0.05
    assert shifts[1] / shifts[0] == pytest.approx(10.0, rel=0.05)   # first order in the delay


def test_peterka_delay_destabilizes_the_paper_gains(prm):
    # K_p = 1000, K_d = 100 were tuned without delay; 0.1 s of it leaves no stable speed
    q = prm.with_overrides(delay_s=0.1)
    assert all(model2_poles(q, u).margin > 0 for u in (0.5, 2.0, 5.0, 10.0, 20.0))
    # and the tracked wobble mode of a rider who has none without it (W_s = 0.5) grows from
    # a few m/s (3.1 m/s, where it enters its band already growing)
    assert model2_critical_wobble_speed(prm) is None
    u_crw = model2_critical_wobble_speed(q)
    assert u_crw is not None and 2.0 < u_crw < 8.0
    with pytest.raises(ParameterError, match='delay'):
        model2_charpoly(q, 5.0)


# ----------------------------------------------------------------------------- parameters

def _default_path():
    from skate_ros.core.params import config_path
    return config_path('rosatello.yaml')


def test_config_values(prm):
    assert prm.m_B == 3.0 and prm.m_R == 75.0 and prm.I_Rx == 12.0
    assert prm.lambda_f == pytest.approx(math.pi / 4, abs=1e-15)
    assert prm.W_s + prm.W_v == 1.0
    assert prm.delay_s == 0.0                      # the paper's model by default


@pytest.mark.parametrize('edit, match', [
    (lambda t: t.replace('m_B: 3.0', 'm_B: -3.0'), 'm_B must be positive'),
    (lambda t: t.replace('k_gamma: 250.0', 'k_gamma: .nan'), 'k_gamma must be finite'),
    (lambda t: t.replace('a: 0.6 ', 'a: 0.0 '), 'a must be positive'),
    (lambda t: t.replace('      mu: 1.0', '      mu: 1.0\n      wheel_radius: 0.03'),
     "unknown parameter.*'wheel_radius'"),
    (lambda t: t.replace('      h: 0.07', ''), "missing parameter 'h'"),
    (lambda t: t.replace('W_s: 0.5', 'W_s: 1.5'), 'W_s must be in'),
    (lambda t: t.replace('lambda_r_deg: 45.0', 'lambda_r_deg: 95.0'), 'lambda_r must be in'),
    (lambda t: t.replace('lambda_r_deg: 45.0', 'lambda_r_deg: fast'), 'lambda_r_deg must be'),
])
def test_bad_yaml_names_the_parameter(tmp_path, edit, match):
    path = tmp_path / 'bad.yaml'
    text = _default_path().read_text()
    edited = edit(text)
    assert edited != text
    path.write_text(edited)
    with pytest.raises(ParameterError, match=match):
        RosatelloParams.from_config(path)


def test_overrides_are_validated(prm):
    with pytest.raises(ParameterError, match='m_R must be positive'):
        prm.with_overrides(m_R=-75.0)
    with pytest.raises(ParameterError, match='I_fx'):
        prm.with_overrides(I_fx=20.0)
    with pytest.raises(ParameterError, match='unknown'):
        prm.with_overrides(speed=3.0)
    with pytest.raises(ParameterError, match='not both'):
        RosatelloParams.from_mapping({'lambda_f': 0.7, 'lambda_f_deg': 40.0})


# ------------------------------------------------------------------------ analyzer and CLI

def test_analyzer_state(prm):
    q = prm.with_overrides(W_s=0.15)
    an = WobbleAnalyzer(q)
    st = an.at_speed(12.0)
    assert st.model2_critical_wobble_speed_mps == pytest.approx(10.3236, abs=1e-4)
    assert st.model2_speed_margin_mps == pytest.approx(st.model2_critical_wobble_speed_mps - 12)
    assert st.model2_speed_margin_mps < 0 and st.wobble_pole.real > 0
    assert st.model1_speed_margin_mps == pytest.approx(12.0 - 1.284135561686, abs=1e-9)
    assert 4.0 < st.wobble_frequency_hz < 9.0
    assert st.model1_stability == 'marginal'
    hits = model2_critical_wobble_speed.cache_info().hits
    WobbleAnalyzer(q)
    assert model2_critical_wobble_speed.cache_info().hits == hits + 1   # cached, not rescanned
    for bad in (-1.0, math.nan, math.inf, 'fast'):
        with pytest.raises(DataError, match='speed'):
            an.at_speed(bad)


def test_cli_json(capsys):
    assert cli_main(['wobble', '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['model1']['critical_speed_mps'] == pytest.approx(1.284, abs=5e-4)  # 3 decimals
    assert doc['model2']['critical_speed_mps'] is None
    assert len(doc['model1']['poles']) == 2 and len(doc['model2']['poles']) == 4
    assert all(len(pair) == 2 for pair in doc['model2']['poles'])
    assert doc['model2']['margin'] == pytest.approx(max(re for re, _ in doc['model2']['poles']))


def test_cli_table_and_errors(capsys, tmp_path):
    assert cli_main(['wobble', '--speed', '12']) == 0
    out = capsys.readouterr().out
    assert '1.284 m/s' in out and 'model2' in out
    bad = tmp_path / 'bad.yaml'
    bad.write_text(_default_path().read_text().replace('m_R: 75.0', 'm_R: -75.0'))
    assert cli_main(['wobble', '--config', str(bad)]) == 2
    assert 'ERROR:' in capsys.readouterr().err
    assert cli_main(['wobble', '--speed', 'nan']) == 2
