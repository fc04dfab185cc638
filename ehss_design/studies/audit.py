"""The paper check: every item of the reconciled audit compared with what the toolkit derives or measures.

:data:`~ehss_design.studies.printed.AUDIT` lists the 132 reconciled items and
:data:`~ehss_design.studies.printed.PRINTED` what the paper prints. Each item whose
audited ``check`` is ``symbolic``, ``numeric`` or ``simulation`` has one comparison
function in :data:`CHECKS` (a plain dict built at import): it receives the printed
value(s) it compares, in the order of its keys, and returns what the toolkit
derives or measures and whether the two agree (sympy ``simplify`` of differences,
sign-case and principal-minor proofs of inequalities, relative tolerances for
numbers). Items checked by ``reading`` (cross-references, typos, proof gaps) are
data: their kind and note, ``agrees = None``.

Nothing is simulated here. :func:`audit` takes the simulations the caller made
once (the report's Case 2 :class:`~ehss_design.simulation.SimulationSet` of the
paper's design, optionally a Case 1 set and the observer comparison of
:mod:`ehss_design.analysis.tracking`); an item that needs a run it was not given is
returned as ``unchecked`` with the reason ("needs the report's Case 2 run").

The audited kind and the computed verdict are checked against each other
(:attr:`Audit.inconsistent`): an item of kind ``agrees`` must compare as agreeing,
and an ``error``, ``slip``, ``conservative`` or ``extraction`` item with a symbolic
or numeric check must compare as differing. Where a printed value could be read in
two ways (eq (34)'s four dots) both readings are in ``data``; ``agrees`` is the
literal one.

:func:`coverage` maps equations 1-48, the theorems, their proofs, each Table 1
parameter, each Table 2 value and every entry of
:data:`~ehss_design.studies.printed.NUMBERS` to the items that cover them;
:func:`summary` counts the items by kind.
"""

import collections
import dataclasses
import functools
import itertools
import math
import re

import numpy as np
import sympy as sp
from sympy.physics import units as _units

from ehss_design.design import bsmc, observers
from ehss_design.errors import ComputationError, InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model import symbolic
from ehss_design.model.cache import disk_cached
from ehss_design.model.parameters import PlantParameters
from ehss_design.results import Result
from ehss_design.simulation import metrics
from ehss_design.studies.printed import AUDIT, KINDS, NUMBERS, PARTS, PRINTED

__all__ = ["Comparison", "Audit", "Runs", "Coverage", "Summary", "CHECKS", "Check", "audit", "compare",
           "coverage", "summary", "parse", "consistent", "TABLE2_RTOL", "PERCENT_TOL", "EQ15_COUNTEREXAMPLES",
           "NEEDS_RUN", "NAMES"]

#: Relative tolerance for a Table 2 value reproduced by a run (ours / printed - 1).
TABLE2_RTOL = 0.10
#: A percentage recomputed from a run agrees within this many percentage points.
PERCENT_TOL = 0.05
#: Relative tolerance of numeric comparisons of printed and derived numbers.
REL_TOL = 1e-9
#: "High precision" of the Case 2 closing statement: MAE below this fraction of the amplitude.
HIGH_PRECISION = 1e-3
#: "No phase lag": the largest lag consistent with Table 2 below this [rad].
PHASE_TOL = 1e-3
#: "Accurate" estimate: relative RMS estimation error below this.
ACCURATE_ESTIMATE = 0.01
#: Gains that satisfy both printed inequalities of eq (15) and are unstable (l1, l2, l3, lambda):
#: reviewer A's and reviewer B's counterexamples.
EQ15_COUNTEREXAMPLES = ((3.0, 1.0, 10.0, 2.0), (2.0, 1.0, 4.0, 1.0))
#: Reason recorded for an item that needs a run the caller did not pass.
NEEDS_RUN = {"case2": "needs the report's Case 2 run", "case1": "needs the report's Case 1 run"}
_DIFFERING_KINDS = ("error", "slip", "conservative", "extraction")


# ============================================================================ results

@dataclasses.dataclass(frozen=True)
class Comparison(Result):
    """One audit item: the printed value(s) against what the toolkit derives or measures.

    Attributes
    ----------
    id, item : str
        The audit item (:data:`~ehss_design.studies.printed.AUDIT`).
    equations : tuple of int
        The paper's equations it concerns.
    place : str
        abstract, introduction, section2..section4, equation, theorem, proof, table1, table2, conclusions.
    kind : str
        The audited kind; ``"unchecked"`` when the item needs a run that was not passed
        (``data["audited_kind"]`` keeps the audited one).
    check : str
        symbolic, numeric, simulation or reading.
    printed : str
        What the paper prints (the :data:`PRINTED` entries compared; the reviewers' rendering
        for reading items).
    derived : str
        What the toolkit derives or measures ("" for reading items and missing runs).
    agrees : bool or None
        Computed for symbolic, numeric and simulation checks; None for reading items and
        items whose run is missing.
    note : str
        How the two were compared (method, tolerance); the reviewers' note for reading
        items; the reason for a missing run.
    data : dict
        Numbers behind the verdict.
    """

    id: str
    item: str
    equations: tuple
    place: str
    kind: str
    check: str
    printed: str
    derived: str
    agrees: object
    note: str
    data: dict


@dataclasses.dataclass(frozen=True)
class Runs(Result):
    """The simulations an audit may use, made once by the caller.

    Attributes
    ----------
    case2 : SimulationSet or None
        Case 2 of the paper's design (PID, ESO-BSMC, CFO-BSMC), e.g. the report's own run.
    case1 : SimulationSet or None
        Case 1 of the paper's design.
    observers : ObserverComparison or None
        :func:`ehss_design.analysis.tracking.analyze_observers` for the paper's observers.
    """

    case2: object = None
    case1: object = None
    observers: object = None

    def to_dict(self) -> dict:
        return {"case2": _run_label(self.case2), "case1": _run_label(self.case1),
                "observers": self.observers is not None}


@dataclasses.dataclass(frozen=True)
class Audit(Result):
    """Every audit item compared, in the order of :data:`~ehss_design.studies.printed.AUDIT`.

    Attributes
    ----------
    comparisons : tuple of Comparison
    runs : Runs
        What the comparisons were given.
    inconsistent : tuple of str
        Ids whose computed verdict contradicts the audited kind (see :func:`consistent`).
    """

    comparisons: tuple
    runs: Runs
    inconsistent: tuple

    def comparison(self, item_id: str) -> Comparison:
        for c in self.comparisons:
            if c.id == item_id:
                return c
        raise KeyError(item_id)

    def of_kind(self, kind: str) -> tuple:
        return tuple(c for c in self.comparisons if c.kind == kind)


# ============================================================================ symbols and parsing

def _real(names):
    return {n: sp.Symbol(n, real=True) for n in names.split()}


_PLAIN = _real("x_p dx_p ddx_p dP_L Q_L df_d phi R_1 F Delta_R1 Delta_R2 f_u z1 z2 z3 z4 L_e "
               "e_c1 e_c2 e_c3 fhat_u df_u x_2d x_3d dx_2d V1 V2 V3 V3_0 E_MAE")
_POSITIVE = {n: sp.Symbol(n, positive=True) for n in ("alpha0", "T_s")}
_INDEX = {"e": sp.IndexedBase("e", real=True), "i": sp.Symbol("i", integer=True, positive=True),
          "N": sp.Symbol("N", integer=True, positive=True)}

#: Every name the printed strings use (see :mod:`ehss_design.studies.printed`).
NAMES = {**_PLAIN, **_POSITIVE, **_INDEX, **symbolic.SYMBOLS, **observers.SYMBOLS, **bsmc.BSMC_SYMBOLS}
_N = NAMES


def parse(text, **names):
    """A printed string as a sympy object, in :data:`NAMES` (``names`` override single names)."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return sp.nsimplify(text, rational=True) if isinstance(text, float) else sp.Integer(text)
    if not isinstance(text, str):
        raise InputError("printed", repr(text), "must be a sympy-parsable string or a number")
    return sp.sympify(text, locals={**NAMES, **names})


def _zero(expr) -> bool:
    """``expr`` is identically zero: ``cancel`` decides rational functions exactly, ``simplify`` the rest."""
    if isinstance(expr, sp.MatrixBase):
        return all(_zero(e) for e in expr)
    expr = sp.cancel(sp.expand(expr))
    if expr == 0:
        return True
    if expr.is_rational_function() or _nonzero_somewhere(expr):
        return False
    return sp.simplify(expr) == 0


def _nonzero_somewhere(expr) -> bool:
    """True when ``expr`` is nonzero at a random rational point (so not identically zero)."""
    rng = np.random.default_rng(5)
    point = {}
    for x in expr.free_symbols:
        value = sp.Rational(int(rng.integers(1, 98)), int(rng.integers(1, 90)))
        if x.is_integer:
            value = sp.Integer(int(rng.integers(1, 9)))
        elif not (x.is_positive or x.is_nonnegative):
            value *= int(rng.choice((-1, 1)))
        point[x] = value
    value = expr.subs(point)
    if value.is_Rational:
        return value != 0
    number = sp.N(value, 50)
    return bool(number.is_number and abs(number) > sp.Float("1e-30", 50))


def _same(a, b) -> bool:
    if isinstance(a, sp.MatrixBase) or isinstance(b, sp.MatrixBase):
        a, b = sp.Matrix(a), sp.Matrix(b)
        return a.shape == b.shape and _zero(a - b)
    return _zero(a - b)


def _s(expr) -> str:
    if isinstance(expr, sp.MatrixBase):
        return f"Matrix({sp.sstr(expr.tolist())})"
    if isinstance(expr, (list, tuple)):
        return "[" + ", ".join(_s(e) for e in expr) + "]"
    return sp.sstr(expr, order="lex")


def _close(a, b, rel=REL_TOL) -> bool:
    return math.isclose(float(a), float(b), rel_tol=rel, abs_tol=0.0)


Outcome = collections.namedtuple("Outcome", "derived agrees note data")


def _shown(value):
    """``value`` with every float to 6 significant digits, for the ``derived`` text (``data`` keeps them all)."""
    if isinstance(value, float):
        return float(f"{value:.6g}")
    if isinstance(value, dict):
        return {k: _shown(v) for k, v in value.items()}
    if type(value) in (list, tuple):
        return type(value)(_shown(v) for v in value)
    return value


def _out(derived, agrees, note, **data) -> Outcome:
    return Outcome(derived if isinstance(derived, str) else _s(_shown(derived)), bool(agrees), note, data)


# ============================================================================ inequalities

def _coefficients_nonnegative(expr) -> bool:
    """True when ``expr`` is a polynomial with nonnegative coefficients in positive symbols only."""
    expr = sp.expand(expr)
    if expr.is_number:
        return bool(expr >= 0)
    if not all(x.is_positive for x in expr.free_symbols):
        return False
    try:
        poly = sp.Poly(expr, *sorted(expr.free_symbols, key=str))
    except sp.PolynomialError:
        return False
    return all(c >= 0 for c in poly.coeffs())


def _proved_nonnegative(expr) -> bool:
    expr = sp.expand(expr)
    if expr == 0 or _coefficients_nonnegative(expr):
        return True
    return sp.factor(expr).is_nonnegative is True


def _psd(expr, variables) -> bool:
    """A quadratic form in ``variables`` that is positive semidefinite (all principal minors >= 0)."""
    expr = sp.expand(expr)
    poly = sp.Poly(expr, *variables)
    if poly.total_degree() > 2 or any(sum(m) != 2 for m in poly.monoms()):
        return False
    n = len(variables)
    Q = sp.Matrix(n, n, lambda i, j: sp.Rational(1, 2) * sp.diff(expr, variables[i], variables[j]))
    for size in range(1, n + 1):
        for rows in itertools.combinations(range(n), size):
            if not _proved_nonnegative(Q.extract(list(rows), list(rows)).det()):
                return False
    return True


def _violation(expr, variables, samples=400):
    """A numeric point (real variables, positive other symbols) where ``expr < 0``, or None."""
    rng = np.random.default_rng(7)
    others = sorted(expr.free_symbols - set(variables), key=str)
    fn = sp.lambdify(list(variables) + others, expr, modules="numpy")
    for _ in range(samples):
        point = list(rng.normal(size=len(variables)) * 10.0 ** rng.uniform(-2, 2, len(variables)))
        point += list(10.0 ** rng.uniform(-2, 3, len(others)))
        if float(fn(*point)) < -1e-9 * (1.0 + max(abs(p) for p in point) ** 2):
            return dict(zip([str(v) for v in list(variables) + others], point))
    return None


def _nonnegative(expr, variables) -> bool:
    """``expr >= 0`` for all real ``variables`` and all positive values of the other symbols.

    Absolute values are removed case by case (each variable replaced by ``+/-`` a
    positive symbol); each case is proved by nonnegative coefficients or as a
    positive semidefinite quadratic form. A numeric counterexample gives False; a
    case that neither proof nor sampling decides raises :class:`ComputationError`.
    """
    expr = sp.expand(expr)
    variables = list(variables)
    positives = [sp.Symbol(f"_p{k}", positive=True) for k in range(len(variables))]
    signs = itertools.product((1, -1), repeat=len(variables)) if expr.has(sp.Abs) else [(1,) * len(variables)]
    for sign in signs:
        if expr.has(sp.Abs):
            case = sp.expand(expr.subs({v: s * p for v, s, p in zip(variables, sign, positives)}))
            back = {p: s * v for v, s, p in zip(variables, sign, positives)}
            as_form = sp.expand(case.subs(back))
        else:
            case = as_form = expr
        if _proved_nonnegative(case) or _psd(as_form, variables):
            continue
        if _violation(expr, variables) is not None:
            return False
        raise ComputationError(f"cannot decide whether {expr} >= 0")
    return True


# ============================================================================ the runs

def _run_label(run):
    if run is None:
        return None
    return getattr(getattr(run, "scenario", None), "name", "given")


def _runs(results) -> Runs:
    if results is None:
        return Runs()
    if isinstance(results, Runs):
        runs = results
    elif isinstance(results, dict):
        unknown = set(results) - {"case2", "case1", "observers"}
        if unknown:
            raise InputError("results", ", ".join(sorted(unknown)), "keys are case2, case1 and observers")
        runs = Runs(**results)
    elif hasattr(results, "table") and hasattr(results, "results"):
        runs = Runs(case2=results)
    else:
        raise InputError("results", type(results).__name__, "a Runs, a dict or a Case 2 SimulationSet")
    for name in ("case2", "case1"):
        run = getattr(runs, name)
        if run is None:
            continue
        label = _run_label(run)
        if label != name:
            raise InputError(f"results.{name}", label, f"must be the {name} scenario")
        missing = [c for c in ("pid", "eso", "cfo") if c not in run.results]
        if missing:
            raise InputError(f"results.{name}", ", ".join(missing), "runs of pid, eso and cfo are needed")
        differ = _not_the_paper_design(run)
        if differ:
            raise InputError(f"results.{name}", ", ".join(differ), "must be a run of the paper's design "
                             "(Design.paper()): these settings differ from Section 4 and Table 1")
    return runs


def _not_the_paper_design(run) -> list:
    """Settings of ``run`` (gains of each controller, the plant) that differ from the printed ones."""
    printed = {**PRINTED["Section 4: BSMC gains"], **PRINTED["Section 4: PID gains"],
               **{k: v for k, v in PRINTED["Section 4: CFO gains"].items() if k != "omega"}}
    printed["filter_gain"] = printed.pop("lambda")
    eso = PRINTED["Section 4: ESO gains"]["values"]
    plant = _table1_si(PRINTED["Table 1"], PRINTED["Table 1: units"])
    out = []
    for controller in ("pid", "eso", "cfo"):
        settings = run.results[controller].settings
        expected = {**printed, **eso}
        for k, v in settings.get("gains", {}).items():
            if k in expected and not _close(v, expected[k], 1e-9):
                out.append(f"{controller}.{k}")
        for k, v in settings.get("plant", {}).items():
            if k in plant and not _close(v, plant[k], 1e-9):
                out.append(f"{controller}.plant.{k}")
    return sorted(set(out))


def _rows(run) -> dict:
    return {c: dict(run.table.rows[c]) for c in ("pid", "eso", "cfo")}


def _lag(times, truth, estimate, max_lag=0.02) -> float:
    """Delay [s] that best aligns ``estimate(t)`` with ``truth(t - delay)`` (after the first second)."""
    ts = float(np.mean(np.diff(times)))
    keep = times >= min(1.0, times[-1] / 2)
    f, g = np.asarray(truth)[keep], np.asarray(estimate)[keep]
    shifts = range(0, max(1, int(round(max_lag / ts))) + 1)
    costs = [np.mean((g[k:] - f[:f.size - k]) ** 2) for k in shifts]
    return float(int(np.argmin(costs)) * ts)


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


# ============================================================================ Section 4: parameters, gains, cases

def _perturbation_attribution(printed, table, units):
    form = symbolic.derive_plant()
    coefficient = {"R1": form.R1, "R2": form.R2}
    depends = {c: sorted(p for p in printed["parameters"] if coefficient[c].has(symbolic.SYMBOLS[p]))
               for c in printed["coefficients"]}
    si = _table1_si(table, units)
    subs = {symbolic.SYMBOLS[k]: v for k, v in si.items()}
    R1 = float(form.R1.subs(subs))
    b_share = float((symbolic.B ** 2 / symbolic.m ** 2).subs(subs)) / abs(R1)
    hydraulic = float((form.R1 - symbolic.B ** 2 / symbolic.m ** 2).subs(subs))
    b_for_plus = float(si["m"] * math.sqrt(R1 + 0.1 * abs(R1) - hydraulic))
    return _out("; ".join(f"{c} depends on {', '.join(v) if v else 'neither'}" for c, v in depends.items()),
                all(depends.values()),
                "derived R1, R2 (derive_plant) tested for the printed parameters",
                depends=depends, B_share_of_R1=b_share, B_for_plus_10_percent_R1=b_for_plus,
                B2_over_m2_needed_for_minus_10_percent=R1 - 0.1 * abs(R1) - hydraulic)


_UNITS = {"m": _units.meter, "s": _units.second, "kg": _units.kilogram, "Pa": _units.pascal,
          "MPa": _units.mega * _units.pascal, "V": _units.volt, "N": _units.newton}


def _unit(text):
    text = text.replace("^", "**")
    text = re.sub(r"(?<=[\w)])\s+(?=[\w(])", "*", text)
    return sp.sympify(text, locals=_UNITS)


def _scale(printed_unit, si_unit):
    """Factor from a printed unit to the toolkit's SI unit, or None when the dimensions differ."""
    ratio = _units.convert_to(_unit(printed_unit) / _unit(si_unit),
                              [_units.meter, _units.kilogram, _units.second, _units.ampere])
    return float(ratio) if ratio.is_number else None


_PLANT_FIELDS = {f.name: f for f in dataclasses.fields(PlantParameters)}


def _table1_si(table, units):
    out = {}
    for k, v in table.items():
        scale = _scale(units[k], _PLANT_FIELDS[k].metadata["unit"])
        if scale is None:
            raise InputError(f"Table 1: units.{k}", units[k], f"not a unit of {_PLANT_FIELDS[k].metadata['unit']}")
        out[k] = float(v) * scale
    return out


def _reference_pressure(case2, si):
    """max |P_L| / P_s along the Case 2 reference, P_L = (m x_d'' + B x_d' + f_d)/A from eq (1)."""
    t = symbolic.t
    xd, fd = parse(case2["x_d"]), parse(case2["f_d"])
    fn = sp.lambdify(t, (si["m"] * xd.diff(t, 2) + si["B"] * xd.diff(t) + fd) / si["A"], modules="numpy")
    times = np.linspace(0.0, 2.0, 20001)
    return float(np.max(np.abs(fn(times)))) / si["P_s"]


def _table1(name):
    def core(table, units, case2):
        meta = _PLANT_FIELDS[name].metadata
        scale = _scale(units[name], meta["unit"])
        data = {"unit_scale_to_SI": scale, "toolkit_unit": meta["unit"], "range": [meta["low"], meta["high"]]}
        if scale is None:
            return _out(f"unit {units[name]} is not {meta['unit']}", False, "dimension of the printed unit", **data)
        value = float(table[name]) * scale
        low_ok = value >= meta["low"] if meta["low_inclusive"] else value > meta["low"]
        plausible = bool(low_ok and (meta["high"] is None or value <= meta["high"]))
        data.update(si_value=value, in_range=plausible, toolkit_value=getattr(PlantParameters(), name))
        if not plausible:
            return _out(f"{value:.6g} {meta['unit']}", False, "printed value in the toolkit's SI unit outside the "
                        "toolkit's admissible range (model.parameters.PlantParameters)", **data)
        si = _table1_si(table, units)
        if case2 is not None:
            peak = float(np.max(np.abs(sp.lambdify(symbolic.t, parse(case2["f_d"]), "numpy")(
                np.linspace(0, 2, 2001)))))
            if name == "A":
                data["force_capacity_over_peak_load"] = si["A"] * si["P_s"] / peak
                plausible = plausible and data["force_capacity_over_peak_load"] > 1
            if name == "P_s":
                data["max_P_L_over_P_s_along_reference"] = _reference_pressure(case2, si)
                plausible = plausible and data["max_P_L_over_P_s_along_reference"] < 1
        form = symbolic.derive_plant()
        subs = {symbolic.SYMBOLS[k]: v for k, v in si.items()}
        if name in ("V_t", "beta_e", "m"):
            data["hydraulic_natural_frequency"] = float(form.natural_frequency.subs(subs))
        if name == "B":
            data["B2_over_m2_share_of_R1"] = float(((symbolic.B / symbolic.m) ** 2).subs(subs)) / abs(
                float(form.R1.subs(subs)))
        if name == "k_t":
            data["R2_at_P_L_0"] = float(form.R2.subs(symbolic.P_L, 0).subs(subs))
        return _out(f"{value:.6g} {meta['unit']}", plausible,
                    "printed value in the toolkit's SI unit (dimension checked with sympy.physics.units) within the "
                    "toolkit's admissible range (model.parameters.PlantParameters)", **data)

    if name in ("A", "P_s"):  # these two are also checked against the Case 2 load
        def check(table, units, case2):
            return core(table, units, case2)
    else:
        def check(table, units):
            return core(table, units, None)
    check.__name__ = f"_table1_{name}"
    return check


def _sec4_bsmc(printed, conditions):
    gains = _gains_of(printed)
    subs = {bsmc.BSMC_SYMBOLS[k]: float(v) for k, v in printed.items()}
    satisfied = [bool(parse(c).subs(subs)) for c in conditions]
    poles = bsmc.tracking_poles(gains)
    return _out(f"Theorem 2 conditions {satisfied}; tracking poles {[round(p.real, 4) for p in poles]}",
                all(satisfied) and all(p.real < 0 for p in poles),
                "the printed conditions at the printed gains and the poles of the derived nominal error dynamics "
                "(bsmc.tracking_poles)", conditions=satisfied, poles=[p.real for p in poles],
                toolkit_paper_gains_equal=gains == bsmc.PAPER_GAINS)


def _sec4_cfo(printed):
    w = float(printed["omega"])
    ours = observers.cfo_gains(w, "paper")
    values = {"l1": ours.l1, "l2": ours.l2, "l3": ours.l3, "lambda": ours.filter_gain}
    agree = {k: _close(printed[k], v) for k, v in values.items()}
    return _out(values, all(agree.values()),
                f"observers.cfo_gains(omega = {w:g}): the derived placement (21)-(22); relative tolerance "
                f"{REL_TOL:g}", values=values, agree=agree)


def _sec4_eso(printed):
    w = float(printed["omega"])
    placed = observers.place_eso(sp.expand(parse(printed["pattern"])))
    gains = observers.derive_eso().gains
    formulas = {g.name: _same(parse(printed["formulas"][g.name]), placed.solutions[0][g]) for g in gains}
    values = observers.eso_gains(w, "paper").to_dict()
    numbers = {k: _close(printed["values"][k], v) for k, v in values.items()}
    return _out(values, all(formulas.values()) and all(numbers.values()),
                "formulas against observers.place_eso of the printed pattern; values against eso_gains(omega)",
                formulas_agree=formulas, values_agree=numbers, values=values)


def _gain_ratio(printed, cfo_printed):
    w = float(cfo_printed["omega"])
    cfo = {str(k): v for k, v in observers.gain_values(observers.cfo_gains(w, "paper")).items()}
    eso = {str(k): v for k, v in observers.gain_values(observers.eso_gains(w, "paper")).items()}
    kc, ke = max(cfo, key=cfo.get), max(eso, key=eso.get)
    ratio = eso[ke] / cfo[kc]
    return _out(f"{ratio:.6g} ({ke}/{kc})", _close(printed, ratio, 1e-6),
                "largest ESO gain over largest CFO gain at the printed bandwidth; relative tolerance 1e-6",
                ratio=ratio, largest=[ke, kc])


def _case1(printed, case2):
    t = symbolic.t
    xd = parse(printed["x_d"])
    start = sp.limit(xd, t, 0)
    end = sp.limit(xd, t, sp.oo)
    agree = _same(start, parse(printed["x_d(0)"])) and _same(end, parse(printed["x_d(inf)"]))
    amplitude = {k: float(sp.Abs(parse(c["f_d"]).subs(t, sp.Rational(1, 2)))) for k, c in
                 (("case1", printed), ("case2", case2))}
    return _out(f"x_d(0) = {start}, x_d(inf) = {end}", agree,
                "limits of the printed x_d", derivatives_at_0=[float(xd.diff(t, k).subs(t, 0)) for k in (1, 2, 3)],
                peak_load=amplitude)


def _case2(printed, table, units):
    si = _table1_si(table, units)
    t = symbolic.t
    peak = float(np.max(np.abs(sp.lambdify(t, parse(printed["f_d"]), "numpy")(np.linspace(0, 2, 2001)))))
    ratio = _reference_pressure(printed, si)
    return _out(f"max |P_L|/P_s along x_d = {ratio:.3f}; peak f_d/A = {peak / si['A'] / 1e6:.3f} MPa", ratio < 1,
                "eq (1) along the printed reference with the printed load and Table 1: the valve law (3) needs "
                "|P_L| < P_s", max_P_L_over_P_s=ratio, peak_load_pressure_over_P_s=peak / si["A"] / si["P_s"])


# ============================================================================ Section 4: indices and Table 2

def _sum_value(expr, errors, ts):
    """Evaluate a printed index (Sums over e[i], i = 1..N) on samples ``errors`` (e[1..N])."""
    i, e, N = _INDEX["i"], _INDEX["e"], _INDEX["N"]
    n = len(errors)
    a = sp.Symbol("_a", real=True)

    def total(s):
        f = s.function.subs(e[i], a)
        fn = sp.lambdify((i, a), f.subs({N: n, _N["T_s"]: ts}), modules="numpy")
        index = np.arange(1, n + 1)
        return float(np.sum(fn(index, np.asarray(errors)) * np.ones(n)))

    expr = expr.subs({N: n, _N["T_s"]: ts})
    for s in sorted(expr.atoms(sp.Sum), key=lambda x: len(str(x))):
        expr = expr.subs(s, total(s))
    return float(expr)


def _test_signal(ts, duration=2.0):
    times = np.arange(0, int(round(duration / ts)) + 1) * ts
    return times, 1e-3 * np.sin(np.pi * times) + 2e-4 * np.cos(7 * times) + 1e-4


def _eq46(printed):
    times, error = _test_signal(1e-3)
    value = _sum_value(parse(printed), error[1:], 1e-3)
    standard = float(np.mean(np.abs(error[1:])))
    toolkit = metrics.tracking_metrics(times, error).mae
    return _out(f"{standard:.10g}", _close(value, standard),
                "printed (46) evaluated on a test signal against mean(|e1(i)|), i = 1..N", printed_value=value,
                toolkit_mae=toolkit)


def _eq47(printed, mae, runs):
    times, error = _test_signal(1e-3)
    a = np.abs(error[1:])
    m = float(_sum_value(parse(mae), error[1:], 1e-3))
    value = _sum_value(parse(printed).subs(_N["E_MAE"], m), error[1:], 1e-3)
    rms = float(np.sqrt(np.mean(error[1:] ** 2)))
    # identity (47)^2 = RMS^2 - MAE^2, symbolically for five samples
    e = sp.symbols("q1:6", real=True)
    n = len(e)
    mean_abs = sum(sp.Abs(x) for x in e) / n
    printed_sq = sum((sp.Abs(x) - mean_abs) ** 2 for x in e) / n
    rms_sq = sum(x ** 2 for x in e) / n
    identity = _zero(sp.expand(printed_sq - (rms_sq - mean_abs ** 2)).subs({sp.Abs(x) ** 2: x ** 2 for x in e}))
    constant = _sum_value(parse(printed).subs(_N["E_MAE"], 2.0), [2.0] * 5, 1.0)
    data = {"printed_value": value, "rms": rms, "std_of_abs": float(np.std(a)), "identity_eq47_sq_rms_sq_minus_mae_sq":
            identity, "eq47_of_constant_error_2": constant,
            "toolkit_rmse_eq47": metrics.tracking_metrics(times, error).rmse_eq47}
    if runs.case2 is not None:
        rows = _rows(runs.case2)
        data["run"] = {c: {"rmse_eq47": r["rmse_eq47"], "rmse": r["rmse"], "mae": r["mae"],
                           "eq47_below_mae": r["rmse_eq47"] < r["mae"], "eq47_below_rms": r["rmse_eq47"] < r["rmse"]}
                       for c, r in rows.items()}
    return _out(f"RMS = sqrt(mean(e1(i)^2)) = {rms:.6g}; printed (47) = std(|e1|) = {value:.6g}", _close(value, rms),
                "printed (47) against the RMS on a test signal; the identity (47)^2 = RMS^2 - MAE^2 by sympy", **data)


def _eq48(printed, runs):
    rows = []
    for ts in (1e-3, 1e-4):
        times, error = _test_signal(ts)
        value = _sum_value(parse(printed), error[1:], ts)
        integral = metrics.tracking_metrics(times, error).itae
        rows.append({"T_s": ts, "printed": value, "integral": integral, "printed_times_T_s_over_integral":
                     value * ts / integral})
    data = {"test_signal": rows}
    if runs.case2 is not None:
        data["run"] = {c: r["itae_eq48"] * runs.case2.results[c].metrics.sample_period / r["itae"]
                       for c, r in _rows(runs.case2).items()}
    agrees = all(_close(r["printed"], r["integral"], 1e-3) for r in rows)
    return _out("int t |e1| dt ~ sum i T_s |e1(i)| T_s", agrees,
                "printed (48) against the integral ITAE (trapezoidal, metrics.tracking_metrics) on a test signal at "
                "two steps; relative tolerance 1e-3", **data)


_METRICS = ("mae", "rmse_eq47", "itae_eq48")


def _improvement(rows, metric, base):
    return metrics.improvement(rows["cfo"][metric], rows[base][metric])


def _decimals(value) -> int:
    text = repr(float(value))
    return len(text.split(".")[1]) if "." in text and "e" not in text else 0


def _percent(metric, base, entry=None):
    def check(printed, cfo, baseline):
        claimed = float(printed[entry] if entry else printed)
        ours = metrics.improvement(float(cfo[metric]), float(baseline[metric]))
        half = 0.5 * 10.0 ** -_decimals(claimed)
        return _out(f"{ours:.4f} %", abs(ours - claimed) <= half + 1e-12,
                    f"100 (1 - CFO-BSMC/{base}) of the printed Table 2 {metric}; agrees when it rounds to the printed "
                    f"digits (half a unit of the last digit, {half:g})", percent=ours,
                    rounded=round(ours, _decimals(claimed)))
    check.__name__ = f"_percent_{metric}_{base}"
    return check


def _increased(printed, cfo, pid_row, eso_row):
    rows = {"pid": pid_row, "eso": eso_row}
    change = {b: 100.0 * (float(cfo["mae"]) / float(rows[b]["mae"]) - 1.0) for b in printed}
    agree = {b: abs(change[b] - float(printed[b])) <= 0.005 + 1e-12 for b in printed}
    return _out("; ".join(f"vs {b}: {change[b]:+.4f} %" for b in printed), all(agree.values()),
                "signed change of CFO-BSMC's MAE, 100 (CFO/base - 1), of the printed Table 2 against the printed "
                "increase", change=change)


def _accuracy(printed, cfo, pid_row, eso_row):
    rows = {"pid": pid_row, "eso": eso_row}
    factor = {b: float(rows[b]["mae"]) / float(cfo["mae"]) for b in printed}
    claimed = {b: 1.0 + float(printed[b]) / 100.0 for b in printed}
    return _out("; ".join(f"vs {b}: accuracy (1/MAE) x {factor[b]:.4g}" for b in printed),
                all(_close(claimed[b], factor[b], 1e-3) for b in printed),
                "accuracy read as 1/MAE: the factor of the printed Table 2 against 1 + printed %/100",
                accuracy_factor=factor, printed_factor=claimed,
                mae_reduction={b: _improvement({"cfo": cfo, b: rows[b]}, "mae", b) for b in printed})


def _phase_lag(printed, cfo, case2):
    t = symbolic.t
    xd = parse(case2["x_d"])
    amplitude = float(sp.maximum(xd, t, sp.Interval(0, 2)))
    bound = math.pi * float(cfo["mae"]) / (2.0 * amplitude)
    return _out(f"any lag <= {bound:.4g} rad ({math.degrees(bound):.3g} deg)", bound - float(printed) <= PHASE_TOL,
                "if all of CFO-BSMC's error were a lag d of the sinusoid, MAE = A (2/pi) d: the bound from the "
                f"printed Table 2 against the printed lag, tolerance {PHASE_TOL:g} rad", bound_rad=bound,
                amplitude=amplitude)


def _all_smallest(printed, pid_row, eso_row, cfo):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    smallest = {m: min(rows, key=lambda c: rows[c][m]) for m in _METRICS}
    holds = all(v == "cfo" for v in smallest.values())
    return _out(smallest, holds == bool(printed), "smallest of each printed Table 2 column", smallest=smallest)


def _ordering(printed, pid_row, eso_row, cfo):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    orders = {m: sorted(rows, key=lambda c: rows[c][m]) for m in ("mae", "itae_eq48")}
    return _out(orders, all(o == list(printed) for o in orders.values()),
                "controllers sorted by the printed Table 2 MAE and ITAE", orders=orders)


def _closing(printed, cfo, case2):
    xd = parse(case2["x_d"])
    amplitude = float(sp.maximum(xd, symbolic.t, sp.Interval(0, 2)))
    relative = float(cfo["mae"]) / amplitude
    return _out(f"MAE / amplitude = {relative:.3g}", (relative <= HIGH_PRECISION) == bool(printed),
                f"CFO-BSMC's printed MAE over the printed amplitude; high precision below {HIGH_PRECISION:g}",
                relative_mae=relative)


def _rms_below_mae(pid_row, eso_row, cfo, runs):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    implied = {c: math.hypot(float(r["mae"]), float(r["rmse_eq47"])) for c, r in rows.items()}
    below = {c: float(r["rmse_eq47"]) < float(r["mae"]) for c, r in rows.items()}
    data = {"printed_below_mae": below, "implied_rms": implied,
            "eq47_over_mae": {c: float(r["rmse_eq47"]) / float(r["mae"]) for c, r in rows.items()},
            "true_rms_reduction": {b: metrics.improvement(implied["cfo"], implied[b]) for b in ("pid", "eso")}}
    if runs.case2 is not None:
        data["run_eq47_below_mae"] = {c: r["rmse_eq47"] < r["mae"] for c, r in _rows(runs.case2).items()}
    return _out("a true RMS is >= MAE; printed E_RMSE < E_MAE for " + ", ".join(c for c, v in below.items() if v),
                not any(below.values()), "each printed E_RMSE against RMS >= MAE (Cauchy-Schwarz)", **data)


def _cfo_ratio(cfo, case2, runs):
    mae, std = float(cfo["mae"]), float(cfo["rmse_eq47"])
    need = (mae ** 2 + std ** 2) / mae  # E[e^2] <= max|e| E|e|
    amplitude = float(sp.maximum(parse(case2["x_d"]), symbolic.t, sp.Interval(0, 2)))
    data = {"eq47_over_mae": std / mae, "max_error_needed": need, "amplitude": amplitude}
    if runs.case2 is not None:
        r = _rows(runs.case2)["cfo"]
        data["run"] = {"max_abs_error": r["max_abs_error"], "eq47_over_mae": r["rmse_eq47"] / r["mae"]}
    return _out(f"needs max |e1| >= {need:.4g} m", need <= amplitude,
                "E[e^2] = MAE^2 + (47)^2 <= max|e| MAE: the printed ratio needs an error peak below the amplitude",
                **data)


def _itae_ratios(pid_row, eso_row, cfo, runs):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    ratio = {c: float(r["itae_eq48"]) / float(r["mae"]) for c, r in rows.items()}
    run = _rows(runs.case2)
    ours = {c: r["itae_eq48"] / r["mae"] for c, r in run.items()}
    printed_eso_pid, ours_eso_pid = ratio["eso"] / ratio["pid"], ours["eso"] / ours["pid"]
    return _out(f"ITAE/MAE ESO/PID: run {ours_eso_pid:.3g}", _close(printed_eso_pid, ours_eso_pid, TABLE2_RTOL),
                f"ratio of the ESO-BSMC and PID ITAE/MAE ratios (N cancels), printed against the run; relative "
                f"tolerance {TABLE2_RTOL:g}", printed_ratio_s=ratio, run_ratio_s=ours,
                printed_eso_over_pid=printed_eso_pid, run_eso_over_pid=ours_eso_pid,
                samples=runs.case2.results["pid"].metrics.samples)


def _table2_row(controller):
    def check(printed, runs):
        ours = _rows(runs.case2)[controller]
        ratio = {k: ours[k] / float(v) for k, v in printed.items()}
        return _out({k: ours[k] for k in printed}, all(abs(r - 1) <= TABLE2_RTOL for r in ratio.values()),
                    f"the report's Case 2 run against each printed value; relative tolerance {TABLE2_RTOL:g} "
                    "(eq 48 scales with the number of samples)", ratio=ratio,
                    sample_period=runs.case2.results[controller].metrics.sample_period,
                    samples=runs.case2.results[controller].metrics.samples)
    check.__name__ = f"_table2_{controller}"
    return check


_CLAIMS = (("mae", "pid", "Section 4: E_MAE improvement CFO-BSMC vs PID (%)"),
           ("mae", "eso", "Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)"),
           ("rmse_eq47", "pid", "Section 4: E_RMSE improvement CFO-BSMC vs PID (%)"),
           ("rmse_eq47", "eso", "Section 4: E_RMSE improvement CFO-BSMC vs ESO-BSMC (%)"))


def _table2_whole(pid_row, eso_row, cfo, mae_pid, mae_eso, rmse_pid, rmse_eso, runs):
    printed_rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    claimed = dict(zip((c[2] for c in _CLAIMS), (mae_pid, mae_eso, rmse_pid, rmse_eso)))
    run = _rows(runs.case2)
    values = {f"{c}/{k}": run[c][k] / float(v) for c, r in printed_rows.items() for k, v in r.items()}
    percentages = []
    for metric, base, key in _CLAIMS:
        ours = metrics.improvement(run["cfo"][metric], run[base][metric])
        percentages.append({"claim": key, "printed": float(claimed[key]), "run": ours,
                            "from_printed_table": _improvement(printed_rows, metric, base),
                            "agrees": abs(ours - float(claimed[key])) <= PERCENT_TOL})
    reproduced = sum(abs(r - 1) <= TABLE2_RTOL for r in values.values())
    agrees = reproduced == len(values) and all(p["agrees"] for p in percentages)
    return _out(f"{reproduced} of {len(values)} values within {TABLE2_RTOL:g}; percentages "
                + ", ".join(f"{p['run']:.2f}" for p in percentages), agrees,
                f"the report's Case 2 run against the printed table (relative tolerance {TABLE2_RTOL:g}) and the "
                f"printed percentages recomputed from the run (within {PERCENT_TOL:g} percentage points)",
                ratio=values, percentages=percentages)


# ============================================================================ Section 4: figure claims (runs)

def _estimation(run):
    out = {}
    for c in ("eso", "cfo"):
        r = run.results[c]
        out[c] = {"relative_rms_error": r.estimation.relative_rms_error,
                  "lag_s": _lag(r.time, r.disturbance, r.estimate)}
    return out


def _fig9(printed, cfo_printed, runs):
    est = _estimation(runs.case2)
    holds = est["eso"]["lag_s"] > est["cfo"]["lag_s"] and est["cfo"]["relative_rms_error"] <= ACCURATE_ESTIMATE
    data = {"estimation": est, "linear_lag_deg_at_pi": _linear_lag(float(cfo_printed["omega"]))}
    if runs.observers is not None:
        data["observer_comparison_lag_deg"] = {o: getattr(getattr(runs.observers, o), "phase_lag_deg_at_frequency",
                                                          None) for o in ("cfo", "eso")}
    return _out(f"lag ESO {1e3 * est['eso']['lag_s']:.3g} ms, CFO {1e3 * est['cfo']['lag_s']:.3g} ms; relative RMS "
                f"error ESO {est['eso']['relative_rms_error']:.3g}, CFO {est['cfo']['relative_rms_error']:.3g}",
                holds == bool(printed),
                "the run's estimate against its true lumped disturbance: the delay that best aligns them (after 1 s) "
                f"and the relative RMS error (accurate below {ACCURATE_ESTIMATE:g})", **data)


@disk_cached
def _linear_lag(bandwidth: float) -> dict:
    """Phase lag [deg] of each observer's linear estimate at 1/2 Hz (pi rad/s), symbolic (cached on disk)."""
    out = {}
    for o in observers.OBSERVERS:
        gains = observers.cfo_gains(bandwidth) if o == "cfo" else observers.eso_gains(bandwidth)
        tf = 1 - _transfer(o)[3].subs(observers.gain_values(gains))
        out[o] = -math.degrees(float(sp.arg(sp.N(tf.subs(symbolic.s, sp.I * sp.pi)))))
    return out


def _jumps(u, fraction=0.01, isolation=5.0) -> int:
    """Steps between samples above ``fraction`` of the peak and ``isolation`` times both neighbouring steps."""
    d = np.abs(np.diff(np.asarray(u, dtype=float)))
    if d.size < 3:
        return 0
    peak = max(float(np.max(np.abs(u))), 1e-300)
    neighbours = np.maximum(np.r_[0.0, d[:-1]], np.r_[d[1:], 0.0])
    return int(np.sum((d > fraction * peak) & (d > isolation * neighbours)))


def _fig10(printed, runs):
    out = {}
    for c in ("pid", "eso", "cfo"):
        r = runs.case2.results[c]
        u = np.asarray(r.control)
        out[c] = {"peak_V": float(np.max(np.abs(u))), "largest_step_over_peak":
                  float(np.max(np.abs(np.diff(u)))) / max(float(np.max(np.abs(u))), 1e-300), "jumps": _jumps(u),
                  "saturated": bool(r.validity.get("saturated", False)), "finite": bool(np.all(np.isfinite(u)))}
    holds = all(v["finite"] and not v["saturated"] and v["jumps"] == 0 for v in out.values())
    return _out("; ".join(f"{c}: peak {v['peak_V']:.3g} V, {v['jumps']} jumps" for c, v in out.items()),
                holds == bool(printed),
                "the run's commands: finite, unsaturated, and no isolated jump (a step above 1 % of the peak and 5 "
                "times both neighbouring steps)", controls=out)


def _concl_estimate(printed, runs):
    est = _estimation(runs.case2)
    accurate = est["cfo"]["relative_rms_error"] <= ACCURATE_ESTIMATE
    return _out(f"relative RMS estimation error {est['cfo']['relative_rms_error']:.3g}", accurate == bool(printed),
                f"the run's CFO estimate against its true lumped disturbance (accurate below {ACCURATE_ESTIMATE:g})",
                estimation=est)


def _case1_claims(ordering, better, runs):
    run = _rows(runs.case1)
    order = sorted(run, key=lambda c: run[c]["mae"])
    est = {c: runs.case1.results[c].estimation.relative_rms_error for c in ("eso", "cfo")}
    bounded = all(np.all(np.isfinite(runs.case1.results[c].control)) for c in ("pid", "eso", "cfo"))
    holds = order == list(ordering) and min(est, key=est.get) == better and bounded
    return _out(f"MAE order {order}; relative RMS estimation error {_shown(est)}", holds,
                "the report's Case 1 run: controllers by MAE, observers by estimation error, finite commands",
                mae={c: run[c]["mae"] for c in run}, estimation=est)


# ============================================================================ the registry

Check = collections.namedtuple("Check", "function keys needs optional")


def _c(function, *keys, needs=(), optional=()):
    return Check(function, tuple(keys), tuple(needs), tuple(optional))


_T2 = ("Table 2: pid", "Table 2: eso", "Table 2: cfo")
_L = ("eq (24)", "eq (28)", "eq (35)")
_PCT = "Abstract: tracking accuracy improved by (%)", "Introduction: tracking accuracy increased by (%)", \
    "Conclusions: tracking accuracy improved by (%)"

#: Audit item id -> its comparison (every item whose check is symbolic, numeric or simulation).
CHECKS = {
    "eq1_force_balance": _c(_eq1, "eq (1)"),
    "eq2_pressure_dynamics": _c(_eq2, "eq (2)"),
    "eq3_QL": _c(_eq3_QL, "eq (3): Q_L"),
    "eq4_state_space": _c(_eq4, "eq (4)"),
    "eq5_R1": _c(_eq5("R1"), "eq (5): R1"),
    "eq5_R2": _c(_eq5("R2"), "eq (5): R2"),
    "eq5_phi": _c(_eq5("phi"), "eq (5): phi"),
    "eq5_F": _c(_eq5_F, "eq (5): F"),
    "sec2_R1_R2_constants": _c(_sec2_constants, "Section 2: R1 and R2 are certain constants"),
    "eq6_lumped_disturbance": _c(_eq6, "eq (6)"),
    "eq7_nominal_model": _c(_eq7, "eq (7)", "eq (6)"),
    "eq8_dx4": _c(_eq8, "eq (8): dx4"),
    "eq9_cfo": _c(_eq9, "eq (9)"),
    "eq10_estimates": _c(_eq10, "eq (10)", "eq (9)"),
    "eq11_error_dynamics": _c(_eq11, "eq (11)"),
    "eq12_xhat4_rate": _c(_eq12, "eq (12)"),
    "eq13_error_system": _c(_eq13, "eq (13)"),
    "eq14_Ac": _c(_eq14("A"), "eq (14): A_c"),
    "eq14_B": _c(_eq14("B"), "eq (14): B"),
    "eq15_first_inequality": _c(_eq15_first, "eq (15)"),
    "eq15_second_inequality": _c(_eq15_second, "eq (15)"),
    "theorem1_conclusion": _c(_theorem1, "Theorem 1: steady-state estimation error",
                              "Theorem 1: zero steady-state error when this derivative of f_u vanishes"),
    "eq16_char_poly": _c(lambda printed: _out(observers.derive_cfo().polynomial,
                                              _same(parse(printed), observers.derive_cfo().polynomial),
                                              "against det(sI - A) of observers.derive_cfo"), "eq (16)"),
    "routh_rows_s4_s3_s0": _c(_routh_rows((0, 1, 4), "s^4, s^3, s^0"), "Theorem 1 proof: Routh array"),
    "routh_row_s2": _c(_routh_rows((2,), "s^2"), "Theorem 1 proof: Routh array"),
    "routh_row_s1": _c(_routh_rows((3,), "s^1"), "Theorem 1 proof: Routh array"),
    "eq19": _c(_theorem1, "eq (19)", "Theorem 1: zero steady-state error when this derivative of f_u vanishes"),
    "intro_cfo_type_iii": _c(_system_type("cfo"), "Introduction: CFO system type",
                             "Introduction: CFO zero steady-state error orders"),
    "intro_eso_type_i": _c(_system_type("eso"), "Introduction: ESO system type",
                           "Introduction: ESO zero steady-state error orders"),
    "intro_noise_claim": _c(_noise, "Section 4: observer with less noise amplification", "Section 4: CFO gains",
                            optional=("observers",)),
    "remark1_placement": _c(_remark1, "Remark 1: pole placement ensures stability", "eq (22)"),
    "eq20_placement": _c(_eq20, "eq (20)", "Remark 1: poles"),
    "eq21_coefficients": _c(_eq21, "eq (21)", "eq (20)"),
    "eq22_solution": _c(_eq22, "eq (22)", "eq (20)"),
    "eq23": _c(_eq23, "eq (23)"),
    "eq24": _c(_lyapunov_level(0), *_L),
    "eq25": _c(_eq25, "eq (25)", "eq (24)"),
    "eq26": _c(_virtual("x2d"), "eq (26)"),
    "eq27": _c(_eq27, "eq (27)", "eq (24)"),
    "eq28": _c(_lyapunov_level(1), *_L),
    "eq29": _c(_rate_of_v2, "eq (29)", "eq (28)", "eq (24)"),
    "eq30": _c(_virtual("x3d"), "eq (30)"),
    "eq31": _c(_rate_of_v2, "eq (31)", "eq (28)", "eq (24)"),
    "eq32": _c(_virtual("surface"), "eq (32)"),
    "eq33_dS": _c(_eq33, "eq (33): dS, second line", "eq (33): dS", "eq (33): X_d"),
    "eq34_dx3d": _c(_eq34, "eq (34): dx3d"),
    "eq35_V3": _c(_lyapunov_level(2), *_L),
    "eq36_dV3": _c(_eq36, "eq (36): dV3", "eq (33): X_d"),
    "eq37_control_law": _c(_eq37, "eq (37): u", "eq (33): X_d"),
    "theorem2_gain_conditions": _c(_theorem2, "Theorem 2: conditions", "Section 4: BSMC gains"),
    "eq38_dV3_after_u": _c(_eq38, "eq (38): dV3"),
    "eq40_abs_bound": _c(_eq40_abs, "eq (40)", "eq (38): dV3"),
    "eq41_young": _c(_eq41, "eq (41)"),
    "eq42_bound": _c(_eq42, "eq (42)", "eq (40)", "eq (41)"),
    "eq43_decay": _c(_eq43, "eq (43)", "eq (42)", "eq (44): alpha0", *_L),
    "eq44_alpha0": _c(_eq44, "eq (44): alpha0", "Section 4: BSMC gains", "eq (41)", "Theorem 2: conditions"),
    "eq45_solution": _c(_eq45, "eq (45)", "eq (43)"),
    "sec4_perturbation_attribution": _c(_perturbation_attribution, "Section 4: perturbed parameters", "Table 1",
                                        "Table 1: units"),
    **{f"table1_{n.replace('_', '') if n in ('V_t', 'k_t', 'P_s', 'C_t') else n}":
       _c(_table1(n), "Table 1", "Table 1: units", *(("Section 4.2: Case 2",) if n in ("A", "P_s") else ()))
       for n in ("m", "V_t", "beta_e", "A", "k_t", "P_s", "C_t", "B")},
    "sec4_bsmc_gains": _c(_sec4_bsmc, "Section 4: BSMC gains", "Theorem 2: conditions"),
    "sec4_cfo_gains": _c(_sec4_cfo, "Section 4: CFO gains"),
    "sec4_eso_gains": _c(_sec4_eso, "Section 4: ESO gains"),
    "sec4_gain_ratio_240": _c(_gain_ratio, "Section 4: ESO/CFO maximum gain ratio", "Section 4: CFO gains"),
    "sec4_case1_definition": _c(_case1, "Section 4.1: Case 1", "Section 4.2: Case 2"),
    "sec4_case1_figure_claims": _c(_case1_claims, "Section 4.1: tracking error ordering",
                                   "Section 4.1: more accurate estimate", needs=("case1",)),
    "sec4_case2_definition": _c(_case2, "Section 4.2: Case 2", "Table 1", "Table 1: units"),
    "sec4_case2_tracking_ordering": _c(_ordering, "Section 4.2: tracking error ordering", *_T2),
    "sec4_case2_fig9_estimation": _c(_fig9, "Section 4.2: the ESO estimate lags, the CFO estimate is accurate",
                                     "Section 4: CFO gains", needs=("case2",), optional=("observers",)),
    "sec4_case2_fig10_controls": _c(_fig10, "Section 4.2: control signals smooth, continuous and bounded",
                                    needs=("case2",)),
    "sec4_case2_closing_statement": _c(_closing, "Section 4.2: CFO-BSMC tracks the sinusoid with high precision",
                                       "Table 2: cfo", "Section 4.2: Case 2"),
    "eq46_mae": _c(_eq46, "eq (46)"),
    "eq47_rmse": _c(_eq47, "eq (47)", "eq (46)", optional=("case2",)),
    "eq48_itae": _c(_eq48, "eq (48)", optional=("case2",)),
    "table2_rmse_below_mae": _c(_rms_below_mae, *_T2, optional=("case2",)),
    "table2_itae_mae_ratios": _c(_itae_ratios, *_T2, needs=("case2",)),
    "table2_cfo_std_mae_ratio": _c(_cfo_ratio, "Table 2: cfo", "Section 4.2: Case 2", optional=("case2",)),
    "table2_pid_row": _c(_table2_row("pid"), "Table 2: pid", needs=("case2",)),
    "table2_eso_row": _c(_table2_row("eso"), "Table 2: eso", needs=("case2",)),
    "table2_cfo_row": _c(_table2_row("cfo"), "Table 2: cfo", needs=("case2",)),
    "table2_whole": _c(_table2_whole, *_T2, *(c[2] for c in _CLAIMS), needs=("case2",)),
    "sec4_all_indices_smallest": _c(_all_smallest, "Section 4.2: CFO-BSMC has the smallest of every index", *_T2),
    "sec4_mae_pct_vs_pid": _c(_percent("mae", "pid"), _CLAIMS[0][2], "Table 2: cfo", "Table 2: pid"),
    "sec4_mae_pct_vs_eso": _c(_percent("mae", "eso"), _CLAIMS[1][2], "Table 2: cfo", "Table 2: eso"),
    "sec4_rmse_pct_vs_pid": _c(_percent("rmse_eq47", "pid"), _CLAIMS[2][2], "Table 2: cfo", "Table 2: pid"),
    "sec4_rmse_pct_vs_eso": _c(_percent("rmse_eq47", "eso"), _CLAIMS[3][2], "Table 2: cfo", "Table 2: eso"),
    "sec4_mae_increased_wording": _c(_increased, "Section 4.2: E_MAE of CFO-BSMC increased by (%)", "Table 2: cfo",
                                     "Table 2: pid", "Table 2: eso"),
    "abstract_pct_99_93": _c(_percent("mae", "pid", "pid"), _PCT[0], "Table 2: cfo", "Table 2: pid"),
    "abstract_pct_99_76": _c(_percent("mae", "eso", "eso"), _PCT[0], "Table 2: cfo", "Table 2: eso"),
    "abstract_accuracy_wording": _c(_accuracy, _PCT[0], "Table 2: cfo", "Table 2: pid", "Table 2: eso"),
    "intro_pct_99_93": _c(_percent("mae", "pid", "pid"), _PCT[1], "Table 2: cfo", "Table 2: pid"),
    "intro_pct_99_76": _c(_percent("mae", "eso", "eso"), _PCT[1], "Table 2: cfo", "Table 2: eso"),
    "intro_accuracy_increased_wording": _c(_accuracy, _PCT[1], "Table 2: cfo", "Table 2: pid", "Table 2: eso"),
    "intro_no_phase_lag": _c(_phase_lag, "Introduction: phase lag of CFO-BSMC", "Table 2: cfo", "Section 4.2: Case 2"),
    "concl_pct_99_93": _c(_percent("mae", "pid", "pid"), _PCT[2], "Table 2: cfo", "Table 2: pid"),
    "concl_pct_99_76": _c(_percent("mae", "eso", "eso"), _PCT[2], "Table 2: cfo", "Table 2: eso"),
    "concl_accuracy_wording": _c(_accuracy, _PCT[2], "Table 2: cfo", "Table 2: pid", "Table 2: eso"),
    "concl_cfo_accurate_estimate": _c(_concl_estimate, "Conclusions: the CFO estimates the lumped disturbance "
                                      "accurately", needs=("case2",)),
}


# ============================================================================ the audit

def consistent(c: Comparison) -> bool:
    """The audited kind and the computed verdict agree.

    An ``agrees`` item must compare as agreeing; an ``error``, ``slip``,
    ``conservative`` or ``extraction`` item with a symbolic or numeric check must
    compare as differing. Items without a computed verdict, remarks and unchecked
    items are consistent by definition.
    """
    if c.agrees is None:
        return True
    if c.kind == "agrees":
        return c.agrees is True
    if c.kind in _DIFFERING_KINDS and c.check in ("symbolic", "numeric"):
        return c.agrees is False
    return True


def _printed_text(keys, values) -> str:
    if len(keys) == 1:
        return values[0] if isinstance(values[0], str) else repr(values[0])
    return "; ".join(f"{k}: {v if isinstance(v, str) else repr(v)}" for k, v in zip(keys, values))


def _hashable(value):
    """A printed value (numbers, strings, and lists, tuples and dicts of them) as a hashable, repr-stable key."""
    if isinstance(value, dict):
        return ("dict",) + tuple((k, _hashable(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return (type(value).__name__,) + tuple(_hashable(v) for v in value)
    return value


def _unhashable(value):
    """The inverse of :func:`_hashable`."""
    if isinstance(value, tuple):
        kind, items = value[0], value[1:]
        if kind == "dict":
            return {k: _unhashable(v) for k, v in items}
        return (list if kind == "list" else tuple)(_unhashable(v) for v in items)
    return value


@disk_cached
def _static_check(item_id: str, values: tuple):
    """A check that needs no simulation: a function of the printed values and the code only (cached on disk)."""
    return CHECKS[item_id].function(*_unhashable(values))


def _compare(entry: dict, printed: dict, runs: Runs) -> Comparison:
    base = {"id": entry["id"], "item": entry["item"], "equations": tuple(entry["equations"]),
            "place": entry["place"], "check": entry["check"]}
    check = CHECKS.get(entry["id"])
    if check is None:
        return Comparison(**base, kind=entry["kind"], printed=entry["printed"], derived="", agrees=None,
                          note=entry["note"], data={})
    values = [printed[k] for k in check.keys]
    text = _printed_text(check.keys, values)
    missing = [n for n in check.needs if getattr(runs, n) is None]
    if missing:
        return Comparison(**base, kind="unchecked", printed=text, derived="", agrees=None,
                          note=NEEDS_RUN[missing[0]], data={"audited_kind": entry["kind"], "needs": missing})
    if check.needs or check.optional:
        out = check.function(*values, runs=runs)
    else:
        out = _static_check(entry["id"], _hashable(tuple(values)))
    return Comparison(**base, kind=entry["kind"], printed=text, derived=out.derived, agrees=out.agrees,
                      note=out.note, data=out.data)


def _printed(printed) -> dict:
    if printed is None:
        return PRINTED
    unknown = sorted(set(printed) - set(PRINTED))
    if unknown:
        raise InputError("printed", ", ".join(unknown), "not an entry of studies.printed.PRINTED")
    return {**PRINTED, **printed}


_BY_ID = {entry["id"]: entry for entry in AUDIT}


def compare(item_id: str, results=None, printed=None) -> Comparison:
    """The comparison of one audit item.

    Parameters
    ----------
    item_id : str
        An id of :data:`~ehss_design.studies.printed.AUDIT`.
    results : Runs, dict, SimulationSet or None
        As for :func:`audit`.
    printed : dict, optional
        Entries of :data:`PRINTED` to replace (e.g. to see how a comparison reacts).
    """
    if item_id not in _BY_ID:
        raise InputError("item", item_id, "not an audit item id")
    return _compare(_BY_ID[item_id], _printed(printed), _runs(results))


def audit(results=None, printed=None) -> Audit:
    """Every audit item compared with what the toolkit derives or measures.

    Parameters
    ----------
    results : Runs, dict, SimulationSet or None
        Simulations made once by the caller: a :class:`Runs` (or a dict with keys
        ``case2``, ``case1``, ``observers``), or the Case 2
        :class:`~ehss_design.simulation.SimulationSet` of the paper's design alone.
        Items that need a run that is not given are ``unchecked`` with the reason;
        nothing is simulated here.
    printed : dict, optional
        Entries of :data:`PRINTED` to replace.

    Returns
    -------
    Audit
    """
    runs = _runs(results)
    table = _printed(printed)
    comparisons = tuple(_compare(entry, table, runs) for entry in AUDIT)
    return Audit(comparisons, runs, tuple(c.id for c in comparisons if not consistent(c)))


# ============================================================================ coverage and summary

@dataclasses.dataclass(frozen=True)
class Coverage(Result):
    """What covers each equation, theorem part, table entry and printed number.

    Each reference is ``{"id", "kind"}`` (plus ``"reason"`` for an unchecked item).

    Attributes
    ----------
    equations : dict
        Equation number 1..48 -> tuple of references (empty: not covered).
    parts : dict
        ``"Theorem 1"``, ``"Theorem 1 proof"``, ``"Theorem 2"``, ``"Theorem 2 proof"``,
        ``"Table 1"``, ``"Table 2"`` -> references (items located on its lines).
    table1, table2 : dict
        Parameter (``"m"``...) or value (``"pid/mae"``...) -> references.
    numbers : tuple of dict
        Each entry of :data:`NUMBERS` with ``covered_by`` (references) and ``found``
        (the ids whose printed data contain the number).
    uncovered : dict
        The equations, parts, table entries and numbers (indices) not covered.
    complete : bool
    """

    equations: dict
    parts: dict
    table1: dict
    table2: dict
    numbers: tuple
    uncovered: dict
    complete: bool


_WORDS = {"zero": 0.0, "one": 1.0, "two": 2.0, "three": 3.0, "four": 4.0, "fourth": 4.0}


def _numbers_in(value) -> list:
    """Every number in a printed value (sympy atoms of parsable strings, numerals and number words of text)."""
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, dict):
        return [x for v in value.values() for x in _numbers_in(v)]
    if isinstance(value, (list, tuple)):
        return [x for v in value for x in _numbers_in(v)]
    found = [float(m) for m in re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?:e[-+]?\d+)?", value)]
    found += [float(a) * 10.0 ** float(b) for a, b in re.findall(r"(\d+(?:\.\d+)?)\s*x\s*10\^\{?([-+]?\d+)", value)]
    found += [w for word, w in _WORDS.items() if re.search(rf"\b{word}\b", value)]
    if re.search(r"\bpi\b", value):
        found.append(math.pi)
    try:
        expr = parse(value)
        atoms = expr.atoms(sp.Number) | ({sp.pi} if expr.has(sp.pi) else set())
        found += [float(a) for a in atoms]
    except (sp.SympifyError, SyntaxError, TypeError, AttributeError, ValueError, InputError):
        pass
    return found


def _lines(location: str) -> set:
    out = set()
    for a, b in re.findall(r"(\d+)(?:-(\d+))?", location):
        out.update(range(int(a), int(b or a) + 1))
    return out


def _ref(c: Comparison) -> dict:
    ref = {"id": c.id, "kind": c.kind}
    if c.kind == "unchecked":
        ref["reason"] = c.note if c.agrees is None and "audited_kind" in c.data else _BY_ID[c.id].get("why", c.note)
    return ref


def coverage(result: Audit, numbers: tuple = NUMBERS) -> Coverage:
    """Map equations 1..48, the theorems and proofs, both tables and ``numbers`` to the items covering them.

    A number is covered when every id it names is an item of ``result`` and the
    printed data of at least one of them (its :data:`PRINTED` entries, or the
    reviewers' rendering) contains the number.
    """
    comparisons = result.comparisons
    by_id = {c.id: c for c in comparisons}
    equations = {n: tuple(_ref(c) for c in comparisons if n in c.equations) for n in range(1, 49)}
    parts = {}
    for part in PARTS:
        lines = _lines(part["lines"])
        parts[part["part"]] = tuple(_ref(c) for c in comparisons if _lines(_BY_ID[c.id]["location"]) & lines)
    entries = []
    for index, number in enumerate(numbers):
        refs = tuple(_ref(by_id[i]) for i in number["ids"] if i in by_id)
        found = []
        for i in number["ids"]:
            if i not in by_id:
                continue
            check = CHECKS.get(i)
            sources = [PRINTED[k] for k in check.keys] if check else []
            sources += [_BY_ID[i]["printed"], _BY_ID[i]["item"]]
            if any(math.isclose(x, number["value"], rel_tol=1e-9, abs_tol=1e-12) for x in _numbers_in(sources)):
                found.append(i)
        entries.append({**number, "index": index, "covered_by": refs, "found": tuple(found),
                        "covered": bool(refs) and bool(found) and len(refs) == len(number["ids"])})
    table1 = {n["name"]: n["covered_by"] for n in entries if n.get("part") == "Table 1"}
    table2 = {n["name"]: n["covered_by"] for n in entries if n.get("part") == "Table 2"}
    uncovered = {"equations": [n for n, refs in equations.items() if not refs],
                 "parts": [p for p, refs in parts.items() if not refs],
                 "table1": [n for n, refs in table1.items() if not refs],
                 "table2": [n for n, refs in table2.items() if not refs],
                 "numbers": [n["index"] for n in entries if not n["covered"]]}
    return Coverage(equations, parts, table1, table2, tuple(entries), uncovered,
                    not any(uncovered.values()))


@dataclasses.dataclass(frozen=True)
class Summary(Result):
    """Counts of an :class:`Audit` (numbers only).

    Attributes
    ----------
    total : int
        Items.
    errors : int
        Items of kind ``error`` (the printed result is false).
    others : dict
        Kind -> count for every other kind (agrees, slip, conservative, extraction, remark, unchecked).
    automatic : int
        Items with a computed verdict (``agrees`` not None).
    agree, differ : int
        Of those, computed as agreeing / differing.
    needs_run : int
        Items listed as unchecked because a run was not given.
    inconsistent : int
        Items whose verdict contradicts the audited kind.
    """

    total: int
    errors: int
    others: dict
    automatic: int
    agree: int
    differ: int
    needs_run: int
    inconsistent: int


def summary(result: Audit) -> Summary:
    """Counts by kind, with the errors counted separately."""
    cs = result.comparisons
    counts = collections.Counter(c.kind for c in cs)
    return Summary(
        total=len(cs), errors=counts.get("error", 0),
        others={k: counts.get(k, 0) for k in KINDS if k != "error"},
        automatic=sum(c.agrees is not None for c in cs), agree=sum(c.agrees is True for c in cs),
        differ=sum(c.agrees is False for c in cs), needs_run=sum("needs" in c.data for c in cs),
        inconsistent=len(result.inconsistent))
