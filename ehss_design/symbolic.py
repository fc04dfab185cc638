"""Symbolic derivation (sympy): plant jerk form, observer error dynamics, polynomials, placement.

Everything here is derived from the model equations by sympy; nothing is typed in
from the paper's results. The paper's printed forms live in :mod:`ehss_design.paper`
and are compared with these derivations there.

Symbols (the names ``ehss-design derive`` uses, so ``sympy.sympify`` parses its
output back): ``s, omega, l1, l2, l3, lam, le1..le4, m, A, B, beta_e, V_t, C_t,
k_t, P_s, P_L, u, f_d``.
"""

import dataclasses
import functools

import sympy as sp

from .results import Result

__all__ = [
    "SYMBOLS",
    "PlantJerkForm",
    "derive_plant",
    "ObserverErrorSystem",
    "derive_cfo",
    "derive_eso",
    "characteristic_polynomial",
    "pattern_polynomial",
    "PlacementSolution",
    "place_cfo",
    "place_eso",
]

s, omega, t = sp.symbols("s omega t")
l1, l2, l3, lam = sp.symbols("l1 l2 l3 lam", positive=True)
le1, le2, le3, le4 = sp.symbols("le1 le2 le3 le4", positive=True)
m, A, B, beta_e, V_t, C_t, k_t, P_s = sp.symbols("m A B beta_e V_t C_t k_t P_s", positive=True)
P_L, u, f_d = sp.symbols("P_L u f_d", real=True)

#: Every symbol used in derived expressions, by name.
SYMBOLS = {str(x): x for x in (s, omega, t, l1, l2, l3, lam, le1, le2, le3, le4,
                               m, A, B, beta_e, V_t, C_t, k_t, P_s, P_L, u, f_d)}


# ----------------------------------------------------------------------------- plant

@dataclasses.dataclass(frozen=True)
class PlantJerkForm(Result):
    """The jerk form (4)-(5) derived from eqs (1)-(3).

    ``dddx_p = R1 x2 + R2 u + F`` where ``F = phi P_L + F_force`` and
    ``F_force`` collects the load-force terms (``f_d`` and its derivative).

    Attributes
    ----------
    jerk : sympy.Expr
        ``dddx_p`` as a function of ``x2, x3, P_L, u, f_d, df_d`` (before collecting).
    R1, R2, phi, F : sympy.Expr
        Coefficients of eq (5) as derived.
    natural_frequency, damping_ratio : sympy.Expr
        Of the linearised actuator (valve at ``P_L = 0``): ``omega_h`` [rad/s] and
        ``zeta_h`` [-] of the velocity-to-command transfer function's denominator.
    """

    jerk: sp.Expr
    R1: sp.Expr
    R2: sp.Expr
    phi: sp.Expr
    F: sp.Expr
    natural_frequency: sp.Expr
    damping_ratio: sp.Expr

    def numeric(self, plant, P_L_value=0.0, u_sign=1) -> dict:
        """Numeric values [SI] for a :class:`~ehss_design.params.PlantParameters`.

        ``R2`` is evaluated at ``P_L = P_L_value`` with ``sign(u) = u_sign``.
        """
        subs = {SYMBOLS[k]: v for k, v in plant.to_dict().items()}
        r2 = self.R2.subs(sp.sign(u), u_sign).subs(P_L, P_L_value)
        return {
            "R1": float(self.R1.subs(subs)),
            "R2": float(r2.subs(subs)),
            "phi": float(self.phi.subs(subs)),
            "natural_frequency": float(self.natural_frequency.subs(subs)),
            "damping_ratio": float(self.damping_ratio.subs(subs)),
        }


@functools.cache
def derive_plant() -> PlantJerkForm:
    """Derive the jerk form (4)-(5) from eqs (1)-(3).

    Eq (1): ``P_L A = m ddx_p + B dx_p + f_d``; eq (2):
    ``dP_L = 4 beta_e / V_t (Q_L - A dx_p - C_t P_L)``; eq (3):
    ``Q_L = k_t u sqrt(P_s - P_L sign u)``. Differentiating (1) once and
    substituting (2), (3) and (1) solved for ``P_L`` gives ``dddx_p``, which
    is then split into the terms in ``x2``, ``u``, ``P_L`` and the rest.
    """
    x2, x3, df_d = sp.symbols("x2 x3 df_d", real=True)
    Q_L = k_t * u * sp.sqrt(P_s - P_L * sp.sign(u))
    dP_L = 4 * beta_e / V_t * (Q_L - A * x2 - C_t * P_L)
    # d/dt of eq (1): A dP_L = m dddx_p + B x3 + df_d
    jerk = (A * dP_L - B * x3 - df_d) / m
    # eliminate x3 with eq (1): x3 = (P_L A - B x2 - f_d) / m, keeping P_L as the state
    jerk = sp.expand(jerk.subs(x3, (P_L * A - B * x2 - f_d) / m))
    R1 = sp.factor(jerk.coeff(x2))
    R2 = sp.factor(jerk.coeff(u))
    rest = sp.expand(jerk - R1 * x2 - R2 * u)
    phi = sp.factor(rest.coeff(P_L))
    F = sp.collect(rest, [P_L, f_d, df_d])
    # linearised actuator at P_L = 0: velocity response to u is K / (s^2 + 2 zeta w s + w^2)
    # from m dv = A P_L - B v, V_t/(4 beta_e) dP_L = Kq u - A v - C_t P_L
    den = sp.expand((m * s + B) * (V_t / (4 * beta_e) * s + C_t) + A ** 2)
    poly = sp.Poly(den, s)
    a2, a1, a0 = poly.all_coeffs()
    wn = sp.sqrt(a0 / a2)
    zeta = sp.simplify(a1 / (2 * sp.sqrt(a0 * a2)))
    return PlantJerkForm(
        jerk=jerk,
        R1=R1, R2=R2, phi=phi, F=F,
        natural_frequency=sp.simplify(wn), damping_ratio=zeta,
    )


# ----------------------------------------------------------------------------- observers

@dataclasses.dataclass(frozen=True)
class ObserverErrorSystem(Result):
    """Estimation-error dynamics of an observer, derived from its equations.

    ``dE/dt = A E + B df_u`` with ``E = [e1, e2, e3, e4]`` where ``e1..e3`` are
    the state errors and ``e4 = f_u - fhat_u`` the disturbance-estimation error.

    Attributes
    ----------
    name : str
        ``"cfo"`` or ``"eso"``.
    gains : tuple of sympy.Symbol
        The observer's gain symbols.
    A, B : sympy.Matrix
        Error-system matrices (4x4 and 4x1).
    polynomial : sympy.Expr
        Characteristic polynomial ``det(s I - A)``, expanded and collected in ``s``.
    """

    name: str
    gains: tuple
    A: sp.Matrix
    B: sp.Matrix
    polynomial: sp.Expr

    def coefficients(self) -> list:
        """Coefficients of :attr:`polynomial`, highest power of ``s`` first."""
        return sp.Poly(self.polynomial, s).all_coeffs()


def _error_matrices(state_error_rates, estimate_error_rate, errors, fu_rate):
    """Jacobian of the error rates with respect to the errors, and of f_u's rate."""
    rates = sp.Matrix(list(state_error_rates) + [estimate_error_rate])
    E = sp.Matrix(errors)
    A_mat = sp.simplify(rates.jacobian(E))
    B_mat = sp.simplify(rates.jacobian(sp.Matrix([fu_rate])))
    residual = sp.simplify(rates - A_mat * E - B_mat * fu_rate)
    if residual != sp.zeros(4, 1):  # the error dynamics must be linear and autonomous
        raise AssertionError(f"error dynamics not linear in the errors: {residual.T}")
    return A_mat, B_mat


@functools.cache
def derive_cfo() -> ObserverErrorSystem:
    """Error dynamics of the CFO (9) against the extended plant (8).

    Plant (8): ``dx1 = x2, dx2 = x3, dx3 = f_k + R2 u + x4, dx4 = df_u`` with
    ``x4 = f_u``. Observer (9): ``dz1 = z2, dz2 = z3,
    dz3 = f_k + R2 u + L e_c + z4, dz4 = lambda L e_c``, ``fhat_u = L e_c + z4``.
    The error state is ``[x1 - z1, x2 - z2, x3 - z3, x4 - fhat_u]``.
    """
    x = sp.symbols("x1:5", real=True)
    z = sp.symbols("z1:5", real=True)
    fk, R2s, dfu = sp.symbols("f_k R_2 df_u", real=True)
    ec = [x[0] - z[0], x[1] - z[1], x[2] - z[2]]
    Lec = l3 * ec[0] + l2 * ec[1] + l1 * ec[2]
    dx = [x[1], x[2], fk + R2s * u + x[3], dfu]
    dz = [z[1], z[2], fk + R2s * u + Lec + z[3], lam * Lec]
    f_hat = Lec + z[3]
    # time derivative of fhat along the trajectories (chain rule through x and z)
    dfhat = sum(sp.diff(f_hat, xi) * dxi for xi, dxi in zip(x, dx)) + \
        sum(sp.diff(f_hat, zi) * dzi for zi, dzi in zip(z, dz))
    e = sp.symbols("e1:5", real=True)
    # express everything in the errors: z_i = x_i - e_i (i<4), z4 from e4 = x4 - fhat
    z_of_e = {z[0]: x[0] - e[0], z[1]: x[1] - e[1], z[2]: x[2] - e[2]}
    z4_of_e = sp.solve(sp.Eq(e[3], x[3] - f_hat.subs(z_of_e)), z[3])[0]
    z_of_e[z[3]] = z4_of_e
    state_rates = [sp.expand((dx[i] - dz[i]).subs(z_of_e)) for i in range(3)]
    estimate_rate = sp.expand((dx[3] - dfhat).subs(z_of_e))
    A_mat, B_mat = _error_matrices(state_rates, estimate_rate, e, dfu)
    poly = sp.collect(sp.expand((s * sp.eye(4) - A_mat).det()), s)
    return ObserverErrorSystem("cfo", (l1, l2, l3, lam), A_mat, B_mat, poly)


@functools.cache
def derive_eso() -> ObserverErrorSystem:
    """Error dynamics of the fourth-order linear ESO driven by ``x1`` only.

    ``dz1 = z2 + le1 e, dz2 = z3 + le2 e, dz3 = f_k + R2 u + z4 + le3 e,
    dz4 = le4 e`` with ``e = x1 - z1``; the estimate is ``z4``.
    """
    x = sp.symbols("x1:5", real=True)
    z = sp.symbols("z1:5", real=True)
    fk, R2s, dfu = sp.symbols("f_k R_2 df_u", real=True)
    err = x[0] - z[0]
    dx = [x[1], x[2], fk + R2s * u + x[3], dfu]
    dz = [z[1] + le1 * err, z[2] + le2 * err, fk + R2s * u + z[3] + le3 * err, le4 * err]
    e = sp.symbols("e1:5", real=True)
    z_of_e = {z[i]: x[i] - e[i] for i in range(4)}
    rates = [sp.expand((dx[i] - dz[i]).subs(z_of_e)) for i in range(4)]
    A_mat, B_mat = _error_matrices(rates[:3], rates[3], e, dfu)
    poly = sp.collect(sp.expand((s * sp.eye(4) - A_mat).det()), s)
    return ObserverErrorSystem("eso", (le1, le2, le3, le4), A_mat, B_mat, poly)


def characteristic_polynomial(observer: str) -> sp.Expr:
    """Characteristic polynomial of ``"cfo"`` (eq 16) or ``"eso"`` in ``s`` and the gains."""
    return {"cfo": derive_cfo, "eso": derive_eso}[observer]().polynomial


# ----------------------------------------------------------------------------- placement

def pattern_polynomial(pattern: str, bandwidth=omega) -> sp.Expr:
    """Desired fourth-order polynomial for a named pole pattern scaled by ``omega``.

    ``"paper"``: ``(s + omega)^2 (s + 4 omega)^2`` (eq 20); ``"equal"``:
    ``(s + omega)^4``; ``"butterworth"``: fourth-order Butterworth with
    cut-off ``omega``.
    """
    w = sp.sympify(bandwidth)
    if pattern == "paper":
        return sp.expand((s + w) ** 2 * (s + 4 * w) ** 2)
    if pattern == "equal":
        return sp.expand((s + w) ** 4)
    if pattern == "butterworth":
        # poles w exp(+-j theta) with theta = pi/8, 3pi/8 from the negative real axis:
        # each conjugate pair gives s^2 + 2 cos(theta) w s + w^2
        return sp.expand(sp.prod([s ** 2 + 2 * sp.cos(theta) * w * s + w ** 2
                                  for theta in (sp.pi / 8, 3 * sp.pi / 8)]))
    raise ValueError(f"unknown pattern {pattern!r}")


@dataclasses.dataclass(frozen=True)
class PlacementSolution(Result):
    """All solutions of the placement equations (eq 21) with real positive gains.

    Attributes
    ----------
    equations : list of sympy.Eq
        Coefficient matching, gains polynomial = desired polynomial.
    solutions : list of dict
        Each a mapping gain symbol -> sympy value (real and positive).
    all_solutions : list of dict
        Every solution sympy found, complex or non-positive ones included.
    unique : bool
        True when exactly one solution has real positive gains.
    """

    equations: list
    solutions: list
    all_solutions: list
    unique: bool


def _admissible(values) -> bool:
    """True when every value is real and strictly positive."""
    for v in values:
        num = complex(sp.N(v, 30))
        if abs(num.imag) > 1e-12 * max(1.0, abs(num.real)) or num.real <= 0:
            return False
    return True


def _polynomial_roots(poly_expr, var):
    """Roots of a polynomial in ``var`` whose coefficients may contain ``omega``.

    The patterns are homogeneous in ``omega`` (``lambda`` scales as ``omega``), so
    with ``var = omega x`` the polynomial in ``x`` has constant coefficients.
    Rational coefficients give exact roots; irrational ones (Butterworth) give
    roots to 30 significant digits.
    """
    x = sp.Dummy("x")
    expr = poly_expr
    if expr.has(omega):
        expr = sp.expand(expr.subs(var, omega * x))
        expr = sp.expand(sp.cancel(expr / omega ** sp.Poly(expr, omega).degree()))
        if expr.has(omega):
            raise ValueError("placement polynomial is not homogeneous in omega")
        scale = omega
    else:
        expr = expr.subs(var, x)
        scale = 1
    poly = sp.Poly(expr, x)
    if all(c.is_rational for c in poly.all_coeffs()):
        roots = poly.all_roots()
    else:
        roots = [sp.Float(r.real, 30) if abs(complex(r).imag) < 1e-25 else r
                 for r in (complex(r) for r in poly.nroots(n=30))]
        roots = [sp.sympify(r) for r in roots]
    return [scale * r for r in roots]


def _place(system: ObserverErrorSystem, desired: sp.Expr) -> PlacementSolution:
    """Coefficient matching; the gains are eliminated one at a time.

    For the CFO, ``l1, l2, l3`` enter linearly once ``lambda`` is fixed, so they
    are solved for in terms of ``lambda`` and substituted into the last
    equation, leaving a polynomial in ``lambda`` whose roots give every solution.
    """
    have = sp.Poly(system.polynomial, s).all_coeffs()
    want = sp.Poly(sp.expand(desired), s).all_coeffs()
    if len(want) != 5 or want[0] != 1:
        raise ValueError("desired polynomial must be monic of degree 4")
    plain = {g: sp.Symbol(g.name) for g in system.gains}  # drop assumptions to see every root
    equations = [sp.Eq(h, w) for h, w in zip(have[1:], want[1:])]
    eqs = [eq.subs(plain) for eq in equations]
    gains = list(plain.values())
    *linear, last = gains
    if all(sp.degree(eq.lhs - eq.rhs, g) <= 1 for eq in eqs for g in gains) and \
            not any((eq.lhs - eq.rhs).has(*gains) and sp.Poly(eq.lhs - eq.rhs, *gains).total_degree() > 1
                    for eq in eqs):
        found = sp.solve(eqs, gains, dict=True)
    else:
        partial = sp.solve(eqs[:-1], linear, dict=True)[0]
        residual = sp.numer(sp.together((eqs[-1].lhs - eqs[-1].rhs).subs(partial)))
        roots = _polynomial_roots(sp.expand(residual), last)
        found = [{**{g: sp.simplify(v.subs(last, r)) for g, v in partial.items()}, last: r}
                 for r in roots]
    back = {v: k for k, v in plain.items()}
    all_solutions = [{back[k]: sp.simplify(v) for k, v in sol.items()} for sol in found]
    good = [sol for sol in all_solutions
            if _admissible([sol[g].subs(omega, 1) for g in system.gains])]
    return PlacementSolution(equations, good, all_solutions, len(good) == 1)


def place_cfo(desired: sp.Expr) -> PlacementSolution:
    """Solve eq (21): CFO gains ``(l1, l2, l3, lambda)`` giving the polynomial ``desired``.

    The equations are nonlinear in ``lambda`` (a cubic after elimination), so
    there may be up to three solutions; all real positive ones are returned.
    """
    return _place(derive_cfo(), desired)


def place_eso(desired: sp.Expr) -> PlacementSolution:
    """ESO gains ``le1..le4`` by coefficient matching (linear, always unique)."""
    return _place(derive_eso(), desired)
