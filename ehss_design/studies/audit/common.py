"""What every part of the paper audit shares: tolerances, the result types, the symbols and the
parser of printed formulas, the checks of inequalities, and the runs.
"""

import collections
import dataclasses
import itertools
import math
import re

import numpy as np
import sympy as sp
from sympy.physics import units as _units

from ehss_design.design import bsmc, observers
from ehss_design.errors import ComputationError, InputError
from ehss_design.model import symbolic
from ehss_design.model.parameters import PlantParameters
from ehss_design.results import Result
from ehss_design.studies.printed import PRINTED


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
        """JSON-safe dictionary: a label for each run given (None for a run not given)."""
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
        """The comparison of audit item ``item_id``."""
        for c in self.comparisons:
            if c.id == item_id:
                return c
        raise KeyError(item_id)

    def of_kind(self, kind: str) -> tuple:
        """The comparisons whose audited kind is ``kind``."""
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




# ============================================================================ Table 1's units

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
