"""Estimation-error transfer functions of the CFO and the ESO: derived, then in numbers.

The transfer functions are derived, not typed in:

* ``E(s)/F(s)`` (``E = f_u - fhat_u``, ``F`` the Laplace transform of the lumped
  disturbance ``f_u``) from the error system ``dE = A E + B df_u`` of
  :func:`ehss_design.design.observers.derive_cfo` / :func:`~ehss_design.design.observers.derive_eso`:
  ``E/F = s C (sI - A)^-1 B`` with ``C`` picking ``e4`` (``df_u`` has transform
  ``s F`` for ``f_u(0) = 0``); ``Fhat/F = 1 - E/F``;
* the noise transfer functions ``Fhat(s)/N_i(s)`` from the observer equations
  (:func:`~ehss_design.design.observers.cfo_derivatives`,
  :func:`~ehss_design.design.observers.cfo_estimate`,
  :func:`~ehss_design.design.observers.eso_derivatives`, called with sympy
  symbols) by solving their Laplace transforms together with the nominal plant
  (7), each measurement being ``x_i + n_i``. The same solve gives ``Fhat/F`` a
  second time (checked against the state-space one) and ``Fhat/U = 0``.

The observers know the nominal ``f_k = R1 x2`` and ``R2`` at ``P_L = 0``; the
ESO uses the measured ``x2`` in ``f_k`` and ``x1`` for its correction, so noise
on ``x2`` reaches both observers through ``R1 n2``. The system type is the
number of zeros at ``s = 0`` of ``E/F``; observer states start at zero.

Numeric transfer functions are :class:`control.TransferFunction` objects with a
monic denominator (:mod:`ehss_design.analysis.transfer` reads them). Units:
``f_u``, ``fhat_u`` in m/s^3 (eq 7), frequencies in rad/s, noise on ``x1, x2,
x3`` in m, m/s, m/s^2.
"""

import dataclasses
import functools
import math

import control
import numpy as np
import sympy as sp

from ehss_design.analysis.transfer import evaluate, make_tf, numerator
from ehss_design.design import observers
from ehss_design.design.observers import OBSERVERS, CFOGains, ESOGains, gain_values
from ehss_design.errors import InputError
from ehss_design.model import symbolic
from ehss_design.model.cache import disk_cached
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters, parse_number
from ehss_design.numerics import canonical_roots
from ehss_design.results import Result

__all__ = [
    "ORDERS", "SENSORS", "R_1", "R_2", "SymbolicTracking", "derive_tracking", "observer_of",
    "error_tf", "estimate_tf", "noise_tfs", "error_poles", "require_stable", "system_type",
    "static_error_constants", "steady_state_errors", "check_frequency", "error_gain", "phase_lag_deg",
    "unwrapped_phase", "frequency_span", "FrequencyResponse", "frequency_response",
]

#: Polynomial orders ``k`` of the test disturbances ``f_u = t^k / k!``.
ORDERS = (0, 1, 2, 3, 4)
#: Measured signals, in the order of the state vector.
SENSORS = ("x1", "x2", "x3")

#: Nominal jerk-form coefficients as symbols of the Laplace-domain derivation (eq 7).
R_1, R_2 = sp.symbols("R_1 R_2", real=True)

s = symbolic.s


# ============================================================================ symbolic

@dataclasses.dataclass(frozen=True)
class SymbolicTracking(Result):
    """Tracking transfer functions of one observer, symbolic in its gains.

    Attributes
    ----------
    observer : str
        ``"cfo"`` or ``"eso"``.
    gains : tuple of sympy.Symbol
        The gain symbols (``l1, l2, l3, lam`` or ``le1..le4``).
    error : sympy.Expr
        ``E(s)/F(s)``, ``E = f_u - fhat_u``, from the error system ``(A, B)``.
    estimate : sympy.Expr
        ``Fhat(s)/F(s) = 1 - E/F``.
    estimate_from_equations : sympy.Expr
        ``Fhat/F`` from the Laplace solve of the observer equations (equal to :attr:`estimate`).
    control_leak : sympy.Expr
        ``Fhat/U`` from the same solve: zero, the known input ``R2 u`` cancels.
    noise : dict
        Sensor name -> ``Fhat(s)/N_i(s)`` for every measured signal the observer uses.
    system_type : int
        Number of zeros of :attr:`error` at ``s = 0``.
    static_error_constants : tuple of sympy.Expr
        ``K_k = lim_{s->0} s^k G(s)``, ``k = 0..4``, of the equivalent unity-feedback
        loop ``G = Fhat/E`` (``sympy.oo`` where unbounded).
    steady_state_errors : tuple of sympy.Expr
        ``lim_{t->inf} e(t)`` for ``f_u = t^k/k!``, ``k = 0..4`` (final value
        theorem); ``sympy.oo`` where unbounded. Valid for stable gains.
    """

    observer: str
    gains: tuple
    error: sp.Expr
    estimate: sp.Expr
    estimate_from_equations: sp.Expr
    control_leak: sp.Expr
    noise: dict
    system_type: int
    static_error_constants: tuple
    steady_state_errors: tuple


def _system(observer: str):
    if observer not in OBSERVERS:
        raise InputError("observer", observer, "must be cfo or eso")
    return observers.derive_cfo() if observer == "cfo" else observers.derive_eso()


def _laplace_solve(observer: str):
    """Laplace transforms of the observer equations with the nominal plant (7).

    Unknowns ``X1..X3`` (plant, zero initial state) and ``Z1..Z4`` (observer, zero
    initial state); inputs ``F`` (lumped disturbance), ``U`` (control) and the sensor
    noises ``N1..N3``. Returns ``Fhat`` as a linear expression in the inputs.
    """
    X = sp.symbols("X1:4")
    Z = sp.symbols("Z1:5")
    N = sp.symbols("N1:4")
    F, U = sp.symbols("F U")
    Y = [X[i] + N[i] for i in range(3)]  # measured x1, x2, x3
    plant = [s * X[0] - X[1], s * X[1] - X[2], s * X[2] - (R_1 * X[1] + R_2 * U + F)]
    if observer == "cfo":
        rates = observers.cfo_derivatives(*Z, *Y, U, observers.l1, observers.l2, observers.l3, observers.lam,
                                          R_1, R_2)
        f_hat = observers.cfo_estimate(*Z, *Y, observers.l1, observers.l2, observers.l3)
    else:
        le = (observers.le1, observers.le2, observers.le3, observers.le4)
        rates = observers.eso_derivatives(*Z, Y[0], Y[1], U, *le, R_1, R_2)
        f_hat = Z[3]
    eqs = plant + [s * Z[i] - rates[i] for i in range(4)]
    (solution,) = sp.linsolve(eqs, [*X, *Z])
    f_hat = sp.expand(f_hat.subs(dict(zip([*X, *Z], solution))))
    return f_hat, F, U, N


def _ratio(expr) -> sp.Expr:
    return sp.factor(sp.cancel(sp.together(expr)))


def _split_zeros_at_origin(expr):
    """``expr = s^n a(s)/b(s)`` with ``a(0), b(0)`` not identically 0: return ``n, a, b``."""
    num, den = sp.fraction(sp.cancel(sp.together(expr)))
    pn, pd = sp.Poly(num, s), sp.Poly(den, s)
    kn = min(m[0] for m in pn.monoms())
    kd = min(m[0] for m in pd.monoms())
    a = sp.Poly(sp.cancel(num / s ** kn), s)
    b = sp.Poly(sp.cancel(den / s ** kd), s)
    return kn - kd, a.as_expr(), b.as_expr()


def _limit_at_origin(order: int, a, b):
    """``lim_{s->0} s^order a(s)/b(s)`` for ``a(0), b(0)`` generically nonzero."""
    if order > 0:
        return sp.Integer(0)
    if order < 0:
        return sp.oo
    return sp.factor(a.subs(s, 0) / b.subs(s, 0))


@disk_cached
def derive_tracking(observer: str) -> SymbolicTracking:
    """Derive the tracking and noise transfer functions of ``observer`` (``"cfo"``/``"eso"``).

    Raises
    ------
    AssertionError
        If the two derivations of ``Fhat/F`` disagree or ``u`` leaks into the estimate.
    """
    system = _system(observer)
    A_mat, B_mat = system.A, system.B
    C = sp.Matrix([[0, 0, 0, 1]])
    error = _ratio(s * (C * (s * sp.eye(4) - A_mat).LUsolve(B_mat))[0, 0])
    estimate = _ratio(1 - error)
    f_hat, F, U, N = _laplace_solve(observer)
    from_equations = _ratio(f_hat.coeff(F))
    leak = _ratio(f_hat.coeff(U))
    if sp.cancel(from_equations - estimate) != 0:
        raise AssertionError(f"{observer}: Fhat/F from the equations differs from 1 - E/F")
    if leak != 0:
        raise AssertionError(f"{observer}: the control input leaks into the estimate: {leak}")
    noise = {}
    for name, n in zip(SENSORS, N):
        tf = _ratio(f_hat.coeff(n))
        if tf != 0:
            noise[name] = tf
    kind, a, b = _split_zeros_at_origin(error)
    errors = tuple(_limit_at_origin(kind - k, a, b) for k in ORDERS)
    # equivalent unity-feedback loop G = Fhat/E = (b - s^type a)/(s^type a)
    g_order, g_a, g_b = _split_zeros_at_origin(sp.cancel((b - s ** kind * a) / (s ** kind * a)))
    constants = tuple(_limit_at_origin(g_order + k, g_a, g_b) for k in ORDERS)
    return SymbolicTracking(observer, system.gains, error, estimate, from_equations, leak,
                            noise, kind, constants, errors)


# ============================================================================ numeric transfer functions

@functools.cache
def _compiled(observer: str):
    """Coefficient functions of every transfer function, compiled with lambdify."""
    derived = derive_tracking(observer)
    args = list(derived.gains) + [R_1]
    out = {}
    exprs = {"error": derived.error, "estimate": derived.estimate,
             **{f"noise:{k}": v for k, v in derived.noise.items()}}
    for key, expr in exprs.items():
        num, den = sp.fraction(sp.cancel(expr))
        coeffs = [sp.Poly(num, s).all_coeffs(), sp.Poly(den, s).all_coeffs()]
        out[key] = sp.lambdify(args, coeffs, modules="math")

    def finite(values):  # infinite entries compile as 0 (put back by _with_infinity)
        return sp.lambdify(list(derived.gains), [sp.Float(0) if e == sp.oo else e for e in values],
                           modules="math")

    return out, finite(derived.steady_state_errors), finite(derived.static_error_constants)


def observer_of(gains) -> str:
    """``"cfo"`` for :class:`~ehss_design.design.observers.CFOGains`, ``"eso"`` for ``ESOGains``."""
    if isinstance(gains, CFOGains):
        return "cfo"
    if isinstance(gains, ESOGains):
        return "eso"
    raise InputError("gains", gains, "must be CFOGains or ESOGains")


def _gain_args(gains) -> list:
    return list(gain_values(gains).values())


_SIGNALS = {"error": ("f_u", "e"), "estimate": ("f_u", "f_hat")}


def _tf(gains, key: str, plant: PlantParameters) -> control.TransferFunction:
    observer = observer_of(gains)
    fns, _, _ = _compiled(observer)
    num, den = fns[key](*_gain_args(gains), jerk_coefficients(plant).R1)
    inp, out = _SIGNALS.get(key, (f"n_{key.split(':')[-1]}", "f_hat"))
    return make_tf(num, den, inputs=[inp], outputs=[out], name=f"{observer}_{key.replace(':', '_')}")


def error_tf(gains) -> control.TransferFunction:
    """Estimation-error transfer function ``E(s)/F(s)``, ``E = f_u - fhat_u``, for numeric gains.

    Parameters
    ----------
    gains : CFOGains or ESOGains

    Returns
    -------
    control.TransferFunction
        Monic denominator (the characteristic polynomial, eq 16 for the CFO).

    Examples
    --------
    >>> from ehss_design.design.observers import design_gains
    >>> [float(c) for c in error_tf(design_gains("cfo", 1.0)).num[0][0]]  # s^4 / p(s): type 4
    [1.0, 0.0, 0.0, 0.0, 0.0]
    """
    return _tf(gains, "error", PlantParameters())


def estimate_tf(gains) -> control.TransferFunction:
    """Estimate transfer function ``Fhat(s)/F(s) = 1 - E/F`` for numeric gains."""
    return _tf(gains, "estimate", PlantParameters())


def noise_tfs(gains, plant: PlantParameters = PlantParameters()) -> dict:
    """``Fhat(s)/N_i(s)`` per sensor (``"x1"``, ``"x2"``, ``"x3"``) the observer uses.

    ``plant`` fixes the nominal ``R1`` [1/s^2] through which noise on ``x2`` enters
    ``f_k = R1 x2``. Units: (m/s^3)/m, (m/s^3)/(m/s), (m/s^3)/(m/s^2).
    """
    observer = observer_of(gains)
    return {k: _tf(gains, f"noise:{k}", plant) for k in derive_tracking(observer).noise}


def error_poles(gains) -> np.ndarray:
    """Poles of the error system (roots of the characteristic polynomial) [rad/s]."""
    return canonical_roots(error_tf(gains).poles())


def require_stable(gains) -> None:
    """Raise an :class:`InputError` unless the error system is asymptotically stable."""
    poles = error_poles(gains)
    if not np.all(poles.real < 0):
        raise InputError("gains", gains, "the error system is not asymptotically stable "
                         f"(poles {np.array2string(poles, precision=4)})")


def system_type(gains) -> int:
    """Number of zeros at ``s = 0`` of ``E/F`` for numeric gains (4 for the CFO of eq 9, 1 for the ESO).

    The trailing numerator coefficients that vanish do so identically in the
    gains, so they are exact zeros here.
    """
    num = numerator(error_tf(gains))
    return len(num) - len(np.trim_zeros(num, "b"))


def _with_infinity(values, pattern) -> tuple:
    return tuple(math.inf if e == sp.oo else float(v) for v, e in zip(values, pattern))


def steady_state_errors(gains) -> tuple:
    """Steady-state ``e4 = f_u - fhat_u`` for ``f_u = t^k/k!``, ``k = 0..4`` (``math.inf`` where unbounded).

    Final value theorem on the symbolic result; units those of ``f_u`` (m/s^3)
    for a unit coefficient.

    Raises
    ------
    InputError
        If the gains do not make the error system asymptotically stable.
    """
    require_stable(gains)
    observer = observer_of(gains)
    _, ess, _ = _compiled(observer)
    return _with_infinity(ess(*_gain_args(gains)), derive_tracking(observer).steady_state_errors)


def static_error_constants(gains) -> tuple:
    """``K_k = lim s^k G(s)``, ``k = 0..4``, of the loop ``G = Fhat/E`` (``math.inf`` where unbounded)."""
    observer = observer_of(gains)
    _, _, consts = _compiled(observer)
    return _with_infinity(consts(*_gain_args(gains)), derive_tracking(observer).static_error_constants)


# ============================================================================ frequency response

def check_frequency(frequency, field: str = "frequency") -> float:
    """A frequency [rad/s]: finite and > 0."""
    value = parse_number(field, frequency)
    if not (math.isfinite(value) and value > 0):
        raise InputError(field, frequency, "must be finite and > 0 [rad/s]")
    return value


def frequency_span(tf):
    """Four decades below the slowest and above the fastest pole or zero [rad/s]."""
    roots = np.concatenate([np.asarray(tf.poles(), dtype=complex), np.asarray(tf.zeros(), dtype=complex)])
    mags = [abs(r) for r in roots if abs(r) > 0]
    lo, hi = (min(mags), max(mags)) if mags else (1.0, 1.0)
    return lo * 1e-4, hi * 1e4


def unwrapped_phase(tf, w: np.ndarray) -> np.ndarray:
    """Phase [rad] of ``G(jw)`` on an increasing grid, continuous from ``w -> 0``.

    The grid is extended down to well below every pole and zero and the phase
    unwrapped along it, so it is continuous in ``w`` and starts from ``arg G(0+)``.
    """
    lo, _ = frequency_span(tf)
    start = min(lo, w[0] * 1e-3)
    lead = np.geomspace(start, w[0], 400, endpoint=False)
    grid = np.concatenate([lead, w])
    fine = np.unique(np.concatenate([grid, np.geomspace(grid[0], grid[-1], 4000)]))
    phase = np.unwrap(np.angle(evaluate(tf, 1j * fine)))
    return np.interp(np.log(w), np.log(fine), phase)


def error_gain(tf, frequency: float = math.pi) -> float:
    """Error gain ``|E(jw)/F(jw)|`` of ``E/F`` (:func:`error_tf`) at ``frequency`` [rad/s] (default pi)."""
    w = check_frequency(frequency)
    return float(abs(evaluate(tf, 1j * w)))


def phase_lag_deg(tf, frequency: float = math.pi) -> float:
    """Phase lag ``-arg(Fhat(jw)/F(jw))`` [deg] of ``Fhat/F`` (:func:`estimate_tf`) at ``frequency`` [rad/s].

    ``Fhat/F(0) = 1``, so the phase is measured from 0 at DC and unwrapped up to
    ``frequency``; positive when the estimate lags the disturbance.
    """
    w = check_frequency(frequency)
    return float(-np.degrees(unwrapped_phase(tf, np.array([w]))[0]))


@dataclasses.dataclass(frozen=True)
class FrequencyResponse(Result):
    """Frequency response of ``E/F`` and ``Fhat/F`` of one observer.

    Attributes
    ----------
    observer : str
    omega : numpy.ndarray
        Frequencies [rad/s].
    error, estimate : numpy.ndarray
        Complex ``E(jw)/F(jw)`` and ``Fhat(jw)/F(jw)``.
    error_phase_deg, estimate_phase_deg : numpy.ndarray
        Unwrapped phases [deg].
    """

    observer: str
    omega: np.ndarray
    error: np.ndarray
    estimate: np.ndarray
    error_phase_deg: np.ndarray
    estimate_phase_deg: np.ndarray

    def data(self, which: str = "error") -> control.FrequencyResponseData:
        """The response as :class:`control.FrequencyResponseData` (``"error"`` or ``"estimate"``)."""
        if which not in ("error", "estimate"):
            raise InputError("which", which, "must be error or estimate")
        return control.FrequencyResponseData(getattr(self, which), self.omega, name=f"{self.observer} {which}")

    def plot(self, which: str = "error", **kwargs):
        """:func:`control.bode_plot` of :meth:`data` (python-control's ``ControlPlot``)."""
        return control.bode_plot(self.data(which), **kwargs)


def frequency_response(gains, omega=None) -> FrequencyResponse:
    """Bode data of ``E/F`` and ``Fhat/F`` for numeric gains.

    ``omega`` defaults to 400 log-spaced points from 0.1 rad/s to 100 times the
    fastest error pole.
    """
    observer = observer_of(gains)
    err, est = error_tf(gains), estimate_tf(gains)
    if omega is None:
        omega = np.geomspace(0.1, 100 * np.max(np.abs(error_poles(gains))), 400)
    omega = np.asarray(omega, dtype=float)
    if omega.ndim != 1 or omega.size < 2 or not np.all(np.diff(omega) > 0) or omega[0] <= 0:
        raise InputError("omega", omega, "must be an increasing array of frequencies > 0")
    return FrequencyResponse(observer, omega, evaluate(err, 1j * omega), evaluate(est, 1j * omega),
                             np.degrees(unwrapped_phase(err, omega)), np.degrees(unwrapped_phase(est, omega)))
