"""The CFO (eq 9) and the linear ESO: equations, derived error dynamics, gains from a bandwidth.

Each observer exists once here: its equations as plain numeric functions (the
controllers of :mod:`ehss_design.design` call them, the compiled engine compiles
them, sympy differentiates them), its estimation-error dynamics derived with
sympy from those same functions, the Routh conditions of its characteristic
polynomial, the placement of its poles on a pattern scaled by a bandwidth
(eq 21 for the CFO), and the stability check of any gain set.

Units: ``x1, x2, x3`` in m, m/s, m/s^2; the estimate of the lumped disturbance
``f_u`` in m/s^3 (eq 7); gains in the units that make each term m/s^3.
"""

import dataclasses
import functools

import numpy as np
import sympy as sp

from ehss_design.errors import InputError
from ehss_design.numerics import canonical_roots
from ehss_design.model import symbolic
from ehss_design.model.cache import disk_cached
from ehss_design.model.parameters import (MAX_BANDWIDTH, MIN_BANDWIDTH, Validated, check_choice,
                                          field)
from ehss_design.model.parameters import check_bandwidth as _check_bandwidth
from ehss_design.model.symbolic import PATTERNS, omega, s, u
from ehss_design.results import Result, frozen, vector_fields

__all__ = [
    "OBSERVERS", "CFOGains", "ESOGains", "SYMBOLS",
    "cfo_derivatives", "cfo_estimate", "eso_derivatives",
    "ObserverErrorSystem", "derive_cfo", "derive_eso", "characteristic_polynomial",
    "observer_routh", "stability_conditions",
    "place", "place_cfo", "place_eso", "design_gains", "cfo_gains", "eso_gains", "design", "ObserverDesign",
    "check_bandwidth", "check_poles", "make_gains", "gain_values", "error_statespace",
    "check_stability", "StabilityCheck", "design_observer_gains",
]

#: The observers this module defines.
OBSERVERS = ("cfo", "eso")

l1, l2, l3, lam = sp.symbols("l1 l2 l3 lam", positive=True)
le1, le2, le3, le4 = sp.symbols("le1 le2 le3 le4", positive=True)

#: The observers' gain symbols by name (``lam`` is the filter gain lambda).
SYMBOLS = {str(x): x for x in (l1, l2, l3, lam, le1, le2, le3, le4)}

#: Largest admissible observer gain: far above 16 (1e6 rad/s)^4, small enough that the
#: Routh products of four gains stay finite in double precision.
MAX_GAIN = 1e30
#: Smallest admissible observer gain: far below (1e-3 rad/s)^4, large enough that the Routh
#: products of four gains (down to 1e-120) and the characteristic polynomial's coefficients stay
#: far from the double-precision underflow, so the root verdict sees what the exact Routh one does.
MIN_GAIN = 1e-30
#: Largest admissible |pole| of a placement [rad/s]: the fastest pole of the paper's pattern,
#: 4 omega, at the largest bandwidth.
MAX_POLE = 4 * MAX_BANDWIDTH
#: Smallest admissible |pole| of a placement [rad/s] (a pole at 0 gives a zero gain).
MIN_POLE = MIN_BANDWIDTH


def _gain(doc, unit, symbol):
    return field(dataclasses.MISSING, unit=unit, doc=doc, low=MIN_GAIN, high=MAX_GAIN, low_inclusive=True,
                 symbol=symbol)


@dataclasses.dataclass(frozen=True)
class CFOGains(Validated):
    """Gains of the compensation function observer, eq (9).

    ``L = [l3, l2, l1]`` multiplies ``e_c = [x1 - z1, x2 - z2, x3 - z3]``;
    ``filter_gain`` is the paper's filtering factor ``lambda`` [1/s].
    """

    l1: float = _gain("gain on the acceleration error x3 - z3", "1/s", "l_1")
    l2: float = _gain("gain on the velocity error x2 - z2", "1/s^2", "l_2")
    l3: float = _gain("gain on the position error x1 - z1", "1/s^3", "l_3")
    filter_gain: float = _gain("filtering factor of the compensation state z4", "1/s", "lambda")

    _table = "cfo"

    @property
    def lam(self) -> float:
        """The paper's ``lambda`` (alias of :attr:`filter_gain`)."""
        return self.filter_gain


@dataclasses.dataclass(frozen=True)
class ESOGains(Validated):
    """Gains ``le1..le4`` of the fourth-order linear ESO driven by ``x1`` only."""

    le1: float = _gain("gain of z1's correction", "1/s", "l_{e1}")
    le2: float = _gain("gain of z2's correction", "1/s^2", "l_{e2}")
    le3: float = _gain("gain of z3's correction", "1/s^3", "l_{e3}")
    le4: float = _gain("gain of the extended state z4's correction", "1/s^4", "l_{e4}")

    _table = "eso"


# ----------------------------------------------------------------------------- equations

def cfo_derivatives(z1, z2, z3, z4, x1, x2, x3, u, l1, l2, l3, filter_gain, R1, R2):
    """Right-hand side of the compensation function observer, eq (9).

    ``L e_c = l3 (x1 - z1) + l2 (x2 - z2) + l1 (x3 - z3)``;
    ``dz3 = f_k + R2 u + L e_c + z4`` with the nominal ``f_k = R1 x2``;
    ``dz4 = lambda L e_c`` (``filter_gain`` is ``lambda``).
    """
    correction = l3 * (x1 - z1) + l2 * (x2 - z2) + l1 * (x3 - z3)
    return z2, z3, R1 * x2 + R2 * u + correction + z4, filter_gain * correction


def cfo_estimate(z1, z2, z3, z4, x1, x2, x3, l1, l2, l3):
    """Lumped-disturbance estimate of the CFO, ``fhat_u = L e_c + z4`` (eq 9) [m/s^3]."""
    return l3 * (x1 - z1) + l2 * (x2 - z2) + l1 * (x3 - z3) + z4


def eso_derivatives(z1, z2, z3, z4, x1, x2, u, le1, le2, le3, le4, R1, R2):
    """Right-hand side of the fourth-order linear ESO driven by ``x1`` only.

    ``e = x1 - z1``; ``dz1 = z2 + le1 e``, ``dz2 = z3 + le2 e``,
    ``dz3 = f_k + R2 u + z4 + le3 e``, ``dz4 = le4 e``. The nominal
    ``f_k = R1 x2`` uses the measured velocity, as the CFO does, so that the
    ESO's error polynomial is exactly ``s^4 + le1 s^3 + le2 s^2 + le3 s + le4``.
    The estimate is ``z4``.
    """
    e = x1 - z1
    return z2 + le1 * e, z3 + le2 * e, R1 * x2 + R2 * u + z4 + le3 * e, le4 * e


# ----------------------------------------------------------------------------- error dynamics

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


@disk_cached
def derive_cfo() -> ObserverErrorSystem:
    """Error dynamics of the CFO (9) against the extended plant (8).

    Plant (8): ``dx1 = x2, dx2 = x3, dx3 = f_k + R2 u + x4, dx4 = df_u`` with
    ``x4 = f_u`` and the nominal ``f_k = R1 x2``. Observer (9):
    :func:`cfo_derivatives` and
    :func:`cfo_estimate` (``fhat_u = L e_c + z4``), called
    with sympy symbols. The error state is ``[x1 - z1, x2 - z2, x3 - z3, x4 - fhat_u]``.
    """
    x = sp.symbols("x1:5", real=True)
    z = sp.symbols("z1:5", real=True)
    R1s, R2s, dfu = sp.symbols("R_1 R_2 df_u", real=True)
    fk = R1s * x[1]
    dx = [x[1], x[2], fk + R2s * u + x[3], dfu]
    dz = list(cfo_derivatives(*z, x[0], x[1], x[2], u, l1, l2, l3, lam, R1s, R2s))
    f_hat = cfo_estimate(*z, x[0], x[1], x[2], l1, l2, l3)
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


@disk_cached
def derive_eso() -> ObserverErrorSystem:
    """Error dynamics of the fourth-order linear ESO driven by ``x1`` only.

    ``dz1 = z2 + le1 e, dz2 = z3 + le2 e, dz3 = f_k + R2 u + z4 + le3 e,
    dz4 = le4 e`` with ``e = x1 - z1`` (:func:`eso_derivatives`,
    called with sympy symbols, against the plant (8) with the nominal ``f_k = R1 x2``);
    the estimate is ``z4``.
    """
    x = sp.symbols("x1:5", real=True)
    z = sp.symbols("z1:5", real=True)
    R1s, R2s, dfu = sp.symbols("R_1 R_2 df_u", real=True)
    dx = [x[1], x[2], R1s * x[1] + R2s * u + x[3], dfu]
    dz = list(eso_derivatives(*z, x[0], x[1], u, le1, le2, le3, le4, R1s, R2s))
    e = sp.symbols("e1:5", real=True)
    z_of_e = {z[i]: x[i] - e[i] for i in range(4)}
    rates = [sp.expand((dx[i] - dz[i]).subs(z_of_e)) for i in range(4)]
    A_mat, B_mat = _error_matrices(rates[:3], rates[3], e, dfu)
    poly = sp.collect(sp.expand((s * sp.eye(4) - A_mat).det()), s)
    return ObserverErrorSystem("eso", (le1, le2, le3, le4), A_mat, B_mat, poly)


def characteristic_polynomial(observer: str) -> sp.Expr:
    """Characteristic polynomial of ``"cfo"`` (eq 16) or ``"eso"`` in ``s`` and the gains."""
    return {"cfo": derive_cfo, "eso": derive_eso}[observer]().polynomial


@disk_cached
def observer_routh(observer: str) -> symbolic.RouthArray:
    """Routh array of the characteristic polynomial of ``"cfo"`` (eq 16) or ``"eso"``.

    For the CFO (``a1 = l1, a2 = l2 + lam l1, a3 = l3 + lam l2, a4 = lam l3``)
    the conditions are the Hurwitz ones, ``a1``, ``a1 a2 - a3``,
    ``(a1 a2 - a3) a3 - a1^2 a4`` and ``a4``; :mod:`ehss_design.studies.audit` compares
    them with eq (15) and the array printed in the proof of Theorem 1.
    """
    return symbolic.routh_array(characteristic_polynomial(observer), s)


def stability_conditions(observer: str) -> list:
    """The non-trivial Routh conditions (each must be > 0) of ``"cfo"`` or ``"eso"``.

    The leading ``1 > 0`` is left out; the gains are positive symbols, so
    conditions such as ``l1`` or ``lam*l3`` stay in the list.
    """
    return [c for c in observer_routh(observer).conditions if not c.is_number]



# ----------------------------------------------------------------------------- placement

@disk_cached
def place_cfo(desired: sp.Expr) -> symbolic.PlacementSolution:
    """Solve eq (21): CFO gains ``(l1, l2, l3, lambda)`` giving the polynomial ``desired``.

    With ``l1 = a1``, ``l2 = a2 - lambda a1`` and ``l3 = a3 - lambda a2 +
    lambda^2 a1`` the last equation leaves the cubic
    ``a1 lambda^3 - a2 lambda^2 + a3 lambda - a4 = 0``, i.e. ``p(-lambda) =
    lambda^4``: up to three solutions, all real positive ones are returned. For
    the paper's pattern the cubic is ``(5 lambda - 4 omega)(2 lambda^2 - 5 omega
    lambda + 4 omega^2)`` and the quadratic's discriminant is ``-7 omega^2 < 0``,
    so eq (22) is the only real solution.
    """
    system = derive_cfo()
    return symbolic.place_coefficients(system.polynomial, system.gains, desired)


@disk_cached
def place_eso(desired: sp.Expr) -> symbolic.PlacementSolution:
    """ESO gains ``le1..le4`` by coefficient matching (linear, always unique)."""
    system = derive_eso()
    return symbolic.place_coefficients(system.polynomial, system.gains, desired)


def place(observer: str, poles=None, pattern: str = None, bandwidth=omega) -> symbolic.PlacementSolution:
    """Gains of ``"cfo"`` or ``"eso"`` for a list of ``poles`` or a named ``pattern``.

    Exactly one of ``poles`` (four values, complex ones in conjugate pairs) and
    ``pattern`` (scaled by ``bandwidth``, the symbol ``omega`` by default) is given.
    """
    if (poles is None) == (pattern is None):
        raise ValueError("give either poles or pattern")
    desired = (symbolic.desired_polynomial(poles) if poles is not None
               else symbolic.pattern_polynomial(pattern, bandwidth))
    return {"cfo": place_cfo, "eso": place_eso}[observer](desired)


# ----------------------------------------------------------------------------- gains and stability

def check_bandwidth(bandwidth, field: str = "bandwidth") -> float:
    """Validate a bandwidth ``omega`` [rad/s]: finite, in ``[MIN_BANDWIDTH, MAX_BANDWIDTH]``."""
    return _check_bandwidth(field, bandwidth)


@functools.cache
def _placement(observer: str, pattern: str):
    solution = place(observer, pattern=pattern)
    system = derive_cfo() if observer == "cfo" else derive_eso()
    w = sp.Symbol("omega", positive=True)   # so that re() of a gain formula is a formula in omega
    fns = [sp.lambdify(w, [sp.re(sp.N(sol[g].subs(omega, w), 20)) for g in system.gains], modules="math")
           for sol in solution.solutions]
    return frozen(solution), fns


def design_gains(observer: str, bandwidth: float, pattern: str = "paper", solution: int = 0):
    """Observer gains placing the poles in ``pattern`` scaled by ``bandwidth``.

    Parameters
    ----------
    observer : {"cfo", "eso"}
    bandwidth : float
        ``omega`` [rad/s] (Remark 1).
    pattern : {"paper", "equal", "butterworth"}
        ``(s+omega)^2 (s+4 omega)^2``, ``(s+omega)^4`` or fourth-order Butterworth.
    solution : int
        Which real positive solution of the placement equations to take when
        there are several (the CFO's are nonlinear in ``lambda``).

    Returns
    -------
    CFOGains or ESOGains
    """
    if observer not in OBSERVERS:
        raise InputError("observer", observer, "must be cfo or eso")
    check_choice("pattern", pattern, PATTERNS)
    omega = check_bandwidth(bandwidth)
    _, fns = _placement(observer, pattern)
    if not fns:
        raise InputError("pattern", pattern, f"has no real positive {observer.upper()} gains")
    if not 0 <= solution < len(fns):
        raise InputError("solution", solution, f"must be in 0..{len(fns) - 1}")
    values = [float(v) for v in fns[solution](omega)]
    return CFOGains(*values) if observer == "cfo" else ESOGains(*values)


def cfo_gains(bandwidth: float, pattern: str = "paper") -> CFOGains:
    """CFO gains ``(l1, l2, l3, lambda)`` for ``bandwidth`` (eq 22 for the paper's pattern).

    Examples
    --------
    On the paper's pattern the gains are ``l1 = 10 w``, ``l2 = 25 w^2``,
    ``l3 = 20 w^3`` and ``lambda = 0.8 w`` (eq 22 at ``w = 450`` rad/s):

    >>> g = cfo_gains(450.0)
    >>> g.l1 == 10 * 450.0, g.l2 == 25 * 450.0**2, g.l3 == 20 * 450.0**3, g.filter_gain == 0.8 * 450.0
    (True, True, True, True)
    >>> check_stability(g).stable
    True
    """
    return design_gains("cfo", bandwidth, pattern)


def eso_gains(bandwidth: float, pattern: str = "paper") -> ESOGains:
    """ESO gains ``le1..le4`` for ``bandwidth``."""
    return design_gains("eso", bandwidth, pattern)


def gain_values(gains) -> dict:
    """Map the observer's gain symbols to the numbers in ``gains``."""
    if isinstance(gains, CFOGains):
        return {l1: gains.l1, l2: gains.l2, l3: gains.l3,
                lam: gains.filter_gain}
    if isinstance(gains, ESOGains):
        return {le1: gains.le1, le2: gains.le2, le3: gains.le3,
                le4: gains.le4}
    raise TypeError(f"expected CFOGains or ESOGains, got {type(gains).__name__}")


def error_statespace(gains):
    """Estimation-error system ``dE = A E + B df_u`` as a :class:`control.StateSpace`.

    Input ``df_u`` (rate of the lumped disturbance), states ``e1..e4`` with
    ``e4 = f_u - fhat_u``, output ``e4``.
    """
    import control

    system = derive_cfo() if isinstance(gains, CFOGains) else derive_eso()
    subs = gain_values(gains)
    A = np.array(system.A.subs(subs), dtype=float)
    Bm = np.array(system.B, dtype=float)
    C = np.array([[0.0, 0.0, 0.0, 1.0]])
    return control.ss(A, Bm, C, 0.0, inputs=["df_u"], outputs=["e4"],
                      states=["e1", "e2", "e3", "e4"], name=f"{system.name}_error")


def make_gains(observer: str, values):
    """``CFOGains(l1, l2, l3, lambda)`` or ``ESOGains(le1..le4)`` from four numbers."""
    values = [float(v) for v in values]
    return CFOGains(*values) if observer == "cfo" else ESOGains(*values)


def check_poles(poles, field: str = "poles", shown=None) -> list:
    """Validate four desired poles: finite numbers, complex ones in conjugate pairs.

    Returns them as exact sympy numbers (each float is the rational it stands
    for), so the placement that follows is exact. ``shown`` is the value an
    error message quotes (default: the poles).
    """
    try:
        values = [complex(p) for p in poles]
    except (TypeError, ValueError):
        raise InputError(field, poles if shown is None else shown, "must be numbers") from None
    poles = ", ".join(str(v) for v in values) if shown is None else shown
    if len(values) != 4:
        raise InputError(field, poles, f"must be four poles, got {len(values)}")
    if not all(np.isfinite(v.real) and np.isfinite(v.imag) for v in values):
        raise InputError(field, poles, "must be finite")
    for v in values:
        if not MIN_POLE <= abs(v) <= MAX_POLE:
            raise InputError(field, poles, f"|p| = {abs(v):g} rad/s of the pole "
                                           f"{v.real:g}{f'{v.imag:+g}j' if v.imag else ''} must be between "
                                           f"{MIN_POLE:g} and {MAX_POLE:g} rad/s (a pole at 0 gives a zero gain, "
                                           f"faster poles gains beyond {MAX_GAIN:g})")
    unpaired = [v for v in values if v.imag != 0]
    for v in list(unpaired):
        if v not in unpaired:
            continue
        unpaired.remove(v)
        if v.conjugate() not in unpaired:
            raise InputError(field, poles, f"{v} has no complex-conjugate partner")
        unpaired.remove(v.conjugate())
    return [sp.Rational(v.real) + sp.I * sp.Rational(v.imag) for v in values]


@functools.cache
def _place_poles(observer: str, poles: tuple):
    return frozen(place(observer, poles=list(poles)))      # shared by every caller: read-only


@dataclasses.dataclass(frozen=True)
class ObserverDesign(Result):
    """Observer gains placed by pole assignment, with the stability check of the result.

    Attributes
    ----------
    observer : {"cfo", "eso"}
    bandwidth : float or None
        ``omega`` [rad/s] when a named pattern was scaled, else None.
    pattern : str or None
        The named pattern, or None when poles were given.
    poles : numpy.ndarray
        The desired poles [rad/s] (complex).
    gains : CFOGains or ESOGains
        The selected solution.
    solutions : list
        Every real positive solution (CFO: the placement is nonlinear in ``lambda``).
    unique : bool
        True when there is exactly one.
    stability : StabilityCheck
        :func:`check_stability` of :attr:`gains`.
    """

    observer: str
    bandwidth: object
    pattern: object
    poles: np.ndarray
    gains: object
    solutions: list
    unique: bool
    stability: object

    def to_dict(self) -> dict:
        """JSON-safe dictionary: observer, bandwidth, poles, gains and every solution found."""
        return {
            "observer": self.observer,
            "bandwidth": self.bandwidth,
            "pattern": self.pattern,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "gains": self.gains.to_dict(),
            "polynomial": [float(c) for c in self.stability.coefficients],
            "stable": self.stability.stable,
            "unique": self.unique,
            "solutions": [g.to_dict() for g in self.solutions],
        }


def design(observer: str = "cfo", bandwidth=None, pattern=None, poles=None,
           solution: int = 0) -> ObserverDesign:
    """Place the observer's error poles at ``poles`` or at a ``pattern`` scaled by ``bandwidth``.

    Parameters
    ----------
    observer : {"cfo", "eso"}
    bandwidth : float, optional
        ``omega`` [rad/s]; required with ``pattern`` (default pattern ``"paper"``).
    pattern : {"paper", "equal", "butterworth"}, optional
    poles : sequence of complex, optional
        Four desired poles [rad/s]; complex ones in conjugate pairs. Excludes
        ``bandwidth`` and ``pattern``.
    solution : int
        Which real positive solution to select when there are several.

    Returns
    -------
    ObserverDesign
    """
    if observer not in OBSERVERS:
        raise InputError("observer", observer, "must be cfo or eso")
    if poles is not None:
        if bandwidth is not None or pattern is not None:
            raise InputError("poles", poles, "give either poles or a bandwidth and pattern, not both")
        exact = check_poles(poles)
        placed = _place_poles(observer, tuple(exact))
        system = derive_cfo() if observer == "cfo" else derive_eso()
        found = [make_gains(observer, [sp.re(sp.N(sol[g], 20)) for g in system.gains])
                 for sol in placed.solutions]
        if not found:
            raise InputError("poles", ", ".join(str(complex(p)) for p in exact),
                             f"give no real positive {observer.upper()} gains")
        desired = np.array([complex(p) for p in exact])
    else:
        pattern = "paper" if pattern is None else pattern
        if bandwidth is None:
            raise InputError("bandwidth", bandwidth, "is required with a pattern")
        bandwidth = check_bandwidth(bandwidth)
        check_choice("pattern", pattern, PATTERNS)
        _, fns = _placement(observer, pattern)
        found = [make_gains(observer, fn(bandwidth)) for fn in fns]
        if not found:
            raise InputError("pattern", pattern, f"has no real positive {observer.upper()} gains")
        desired = np.array([complex(p) for p in symbolic.pattern_poles(pattern, bandwidth)])
    if not 0 <= solution < len(found):
        raise InputError("solution", solution, f"must be in 0..{len(found) - 1}")
    gains = found[solution]
    return ObserverDesign(observer, bandwidth, pattern, desired, gains, found,
                          len(found) == 1, check_stability(gains))


@dataclasses.dataclass(frozen=True, eq=False)
class StabilityCheck(Result):
    """Stability of an observer's estimation-error dynamics for one gain set.

    Attributes
    ----------
    observer : {"cfo", "eso"}
    gains : dict
        The gains checked (CFO keys ``l1, l2, l3, lambda``; ESO ``le1..le4``).
    coefficients : numpy.ndarray of float
        Characteristic polynomial (eq 16 for the CFO), highest power first.
    stable : bool
        The Routh verdict, computed in exact arithmetic on the gains as given.
    routh_first_column : numpy.ndarray of float
        First column of the numeric Routh array (``+-inf``/0 in the limit where
        a zero first element was replaced by ``epsilon``).
    conditions : list of dict
        The symbolic Routh conditions of :func:`ehss_design.model.symbolic.stability_conditions`,
        each ``{"expression", "value", "satisfied"}``; all are satisfied exactly
        when the observer is stable.
    roots : numpy.ndarray
        Roots of the characteristic polynomial (numpy), complex.
    roots_stable : bool
        True when every root has a negative real part.
    agree : bool
        ``stable == roots_stable``.
    """

    observer: str
    gains: dict
    coefficients: np.ndarray
    stable: bool
    routh_first_column: np.ndarray
    conditions: list
    roots: np.ndarray
    roots_stable: bool
    agree: bool

    def __post_init__(self):
        vector_fields(self, "coefficients", "routh_first_column", "roots")


def check_stability(gains) -> StabilityCheck:
    """Routh and root verdicts for ``CFOGains`` or ``ESOGains``.

    Examples
    --------
    >>> check_stability(CFOGains(3.0, 1.0, 10.0, 2.0)).stable  # satisfies eq (15), yet unstable
    False
    """
    observer = "cfo" if isinstance(gains, CFOGains) else "eso"
    exact = {sym: sp.Rational(v) for sym, v in gain_values(gains).items()}
    system = derive_cfo() if observer == "cfo" else derive_eso()
    coefficients = [sp.sympify(c).subs(exact) for c in system.coefficients()]
    routh = symbolic.routh_array(coefficients)
    conditions = []
    for expr in stability_conditions(observer):
        value = expr.subs(exact)
        conditions.append({"expression": sp.sstr(expr), "value": float(value), "satisfied": bool(value > 0)})
    raw = np.roots(np.array([float(c) for c in coefficients]))
    roots_stable = bool(np.all(raw.real < 0))  # on the computed roots: the canonical form rounds at the boundary
    roots = canonical_roots(raw)
    first = [float(v) for v in routh.first_column_limit()]
    return StabilityCheck(observer, gains.to_dict(), [float(c) for c in coefficients],
                          bool(routh.stable), first, conditions, roots, roots_stable,
                          bool(routh.stable) == roots_stable)


def design_observer_gains(design, observer: str) -> tuple:
    """The gains of ``observer`` (``"cfo"`` or ``"eso"``) for ``design``: ``(gains, provenance)``.

    Placed on the ``[observer]`` pattern scaled by its bandwidth (the first
    real positive solution; for the CFO on the paper's pattern, eq 22, the only one).
    """
    table = design.table("observer")
    gains = design_gains(observer, table["bandwidth"], table["pattern"])
    return gains, {"method": "pole placement", "bandwidth": table["bandwidth"], "pattern": table["pattern"],
                   "table": "observer"}
