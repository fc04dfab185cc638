"""Time-domain confirmation of the steady-state estimation errors: the error system simulated.

The error system ``dE = A E + B df_u`` of
:func:`ehss_design.design.observers.error_statespace` is driven by the rate of
a test disturbance -- ``t^k/k!`` or the lumped disturbance of the paper's load
profiles -- and its ``e4 = f_u - fhat_u`` at the end of the run is set against
the analytic steady state of :mod:`ehss_design.analysis.estimation`.
"""

import dataclasses
import functools
import math

import control
import numpy as np
import sympy as sp

from ehss_design.analysis import estimation
from ehss_design.analysis.transfer import denominator, evaluate, numerator
from ehss_design.design.observers import error_statespace
from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model import symbolic
from ehss_design.model.parameters import PlantParameters
from ehss_design.results import Result

__all__ = ["CASES", "DisturbanceProfile", "polynomial_profile", "lumped_profile", "TimeDomainCheck",
           "time_domain_checks"]

#: The paper's cases whose load-force profiles the time-domain checks use.
CASES = ("case1", "case2")


@dataclasses.dataclass(frozen=True)
class DisturbanceProfile(Result):
    """A lumped disturbance ``f_u(t)`` [m/s^3] for the time-domain checks.

    Either a polynomial ``t^order / order!`` (``order >= 0``) or a sinusoid
    ``constant + sine sin(w t) + cosine cos(w t)`` (``order = -1``).
    """

    name: str
    order: int = -1
    constant: float = 0.0
    sine: float = 0.0
    cosine: float = 0.0
    frequency: float = 0.0

    def value(self, t):
        """``f_u(t)``."""
        t = np.asarray(t, dtype=float)
        if self.order >= 0:
            return t ** self.order / math.factorial(self.order)
        w = self.frequency
        return self.constant + self.sine * np.sin(w * t) + self.cosine * np.cos(w * t)

    def rate(self, t):
        """``df_u/dt``."""
        t = np.asarray(t, dtype=float)
        if self.order > 0:
            return t ** (self.order - 1) / math.factorial(self.order - 1)
        if self.order == 0:
            return np.zeros_like(t)
        w = self.frequency
        return w * (self.sine * np.cos(w * t) - self.cosine * np.sin(w * t))


def polynomial_profile(order: int) -> DisturbanceProfile:
    """``f_u = t^k / k!`` (``k = order``)."""
    if not isinstance(order, int) or isinstance(order, bool) or order < 0:
        raise InputError("order", order, "must be an integer >= 0")
    return DisturbanceProfile(f"t^{order}/{order}!", order=order)


@functools.cache
def _load_force_coefficients():
    """``f_u = a f_d + b df_d`` from ``F`` (eq 5) with ``P_L = f_d/A`` (piston at rest)."""
    form = symbolic.derive_plant()
    df_d = sp.Symbol("df_d", real=True)
    F = sp.expand(form.F.subs(symbolic.P_L, plant_equations.load_pressure_at_rest(symbolic.f_d, symbolic.A)))
    names = [f.name for f in dataclasses.fields(PlantParameters) if f.name in symbolic.SYMBOLS]
    args = [symbolic.SYMBOLS[n] for n in names]
    return names, sp.lambdify(args, [F.coeff(symbolic.f_d), F.coeff(df_d)], modules="math")


def _sinusoid_parts(expr, field: str):
    """``expr(t) = c + a sin(w t) + b cos(w t)``: return ``c, a, b, w`` (one frequency only)."""
    t = symbolic.t
    expr = sp.expand(expr)
    trig = [f for f in expr.atoms(sp.sin, sp.cos) if f.has(t)]
    freqs = {sp.simplify(f.args[0] / t) for f in trig}
    if len(freqs) != 1 or not all(sp.Poly(f.args[0], t).degree() == 1 and f.args[0].subs(t, 0) == 0
                                  for f in trig):
        raise InputError(field, sp.sstr(expr), "must be a constant plus a sinusoid of one frequency")
    (w,) = freqs
    a, b = expr.coeff(sp.sin(w * t)), expr.coeff(sp.cos(w * t))
    c = sp.simplify(expr - a * sp.sin(w * t) - b * sp.cos(w * t))
    if any(x.has(t) for x in (a, b, c)) or not float(w) > 0:
        raise InputError(field, sp.sstr(expr), "must be a constant plus a sinusoid of one frequency")
    return float(c), float(a), float(b), float(w)


def lumped_profile(case="case1", plant: PlantParameters = PlantParameters()) -> DisturbanceProfile:
    """The ``f_d``-driven part of the lumped disturbance of a scenario.

    ``f_u = F`` of eq (5) with the load pressure at its rest value ``P_L = f_d/A``
    (piston at rest), so ``f_u = a f_d + b df_d``; the perturbation terms
    ``Delta R1 x2 + Delta R2 u`` depend on the closed loop and are left out. The
    load force must be a constant plus one sinusoid (Case 1: ``350 sin(pi t)``
    N, Case 2: ``1000 + 3500 sin(pi t)`` N).

    Parameters
    ----------
    case : int, str or Scenario
        ``1``, ``2``, ``"case1"``, ``"case2"`` or a :class:`~ehss_design.model.scenarios.Scenario`.
    plant : PlantParameters
    """
    from ehss_design.model import scenarios

    scenario = case if isinstance(case, scenarios.Scenario) else scenarios.case(case)
    signals = scenario.expressions()
    names, fn = _load_force_coefficients()
    a, b = fn(*(getattr(plant, n) for n in names))
    c0, s0, k0, w = _sinusoid_parts(a * signals["f_d"] + b * signals["df_d"], "scenario.f_d")
    return DisturbanceProfile(scenario.name, -1, c0, s0, k0, w)


@dataclasses.dataclass(frozen=True)
class TimeDomainCheck(Result):
    """Simulated steady-state estimation error against the analytic one.

    Attributes
    ----------
    observer : str
    profile : DisturbanceProfile
    analytic : float
        Polynomial profiles: ``lim e4`` (``inf`` where unbounded); sinusoids: the
        amplitude of the steady-state error ``|E(jw)/F(jw)| sqrt(sine^2 + cosine^2)``.
    expected_end : float
        The analytic steady-state ``e4`` at the end of the run (for ``t^k/k!``
        the polynomial ``sum_j a_{k-j} t^j/j!`` of the Taylor coefficients ``a_i``
        of ``E/F``; for sinusoids the steady-state sinusoid).
    simulated : float
        Polynomials: the simulated ``e4`` at the end; sinusoids: the largest ``|e4|`` over the last period.
    deviation : float
        Largest ``|e4_simulated - e4_analytic|`` over the compared window.
    agrees : bool
        ``deviation <= tolerance * scale + floor`` (the scale: ``|expected_end|``,
        the transient's peak where that is zero, the amplitude for sinusoids;
        the floor: what rounding alone moves the simulation, from a second run
        on another grid).
    tolerance : float
    duration : float
        Simulated time [s].
    """

    observer: str
    profile: DisturbanceProfile
    analytic: float
    expected_end: float
    simulated: float
    deviation: float
    agrees: bool
    tolerance: float
    duration: float


def _exosystem(profile: DisturbanceProfile):
    """``df_u(t) = c q(t)`` with ``dq = Aw q``, ``q(0) = q0``: the rate as a free response."""
    if profile.order == 0:
        return np.zeros((0, 0)), np.zeros(0), np.zeros(0)
    if profile.order > 0:
        n = profile.order
        Aw = np.diag(np.ones(n - 1), -1)
        q0 = np.zeros(n)
        q0[0] = 1.0
        c = np.zeros(n)
        c[-1] = 1.0
        return Aw, c, q0
    w = profile.frequency
    return (np.array([[0.0, -w], [w, 0.0]]), np.array([w * profile.sine, -w * profile.cosine]),
            np.array([1.0, 0.0]))


def _simulate_error(gains, profile: DisturbanceProfile, duration: float, window: float, points: int):
    """``e4(t)`` of the error system driven by ``df_u`` (:func:`control.forced_response`).

    The error system is augmented with the generator of ``df_u`` (:func:`_exosystem`)
    and its free response from ``E(0) = [0, 0, 0, f_u(0)]`` (the observer starts at
    zero) is simulated, exact at any spacing: a coarse run to the window, a fine one across it.
    """
    sys = error_statespace(gains)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    Aw, c, q0 = _exosystem(profile)
    n, m = A.shape[0], Aw.shape[0]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = np.outer(B[:, 0], c)
    big[n:, n:] = Aw
    augmented = control.ss(big, np.zeros((n + m, 1)), np.hstack([C, np.zeros((1, m))]), 0.0)
    x0 = np.concatenate([[0.0, 0.0, 0.0, float(profile.value(0.0))], q0])
    t_settle = duration - window
    t1 = np.linspace(0.0, t_settle, 201)
    first = control.forced_response(augmented, t1, 0.0, initial_state=x0, return_states=True)
    t2 = np.linspace(0.0, window, points)
    second = control.forced_response(augmented, t2, 0.0, initial_state=np.asarray(first.states)[:, -1])
    t = np.concatenate([t1[:-1], t_settle + t2])
    e = np.concatenate([np.asarray(first.outputs).ravel()[:-1], np.asarray(second.outputs).ravel()])
    return t, e


def _rounding_floor(gains, profile, duration, window, points, end) -> float:
    """What rounding alone moves the simulated end value: 4 times its change on another grid.

    The free response is exact at any spacing, so two grids differ by rounding only; with error
    poles 1e4 times faster than the disturbance that reaches 1e-6 of a tiny steady-state error.
    """
    return 4.0 * abs(float(_simulate_error(gains, profile, duration, window, points)[1][-1]) - float(end))


def _taylor(tf, n: int) -> np.ndarray:
    """First ``n`` Taylor coefficients ``a_0..a_{n-1}`` of ``G(s)`` at ``s = 0`` (power-series division)."""
    num = np.zeros(n)
    low = numerator(tf)[::-1][:n]
    num[:len(low)] = low
    den = denominator(tf)[::-1]
    a = np.zeros(n)
    for i in range(n):
        acc = num[i] - sum(a[j] * den[i - j] for j in range(max(0, i - len(den) + 1), i))
        a[i] = acc / den[0]
    return a


def _polynomial_steady_state(tf, order: int, t: float) -> float:
    """Steady-state ``e(t)`` for ``f_u = t^k/k!``: ``sum_j a_{k-j} t^j / j!`` (Laurent terms of ``E/F / s^(k+1)``)."""
    a = _taylor(tf, order + 1)
    return float(sum(a[order - j] * t ** j / math.factorial(j) for j in range(order + 1)))


def time_domain_checks(gains, profiles=None, tolerance: float = 1e-6, plant: PlantParameters = PlantParameters()
                       ) -> tuple:
    """Confirm the steady-state errors by simulating the error dynamics.

    Parameters
    ----------
    gains : CFOGains or ESOGains
    profiles : sequence of DisturbanceProfile, optional
        Default: ``t^k/k!`` for ``k = 0..4`` and the Case 1 and Case 2 profiles of ``plant``.
    tolerance : float
        Relative tolerance of the agreement.

    Returns
    -------
    tuple of TimeDomainCheck
    """
    estimation.require_stable(gains)
    observer = estimation.observer_of(gains)
    if profiles is None:
        profiles = [polynomial_profile(k) for k in estimation.ORDERS] + [lumped_profile(c, plant) for c in CASES]
    slow = float(np.min(np.abs(estimation.error_poles(gains).real)))
    settle = 60.0 / slow  # e^-60 of the slowest decay, with margin for repeated poles
    ess = estimation.steady_state_errors(gains)
    kind = estimation.system_type(gains)
    err_tf = estimation.error_tf(gains)
    out = []
    for profile in profiles:
        if profile.order >= 0:
            k = profile.order
            duration = settle
            t, e = _simulate_error(gains, profile, duration, duration / 2, 101)
            floor = _rounding_floor(gains, profile, duration, duration / 2, 81, e[-1])
            analytic = ess[k] if k < len(ess) else (0.0 if k < kind else math.inf)
            expected = _polynomial_steady_state(err_tf, k, duration)
            scale = abs(expected) if expected != 0 else float(np.max(np.abs(e)))
            deviation = abs(e[-1] - expected)
            out.append(TimeDomainCheck(observer, profile, analytic, float(expected), float(e[-1]),
                                       float(deviation), bool(deviation <= tolerance * scale + floor),
                                       tolerance, duration))
        else:
            period = 2 * math.pi / profile.frequency
            duration = settle + period
            t, e = _simulate_error(gains, profile, duration, period, 501)
            floor = _rounding_floor(gains, profile, duration, period, 401, e[-1])
            window = t >= duration - period * (1 + 1e-12)
            G = complex(evaluate(err_tf, 1j * profile.frequency))
            phasor = G * (profile.cosine - 1j * profile.sine)  # f = Re[(c - j s) e^{jwt}]
            e_ss = (complex(evaluate(err_tf, 0.0)).real * profile.constant
                    + np.real(phasor * np.exp(1j * profile.frequency * t[window])))
            amplitude = abs(G) * math.hypot(profile.sine, profile.cosine)
            deviation = float(np.max(np.abs(e[window] - e_ss)))
            simulated = float(np.max(np.abs(e[window])))
            out.append(TimeDomainCheck(observer, profile, float(amplitude), float(e_ss[-1]), simulated,
                                       deviation, bool(deviation <= tolerance * amplitude + floor), tolerance,
                                       duration))
    return tuple(out)
