"""Backstepping sliding mode control (Section 3.3), Theorem 2, and the PID baseline.

The backstepping design of eqs (23)-(37) is *derived* here with sympy from the
jerk form (7)/(8) -- ``dx1 = x2, dx2 = x3, dx3 = f_k + R2 u + x4`` with
``x4 = f_u`` -- and compared with the forms the paper prints (kept in
:data:`ehss_design.studies.paper.PRINTED`); the comparisons are returned as
:class:`~ehss_design.studies.paper.Comparison` objects. The numeric control law used by
the simulations and the python-control systems is
:func:`ehss_design.model.dynamics.bsmc_control`; the tests check it against the law
derived here.

Derived objects
---------------
* ``dx3d`` (eq 34), ``dS`` (eq 33), the control law ``u`` (eq 37) and ``X_d``;
* the nominal closed-loop error dynamics in ``[e1, e2, S]`` under the law (37)
  with estimation error ``e_c4 = x4 - xhat4``: ``d[e1, e2, S]/dt = M [e1, e2, S]
  + b e_c4``, whose eigenvalues are the "designed" tracking poles;
* ``dV3/dt`` of the Lyapunov function (35), before (eq 36) and after (eq 38)
  substituting the law, and the convergence rate of eq (44).

Modelling choice (shared by the whole toolkit): the controller knows only the
nominal ``f_k = R1 x2`` and the constant nominal ``R2`` at ``P_L = 0``
(:func:`ehss_design.model.plant.jerk_coefficients`); everything else is in ``f_u``
and is left to the observer's estimate ``xhat4``.
"""

import dataclasses
import functools

import numpy as np
import sympy as sp

from ehss_design.studies.paper import PRINTED, Comparison
from ehss_design.model.parameters import BSMCGains, PIDGains
from ehss_design.results import Result

__all__ = [
    "PAPER_BSMC",
    "PAPER_PID",
    "CONTROLLERS",
    "BSMC_SYMBOLS",
    "BSMCDerivation",
    "derive_bsmc",
    "bsmc_comparisons",
    "error_dynamics_matrix",
    "Theorem2Condition",
    "Theorem2Check",
    "theorem2",
]

#: The paper's Section 4 controller gains (also the dataclass defaults).
PAPER_BSMC = BSMCGains()
PAPER_PID = PIDGains()

#: Closed-loop controller names: CFO-BSMC, ESO-BSMC and the PID baseline.
CONTROLLERS = ("cfo", "eso", "pid")

_t = sp.Symbol("t", real=True)
k1, k2, k3, c1, c2 = sp.symbols("k1 k2 k3 c1 c2", positive=True)
x1, x2, x3, x4 = sp.symbols("x1 x2 x3 x_4", real=True)
x_d, dx_d, ddx_d, dddx_d, ddddx_d = sp.symbols("x_d dx_d ddx_d dddx_d ddddx_d", real=True)
f_k, R_2, u = sp.symbols("f_k R_2 u", real=True)
xhat_4, e_c4, X_d, dx_3d = sp.symbols("xhat_4 e_c4 X_d dx_3d", real=True)
e1, e2, e3, S = sp.symbols("e1 e2 e3 S", real=True)

#: Symbols of the printed BSMC forms in :data:`~ehss_design.studies.paper.PRINTED`, by name.
BSMC_SYMBOLS = {str(v): v for v in (k1, k2, k3, c1, c2, x1, x2, x3, x4, x_d, dx_d, ddx_d, dddx_d,
                                    ddddx_d, f_k, R_2, u, xhat_4, e_c4, X_d, dx_3d, e1, e2, e3, S)}


def _printed(key: str) -> sp.Expr:
    """Parse the printed form ``PRINTED[key]`` in the BSMC symbols."""
    return sp.sympify(PRINTED[key], locals=BSMC_SYMBOLS)


@dataclasses.dataclass(frozen=True)
class BSMCDerivation(Result):
    """The backstepping sliding mode design derived from the jerk form (8).

    All expressions use the symbols of :data:`BSMC_SYMBOLS`: ``x1, x2, x3``
    (position, velocity, acceleration), ``x_4`` (``f_u``), the reference
    ``x_d`` and its derivatives ``dx_d, ddx_d, dddx_d``, ``f_k``, ``R_2``,
    the gains ``k1, k2, k3, c1, c2`` and the estimate ``xhat_4``.

    Attributes
    ----------
    x2d, x3d : sympy.Expr
        Virtual controls, eqs (26) and (30), in the states and the reference.
    surface : sympy.Expr
        ``S = c1 e1 + c2 e2 + e3`` (eq 32) in the states and the reference.
    dx3d : sympy.Expr
        Time derivative of ``x3d`` along (8), the right-hand side of eq (34).
    dS : sympy.Expr
        Time derivative of ``S`` along (8), eq (33).
    X_d : sympy.Expr
        ``dS - [(c1 + c2 k1) x2 + c2 x3 + x4 + f_k + R2 u]``, the reference
        terms of eq (33).
    control : sympy.Expr
        The law ``u`` that makes ``dS = -k3 S + (x4 - xhat4)``, eq (37).
    error_matrix : sympy.Matrix
        ``M`` of ``d[e1, e2, S]/dt = M [e1, e2, S] + b e_c4`` under the law.
    error_input : sympy.Matrix
        ``b`` (3x1), the entry of the estimation error ``e_c4 = x4 - xhat4``.
    error_polynomial : sympy.Expr
        ``det(s I - M)``, factored.
    dV3 : sympy.Expr
        ``dV3/dt`` for ``V3 = S^2/2 + e1^2/2 + e2^2/2`` (eq 35) under the law,
        in ``e1, e2, S, e_c4`` (compare eq 38).
    dV3_before_law : sympy.Expr
        ``dV3/dt`` before substituting the law, in the states (compare eq 36).
    """

    x2d: sp.Expr
    x3d: sp.Expr
    surface: sp.Expr
    dx3d: sp.Expr
    dS: sp.Expr
    X_d: sp.Expr
    control: sp.Expr
    error_matrix: sp.Matrix
    error_input: sp.Matrix
    error_polynomial: sp.Expr
    dV3: sp.Expr
    dV3_before_law: sp.Expr


@functools.cache
def derive_bsmc() -> BSMCDerivation:
    """Derive eqs (26)-(38) with sympy from the jerk form (8).

    The states and the reference are functions of time; derivatives are taken
    with :func:`sympy.diff` and the states' derivatives replaced by (8):
    ``dx1 = x2, dx2 = x3, dx3 = f_k + R2 u + x4``. The law is the solution of
    ``dS|_{x4 = xhat4} = -k3 S`` for ``u``. The error dynamics follow by
    substituting the law with ``x4 = xhat4 + e_c4`` and changing coordinates from
    ``(x1, x2, x3)`` to ``(e1, e2, S)``; their linearity (no reference terms left)
    is checked.
    """
    s = sp.Symbol("s")
    X1, X2, X3 = (sp.Function(n)(_t) for n in ("X1", "X2", "X3"))
    XD = sp.Function("XD")(_t)
    model = {X1.diff(_t): X2, X2.diff(_t): X3, X3.diff(_t): f_k + R_2 * u + x4}

    def along(expr):
        """d/dt along the model (8)."""
        return sp.expand(expr.diff(_t).subs(model))

    def plain(expr):
        """Replace the time functions with plain symbols (highest derivative first)."""
        refs = {XD.diff(_t, 4): ddddx_d, XD.diff(_t, 3): dddx_d, XD.diff(_t, 2): ddx_d,
                XD.diff(_t): dx_d}
        for old, new in refs.items():
            expr = expr.subs(old, new)
        return sp.expand(expr.subs({XD: x_d, X1: x1, X2: x2, X3: x3}))

    E1 = X1 - XD                                   # eq (23)
    X2D = -k1 * E1 + XD.diff(_t)                   # eq (26)
    E2 = X2 - X2D
    X3D = -k2 * E2 - E1 + along(X2D)               # eq (30)
    E3 = X3 - X3D
    SURF = c1 * E1 + c2 * E2 + E3                  # eq (32)
    dS = plain(along(SURF))                        # eq (33)
    dx3d = plain(along(X3D))                       # eq (34)
    known = (c1 + c2 * k1) * x2 + c2 * x3 + x4 + f_k + R_2 * u
    Xd = sp.expand(dS - known)
    surface = plain(SURF)
    control = sp.solve(sp.Eq(dS.subs(x4, xhat_4), -k3 * surface), u)[0]    # eq (37)

    # error dynamics in [e1, e2, S] under the law, with x4 = xhat4 + e_c4
    rates = [plain(along(E1)), plain(along(E2)), dS]
    rates = [sp.expand(r.subs(u, control).subs(xhat_4, x4 - e_c4)) for r in rates]
    coords = sp.solve([sp.Eq(e1, plain(E1)), sp.Eq(e2, plain(E2)), sp.Eq(S, surface)],
                      [x1, x2, x3], dict=True)[0]
    rates = sp.Matrix([sp.expand(r.subs(coords)) for r in rates])
    err = sp.Matrix([e1, e2, S])
    M = rates.jacobian(err)
    b = rates.jacobian(sp.Matrix([e_c4]))
    residual = sp.simplify(rates - M * err - b * e_c4)
    if residual != sp.zeros(3, 1):
        raise AssertionError(f"BSMC error dynamics not linear and autonomous: {residual.T}")
    poly = sp.factor(sp.expand((s * sp.eye(3) - M).det()))

    # Lyapunov function (35) in the errors; e3 = S - c1 e1 - c2 e2
    dV3 = sp.expand(S * rates[2] + e1 * rates[0] + e2 * rates[1])
    e_of_x = {e1: plain(E1), e2: plain(E2), S: surface}
    before = [plain(along(E1)), plain(along(E2)), dS]
    dV3_before = sp.expand(surface * before[2] + e_of_x[e1] * before[0] + e_of_x[e2] * before[1])
    return BSMCDerivation(
        x2d=plain(X2D), x3d=plain(X3D), surface=surface, dx3d=dx3d, dS=dS, X_d=Xd,
        control=sp.simplify(control), error_matrix=M, error_input=b, error_polynomial=poly,
        dV3=dV3, dV3_before_law=dV3_before,
    )


def _in_states(expr, derivation):
    """Substitute ``e1, e2, S, X_d, dx_3d`` by their expressions in the states."""
    e_of_x = {e1: sp.expand(x1 - x_d), e2: sp.expand(x2 - derivation.x2d), S: derivation.surface}
    expr = expr.subs(X_d, -(c1 + c2 * k1) * dx_d - c2 * ddx_d - dx_3d)
    expr = expr.subs(dx_3d, derivation.dx3d)
    return sp.expand(expr.subs(e_of_x))


def _same(a, b) -> bool:
    return sp.simplify(sp.expand(a - b)) == 0


@functools.cache
def _comparisons() -> tuple:
    d = derive_bsmc()
    out = []

    printed34 = _printed("eq (34): dx3d")
    literal = _same(printed34, d.dx3d)
    as_third = _same(printed34.subs(ddddx_d, dddx_d), d.dx3d)
    out.append(Comparison(
        "eq (34): dx3d", PRINTED["eq (34): dx3d"], sp.sstr(d.dx3d), literal,
        "The last term is printed as \\ddot{\\ddot{x}}_d (four dots, entered as ddddx_d); "
        "differentiating x3d (30) along (8) gives the third derivative dddx_d. "
        + ("Read as dddx_d the printed form agrees term by term, so this is a typesetting slip."
           if as_third else "Even read as dddx_d the forms differ.")))

    printed_mid = _in_states(_printed("eq (33): dS, second line"), d)
    out.append(Comparison(
        "eq (33): dS, second line", PRINTED["eq (33): dS, second line"], sp.sstr(d.dS),
        _same(printed_mid, d.dS), "dS/dt along (8), compared after substituting dx_3d by the derived eq (34)."))

    printed33 = _in_states(_printed("eq (33): dS"), d)
    out.append(Comparison(
        "eq (33): dS", PRINTED["eq (33): dS"], sp.sstr(d.dS), _same(printed33, d.dS),
        "With X_d = -(c1 + c2 k1) dx_d - c2 ddx_d - dx_3d (printed under eq 33) and dx_3d from the "
        "derived eq (34)."))

    printed37 = _in_states(_printed("eq (37): u"), d)
    out.append(Comparison(
        "eq (37): u", PRINTED["eq (37): u"], sp.sstr(d.control), _same(printed37, d.control),
        "Derived as the u that gives dS = -k3 S + (x4 - xhat4); compared in the states."))

    printed36 = _in_states(_printed("eq (36): dV3"), d)
    out.append(Comparison(
        "eq (36): dV3", PRINTED["eq (36): dV3"], sp.sstr(d.dV3_before_law),
        _same(printed36, d.dV3_before_law),
        "dV3/dt of V3 = S^2/2 + e1^2/2 + e2^2/2 before the law is substituted, compared in the states."))

    printed38 = _printed("eq (38): dV3")
    agrees38 = _same(printed38, d.dV3)
    missing = sp.factor(sp.expand(d.dV3 - printed38))
    out.append(Comparison(
        "eq (38): dV3", PRINTED["eq (38): dV3"], sp.sstr(d.dV3), agrees38,
        "" if agrees38 else
        f"Substituting (37) into (36) leaves derived - printed = {sp.sstr(missing)}: eq (36) carries "
        "-(k2 + c2) e2^2 but eq (38) drops the -c2 e2^2 part. The printed form is an upper bound "
        "(c2 > 0), so the proof stays valid but Theorem 2's condition on k2 is stricter than needed."))

    # Young's inequality (41) applied to the derived (38): conditions and rate
    rate_printed = _printed("eq (44): alpha0")
    out.append(Comparison(
        "eq (43)-(44): alpha0", PRINTED["eq (44): alpha0"],
        "2*Min(k1 - c1/2, k2 + c2 - (c1 + 1)/2, k3 - 1/2)", False,
        "With V3 = (e1^2 + e2^2 + S^2)/2, the bound (42) -a e1^2 - b e2^2 - c S^2 <= -min(a, b, c) "
        "(e1^2 + e2^2 + S^2) = -2 min(a, b, c) V3, so (43) holds with twice the printed alpha0 "
        "(the printed rate is valid but conservative by a factor 2); with the c2 e2^2 term of "
        "(36) kept, b = k2 + c2 - (c1 + 1)/2. Printed: " + sp.sstr(rate_printed) + "."))

    out.append(Comparison(
        "Theorem 2: conditions", "; ".join(PRINTED["Theorem 2: conditions"]),
        "k1 > c1/2; k2 + c2 > (c1 + 1)/2; k3 > 1/2 (sufficient, Young's inequality on the derived "
        "(38)); the nominal error dynamics are exponentially stable for all positive gains: "
        + sp.sstr(d.error_polynomial), False,
        "The printed conditions are sufficient for the Lyapunov argument but not necessary: "
        "det(sI - M) has only positive coefficients for any positive gains, so the nominal "
        "tracking-error dynamics are Hurwitz whether or not the conditions hold."))
    return tuple(out)


def bsmc_comparisons() -> list:
    """The derived eqs (33)-(38), (44) and Theorem 2 against the printed forms.

    Returns
    -------
    list of Comparison
        One entry per printed item; ``agrees`` is False where the paper's form
        differs from the derivation, with the difference explained in ``note``.
    """
    return list(_comparisons())


@functools.cache
def _error_matrix_function():
    d = derive_bsmc()
    return sp.lambdify((k1, k2, k3, c1, c2), d.error_matrix, modules="numpy")


def error_dynamics_matrix(bsmc: BSMCGains = PAPER_BSMC) -> np.ndarray:
    """Numeric ``M`` of the nominal tracking-error dynamics ``d[e1, e2, S]/dt = M [e1, e2, S]``.

    Derived from the law (37) by :func:`derive_bsmc` (not typed in); its
    eigenvalues are the designed poles of the backstepping/sliding part [1/s].
    """
    return np.array(_error_matrix_function()(bsmc.k1, bsmc.k2, bsmc.k3, bsmc.c1, bsmc.c2), dtype=float)


@dataclasses.dataclass(frozen=True)
class Theorem2Condition(Result):
    """One gain condition of Theorem 2, evaluated.

    Attributes
    ----------
    condition : str
        As printed, e.g. ``"k1 > c1/2"``.
    lhs, rhs : float
        The two sides for the given gains.
    satisfied : bool
        ``lhs > rhs``.
    explanation : str
        What the condition secures and, if violated, what fails.
    """

    condition: str
    lhs: float
    rhs: float
    satisfied: bool
    explanation: str


@dataclasses.dataclass(frozen=True)
class Theorem2Check(Result):
    """Theorem 2's gain conditions and convergence rate (eq 44) for a set of BSMC gains.

    Attributes
    ----------
    gains : dict
        ``k1, k2, k3, c1, c2``.
    conditions : list of Theorem2Condition
        The three printed conditions.
    satisfied : bool
        True when all three hold.
    alpha0 : float
        ``min(k1 - c1/2, k2 - (c1 + 1)/2, k3 - 1/2)`` exactly as eq (44) prints it [1/s].
    alpha0_derived : float
        The rate the proof actually gives, ``2 min(k1 - c1/2, k2 + c2 - (c1 + 1)/2, k3 - 1/2)``
        (see :func:`bsmc_comparisons`) [1/s].
    lyapunov_rate : float
        The largest ``alpha`` with ``dV3 <= -alpha V3`` for ``e_c4 = 0``:
        twice the smallest eigenvalue of the quadratic form ``-dV3`` [1/s]. Positive
        exactly when ``V3`` is a strict Lyapunov function for these gains.
    error_eigenvalues : list of complex
        Eigenvalues of the nominal error dynamics ``M`` (the designed tracking poles) [1/s].
    error_dynamics_stable : bool
        All eigenvalues in the open left half-plane.
    explanation : str
        Plain-language verdict, including what a violation means.
    """

    gains: dict
    conditions: list
    satisfied: bool
    alpha0: float
    alpha0_derived: float
    lyapunov_rate: float
    error_eigenvalues: list
    error_dynamics_stable: bool
    explanation: str


@functools.cache
def _lyapunov_form():
    d = derive_bsmc()
    xi = [e1, e2, S]
    quad = sp.expand(-d.dV3.subs(e_c4, 0))
    P = sp.Matrix(3, 3, lambda i, j: sp.Rational(1, 2) * sp.diff(quad, xi[i], xi[j]))
    return sp.lambdify((k1, k2, k3, c1, c2), P, modules="numpy")


def theorem2(bsmc: BSMCGains = PAPER_BSMC) -> Theorem2Check:
    """Evaluate Theorem 2 for ``bsmc``: conditions, alpha0 (eq 44), and what they mean.

    Parameters
    ----------
    bsmc : BSMCGains
        ``k1, k2, k3, c1, c2`` (all > 0 by construction).

    Returns
    -------
    Theorem2Check
    """
    g = bsmc
    rows = [
        ("k1 > c1/2", g.k1, g.c1 / 2,
         "bounds the e1^2 term of dV3 after Young's inequality |c1 e1 e2| <= c1/2 (e1^2 + e2^2)"),
        ("k2 > (c1 + 1)/2", g.k2, (g.c1 + 1) / 2,
         "bounds the e2^2 term of the printed (38) after Young's inequality on |e2 S| and |c1 e1 e2|"),
        ("k3 > 1/2", g.k3, 0.5,
         "bounds the S^2 term after Young's inequality |e2 S| <= (e2^2 + S^2)/2"),
    ]
    conditions = []
    for text, lhs, rhs, role in rows:
        ok = lhs > rhs
        why = role + ("" if ok else
                      f"; violated ({lhs:g} <= {rhs:g}), so the printed proof gives no decay rate")
        conditions.append(Theorem2Condition(text, float(lhs), float(rhs), ok, why))
    satisfied = all(c.satisfied for c in conditions)
    alpha0 = min(g.k1 - g.c1 / 2, g.k2 - (g.c1 + 1) / 2, g.k3 - 0.5)
    alpha0_derived = 2 * min(g.k1 - g.c1 / 2, g.k2 + g.c2 - (g.c1 + 1) / 2, g.k3 - 0.5)
    P = np.array(_lyapunov_form()(g.k1, g.k2, g.k3, g.c1, g.c2), dtype=float)
    lyapunov_rate = 2 * float(np.linalg.eigvalsh(P).min())
    eig = np.linalg.eigvals(error_dynamics_matrix(g))
    eig = sorted((complex(z) for z in eig), key=lambda z: (z.real, z.imag))
    stable = all(z.real < 0 for z in eig)
    slowest = max(z.real for z in eig)
    if satisfied:
        text = (f"Theorem 2 holds: all three conditions are met, alpha0 = {alpha0:g} 1/s as printed "
                f"(eq 44); the proof actually gives V3(t) <= V3(0) exp(-{alpha0_derived:g} t) "
                f"while the estimation error e_c4 vanishes.")
    else:
        bad = ", ".join(c.condition for c in conditions if not c.satisfied)
        text = (f"Theorem 2 does not apply: {bad} violated, so eq (44) gives alpha0 = {alpha0:g} <= 0 "
                f"and the printed proof guarantees nothing. The conditions are only sufficient: ")
        if lyapunov_rate > 0:
            text += (f"V3 is still a strict Lyapunov function (largest rate {lyapunov_rate:g} 1/s), "
                     "because Young's inequality is loose. ")
        else:
            text += "V3 is not a strict Lyapunov function for these gains either. "
    text = text.rstrip() + (f" Nominal error dynamics (e_c4 = 0): eigenvalues of M "
             f"{'all in the left half-plane' if stable else 'NOT all in the left half-plane'}, "
             f"slowest decay rate {-slowest:g} 1/s.")
    return Theorem2Check(
        gains=g.to_dict(), conditions=conditions, satisfied=satisfied, alpha0=float(alpha0),
        alpha0_derived=float(alpha0_derived), lyapunov_rate=lyapunov_rate, error_eigenvalues=eig,
        error_dynamics_stable=stable, explanation=text,
    )
