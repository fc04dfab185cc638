"""CFO and ESO gains from a bandwidth, and their error systems as python-control objects.

Gains come from the symbolic placement of :mod:`ehss_design.model.symbolic` (eq 21 for
the CFO, coefficient matching for the ESO), compiled once per pattern.
"""

import dataclasses
import functools

import control
import numpy as np
import sympy as sp

from ehss_design.errors import InputError
from ehss_design.model.parameters import CFOGains, ESOGains, PATTERNS, check_choice, parse_number
from ehss_design.results import Result
from ehss_design.model import symbolic

__all__ = ["OBSERVERS", "design_gains", "cfo_gains", "eso_gains", "error_statespace",
           "gain_values", "check_bandwidth", "check_poles", "make_gains", "design",
           "ObserverDesign", "check_stability", "StabilityCheck"]

OBSERVERS = ("cfo", "eso")


def check_bandwidth(bandwidth, field: str = "bandwidth") -> float:
    """Validate an observer bandwidth ``omega`` [rad/s]: finite and > 0."""
    value = parse_number(field, bandwidth)
    if not (np.isfinite(value) and value > 0):
        raise InputError(field, bandwidth, "must be finite and > 0")
    return value


@functools.cache
def _placement(observer: str, pattern: str):
    solution = symbolic.place(observer, pattern=pattern)
    system = symbolic.derive_cfo() if observer == "cfo" else symbolic.derive_eso()
    fns = [sp.lambdify(symbolic.omega, [sp.re(sp.N(sol[g], 20)) for g in system.gains])
           for sol in solution.solutions]
    return solution, fns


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
    """CFO gains ``(l1, l2, l3, lambda)`` for ``bandwidth`` (eq 22 for the paper's pattern)."""
    return design_gains("cfo", bandwidth, pattern)


def eso_gains(bandwidth: float, pattern: str = "paper") -> ESOGains:
    """ESO gains ``le1..le4`` for ``bandwidth``."""
    return design_gains("eso", bandwidth, pattern)


def gain_values(gains) -> dict:
    """Map the observer's gain symbols to the numbers in ``gains``."""
    if isinstance(gains, CFOGains):
        return {symbolic.l1: gains.l1, symbolic.l2: gains.l2, symbolic.l3: gains.l3,
                symbolic.lam: gains.filter_gain}
    if isinstance(gains, ESOGains):
        return {symbolic.le1: gains.le1, symbolic.le2: gains.le2, symbolic.le3: gains.le3,
                symbolic.le4: gains.le4}
    raise TypeError(f"expected CFOGains or ESOGains, got {type(gains).__name__}")


def error_statespace(gains) -> control.StateSpace:
    """Estimation-error system ``dE = A E + B df_u`` as a python-control ``StateSpace``.

    Input ``df_u`` (rate of the lumped disturbance), states ``e1..e4`` with
    ``e4 = f_u - fhat_u``, output ``e4``.
    """
    system = symbolic.derive_cfo() if isinstance(gains, CFOGains) else symbolic.derive_eso()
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
    return symbolic.place(observer, poles=list(poles))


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
        system = symbolic.derive_cfo() if observer == "cfo" else symbolic.derive_eso()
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


@dataclasses.dataclass(frozen=True)
class StabilityCheck(Result):
    """Stability of an observer's estimation-error dynamics for one gain set.

    Attributes
    ----------
    observer : {"cfo", "eso"}
    gains : dict
        The gains checked (CFO keys ``l1, l2, l3, lambda``; ESO ``le1..le4``).
    coefficients : list of float
        Characteristic polynomial (eq 16 for the CFO), highest power first.
    stable : bool
        The Routh verdict, computed in exact arithmetic on the gains as given.
    routh_first_column : list of float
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
    coefficients: list
    stable: bool
    routh_first_column: list
    conditions: list
    roots: np.ndarray
    roots_stable: bool
    agree: bool


def check_stability(gains) -> StabilityCheck:
    """Routh and root verdicts for ``CFOGains`` or ``ESOGains``.

    Examples
    --------
    >>> check_stability(CFOGains(3.0, 1.0, 10.0, 2.0)).stable  # satisfies eq (15), yet unstable
    False
    """
    observer = "cfo" if isinstance(gains, CFOGains) else "eso"
    exact = {sym: sp.Rational(v) for sym, v in gain_values(gains).items()}
    system = symbolic.derive_cfo() if observer == "cfo" else symbolic.derive_eso()
    coefficients = [sp.sympify(c).subs(exact) for c in system.coefficients()]
    routh = symbolic.routh_array(coefficients)
    conditions = []
    for expr in symbolic.stability_conditions(observer):
        value = expr.subs(exact)
        conditions.append({"expression": sp.sstr(expr), "value": float(value), "satisfied": bool(value > 0)})
    roots = np.roots(np.array([float(c) for c in coefficients]))
    roots_stable = bool(np.all(roots.real < 0))
    first = [float(v) for v in routh.first_column_limit()]
    return StabilityCheck(observer, gains.to_dict(), [float(c) for c in coefficients],
                          bool(routh.stable), first, conditions, roots, roots_stable,
                          bool(routh.stable) == roots_stable)
