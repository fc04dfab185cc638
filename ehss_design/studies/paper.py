"""The paper's printed equations and numbers, entered once, and their comparison with ours.

Everything the paper prints that the toolkit checks is in :data:`PRINTED`, written
as the paper shows it (``sympy`` strings in the symbols of
:mod:`ehss_design.model.symbolic`, or numbers). Comparison functions, registered with
:func:`comparison`, compare entries with what the code derives or measures;
:func:`compare_all` returns every :class:`Comparison` and :func:`errata` the
ones that disagree, as data.

Adding an item takes two independent steps, so entries for different parts of
the paper can be added without touching each other:

1. enter what the paper prints: ``PRINTED.update({"eq (N): what": "as printed"})``;
2. register a function that receives the printed value(s) and returns one
   :class:`Comparison` or a list of them::

       @comparison("eq (N): what")
       def _eq_n(printed):
           return same_expression("eq (N): what", printed, derived_expr, note="...")

   A comparison that needs a simulation is registered with ``slow=True`` and
   imports what it needs inside the function, so importing this module stays
   cheap and no lower layer has to import it.
"""

import dataclasses
import math

import sympy as sp

from ehss_design.results import Result

__all__ = ["PRINTED", "Erratum", "Comparison", "comparison", "compare", "compare_all",
           "errata", "unchecked", "parse_printed", "expression_text", "same_expression",
           "same_number", "relation", "vanishes"]

#: Printed expressions and numbers, keyed by the equation or place in the paper.
#: Values are sympy-parsable strings (as printed) or numbers.
PRINTED: dict = {}

# Section 3.3 and Theorem 2 (backstepping sliding mode control), in the symbols of
# ehss_design.design.bsmc.BSMC_SYMBOLS: x1..x3, x_4 (= f_u), x_d, dx_d, ddx_d, dddx_d,
# f_k, R_2, u, xhat_4, X_d, dx_3d, e1, e2, S, e_c4, gains k1..k3, c1, c2.
# eq (34) prints the last term as \ddot{\ddot{x}}_d (four dots), entered as ddddx_d.
PRINTED.update({
    "eq (33): dS, second line": "c1*(x2 - dx_d) + c2*(x3 + k1*(x2 - dx_d) - ddx_d) + f_k + R_2*u + x_4 - dx_3d",
    "eq (33): dS": "(c1 + c2*k1)*x2 + c2*x3 + x_4 + X_d + f_k + R_2*u",
    "eq (34): dx3d": "-(k1*k2 + 1)*x2 - (k1 + k2)*x3 + (k1*k2 + 1)*dx_d + (k1 + k2)*ddx_d + ddddx_d",
    "eq (36): dV3": ("-k1*e1**2 - (k2 + c2)*e2**2 + e2*S - c1*e1*e2"
                     " + S*((c1 + c2*k1)*x2 + c2*x3 + x_4 + X_d + f_k + R_2*u)"),
    "eq (37): u": "-((c1 + c2*k1)*x2 + c2*x3 + xhat_4 + X_d + f_k + k3*S)/R_2",
    "eq (38): dV3": "-k1*e1**2 - k2*e2**2 - k3*S**2 + e_c4*S + e2*S - c1*e1*e2",
    "eq (44): alpha0": "Min(k1 - c1/2, k2 - (c1 + 1)/2, k3 - 1/2)",
    "Theorem 2: conditions": ["k1 > c1/2", "k2 > (c1 + 1)/2", "k3 > 1/2"],
    "Section 4: BSMC gains": {"k1": 50.0, "k2": 100.0, "k3": 200.0, "c1": 20.0, "c2": 2000.0},
    "Section 4: PID gains": {"kp": 550.0, "ki": 1600.0, "kd": 0.0},
})


@dataclasses.dataclass(frozen=True)
class Comparison(Result):
    """One printed item against the derived or measured one.

    Attributes
    ----------
    equation : str
        Where the paper prints it, e.g. ``"eq (5): F"`` or ``"Section 4: ESO/CFO gain ratio"``.
    printed : str
        What the paper prints.
    derived : str
        What the toolkit derives or measures.
    agrees : bool
        True when the two are equal (symbolically, or numerically within the
        stated tolerance).
    note : str
        Why they differ, or how they were compared.
    """

    equation: str
    printed: str
    derived: str
    agrees: bool
    note: str = ""


Erratum = Comparison  # a comparison that does not agree


# ----------------------------------------------------------------------------- the registry

#: key(s) -> (function, slow); filled by :func:`comparison`.
_COMPARISONS: dict = {}


def comparison(*keys, slow: bool = False):
    """Register a comparison of the :data:`PRINTED` entries ``keys``.

    The decorated function is called with the printed values of ``keys``, in
    that order, and returns a :class:`Comparison` or an iterable of them.
    ``slow=True`` marks comparisons that simulate or sweep; ``compare_all``
    can leave them out.
    """
    if not keys:
        raise ValueError("name at least one PRINTED key")

    def register(fn):
        if keys in _COMPARISONS:
            raise ValueError(f"a comparison of {keys} is already registered")
        _COMPARISONS[keys] = (fn, slow)
        return fn

    return register


def _run(keys, fn) -> list:
    missing = [k for k in keys if k not in PRINTED]
    if missing:
        raise KeyError(f"comparison {fn.__name__} needs PRINTED entries {missing}")
    out = fn(*(PRINTED[k] for k in keys))
    return [out] if isinstance(out, Comparison) else list(out)


def compare(key: str) -> list:
    """Every comparison that involves the printed entry ``key``."""
    if key not in PRINTED:
        raise KeyError(f"{key!r} is not a PRINTED entry")
    return [c for keys, (fn, _) in _COMPARISONS.items() if key in keys for c in _run(keys, fn)]


def compare_all(include_slow: bool = True) -> list:
    """Every registered comparison, in registration order, as :class:`Comparison` objects."""
    return [c for keys, (fn, slow) in _COMPARISONS.items()
            if include_slow or not slow for c in _run(keys, fn)]


def errata(include_slow: bool = True) -> list:
    """The comparisons where the paper and the derivation disagree."""
    return [c for c in compare_all(include_slow) if not c.agrees]


def unchecked() -> list:
    """Keys of :data:`PRINTED` that no registered comparison uses yet."""
    used = {k for keys in _COMPARISONS for k in keys}
    return [k for k in PRINTED if k not in used]


# ----------------------------------------------------------------------------- helpers

def _symbols() -> dict:
    from ehss_design.model import symbolic

    extra = {name: sp.Symbol(name, real=True)
             for name in ("x1", "x2", "x3", "x4", "df_d", "df_u", "fhat_u", "phi")}
    return {**symbolic.SYMBOLS, **extra}


def parse_printed(text):
    """Parse a printed expression in the toolkit's symbols (``lam`` for lambda)."""
    return sp.sympify(text, locals=_symbols())


def vanishes(expr) -> bool:
    """True when ``expr`` is identically zero (``cancel`` for rational functions, else ``simplify``)."""
    expr = sp.cancel(sp.expand(sp.sympify(expr)))
    if expr == 0:
        return True
    if expr.is_rational_function():
        return False
    return sp.simplify(expr) == 0


def relation(printed, derived) -> str:
    """How a printed expression relates to the derived one, in words and sympy."""
    printed, derived = sp.sympify(printed), sp.sympify(derived)
    if vanishes(printed - derived):
        return "printed = derived"
    if derived != 0:
        ratio = sp.factor(sp.cancel(printed / derived))
        if sp.count_ops(ratio) <= 3:
            return f"printed = ({sp.sstr(ratio, order='lex')}) * derived"
    return f"printed - derived = {sp.sstr(sp.factor(sp.simplify(printed - derived)), order='lex')}"


def expression_text(expr) -> str:
    """One-line sympy string of an expression or matrix (``sympify`` parses it back)."""
    if isinstance(expr, sp.MatrixBase):
        return f"Matrix({sp.sstr(expr.tolist())})"
    return sp.sstr(expr)


def same_expression(equation: str, printed, derived, note: str = "", relate: bool = True) -> "Comparison":
    """Compare a printed expression (string as printed) with a derived sympy expression.

    They agree when their difference simplifies to zero (matrices entry by
    entry). Where they differ and ``relate`` is true, :func:`relation` is
    prepended to ``note``.
    """
    p = parse_printed(printed) if isinstance(printed, str) else sp.sympify(printed)
    d = sp.sympify(derived)
    if isinstance(p, sp.MatrixBase) or isinstance(d, sp.MatrixBase):
        p, d = sp.Matrix(p), sp.Matrix(d)
        agrees = p.shape == d.shape and all(vanishes(e) for e in p - d)
        rel = "entries differ"
    else:
        agrees = vanishes(p - d)
        rel = relation(p, d) if relate and not agrees else ""
    text = "; ".join(x for x in ("" if agrees else rel, note) if x)
    return Comparison(equation, printed if isinstance(printed, str) else expression_text(p),
                      expression_text(d), bool(agrees), text)


def same_number(equation: str, printed, derived, rel_tol: float = 1e-9, note: str = "") -> "Comparison":
    """Compare a printed number with a derived one to a relative tolerance."""
    agrees = math.isclose(float(printed), float(derived), rel_tol=rel_tol)
    extra = f"relative tolerance {rel_tol:g}"
    if not agrees:
        extra = f"derived / printed = {float(derived) / float(printed):.6g}; " + extra
    return Comparison(equation, repr(printed), repr(float(derived)), agrees,
                      "; ".join(x for x in (extra, note) if x))


# ----------------------------------------------------------------------------- Sections 2 and 3.2

# The plant (eqs 4-5), the CFO (eqs 8, 13-16, the Routh array of Theorem 1's proof),
# pole placement (eqs 21-22) and the observer gains of Section 4. ``lam`` is lambda;
# df_d, df_u are the time derivatives of f_d, f_u; fhat_u is the CFO's estimate.
PRINTED.update({
    "eq (4)": ["x2", "x3", "R_1*x2 + R_2*u + F"],
    "eq (5): R1": "-4*A**2*beta_e/(m*V_t) + B**2/m**2",
    "eq (5): R2": "4*A*beta_e*k_t/(m*V_t)*sqrt(P_s - P_L*sign(u))",
    "eq (5): F": "phi*P_L - B/m*f_d + df_d",
    "eq (5): phi": "-4*A*beta_e*C_t/(m*V_t) - B*A/m**2",
    "Section 2: R1 and R2": "R_1 and R_2 are certain constants",
    "eq (8): dx4": "fhat_u",
    "eq (13)": "A_c*E_c + B*fhat_u",
    "eq (14): A_c": "Matrix([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],"
                    " [-lam*l3, -l3 - lam*l2, -l2 - lam*l1, -l1]])",
    "eq (14): B": "Matrix([0, 0, 0, 1])",
    "eq (15)": ["l1*(lam*l1 + l2) - lam*l2 - l3",
                "l1*(lam*l1 + l2)*(lam*l2 + l3) - (l3 + lam*l2)**2 + lam*l1**2*l3"],
    "eq (16)": "s**4 + l1*s**3 + (l2 + lam*l1)*s**2 + (l3 + lam*l2)*s + lam*l3",
    "Theorem 1 proof: Routh array": [
        ["1", "l2 + lam*l1", "lam*l3"],
        ["l1", "l3 + lam*l2", "0"],
        ["l1*(lam*l1 + l2) - lam*l2 - l3", "lam*l3"],
        ["(l1*(lam*l1 + l2)*(lam*l2 + l3) - (l3 + lam*l2)**2 + lam*l1**2*l3)"
         "/(l1*(lam*l1 + l2) - lam*l2 - l3)"],
        ["lam*l3"],
    ],
    "eq (21)": [["l1", "10*omega"], ["l2 + lam*l1", "33*omega**2"],
                ["l3 + lam*l2", "40*omega**3"], ["lam*l3", "16*omega**4"]],
    "eq (22)": {"l1": "10*omega", "l2": "25*omega**2", "l3": "20*omega**3", "lam": "4*omega/5"},
    "Section 4: CFO gains": {"omega": 450, "l1": 4.5e3, "l2": 5.0625e6, "l3": 1.8225e9, "lambda": 360},
    "Section 4: ESO gains": {"omega": 450,
                             "formulas": {"le1": "10*omega", "le2": "33*omega**2",
                                          "le3": "40*omega**3", "le4": "16*omega**4"},
                             "values": {"le1": 4.5e3, "le2": 6.6825e6, "le3": 3.645e9, "le4": 6.561e11}},
    "Section 4: ESO/CFO maximum gain ratio": 240,
})

#: Gains that satisfy both printed inequalities of eq (15) and are unstable
#: (not from the paper: found by hand from the derived conditions).
EQ15_COUNTEREXAMPLE = {"l1": 3.0, "l2": 1.0, "l3": 10.0, "lambda": 2.0}


@comparison("eq (4)")
def _eq4(printed):
    from ehss_design.model import symbolic

    form = symbolic.derive_plant()
    x2r = sp.Symbol("x2", real=True)
    splits = sp.expand(form.jerk - (form.R1 * x2r + form.R2 * symbolic.u + form.F)) == 0
    states = {x2r, symbolic.u, symbolic.P_L, symbolic.f_d}
    clean = not (form.R1.free_symbols & states) and not form.F.has(x2r) and not form.F.has(symbolic.u)
    derived = ["x2", "x3", "R_1*x2 + R_2*u + F"] if splits and clean else ["x2", "x3", sp.sstr(form.jerk)]
    return Comparison("eq (4)", sp.sstr(printed), sp.sstr(derived), printed == derived,
                      "dddx_p derived from eqs (1)-(3) splits exactly as R_1 x2 + R_2 u + F with R_1 free "
                      "of the states and F free of x2 and u (coefficients: eq (5) items)")


@comparison("eq (5): R1", "eq (5): R2", "eq (5): F", "eq (5): phi")
def _eq5(r1, r2, f, phi):
    from ehss_design.model import symbolic

    form = symbolic.derive_plant()
    names = _symbols()
    phi_sym, df_d = names["phi"], names["df_d"]
    load_terms = sp.expand(form.F - form.phi * symbolic.P_L)
    printed_f = sp.expand(parse_printed(f))
    terms = "; ".join(f"coefficient of {v}: printed {sp.sstr(printed_f.coeff(v))}, "
                      f"derived {sp.sstr(load_terms.coeff(v))}"
                      for v in (symbolic.f_d, df_d)
                      if not vanishes(printed_f.coeff(v) - load_terms.coeff(v)))
    return [
        same_expression("eq (5): R1", r1, form.R1),
        same_expression("eq (5): R2", r2, form.R2),
        same_expression("eq (5): F", f, phi_sym * symbolic.P_L + load_terms, relate=False,
                        note="; ".join(x for x in (terms, (
                            "d/dt of eq (1) gives m dddx_p = A dP_L - B ddx_p - df_d with "
                            "ddx_p = (A P_L - B x2 - f_d)/m, so F = phi P_L + (B/m^2) f_d - df_d/m "
                            "(phi as in eq (5), which agrees)")) if x)),
        same_expression("eq (5): phi", phi, form.phi),
    ]


@comparison("Section 2: R1 and R2")
def _constants(printed):
    from ehss_design.model import symbolic

    form = symbolic.derive_plant()
    varying = sorted(str(x) for x in form.R2.free_symbols & {symbolic.P_L, symbolic.u})
    r1_const = not (form.R1.free_symbols & {symbolic.P_L, symbolic.u})
    agrees = r1_const and not varying
    derived = (f"R_1 = {sp.sstr(form.R1)} is constant; R_2 = {sp.sstr(form.R2)} "
               f"depends on {', '.join(varying)}") if varying else "R_1 and R_2 are constant"
    return Comparison("Section 2: R1 and R2", printed, derived, agrees,
                      "R_2 varies with the load pressure P_L and the sign of u through "
                      "sqrt(P_s - P_L sign u); the toolkit's nominal R_2 is its value at P_L = 0 "
                      "and the rest belongs to the lumped disturbance f_u")


@comparison("eq (8): dx4", "eq (13)")
def _eq8_13(dx4, error_system):
    from ehss_design.model import symbolic

    cfo = symbolic.derive_cfo()
    df_u = _symbols()["df_u"]
    # derive_cfo builds the extended plant with x4 = f_u, so dx4 = df_u, and the error
    # system's input column (cfo.B, the Jacobian of the error rates in df_u) multiplies df_u
    # the same symbols the printed text parses to, so the difference is not between
    # two different symbols that print alike (whose order would follow the hash seed)
    A_c, E_c, Bm = (parse_printed(name) for name in ("A_c", "E_c", "B"))
    derived = A_c * E_c + Bm * df_u
    note = ("x4 = f_u, so dx4/dt = df_u (the rate of the lumped disturbance); fhat_u is the "
            "CFO's estimate (eq 9), which the plant does not see")
    return [
        Comparison("eq (8): dx4", dx4, "df_u", parse_printed(dx4) == df_u, note),
        same_expression("eq (13)", error_system, derived,
                        note="the error system E_c' = A_c E_c + B df_u is driven by the rate of f_u "
                             f"(the derived B column {expression_text(cfo.B)} multiplies df_u)"),
    ]


@comparison("eq (14): A_c", "eq (14): B")
def _eq14(a_c, b):
    from ehss_design.model import symbolic

    cfo = symbolic.derive_cfo()
    return [same_expression("eq (14): A_c", a_c, cfo.A,
                            note="error dynamics derived from (8) and (9), e4 = f_u - fhat_u"),
            same_expression("eq (14): B", b, cfo.B)]


@comparison("eq (16)")
def _eq16(printed):
    from ehss_design.model import symbolic

    return same_expression("eq (16)", printed, symbolic.derive_cfo().polynomial,
                           note="det(sI - A_c) of the derived error system")


@comparison("eq (15)")
def _eq15(printed):
    from ehss_design.model import symbolic
    from ehss_design.design.observers import check_stability
    from ehss_design.model.parameters import from_mapping, CFOGains

    conditions = symbolic.stability_conditions("cfo")  # l1, s^2, s^1, s^0 conditions
    s2, s1 = conditions[1], conditions[2]
    first = same_expression("eq (15), first inequality", printed[0], s2,
                            note="derived s^2 Routh entry times l1 (> 0); eq (15) leaves out "
                                 "l1 > 0 and lam*l3 > 0, which hold for positive gains")
    g = EQ15_COUNTEREXAMPLE
    subs = {symbolic.l1: g["l1"], symbolic.l2: g["l2"], symbolic.l3: g["l3"], symbolic.lam: g["lambda"]}
    printed_values = [float(parse_printed(p).subs(subs)) for p in printed]
    check = check_stability(from_mapping(CFOGains, g))
    unstable = [r for r in check.roots if r.real >= 0]
    note = ("derived: the s^1 Routh entry times its positive denominator (the s^2 condition), "
            "i.e. the Hurwitz condition a1 a2 a3 - a3^2 - a1^2 a4 > 0 with a4 = lam*l3. "
            "The printed inequality is weaker and admits unstable gains: "
            f"l1={g['l1']:g}, l2={g['l2']:g}, l3={g['l3']:g}, lambda={g['lambda']:g} give printed "
            f"left-hand sides {printed_values[0]:g} and {printed_values[1]:g} (> 0) but "
            f"{'stable' if check.stable else 'an unstable observer'} with roots "
            + ", ".join(f"{r.real:.4g}{r.imag:+.4g}j" for r in unstable))
    second = same_expression("eq (15), second inequality", printed[1], s1, note=note)
    return [first, second]


@comparison("Theorem 1 proof: Routh array")
def _routh_table(printed):
    from ehss_design.model import symbolic

    routh = symbolic.observer_routh("cfo")
    out = []
    notes = {2: "the printed s^2 row omits the division by l1 (its first entry is l1 times the "
                "derived one; the sign, and so the condition, is the same)",
             3: "the printed s^1 entry has +lam*l1**2*l3 where the Routh recursion gives "
                "-lam*l1**2*l3 (see eq (15), second inequality)"}
    for k, (prow, drow) in enumerate(zip(printed, routh.rows)):
        power = len(routh.rows) - 1 - k
        p = [parse_printed(e) for e in prow]
        d = list(drow)
        while len(d) > 1 and d[-1] == 0:
            d.pop()
        while len(p) > 1 and p[-1] == 0:
            p.pop()
        agrees = len(p) == len(d) and all(vanishes(a - b) for a, b in zip(p, d))
        rel = "" if agrees else "; ".join(relation(a, b) for a, b in zip(p, d) if not vanishes(a - b))
        note = "; ".join(x for x in (rel, "" if agrees else notes.get(k, "")) if x)
        out.append(Comparison(f"Theorem 1 proof: Routh array, s^{power} row", sp.sstr(prow),
                              sp.sstr(d), bool(agrees), note))
    return out


@comparison("eq (21)", "eq (22)")
def _placement(equations, solution):
    from ehss_design.model import symbolic

    placed = symbolic.place_cfo(symbolic.pattern_polynomial("paper"))
    printed_eqs = [sp.Eq(parse_printed(lhs), parse_printed(rhs)) for lhs, rhs in equations]
    agrees21 = len(printed_eqs) == len(placed.equations) and all(
        vanishes((p.lhs - p.rhs) - (d.lhs - d.rhs)) for p, d in zip(printed_eqs, placed.equations))
    eq21 = Comparison("eq (21)", sp.sstr(printed_eqs), sp.sstr(placed.equations), bool(agrees21),
                      "coefficients of eq (16) matched with (s + omega)^2 (s + 4 omega)^2")
    gains = symbolic.derive_cfo().gains
    derived = placed.solutions[0] if placed.solutions else {}
    agrees22 = bool(derived) and all(vanishes(parse_printed(solution[g.name]) - derived[g])
                                     for g in gains)
    lam = symbolic.lam
    factors = [f for f, _ in sp.factor_list(placed.eliminant, lam)[1] if sp.degree(f, lam) > 0]
    parts = []
    for f in factors:
        if sp.degree(f, lam) == 2:
            parts.append(f"{sp.sstr(f)} (discriminant {sp.sstr(sp.factor(sp.discriminant(f, lam)))})")
        else:
            parts.append(sp.sstr(f))
    count = len(placed.real_solutions())
    note = (f"eliminating l1, l2, l3 leaves a cubic in lam, {sp.sstr(sp.factor(placed.eliminant))} = 0, "
            f"with factors {'; '.join(parts)}: {count} real solution{'s' if count != 1 else ''}, "
            f"{len(placed.solutions)} with positive gains"
            + (" - eq (22) is the only one, not just 'one solution'" if placed.unique and agrees22 else ""))
    eq22 = Comparison("eq (22)", sp.sstr({k: parse_printed(v) for k, v in solution.items()}),
                      sp.sstr({g.name: derived[g] for g in gains}) if derived else "{}",
                      bool(agrees22), note)
    return [eq21, eq22]


@comparison("Section 4: CFO gains")
def _cfo_gains(printed):
    from ehss_design.design.observers import cfo_gains

    derived = cfo_gains(printed["omega"], "paper").to_dict()
    return [same_number(f"Section 4: CFO {k}", printed[k], derived[k],
                        note=f"eq (22) at omega = {printed['omega']}")
            for k in ("l1", "l2", "l3", "lambda")]


@comparison("Section 4: ESO gains")
def _eso_gains(printed):
    from ehss_design.model import symbolic
    from ehss_design.design.observers import eso_gains

    placed = symbolic.place_eso(symbolic.pattern_polynomial("paper"))
    formulas = [same_expression(f"Section 4: ESO {k} formula", printed["formulas"][k],
                                placed.solutions[0][sym],
                                note="coefficients of (s + omega)^2 (s + 4 omega)^2")
                for k, sym in zip(("le1", "le2", "le3", "le4"), symbolic.derive_eso().gains)]
    derived = eso_gains(printed["omega"], "paper").to_dict()
    values = [same_number(f"Section 4: ESO {k}", printed["values"][k], derived[k],
                          note=f"omega = {printed['omega']}")
              for k in ("le1", "le2", "le3", "le4")]
    return formulas + values


@comparison("Section 4: ESO/CFO maximum gain ratio", "Section 4: CFO gains")
def _gain_ratio(ratio, cfo_printed):
    from ehss_design.design.observers import cfo_gains, eso_gains

    w = cfo_printed["omega"]
    cfo = cfo_gains(w, "paper").to_dict()
    eso = eso_gains(w, "paper").to_dict()
    kc, ke = max(cfo, key=cfo.get), max(eso, key=eso.get)
    derived = eso[ke] / cfo[kc]
    return same_number("Section 4: ESO/CFO maximum gain ratio", ratio, derived, rel_tol=1e-6,
                       note=f"largest ESO gain {ke} = {eso[ke]:.6g} over largest CFO gain "
                            f"{kc} = {cfo[kc]:.6g} at omega = {w:g}: 16 omega^4 / (20 omega^3) "
                            f"= 0.8 omega")


# ----------------------------------------------------------------------------- Section 4 simulations

# Table 2 (Case 2) with the keys of ehss_design.simulation.metrics: eq (46) mae, eq (47) rmse_eq47,
# eq (48) itae_eq48 (units as printed: m, m, "m"); the improvement claims; the cases.
PRINTED.update({
    "Table 2: pid": {"mae": 5.44800e-3, "rmse_eq47": 2.53951e-3, "itae_eq48": 3.16250e1},
    "Table 2: eso": {"mae": 1.39804e-3, "rmse_eq47": 1.06401e-3, "itae_eq48": 1.14442e1},
    "Table 2: cfo": {"mae": 3.30503e-6, "rmse_eq47": 3.16826e-5, "itae_eq48": 6.0590e-3},
    "Section 4: E_MAE improvement CFO-BSMC vs PID (%)": 99.93,
    "Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)": 99.76,
    "Section 4: E_RMSE improvement CFO-BSMC vs PID (%)": 98.75,
    "Section 4: E_RMSE improvement CFO-BSMC vs ESO-BSMC (%)": 97.02,
})


@comparison("Table 2: pid", "Table 2: eso", "Table 2: cfo",
            "Section 4: E_MAE improvement CFO-BSMC vs PID (%)",
            "Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)",
            "Section 4: E_RMSE improvement CFO-BSMC vs PID (%)",
            "Section 4: E_RMSE improvement CFO-BSMC vs ESO-BSMC (%)", slow=True)
def _table2(*printed):
    # the comparisons are built by metrics.table2 from these same PRINTED entries
    from ehss_design.simulation.simulate import simulate_all

    return simulate_all(2).table.comparisons


# ----------------------------------------------------------------------------- error tracking (issue 3)
# The observers' system types as the Introduction states them (from ref. [45]), the
# disturbances it says the CFO tracks without steady-state error (constant, slope,
# acceleration: orders k of t^k/k!), and Theorem 1's assumption (the fourth
# derivative of f_u vanishes). Checked by ehss_design.analysis.tracking.
PRINTED.update({
    "Introduction: CFO system type": 3,
    "Introduction: ESO system type": 1,
    "Introduction: CFO zero steady-state error orders": [0, 1, 2],
    "Theorem 1: zero steady-state error when this derivative of f_u vanishes": 4,
})


@comparison("Introduction: CFO system type", "Introduction: ESO system type")
def _system_types(cfo_type, eso_type):
    from ehss_design.analysis.tracking import derive_tracking

    out = []
    for name, printed in (("CFO", cfo_type), ("ESO", eso_type)):
        derived = derive_tracking(name.lower())
        out.append(Comparison(
            f"Introduction: {name} system type", f"Type-{'I' * int(printed)} ({printed})",
            f"{derived.system_type}", derived.system_type == printed,
            note=f"number of zeros at s = 0 of E/F = {derived.error}"))
    return out


@comparison("Introduction: CFO zero steady-state error orders",
            "Theorem 1: zero steady-state error when this derivative of f_u vanishes")
def _cfo_zero_error_orders(orders, vanishing):
    from ehss_design.analysis.tracking import derive_tracking

    errors = derive_tracking("cfo").steady_state_errors
    zero = [k for k, e in enumerate(errors) if e == 0]
    theorem = list(range(int(vanishing)))  # f_u^(n) = 0: f_u a polynomial of order < n
    return [
        Comparison("Introduction: CFO zero steady-state error orders", str(list(orders)), str(zero),
                   set(orders) <= set(zero),
                   note="orders k of t^k/k! with zero steady-state estimation error (final value theorem); "
                        "the printed orders are a subset"),
        Comparison("Theorem 1: zero steady-state error when this derivative of f_u vanishes",
                   f"orders {theorem}", str(zero), set(theorem) <= set(zero),
                   note=f"CFO steady-state errors for k = 0..4: {[str(e) for e in errors]}"),
    ]


# ----------------------------------------------------------------------------- Section 3.3, Theorem 2

@comparison("eq (33): dS, second line", "eq (33): dS", "eq (34): dx3d", "eq (36): dV3", "eq (37): u",
            "eq (38): dV3", "eq (44): alpha0", "Theorem 2: conditions")
def _bsmc(*printed):
    from ehss_design.design.bsmc import bsmc_comparisons  # sympy derivation of eqs (26)-(44)

    return bsmc_comparisons()


@comparison("Section 4: BSMC gains", "Section 4: PID gains")
def _controller_gains(bsmc_printed, pid_printed):
    from ehss_design.model.parameters import BSMCGains, PIDGains

    out = [same_number(f"Section 4: BSMC gain {k}", v, getattr(BSMCGains(), k),
                       note="default of BSMCGains (used by every analysis unless a design overrides it)")
           for k, v in bsmc_printed.items()]
    out += [same_number(f"Section 4: PID gain {k}", v, getattr(PIDGains(), k),
                        note="default of PIDGains") for k, v in pid_printed.items()]
    return out
