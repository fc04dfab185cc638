"""The designed controller in discrete time: one sampled controller for simulation, analysis and export.

At each sample ``k`` (period ``Ts``) the controller reads the measurements
``y_k`` and the reference ``r_k`` (together ``v_k``), computes ``u_k =
sat(output(z_k, y_k, r_k))`` and holds it over the period (the valve command
really is held: every method below treats ``u`` as constant over the sample).
The methods differ in what they assume the measurements and the reference do
between two samples, and so in how the controller's linear part ``dz = A z + B
[v, u]`` (:func:`ehss_design.design.registry.linear_part`) is advanced:

* ``zoh``: ``v`` held too, ``z_{k+1} = Phi z_k + Gamma [v_k, u_k]`` with ``[Phi
  Gamma] = expm([[A, B], [0, 0]] Ts)`` (:func:`control.sample_system`'s
  ``zoh``). Exact only if the measurements stood still during the sample; a
  moving measurement is seen half a period late, which inside an observer with
  large gains is a large bias (the CFO's ``l3 Ts/2`` times the velocity: Case 2's
  mean error 250 times the continuous one at ``Ts = 1e-4`` s).
* ``foh``: ``v`` linear between ``v_k`` and ``v_{k+1}`` (first-order hold),
  exact for it: ``z_{k+1} = Phi z_k + (M0 - M1) v_k + M1 v_{k+1} + Gamma_u u_k``
  with ``M0 = int_0^Ts e^{A s} ds B_v`` and ``M1 = (1/Ts) int_0^Ts e^{A s} (Ts -
  s) ds B_v`` (one matrix exponential).
* ``tustin``: the trapezoidal rule with the current sample, ``z_{k+1} = Ad z_k
  + Bt_v (v_k + v_{k+1}) / 2 + Bt_u u_k``, ``Ad = (I - A Ts/2)^-1 (I + A Ts/2)``,
  ``Bt = (I - A Ts/2)^-1 B Ts`` (the bilinear transform of
  :func:`control.sample_system`'s ``tustin`` from ``v`` to ``z``).
* ``euler`` (the default): forward Euler, ``z_{k+1} = z_k + Ts (A z_k + B [v_k,
  u_k])`` -- also the only method for a controller whose equations are not
  linear (``z_{k+1} = z_k + Ts rates(z_k, y_k, r_k, u_k)``). Its first-order
  error is a lead, not a lag: ``(e^{s Ts} - 1)/Ts = s (1 + s Ts/2 + ...) ~ s
  e^{s Ts/2}``, so the update runs half a period ahead of the continuous
  controller, and the held command runs half a period behind (``(1 -
  e^{-s Ts})/(s Ts) ~ e^{-s Ts/2}``): the two cancel to first order, which is
  why forward Euler tracks the continuous design best of the four at the
  periods the designs use (Case 2, ``Ts = 1e-4`` s: within 1 % of the
  continuous mean error for CFO-BSMC, where ``foh`` and ``tustin``, exact or
  second-order for the measurements but not for the held command, are 1.3-1.7
  times it).

``foh`` and ``tustin`` use ``v_{k+1}``, which arrives with the sample at which
``u_{k+1}`` is computed: the update is written in predictor-corrector form,
with the stored state ``xi_k = z_k - K v_k`` (the prediction made at sample
``k - 1``) corrected by the current sample before the output,

    z_k = xi_k + K v_k,   u_k = sat(output(z_k, y_k, r_k)),
    xi_{k+1} = Ad xi_k + Bd [v_k, u_k],

with ``K = M1`` (``foh``) or ``Bt_v / 2`` (``tustin``), and ``K = 0`` for
``zoh`` and ``euler`` (``xi = z``). :attr:`DiscreteController.Bd` and
:attr:`DiscreteController.D` are those of the stored state ``xi`` (``Bd = B0 +
Ad K``, ``D = D_c + C K``), so ``xi_{k+1} = Ad xi_k + Bd w`` and ``[u_raw,
f_hat] = C xi_k + D v_k`` are the whole linear controller, as the sampled-data
check uses it; the engine, :meth:`DiscreteController.step` and the generated
code evaluate the controller's own output at the corrected ``z_k``.

With a valve limit ``u_max``, integrator states (PID's) are frozen while the
command is saturated in the direction they push (conditional integration).

The engine's sampled-controller option, the sampled-data stability check and the
exported Python and C code all run this controller, so they agree to round-off.
"""

import dataclasses
import math

import numpy as np

from ehss_design.design import registry
from ehss_design.errors import InputError
from ehss_design.model.parameters import check_choice, check_range
from ehss_design.numerics import canonical_roots
from ehss_design.results import Result, vector_fields
from ehss_design.threads import on_one_blas_thread

__all__ = ["METHODS", "DEFAULT_METHOD", "DiscreteController", "discretize", "discretize_with_gains", "windup_signs"]

#: Discretisation methods (see the module docstring for what each assumes between samples).
METHODS = ("euler", "foh", "tustin", "zoh")
#: The method that keeps the continuous design's tracking best (the module docstring says why).
DEFAULT_METHOD = "euler"
#: Inputs of ``B`` that are sampled signals (measurements and reference); the last, ``u``, is held.
_SAMPLED = 7


def _matrices(A, B, period, method):
    """``(Ad, B0, K)``: ``z_{k+1} = Ad z_k + B0 [v_k, u_k] + K v_{k+1}`` (the module docstring)."""
    import scipy.linalg

    n, m = A.shape[0], B.shape[1]
    K = np.zeros((n, _SAMPLED))
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, m)), K
    if method == "zoh":
        block = np.zeros((n + m, n + m))
        block[:n, :n] = A * period
        block[:n, n:] = B * period
        phi = scipy.linalg.expm(block)
        return phi[:n, :n], phi[:n, n:], K
    if method == "foh":
        v, held = _SAMPLED, m - _SAMPLED
        size = n + 2 * v + held
        block = np.zeros((size, size))
        block[:n, :n] = A * period
        block[:n, n:n + v] = B[:, :v] * period
        block[:n, n + 2 * v:] = B[:, v:] * period
        block[n:n + v, n + v:n + 2 * v] = np.eye(v)        # the slope (v_{k+1} - v_k) / Ts, times Ts
        phi = scipy.linalg.expm(block)
        M0, M1, Gu = phi[:n, n:n + v], phi[:n, n + v:n + 2 * v], phi[:n, n + 2 * v:]
        return phi[:n, :n], np.hstack([M0 - M1, Gu]), M1
    if method == "tustin":
        left = np.eye(n) - A * period / 2
        Bt = np.linalg.solve(left, B * period)
        K = Bt[:, :_SAMPLED] / 2
        return np.linalg.solve(left, np.eye(n) + A * period / 2), np.hstack([K, Bt[:, _SAMPLED:]]), K
    return np.eye(n) + A * period, B * period, K


def stored_state_matrices(lin, period, method) -> tuple:
    """``(Ad, Bd, C, D, K)`` of a linear controller part ``lin`` sampled at ``period`` by ``method``.

    The stored state ``xi = z - K v``: ``xi+ = Ad xi + (B0 + Ad K) w``, ``[u_raw, f_hat] = C xi + (D + C K) v``
    (:func:`_matrices` gives ``Ad, B0, K``), a causal state space for the sampled-data analyses too.
    """
    Ad, B0, K = _matrices(lin.A, lin.B, period, method)
    Bd = B0.copy()
    Bd[:, :_SAMPLED] += Ad @ K
    return Ad, Bd, lin.C, lin.D + lin.C @ K, K


def windup_signs(controller, linear) -> np.ndarray:
    """Per state: the sign of ``du/dz_i`` for integrator states (anti-windup), 0 for the others.

    From the linear part when there is one; +1 (the integrator raises ``u``) otherwise.
    """
    controller = registry.get(controller)
    signs = np.zeros(len(controller.states))
    for name in controller.integrators:
        i = controller.states.index(name)
        signs[i] = np.sign(linear.C[0, i]) if linear is not None else 1.0
    return signs


@dataclasses.dataclass(frozen=True, eq=False)
class DiscreteController(Result):
    """A registered controller discretised at ``sample_period``.

    Attributes
    ----------
    controller : str
    method : {"euler", "foh", "tustin", "zoh"}
    sample_period : float
        ``Ts`` [s].
    gains : dict
    model : dict
        ``R1``, ``R2`` the controller knows.
    u_max : float
        Valve command limit [V] (``inf``: none).
    linear : bool
        The equations are linear (``Ad``, ``Bd``, ``C``, ``D`` exist).
    Ad, Bd : numpy.ndarray or None
        ``xi+ = Ad xi + Bd w`` of the stored state ``xi``, ``w = [x1, x2, x3, x_d,
        dx_d, ddx_d, dddx_d, u]``.
    C, D : numpy.ndarray or None
        ``[u_raw, f_hat] = C xi + D v``, ``v = [x1, x2, x3, x_d, dx_d, ddx_d, dddx_d]``.
    correction : numpy.ndarray or None
        ``K``: the controller's state at the sample is ``z = xi + K v`` (zero
        for ``zoh`` and ``euler``; the module docstring).
    continuous_poles : numpy.ndarray of complex
        Eigenvalues of the controller's own dynamics ``A`` [1/s] (the observer poles for CFO/ESO).
    discrete_poles : numpy.ndarray of complex
        Eigenvalues of ``Ad``.
    exact_poles : numpy.ndarray of complex
        ``exp(p Ts)`` of :attr:`continuous_poles`: where exact sampling puts them.
    pole_error : float
        Largest ``|discrete - exact|`` over matched poles (0 for ``zoh``).
    windup : numpy.ndarray
        :func:`windup_signs`.
    operations : dict
        Multiplications and additions per sample of the state update and the
        output (from the matrices' non-zero entries; the output's from the
        traced expressions for non-linear controllers).
    """

    controller: str
    method: str
    sample_period: float
    gains: dict
    model: dict
    u_max: float
    linear: bool
    Ad: object
    Bd: object
    C: object
    D: object
    continuous_poles: np.ndarray
    discrete_poles: np.ndarray
    exact_poles: np.ndarray
    pole_error: float
    windup: object
    operations: dict
    correction: object = None

    def __post_init__(self):
        vector_fields(self, "continuous_poles", "discrete_poles", "exact_poles")

    # -- running ---------------------------------------------------------------------------

    def initial_state(self, y, r) -> np.ndarray:
        """The stored state ``xi_0`` for the first measurement and reference.

        Such that the corrected state ``xi_0 + K v_0`` is the controller's own initial state.
        """
        c = registry.get(self.controller)
        g = c.gains_type(*self.gains.values())
        z0 = np.array(c.initial_values(registry.Measurement(*y), registry.Reference(*r), g,
                                       registry.NominalModel(self.model["R1"], self.model["R2"])), dtype=float)
        return z0 - self._correction(y, r)

    def _correction(self, y, r) -> np.ndarray:
        if self.correction is None or not len(self.correction):
            return np.zeros(len(registry.get(self.controller).states))
        return self.correction @ np.concatenate([np.asarray(y, dtype=float), np.asarray(r, dtype=float)])

    def corrected(self, xi, y, r) -> np.ndarray:
        """The controller's state ``z = xi + K v`` at the sample, from the stored ``xi``."""
        return np.asarray(xi, dtype=float) + self._correction(y, r)

    def output(self, z, y, r) -> tuple:
        """``(u_raw, f_hat)`` at stored state ``z`` (``xi``), measurements ``y`` and reference ``r``."""
        c = registry.get(self.controller)
        g = c.gains_type(*self.gains.values())
        m = registry.NominalModel(self.model["R1"], self.model["R2"])
        u, f_hat = c.output(tuple(self.corrected(z, y, r)), registry.Measurement(*y), registry.Reference(*r), g, m)
        return float(u), float(f_hat)

    def step(self, z, y, r) -> tuple:
        """One sample from the stored state ``z``: ``(u, u_raw, f_hat, z_next)`` with saturation and anti-windup."""
        u_raw, f_hat = self.output(z, y, r)
        u = _saturate(u_raw, self.u_max)
        z = np.asarray(z, dtype=float)
        if self.linear:
            w = np.concatenate([np.asarray(y, dtype=float), np.asarray(r, dtype=float), [u]])
            z_next = self.Ad @ z + self.Bd @ w
        else:
            c = registry.get(self.controller)
            g = c.gains_type(*self.gains.values())
            m = registry.NominalModel(self.model["R1"], self.model["R2"])
            dz = np.array(c.rates(tuple(z), registry.Measurement(*y), registry.Reference(*r), u, g, m), dtype=float)
            z_next = z + self.sample_period * dz
        if u != u_raw:
            frozen = self.windup * (u_raw - u) * (z_next - z) > 0
            z_next = np.where(frozen, z, z_next)
        return u, u_raw, f_hat, z_next

    # -- python-control --------------------------------------------------------------------

    def statespace(self):
        """The linear part as a discrete :class:`control.StateSpace` (``dt = Ts``).

        Inputs ``x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, u`` (the held command last,
        fed back in a loop), states the controller's, outputs ``u_raw, f_hat``
        (``u_raw = C z + D v`` does not depend on the command input).
        """
        import control

        if not self.linear:
            raise InputError("controller", self.controller, "has no linear part (its equations are not linear)")
        c = registry.get(self.controller)
        D = np.hstack([self.D, np.zeros((2, 1))])
        return control.ss(self.Ad, self.Bd, self.C, D, self.sample_period,
                          inputs=list(registry.MEASUREMENTS + registry.REFERENCES) + ["u"],
                          outputs=["u_raw", "f_hat"], states=list(c.states), name=f"{self.controller}_discrete")

    def iosystem(self, name=None):
        """The controller as a discrete :class:`control.NonlinearIOSystem` (``dt = Ts``).

        Inputs ``x1, x2, x3, x_d, dx_d, ddx_d, dddx_d``; outputs ``u`` (saturated)
        and ``f_hat``; states the controller's. Connects to a discrete plant
        with :func:`control.interconnect` and runs with
        :func:`control.input_output_response`.
        """
        import control

        c = registry.get(self.controller)

        def updfcn(t, z, w, params):
            return self.step(z, w[:3], w[3:7])[3]

        def outfcn(t, z, w, params):
            u, _, f_hat, _ = self.step(z, w[:3], w[3:7])
            return np.array([u, f_hat])

        return control.nlsys(updfcn, outfcn, inputs=list(registry.MEASUREMENTS + registry.REFERENCES),
                             outputs=["u", "f_hat"], states=list(c.states) or 0, dt=self.sample_period,
                             name=name or f"{self.controller}_controller")


def _saturate(u, u_max):
    if math.isfinite(u_max) and u_max > 0:
        return min(max(u, -u_max), u_max)
    return u


def _operations(Ad, Bd, C, D) -> dict:
    update_mul = int(np.count_nonzero(Ad) + np.count_nonzero(Bd))
    out_mul = int(np.count_nonzero(C[0]) + np.count_nonzero(D[0]))
    rows = [np.count_nonzero(np.hstack([Ad[i], Bd[i]])) for i in range(Ad.shape[0])]
    update_add = int(sum(max(r - 1, 0) for r in rows))
    out_add = max(out_mul - 1, 0)
    return {"state_update": {"multiplications": update_mul, "additions": update_add},
            "output": {"multiplications": out_mul, "additions": out_add},
            "total": update_mul + update_add + out_mul + out_add + 2}   # + the saturation's two comparisons


@on_one_blas_thread
def discretize(design, *args, **kwargs) -> DiscreteController:
    """Discretise ``controller`` of ``design`` at ``sample_period``: its gains, its nominal model.

    ``discretize(design, controller, sample_period, method=DEFAULT_METHOD, *, gains=None, u_max=inf)``.

    Parameters
    ----------
    design : Design
    controller : str or Controller
    sample_period : float
        ``Ts`` [s], > 0.
    method : {"euler", "foh", "tustin", "zoh"}
        Default :data:`DEFAULT_METHOD`.
    gains : ControllerGains or mapping, optional
        Default ``design.gains(controller)``.
    u_max : float
        Valve command limit [V] (``inf``: none).

    Returns
    -------
    DiscreteController

    Notes
    -----
    The form ``discretize(controller, gains, model, sample_period, ...)`` of version 0.2 still
    works, with a :class:`DeprecationWarning`; it is :func:`discretize_with_gains`.
    """
    if not (hasattr(design, "gains") and hasattr(design, "tables")):
        import warnings

        warnings.warn("discretize(controller, gains, model, sample_period, ...) is deprecated: use "
                      "discretize(design, controller, sample_period, method, gains=..., u_max=...) or "
                      "discretize_with_gains(controller, gains, model, sample_period, ...)",
                      DeprecationWarning, stacklevel=2)
        return discretize_with_gains(design, *args, **kwargs)
    return _discretize_design(design, *args, **kwargs)


def _discretize_design(design, controller, sample_period, method: str = DEFAULT_METHOD, *, gains=None,
                       u_max: float = math.inf) -> DiscreteController:
    gains = design.gains(controller) if gains is None else gains
    return discretize_with_gains(controller, gains, design.nominal_model, sample_period, method, u_max)


def discretize_with_gains(controller, gains, model, sample_period, method: str = DEFAULT_METHOD, u_max: float = math.inf
                          ) -> DiscreteController:
    """Discretise a registered controller with ``gains`` and nominal ``model`` at ``sample_period``.

    The form of :func:`discretize` for callers that hold gains and a nominal model but no
    :class:`~ehss_design.design.Design` (the engine, the sampled-data check).

    Parameters
    ----------
    controller : str or Controller
    gains : ControllerGains or mapping
    model : NominalModel or (R1, R2)
    sample_period : float
        ``Ts`` [s], > 0.
    method : {"euler", "foh", "tustin", "zoh"}
        What the controller assumes between samples (the module docstring); ``euler`` tracks best.
    u_max : float
        Valve command limit [V] (``inf``: none).

    Returns
    -------
    DiscreteController
    """
    controller = registry.get(controller)
    period = check_range("sample_period", sample_period, 0.0, 1.0, unit="s")
    check_choice("method", method, METHODS)
    limit = check_range("u_max", u_max, 0.0, math.inf, unit="V")
    values = gains.values if isinstance(gains, registry.ControllerGains) else dict(gains)
    model = registry.NominalModel(*model)
    try:
        lin = registry.linear_part(controller.name, values, model)
    except registry.NotLinear:
        lin = None
        if method != "euler":
            raise InputError("method", method, f"controller {controller.name} is not linear: only euler applies")
    if lin is not None:
        Ad, Bd, C, D, K = stored_state_matrices(lin, period, method)
        continuous = canonical_roots(np.linalg.eigvals(lin.A)) if lin.A.size else np.zeros(0)
        discrete = canonical_roots(np.linalg.eigvals(Ad)) if Ad.size else np.zeros(0)
        exact = np.exp(continuous * period)
        error = _matched_error(discrete, exact)
        ops = _operations(Ad, Bd, C, D)
    else:
        Ad = Bd = C = D = K = None
        continuous, discrete, exact, error = np.zeros(0), np.zeros(0), np.zeros(0), math.nan
        ops = {"state_update": None, "output": None, "total": None}
    return DiscreteController(
        controller=controller.name, method=method, sample_period=period, gains=dict(values),
        model={"R1": float(model.R1), "R2": float(model.R2)}, u_max=limit, linear=lin is not None,
        Ad=Ad, Bd=Bd, C=C, D=D,
        continuous_poles=[complex(z) for z in continuous], discrete_poles=[complex(z) for z in discrete],
        exact_poles=[complex(z) for z in canonical_roots(exact)],
        pole_error=float(error), windup=windup_signs(controller, lin), operations=ops, correction=K)


def _matched_error(a, b) -> float:
    if len(a) == 0:
        return 0.0
    import scipy.optimize

    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    return float(cost[rows, cols].max())
