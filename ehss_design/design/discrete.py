"""The designed controller in discrete time: one sampled controller for simulation, analysis and export.

At each sample ``k`` (period ``Ts``) the controller reads the measurements
``y_k`` and the reference ``r_k``, computes ``u_k = sat(output(z_k, y_k, r_k))``
and holds it; its state advances with the inputs held over the period:

    z_{k+1} = Ad z_k + Bd [y_k, r_k, u_k]

where ``(Ad, Bd)`` discretise the controller's linear part ``dz = A z + B w``
(:func:`ehss_design.design.registry.linear_part`) by one of three methods:

* ``zoh``: exact for inputs held over the period, ``[Ad Bd] = expm([[A, B], [0, 0]] Ts)``
  (what :func:`control.sample_system` computes with ``method="zoh"``);
* ``tustin``: the bilinear rule with the state keeping its meaning,
  ``Ad = (I - A Ts/2)^-1 (I + A Ts/2)``, ``Bd = (I - A Ts/2)^-1 B Ts``
  (its poles are those of ``control.sample_system(..., method="tustin")``);
* ``euler``: forward Euler, ``Ad = I + A Ts``, ``Bd = B Ts`` (also the only
  method for a controller whose equations are not linear:
  ``z_{k+1} = z_k + Ts rates(z_k, y_k, r_k, u_k)``).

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
from ehss_design.results import Result
from ehss_design.threads import on_one_blas_thread

__all__ = ["METHODS", "DiscreteController", "discretize", "discretize_with_gains", "windup_signs"]

#: Discretisation methods.
METHODS = ("zoh", "tustin", "euler")


def _matrices(A, B, period, method):
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, B.shape[1]))
    if method == "zoh":
        import scipy.linalg

        m = B.shape[1]
        block = np.zeros((n + m, n + m))
        block[:n, :n] = A * period
        block[:n, n:] = B * period
        phi = scipy.linalg.expm(block)
        return phi[:n, :n], phi[:n, n:]
    if method == "tustin":
        left = np.eye(n) - A * period / 2
        return np.linalg.solve(left, np.eye(n) + A * period / 2), np.linalg.solve(left, B * period)
    return np.eye(n) + A * period, B * period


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


@dataclasses.dataclass(frozen=True)
class DiscreteController(Result):
    """A registered controller discretised at ``sample_period``.

    Attributes
    ----------
    controller : str
    method : {"zoh", "tustin", "euler"}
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
        ``z+ = Ad z + Bd w``, ``w = [x1, x2, x3, xd, dxd, ddxd, dddxd, u]``.
    C, D : numpy.ndarray or None
        ``[u_raw, f_hat] = C z + D v``, ``v = [x1, x2, x3, xd, dxd, ddxd, dddxd]``.
    continuous_poles : list of complex
        Eigenvalues of the controller's own dynamics ``A`` [1/s] (the observer poles for CFO/ESO).
    discrete_poles : list of complex
        Eigenvalues of ``Ad``.
    exact_poles : list of complex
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
    continuous_poles: list
    discrete_poles: list
    exact_poles: list
    pole_error: float
    windup: object
    operations: dict

    # -- running ---------------------------------------------------------------------------

    def initial_state(self, y, r) -> np.ndarray:
        """The controller's initial state for the first measurement and reference."""
        c = registry.get(self.controller)
        g = c.gains_type(*self.gains.values())
        return np.array(c.initial_values(registry.Measurement(*y), registry.Reference(*r), g,
                                        registry.NominalModel(self.model["R1"], self.model["R2"])), dtype=float)

    def output(self, z, y, r) -> tuple:
        """``(u_raw, f_hat)`` at state ``z``, measurements ``y`` and reference ``r``."""
        c = registry.get(self.controller)
        g = c.gains_type(*self.gains.values())
        m = registry.NominalModel(self.model["R1"], self.model["R2"])
        u, f_hat = c.output(tuple(z), registry.Measurement(*y), registry.Reference(*r), g, m)
        return float(u), float(f_hat)

    def step(self, z, y, r) -> tuple:
        """One sample: ``(u, u_raw, f_hat, z_next)`` with saturation and anti-windup."""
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

        Inputs ``x1, x2, x3, xd, dxd, ddxd, dddxd, u`` (the held command last,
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

        Inputs ``x1, x2, x3, xd, dxd, ddxd, dddxd``; outputs ``u`` (saturated)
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

    ``discretize(design, controller, sample_period, method="zoh", *, gains=None, u_max=inf)``.

    Parameters
    ----------
    design : Design
    controller : str or Controller
    sample_period : float
        ``Ts`` [s], > 0.
    method : {"zoh", "tustin", "euler"}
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


def _discretize_design(design, controller, sample_period, method: str = "zoh", *, gains=None,
                       u_max: float = math.inf) -> DiscreteController:
    gains = design.gains(controller) if gains is None else gains
    return discretize_with_gains(controller, gains, design.nominal_model, sample_period, method, u_max)


def discretize_with_gains(controller, gains, model, sample_period, method: str = "zoh", u_max: float = math.inf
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
    method : {"zoh", "tustin", "euler"}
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
        Ad, Bd = _matrices(lin.A, lin.B, period, method)
        continuous = canonical_roots(np.linalg.eigvals(lin.A)) if lin.A.size else np.zeros(0)
        discrete = canonical_roots(np.linalg.eigvals(Ad)) if Ad.size else np.zeros(0)
        exact = np.exp(continuous * period)
        error = _matched_error(discrete, exact)
        ops = _operations(Ad, Bd, lin.C, lin.D)
        C, D = lin.C, lin.D
    else:
        Ad = Bd = C = D = None
        continuous, discrete, exact, error = np.zeros(0), np.zeros(0), np.zeros(0), math.nan
        ops = {"state_update": None, "output": None, "total": None}
    return DiscreteController(
        controller=controller.name, method=method, sample_period=period, gains=dict(values),
        model={"R1": float(model.R1), "R2": float(model.R2)}, u_max=limit, linear=lin is not None,
        Ad=Ad, Bd=Bd, C=C, D=D,
        continuous_poles=[complex(z) for z in continuous], discrete_poles=[complex(z) for z in discrete],
        exact_poles=[complex(z) for z in canonical_roots(exact)],
        pole_error=float(error), windup=windup_signs(controller, lin), operations=ops)


def _matched_error(a, b) -> float:
    if len(a) == 0:
        return 0.0
    import scipy.optimize

    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    return float(cost[rows, cols].max())
