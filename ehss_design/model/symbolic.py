"""Symbolic derivation (sympy) of the plant, and the Routh and pole-placement machinery.

Everything here is derived from the model equations by sympy; nothing is typed in
from the paper's results. The plant's jerk form (4)-(5) is derived from
eqs (1)-(3) as :mod:`ehss_design.model.plant` implements them. The Routh array and
the coefficient-matching placement are generic: the observers and control laws
of :mod:`ehss_design.design` apply them to their own characteristic polynomials.
The paper's printed forms live in :mod:`ehss_design.studies.printed` and are
compared with these derivations in :mod:`ehss_design.studies.audit`.

Symbols (the names ``ehss-design derive`` uses, so ``sympy.sympify`` parses its
output back): ``s, omega, t, m, A, B, beta_e, V_t, C_t, k_t, P_s, P_L, u, f_d``.
"""

import dataclasses

import sympy as sp

from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.cache import disk_cached
from ehss_design.results import Result

__all__ = [
    "SYMBOLS",
    "PlantJerkForm",
    "derive_plant",
    "epsilon",
    "RouthArray",
    "routh_array",
    "pattern_poles",
    "desired_polynomial",
    "pattern_polynomial",
    "PATTERNS",
    "PlacementSolution",
    "place_coefficients",
]

s, omega, t = sp.symbols("s omega t")
m, A, B, beta_e, V_t, C_t, k_t, P_s = sp.symbols("m A B beta_e V_t C_t k_t P_s", positive=True)
P_L, u, f_d = sp.symbols("P_L u f_d", real=True)

#: Every symbol used in derived expressions, by name.
SYMBOLS = {str(x): x for x in (s, omega, t, m, A, B, beta_e, V_t, C_t, k_t, P_s, P_L, u, f_d)}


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
        subs = {SYMBOLS[k]: v for k, v in plant.to_dict().items() if k in SYMBOLS}
        r2 = self.R2.subs(sp.sign(u), u_sign).subs(P_L, P_L_value)
        return {
            "R1": float(self.R1.subs(subs)),
            "R2": float(r2.subs(subs)),
            "phi": float(self.phi.subs(subs)),
            "natural_frequency": float(self.natural_frequency.subs(subs)),
            "damping_ratio": float(self.damping_ratio.subs(subs)),
        }


@disk_cached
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
    jerk = sp.expand(jerk.subs(x3, plant_equations.plant_acceleration(x2, P_L, f_d, m, A, B)))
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
    for c in coeffs:    # an infinite or NaN coefficient has no Routh verdict: it never passes as stable
        if c.has(sp.oo, -sp.oo, sp.zoo, sp.nan):
            raise InputError("polynomial", [str(x) for x in coeffs],
                             "coefficients must be finite (an infinite or NaN coefficient has no Routh verdict)")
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


# ----------------------------------------------------------------------------- placement

#: Named pole patterns scaled by a bandwidth (see :func:`pattern_poles`).
PATTERNS = ("paper", "equal", "butterworth")


def pattern_poles(pattern: str, bandwidth=omega, order: int = 4) -> list:
    """The ``order`` desired poles of a named pattern scaled by ``bandwidth`` [rad/s].

    ``"paper"``: ``-omega, -omega, -4 omega, -4 omega`` (eq 20, fourth order
    only); ``"equal"``: ``-omega`` ``order`` times; ``"butterworth"``: the
    Butterworth poles with cut-off ``omega``, ``-omega exp(+-j theta_k)`` for
    ``theta_k = (2k + 1) pi / (2 order)`` (``pi/8, 3 pi/8`` for order 4).
    """
    w = sp.sympify(bandwidth)
    if pattern == "paper":
        if order != 4:
            raise ValueError("the paper's pattern has four poles")
        return [-w, -w, -4 * w, -4 * w]
    if pattern == "equal":
        return [-w] * order
    if pattern == "butterworth":
        # order-n Butterworth: -w exp(+-j theta_k), theta_k = (2k + 1) pi / (2n), and -w for odd n
        poles = [-w * (sp.cos(theta) + sign * sp.I * sp.sin(theta))
                 for theta in (sp.pi * sp.Rational(2 * k + 1, 2 * order) for k in range(order // 2))
                 for sign in (1, -1)]
        return poles + ([-w] if order % 2 else [])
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


def pattern_polynomial(pattern: str, bandwidth=omega, order: int = 4) -> sp.Expr:
    """Desired monic polynomial of a named pole pattern scaled by ``bandwidth``.

    ``"paper"``: ``(s + omega)^2 (s + 4 omega)^2`` (eq 20); ``"equal"``:
    ``(s + omega)^order``; ``"butterworth"``: Butterworth with cut-off
    ``omega`` (see :func:`pattern_poles`).
    """
    return desired_polynomial(pattern_poles(pattern, bandwidth, order))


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


def place_coefficients(polynomial, gains, desired) -> PlacementSolution:
    """Gains that make ``polynomial`` (in ``s``) equal the monic ``desired``, by coefficient matching.

    Parameters
    ----------
    polynomial : sympy.Expr
        A monic characteristic polynomial in :data:`s` whose coefficients depend
        on the gain symbols.
    gains : sequence of sympy.Symbol
        The unknowns, in the order they are eliminated: all but the last must
        enter linearly once the last is fixed (true of every observer and law
        of the toolkit; checked).
    desired : sympy.Expr
        Monic polynomial of the same degree, possibly in ``omega``.

    Returns
    -------
    PlacementSolution
        When some equation is nonlinear (the CFO's, in ``lambda``), the first
        ``n - 1`` equations are solved for the linear gains in terms of the last
        one, which leaves a polynomial in it whose roots give every solution.
    """
    targets = tuple(gains)
    have = sp.Poly(polynomial, s).all_coeffs()
    want = sp.Poly(sp.expand(desired), s).all_coeffs()
    if len(want) != len(have) or want[0] != 1 or have[0] != 1:
        raise ValueError(f"desired polynomial must be monic of degree {len(have) - 1}")
    plain = {g: sp.Symbol(g.name) for g in targets}  # drop assumptions to see every root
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
        eliminant = sp.collect(residual.subs(back), targets[-1])
        roots = _polynomial_roots(residual, last)
        found = [{**{g: v.subs(last, r) for g, v in partial.items()}, last: r} for r in roots]
    inexact = any(v.has(sp.Float) for sol in found for v in sol.values())
    tidy = (lambda v: sp.expand(sp.N(v, 30))) if inexact else sp.simplify
    all_solutions = [{back[k]: tidy(v) for k, v in sol.items()} for sol in found]
    good = [sol for sol in all_solutions
            if _admissible([sol[g].subs(omega, 1) for g in targets])]
    return PlacementSolution(equations, good, all_solutions, len(good) == 1, eliminant)
