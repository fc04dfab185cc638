"""The paper audit of Section 3.3: the backstepping sliding mode law, eqs (23)-(45), Theorem 2 and its proof.
"""

import functools

import numpy as np
import sympy as sp

from ehss_design.design import bsmc
from ehss_design.errors import ComputationError
from ehss_design.model import symbolic
from ehss_design.studies.audit.common import _N, _nonnegative, _out, _psd, _s, _same, parse


# ============================================================================ Section 3.3 and Theorem 2

@functools.cache
def _bsmc():
    return bsmc.derive_bsmc()


_RATES = {"x1": "x2", "x2": "x3", "x_d": "dx_d", "dx_d": "ddx_d", "ddx_d": "dddx_d", "dddx_d": "ddddx_d"}


def _ddt(expr):
    """d/dt along (8) of an expression in the states and the reference (f_k, u, x_4 held)."""
    x3_rate = bsmc.f_k + bsmc.R_2 * bsmc.u + bsmc.x4
    rates = {_N[k]: _N[v] for k, v in _RATES.items()}
    rates[_N["x3"]] = x3_rate
    return sp.expand(sum(sp.diff(expr, x) * r for x, r in rates.items()))


def _errors():
    d = _bsmc()
    e1 = _N["x1"] - _N["x_d"]
    e2 = _N["x2"] - d.x2d
    e3 = _N["x3"] - d.x3d
    return e1, e2, e3


def _in_states(expr, X_d=None, V=None):
    """A printed control-design expression in the states (derived virtual controls and surface)."""
    d = _bsmc()
    e1, e2, e3 = _errors()
    subs = {_N["x_2d"]: d.x2d, _N["x_3d"]: d.x3d, _N["dx_2d"]: _ddt(d.x2d)}
    if X_d is not None:
        subs[bsmc.X_d] = parse(X_d)
    expr = expr.subs(subs)
    if V:
        expr = expr.subs(V)
    expr = expr.subs({bsmc.dx_3d: d.dx3d})
    expr = expr.subs({bsmc.e1: e1, bsmc.e2: e2, bsmc.e3: e3, bsmc.S: d.surface, bsmc.e_c4: bsmc.x4 - bsmc.xhat_4})
    return sp.expand(expr)


def _eq23(printed):
    d = _bsmc()
    surface = d.surface
    e1 = sp.diff(surface, bsmc.c1)
    e2 = sp.diff(surface, bsmc.c2)
    e3 = sp.expand(surface - bsmc.c1 * e1 - bsmc.c2 * e2)
    theirs = [_in_states(parse(p)) for p in printed]
    agrees = len(theirs) == 3 and all(_same(a, b) for a, b in zip(theirs, (e1, e2, e3)))
    return _out([e1, e2, e3], agrees,
                "the errors that make up the derived surface S = c1 e1 + c2 e2 + e3 (bsmc.derive_bsmc), "
                "with the derived virtual controls")


def _lyapunov(eq24, eq28, eq35):
    V1 = parse(eq24)
    V2 = parse(eq28, V1=V1)
    return V1, V2, parse(eq35, V2=V2)


def _rate_along_derivation(V):
    """dV/dt along the derived closed-loop error dynamics d[e1, e2, S] = M [e1, e2, S] + b e_c4."""
    d = _bsmc()
    x = sp.Matrix([bsmc.e1, bsmc.e2, bsmc.S])
    rates = d.error_matrix * x + d.error_input * bsmc.e_c4
    return sp.expand(sum(sp.diff(V, xi) * r for xi, r in zip(x, rates)))


def _lyapunov_level(level):
    variables = {0: (bsmc.e1,), 1: (bsmc.e1, bsmc.e2), 2: (bsmc.e1, bsmc.e2, bsmc.S)}[level]

    def check(eq24, eq28, eq35):
        functions = _lyapunov(eq24, eq28, eq35)
        V = functions[level]
        definite = _psd(V, variables) and sp.expand(V).subs({v: 0 for v in variables}) == 0 and \
            sp.Matrix(len(variables), len(variables),
                      lambda i, j: sp.diff(V, variables[i], variables[j])).det() != 0
        rate = _rate_along_derivation(functions[2])
        matches = _same(rate, _bsmc().dV3)
        return _out(V, definite and matches,
                    "positive definite in its errors, and the composed V3 = S^2/2 + V2 has the rate "
                    "bsmc.derive_bsmc derives along the closed loop (eq 38)",
                    positive_definite=definite, composed_rate_matches=matches)
    check.__name__ = f"_lyapunov_V{level + 1}"
    return check


def _eq25(printed, eq24):
    V1 = _in_states(parse(eq24))
    return _out(_ddt(V1), _same(_in_states(parse(printed)), _ddt(V1)),
                "d/dt of the printed V1 along (8), in the states")


def _virtual(attribute):
    def check(printed):
        ours = getattr(_bsmc(), attribute)
        return _out(ours, _same(_in_states(parse(printed)), ours), f"against {attribute} of bsmc.derive_bsmc, "
                    "in the states")
    check.__name__ = f"_virtual_{attribute}"
    return check


def _eq27(printed, eq24):
    ours = _ddt(_in_states(parse(eq24)))
    return _out(ours, _same(_in_states(parse(printed)), ours),
                "d/dt along (8) of the printed V1, in the states, with the derived virtual control x2d")


def _rate_of_v2(printed, eq28, eq24):
    ours = _ddt(_in_states(parse(eq28, V1=parse(eq24))))
    return _out(ours, _same(_in_states(parse(printed)), ours),
                "d/dt along (8) of the printed V2 = V1 + e2^2/2, in the states, with the derived virtual controls")


def _eq33(line2, line3, X_d):
    d = _bsmc()
    second = _same(_in_states(parse(line2)), d.dS)
    third = _same(_in_states(parse(line3), X_d=X_d), d.dS)
    return _out(d.dS, second and third,
                "both lines against dS of bsmc.derive_bsmc, with the printed X_d and the derived (34) for dx_3d",
                second_line_agrees=second, third_line_agrees=third)


def _eq34(printed):
    d = _bsmc()
    theirs = parse(printed)
    literal = _same(theirs, d.dx3d)
    as_third = _same(theirs.subs(bsmc.ddddx_d, bsmc.dddx_d), d.dx3d)
    return _out(d.dx3d, literal,
                "against dx3d of bsmc.derive_bsmc; read literally (four dots, ddddx_d) and as a third derivative",
                literal_agrees=literal, agrees_read_as_third_derivative=as_third,
                literal_difference=_s(sp.expand(theirs - d.dx3d)))


def _eq36(printed, X_d):
    d = _bsmc()
    return _out(d.dV3_before_law, _same(_in_states(parse(printed), X_d=X_d), d.dV3_before_law),
                "against dV3_before_law of bsmc.derive_bsmc, in the states")


def _eq37(printed, X_d):
    d = _bsmc()
    return _out(d.control, _same(_in_states(parse(printed), X_d=X_d), d.control),
                "against the law of bsmc.derive_bsmc (dS = -k3 S + e_c4), in the states")


def _eq38(printed):
    d = _bsmc()
    theirs = parse(printed)
    difference = sp.factor(sp.expand(d.dV3 - theirs))
    return _out(d.dV3, _same(theirs, d.dV3), "against dV3 of bsmc.derive_bsmc (law (37) substituted)",
                derived_minus_printed=_s(difference),
                printed_is_upper_bound=_nonnegative(-difference, (bsmc.e1, bsmc.e2, bsmc.S, bsmc.e_c4)))


def _gains_of(values) -> bsmc.BSMCGains:
    return bsmc.BSMCGains(**{k: float(values[k]) for k in ("k1", "k2", "k3", "c1", "c2")})


def _theorem2(printed, gains):
    d = _bsmc()
    routh = symbolic.routh_array(sp.expand(d.error_polynomial), sp.Symbol("s"))
    derived_region = all(sp.sympify(c).is_positive for c in routh.conditions)
    conditions = [parse(c) for c in printed]
    witnesses = []
    for condition in conditions:
        if not isinstance(condition, sp.core.relational.Relational):
            continue  # e.g. "k1 > 0" is True for the positive gain symbols: nothing to violate
        lhs = condition.lhs
        if not isinstance(lhs, sp.Symbol) or str(lhs) not in gains:
            continue
        values = {k: float(v) for k, v in gains.items()}
        bound = float(condition.rhs.subs({bsmc.BSMC_SYMBOLS[k]: v for k, v in values.items()}))
        values[str(lhs)] = bound / 2 if bound > 0 else 0.0
        if values[str(lhs)] <= 0 or all(bool(sp.sympify(c).subs({bsmc.BSMC_SYMBOLS[k]: v
                                                                 for k, v in values.items()}))
                                        for c in conditions):
            continue
        poles = bsmc.tracking_poles(_gains_of(values))
        witnesses.append({"gains": values, "max_real_pole": max(p.real for p in poles)})
    stable_witnesses = [w for w in witnesses if w["max_real_pole"] < 0]
    equivalent = derived_region and not stable_witnesses
    return _out("all positive gains (Routh conditions of the derived tracking polynomial "
                f"{_s(d.error_polynomial)})", equivalent,
                "the printed conditions against the stability region of the derived nominal error dynamics; "
                "witnesses violate one printed condition at the Section 4 gains",
                derived_region_all_positive=derived_region, witnesses=witnesses,
                routh_conditions=[_s(c) for c in routh.conditions])


_E = (bsmc.e1, bsmc.e2, bsmc.S)


def _eq40_abs(printed, eq38):
    first, second = (parse(p) for p in printed)
    holds = _nonnegative(second - first, _E)
    limit = parse(eq38).subs(bsmc.e_c4, 0)
    return _out(f"{_s(first)} <= {_s(second)}", holds,
                "second line minus first line >= 0 for all real e1, e2, S and positive gains (sign cases)",
                first_line_is_printed_38_at_e_c4_0=_same(first, limit))


def _eq41(printed):
    holds = [_nonnegative(parse(rhs) - parse(lhs), _E) for lhs, rhs in printed]
    return _out(" and ".join(f"{lhs} <= {rhs}" for lhs, rhs in printed), all(holds),
                "right minus left >= 0 for all real e1, e2, S and c1 > 0 (sign cases, squares)", holds=holds)


def _young_bound(expr, eq41):
    """``expr`` with the cross terms e2 S and -c1 e1 e2 replaced by the printed bounds (41)."""
    (_, young1), (_, young2) = eq41
    cross = bsmc.e2 * bsmc.S - bsmc.c1 * bsmc.e1 * bsmc.e2
    return sp.expand(expr - cross + parse(young1) + parse(young2))


def _quadratic_coefficients(expr):
    """``[a, b, c]`` of ``-(a e1^2 + b e2^2 + c S^2)`` (expanded)."""
    expr = sp.expand(expr)
    return [sp.expand(-expr.coeff(v, 2).subs({w: 0 for w in _E})) for v in _E]


def _collected(expr):
    return sp.collect(sp.expand(expr), [v ** 2 for v in _E], sp.factor)


def _eq42(printed, eq40, eq41):
    theirs = parse(printed)
    from_printed = _young_bound(parse(eq40[0]), eq41)
    true_rate = _bsmc().dV3.subs(bsmc.e_c4, 0)
    ours = _young_bound(true_rate, eq41)
    return _out(_collected(ours), _same(theirs, ours),
                "the same Young steps (41) applied to the derived (38) at e_c4 = 0; the printed bound checked "
                "as a consequence of (40)-(41) and as an upper bound of the derived rate",
                follows_from_40_41=_same(theirs, from_printed),
                valid_for_derived_rate=_nonnegative(theirs - true_rate, _E),
                printed_coefficients=[_s(c) for c in _quadratic_coefficients(theirs)],
                derived_coefficients=[_s(c) for c in _quadratic_coefficients(ours)])


def _rate_of(bound, V3):
    """The largest rho with ``-(a e1^2 + b e2^2 + c S^2) <= -rho V3`` for ``V3 = w (e1^2 + e2^2 + S^2)``."""
    coefficients = _quadratic_coefficients(bound)
    weights = {sp.expand(V3).coeff(v, 2) for v in _E}
    if len(weights) != 1 or sp.expand(V3 - weights.copy().pop() * sum(v ** 2 for v in _E)) != 0:
        raise ComputationError(f"V3 = {V3} is not a multiple of e1^2 + e2^2 + S^2")
    return sp.Min(*coefficients) / weights.pop()


def _eq43(printed, eq42, alpha0, eq24, eq28, eq35):
    V3 = _lyapunov(eq24, eq28, eq35)[2]
    rate = parse(alpha0)
    theirs = parse(printed, V3=V3, alpha0=rate)
    ours = -_rate_of(parse(eq42), V3) * V3
    ratio = sp.cancel(ours / theirs)
    # the paper selects the gains so that alpha0 > 0 (line 275): with alpha0 > 0 the printed bound is implied
    positive = sp.Symbol("alpha0_positive", positive=True)
    valid = _nonnegative(sp.expand(theirs - ours).subs(rate, positive), _E)
    return _out(ours, _same(theirs, ours),
                "the largest rate rho with the printed (42) <= -rho V3 for the printed V3, against the printed rate "
                "alpha0 (44)", derived_over_printed_rate=_s(ratio), printed_is_valid_for_alpha0_positive=valid)


def _eq44(printed, gains, eq41, conditions):
    alpha0 = parse(printed)
    # the Young steps (40)-(41) applied to the derived (38) give the sharper rate
    ours_bound = _young_bound(_bsmc().dV3.subs(bsmc.e_c4, 0), eq41)
    V3 = (bsmc.e1 ** 2 + bsmc.e2 ** 2 + bsmc.S ** 2) / 2
    ours = _rate_of(ours_bound, V3)
    symbols = {bsmc.BSMC_SYMBOLS[k]: float(v) for k, v in gains.items()}
    at = {"printed_alpha0": float(alpha0.subs(symbols)), "derived_rate": float(ours.subs(symbols)),
          "best_rate": bsmc.theorem2(_gains_of(gains)).lyapunov_rate}
    # the printed rate holds wherever Theorem 2's printed conditions hold: sample such gains
    names = [bsmc.BSMC_SYMBOLS[k] for k in ("k1", "k2", "k3", "c1", "c2")]
    condition_fns = [sp.lambdify(names, parse(c), modules="math") for c in conditions]
    alpha_fn = sp.lambdify(names, alpha0, modules="math")
    ours_fn = sp.lambdify(names, ours, modules="math")
    rng = np.random.default_rng(11)
    count = holds = sharper = 0
    while count < 300:
        g = 10.0 ** rng.uniform(-1, 3.5, 5)
        if not all(fn(*g) for fn in condition_fns):
            continue
        count += 1
        best = bsmc.theorem2(_gains_of(dict(zip(("k1", "k2", "k3", "c1", "c2"), g)))).lyapunov_rate
        a, r = float(alpha_fn(*g)), float(ours_fn(*g))
        holds += a <= best * (1 + 1e-12)
        sharper += a < r <= best * (1 + 1e-12)
    return _out(ours, _same(alpha0, ours),
                "the printed alpha0 against the rate 2 min(...) the Young steps give on the derived (38); "
                "V3' <= -alpha0 V3 checked as alpha0 <= 2 lambda_min of the derived quadratic form "
                "(bsmc.theorem2) at the Section 4 gains and at 300 random gains satisfying Theorem 2",
                section4=at, valid_at_section4=at["printed_alpha0"] <= at["best_rate"],
                sharper_at_section4=at["printed_alpha0"] < at["derived_rate"] <= at["best_rate"],
                samples=count, valid_samples=holds, sharper_samples=sharper)


def _eq45(printed, eq43):
    t = sp.Symbol("t", positive=True)
    v = sp.Function("v")
    rate = parse(eq43, V3=v(t))
    solution = sp.dsolve(sp.Eq(v(t).diff(t), rate), v(t), ics={v(0): _N["V3_0"]}).rhs
    theirs = parse(printed).subs(symbolic.t, t)
    return _out(solution, _same(theirs, solution),
                "the solution of V' = (printed 43 right-hand side) with V(0) = V3(0) (comparison lemma), sympy dsolve")
