"""The paper audit of Section 3.2: the CFO and the ESO, eqs (8)-(22), Theorem 1 and its proof, Remark 1.
"""

import functools

import numpy as np
import sympy as sp

from ehss_design.design import bsmc, observers
from ehss_design.model import symbolic
from ehss_design.studies.audit.common import EQ15_COUNTEREXAMPLES, _N, _out, _s, _same, parse


# ============================================================================ Section 3.2: the CFO

def _cfo_errors():
    return sp.Matrix([_N["e_c1"], _N["e_c2"], _N["e_c3"], bsmc.e_c4])


def _cfo_rates():
    """dE/dt = A E + B df_u of the derived CFO error system, in e_c1..e_c4."""
    cfo = observers.derive_cfo()
    return cfo.A * _cfo_errors() + cfo.B * _N["df_u"]


def _observer_args():
    z = [_N[f"z{k}"] for k in range(1, 5)]
    x = [_N["x1"], _N["x2"], _N["x3"]]
    return z, x


def _eq8(printed):
    cfo = observers.derive_cfo()
    return _out("df_u", _same(parse(printed), _N["df_u"]),
                "x4 = f_u, so dx4/dt = df_u, the input of the derived error system (observers.derive_cfo)",
                input_column=_s(cfo.B))


def _eq9(printed):
    z, x = _observer_args()
    L_e = parse(printed["L_e"])
    f_k = parse(printed["f_k"])
    dz = [parse(p, L_e=L_e, f_k=f_k) for p in printed["dz"]]
    f_hat = parse(printed["fhat_u"], L_e=L_e)
    lam, l1, l2, l3 = observers.lam, observers.l1, observers.l2, observers.l3
    ours = list(observers.cfo_derivatives(*z, *x, symbolic.u, l1, l2, l3, lam, _N["R_1"], _N["R_2"]))
    ours_hat = observers.cfo_estimate(*z, *x, l1, l2, l3)
    agrees = len(dz) == 4 and all(_same(a, b) for a, b in zip(dz, ours)) and _same(f_hat, ours_hat)
    return _out(ours + [ours_hat], agrees,
                "against observers.cfo_derivatives and cfo_estimate (the observer the engine runs), called with "
                "sympy symbols")


def _eq10(printed, eq9):
    z, x = _observer_args()
    L_e = parse(eq9["L_e"])
    estimates = [parse(p, L_e=L_e) for p in printed]
    ours = z[:3] + [observers.cfo_estimate(*z, *x, observers.l1, observers.l2, observers.l3)]
    agrees = len(estimates) == 4 and all(_same(a, b) for a, b in zip(estimates, ours))
    return _out(ours, agrees, "the estimates of the derived error state [x1 - z1, x2 - z2, x3 - z3, x4 - fhat_u] "
                "(observers.derive_cfo), with L e_c of printed (9)")


def _eq11(printed):
    ours = list(_cfo_rates()[:3])
    agrees = len(printed) == 3 and all(_same(parse(p), d) for p, d in zip(printed, ours))
    return _out(ours, agrees, "first three rows of the derived error system A E + B df_u")


def _eq12(printed):
    ours = sp.expand(_N["df_u"] - _cfo_rates()[3])  # xhat4' = x4' - e4'
    return _out(ours, _same(parse(printed), ours), "xhat4' = df_u - e_c4' with e_c4' from the derived error system")


def _eq13(printed):
    cfo = observers.derive_cfo()
    theirs = parse(printed, A_c=cfo.A, E_c=_cfo_errors(), B=cfo.B)
    ours = _cfo_rates()
    as_rate = parse(printed, A_c=cfo.A, E_c=_cfo_errors(), B=cfo.B, fhat_u=_N["df_u"])
    return _out("A_c*E_c + B*df_u", _same(theirs, ours),
                "printed (13) with the derived A_c, B against the derived error rates",
                printed_minus_derived=_s(sp.simplify(theirs - ours)), agrees_read_as_df_u=_same(as_rate, ours))


def _eq14(attribute):
    def check(printed):
        derived = getattr(observers.derive_cfo(), attribute)
        return _out(derived, _same(parse(printed), derived), f"against {attribute} of observers.derive_cfo")
    check.__name__ = f"_eq14_{attribute}"
    return check


def _routh():
    return observers.observer_routh("cfo")


def _eq15_first(printed):
    ours = _routh().conditions[2]
    return _out(ours, _same(parse(printed[0]), ours),
                "against the s^2 Routh entry of the derived (16) times l1 > 0 (observers.observer_routh)")


def _cfo_polynomial_roots(gains):
    cfo = observers.derive_cfo()
    subs = dict(zip((observers.l1, observers.l2, observers.l3, observers.lam), gains))
    coefficients = [float(c.subs(subs)) for c in sp.Poly(cfo.polynomial, symbolic.s).all_coeffs()]
    return np.roots(coefficients)


def _eq15_second(printed):
    ours = _routh().conditions[3]
    theirs = parse(printed[1])
    gains = (observers.l1, observers.l2, observers.l3, observers.lam)
    examples = []
    for g in EQ15_COUNTEREXAMPLES:
        subs = dict(zip(gains, g))
        roots = _cfo_polynomial_roots(g)
        examples.append({"gains": dict(zip(("l1", "l2", "l3", "lambda"), g)),
                         "printed": [float(parse(p).subs(subs)) for p in printed],
                         "derived": float(ours.subs(subs)), "max_real_root": float(max(roots.real))})
    return _out(ours, _same(theirs, ours),
                "against the numerator of the s^1 Routh entry of the derived (16) (the Hurwitz condition "
                "a1 a2 a3 - a3^2 - a1^2 a4); counterexamples evaluated with numpy roots",
                printed_minus_derived=_s(sp.factor(sp.expand(theirs - ours))), counterexamples=examples)


def _routh_rows(indices, label):
    def check(printed):
        routh = _routh()
        agree, rows = [], []
        for k in indices:
            theirs = [parse(e) for e in printed[k]]
            ours = list(routh.rows[k])
            while len(ours) > 1 and ours[-1] == 0:
                ours.pop()
            while len(theirs) > 1 and theirs[-1] == 0:
                theirs.pop()
            same = len(theirs) == len(ours) and all(_same(a, b) for a, b in zip(theirs, ours))
            ratio = [_s(sp.factor(sp.cancel(a / b))) if b != 0 else "" for a, b in zip(theirs, ours)]
            agree.append(same)
            rows.append({"power": len(routh.rows) - 1 - k, "agrees": same, "derived": _s(ours),
                         "printed_over_derived": ratio})
        return _out("; ".join(r["derived"] for r in rows), all(agree),
                    f"Routh rows {label} against the Routh array of the derived (16) (model.symbolic.routh_array)",
                    rows=rows)
    check.__name__ = f"_routh_{label.replace(', ', '_')}"
    return check


@functools.cache
def _transfer(observer: str):
    """E_j/F (j = 1..4) of ``observer``'s error system, E/F = s C (sI - A)^-1 B, factored."""
    system = observers.derive_cfo() if observer == "cfo" else observers.derive_eso()
    s = symbolic.s
    column = (s * sp.eye(4) - system.A).LUsolve(system.B)
    return tuple(sp.factor(sp.cancel(s * column[j])) for j in range(4))


def _zeros_at_origin(expr) -> int:
    num, den = sp.fraction(sp.cancel(sp.together(expr)))
    s = symbolic.s
    return min(m[0] for m in sp.Poly(num, s).monoms()) - min(m[0] for m in sp.Poly(den, s).monoms())


def _steady_state(expr, orders=range(5)):
    """lim e(t) for f_u = t^k/k!, k in ``orders`` (final value theorem; stable error system)."""
    s = symbolic.s
    n = _zeros_at_origin(expr)
    num, den = sp.fraction(sp.cancel(sp.together(expr / s ** n)))
    out = []
    for k in orders:
        out.append(sp.Integer(0) if n > k else (sp.oo if n < k else sp.factor(num.subs(s, 0) / den.subs(s, 0))))
    return tuple(out)


@functools.cache
def _tracking_api():
    """``analysis.tracking.derive_tracking`` where that module imports (it is being ported), else None.

    Imported here rather than at module import: analysis.tracking pulls in python-control.
    """
    try:
        from ehss_design.analysis.tracking import derive_tracking
    except ImportError:  # pragma: no cover - depends on the state of analysis.tracking
        return None
    return derive_tracking


@functools.cache
def _tracking(observer: str) -> dict:
    """System type and steady-state errors of the disturbance estimate (E = f_u - fhat_u)."""
    own = _transfer(observer)[3]
    ours = {"system_type": _zeros_at_origin(own), "steady_state_errors": _steady_state(own),
            "source": "observers error system, E/F = s C (sI - A)^-1 B"}
    derive_tracking = _tracking_api()
    if derive_tracking is not None:
        other = derive_tracking(observer)
        ours = {"system_type": int(other.system_type), "steady_state_errors": tuple(other.steady_state_errors),
                "source": "analysis.tracking.derive_tracking",
                "second_derivation_agrees": int(other.system_type) == ours["system_type"]}
    return ours


_ERROR_INDEX = {"e_c1": 0, "e_c2": 1, "e_c3": 2, "e_c4": 3}


def _theorem1(printed, vanishing):
    orders = range(int(vanishing))  # f_u^(n) = 0: f_u a polynomial of degree < n
    index = _ERROR_INDEX[printed["error"]]
    transfers = _transfer("cfo")
    errors = _steady_state(transfers[index], orders)
    limit = parse(printed["limit"])
    states = {f"e_c{j + 1}": [_s(e) for e in _steady_state(transfers[j], orders)] for j in range(4)}
    return _out(f"lim {printed['error']} = {_s(list(errors))} for f_u = t^k/k!, k < {int(vanishing)}",
                all(_same(e, limit) for e in errors),
                "final value theorem on E_j/F = s (sI - A)^-1 B of the derived error system",
                steady_state_errors=states)


def _system_type(observer):
    def check(printed_type, printed_orders):
        t = _tracking(observer)
        zero = [k for k, e in enumerate(t["steady_state_errors"]) if e == 0]
        return _out(f"type {t['system_type']}; zero steady-state error for orders {zero}",
                    t["system_type"] == int(printed_type),
                    f"zeros at s = 0 of E/F ({t['source']})", system_type=t["system_type"], source=t["source"],
                    second_derivation_agrees=t.get("second_derivation_agrees"),
                    zero_error_orders=zero, printed_orders_hold=set(printed_orders) <= set(zero),
                    steady_state_errors=[_s(e) for e in t["steady_state_errors"]])
    check.__name__ = f"_system_type_{observer}"
    return check


@functools.cache
def _noise_transfer(observer: str):
    """fhat/N of x1 measurement noise N (other sensors, plant and u at zero), symbolic in the gains."""
    s = symbolic.s
    Z = sp.symbols("Z1:5")
    n = sp.Symbol("N_x1")
    zero = sp.Integer(0)
    if observer == "cfo":
        rates = observers.cfo_derivatives(*Z, n, zero, zero, zero, observers.l1, observers.l2, observers.l3,
                                          observers.lam, zero, zero)
        f_hat = observers.cfo_estimate(*Z, n, zero, zero, observers.l1, observers.l2, observers.l3)
    else:
        rates = observers.eso_derivatives(*Z, n, zero, zero, observers.le1, observers.le2, observers.le3,
                                          observers.le4, zero, zero)
        f_hat = Z[3]
    (solution,) = sp.linsolve([s * Z[k] - rates[k] for k in range(4)], list(Z))
    return sp.factor(sp.cancel(f_hat.subs(dict(zip(Z, solution))) / n))


def _noise_peak(observer, bandwidth) -> float:
    gains = observers.cfo_gains(bandwidth) if observer == "cfo" else observers.eso_gains(bandwidth)
    tf = _noise_transfer(observer).subs(observers.gain_values(gains))
    fn = sp.lambdify(symbolic.s, tf, modules="numpy")
    w = np.logspace(-1, 3, 3000) * bandwidth
    return float(np.max(np.abs(fn(1j * w))))


def _noise(printed, cfo_printed, runs):
    w = float(cfo_printed["omega"])
    peaks = {o: _noise_peak(o, w) for o in observers.OBSERVERS}
    lower = min(peaks, key=peaks.get)
    data = {"peak_gain": peaks, "bandwidth": w, "tf": {o: _s(_noise_transfer(o)) for o in observers.OBSERVERS}}
    comparison = runs.observers
    if comparison is not None:
        data["observer_comparison_peak_gain"] = {
            o: getattr(getattr(comparison, o).noise.get("x1"), "peak_gain", None) for o in observers.OBSERVERS}
    return _out(f"{lower} (peak |fhat/n_x1| {peaks['cfo']:.4g} CFO, {peaks['eso']:.4g} ESO)", lower == printed,
                "peak over frequency of the x1-noise-to-estimate transfer functions of the observer equations "
                "at the printed bandwidth", **data)


def _remark1(printed, solution):
    omega = sp.Symbol("omega", positive=True)
    subs = {observers.SYMBOLS[k]: parse(v).subs(symbolic.omega, omega) for k, v in solution.items()}
    conditions = [sp.factor(c.subs(subs)) for c in _routh().conditions[1:]]
    positive = all(c.is_positive for c in conditions)
    return _out(conditions, positive == bool(printed),
                "the Routh conditions of the derived (16) at the printed (22), for omega > 0",
                conditions=[_s(c) for c in conditions])


def _eq20(printed, poles):
    ours = symbolic.desired_polynomial([parse(p) for p in poles])
    theirs = parse(printed)
    return _out(sp.expand(ours), _same(theirs, ours),
                "the printed (20) against the monic polynomial with the printed poles (line 161), "
                "model.symbolic.desired_polynomial", toolkit_pattern_agrees=_same(
                    theirs, symbolic.pattern_polynomial("paper")))


def _placement(eq20):
    return observers.place_cfo(sp.expand(parse(eq20)))


def _eq21(printed, eq20):
    placed = _placement(eq20)
    theirs = [parse(lhs) - parse(rhs) for lhs, rhs in printed]
    ours = [e.lhs - e.rhs for e in placed.equations]
    agrees = len(theirs) == len(ours) and all(_same(a, b) for a, b in zip(theirs, ours))
    return _out([sp.Eq(e.lhs, e.rhs) for e in placed.equations], agrees,
                "coefficients of the derived (16) matched with the printed (20) (observers.place_cfo)")


def _eq22(printed, eq20):
    placed = _placement(eq20)
    gains = observers.derive_cfo().gains
    ours = placed.solutions[0] if placed.solutions else {}
    agrees = bool(ours) and all(_same(parse(printed[g.name]), ours[g]) for g in gains)
    lam = observers.lam
    factors = [_s(f) for f, _ in sp.factor_list(placed.eliminant, lam)[1] if sp.degree(f, lam) > 0]
    return _out({g.name: ours[g] for g in gains} if ours else "none", agrees,
                "the solutions of the derived (21) with positive gains (observers.place_cfo)",
                real_solutions=len(placed.real_solutions()), positive_solutions=len(placed.solutions),
                unique=bool(placed.unique), eliminant_factors=factors)
