"""Symbolic derivation (sympy): plant jerk form, observer error dynamics, polynomials, placement.

Everything here is derived from the model equations by sympy; nothing is typed in
from the paper's results. The paper's printed forms live in :mod:`ehss_design.studies.paper`
and are compared with these derivations there.

Symbols (the names ``ehss-design derive`` uses, so ``sympy.sympify`` parses its
output back): ``s, omega, l1, l2, l3, lam, le1..le4, m, A, B, beta_e, V_t, C_t,
k_t, P_s, P_L, u, f_d``.
"""

import dataclasses
import functools

import sympy as sp

from ehss_design.model import dynamics
from ehss_design.results import Result

__all__ = [
    "SYMBOLS",
    "PlantJerkForm",
    "derive_plant",
    "ObserverErrorSystem",
    "derive_cfo",
    "derive_eso",
    "characteristic_polynomial",
    "epsilon",
    "RouthArray",
    "routh_array",
    "observer_routh",
    "stability_conditions",
    "pattern_poles",
    "desired_polynomial",
    "pattern_polynomial",
    "PlacementSolution",
    "place_cfo",
    "place_eso",
    "place",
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
        """Numeric values [SI] for a :class:`~ehss_design.model.parameters.PlantParameters`.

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
    jerk = sp.expand(jerk.subs(x3, dynamics.plant_acceleration(x2, P_L, f_d, m, A, B)))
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
    ``x4 = f_u`` and the nominal ``f_k = R1 x2``. Observer (9):
    :func:`ehss_design.model.dynamics.cfo_derivatives` and
    :func:`~ehss_design.model.dynamics.cfo_estimate` (``fhat_u = L e_c + z4``), called
    with sympy symbols. The error state is ``[x1 - z1, x2 - z2, x3 - z3, x4 - fhat_u]``.
    """
    x = sp.symbols("x1:5", real=True)
    z = sp.symbols("z1:5", real=True)
    R1s, R2s, dfu = sp.symbols("R_1 R_2 df_u", real=True)
    fk = R1s * x[1]
    dx = [x[1], x[2], fk + R2s * u + x[3], dfu]
    dz = list(dynamics.cfo_derivatives(*z, x[0], x[1], x[2], u, l1, l2, l3, lam, R1s, R2s))
    f_hat = dynamics.cfo_estimate(*z, x[0], x[1], x[2], l1, l2, l3)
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
    dz4 = le4 e`` with ``e = x1 - z1`` (:func:`ehss_design.model.dynamics.eso_derivatives`,
    called with sympy symbols, against the plant (8) with the nominal ``f_k = R1 x2``);
    the estimate is ``z4``.
    """
    x = sp.symbols("x1:5", real=True)
    z = sp.symbols("z1:5", real=True)
    R1s, R2s, dfu = sp.symbols("R_1 R_2 df_u", real=True)
    dx = [x[1], x[2], R1s * x[1] + R2s * u + x[3], dfu]
    dz = list(dynamics.eso_derivatives(*z, x[0], x[1], u, le1, le2, le3, le4, R1s, R2s))
    e = sp.symbols("e1:5", real=True)
    z_of_e = {z[i]: x[i] - e[i] for i in range(4)}
    rates = [sp.expand((dx[i] - dz[i]).subs(z_of_e)) for i in range(4)]
    A_mat, B_mat = _error_matrices(rates[:3], rates[3], e, dfu)
    poly = sp.collect(sp.expand((s * sp.eye(4) - A_mat).det()), s)
    return ObserverErrorSystem("eso", (le1, le2, le3, le4), A_mat, B_mat, poly)


def characteristic_polynomial(observer: str) -> sp.Expr:
    """Characteristic polynomial of ``"cfo"`` (eq 16) or ``"eso"`` in ``s`` and the gains."""
    return {"cfo": derive_cfo, "eso": derive_eso}[observer]().polynomial


# ----------------------------------------------------------------------------- Routh

#: The small positive number that replaces a zero first element of a Routh row.
epsilon = sp.Symbol("epsilon", positive=True)


@dataclasses.dataclass(frozen=True)
class RouthArray(Result):
    """The Routh array of a polynomial and the stability conditions read from it.

    Attributes
    ----------
    polynomial : sympy.Expr
        The polynomial, with a positive leading coefficient (a numeric negative
        one is negated first; that changes no root).
    variable : sympy.Symbol
    rows : list of list of sympy.Expr
        Row ``k`` belongs to ``variable**(degree - k)``. Entries contain
        :data:`epsilon` when a zero first element had to be replaced.
    first_column : list of sympy.Expr
        ``rows[k][0]``.
    conditions : list of sympy.Expr
        One per row: an expression that has the sign of the first-column entry
        (for ``epsilon -> 0+`` where :data:`epsilon` occurs). Positive
        numeric factors, positive symbols and earlier conditions are removed
        from denominators, so each condition is a polynomial where the entry was
        a ratio: the array is Hurwitz exactly when every condition is > 0.
        Taken one at a time, a later condition has the entry's sign only while
        the earlier ones hold.
    epsilon_rows : tuple of int
        Rows whose zero first element was replaced by :data:`epsilon`.
    auxiliary : tuple of sympy.Expr
        Auxiliary polynomials of all-zero rows (each such row was replaced by the
        coefficients of the auxiliary polynomial's derivative). Their roots are
        roots of the polynomial, symmetric about the origin.
    stable : bool or None
        For numeric coefficients: True when every root has a negative real part
        (all first-column entries > 0, no zero first element, no all-zero row).
        None when the coefficients are symbolic.
    rhp_roots : int or None
        For numeric coefficients: the number of roots with a positive real part
        (sign changes of the first column).
    """

    polynomial: sp.Expr
    variable: sp.Symbol
    rows: list
    first_column: list
    conditions: list
    epsilon_rows: tuple = ()
    auxiliary: tuple = ()
    stable: object = None
    rhp_roots: object = None

    def first_column_limit(self) -> list:
        """First-column entries with ``epsilon -> 0+`` (``+-oo`` or 0 where they blow up or vanish)."""
        return [_epsilon_limit(e) for e in self.first_column]


def _coefficient_list(poly, var):
    """Coefficients, highest power first, of an expression, a Poly or a sequence."""
    if isinstance(poly, sp.Poly):
        coeffs = poly.all_coeffs()
    elif isinstance(poly, (list, tuple)):
        coeffs = [sp.sympify(c) for c in poly]
        while coeffs and coeffs[0] == 0:
            coeffs.pop(0)
    else:
        coeffs = sp.Poly(sp.expand(sp.sympify(poly)), var).all_coeffs()
    return [sp.Rational(c) if isinstance(c, (float, sp.Float)) else sp.sympify(c) for c in coeffs]


def _is_zero(expr) -> bool:
    return sp.cancel(expr) == 0


def _epsilon_lead(expr):
    """Leading coefficient and power of ``expr`` as ``epsilon -> 0+``: ``expr ~ c epsilon**k``."""
    if not expr.has(epsilon):
        return expr, 0
    num, den = sp.fraction(sp.cancel(sp.together(expr)))

    def lowest(p):
        terms = sp.Poly(p, epsilon).terms()
        (k,), c = min(terms, key=lambda t: t[0][0])
        return c, k

    cn, kn = lowest(num)
    cd, kd = lowest(den)
    return sp.cancel(cn / cd), kn - kd


def _epsilon_limit(expr):
    c, k = _epsilon_lead(expr)
    if k == 0:
        return c
    if k > 0:
        return sp.S.Zero
    return sp.oo * sp.sign(c) if c.is_number else sp.oo * c


def _sign_condition(entry, earlier):
    """An expression with the sign of ``entry`` (given the ``earlier`` conditions > 0)."""
    lead, _ = _epsilon_lead(entry)
    if lead.is_number:
        return lead
    num, den = sp.fraction(sp.factor(sp.together(lead)))
    keep_num = [f for f in sp.Mul.make_args(num) if not (f.is_number and f.is_positive)]
    sign = 1
    keep_den = []
    for f in sp.Mul.make_args(den):
        base, power = f.as_base_exp()
        if f.is_positive or (f.is_number and f.is_positive):
            continue
        if power.is_even is True:  # an even power of a non-zero factor is positive
            continue
        matched = False
        for c in earlier:
            if sp.expand(base - c) == 0:
                matched = True
                break
            if sp.expand(base + c) == 0:
                matched, sign = True, sign * (-1) ** power
                break
        if not matched:
            keep_den.append(f)
    return sp.expand(sign * sp.Mul(*keep_num) * sp.Mul(*keep_den))


def routh_array(poly, var=s) -> RouthArray:
    """Routh array and stability conditions of a polynomial in ``var``.

    Works for numeric and symbolic coefficients (sympy has no Routh routine).
    A first element that is zero in a row that is not all zero is replaced by
    :data:`epsilon` (a small positive number) and the first column is read for
    ``epsilon -> 0+``. An all-zero row is replaced by the coefficients of the
    derivative of the auxiliary polynomial formed from the row above.

    Parameters
    ----------
    poly : sympy.Expr, sympy.Poly or sequence
        The polynomial, or its coefficients with the highest power first.
        Python and sympy floats are converted to the rationals they stand for
        exactly, so a numeric verdict is exact for the coefficients given.
    var : sympy.Symbol
        The polynomial's variable (default ``s``).

    Returns
    -------
    RouthArray

    Examples
    --------
    >>> a1, a2, a3 = sp.symbols("a1 a2 a3", positive=True)
    >>> routh_array(s**3 + a1*s**2 + a2*s + a3).conditions
    [1, a1, a1*a2 - a3, a3]
    >>> r = routh_array([1, 2, 2, 4, 11, 10])  # zero first element at s^3
    >>> r.epsilon_rows, r.rhp_roots
    ((2,), 2)
    """
    coeffs = _coefficient_list(poly, var)
    n = len(coeffs) - 1
    if n < 1:
        raise ValueError("the polynomial must have degree >= 1")
    if coeffs[0].is_number and coeffs[0].is_negative:
        coeffs = [-c for c in coeffs]
    width = n // 2 + 1
    rows = [coeffs[0::2], coeffs[1::2]]
    rows = [r + [sp.S.Zero] * (width - len(r)) for r in rows]
    eps_rows, auxiliary = [], []

    def repair(k):
        row = rows[k]
        if all(_is_zero(e) for e in row):
            order = n - (k - 1)
            aux = sum(c * var ** (order - 2 * j) for j, c in enumerate(rows[k - 1]) if order - 2 * j >= 0)
            auxiliary.append(sp.expand(aux))
            d = sp.Poly(sp.diff(aux, var), var).all_coeffs() if order > 0 else [sp.S.Zero]
            d = d[0::2]
            rows[k] = [sp.sympify(c) for c in d] + [sp.S.Zero] * (width - len(d))
            row = rows[k]
        if _is_zero(row[0]) and not all(_is_zero(e) for e in row):
            row[0] = epsilon
            eps_rows.append(k)

    repair(1)
    for k in range(2, n + 1):
        above, top = rows[k - 1], rows[k - 2]
        new = [sp.cancel((above[0] * top[j + 1] - top[0] * above[j + 1]) / above[0])
               for j in range(width - 1)] + [sp.S.Zero]
        rows.append(new)
        repair(k)
    first = [r[0] for r in rows]
    conditions = []
    for entry in first:
        conditions.append(_sign_condition(entry, [c for c in conditions if not c.is_number]))
    polynomial = sp.expand(sum(c * var ** (n - i) for i, c in enumerate(coeffs)))
    numeric = all(c.is_number for c in coeffs)
    stable = rhp = None
    if numeric:
        signs = [sp.sign(c) for c in conditions]
        rhp = sum(1 for a, b in zip(signs, signs[1:]) if a * b < 0)
        stable = not eps_rows and not auxiliary and all(x > 0 for x in signs)
    return RouthArray(polynomial, var, rows, first, conditions,
                      tuple(eps_rows), tuple(auxiliary), stable, rhp)


@functools.cache
def observer_routh(observer: str) -> RouthArray:
    """Routh array of the characteristic polynomial of ``"cfo"`` (eq 16) or ``"eso"``.

    For the CFO (``a1 = l1, a2 = l2 + lam l1, a3 = l3 + lam l2, a4 = lam l3``)
    the conditions are the Hurwitz ones, ``a1``, ``a1 a2 - a3``,
    ``(a1 a2 - a3) a3 - a1^2 a4`` and ``a4``; :mod:`ehss_design.studies.paper` compares
    them with eq (15) and the array printed in the proof of Theorem 1.
    """
    return routh_array(characteristic_polynomial(observer), s)


def stability_conditions(observer: str) -> list:
    """The non-trivial Routh conditions (each must be > 0) of ``"cfo"`` or ``"eso"``.

    The leading ``1 > 0`` is left out; the gains are positive symbols, so
    conditions such as ``l1`` or ``lam*l3`` stay in the list.
    """
    return [c for c in observer_routh(observer).conditions if not c.is_number]


# ----------------------------------------------------------------------------- placement

def pattern_poles(pattern: str, bandwidth=omega) -> list:
    """The four desired poles of a named pattern scaled by ``bandwidth``.

    ``"paper"``: ``-omega, -omega, -4 omega, -4 omega`` (eq 20); ``"equal"``:
    ``-omega`` four times; ``"butterworth"``: fourth-order Butterworth with
    cut-off ``omega``, ``-omega exp(+-j theta)`` for ``theta = pi/8, 3 pi/8``.
    """
    w = sp.sympify(bandwidth)
    if pattern == "paper":
        return [-w, -w, -4 * w, -4 * w]
    if pattern == "equal":
        return [-w] * 4
    if pattern == "butterworth":
        return [-w * (sp.cos(theta) + sign * sp.I * sp.sin(theta))
                for theta in (sp.pi / 8, 3 * sp.pi / 8) for sign in (1, -1)]
    raise ValueError(f"unknown pattern {pattern!r}")


def desired_polynomial(poles) -> sp.Expr:
    """Monic polynomial ``prod(s - p)`` of ``poles`` (complex ones in conjugate pairs).

    Raises ValueError when the coefficients are not real.
    """
    poly = sp.expand(sp.prod([s - sp.sympify(p) for p in poles]))
    coeffs = sp.Poly(poly, s).all_coeffs()
    real = []
    for c in coeffs:
        if c.has(sp.I):
            c = sp.expand(sp.simplify(c))
        if c.has(sp.I):
            raise ValueError("complex poles must come in conjugate pairs")
        real.append(c)
    return sp.expand(sum(c * s ** (len(real) - 1 - i) for i, c in enumerate(real)))


def pattern_polynomial(pattern: str, bandwidth=omega) -> sp.Expr:
    """Desired fourth-order polynomial for a named pole pattern scaled by ``omega``.

    ``"paper"``: ``(s + omega)^2 (s + 4 omega)^2`` (eq 20); ``"equal"``:
    ``(s + omega)^4``; ``"butterworth"``: fourth-order Butterworth with
    cut-off ``omega`` (see :func:`pattern_poles`).
    """
    return desired_polynomial(pattern_poles(pattern, bandwidth))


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
    eliminant : sympy.Expr or None
        For the CFO: the polynomial in ``lam`` left after ``l1, l2, l3`` are
        eliminated (a cubic, ``l1 lam^3 - a2 lam^2 + a3 lam - a4`` with the
        desired coefficients ``a_i``; equivalently ``p(-lam) = lam^4`` for the
        desired polynomial ``p``). Its roots give :attr:`all_solutions`.
        None for the ESO, whose equations are linear.
    """

    equations: list
    solutions: list
    all_solutions: list
    unique: bool
    eliminant: object = None

    def real_solutions(self) -> list:
        """Solutions of :attr:`all_solutions` whose gains are all real (any sign)."""
        def real(v):
            z = complex(sp.N(v.subs(omega, 1), 30))
            return abs(z.imag) <= 1e-12 * max(1.0, abs(z))

        return [sol for sol in self.all_solutions if all(real(v) for v in sol.values())]


def _admissible(values) -> bool:
    """True when every value is real and strictly positive."""
    for v in values:
        num = complex(sp.N(v, 30))
        if abs(num.imag) > 1e-12 * max(1.0, abs(num.real)) or num.real <= 0:
            return False
    return True


def _numeric_root(r):
    """A numeric root to 30 digits, real when its imaginary part is rounding."""
    value = complex(sp.N(r, 30))
    if abs(value.imag) <= 1e-25 * max(1.0, abs(value.real)):
        return sp.Float(sp.N(sp.re(r), 30), 30)
    return sp.N(r, 30)


def _polynomial_roots(poly_expr, var):
    """Roots of a polynomial in ``var`` whose coefficients may contain ``omega``.

    The patterns are homogeneous in ``omega`` (``lambda`` scales as ``omega``), so
    with ``var = omega x`` the polynomial in ``x`` has constant coefficients.
    Rational coefficients give exact roots for the factors of degree <= 2 over
    the rationals and 30-digit floats for the others; irrational coefficients
    (Butterworth) give roots to 30 significant digits.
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
        # exact roots of the linear and quadratic factors over the rationals; the
        # others to 30 digits (refining CRootOf that far is slow)
        roots = []
        for factor, multiplicity in poly.factor_list()[1]:
            if factor.degree() <= 2:
                found = list(sp.roots(factor, multiple=True))
            else:
                found = [_numeric_root(sp.sympify(r)) for r in factor.nroots(n=30)]
            roots += found * multiplicity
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
    back = {v: k for k, v in plain.items()}
    # unevaluated: with positive gain symbols, Eq(l1, -10) would evaluate to False
    equations = [sp.Eq(h, w, evaluate=False) for h, w in zip(have[1:], want[1:])]
    eqs = [sp.Eq(h.subs(plain), w, evaluate=False) for h, w in zip(have[1:], want[1:])]
    gains = list(plain.values())
    *linear, last = gains
    eliminant = None
    if all(sp.degree(eq.lhs - eq.rhs, g) <= 1 for eq in eqs for g in gains) and \
            not any((eq.lhs - eq.rhs).has(*gains) and sp.Poly(eq.lhs - eq.rhs, *gains).total_degree() > 1
                    for eq in eqs):
        found = sp.solve(eqs, gains, dict=True)
    else:
        partial = sp.solve(eqs[:-1], linear, dict=True)[0]
        residual = sp.expand(sp.numer(sp.together((eqs[-1].lhs - eqs[-1].rhs).subs(partial))))
        eliminant = sp.collect(residual.subs(back), system.gains[-1])
        roots = _polynomial_roots(residual, last)
        found = [{**{g: v.subs(last, r) for g, v in partial.items()}, last: r} for r in roots]
    inexact = any(v.has(sp.Float) for sol in found for v in sol.values())
    tidy = (lambda v: sp.expand(sp.N(v, 30))) if inexact else sp.simplify
    all_solutions = [{back[k]: tidy(v) for k, v in sol.items()} for sol in found]
    good = [sol for sol in all_solutions
            if _admissible([sol[g].subs(omega, 1) for g in system.gains])]
    return PlacementSolution(equations, good, all_solutions, len(good) == 1, eliminant)


@functools.cache
def place_cfo(desired: sp.Expr) -> PlacementSolution:
    """Solve eq (21): CFO gains ``(l1, l2, l3, lambda)`` giving the polynomial ``desired``.

    With ``l1 = a1``, ``l2 = a2 - lambda a1`` and ``l3 = a3 - lambda a2 +
    lambda^2 a1`` the last equation leaves the cubic
    ``a1 lambda^3 - a2 lambda^2 + a3 lambda - a4 = 0``, i.e. ``p(-lambda) =
    lambda^4``: up to three solutions, all real positive ones are returned. For
    the paper's pattern the cubic is ``(5 lambda - 4 omega)(2 lambda^2 - 5 omega
    lambda + 4 omega^2)`` and the quadratic's discriminant is ``-7 omega^2 < 0``,
    so eq (22) is the only real solution.
    """
    return _place(derive_cfo(), desired)


@functools.cache
def place_eso(desired: sp.Expr) -> PlacementSolution:
    """ESO gains ``le1..le4`` by coefficient matching (linear, always unique)."""
    return _place(derive_eso(), desired)


def place(observer: str, poles=None, pattern: str = None, bandwidth=omega) -> PlacementSolution:
    """Gains of ``"cfo"`` or ``"eso"`` for a list of ``poles`` or a named ``pattern``.

    Exactly one of ``poles`` (four values, complex ones in conjugate pairs) and
    ``pattern`` (scaled by ``bandwidth``, the symbol ``omega`` by default) is given.
    """
    if (poles is None) == (pattern is None):
        raise ValueError("give either poles or pattern")
    desired = desired_polynomial(poles) if poles is not None else pattern_polynomial(pattern, bandwidth)
    return {"cfo": place_cfo, "eso": place_eso}[observer](desired)
