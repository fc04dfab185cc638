"""CFO and ESO gains from a bandwidth, and their error systems as python-control objects.

Gains come from the symbolic placement of :mod:`ehss_design.symbolic` (eq 21 for
the CFO, coefficient matching for the ESO), compiled once per pattern.
"""

import functools

import control
import numpy as np
import sympy as sp

from .errors import InputError
from .params import CFOGains, ESOGains, PATTERNS, parse_number
from . import symbolic

__all__ = ["OBSERVERS", "design_gains", "cfo_gains", "eso_gains", "error_statespace",
           "gain_values", "check_bandwidth"]

OBSERVERS = ("cfo", "eso")


def check_bandwidth(bandwidth, field: str = "bandwidth") -> float:
    """Validate an observer bandwidth ``omega`` [rad/s]: finite and > 0."""
    value = parse_number(field, bandwidth)
    if not (np.isfinite(value) and value > 0):
        raise InputError(field, bandwidth, "must be finite and > 0")
    return value


@functools.cache
def _placement(observer: str, pattern: str):
    desired = symbolic.pattern_polynomial(pattern)
    solution = (symbolic.place_cfo if observer == "cfo" else symbolic.place_eso)(desired)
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
    if pattern not in PATTERNS:
        raise InputError("pattern", pattern, f"must be one of {', '.join(PATTERNS)}")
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
