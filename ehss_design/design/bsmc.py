"""Backstepping sliding mode control (Section 3.3): the law, its derivation, Theorem 2, gains.

The control law exists once here as a plain numeric function
(:func:`bsmc_control`, eq 37), used by the CFO-BSMC and ESO-BSMC controllers of
this layer. The backstepping design of eqs (23)-(37) is also *derived* with
sympy from the jerk form (7)/(8) -- ``dx1 = x2, dx2 = x3, dx3 = f_k + R2 u +
x4`` with ``x4 = f_u`` -- (:func:`derive_bsmc`); the tests check the numeric law
against the derived one, and :mod:`ehss_design.studies.audit` compares the
derivation with the forms the paper prints.

Derived objects
---------------
* ``dx3d`` (eq 34), ``dS`` (eq 33), the control law ``u`` (eq 37) and ``X_d``;
* the nominal closed-loop error dynamics in ``[e1, e2, S]`` under the law (37)
  with estimation error ``e_c4 = x4 - xhat4``: ``d[e1, e2, S]/dt = M [e1, e2, S]
  + b e_c4``, whose eigenvalues are the designed tracking poles. Their
  characteristic polynomial factors as ``(s + k3)(s^2 + (k1 + k2 + c2) s + k1 k2
  + c2 k1 + c1 + 1)`` (:func:`tracking_polynomial`);
* ``dV3/dt`` of the Lyapunov function (35), before (eq 36) and after (eq 38)
  substituting the law, and the convergence rate of eq (44).

Gains from a tracking bandwidth
-------------------------------
:func:`gains_from_bandwidth` places the three tracking poles at ``-omega_c``
(the tracking pole, set by ``k1``), ``-surface_ratio omega_c`` (the sliding
surface) and ``-reaching_ratio omega_c`` (the reaching law, ``k3``). The free
choices are ``c1 = c1_ratio omega_c`` and the split ``c2 = c2_ratio k2``; the
default ratios (40, 4, 0.4, 20) are those of the paper's Section 4 gains
(``(k2 + c2)/k1 = 42``, ``k3/k1 = 4``, ``c1/k1 = 0.4``, ``c2/k2 = 20``). The
placement is exact, and Theorem 2's conditions are checked on the result.

Modelling choice (shared by the whole toolkit): the controller knows only the
nominal ``f_k = R1 x2`` and the constant nominal ``R2`` at ``P_L = 0``
(:func:`ehss_design.model.jerk_form.jerk_coefficients`); everything else is in
``f_u`` and is left to the observer's estimate ``xhat4``.
"""

import dataclasses
import functools
import math

import numpy as np
import sympy as sp

from ehss_design.design.registry import Tunable
from ehss_design.errors import InputError
from ehss_design.model.cache import disk_cached
from ehss_design.model.parameters import Validated, check_bandwidth, check_range, field
from ehss_design.numerics import canonical_roots
from ehss_design.model.schema import BANDWIDTH_RANGE, Key, Table
from ehss_design.results import Result, vector_fields

__all__ = [
    "BSMCGains",
    "PAPER_GAINS",
    "BSMC_SYMBOLS",
    "bsmc_surface",
    "bsmc_control",
    "BSMCDerivation",
    "derive_bsmc",
    "tracking_polynomial",
    "error_dynamics_matrix",
    "tracking_poles",
    "Theorem2Condition",
    "Theorem2Check",
    "theorem2",
    "PLACEMENT_DEFAULTS",
    "gains_from_bandwidth",
    "TABLE",
    "DEFAULT_BANDWIDTH_RATIO",
    "design_gains",
    "default_bandwidth_error",
    "LAW_GAINS",
    "observer_law_gains",
    "law_checks",
]


def _gain(doc, unit, symbol):
    return field(dataclasses.MISSING, unit=unit, doc=doc, low=0.0, high=1e12, symbol=symbol)


@dataclasses.dataclass(frozen=True)
class BSMCGains(Validated):
    """Backstepping sliding mode controller gains, eqs (26), (30), (32), (37)."""

    k1: float = _gain("virtual-control gain of x2d = -k1 e1 + dx_d (eq 26)", "1/s", "k_1")
    k2: float = _gain("virtual-control gain of x3d = -k2 e2 - e1 + dx2d (eq 30)", "1/s", "k_2")
    k3: float = _gain("reaching-law gain, dS = -k3 S (eq 37)", "1/s", "k_3")
    c1: float = _gain("surface weight of e1, S = c1 e1 + c2 e2 + e3 (eq 32)", "1/s^2", "c_1")
    c2: float = _gain("surface weight of e2 (eq 32)", "1/s", "c_2")

    _table = "bsmc"


#: The paper's Section 4 gains (the gains of the paper's design).
PAPER_GAINS = BSMCGains(k1=50.0, k2=100.0, k3=200.0, c1=20.0, c2=2000.0)


# ----------------------------------------------------------------------------- the law

def bsmc_surface(x1, x2, x3, x_d, dx_d, ddx_d, k1, k2, c1, c2):
    """Tracking errors and sliding surface of the backstepping design, eqs (23)-(32).

    Returns ``(e1, e2, e3, S)`` with ``x2d = -k1 e1 + dx_d`` (26) and
    ``x3d = -k2 e2 - e1 + dx2d`` (30).
    """
    e1 = x1 - x_d
    x2d = -k1 * e1 + dx_d
    e2 = x2 - x2d
    dx2d = -k1 * (x2 - dx_d) + ddx_d
    x3d = -k2 * e2 - e1 + dx2d
    e3 = x3 - x3d
    return e1, e2, e3, c1 * e1 + c2 * e2 + e3


def bsmc_control(x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, f_hat, k1, k2, k3, c1, c2, R1, R2):
    """Backstepping sliding mode control law, eq (37) [V].

    ``u = -[(c1 + c2 k1) x2 + c2 x3 + fhat + X_d + f_k + k3 S] / R2`` with
    ``X_d = -(c1 + c2 k1) dx_d - c2 ddx_d - dx3d`` and ``dx3d`` from eq (34);
    ``f_k = R1 x2`` and ``R2`` is the nominal input gain. ``f_hat`` is the
    observer's lumped-disturbance estimate [m/s^3].
    """
    S = bsmc_surface(x1, x2, x3, x_d, dx_d, ddx_d, k1, k2, c1, c2)[3]
    dx3d = (-(k1 * k2 + 1.0) * x2 - (k1 + k2) * x3
            + (k1 * k2 + 1.0) * dx_d + (k1 + k2) * ddx_d + dddx_d)
    X_d = -(c1 + c2 * k1) * dx_d - c2 * ddx_d - dx3d
    return -((c1 + c2 * k1) * x2 + c2 * x3 + f_hat + X_d + R1 * x2 + k3 * S) / R2


# ----------------------------------------------------------------------------- derivation

_t = sp.Symbol("t", real=True)
k1, k2, k3, c1, c2 = sp.symbols("k1 k2 k3 c1 c2", positive=True)
x1, x2, x3, x4 = sp.symbols("x1 x2 x3 x_4", real=True)
x_d, dx_d, ddx_d, dddx_d, ddddx_d = sp.symbols("x_d dx_d ddx_d dddx_d ddddx_d", real=True)
f_k, R_2, u = sp.symbols("f_k R_2 u", real=True)
xhat_4, e_c4, X_d, dx_3d = sp.symbols("xhat_4 e_c4 X_d dx_3d", real=True)
e1, e2, e3, S = sp.symbols("e1 e2 e3 S", real=True)
_s = sp.Symbol("s")

#: Symbols of the derived (and the paper's printed) BSMC forms, by name.
BSMC_SYMBOLS = {str(v): v for v in (k1, k2, k3, c1, c2, x1, x2, x3, x4, x_d, dx_d, ddx_d, dddx_d,
                                    ddddx_d, f_k, R_2, u, xhat_4, e_c4, X_d, dx_3d, e1, e2, e3, S)}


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


@disk_cached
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
    s = _s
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


@functools.cache
def _error_matrix_function():
    d = derive_bsmc()
    return sp.lambdify((k1, k2, k3, c1, c2), d.error_matrix, modules="numpy")


def tracking_polynomial() -> sp.Expr:
    """``det(s I - M)`` of the nominal tracking-error dynamics, factored (in ``s`` and the gains).

    Derived by :func:`derive_bsmc`; it is ``(s + k3)(s^2 + (k1 + k2 + c2) s +
    k1 k2 + c2 k1 + c1 + 1)`` (checked by the tests against that product).
    """
    return derive_bsmc().error_polynomial


def error_dynamics_matrix(gains: BSMCGains) -> np.ndarray:
    """Numeric ``M`` of the nominal tracking-error dynamics ``d[e1, e2, S]/dt = M [e1, e2, S]``.

    Derived from the law (37) by :func:`derive_bsmc` (not typed in); its
    eigenvalues are the designed poles of the backstepping/sliding part [1/s].
    """
    g = gains
    return np.array(_error_matrix_function()(g.k1, g.k2, g.k3, g.c1, g.c2), dtype=float)


def tracking_poles(gains: BSMCGains) -> list:
    """Eigenvalues of :func:`error_dynamics_matrix` in canonical order (:func:`~ehss_design.numerics.canonical_roots`) [1/s]."""
    return [complex(z) for z in canonical_roots(np.linalg.eigvals(error_dynamics_matrix(gains)))]


# ----------------------------------------------------------------------------- Theorem 2

@dataclasses.dataclass(frozen=True)
class Theorem2Condition(Result):
    """One gain condition of Theorem 2, evaluated.

    Attributes
    ----------
    condition : str
        The inequality as printed, e.g. ``"k1 > c1/2"``.
    lhs, rhs : float
        Its two sides for the given gains.
    satisfied : bool
        ``lhs > rhs``.
    """

    condition: str
    lhs: float
    rhs: float
    satisfied: bool


@dataclasses.dataclass(frozen=True, eq=False)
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
        The rate the proof gives with the ``c2 e2^2`` term of (36) kept and
        ``V3 = (e1^2 + e2^2 + S^2)/2``: ``2 min(k1 - c1/2, k2 + c2 - (c1 + 1)/2,
        k3 - 1/2)`` [1/s] (a sharper bound; the printed one is valid).
    lyapunov_rate : float
        The largest ``alpha`` with ``dV3 <= -alpha V3`` for ``e_c4 = 0``:
        twice the smallest eigenvalue of the quadratic form ``-dV3`` [1/s]. Positive
        exactly when ``V3`` is a strict Lyapunov function for these gains.
    error_eigenvalues : numpy.ndarray of complex
        Eigenvalues of the nominal error dynamics ``M`` (the designed tracking poles) [1/s].
    error_dynamics_stable : bool
        All eigenvalues in the open left half-plane.
    """

    gains: dict
    conditions: list
    satisfied: bool
    alpha0: float
    alpha0_derived: float
    lyapunov_rate: float
    error_eigenvalues: np.ndarray
    error_dynamics_stable: bool

    def __post_init__(self):
        vector_fields(self, "error_eigenvalues")


@functools.cache
def _lyapunov_form():
    d = derive_bsmc()
    xi = [e1, e2, S]
    quad = sp.expand(-d.dV3.subs(e_c4, 0))
    P = sp.Matrix(3, 3, lambda i, j: sp.Rational(1, 2) * sp.diff(quad, xi[i], xi[j]))
    return sp.lambdify((k1, k2, k3, c1, c2), P, modules="numpy")



def theorem2(gains: BSMCGains) -> Theorem2Check:
    """Evaluate Theorem 2 for ``gains``: the conditions, alpha0 (eq 44), the Lyapunov rate.

    Parameters
    ----------
    gains : BSMCGains
        ``k1, k2, k3, c1, c2`` (all > 0 by construction).

    Returns
    -------
    Theorem2Check
    """
    g = gains
    rows = [("k1 > c1/2", g.k1, g.c1 / 2), ("k2 > (c1 + 1)/2", g.k2, (g.c1 + 1) / 2), ("k3 > 1/2", g.k3, 0.5)]
    conditions = [Theorem2Condition(text, float(lhs), float(rhs), bool(lhs > rhs)) for text, lhs, rhs in rows]
    alpha0 = min(g.k1 - g.c1 / 2, g.k2 - (g.c1 + 1) / 2, g.k3 - 0.5)
    alpha0_derived = 2 * min(g.k1 - g.c1 / 2, g.k2 + g.c2 - (g.c1 + 1) / 2, g.k3 - 0.5)
    P = np.array(_lyapunov_form()(g.k1, g.k2, g.k3, g.c1, g.c2), dtype=float)
    lyapunov_rate = 2 * float(np.linalg.eigvalsh(P).min())
    eig = tracking_poles(g)
    return Theorem2Check(
        gains=g.to_dict(), conditions=conditions, satisfied=all(c.satisfied for c in conditions),
        alpha0=float(alpha0), alpha0_derived=float(alpha0_derived), lyapunov_rate=lyapunov_rate,
        error_eigenvalues=eig, error_dynamics_stable=all(z.real < 0 for z in eig),
    )


# ----------------------------------------------------------------------------- gains from a bandwidth

#: The free choices of :func:`gains_from_bandwidth` (ratios of the paper's Section 4 gains).
PLACEMENT_DEFAULTS = {"surface_ratio": 40.0, "reaching_ratio": 4.0, "c1_ratio": 0.4, "c2_ratio": 20.0}


@disk_cached
def _placement_solution():
    """Solve the derived tracking polynomial = (s + w)(s + a w)(s + b w) for k1, k2, k3, c2 given c1, c2 = r k2."""
    w, a, b, r = sp.symbols("omega_c surface_ratio reaching_ratio c2_ratio", positive=True)
    poly = sp.expand(tracking_polynomial())
    want = sp.expand((_s + w) * (_s + a * w) * (_s + b * w))
    have = sp.Poly(poly.subs(c2, r * k2), _s).all_coeffs()
    goal = sp.Poly(want, _s).all_coeffs()
    solutions = sp.solve([sp.Eq(h, g_) for h, g_ in zip(have[1:], goal[1:])], [k1, k2, k3], dict=True)
    return (w, a, b, r), solutions


@functools.cache
def _placement_functions() -> tuple:
    """:func:`_placement_solution`'s solutions as numeric functions ``(omega_c, a, b, r, c1) -> (k1, k2, k3)``.

    Evaluated in complex arithmetic (a solution may pass through the square
    root of a negative number); a sympy substitution per call cost a third of
    a second, which a tuner searching over bandwidths pays at every point.
    """
    (W, A_, B_, R_), solutions = _placement_solution()
    return tuple(sp.lambdify((W, A_, B_, R_, c1), [sol[k1], sol[k2], sol[k3]], modules="cmath", cse=True)
                 for sol in solutions)


def gains_from_bandwidth(bandwidth, *, surface_ratio=40.0, reaching_ratio=4.0, c1_ratio=0.4,
                         c2_ratio=20.0, field: str = "bsmc.bandwidth") -> BSMCGains:
    """BSMC gains that place the tracking poles at ``-omega_c``, ``-surface_ratio omega_c``, ``-reaching_ratio omega_c``.

    The characteristic polynomial of the nominal tracking-error dynamics is the
    derived :func:`tracking_polynomial`. With ``c1 = c1_ratio omega_c`` and
    ``c2 = c2_ratio k2`` the coefficient equations are solved for ``k1, k2,
    k3``; of the two solutions the one with ``k1`` near ``omega_c`` is taken, so
    that ``k1`` (the virtual control of the position error, eq 26) sets the
    tracking pole and ``k2 + c2`` the fast surface pole.

    Parameters
    ----------
    bandwidth : float
        Tracking bandwidth ``omega_c`` [rad/s].
    surface_ratio, reaching_ratio, c1_ratio, c2_ratio : float
        The free choices (see the module docstring).

    Returns
    -------
    BSMCGains

    Raises
    ------
    InputError
        When the poles cannot be placed with positive gains (``omega_c`` too
        small for the chosen ``c1``) or a ratio is out of range.
    """
    w = check_bandwidth(field, bandwidth)
    table = field.rsplit(".", 1)[0]
    a = check_range(f"{table}.surface_ratio", surface_ratio, 1.0, 1e4)
    b = check_range(f"{table}.reaching_ratio", reaching_ratio, 0.0, 1e4)
    gamma = check_range(f"{table}.c1_ratio", c1_ratio, 0.0, 1e4)
    r = check_range(f"{table}.c2_ratio", c2_ratio, 0.0, 1e4)
    found = []
    for solution in _placement_functions():
        gains = dict(zip(("k1", "k2", "k3"), (complex(v) for v in solution(complex(w), a, b, r, gamma * w))))
        if all(abs(v.imag) <= 1e-9 * max(1.0, abs(v.real)) and v.real > 0 for v in gains.values()):
            found.append({k: v.real for k, v in gains.items()})
    if not found:
        limit = (gamma + math.sqrt(gamma * gamma + 4 * a)) / (2 * a)
        raise InputError(field, bandwidth, f"must exceed {limit:.3g} rad/s to place the tracking poles with "
                                           f"positive gains (c1 = {gamma:g} omega_c)")
    best = min(found, key=lambda g: abs(g["k1"] - w))
    return BSMCGains(k1=best["k1"], k2=best["k2"], k3=best["k3"], c1=gamma * w, c2=r * best["k2"])


# ----------------------------------------------------------------------------- the design-file table


LAW_GAIN_KEYS = tuple(f.name for f in dataclasses.fields(BSMCGains))
_GAIN_KEYS = tuple(
    Key(f.name, "number", f.metadata["doc"], f.metadata["unit"], None, 0.0, f.metadata["high"],
        default_doc="placed from the bandwidth")
    for f in dataclasses.fields(BSMCGains))

#: ``[bsmc]``: the backstepping sliding mode law of CFO-BSMC and ESO-BSMC.
TABLE = Table("bsmc", "Gains of the backstepping sliding mode law (eqs 26-37) of CFO-BSMC and ESO-BSMC: all "
              "five explicitly, or placed from a tracking bandwidth (tracking poles at -omega_c, "
              "-surface_ratio omega_c, -reaching_ratio omega_c).", _GAIN_KEYS + (
    Key("bandwidth", "number", "tracking bandwidth omega_c (the slowest tracking pole)", default=None,
        default_doc="[observer] bandwidth / 10, unless the five gains are given", **BANDWIDTH_RANGE),
    Key("surface_ratio", "number", "sliding-surface pole / omega_c", "", PLACEMENT_DEFAULTS["surface_ratio"], 1.0, 1e4),
    Key("reaching_ratio", "number", "reaching-law pole k3 / omega_c", "", PLACEMENT_DEFAULTS["reaching_ratio"], 0.0, 1e4),
    Key("c1_ratio", "number", "c1 / omega_c (free choice)", "", PLACEMENT_DEFAULTS["c1_ratio"], 0.0, 1e4),
    Key("c2_ratio", "number", "c2 / k2 (free choice)", "", PLACEMENT_DEFAULTS["c2_ratio"], 0.0, 1e4),
), owner="design.bsmc", exclusive=(LAW_GAIN_KEYS, ("bandwidth",)))

#: The free parameters of an observer-based BSMC design (CFO-BSMC, ESO-BSMC): the observer
#: bandwidth (Remark 1) and the tracking bandwidth the law's poles are placed from; the pattern
#: ratios keep their values. The ranges span the actuators the toolkit is used on (the paper's
#: hydraulic resonance is 1.8 krad/s; the observer must stay well inside a 1e-4 s sampling rate).
TUNABLES = (
    Tunable("observer.bandwidth", "observer bandwidth omega_o", "rad/s", 10.0, 3.0e4, role="observer_bandwidth"),
    Tunable("bsmc.bandwidth", "tracking bandwidth omega_c", "rad/s", 1.0, 3.0e3, provenance=("law", "bandwidth"),
            role="tracking_bandwidth"),
)

#: Tracking bandwidth of a design that gives neither gains nor a bandwidth: a tenth of the
#: observer bandwidth, so that the observer is ten times faster than the loop it serves.
DEFAULT_BANDWIDTH_RATIO = 0.1


def design_gains(design) -> tuple:
    """The law's gains for ``design`` and where they came from: ``(BSMCGains, provenance)``.

    Explicit gains in ``[bsmc]`` are taken as they are; otherwise they are
    placed by :func:`gains_from_bandwidth` at ``[bsmc] bandwidth`` (default:
    :data:`DEFAULT_BANDWIDTH_RATIO` times the observer bandwidth).
    """
    table = design.table("bsmc")
    names = [f.name for f in dataclasses.fields(BSMCGains)]
    given = [n for n in names if table.get(n) is not None]
    if given:
        if len(given) < len(names):
            missing = [n for n in names if n not in given]
            raise InputError("bsmc", ", ".join(missing), "missing: give all five gains, or none and a bandwidth")
        if table.get("bandwidth") is not None:
            raise InputError("bsmc.bandwidth", table["bandwidth"], "give the five gains or a bandwidth, not both")
        gains = BSMCGains(**{n: table[n] for n in names})
        return gains, {"method": "explicit", "table": "bsmc"}
    bandwidth = table.get("bandwidth")
    derived = bandwidth is None
    if derived:
        bandwidth = DEFAULT_BANDWIDTH_RATIO * design.table("observer")["bandwidth"]
    ratios = {k: table[k] for k in PLACEMENT_DEFAULTS}
    try:
        gains = gains_from_bandwidth(bandwidth, **ratios)
    except InputError as exc:
        raise default_bandwidth_error(exc, "bsmc", derived) from None
    return gains, {"method": "tracking poles placed", "bandwidth": bandwidth,
                   "bandwidth_from": "observer bandwidth x 0.1" if derived else "bsmc.bandwidth",
                   **ratios, "poles": tracking_poles(gains)}


def default_bandwidth_error(exc, table: str, derived: bool):
    """``exc`` about ``[table] bandwidth``, saying so when the bandwidth was the default (a tenth of the observer's)."""
    if derived and exc.field == f"{table}.bandwidth":
        return InputError(exc.field, exc.value, f"{exc.reason} (the default, a tenth of the [observer] bandwidth; "
                                                f"give [{table}] bandwidth)")
    return exc


#: The law's gain names in :class:`BSMCGains` order.
LAW_GAINS = LAW_GAIN_KEYS


def observer_law_gains(design, observer: str) -> tuple:
    """Gains of an observer-based BSMC controller: ``observer``'s from ``[observer]``, the law's from ``[bsmc]``.

    Returns ``(values, provenance)`` as :attr:`ehss_design.design.registry.Controller.design_gains` does.
    """
    from ehss_design.design import observers

    observer_gains, observer_origin = observers.design_observer_gains(design, observer)
    law, law_origin = design_gains(design)
    return {**observer_gains.to_dict(), **law.to_dict()}, {"observer": observer_origin, "law": law_origin}


def law_checks(gains) -> dict:
    """Theorem 2 for the law's gains in a controller's :class:`~ehss_design.design.registry.ControllerGains`."""
    return {"theorem2": theorem2(BSMCGains(**{k: gains.values[k] for k in LAW_GAINS}))}
