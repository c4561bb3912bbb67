"""Symbolic derivation of Rosatello's linearized skateboard models (Models 1 and 2) with sympy.

From the energies (Rosatello eqs. 11-20) and the no-slip constraints (eq. 6) to matrices
``M q'' + C q' + K q = Q`` in the tilt coordinates (``gamma`` for Model 1, ``[gamma, phi]`` for
Model 2). Steps, each as the paper states them:

1. positions of the board COM ``B`` and rider COM ``R`` (eqs. 13, 19), velocities by time
   differentiation, kinetic and potential energy (eqs. 11-12, 17-18);
2. Euler-Lagrange expressions for the tilt coordinates. The constraints (6) hold no tilt rate,
   so their multipliers drop out of these equations;
3. the constraints solved exactly for ``y_O'`` and ``theta'`` with ``x_O' = u`` constant, the
   steer angles of eq. (5) in them, and both substituted with their time derivatives;
4. linearized in the small quantities ``gamma, phi, theta`` (``u`` is not small).

The heading ``theta`` drops out at first order; :func:`derive` checks this. The printed
equations (23) and (25) are in :func:`printed_model1` and :func:`printed_model2`; the test suite
compares them, and docs/WOBBLE.md lists each difference. The module is used offline and in
tests, never in the 120 Hz path: :mod:`skate_ros.core.wobble.wobble` holds the closed forms.

Run ``python -m skate_ros.core.wobble.wobble_derivation`` to print the derived matrices.
"""
from __future__ import annotations

import functools

import sympy as sp

__all__ = ['SYMBOLS', 'derive', 'derive_model1', 'derive_model2', 'ankle_torque_terms',
           'printed_model1', 'printed_model2']

# Names match RosatelloParams fields; ``u`` is the speed, ``eps``/``eta`` eq. (24)'s shorthands.
_NAMES = ('g m_B m_R a l h p lambda_f lambda_r I_Bx I_Rx m_f I_fx k_gamma mu '
          'K_p K_d K C W_s u')
SYMBOLS: dict[str, sp.Symbol] = {n: sp.Symbol(n, real=True) for n in _NAMES.split()}
S = SYMBOLS
_t = sp.Symbol('t', real=True)
_e = sp.Symbol('e', real=True)  # bookkeeping parameter of the linearization


def eps_eta() -> tuple[sp.Expr, sp.Expr]:
    """Eq. (24): ``eps = (mu+1)/(4 mu) (c_f - c_r mu)``, ``eta = (mu+1)/(2 mu) (c_f + c_r mu)``."""
    mu, cf, cr = S['mu'], sp.tan(S['lambda_f']), sp.tan(S['lambda_r'])
    return (mu + 1) / (4 * mu) * (cf - cr * mu), (mu + 1) / (2 * mu) * (cf + cr * mu)


def _first_order(expr: sp.Expr, scaled: dict) -> sp.Expr:
    """First-order part of ``expr`` in the small quantities (``scaled``: each -> ``e`` * it)."""
    return sp.expand(sp.diff(expr.subs(scaled), _e).subs(_e, 0))


def _constraint_rates(gamma, theta):
    """``y_O'``, ``theta'`` from the constraints (6), ``x_O' = u``, steer angles of eq. (5)."""
    mu, u, a = S['mu'], S['u'], S['a']
    delta_f = sp.atan(sp.tan(S['lambda_f']) * sp.sin((1 + mu) / (2 * mu) * gamma))
    delta_r = sp.atan(sp.tan(S['lambda_r']) * sp.sin((1 + mu) / 2 * gamma))
    yd, thd = sp.symbols('yd thd')
    eqs = [u * sp.sin(theta - delta_f) - yd * sp.cos(theta - delta_f)
           - a / 2 * thd * sp.cos(delta_f),
           u * sp.sin(theta + delta_r) - yd * sp.cos(theta + delta_r)
           + a / 2 * thd * sp.cos(delta_r)]
    sol = sp.solve(eqs, [yd, thd], dict=True)[0]
    return sol[yd], sol[thd]


@functools.lru_cache(maxsize=None)
def derive(model: int) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """Linearized mechanical equations ``M q'' + C q' + K q`` (no ankle torque) of a model.

    Args:
        model: 1 (rider rigid with the board, ``q = [gamma]``) or 2 (rider free about x,
            ``q = [gamma, phi]``, feet moved to the board by eqs. 15-16).

    Returns:
        ``(M, C, K)`` as sympy matrices in :data:`SYMBOLS`; ``C`` and ``K`` depend on ``u``.

    Raises:
        ValueError: ``model`` is not 1 or 2; AssertionError if ``theta`` survives (a
            derivation error, not a user error).
    """
    if model not in (1, 2):
        raise ValueError(f'model must be 1 or 2, got {model!r}')
    x, y, th, ga, ph = (sp.Function(n, real=True)(_t) for n in ('x', 'y', 'theta', 'gamma', 'phi'))
    h, l, p, g = S['h'], S['l'], S['p'], S['g']
    if model == 1:
        m_b, m_r, i_b, i_r = S['m_B'], S['m_R'], S['I_Bx'] + S['I_Rx'], 0
        lean_r, coords = (h + l) * sp.sin(ga), [ga]
        z_r = (h + l) * sp.cos(ga)
    else:
        m_b, m_r = S['m_B'] + S['m_f'], S['m_R'] - S['m_f']          # eq. (15)
        i_b, i_r = S['I_Bx'] + S['I_fx'], S['I_Rx'] - S['I_fx']      # eq. (16)
        lean_r, coords = h * sp.sin(ga) + l * sp.sin(ph), [ga, ph]
        z_r = h * sp.cos(ga) + l * sp.cos(ph)
    # eqs. (13), (19): B and R in the world frame
    r_b = sp.Matrix([x + h * sp.sin(ga) * sp.sin(th), y - h * sp.sin(ga) * sp.cos(th),
                     h * sp.cos(ga)])
    r_r = sp.Matrix([x + lean_r * sp.sin(th) + p * sp.cos(th),
                     y - lean_r * sp.cos(th) + p * sp.sin(th), z_r])
    v_b, v_r = r_b.diff(_t), r_r.diff(_t)
    # eqs. (11), (17); the yaw inertia term I_z theta'^2/2 holds no tilt coordinate or rate,
    # so it never enters the tilt equations and is left out
    kin = (m_b * v_b.dot(v_b) + m_r * v_r.dot(v_r) + i_b * ga.diff(_t) ** 2
           + i_r * (ph.diff(_t) ** 2 if model == 2 else 0)) / 2
    # eqs. (12), (18); the k_phi spring of eq. (18) is the passive ankle stiffness K of eq. (26),
    # added with the ankle torque (see ankle_torque_terms), so it is not counted twice here
    pot = S['k_gamma'] * ga ** 2 / 2 + g * (m_b * r_b[2] + m_r * r_r[2])
    lag_eqs = [sp.diff(kin, c.diff(_t)).diff(_t) - sp.diff(kin, c) + sp.diff(pot, c)
               for c in coords]
    # The constraint rates enter the tilt equations only through their first-order parts (chain
    # rule on d/de at e = 0), so they are linearized before substitution; exact otherwise.
    yd, thd = (_first_order(v, {ga: _e * ga, th: _e * th}) for v in _constraint_rates(ga, th))
    ydd = yd.diff(_t).subs(sp.Derivative(th, _t), thd)
    thdd = thd.diff(_t).subs(sp.Derivative(th, _t), thd)
    rates = {sp.Derivative(x, (_t, 2)): 0, sp.Derivative(y, (_t, 2)): ydd,
             sp.Derivative(th, (_t, 2)): thdd}
    first = {sp.Derivative(x, _t): S['u'], sp.Derivative(y, _t): yd, sp.Derivative(th, _t): thd}
    # symbols standing for the small coordinates and their rates, scaled by e
    small = {}
    for f, n in ((ga, 'ga'), (ph, 'ph')):
        small[sp.Derivative(f, (_t, 2))] = _e * sp.Symbol(n + '_dd')
        small[sp.Derivative(f, _t)] = _e * sp.Symbol(n + '_d')
        small[f] = _e * sp.Symbol(n)
    small[th] = _e * sp.Symbol('th')
    q = [sp.Symbol(n) for n in (['ga'] if model == 1 else ['ga', 'ph'])]
    qd = [sp.Symbol(str(s) + '_d') for s in q]
    qdd = [sp.Symbol(str(s) + '_dd') for s in q]
    rows_m, rows_c, rows_k = [], [], []
    for expr in lag_eqs:
        expr = expr.subs(rates).subs(first)
        expr = expr.subs(small)  # second derivatives first: dict order is kept by subs
        lin = sp.expand(sp.diff(expr, _e).subs(_e, 0))
        if sp.simplify(lin.coeff(sp.Symbol('th'))) != 0:
            raise AssertionError(f'heading theta survives the linearization: {lin}')
        rows_m.append([lin.coeff(v) for v in qdd])
        rows_c.append([lin.coeff(v) for v in qd])
        rows_k.append([lin.coeff(v) for v in q])
        rest = sp.expand(lin - sum(r * v for r, v in zip(rows_m[-1] + rows_c[-1] + rows_k[-1],
                                                          qdd + qd + q)))
        if sp.simplify(rest.subs(sp.Symbol('th'), 0)) != 0:
            raise AssertionError(f'linearization left terms outside M, C, K: {rest}')
    return tuple(sp.Matrix(r).applyfunc(sp.cancel) for r in (rows_m, rows_c, rows_k))


def derive_model1() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """Model 1 (rider rigid with the board): ``(M, C, K)``, each 1x1."""
    return derive(1)


def ankle_torque_terms(sign: int = 1) -> tuple[sp.Matrix, sp.Matrix]:
    """Stiffness and damping that the ankle torque ``T_B`` of eq. (26) adds to Model 2's LHS.

    ``T_B = K_p (phi - W_s gamma) + K_d (phi' - W_s gamma') + K (phi - gamma) + C (phi' - gamma')``
    acts on the board as ``Q_gamma = sign*T_B`` and on the rider as ``Q_phi = -sign*T_B``.
    ``sign = +1`` is the restoring convention used here; ``sign = -1`` is the generalized force
    vector as printed (``Q_2 = [0, 0, 0, -T_B, T_B]``), which makes the controller destabilizing.

    Returns:
        ``(K_T, C_T)``: 2x2 matrices to add to ``K`` and ``C``.
    """
    kp, kd, k, c, ws = S['K_p'], S['K_d'], S['K'], S['C'], S['W_s']
    stiff = sp.Matrix([[-(kp * ws + k), kp + k]])   # T_B = stiff . [gamma, phi] + damp . rates
    damp = sp.Matrix([[-(kd * ws + c), kd + c]])
    b = sp.Matrix([sign, -sign])
    # move Q = b T_B to the left-hand side
    return -b * stiff, -b * damp


def derive_model2(sign: int = 1) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """Model 2 with the ankle torque in the loop: ``(M, C, K)``, each 2x2, ``q = [gamma, phi]``."""
    m, c, k = derive(2)
    k_t, c_t = ankle_torque_terms(sign)
    return m, c + c_t, k + k_t


def printed_model1() -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """Eq. (23) as printed: ``(A0, B0, C0)``."""
    eps, eta = eps_eta()
    m_b, m_r, h, l, p, a, u, g = (S[n] for n in 'm_B m_R h l p a u g'.split())
    big_l = h + l
    return (S['I_Bx'] + S['I_Rx'] + m_r * big_l ** 2 + m_b * h ** 2,
            (m_r * big_l * (eps + eta * p / a) + m_b * h * eps) * u,
            S['k_gamma'] - m_r * g * big_l - m_b * g * h
            + eta * u ** 2 / a * (m_r * big_l + m_b * h))


def printed_model2() -> dict[str, sp.Expr]:
    """Eq. (25) as printed, coefficient by coefficient (LHS; ``T_B`` terms excluded).

    Keys ``'<row><kind><column>'``: row ``g`` (board) or ``f`` (rider), kind ``M``/``C``/``K``.
    The second row's ``m'_R h l`` term is printed on ``gamma'`` (key ``fCg_hl``); ``m_r`` there
    is read as ``m'_R``.
    """
    eps, eta = eps_eta()
    m_bp, m_rp = S['m_B'] + S['m_f'], S['m_R'] - S['m_f']
    m = S['m_B'] + S['m_R']
    h, l, p, a, u, g = (S[n] for n in 'h l p a u g'.split())
    return {
        'gMg': S['I_Bx'] + S['I_fx'] + m * h ** 2, 'gMf': m_rp * h * l,
        'gCg': (m * eps + m_bp * eta * p / a) * h * u,
        'gKg': S['k_gamma'] - m * g * h + m * h * eta * u ** 2 / a,
        'fMf': S['I_Rx'] - S['I_fx'] + m_rp * l ** 2, 'fCg_hl': m_rp * h * l,
        'fCg': m_rp * l * (eps + eta * p / a) * u,
        'fKf': -m_rp * g * l, 'fKg': m_rp * l * eta * u ** 2 / a,
    }


def main() -> int:
    """Print the derived matrices (a record for docs/WOBBLE.md)."""
    eps, eta = sp.symbols('eps eta')
    e_expr, n_expr = eps_eta()
    for model in (1, 2):
        m, c, k = derive_model1() if model == 1 else derive_model2()
        print(f'Model {model}:')
        for name, mat in (('M', m), ('C', c), ('K', k)):
            shown = mat.applyfunc(lambda v: sp.factor(sp.simplify(
                v.subs({sp.tan(S['lambda_f']): sp.Symbol('c_f'),
                        sp.tan(S['lambda_r']): sp.Symbol('c_r')}))))
            print(f'  {name} = {shown.tolist()}')
    print(f'  with eps = {e_expr}, eta = {n_expr}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
