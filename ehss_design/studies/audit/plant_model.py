"""The paper audit of Section 2: the plant, eqs (1)-(7) and the constants R1, R2.
"""

import numpy as np
import sympy as sp

from ehss_design.model import plant as plant_equations
from ehss_design.model import symbolic
from ehss_design.model.parameters import PlantParameters
from ehss_design.studies.audit.common import _N, _out, _s, _same, parse


# ============================================================================ Section 2: the plant

def _plant_samples(count=12):
    """Random plants around Table 1 and states, for numeric comparisons with the engine's plant."""
    rng = np.random.default_rng(3)
    base = PlantParameters()
    for _ in range(count):
        p = {k: getattr(base, k) * 10.0 ** rng.uniform(-0.3, 0.3) for k in ("m", "A", "B", "beta_e", "V_t",
                                                                             "C_t", "k_t", "P_s")}
        state = {"v": rng.normal() * 0.2, "P_L": rng.uniform(-0.9, 0.9) * p["P_s"], "u": rng.normal() * 3.0,
                 "f_d": rng.normal() * 1e3}
        yield p, state


def _eq1(printed):
    dd = sp.solve(parse(printed), _N["ddx_p"])
    derived = plant_equations.plant_acceleration(_N["dx_p"], symbolic.P_L, symbolic.f_d, symbolic.m,
                                                 symbolic.A, symbolic.B)
    agrees = len(dd) == 1 and _same(dd[0], derived)
    return _out(f"ddx_p = {_s(derived)}", agrees,
                "printed (1) solved for ddx_p against model.plant.plant_acceleration (the engine's plant); "
                "sympy simplify of the difference")


def _eq2(printed):
    rhs = sp.solve(parse(printed), _N["dP_L"])[0]
    args = (_N["Q_L"], _N["dx_p"], symbolic.P_L, symbolic.beta_e, symbolic.V_t, symbolic.A, symbolic.C_t)
    fn = sp.lambdify(args, rhs, modules="math")
    worst = 0.0
    for p, x in _plant_samples():
        _, _, dP = plant_equations.plant_derivatives(0.0, x["v"], x["P_L"], x["u"], x["f_d"], 0.0, p["m"], p["A"],
                                                     p["B"], p["beta_e"], p["V_t"], p["C_t"], p["k_t"], p["P_s"],
                                                     0.0)
        flow = plant_equations.valve_flow(x["u"], x["P_L"], p["k_t"], p["P_s"])
        value = fn(flow, x["v"], x["P_L"], p["beta_e"], p["V_t"], p["A"], p["C_t"])
        worst = max(worst, abs(value - dP) / max(abs(dP), 1e-300))
    return _out("dP_L of model.plant.plant_derivatives (unperturbed)", worst <= 1e-12,
                "printed (2) evaluated against the engine's plant at 12 random plants and states; "
                "relative tolerance 1e-12", max_relative_difference=worst, samples=12)


def _eq3_QL(printed):
    fn = sp.lambdify((symbolic.k_t, symbolic.u, symbolic.P_s, symbolic.P_L), parse(printed), modules="math")
    worst = 0.0
    for p, x in _plant_samples():
        ours = plant_equations.valve_flow(x["u"], x["P_L"], p["k_t"], p["P_s"])
        value = fn(p["k_t"], x["u"], p["P_s"], x["P_L"])
        worst = max(worst, abs(value - ours) / max(abs(ours), 1e-300))
    return _out("model.plant.valve_flow", worst <= 1e-12,
                "printed (3) against the engine's valve flow at 12 random points with |P_L| < P_s; relative "
                "tolerance 1e-12", max_relative_difference=worst, samples=12)


def _eq4(printed):
    form = symbolic.derive_plant()
    lines = [parse(p, R_1=form.R1, R_2=form.R2, F=form.F) for p in printed]
    x2, x3 = _N["x2"], _N["x3"]
    states = {x2, x3, symbolic.P_L, symbolic.u, symbolic.f_d, _N["df_d"]}
    structure = {"R1 free of the states": not (form.R1.free_symbols & states),
                 "F free of x2 and u": not (form.F.free_symbols & {x2, symbolic.u})}
    agrees = (_same(lines[0], x2) and _same(lines[1], x3) and _same(lines[2], form.jerk)
              and all(structure.values()))
    return _out(["x2", "x3", "R1*x2 + R2*u + F"] if agrees else ["x2", "x3", _s(form.jerk)], agrees,
                "printed (4) with R1, R2, F of model.symbolic.derive_plant against the derived jerk dddx_p "
                "(from eqs 1-3)", **structure)


def _eq5(attribute):
    def check(printed):
        derived = getattr(symbolic.derive_plant(), attribute)
        return _out(derived, _same(parse(printed), derived),
                    f"against {attribute} of model.symbolic.derive_plant (eqs 1-3 differentiated); sympy "
                    "simplify of the difference")
    check.__name__ = f"_eq5_{attribute}"
    return check


def _eq5_F(printed):
    form = symbolic.derive_plant()
    ours = sp.expand(form.F)
    theirs = sp.expand(parse(printed, phi=form.phi))
    df_d = _N["df_d"]
    coefficients = {str(v): {"printed": _s(theirs.coeff(v)), "derived": _s(ours.coeff(v))}
                    for v in (symbolic.P_L, symbolic.f_d, df_d)}
    derived = _N["phi"] * symbolic.P_L + sp.expand(ours - form.phi * symbolic.P_L)
    return _out(derived, _same(theirs, ours),
                "printed F with phi of derive_plant against the derived F, coefficient by coefficient",
                coefficients=coefficients, difference=_s(sp.factor(sp.expand(theirs - ours))))


_SIGN_U = sp.Symbol("sign_u", real=True)


def _sec2_constants(printed):
    form = symbolic.derive_plant()
    coefficient = {"R1": form.R1, "R2": form.R2}
    varying = {name: sorted(str(x) for x in coefficient[name].free_symbols & {symbolic.P_L, symbolic.u})
               for name in printed}
    parts = [f"{n} depends on {', '.join(v)}" if v else f"{n} constant" for n, v in varying.items()]
    return _out("; ".join(parts), not any(varying.values()),
                "free symbols of the derived coefficients among the state P_L and the input u",
                varying=varying, dR2_dP_L=_s(sp.simplify(sp.diff(form.R2.subs(sp.sign(symbolic.u), _SIGN_U),
                                                                  symbolic.P_L))))


def _eq6(printed):
    form = symbolic.derive_plant()
    r1, r2 = form.R1, form.R2
    worst, delta = 0.0, 0.1
    for p, x in _plant_samples():
        subs = {getattr(symbolic, k): v for k, v in p.items()}
        subs.update({symbolic.P_L: x["P_L"], symbolic.u: x["u"], symbolic.f_d: x["f_d"], _N["df_d"]: 0.0})
        R1v = float(r1.subs(subs))
        R2v = float(r2.subs(subs).subs(sp.sign(symbolic.u), float(np.sign(x["u"]))))
        # the engine's perturbed plant (f_d constant at the sample): jerk = (A dP_L - B dv)/m
        _, dv, dP = plant_equations.plant_derivatives(0.0, x["v"], x["P_L"], x["u"], x["f_d"], delta, p["m"],
                                                      p["A"], p["B"], p["beta_e"], p["V_t"], p["C_t"], p["k_t"],
                                                      p["P_s"], R1v)
        jerk = (p["A"] * dP - p["B"] * dv) / p["m"]
        f_u_engine = jerk - R1v * x["v"] - R2v * x["u"]
        F = float(form.F.subs(subs))
        value = float(parse(printed).subs({_N["Delta_R1"]: delta * R1v, _N["Delta_R2"]: delta * R2v,
                                           _N["x2"]: x["v"], symbolic.u: x["u"], _N["F"]: F}))
        worst = max(worst, abs(value - f_u_engine) / max(abs(f_u_engine), 1e-300))
    return _out("jerk of the engine's perturbed plant - (R1 x2 + R2 u)", worst <= 1e-9,
                "printed f_u with Delta R_i = 0.1 R_i against the engine's perturbed plant "
                "(model.plant.plant_derivatives) minus the nominal part, at 12 random points; relative tolerance "
                "1e-9", max_relative_difference=worst, samples=12)


def _eq7(printed, eq6):
    f_u = parse(eq6)
    dx3 = parse(printed["dx3"], f_k=parse(printed["f_k"]), f_u=f_u)
    perturbed = (_N["R_1"] + _N["Delta_R1"]) * _N["x2"] + (_N["R_2"] + _N["Delta_R2"]) * symbolic.u + _N["F"]
    return _out(perturbed, _same(dx3, perturbed),
                "printed (7) with f_k and the printed f_u (6) against the perturbed jerk form (4) with "
                "coefficients R_i + Delta R_i (the engine's perturbation)")
