"""Error tracking of the CFO and the ESO: system type, steady-state errors, frequency response, noise.

The transfer functions are derived, not typed in:

* ``E(s)/F(s)`` (``E = f_u - fhat_u``, ``F`` the Laplace transform of the lumped
  disturbance ``f_u``) comes from the error system ``dE = A E + B df_u`` of
  :func:`ehss_design.model.symbolic.derive_cfo` / :func:`~ehss_design.model.symbolic.derive_eso`:
  ``E/F = s C (sI - A)^-1 B`` with ``C`` picking ``e4`` (``df_u`` has transform
  ``s F`` for ``f_u(0) = 0``); ``Fhat/F = 1 - E/F``.
* The noise transfer functions ``Fhat(s)/N_i(s)`` come from the observer equations
  themselves (:func:`ehss_design.model.dynamics.cfo_derivatives`,
  :func:`~ehss_design.model.dynamics.cfo_estimate`, :func:`~ehss_design.model.dynamics.eso_derivatives`,
  called with sympy symbols) by solving their Laplace transforms together with the
  nominal plant (7), each measurement being ``x_i + n_i``. The same solve gives
  ``Fhat/F`` a second time (checked against the state-space one) and ``Fhat/U = 0``.

Modelling choices (also in every result's ``settings``): the observers know only the
nominal ``f_k = R1 x2`` and constant nominal ``R2`` at ``P_L = 0``
(:func:`ehss_design.model.plant.jerk_coefficients`); ``x1, x2, x3`` are measured; the ESO
uses measured ``x2`` in ``f_k`` and ``x1`` for its correction, so sensor noise on
``x2`` reaches both observers through ``R1 n2``. The system type is the number of
zeros at ``s = 0`` of ``E/F``. Observer states start at zero.

Units: ``f_u`` and ``fhat_u`` in m/s^3 (eq 7), frequencies in rad/s, noise on
``x1, x2, x3`` in m, m/s, m/s^2.
"""

import dataclasses
import functools
import math

import control
import numpy as np
import scipy.linalg
import scipy.optimize
import sympy as sp

from ehss_design.model import dynamics, symbolic
from ehss_design.errors import InputError
from ehss_design.design.observers import OBSERVERS, check_bandwidth, design_gains, error_statespace, gain_values
from ehss_design.model.parameters import DEFAULT_BANDWIDTH, CFOGains, ESOGains, PATTERNS, PlantParameters, check_choice, parse_number
from ehss_design.model.plant import jerk_coefficients
from ehss_design.results import Result, jsonable

__all__ = [
    "ORDERS",
    "SENSORS",
    "R_1",
    "R_2",
    "SymbolicTracking",
    "derive_tracking",
    "TransferFunctionCoefficients",
    "error_tf",
    "estimate_tf",
    "noise_tfs",
    "system_type",
    "static_error_constants",
    "steady_state_errors",
    "error_poles",
    "peak_gain",
    "h2_norm",
    "FrequencyResponse",
    "frequency_response",
    "error_gain",
    "phase_lag_deg",
    "NoiseChannel",
    "SENSOR_BANDWIDTH",
    "noise_analysis",
    "DisturbanceProfile",
    "polynomial_profile",
    "lumped_profile",
    "CASES",
    "TimeDomainCheck",
    "time_domain_checks",
    "ObserverTracking",
    "analyze_observer",
    "Claim",
    "ObserverComparison",
    "analyze_observers",
    "BandwidthSweep",
    "bandwidth_dependence",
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
        ``Fhat/F`` from the Laplace solve of the observer equations (a second,
        independent derivation; equal to :attr:`estimate`).
    control_leak : sympy.Expr
        ``Fhat/U`` from the same solve: zero, the known input ``R2 u`` cancels.
    noise : dict
        Sensor name -> ``Fhat(s)/N_i(s)`` for every measured signal the observer
        uses (in ``s``, the gains and ``R_1``).
    system_type : int
        Number of zeros of :attr:`error` at ``s = 0``.
    static_error_constants : tuple of sympy.Expr
        ``K_k = lim_{s->0} s^k G(s)``, ``k = 0..4``, of the equivalent unity-feedback
        loop ``G = Fhat/E`` (``sympy.oo`` where unbounded).
    steady_state_errors : tuple of sympy.Expr
        ``lim_{t->inf} e(t)`` for ``f_u = t^k/k!``, ``k = 0..4`` (final value
        theorem: ``lim_{s->0} (E/F)(s) / s^k``); ``sympy.oo`` where unbounded.
        Valid for gains that make the error system asymptotically stable.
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


def _system(observer: str) -> symbolic.ObserverErrorSystem:
    if observer not in OBSERVERS:
        raise InputError("observer", observer, "must be cfo or eso")
    return symbolic.derive_cfo() if observer == "cfo" else symbolic.derive_eso()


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
        l1, l2, l3, lam = symbolic.l1, symbolic.l2, symbolic.l3, symbolic.lam
        rates = dynamics.cfo_derivatives(*Z, *Y, U, l1, l2, l3, lam, R_1, R_2)
        f_hat = dynamics.cfo_estimate(*Z, *Y, l1, l2, l3)
    else:
        le = (symbolic.le1, symbolic.le2, symbolic.le3, symbolic.le4)
        rates = dynamics.eso_derivatives(*Z, Y[0], Y[1], U, *le, R_1, R_2)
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


@functools.cache
def derive_tracking(observer: str) -> SymbolicTracking:
    """Derive the tracking and noise transfer functions of ``observer`` (``"cfo"``/``"eso"``).

    Returns
    -------
    SymbolicTracking
        ``E/F`` from the error system of :mod:`ehss_design.model.symbolic`, ``Fhat/F``,
        the noise transfer functions from the observer equations of
        :mod:`ehss_design.model.dynamics`, the system type, the static error constants
        and the steady-state errors for ``f_u = t^k/k!``, ``k = 0..4``.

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

@dataclasses.dataclass(frozen=True)
class TransferFunctionCoefficients(Result):
    """A SISO transfer function as coefficient lists, highest power of ``s`` first.

    The denominator is monic. ``to_dict`` gives ``{"num": [...], "den": [...]}``.
    """

    num: tuple
    den: tuple

    def tf(self, name=None) -> control.TransferFunction:
        """The python-control ``TransferFunction``."""
        return control.tf(list(self.num), list(self.den), name=name)

    def __call__(self, x):
        """Evaluate at complex ``x`` (scalar or array)."""
        x = np.asarray(x, dtype=complex)
        return np.polyval(self.num, x) / np.polyval(self.den, x)

    @property
    def feedthrough(self) -> float:
        """``lim_{s->inf} G(s)`` (0 for strictly proper)."""
        if len(self.num) < len(self.den):
            return 0.0
        return float(self.num[0] / self.den[0])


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


def _observer_of(gains) -> str:
    if isinstance(gains, CFOGains):
        return "cfo"
    if isinstance(gains, ESOGains):
        return "eso"
    raise InputError("gains", gains, "must be CFOGains or ESOGains")


def _gain_args(gains) -> list:
    return list(gain_values(gains).values())


def _coefficients(gains, key: str, plant: PlantParameters) -> TransferFunctionCoefficients:
    observer = _observer_of(gains)
    fns, _, _ = _compiled(observer)
    R1 = jerk_coefficients(plant).R1
    num, den = fns[key](*_gain_args(gains), R1)
    num = np.trim_zeros(np.array(num, dtype=float), "f")
    den = np.array(den, dtype=float)
    lead = den[0]
    return TransferFunctionCoefficients(tuple(num / lead), tuple(den / lead))


def error_tf(gains) -> TransferFunctionCoefficients:
    """Estimation-error transfer function ``E(s)/F(s)``, ``E = f_u - fhat_u``, for numeric gains.

    Parameters
    ----------
    gains : CFOGains or ESOGains
        ``(l1, l2, l3, lambda)`` of eq (9) or ``le1..le4`` of the ESO.

    Returns
    -------
    TransferFunctionCoefficients
        Monic denominator (the characteristic polynomial, eq 16 for the CFO);
        ``.tf()`` gives the python-control ``TransferFunction``.

    Examples
    --------
    >>> from ehss_design.design.observers import design_gains
    >>> [float(c) for c in error_tf(design_gains("cfo", 1.0)).num]  # s^4 / p(s): type 4
    [1.0, 0.0, 0.0, 0.0, 0.0]
    """
    return _coefficients(gains, "error", PlantParameters())


def estimate_tf(gains) -> TransferFunctionCoefficients:
    """Estimate transfer function ``Fhat(s)/F(s) = 1 - E/F`` for numeric gains.

    Parameters
    ----------
    gains : CFOGains or ESOGains

    Returns
    -------
    TransferFunctionCoefficients
    """
    return _coefficients(gains, "estimate", PlantParameters())


def noise_tfs(gains, plant: PlantParameters = PlantParameters()) -> dict:
    """``Fhat(s)/N_i(s)`` per sensor (``"x1"``, ``"x2"``, ``"x3"``) the observer uses.

    ``plant`` fixes the nominal ``R1`` [1/s^2] through which noise on ``x2`` enters
    ``f_k = R1 x2``. Units of the gains: (m/s^3)/m, (m/s^3)/(m/s), (m/s^3)/(m/s^2).
    """
    observer = _observer_of(gains)
    return {k: _coefficients(gains, f"noise:{k}", plant) for k in derive_tracking(observer).noise}


def error_poles(gains) -> np.ndarray:
    """Poles of the error system (roots of the characteristic polynomial) [rad/s]."""
    return np.roots(error_tf(gains).den)


def _require_stable(gains) -> None:
    poles = error_poles(gains)
    if not np.all(poles.real < 0):
        raise InputError("gains", gains, "the error system is not asymptotically stable "
                         f"(poles {np.array2string(poles, precision=4)})")


def system_type(gains) -> int:
    """Number of zeros at ``s = 0`` of ``E/F`` for numeric gains.

    The trailing numerator coefficients that vanish do so identically in the
    gains, so they are exact zeros here.

    Parameters
    ----------
    gains : CFOGains or ESOGains

    Returns
    -------
    int
        4 for the CFO of eq (9), 1 for the ESO (for any gains).
    """
    num = error_tf(gains).num
    return len(num) - len(np.trim_zeros(np.array(num), "b"))


def _with_infinity(values, pattern) -> tuple:
    return tuple(math.inf if e == sp.oo else float(v) for v, e in zip(values, pattern))


def steady_state_errors(gains) -> tuple:
    """Steady-state ``e4 = f_u - fhat_u`` for ``f_u = t^k/k!``, ``k = 0..4``.

    Final value theorem on the symbolic result; ``math.inf`` where unbounded.
    Units: those of ``f_u`` (m/s^3) for a unit coefficient.

    Parameters
    ----------
    gains : CFOGains or ESOGains

    Returns
    -------
    tuple of float
        Five values, ``k = 0..4``.

    Raises
    ------
    InputError
        If the gains do not make the error system asymptotically stable.
    """
    _require_stable(gains)
    observer = _observer_of(gains)
    _, ess, _ = _compiled(observer)
    return _with_infinity(ess(*_gain_args(gains)), derive_tracking(observer).steady_state_errors)


def static_error_constants(gains) -> tuple:
    """``K_k = lim s^k G(s)``, ``k = 0..4``, of the loop ``G = Fhat/E`` (``math.inf`` where unbounded)."""
    observer = _observer_of(gains)
    _, _, consts = _compiled(observer)
    return _with_infinity(consts(*_gain_args(gains)), derive_tracking(observer).static_error_constants)


# ============================================================================ norms

def _frequency_span(tf: TransferFunctionCoefficients):
    mags = [abs(r) for r in np.concatenate([np.roots(tf.den), np.roots(tf.num)]) if abs(r) > 0]
    lo, hi = (min(mags), max(mags)) if mags else (1.0, 1.0)
    return lo * 1e-4, hi * 1e4


def peak_gain(tf: TransferFunctionCoefficients, points: int = 4000):
    """H-infinity norm ``sup_w |G(jw)|`` of a stable transfer function, and where.

    A dense logarithmic sweep over four decades either side of the poles and zeros,
    refined by bounded scalar maximisation around the best point; ``w = 0`` and
    ``w -> inf`` (the feedthrough) are included. (python-control's
    ``linfnorm`` needs slycot, which is not installed; its ``norm(..., method="scipy")``
    Hamiltonian bisection is used as a check in the tests.)

    Returns
    -------
    gain : float
    frequency : float
        ``w`` [rad/s] of the peak; ``math.inf`` when the supremum is the
        high-frequency limit, 0 when it is the DC gain.
    """
    lo, hi = _frequency_span(tf)
    w = np.geomspace(lo, hi, points)
    mag = np.abs(tf(1j * w))
    i = int(np.argmax(mag))
    dc = abs(tf(0.0)) if tf.den[-1] != 0 else math.inf
    top = abs(tf.feedthrough)
    best_w, best = w[i], mag[i]
    if 0 < i < points - 1:
        res = scipy.optimize.minimize_scalar(lambda x: -abs(tf(1j * 10 ** x)),
                                             bounds=(math.log10(w[i - 1]), math.log10(w[i + 1])),
                                             method="bounded", options={"xatol": 1e-12})
        if -res.fun > best:
            best_w, best = 10 ** res.x, -res.fun
    if top >= best * (1 - 1e-12):
        return float(top), math.inf
    if dc >= best * (1 - 1e-12):
        return float(dc), 0.0
    return float(best), float(best_w)


def h2_norm(tf: TransferFunctionCoefficients) -> float:
    """H2 norm ``sqrt(1/(2 pi) int |G(jw)|^2 dw)`` of a stable transfer function.

    ``math.inf`` when ``G`` has a feedthrough (white noise passes unfiltered).
    Computed from the controllability Gramian (``scipy.linalg.solve_continuous_lyapunov``)
    of a realisation in scaled frequency ``s = w0 sigma`` (``w0`` the geometric mean
    of the pole magnitudes) and scaled gain, so the companion matrix is well
    conditioned: ``||G||_2 = g sqrt(w0) ||G_n||_2``.
    """
    if tf.feedthrough != 0.0:
        return math.inf
    num, den = np.array(tf.num), np.array(tf.den)
    n = len(den) - 1
    w0 = abs(den[-1]) ** (1.0 / n) if den[-1] != 0 else 1.0
    # G(w0 sigma): coefficient of sigma^k gets w0^k
    den_n = den * w0 ** np.arange(n, -1, -1)
    num_n = num * w0 ** np.arange(len(num) - 1, -1, -1)
    num_n, den_n = num_n / den_n[0], den_n / den_n[0]
    g = np.max(np.abs(num_n))
    if g == 0:
        return 0.0
    sys = control.tf2ss(control.tf(num_n / g, den_n))
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    if not np.all(np.linalg.eigvals(A).real < 0):
        raise InputError("transfer function", tf.to_dict(), "is not asymptotically stable")
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(g * math.sqrt(w0) * math.sqrt(max(float((C @ P @ C.T)[0, 0]), 0.0)))


def _band_limited(tf: TransferFunctionCoefficients, bandwidth: float) -> TransferFunctionCoefficients:
    """``G(s) * wc/(s + wc)``: sensor noise as white noise through a first-order low-pass."""
    num = np.polymul(tf.num, [bandwidth])
    den = np.polymul(tf.den, [1.0, bandwidth])
    return TransferFunctionCoefficients(tuple(num), tuple(den))


# ============================================================================ frequency response

def _check_frequency(frequency, field: str = "frequency") -> float:
    value = parse_number(field, frequency)
    if not (math.isfinite(value) and value > 0):
        raise InputError(field, frequency, "must be finite and > 0 [rad/s]")
    return value


def _unwrapped_phase(tf: TransferFunctionCoefficients, w: np.ndarray) -> np.ndarray:
    """Phase [rad] of ``G(jw)`` on an increasing grid, continuous from ``w -> 0``.

    The grid is extended down to well below every pole and zero and the phase
    unwrapped along it, so it is continuous in ``w`` and starts from ``arg G(0+)``.
    """
    lo, _ = _frequency_span(tf)
    start = min(lo, w[0] * 1e-3)
    lead = np.geomspace(start, w[0], 400, endpoint=False)
    grid = np.concatenate([lead, w])
    # fill in between the user's points so no 2 pi jump is missed
    fine = np.unique(np.concatenate([grid, np.geomspace(grid[0], grid[-1], 4000)]))
    phase = np.unwrap(np.angle(tf(1j * fine)))
    return np.interp(np.log(w), np.log(fine), phase)


def error_gain(tf: TransferFunctionCoefficients, frequency: float = math.pi) -> float:
    """Error gain ``|E(jw)/F(jw)|``: estimation-error amplitude per unit amplitude of a sinusoidal ``f_u``.

    Parameters
    ----------
    tf : TransferFunctionCoefficients
        ``E/F`` (:func:`error_tf`).
    frequency : float
        ``w`` [rad/s], > 0 (default pi, the disturbance frequency of both cases).

    Returns
    -------
    float
    """
    w = _check_frequency(frequency)
    return float(abs(tf(1j * w)))


def phase_lag_deg(tf: TransferFunctionCoefficients, frequency: float = math.pi) -> float:
    """Phase lag ``-arg(Fhat(jw)/F(jw))`` [deg] of the estimate at ``frequency`` [rad/s].

    Parameters
    ----------
    tf : TransferFunctionCoefficients
        ``Fhat/F`` (:func:`estimate_tf`); ``Fhat/F(0) = 1``, so the phase is
        measured from 0 at DC and unwrapped up to ``frequency``.
    frequency : float
        ``w`` [rad/s], > 0.

    Returns
    -------
    float
        Positive when the estimate lags the disturbance.
    """
    w = _check_frequency(frequency)
    return float(-np.degrees(_unwrapped_phase(tf, np.array([w]))[0]))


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
        """The response as python-control ``FrequencyResponseData`` (``"error"``/``"estimate"``)."""
        label = "E/F" if which == "error" else "Fhat/F"
        return control.FrequencyResponseData(getattr(self, which), self.omega,
                                             name=f"{self.observer.upper()} {label}")


def frequency_response(gains, omega=None) -> FrequencyResponse:
    """Bode data of ``E/F`` and ``Fhat/F`` for numeric gains.

    ``omega`` defaults to 400 log-spaced points from 0.1 rad/s to 100 times the
    fastest error pole.
    """
    observer = _observer_of(gains)
    err, est = error_tf(gains), estimate_tf(gains)
    if omega is None:
        omega = np.geomspace(0.1, 100 * np.max(np.abs(error_poles(gains))), 400)
    omega = np.asarray(omega, dtype=float)
    if omega.ndim != 1 or omega.size < 2 or not np.all(np.diff(omega) > 0) or omega[0] <= 0:
        raise InputError("omega", omega, "must be an increasing array of frequencies > 0")
    return FrequencyResponse(observer, omega, err(1j * omega), est(1j * omega),
                             np.degrees(_unwrapped_phase(err, omega)),
                             np.degrees(_unwrapped_phase(est, omega)))


# ============================================================================ noise

@dataclasses.dataclass(frozen=True)
class NoiseChannel(Result):
    """Measurement noise on one sensor and its effect on the disturbance estimate.

    Attributes
    ----------
    sensor : str
        ``"x1"``, ``"x2"`` or ``"x3"``.
    tf : TransferFunctionCoefficients
        ``Fhat(s)/N(s)``.
    peak_gain : float
        H-infinity norm ``sup_w |Fhat/N (jw)|`` [(m/s^3) per sensor unit].
    peak_frequency : float
        Where it is reached [rad/s] (``inf``: the high-frequency limit).
    high_frequency_gain : float
        ``lim_{w->inf} |Fhat/N|``: nonzero when the sensor feeds the estimate directly.
    h2_norm : float
        ``||Fhat/N||_2`` [(m/s^3) per sensor unit * s^-1/2]; ``inf`` with feedthrough.
    intensity : float
        White-noise intensity ``S`` (``E[n(t) n(t+tau)] = S delta(tau)``).
    rms : float
        RMS of the estimate for that white noise, ``sqrt(S) ||Fhat/N||_2``.
    sensor_bandwidth : float
        Cut-off [rad/s] of the first-order low-pass the band-limited figure assumes.
    rms_band_limited : float
        RMS of the estimate for the same noise low-pass filtered at ``sensor_bandwidth``.
    """

    sensor: str
    tf: TransferFunctionCoefficients
    peak_gain: float
    peak_frequency: float
    high_frequency_gain: float
    h2_norm: float
    intensity: float
    rms: float
    sensor_bandwidth: float
    rms_band_limited: float


#: Default first-order sensor bandwidth for the band-limited RMS: 1 kHz [rad/s].
SENSOR_BANDWIDTH = 2 * math.pi * 1000.0


def _intensities(intensity, sensors) -> dict:
    if intensity is None:
        intensity = {}
    if isinstance(intensity, (int, float)) and not isinstance(intensity, bool):
        intensity = {k: intensity for k in sensors}
    if not isinstance(intensity, dict):
        raise InputError("intensity", intensity, "must be a number or a mapping sensor -> number")
    for key in intensity:
        if key not in SENSORS:
            raise InputError("intensity", key, f"unknown sensor (known: {', '.join(SENSORS)})")
    out = {}
    for k in sensors:
        v = parse_number(f"intensity {k}", intensity.get(k, 1.0))
        if not (math.isfinite(v) and v >= 0):
            raise InputError(f"intensity {k}", v, "must be finite and >= 0")
        out[k] = v
    return out


def noise_analysis(gains, plant: PlantParameters = PlantParameters(), intensity=None,
                   sensor_bandwidth: float = SENSOR_BANDWIDTH) -> dict:
    """Peak (H-infinity) and H2 gains from each sensor's noise to ``fhat_u``.

    Parameters
    ----------
    gains : CFOGains or ESOGains
    plant : PlantParameters
        Fixes the nominal ``R1`` of ``f_k = R1 x2``.
    intensity : float or dict, optional
        White-noise intensity per sensor (``E[n(t) n(t+tau)] = S delta(tau)``, i.e. a
        two-sided spectral density ``S`` [unit^2/Hz]); default 1 for each, so the
        RMS figures are the H2 norms.
    sensor_bandwidth : float
        Cut-off [rad/s] of the first-order low-pass for ``rms_band_limited``.

    Returns
    -------
    dict
        Sensor name -> :class:`NoiseChannel`.
    """
    _require_stable(gains)
    wc = check_bandwidth(sensor_bandwidth, "sensor_bandwidth")
    tfs = noise_tfs(gains, plant)
    dens = _intensities(intensity, list(tfs))
    out = {}
    for name, tf in tfs.items():
        peak, where = peak_gain(tf)
        norm = h2_norm(tf)
        root = math.sqrt(dens[name])
        out[name] = NoiseChannel(name, tf, peak, where, abs(tf.feedthrough), norm, dens[name],
                                 root * norm if dens[name] > 0 else 0.0, wc,
                                 root * h2_norm(_band_limited(tf, wc)))
    return out


# ============================================================================ time domain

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
    note: str = ""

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


#: The paper's cases whose load-force profiles the time-domain checks use.
CASES = ("case1", "case2")


@functools.cache
def _load_force_coefficients():
    """``f_u = a f_d + b df_d`` from ``F`` (eq 5) with ``P_L = f_d/A`` (piston at rest)."""
    form = symbolic.derive_plant()
    df_d = sp.Symbol("df_d", real=True)
    F = form.F.subs(symbolic.P_L, dynamics.load_pressure_at_rest(symbolic.f_d, symbolic.A))
    F = sp.expand(F)
    args = [symbolic.SYMBOLS[f.name] for f in dataclasses.fields(PlantParameters)]
    return sp.lambdify(args, [F.coeff(symbolic.f_d), F.coeff(df_d)], modules="math")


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
    load force is that of :mod:`ehss_design.model.scenarios` (Case 1:
    ``350 sin(pi t)`` N, Case 2: ``1000 + 3500 sin(pi t)`` N), and must be a
    constant plus one sinusoid.

    Parameters
    ----------
    case : int, str or Scenario
        ``1``, ``2``, ``"case1"``, ``"case2"`` or a :class:`~ehss_design.model.scenarios.Scenario`.
    plant : PlantParameters
    """
    from ehss_design.model import scenarios

    scenario = case if isinstance(case, scenarios.Scenario) else scenarios.case(case)
    signals = scenario.expressions()
    a, b = _load_force_coefficients()(*(getattr(plant, f.name) for f in dataclasses.fields(plant)))
    c0, s0, k0, w = _sinusoid_parts(a * signals["f_d"] + b * signals["df_d"], "scenario.f_d")
    return DisturbanceProfile(scenario.name, -1, c0, s0, k0, w,
                              note=f"f_d = {scenario.f_d} N through F (eq 5) with P_L = f_d/A; "
                                   "Delta R terms left out")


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
        The analytic steady-state ``e4`` at the end of the run: for ``t^k/k!`` the
        polynomial ``sum_j a_{k-j} t^j/j!`` from the Taylor coefficients ``a_i`` of
        ``E/F`` (the final value, or the growing asymptote where unbounded); for
        sinusoids the steady-state sinusoid.
    simulated : float
        Polynomials: the simulated ``e4`` at the end; sinusoids: the largest ``|e4|``
        over the last period.
    deviation : float
        Largest ``|e4_simulated - e4_analytic|`` over the compared window (the end
        point; sinusoids: the last period).
    agrees : bool
        ``deviation <= tolerance * scale``, the scale being ``|expected_end|`` (the
        transient's peak where that is zero; the amplitude for sinusoids).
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
    """``df_u(t) = c q(t)`` with ``dq = Aw q``, ``q(0) = q0``: the rate as a free response.

    Polynomials: ``q_j = t^j / j!`` (an integrator chain); sinusoids:
    ``q = [cos w t, sin w t]``. Simulating the error system together with this
    generator makes the simulation exact up to the matrix exponential, with no
    interpolation of the input between time points.
    """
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
    """``e4(t)`` of the error system driven by ``df_u`` (python-control ``forced_response``).

    The error system of :func:`~ehss_design.design.observers.error_statespace` is augmented
    with the generator of ``df_u`` (:func:`_exosystem`), and its free response from
    ``E(0) = [0, 0, 0, f_u(0)]`` (the observer starts at zero) is simulated, with
    ``points`` samples over the last ``window`` seconds of ``duration``.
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
    # the response is exact at any spacing: a coarse run to the window, a fine one across it
    t_settle = duration - window
    t1 = np.linspace(0.0, t_settle, 201)
    first = control.forced_response(augmented, t1, 0.0, initial_state=x0, return_states=True)
    t2 = np.linspace(0.0, window, points)
    second = control.forced_response(augmented, t2, 0.0, initial_state=np.asarray(first.states)[:, -1])
    t = np.concatenate([t1[:-1], t_settle + t2])
    e = np.concatenate([np.asarray(first.outputs).ravel()[:-1], np.asarray(second.outputs).ravel()])
    return t, e


def _taylor(tf: TransferFunctionCoefficients, n: int) -> np.ndarray:
    """First ``n`` Taylor coefficients ``a_0..a_{n-1}`` of ``G(s)`` at ``s = 0`` (power-series division)."""
    num = np.zeros(n)
    low = np.array(tf.num[::-1], dtype=float)[:n]
    num[:len(low)] = low
    den = np.array(tf.den[::-1], dtype=float)
    a = np.zeros(n)
    for i in range(n):
        acc = num[i] - sum(a[j] * den[i - j] for j in range(max(0, i - len(den) + 1), i))
        a[i] = acc / den[0]
    return a


def _polynomial_steady_state(tf: TransferFunctionCoefficients, order: int, t: float) -> float:
    """Steady-state ``e(t)`` for ``f_u = t^k/k!``: ``sum_j a_{k-j} t^j / j!``.

    ``E(s) = (E/F)(s) / s^(k+1)``; the polynomial part of its inverse transform
    comes from the Laurent terms at ``s = 0``, i.e. from the Taylor coefficients
    ``a_i`` of ``E/F``. For ``k`` at most the type it is the constant ``a_k``
    (the final value); beyond it, a polynomial of degree ``k - type`` in ``t``.
    """
    a = _taylor(tf, order + 1)
    return float(sum(a[order - j] * t ** j / math.factorial(j) for j in range(order + 1)))


def time_domain_checks(gains, profiles=None, tolerance: float = 1e-6) -> tuple:
    """Confirm the steady-state errors by simulating the error dynamics.

    Parameters
    ----------
    gains : CFOGains or ESOGains
    profiles : sequence of DisturbanceProfile, optional
        Default: ``t^k/k!`` for ``k = 0..4`` and the Case 1 and Case 2 profiles
        (:func:`lumped_profile`).
    tolerance : float
        Relative tolerance of the agreement.

    Returns
    -------
    tuple of TimeDomainCheck
    """
    _require_stable(gains)
    observer = _observer_of(gains)
    if profiles is None:
        profiles = [polynomial_profile(k) for k in ORDERS] + [lumped_profile(c) for c in CASES]
    slow = float(np.min(np.abs(error_poles(gains).real)))
    settle = 60.0 / slow  # e^-60 of the slowest decay, with margin for repeated poles
    ess = steady_state_errors(gains)
    kind = system_type(gains)
    err_tf = error_tf(gains)
    out = []
    for profile in profiles:
        if profile.order >= 0:
            k = profile.order
            duration = settle
            t, e = _simulate_error(gains, profile, duration, duration / 2, 101)
            analytic = ess[k] if k < len(ess) else (0.0 if k < kind else math.inf)
            expected = _polynomial_steady_state(err_tf, k, duration)
            # a zero steady state is judged against the size of the transient
            scale = abs(expected) if expected != 0 else float(np.max(np.abs(e)))
            deviation = abs(e[-1] - expected)
            out.append(TimeDomainCheck(observer, profile, analytic, float(expected), float(e[-1]),
                                       float(deviation), bool(deviation <= tolerance * scale),
                                       tolerance, duration))
        else:
            period = 2 * math.pi / profile.frequency
            duration = settle + period
            t, e = _simulate_error(gains, profile, duration, period, 501)
            window = t >= duration - period * (1 + 1e-12)
            G = err_tf(1j * profile.frequency)
            # steady state: e = G(0) c + Re/Im of G(jw) applied to the sine and cosine parts
            phasor = G * (profile.cosine - 1j * profile.sine)  # f = Re[(c - j s) e^{jwt}]
            e_ss = (err_tf(0.0).real * profile.constant
                    + np.real(phasor * np.exp(1j * profile.frequency * t[window])))
            amplitude = abs(G) * math.hypot(profile.sine, profile.cosine)
            deviation = float(np.max(np.abs(e[window] - e_ss)))
            simulated = float(np.max(np.abs(e[window])))
            out.append(TimeDomainCheck(observer, profile, float(amplitude), float(e_ss[-1]), simulated,
                                       deviation, bool(deviation <= tolerance * amplitude), tolerance,
                                       duration))
    return tuple(out)


# ============================================================================ one observer

def _settings(plant: PlantParameters, frequency: float, intensity, sensor_bandwidth: float, **extra) -> dict:
    return {
        **extra,
        "frequency": frequency,
        "sensor_bandwidth": sensor_bandwidth,
        "noise_intensity": intensity,
        "plant": plant.to_dict(),
        "R1_nominal": jerk_coefficients(plant).R1,
        "modelling": ("observers know only the nominal f_k = R1 x2 and constant nominal R2 at P_L = 0; "
                      "x1, x2, x3 measured (noise n_i added to x_i wherever the observer uses it, "
                      "including x2 in f_k); the ESO uses measured x2 in f_k and x1 for its correction; "
                      "E = f_u - fhat_u; system type = number of zeros of E/F at s = 0; observer states "
                      "start at zero; Case profiles: f_d-driven part of F (eq 5) with P_L = f_d/A"),
    }


@dataclasses.dataclass(frozen=True)
class ObserverTracking(Result):
    """Tracking and noise analysis of one observer for numeric gains.

    Attributes
    ----------
    observer : str
    gains : CFOGains or ESOGains
    error_tf, estimate_tf : TransferFunctionCoefficients
        ``E/F`` and ``Fhat/F``.
    error_tf_symbolic, estimate_tf_symbolic : str
        The same, symbolic in the gains.
    system_type : int
        Zeros of ``E/F`` at ``s = 0`` (key ``"type"`` in :meth:`to_dict`).
    static_error_constants : tuple of float
        ``K_0..K_4`` of the loop ``G = Fhat/E`` (``inf`` where unbounded).
    steady_state_error : tuple of float
        For ``f_u = t^k/k!``, ``k = 0..4`` (``inf`` where unbounded) [m/s^3].
    steady_state_error_symbolic : tuple of str
    poles, zeros : numpy.ndarray
        Of ``E/F`` [rad/s].
    frequency : float
        [rad/s] of the next two figures.
    error_gain_at_frequency : float
        ``|E(jw)/F(jw)|``.
    phase_lag_deg_at_frequency : float
        ``-arg Fhat(jw)/F(jw)`` [deg].
    noise : dict
        Sensor -> :class:`NoiseChannel`.
    time_domain : tuple of TimeDomainCheck
        Empty when not simulated.
    response : FrequencyResponse
        Bode data (not in :meth:`to_dict`).
    """

    observer: str
    gains: object
    error_tf: TransferFunctionCoefficients
    estimate_tf: TransferFunctionCoefficients
    error_tf_symbolic: str
    estimate_tf_symbolic: str
    system_type: int
    static_error_constants: tuple
    steady_state_error: tuple
    steady_state_error_symbolic: tuple
    poles: np.ndarray
    zeros: np.ndarray
    frequency: float
    error_gain_at_frequency: float
    phase_lag_deg_at_frequency: float
    noise: dict
    time_domain: tuple
    response: FrequencyResponse

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "response"}
        out["type"] = out.pop("system_type")
        out["noise"] = {k: {"peak_gain": c.peak_gain, "peak_frequency": c.peak_frequency,
                            "high_frequency_gain": c.high_frequency_gain, "h2": c.h2_norm,
                            "intensity": c.intensity, "rms": c.rms, "rms_band_limited": c.rms_band_limited,
                            "sensor_bandwidth": c.sensor_bandwidth, "tf": c.tf}
                        for k, c in self.noise.items()}
        return jsonable(out)


def analyze_observer(gains, frequency: float = math.pi, plant: PlantParameters = PlantParameters(),
                     intensity=None, sensor_bandwidth: float = SENSOR_BANDWIDTH,
                     simulate: bool = True) -> ObserverTracking:
    """Everything of :class:`ObserverTracking` for one observer's numeric gains.

    Parameters
    ----------
    gains : CFOGains or ESOGains
    frequency : float
        [rad/s] for the error gain and phase lag (default pi, both cases' disturbance frequency).
    plant : PlantParameters
        Nominal plant (``R1`` for the ``x2`` noise path, ``F`` for the Case profiles).
    intensity : float or dict, optional
        White-noise intensity per sensor (see :func:`noise_analysis`).
    sensor_bandwidth : float
        [rad/s] for the band-limited RMS.
    simulate : bool
        Run the time-domain checks (:func:`time_domain_checks`).
    """
    observer = _observer_of(gains)
    w = _check_frequency(frequency)
    _require_stable(gains)
    derived = derive_tracking(observer)
    err, est = error_tf(gains), estimate_tf(gains)
    profiles = None if simulate else ()
    if simulate:
        profiles = [polynomial_profile(k) for k in ORDERS] + [lumped_profile(c, plant) for c in CASES]
    return ObserverTracking(
        observer=observer, gains=gains, error_tf=err, estimate_tf=est,
        error_tf_symbolic=sp.sstr(derived.error), estimate_tf_symbolic=sp.sstr(derived.estimate),
        system_type=system_type(gains), static_error_constants=static_error_constants(gains),
        steady_state_error=steady_state_errors(gains),
        steady_state_error_symbolic=tuple(sp.sstr(e) for e in derived.steady_state_errors),
        poles=np.roots(err.den), zeros=np.roots(err.num),
        frequency=w, error_gain_at_frequency=error_gain(err, w),
        phase_lag_deg_at_frequency=phase_lag_deg(est, w),
        noise=noise_analysis(gains, plant, intensity, sensor_bandwidth),
        time_domain=time_domain_checks(gains, profiles) if profiles else (),
        response=frequency_response(gains),
    )


# ============================================================================ both observers

@dataclasses.dataclass(frozen=True)
class Claim(Result):
    """One of the paper's claims, what the analysis finds, and whether it holds."""

    claim: str
    finding: str
    holds: bool


@dataclasses.dataclass(frozen=True)
class BandwidthSweep(Result):
    """Accuracy and noise figures of both observers against the bandwidth ``omega``.

    Attributes
    ----------
    bandwidth : numpy.ndarray
        ``omega`` [rad/s].
    pattern : str
    frequency : float
        [rad/s] of the error gain and phase lag.
    error_gain, phase_lag_deg : dict
        Observer -> array over ``bandwidth``.
    steady_state_error : dict
        Observer -> array ``(len(bandwidth), 5)`` for ``k = 0..4`` (``inf`` where unbounded).
    noise_peak_gain, noise_h2, noise_rms_band_limited : dict
        Observer -> sensor -> array over ``bandwidth``.
    settings : dict
    """

    bandwidth: np.ndarray
    pattern: str
    frequency: float
    error_gain: dict
    phase_lag_deg: dict
    steady_state_error: dict
    noise_peak_gain: dict
    noise_h2: dict
    noise_rms_band_limited: dict
    settings: dict


def bandwidth_dependence(bandwidths=None, pattern: str = "paper", frequency: float = math.pi,
                         plant: PlantParameters = PlantParameters(), intensity=None,
                         sensor_bandwidth: float = SENSOR_BANDWIDTH) -> BandwidthSweep:
    """Error gain, phase lag, steady-state errors and noise gains over ``omega``.

    Parameters
    ----------
    bandwidths : array_like, optional
        Observer bandwidths [rad/s]; default 25 log-spaced from 50 to 5000.
    pattern : str
        Pole pattern (:data:`~ehss_design.model.parameters.PATTERNS`) for both observers.
    frequency, plant, intensity, sensor_bandwidth
        As in :func:`analyze_observer`.
    """
    if bandwidths is None:
        bandwidths = np.geomspace(50.0, 5000.0, 25)
    values = np.array([check_bandwidth(b) for b in np.atleast_1d(np.asarray(bandwidths, dtype=float))])
    if values.size == 0:
        raise InputError("bandwidths", bandwidths, "must not be empty")
    check_choice("pattern", pattern, PATTERNS)
    w = _check_frequency(frequency)
    gain, lag, ess, peak, h2, band = {}, {}, {}, {}, {}, {}
    for observer in OBSERVERS:
        rows = []
        for omega in values:
            g = design_gains(observer, omega, pattern)
            rows.append((error_gain(error_tf(g), w), phase_lag_deg(estimate_tf(g), w),
                         steady_state_errors(g), noise_analysis(g, plant, intensity, sensor_bandwidth)))
        gain[observer] = np.array([r[0] for r in rows])
        lag[observer] = np.array([r[1] for r in rows])
        ess[observer] = np.array([r[2] for r in rows])
        sensors = list(rows[0][3])
        peak[observer] = {k: np.array([r[3][k].peak_gain for r in rows]) for k in sensors}
        h2[observer] = {k: np.array([r[3][k].h2_norm for r in rows]) for k in sensors}
        band[observer] = {k: np.array([r[3][k].rms_band_limited for r in rows]) for k in sensors}
    return BandwidthSweep(values, pattern, w, gain, lag, ess, peak, h2, band,
                          _settings(plant, w, intensity, check_bandwidth(sensor_bandwidth, "sensor_bandwidth"),
                                    pattern=pattern))


@dataclasses.dataclass(frozen=True)
class ObserverComparison(Result):
    """The CFO against the ESO for one bandwidth and pattern (issue 3's whole analysis).

    Attributes
    ----------
    settings : dict
        Bandwidth, pattern, frequency, plant, noise settings and the modelling choices.
    cfo, eso : ObserverTracking
    claims : tuple of Claim
        The paper's claims on type, steady-state error, phase lag and noise, checked.
    sweep : BandwidthSweep or None
        Bandwidth dependence, when computed.
    """

    settings: dict
    cfo: ObserverTracking
    eso: ObserverTracking
    claims: tuple
    sweep: object = None

    def to_dict(self) -> dict:
        out = {"settings": self.settings, "cfo": self.cfo.to_dict(), "eso": self.eso.to_dict(),
               "claims": [c.to_dict() for c in self.claims]}
        if self.sweep is not None:
            out["sweep"] = self.sweep.to_dict()
        return jsonable(out)


def _fmt_errors(values) -> str:
    return "[" + ", ".join("inf" if math.isinf(v) else f"{v:.4g}" for v in values) + "]"


def _claims(cfo: ObserverTracking, eso: ObserverTracking, growth: dict) -> tuple:
    """Check the paper's claims against the analysis (printed values from :mod:`paper`)."""
    from ehss_design.studies.paper import PRINTED
    printed_cfo = PRINTED["Introduction: CFO system type"]
    printed_eso = PRINTED["Introduction: ESO system type"]
    printed_orders = PRINTED["Introduction: CFO zero steady-state error orders"]
    vanishing = PRINTED["Theorem 1: zero steady-state error when this derivative of f_u vanishes"]
    printed_ratio = PRINTED["Section 4: ESO/CFO maximum gain ratio"]
    sim_ok = {o.observer: all(c.agrees for c in o.time_domain) if o.time_domain else None for o in (cfo, eso)}

    def sim_note(o):
        v = sim_ok[o.observer]
        return "" if v is None else (" (simulation agrees)" if v else " (simulation DISAGREES)")

    derived = derive_tracking("cfo")
    loop = sp.sstr(sp.factor(sp.cancel(derived.estimate / derived.error)))
    claims = []
    claims.append(Claim(
        f"Introduction/[45]: the CFO is a Type-{'I' * int(printed_cfo)} system",
        f"E/F = {cfo.error_tf_symbolic}: {cfo.system_type} zeros at s = 0, so type {cfo.system_type}; "
        f"the equivalent loop Fhat/E = {loop} has four integrators, z1..z3 and the integral "
        "compensation dz4 = lambda L e_c of eq (9)"
        + sim_note(cfo),
        cfo.system_type == printed_cfo))
    zero_k = [k for k, e in enumerate(cfo.steady_state_error) if e == 0]
    claims.append(Claim(
        "Introduction: the CFO estimates constant, slope and acceleration disturbances with zero "
        "steady-state error",
        f"CFO steady-state errors for t^k/k!, k = 0..4: {_fmt_errors(cfo.steady_state_error)} "
        f"(zero for k = {', '.join(map(str, zero_k))})" + sim_note(cfo),
        all(cfo.steady_state_error[k] == 0 for k in printed_orders) and sim_ok["cfo"] is not False))
    claims.append(Claim(
        "Theorem 1: if the fourth derivative of f_u is zero, the CFO's steady-state estimation error is zero",
        f"zero for every k < {vanishing}: {all(cfo.steady_state_error[k] == 0 for k in range(vanishing))}; "
        f"for k = 4 it is {cfo.steady_state_error_symbolic[4]} = {cfo.steady_state_error[4]:.4g}" + sim_note(cfo),
        all(cfo.steady_state_error[k] == 0 for k in range(vanishing)) and sim_ok["cfo"] is not False))
    claims.append(Claim(
        f"Introduction/[45]: the ESO is a Type-{'I' * int(printed_eso)} tracking system, with zero "
        "steady-state error only for constant disturbances",
        f"E/F = {eso.error_tf_symbolic}: type {eso.system_type}; steady-state errors "
        f"{_fmt_errors(eso.steady_state_error)} (ramp: {eso.steady_state_error_symbolic[1]})" + sim_note(eso),
        eso.system_type == printed_eso and eso.steady_state_error[0] == 0 and eso.steady_state_error[1] > 0))
    claims.append(Claim(
        "Figs 5 and 9: the ESO estimates the disturbance with a phase lag, the CFO without",
        f"at {cfo.frequency:.6g} rad/s the estimate lags by {eso.phase_lag_deg_at_frequency:.4g} deg (ESO) "
        f"and {cfo.phase_lag_deg_at_frequency:.3g} deg (CFO); error gains |E/F| = "
        f"{eso.error_gain_at_frequency:.4g} (ESO), {cfo.error_gain_at_frequency:.3g} (CFO)",
        eso.phase_lag_deg_at_frequency > 0
        and abs(cfo.phase_lag_deg_at_frequency) < 1e-3 * eso.phase_lag_deg_at_frequency))
    ce, ee = cfo.noise["x1"], eso.noise["x1"]
    cg, eg = cfo.gains, eso.gains
    x1_ratio = f"{cg.l3 / eg.le4:.4g} (s + {cg.lam:.4g})"
    ratio = ee.peak_gain / ce.peak_gain
    raw = max(gain_values(eso.gains).values()) / max(gain_values(cfo.gains).values())
    largest = {o.observer: max(o.noise.values(), key=lambda c: c.peak_gain) for o in (cfo, eso)}
    claims.append(Claim(
        f"Section 4: the maximum gain of the ESO is {printed_ratio:g} times that of the CFO "
        "(read as noise amplification)",
        f"peak gain from x1 noise to the estimate: ESO {ee.peak_gain:.4g}, CFO {ce.peak_gain:.4g}"
        + (" (as w -> inf: the feedthrough l3)" if math.isinf(ce.peak_frequency)
           else f" (at {ce.peak_frequency:.4g} rad/s)") + ", "
        f"ratio ESO/CFO {ratio:.4g}; largest peak gains: ESO {largest['eso'].peak_gain:.4g} "
        f"({largest['eso'].sensor}), CFO {largest['cfo'].peak_gain:.4g} ({largest['cfo'].sensor}; the sensors' "
        "units differ); "
        f"largest-gain ratio max(le)/max(l) = {raw:.4g}",
        abs(ratio / printed_ratio - 1) <= 0.05))
    claims.append(Claim(
        "Introduction: raising the ESO's gains amplifies noise, the CFO achieves accuracy without "
        "that cost (implied: the ESO amplifies sensor noise more than the CFO)",
        f"x1 noise: ESO peak {ee.peak_gain:.4g}, CFO peak {ce.peak_gain:.4g}; the CFO's x1-noise transfer "
        f"function is the ESO's times {x1_ratio} here (l3 (s + lam)/le4, equal to 1 + s/lam when both "
        f"observers share the polynomial); white-noise H2: "
        f"ESO {ee.h2_norm:.4g}, CFO {ce.h2_norm:.4g} (inf: the CFO feeds x1 straight into the estimate); "
        f"band-limited RMS ({ce.sensor_bandwidth:.4g} rad/s): ESO {ee.rms_band_limited:.4g}, "
        f"CFO {ce.rms_band_limited:.4g}",
        ee.peak_gain > ce.peak_gain and ee.rms_band_limited > ce.rms_band_limited))
    if growth:
        claims.append(Claim(
            "Remark 1: a big bandwidth improves estimation but amplifies high-frequency noise",
            "doubling omega: " + "; ".join(
                f"{o.upper()} error gain x{g['error']:.4g}, x1 noise peak x{g['noise']:.4g}"
                for o, g in growth.items()),
            all(g["error"] < 1 and g["noise"] > 1 for g in growth.values())))
    return tuple(claims)


def analyze_observers(bandwidth: float = DEFAULT_BANDWIDTH, pattern: str = "paper", frequency: float = math.pi,
                      plant: PlantParameters = PlantParameters(), intensity=None,
                      sensor_bandwidth: float = SENSOR_BANDWIDTH, simulate: bool = True,
                      sweep=None) -> ObserverComparison:
    """The CFO against the ESO, both placed with ``pattern`` at ``bandwidth``.

    Parameters
    ----------
    bandwidth : float
        Observer bandwidth ``omega`` [rad/s] (Remark 1; the paper uses 450).
    pattern : str
        Pole pattern, one of :data:`~ehss_design.model.parameters.PATTERNS` (``"paper"``: eq 20).
    frequency : float
        [rad/s] for the error gain and phase lag (default pi).
    plant : PlantParameters
    intensity : float or dict, optional
        White-noise intensity per sensor (default 1).
    sensor_bandwidth : float
        [rad/s] for the band-limited noise RMS.
    simulate : bool
        Run the time-domain confirmations.
    sweep : array_like or bool, optional
        Bandwidths for :func:`bandwidth_dependence` (``True``: its default grid).

    Returns
    -------
    ObserverComparison

    Examples
    --------
    >>> result = analyze_observers(450.0, simulate=False)
    >>> result.cfo.system_type, result.eso.system_type
    (4, 1)
    """
    omega = check_bandwidth(bandwidth)
    check_choice("pattern", pattern, PATTERNS)
    w = _check_frequency(frequency)
    wc = check_bandwidth(sensor_bandwidth, "sensor_bandwidth")
    results = {o: analyze_observer(design_gains(o, omega, pattern), w, plant, intensity, wc, simulate)
               for o in OBSERVERS}
    growth = {}
    for o in OBSERVERS:
        g2 = design_gains(o, 2 * omega, pattern)
        growth[o] = {"error": error_gain(error_tf(g2), w) / results[o].error_gain_at_frequency,
                     "noise": noise_analysis(g2, plant, intensity, wc)["x1"].peak_gain
                     / results[o].noise["x1"].peak_gain}
    swept = None
    if sweep is not None and sweep is not False:
        swept = bandwidth_dependence(None if sweep is True else sweep, pattern, w, plant, intensity, wc)
    settings = _settings(plant, w, intensity, wc, bandwidth=omega, pattern=pattern, simulate=simulate)
    return ObserverComparison(settings, results["cfo"], results["eso"],
                              _claims(results["cfo"], results["eso"], growth), swept)
