"""Actuator (plant) models, each defined once: the paper's lumped model and a two-chamber servo actuator.

The controllers are *designed* on the paper's jerk form (eqs 4-5) with the
nominal ``R1, R2``; they are *verified* on the design's actuator model, picked
by the design file's ``[actuator] model``. A :class:`PlantModel` is one
complete definition -- states with units, parameters with units and ranges, the
right-hand side, the outputs -- and everything else is generated from it, as
for the controllers of :mod:`ehss_design.design.registry`:

* the compiled engine kernel (:mod:`ehss_design.simulation.actuator_kernels`);
* the tight-tolerance scipy reference (:mod:`ehss_design.simulation.actuator_reference`);
* the python-control ``NonlinearIOSystem`` (:func:`ehss_design.design.loops.actuator_system`);
* the exact linearisation (:func:`linearize`, sympy Jacobians of the traced equations)
  and the sympy equations of the documentation (:func:`symbolic_equations`).

The equations
-------------
``derivatives(x, u, f_d, delta, p) -> dx`` and ``outputs(x, f_d, p) ->
(x1, x2, x3, P_L, x3_pressures)`` take the state tuple ``x`` (in
:attr:`PlantModel.states` order), the valve command ``u`` [V], the external
load force ``f_d`` [N], the paper's relative perturbation ``delta`` [-]
(Section 4) and the parameter namedtuple ``p``; ``acceleration_rate(x, dx,
f_d, df_d, p)`` is the jerk ``dx3/dt`` [m/s^3] (the true lumped disturbance
``f_u`` of the records is computed from it). The outputs are the position
[m], the velocity [m/s], the true acceleration [m/s^2], the load pressure
``P_L`` [Pa] (``P1 - (A2/A1) P2`` for two chambers) and the acceleration as
reconstructed from the pressures, ``(A1 P1 - A2 P2 - friction - modelled
loads) / m`` (without the unknown external ``f_d``), for a design whose
``[sensors] acceleration = "pressures"``. They use arithmetic, ``abs`` and
:mod:`math` only, without branches on their arguments, so numba compiles
them and sympy traces them.

Registering
-----------
``register(PlantModel(...))`` adds a model (``replace=True`` to redefine one);
a design picks it by name with ``[actuator] model = "NAME"`` and gives its
parameters in ``[actuator] parameters = {...}`` (checked against the ranges of
the definition). The built-in models read the dedicated tables ``[valve]``,
``[cylinder]``, ``[friction]``, ``[load]`` and ``[plant]``.
"""

import collections
import dataclasses
import functools
import math
import types
from typing import Callable

from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.parameters import PlantParameters, check_range
from ehss_design.model.schema import Key, Table
from ehss_design.model.sensors import ACCELERATION_SOURCES, VELOCITY_SOURCES, sensor_filter

__all__ = [
    "State", "Parameter", "PlantModel", "Actuator", "register", "unregister", "get", "names", "models",
    "actuator_of", "linearize", "LinearModel", "symbolic_equations", "TABLES", "GRAVITY",
    "ACCELERATION_SOURCES", "orifice_coefficient", "models_reference", "PADE_ORDER", "pade_state_space",
]

#: Standard gravity [m/s^2].
GRAVITY = 9.80665
#: A spool limit of "none" in the kernels' parameter tuples [V] (finite, so the clip stays arithmetic).
_NO_LIMIT = 1e30


@dataclasses.dataclass(frozen=True)
class State:
    """One state of a plant model: name, SI unit and meaning."""

    name: str
    unit: str
    doc: str


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter of a plant model: name, SI unit, meaning and admissible range ``[low, high]``."""

    name: str
    unit: str
    doc: str
    low: float = 0.0
    high: float = 1e30

    def check(self, field: str, value) -> float:
        """``value`` as a float in ``[low, high]``; an InputError names ``field``."""
        return check_range(field, value, self.low, self.high, low_inclusive=True, unit=self.unit)


@dataclasses.dataclass(frozen=True, eq=False)
class PlantModel:
    """One actuator model: states, parameters, right-hand side, outputs (see the module docstring).

    Parameters
    ----------
    name : str
        Registry key (``[actuator] model``).
    label, description : str
        Display name and one line for listings and the docs.
    states : tuple of State
        The first two are always the position ``x_p`` [m] and the velocity ``v`` [m/s].
    parameters : tuple of Parameter
        In the order of the namedtuple ``p`` the equations receive.
    derivatives, outputs, acceleration_rate : callable
        The equations (module docstring).
    initial_state : callable
        ``initial_state(f_d, p) -> x0``: at rest at ``x_p = 0`` under the load ``f_d`` [N].
    parameter_values : callable, optional
        ``parameter_values(tables) -> {name: value}`` from a design's complete
        tables; default: ``[actuator] parameters``.
    validate : callable, optional
        ``validate(p, tables)``: raises :class:`InputError` for a parameter set
        the model cannot hold (e.g. a chamber volume <= 0 in the stroke).
    equations : str
        The equations in words and symbols, for the docs.
    """

    name: str
    label: str
    description: str
    states: tuple
    parameters: tuple
    derivatives: Callable
    outputs: Callable
    acceleration_rate: Callable
    initial_state: Callable
    parameter_values: Callable = None
    validate: Callable = None
    equations: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise InputError("plant model name", self.name, "must be an identifier")
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "parameters", tuple(self.parameters))
        if len(self.states) < 2 or [s.name for s in self.states[:2]] != ["x_p", "v"]:
            raise InputError(f"plant model {self.name}.states", [s.name for s in self.states],
                             "must start with x_p and v")

    @functools.cached_property
    def parameters_type(self):
        """The namedtuple of the parameters the equations receive as ``p``."""
        return collections.namedtuple(f"{self.name.title().replace('_', '')}Parameters",
                                      [q.name for q in self.parameters])

    @property
    def state_names(self) -> tuple:
        """Names of :attr:`states`."""
        return tuple(s.name for s in self.states)

    def bind(self, values: dict, source: str = "actuator.parameters") -> "Actuator":
        """The model with numeric parameters (checked against their ranges and :attr:`validate`)."""
        known = [q.name for q in self.parameters]
        for key in values:
            if key not in known:
                raise InputError(f"{source}.{key}", values[key], f"unknown parameter of model {self.name} "
                                 f"(known: {', '.join(known)})")
        checked = []
        for q in self.parameters:
            if q.name not in values:
                raise InputError(f"{source}.{q.name}", None, f"missing ({q.doc}, {q.unit})")
            checked.append(q.check(f"{source}.{q.name}", values[q.name]))
        return Actuator(self, self.parameters_type(*checked))


@dataclasses.dataclass(frozen=True)
class Actuator:
    """A plant model with its numeric parameters (what a design verifies its controllers on)."""

    model: PlantModel
    parameters: tuple
    sensors: dict = dataclasses.field(default_factory=lambda: dict(SENSORS_DEFAULT))
    transport_delay: float = 0.0

    @property
    def name(self) -> str:
        """The model's registry name."""
        return self.model.name

    @property
    def is_paper(self) -> bool:
        """True for the paper's lumped model (eqs 1-3), which the engine runs with its own kernels."""
        return self.model.name == "paper"

    @property
    def acceleration_from_pressures(self) -> bool:
        """``[sensors] acceleration = "pressures"``."""
        return self.sensors.get("acceleration", "measured") == "pressures"

    def initial_state(self, f_d: float = 0.0) -> tuple:
        """The state at rest at ``x_p = 0`` under the load ``f_d`` [N]."""
        return tuple(float(v) for v in self.model.initial_state(float(f_d), self.parameters))

    @functools.cached_property
    def sensor_filter(self):
        """The :class:`~ehss_design.model.sensors.SensorFilter` of :attr:`sensors` (no states: exact sensors)."""
        return sensor_filter(self.sensors)

    @property
    def loop_state_names(self) -> tuple:
        """The plant states of the loop's state spaces: the model's, the sensors' filter states, then the
        :data:`PADE_ORDER` states of the transport delay's Pade approximant (none without a delay)."""
        delay = tuple(f"delay_{i + 1}" for i in range(PADE_ORDER)) if self.transport_delay > 0.0 else ()
        return self.model.state_names + self.sensor_filter.states + delay

    def delay_state_space(self) -> tuple:
        """``(A, B, C, D)`` of the (:data:`PADE_ORDER`, :data:`PADE_ORDER`) Pade approximant of
        ``e^{-s tau_d}`` (:func:`pade_state_space`); None without a transport delay."""
        return pade_state_space(self.transport_delay) if self.transport_delay > 0.0 else None

    def raw_measurements(self, x, f_d=0.0) -> tuple:
        """``m = (m1, m2, m3)`` at the model state ``x``: position, velocity, acceleration source (no noise)."""
        out = self.outputs(x, f_d)
        return out[0], out[1], out[4] if self.acceleration_from_pressures else out[2]

    def loop_initial_state(self, f_d: float = 0.0) -> tuple:
        """:attr:`loop_state_names` at rest under ``f_d`` [N]: the model's rest state and the filters' at rest."""
        x = self.initial_state(f_d)
        delay = (0.0,) * PADE_ORDER if self.transport_delay > 0.0 else ()     # the valve centred before t = 0
        return x + tuple(float(v) for v in self.sensor_filter.rest_state(self.raw_measurements(x, f_d))) + delay

    def measurements_at_rest(self, f_d: float = 0.0) -> tuple:
        """``y = (x1, x2, x3)`` the controller reads at rest under ``f_d`` [N] (through the sensor filter)."""
        import numpy as np

        x = self.loop_initial_state(f_d)
        n = len(self.model.states)
        f = self.sensor_filter
        m = np.array(self.raw_measurements(x[:n], f_d))
        return tuple(float(v) for v in f.C @ np.array(x[n:n + f.n_states]) + f.D @ m)

    def derivatives(self, x, u, f_d=0.0, delta=0.0) -> tuple:
        """The model's state rates at ``x`` for command ``u`` [V], load ``f_d`` [N], perturbation ``delta``."""
        return self.model.derivatives(tuple(float(v) for v in x), float(u), float(f_d), float(delta),
                                      self.parameters)

    def outputs(self, x, f_d=0.0) -> tuple:
        """``(x1, x2, x3, P_L, x3_pressures)`` at ``x`` under ``f_d`` [N]."""
        return self.model.outputs(tuple(float(v) for v in x), float(f_d), self.parameters)

    def measured_acceleration(self, x, f_d=0.0) -> float:
        """The acceleration source's signal (true, or reconstructed from the pressures), before the sensor filter."""
        return self.raw_measurements(x, f_d)[2]

    def to_dict(self) -> dict:
        """Model, label, states, parameters and sensors, JSON-safe."""
        return {"model": self.model.name, "label": self.model.label, "states": list(self.model.state_names),
                "parameters": dict(self.parameters._asdict()), "sensors": dict(self.sensors),
                "sensor_states": list(self.sensor_filter.states), "transport_delay": self.transport_delay}


#: Order of the Pade approximant of the valve's transport delay in the continuous state spaces (closed-loop poles,
#: disk margins, the operating envelope's continuous loops); the continuous margins use the exact delay, and the
#: sampled-data analyses its exact discretisation (:mod:`ehss_design.analysis.sampled`).
PADE_ORDER = 3


def pade_state_space(delay: float, order: int = PADE_ORDER) -> tuple:
    """``(A, B, C, D)`` of the ``(order, order)`` Pade approximant of ``e^{-s delay}``.

    ``P(s) = sum_k (-1)^k c_k (s delay)^k / sum_k c_k (s delay)^k`` with
    ``c_k = (2n - k)! n! / ((2n)! k! (n - k)!)``: an all-pass (``|P(jw)| = 1``)
    whose phase matches ``-w delay`` to order ``(w delay)^(2n+1)``; realised by
    :func:`scipy.signal.tf2ss`.
    """
    import numpy as np
    import scipy.signal

    n = int(order)
    c = [math.factorial(2 * n - k) * math.factorial(n) / (math.factorial(2 * n) * math.factorial(k)
                                                          * math.factorial(n - k)) for k in range(n + 1)]
    num = [(-1) ** k * c[k] * delay ** k for k in range(n, -1, -1)]
    den = [c[k] * delay ** k for k in range(n, -1, -1)]
    A, B, C, D = scipy.signal.tf2ss(num, den)
    return (np.asarray(A, float), np.asarray(B, float).reshape(n, 1), np.asarray(C, float).reshape(1, n),
            np.asarray(D, float).reshape(1, 1))


# ----------------------------------------------------------------------------- the registry

_REGISTRY: dict = {}


def register(model: PlantModel, *, replace: bool = False) -> PlantModel:
    """Add ``model`` to the registry (and return it); a taken name is an error unless ``replace``."""
    if not isinstance(model, PlantModel):
        raise InputError("plant model", model, "must be a PlantModel")
    if model.name in _REGISTRY and not replace:
        raise InputError("plant model", model.name, "is already registered (replace=True to redefine it)")
    _check_shapes(model)
    _REGISTRY[model.name] = model
    symbolic_equations.cache_clear()
    _jacobian_functions.cache_clear()
    return model


def unregister(name: str) -> None:
    """Remove plant model ``name`` (unknown names are ignored)."""
    _REGISTRY.pop(name, None)
    symbolic_equations.cache_clear()
    _jacobian_functions.cache_clear()


def get(name) -> PlantModel:
    """The registered model ``name``; an :class:`InputError` lists the known ones."""
    if isinstance(name, PlantModel):
        return name
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise InputError("actuator.model", name, f"must be one of {', '.join(names())}") from None


def models() -> tuple:
    """Every registered plant model, by name."""
    return tuple(_REGISTRY[n] for n in sorted(_REGISTRY))


def names() -> tuple:
    """Names of :func:`models`."""
    return tuple(sorted(_REGISTRY))


def _check_shapes(model: PlantModel) -> None:
    p = model.parameters_type(*(max(q.low, 1.0) if q.high >= 1.0 else q.low for q in model.parameters))
    try:
        x0 = tuple(model.initial_state(0.0, p))
        dx = tuple(model.derivatives(x0, 0.0, 0.0, 0.0, p))
        out = tuple(model.outputs(x0, 0.0, p))
        model.acceleration_rate(x0, dx, 0.0, 0.0, p)
    except Exception as exc:  # a user's definition: say which one and why
        raise InputError(f"plant model {model.name}", type(exc).__name__,
                         f"its equations fail on unit parameters ({exc})") from None
    n = len(model.states)
    for what, value, size in (("initial_state", x0, n), ("derivatives", dx, n), ("outputs", out, 5)):
        if len(value) != size:
            raise InputError(f"plant model {model.name}.{what}", value, f"must return {size} values")


# ----------------------------------------------------------------------------- shared pieces

def _clip(x, limit):
    """``x`` clipped to ``[-limit, limit]`` (``Min``/``Max`` when traced by sympy)."""
    return min(max(x, -limit), limit)


def _positive_part(x):
    """``max(x, 0)`` (``Max`` when traced by sympy)."""
    return max(x, 0.0)


def _sympy_clip(x, limit):
    import sympy as sp

    return sp.Min(sp.Max(x, -limit), limit)


def _sympy_positive_part(x):
    import sympy as sp

    return sp.Max(x, 0)


def _sympy_valve_flow(u, P_L, k_t, P_s):
    """Eq (3) for sympy: ``k_t u sqrt(max(P_s - P_L sign u, 0))`` (:func:`ehss_design.model.plant.valve_flow` branches)."""
    import sympy as sp

    return k_t * u * sp.sqrt(sp.Max(P_s - P_L * sp.sign(u), 0))


def _friction(v, p):
    """Friction force [N]: viscous ``B v`` plus Coulomb and Stribeck, smoothed by ``tanh(v / v_eps)``.

    ``F = B v + (F_c + F_s exp(-(v/v_s)^2)) tanh(v / v_eps)``. The smoothing
    velocity ``v_eps`` replaces the sign function by a slope
    ``(F_c + F_s)/v_eps`` at rest; RK4 integrates it accurately while that
    slope divided by the mass, times the step, stays well inside RK4's
    stability interval (checked before a simulation: ``h (F_c + F_s)/(m
    v_eps) <= 1``).
    """
    return p.B * v + (p.F_c + p.F_s * math.exp(-(v / p.v_s) ** 2)) * math.tanh(v / p.v_eps)


def _friction_slope(v, p):
    """``dF/dv`` of :func:`_friction` [N s/m]."""
    th = math.tanh(v / p.v_eps)
    stribeck = p.F_s * math.exp(-(v / p.v_s) ** 2)
    return (p.B + (p.F_c + stribeck) * (1.0 - th * th) / p.v_eps
            - 2.0 * v / (p.v_s * p.v_s) * stribeck * th)


def orifice_coefficient(k_t: float) -> float:
    """Per-orifice flow coefficient ``sqrt(2) k_t`` [m^3/(s V Pa^0.5)] of the two-chamber model.

    A symmetric cylinder at mid-stroke with matched orifices, no tank pressure
    and no external leakage has ``P1 + P2 = P_s`` at rest and in motion, so
    ``P_s - P1 = P2 = (P_s - P_L)/2`` with ``P_L = P1 - P2``, and each orifice
    passes ``sqrt(2) k_t u sqrt((P_s - P_L)/2) = k_t u sqrt(P_s - P_L)``: eq 3.
    """
    return math.sqrt(2.0) * k_t


# ----------------------------------------------------------------------------- the paper's lumped model

def _paper_derivatives(x, u, f_d, delta, p):
    """Eqs (1)-(3) (:func:`ehss_design.model.plant.plant_derivatives`) with the paper's perturbation."""
    return plant_equations.plant_derivatives(x[0], x[1], x[2], u, f_d, delta, p.m, p.A, p.B, p.beta_e, p.V_t,
                                             p.C_t, p.k_t, p.P_s, p.R1)


def _paper_outputs(x, f_d, p):
    x3 = plant_equations.plant_acceleration(x[1], x[2], f_d, p.m, p.A, p.B)
    return x[0], x[1], x3, x[2], plant_equations.plant_acceleration(x[1], x[2], 0.0, p.m, p.A, p.B)


def _paper_acceleration_rate(x, dx, f_d, df_d, p):
    return plant_equations.plant_acceleration(dx[1], dx[2], df_d, p.m, p.A, p.B)


def _paper_initial(f_d, p):
    return 0.0, 0.0, plant_equations.load_pressure_at_rest(f_d, p.A)


def _paper_values(tables) -> dict:
    from ehss_design.model.jerk_form import jerk_coefficients

    plant = PlantParameters(**tables["plant"])
    values = {q.name: getattr(plant, q.name) for q in PAPER.parameters if q.name != "R1"}
    values["R1"] = jerk_coefficients(plant).R1
    return values


def _plant_parameter(name):
    f = next(d for d in PlantParameters.describe() if d["name"] == name)
    return Parameter(name, f["unit"], f["doc"], f["low"], f["high"] if f["high"] is not None else 1e30)


PAPER = PlantModel(
    name="paper",
    label="the paper's lumped model (eqs 1-3)",
    description="ideal valve (flow follows the command, eq 3), symmetric cylinder with one constant lumped "
                "volume V_t, viscous friction, exact measurements",
    states=(State("x_p", "m", "piston position"), State("v", "m/s", "piston velocity"),
            State("P_L", "Pa", "load pressure")),
    parameters=tuple(_plant_parameter(n) for n in ("m", "A", "B", "beta_e", "V_t", "C_t", "k_t", "P_s"))
    + (Parameter("R1", "1/s^2", "jerk-form coefficient of x2 (eq 5), for the perturbation", -1e30, 1e30),),
    derivatives=_paper_derivatives, outputs=_paper_outputs, acceleration_rate=_paper_acceleration_rate,
    initial_state=_paper_initial, parameter_values=_paper_values,
    equations="m dv/dt = A P_L - B v - f_d (eq 1); (V_t / 4 beta_e) dP_L/dt = Q_L - A v - C_t P_L (eq 2); "
              "Q_L = k_t u sqrt(P_s - P_L sign u) (eq 3); plus delta (R1 x2 + R2 u) on the jerk (Section 4)",
)


# ----------------------------------------------------------------------------- two chambers

def _two_chamber_core(x, spool, f_d, delta, p):
    """Rates of ``x_p, v, P1, P2`` for the effective spool opening ``spool`` [V] (clipped to the stops).

    Chamber volumes ``V1 = V1_0 + A1 x_p``, ``V2 = V2_0 - A2 x_p`` (``V_i0`` at
    ``x_p = 0``, dead and line volumes included); flows through the two
    metering edges with coefficient ``k_o = sqrt(2) k_t``:
    ``Q1 = k_o (s+ sqrt(P_s - P1) + s- sqrt(P1 - P_t))``, ``Q2 = k_o (s+ sqrt(P2 - P_t)
    + s- sqrt(P_s - P2))`` with ``s+ = max(spool, 0)``, ``s- = min(spool, 0)``
    (a negative radicand clipped at 0); internal leakage ``C_i (P1 - P2)``,
    external leakage ``C_e P_i`` of each chamber.
    """
    x_p, v, P1, P2 = x[0], x[1], x[2], x[3]
    s = _clip(spool, p.spool_limit)
    s_plus = _positive_part(s)
    s_minus = s - s_plus
    Q1 = p.k_o * (s_plus * math.sqrt(_positive_part(p.P_s - P1)) + s_minus * math.sqrt(_positive_part(P1 - p.P_t)))
    Q2 = p.k_o * (s_plus * math.sqrt(_positive_part(P2 - p.P_t)) + s_minus * math.sqrt(_positive_part(p.P_s - P2)))
    V1 = p.V1_0 + p.A1 * x_p
    V2 = p.V2_0 - p.A2 * x_p
    leak = p.C_i * (P1 - P2)
    force = p.A1 * P1 - p.A2 * P2 - _friction(v, p) - p.k_s * x_p - p.F_g
    dv = (force - f_d) / p.m
    dP1 = p.beta_e / V1 * (Q1 - p.A1 * v - leak - p.C_e * P1)
    dP2 = p.beta_e / V2 * (-Q2 + p.A2 * v + leak - p.C_e * P2)
    # the paper's perturbation (Section 4): delta (R1 x2 + R2 u) on the jerk, split so that the symmetric
    # mid-stroke cylinder gets exactly eq (2)'s extra term delta ((m/A) R1 v + 4 beta_e Q_L / V_t) on dP_L
    dP1 = dP1 + delta * (0.5 * p.m * p.R1 * v / p.A1 + p.beta_e * Q1 / V1)
    dP2 = dP2 - delta * (0.5 * p.m * p.R1 * v / p.A2 + p.beta_e * Q2 / V2)
    return v, dv, dP1, dP2


def _two_chamber_outputs(x, f_d, p):
    v = x[1]
    force = p.A1 * x[2] - p.A2 * x[3] - _friction(v, p) - p.k_s * x[0] - p.F_g
    return x[0], v, (force - f_d) / p.m, x[2] - p.A2 / p.A1 * x[3], force / p.m


def _two_chamber_acceleration_rate(x, dx, f_d, df_d, p):
    """``dx3/dt = (A1 dP1 - A2 dP2 - F'(v) dv - k_s v - df_d) / m`` [m/s^3]."""
    return (p.A1 * dx[2] - p.A2 * dx[3] - _friction_slope(x[1], p) * dx[1] - p.k_s * x[1] - df_d) / p.m


def _static_derivatives(x, u, f_d, delta, p):
    return _two_chamber_core(x, u, f_d, delta, p)


def _first_order_derivatives(x, u, f_d, delta, p):
    """First-order valve: ``tau dx_v/dt = clip(u) - x_v`` (the command limited to the spool's stops)."""
    dx_p, dv, dP1, dP2 = _two_chamber_core(x, x[4], f_d, delta, p)
    return dx_p, dv, dP1, dP2, (_clip(u, p.spool_limit) - x[4]) / p.tau_v


def _second_order_derivatives(x, u, f_d, delta, p):
    """Second-order valve: ``d2x_v/dt2 = w_v^2 (clip(u) - x_v) - 2 zeta_v w_v dx_v/dt``; the flow sees ``clip(x_v)``."""
    dx_p, dv, dP1, dP2 = _two_chamber_core(x, x[4], f_d, delta, p)
    dw = p.omega_v * p.omega_v * (_clip(u, p.spool_limit) - x[4]) - 2.0 * p.zeta_v * p.omega_v * x[5]
    return dx_p, dv, dP1, dP2, x[5], dw


def _spool_for(q, supply_side, tank_side, k):
    """The opening that passes ``q`` [m^3/s] into a chamber (through its supply edge when ``q >= 0``)."""
    if q >= 0.0:
        return q / (k * math.sqrt(max(supply_side, 1e-300)))
    return q / (k * math.sqrt(max(tank_side, 1e-300)))


def _rest_mismatch(P1, F, p):
    """Difference of the openings the two chambers need at rest with ``P1`` (and the first one) [V]."""
    P2 = (p.A1 * P1 - F) / p.A2
    leak = p.C_i * (P1 - P2)
    s1 = _spool_for(leak + p.C_e * P1, p.P_s - P1, P1 - p.P_t, p.k_o)
    # Q2 = k s (...) leaves chamber 2, which must lose leak - C_e P2: the same s opens both edges
    s2 = -_spool_for(-(leak - p.C_e * P2), p.P_s - P2, P2 - p.P_t, p.k_o)
    return s1 - s2, s1


def _rest_state(f_d, p):
    """Chamber pressures and spool opening at rest at ``x_p = 0`` under ``f_d``: ``(P1, P2, spool)``.

    At rest the force balance ``A1 P1 - A2 P2 = f_d + F_g`` holds (the spring
    is relaxed at ``x_p = 0``) and each chamber's flow through its metering edge
    replaces its leakage: ``Q1 = C_i (P1 - P2) + C_e P1``, ``Q2 = C_i (P1 - P2) -
    C_e P2``, with one spool opening for both edges. ``P1`` is found by
    bisection on the difference of the two openings this asks for. Without
    leakage, or where the leakage fixes nothing (a symmetric cylinder without
    load), the pressures are those a slightly open valve holds the piston at:
    the two edges in the ratio of steady motion, ``Q1 / Q2 = A1 / A2``, i.e.
    ``P_s - P1 = (A1/A2)^2 (P2 - P_t)`` (for a symmetric cylinder ``P1 + P2 =
    P_s + P_t``), with the valve centred.
    """
    F = f_d + p.F_g
    r = (p.A1 / p.A2) ** 2
    P2 = (p.A1 * (p.P_s + r * p.P_t) - F) / (p.A1 * r + p.A2)
    P1 = (F + p.A2 * P2) / p.A1
    if p.C_i == 0.0 and p.C_e == 0.0:
        return P1, P2, 0.0
    low = max(p.P_t, (F + p.A2 * p.P_t) / p.A1)
    high = min(p.P_s, (F + p.A2 * p.P_s) / p.A1)
    if not low < high:
        return P1, P2, 0.0         # no pressures between tank and supply hold the load: left to the run

    # (not at `low` itself: with tank pressure 0 and no load, P1 = P2 = 0 is a degenerate rest state)
    d_low = _rest_mismatch(low + 1e-9 * (high - low), F, p)[0]
    for _ in range(200):
        mid = 0.5 * (low + high)
        d_mid = _rest_mismatch(mid, F, p)[0]
        if d_mid == 0.0 or high - low <= 1e-15 * high:
            break
        if (d_mid > 0.0) == (d_low > 0.0):
            low, d_low = mid, d_mid
        else:
            high = mid
    P1 = 0.5 * (low + high)
    return P1, (p.A1 * P1 - F) / p.A2, _rest_mismatch(P1, F, p)[1]


def _static_initial(f_d, p):
    P1, P2, _ = _rest_state(f_d, p)
    return 0.0, 0.0, P1, P2


def _first_order_initial(f_d, p):
    P1, P2, spool = _rest_state(f_d, p)
    return 0.0, 0.0, P1, P2, spool


def _second_order_initial(f_d, p):
    P1, P2, spool = _rest_state(f_d, p)
    return 0.0, 0.0, P1, P2, spool, 0.0


_TWO_CHAMBER_PARAMETERS = (
    Parameter("m", "kg", "moving mass", 1e-6, 1e7),
    Parameter("A1", "m^2", "piston-side (cap-side) area", 1e-12, 10.0),
    Parameter("A2", "m^2", "rod-side (annulus) area", 1e-12, 10.0),
    Parameter("beta_e", "Pa", "effective bulk modulus", 1.0, 1e11),
    Parameter("V1_0", "m^3", "chamber 1 volume at x_p = 0 (dead and line volume included)", 1e-15, 10.0),
    Parameter("V2_0", "m^3", "chamber 2 volume at x_p = 0 (dead and line volume included)", 1e-15, 10.0),
    Parameter("k_o", "m^3/(s V Pa^0.5)", "per-orifice flow coefficient, sqrt(2) k_t", 1e-15, 10.0),
    Parameter("P_s", "Pa", "supply pressure", 1e3, 1e9),
    Parameter("P_t", "Pa", "tank pressure", 0.0, 1e9),
    Parameter("C_i", "m^3/(s Pa)", "internal (cross-piston) leakage coefficient", 0.0, 1e-3),
    Parameter("C_e", "m^3/(s Pa)", "external leakage coefficient of each chamber", 0.0, 1e-3),
    Parameter("B", "N s/m", "viscous friction coefficient", 0.0, 1e10),
    Parameter("F_c", "N", "Coulomb friction force", 0.0, 1e9),
    Parameter("F_s", "N", "Stribeck (breakaway minus Coulomb) force", 0.0, 1e9),
    Parameter("v_s", "m/s", "Stribeck velocity", 1e-9, 100.0),
    Parameter("v_eps", "m/s", "smoothing velocity of the Coulomb and Stribeck terms (tanh)", 1e-9, 100.0),
    Parameter("k_s", "N/m", "spring (specimen) stiffness, relaxed at x_p = 0", 0.0, 1e12),
    Parameter("F_g", "N", "gravity force on the moving mass along the axis, m g sin(inclination)", -1e9, 1e9),
    Parameter("spool_limit", "V", "spool stop: the opening is clipped to +-spool_limit", 1e-9, _NO_LIMIT),
    Parameter("R1", "1/s^2", "jerk-form coefficient of x2 (eq 5) of the design's plant, for the perturbation",
              -1e30, 1e30),
)
_VALVE_PARAMETERS = {
    "static": (),
    "first_order": (Parameter("tau_v", "s", "valve time constant", 1e-9, 100.0),),
    "second_order": (Parameter("omega_v", "rad/s", "valve natural frequency", 1e-3, 1e7),
                     Parameter("zeta_v", "", "valve damping ratio", 1e-3, 100.0)),
}
_VALVE_STATES = {
    "static": (),
    "first_order": (State("x_v", "V", "spool position (in command units)"),),
    "second_order": (State("x_v", "V", "spool position (in command units)"),
                     State("w_v", "V/s", "spool velocity")),
}
_CHAMBER_STATES = (State("x_p", "m", "piston position"), State("v", "m/s", "piston velocity"),
                   State("P1", "Pa", "chamber 1 (piston side) pressure"),
                   State("P2", "Pa", "chamber 2 (rod side) pressure"))
_VALVE_LAWS = {
    "static": "spool = clip(u)",
    "first_order": "tau_v dx_v/dt = clip(u) - x_v; spool = clip(x_v)",
    "second_order": "d2x_v/dt2 = omega_v^2 (clip(u) - x_v) - 2 zeta_v omega_v dx_v/dt; spool = clip(x_v)",
}
_TWO_CHAMBER_EQUATIONS = (
    "m dv/dt = A1 P1 - A2 P2 - F_f(v) - k_s x_p - F_g - f_d; F_f = B v + (F_c + F_s exp(-(v/v_s)^2)) "
    "tanh(v/v_eps); (V1/beta_e) dP1/dt = Q1 - A1 v - C_i (P1 - P2) - C_e P1, V1 = V1_0 + A1 x_p; "
    "(V2/beta_e) dP2/dt = -Q2 + A2 v + C_i (P1 - P2) - C_e P2, V2 = V2_0 - A2 x_p; "
    "Q1 = k_o (s+ sqrt(P_s - P1) + s- sqrt(P1 - P_t)), Q2 = k_o (s+ sqrt(P2 - P_t) + s- sqrt(P_s - P2)), "
    "k_o = sqrt(2) k_t; ")


def _two_chamber_model(dynamics, derivatives, initial):
    name = "two_chamber" if dynamics == "static" else f"two_chamber_{dynamics}_valve"
    return PlantModel(
        name=name,
        label=f"two-chamber cylinder, {dynamics.replace('_', '-')} valve",
        description="servo valve with two metering edges, two chambers with position-dependent volumes, "
                    "leakage, viscous/Coulomb/Stribeck friction, spring and gravity loads",
        states=_CHAMBER_STATES + _VALVE_STATES[dynamics],
        parameters=_TWO_CHAMBER_PARAMETERS + _VALVE_PARAMETERS[dynamics],
        derivatives=derivatives, outputs=_two_chamber_outputs, acceleration_rate=_two_chamber_acceleration_rate,
        initial_state=initial, parameter_values=functools.partial(_two_chamber_values, dynamics),
        validate=_check_volumes, equations=_TWO_CHAMBER_EQUATIONS + _VALVE_LAWS[dynamics])


# ----------------------------------------------------------------------------- design-file tables

def _key(name, kind, doc, unit="", default=None, low=None, high=None, low_inclusive=True, choices=(),
         default_doc=""):
    return Key(name, kind, doc, unit, default, low, high, low_inclusive, choices, 0, default_doc)


ACTUATOR_TABLE = Table("actuator", "The actuator model the controllers are verified on (simulations, "
                       "linearised and sampled analyses). Without this table: the paper's lumped model (eqs "
                       "1-3); the controllers are always designed on the jerk form (eqs 4-5).", (
    _key("model", "string", "registered plant model: paper (eqs 1-3) or two_chamber (valve, two chambers, "
         "friction and loads from [valve], [cylinder], [friction], [load]), or a user's", default="paper"),
    _key("parameters", "table", "parameters of a user-registered model, by name (SI)", default=None,
         default_doc="none (the built-in models read their tables)"),
), owner="model.actuators")

VALVE_TABLE = Table("valve", "Servo-valve dynamics of the two_chamber model (the flow law stays eq 3's "
                    "square root with the sign of the spool position).", (
    _key("dynamics", "choice", "static (the spool follows u), first_order or second_order",
         default="static", choices=tuple(_VALVE_PARAMETERS)),
    _key("time_constant", "number", "first-order time constant tau_v", "s", None, 0.0, 100.0, False,
         default_doc="required for first_order"),
    _key("natural_frequency", "number", "second-order natural frequency omega_v", "rad/s", None, 0.0, 1e7,
         False, default_doc="from phase_90_frequency, else required for second_order"),
    _key("phase_90_frequency", "number", "a datasheet's -90 deg frequency (= omega_v / 2 pi for a "
         "second-order valve)", "Hz", None, 0.0, 1e6, False, default_doc="none"),
    _key("damping", "number", "second-order damping ratio zeta_v", "", 0.7, 0.0, 100.0, False),
    _key("spool_limit", "number", "spool stop: the opening is clipped to +-spool_limit (inf: none)", "V",
         math.inf, 0.0, math.inf, False),
    _key("transport_delay", "number", "pure delay tau_d of the command before the valve: exact e^(-s tau_d) in the "
         "linearised margins, a Pade approximant in the continuous state spaces (poles, disk margins), exact in the "
         "sampled-data analyses (zero-order hold with the input delay); in the simulations (sampled and continuous "
         "controller, a whole number of RK4 steps), open-loop runs and identification the valve receives "
         "u(t - tau_d), 0 V (centred) before t = tau_d", "s", 0.0, 0.0, 1.0),
), owner="model.actuators")

CYLINDER_TABLE = Table("cylinder", "Cylinder geometry and leakage of the two_chamber model. Chamber volumes "
                       "V1 = V1_dead + A1 (stroke/2 + x_p), V2 = V2_dead + A2 (stroke/2 - x_p); each must stay "
                       "> 0 over the stroke.", (
    _key("type", "choice", "symmetric (A2 = A1) or single_rod", default="symmetric",
         choices=("symmetric", "single_rod")),
    _key("piston_area", "number", "piston-side area A1", "m^2", None, 0.0, 10.0, False,
         default_doc="[plant] A"),
    _key("rod_side_area", "number", "rod-side (annulus) area A2 of a single-rod cylinder", "m^2", None, 0.0,
         10.0, False, default_doc="area_ratio x A1"),
    _key("area_ratio", "number", "A2 / A1 of a single-rod cylinder", "", None, 0.0, 1.0, False,
         default_doc="0.5 for single_rod, 1 for symmetric"),
    _key("dead_volume_1", "number", "chamber 1 volume at the end of its stroke, line volume included", "m^3",
         None, -10.0, 10.0, default_doc="V_t/2 - A1 stroke/2 (the paper's V_t at mid-stroke)"),
    _key("dead_volume_2", "number", "chamber 2 volume at the end of its stroke, line volume included", "m^3",
         None, -10.0, 10.0, default_doc="V_t/2 - A2 stroke/2"),
    _key("tank_pressure", "number", "tank (return) pressure P_t", "Pa", 0.0, 0.0, 1e9),
    _key("internal_leakage", "number", "cross-piston leakage coefficient C_i", "m^3/(s Pa)", None, 0.0, 1e-3,
         default_doc="[plant] C_t"),
    _key("external_leakage", "number", "external leakage coefficient of each chamber C_e", "m^3/(s Pa)", 0.0,
         0.0, 1e-3),
), owner="model.actuators")

FRICTION_TABLE = Table("friction", "Friction of the two_chamber model: viscous, Coulomb and Stribeck, "
                       "smoothed by tanh(v / smoothing_velocity) so that RK4 stays accurate.", (
    _key("viscous", "number", "viscous coefficient B", "N s/m", None, 0.0, 1e10, default_doc="[plant] B"),
    _key("coulomb", "number", "Coulomb force F_c", "N", 0.0, 0.0, 1e9),
    _key("stribeck", "number", "Stribeck force F_s (breakaway minus Coulomb)", "N", 0.0, 0.0, 1e9),
    _key("stribeck_velocity", "number", "Stribeck velocity v_s", "m/s", 0.01, 0.0, 100.0, False),
    _key("smoothing_velocity", "number", "velocity scale v_eps of tanh(v / v_eps) replacing sign(v)", "m/s",
         1e-3, 0.0, 100.0, False),
), owner="model.actuators")

LOAD_TABLE = Table("load", "State-dependent loads of the two_chamber model, on top of the scenarios' f_d(t).", (
    _key("stiffness", "number", "spring or specimen stiffness k_s (relaxed at x_p = 0)", "N/m", 0.0, 0.0, 1e12),
    _key("inclination_deg", "number", "axis inclination: 0 horizontal, 90 vertical (gravity opposing "
         "extension)", "deg", 0.0, -90.0, 90.0),
), owner="model.actuators")

SENSORS_DEFAULT = {"velocity": "measured", "acceleration": "measured", "position_resolution": 0.0,
                   "pressure_noise": 0.0, "anti_aliasing_bandwidth": None, "derivative_filter_bandwidth": None}

SENSORS_TABLE = Table("sensors", "What the controllers measure on the actuator (:mod:`ehss_design.model.sensors`): "
                      "the position (with a resolution), the velocity (measured, estimated by the filtered "
                      "differentiator, or none), the acceleration x3 (measured, reconstructed from the chamber "
                      "pressures m x3 = A1 P1 - A2 P2 - friction - modelled loads with the external f_d unknown, "
                      "estimated by the differentiator, or none), and an anti-aliasing filter on every measured "
                      "channel. Noise on x1, x2, x3 is [simulation] noise_std. Each controller reads what it "
                      "declares; one reading a signal given as none is refused.", (
    _key("velocity", "choice", "measured (exact or with noise_std[1]), filter (s w_f^2/(s + w_f)^2 of the "
         "position) or none", default="measured", choices=VELOCITY_SOURCES),
    _key("acceleration", "choice", "measured (exact or with noise_std[2]), pressures (reconstructed), filter "
         "(s^2 w_f^2/(s + w_f)^2 of the position) or none", default="measured", choices=ACCELERATION_SOURCES),
    _key("position_resolution", "number", "quantisation step of the position sensor (0: none)", "m", 0.0,
         0.0, 1.0),
    _key("pressure_noise", "number", "standard deviation of each pressure sensor's noise (acceleration from "
         "pressures)", "Pa", 0.0, 0.0, 1e9),
    _key("derivative_filter_bandwidth", "number", "w_f of the filtered differentiator H(s) = w_f^2/(s + w_f)^2 "
         "of the position (velocity s H, acceleration s^2 H)", "rad/s", None, 0.0, 1e8, False,
         default_doc="required for velocity or acceleration = filter"),
    _key("anti_aliasing_bandwidth", "number", "w_a of the first-order anti-aliasing low-pass w_a/(s + w_a) on "
         "every measured channel, before the controller (and its sampling)", "rad/s", None, 0.0, 1e8, False,
         default_doc="none (no filter)"),
), owner="model.actuators")

#: The design-file tables of the actuator models (optional: absent means the paper's model and exact sensors).
TABLES = (ACTUATOR_TABLE, VALVE_TABLE, CYLINDER_TABLE, FRICTION_TABLE, LOAD_TABLE, SENSORS_TABLE)


def _table(tables, name):
    """A complete table of the design (defaults filled when the design leaves it out)."""
    given = {k: v for k, v in (tables.get(name) or {}).items() if v is not None}
    spec = next(t for t in TABLES if t.name == name)
    return spec.parse(given, complete=True)


def _two_chamber_values(dynamics, tables) -> dict:
    from ehss_design.model.jerk_form import jerk_coefficients

    plant = PlantParameters(**tables["plant"])
    cyl, fr, load, valve = (_table(tables, n) for n in ("cylinder", "friction", "load", "valve"))
    A1 = cyl["piston_area"] if cyl["piston_area"] is not None else plant.A
    if cyl["type"] == "symmetric":
        for key in ("rod_side_area", "area_ratio"):
            if cyl[key] is not None and not (key == "area_ratio" and cyl[key] == 1.0):
                raise InputError(f"cylinder.{key}", cyl[key], "applies to a single_rod cylinder only "
                                 "(a symmetric one has A2 = A1)")
        A2 = A1
    elif cyl["rod_side_area"] is not None:
        if cyl["area_ratio"] is not None:
            raise InputError("cylinder.area_ratio", cyl["area_ratio"], "give rod_side_area or area_ratio, not both")
        A2 = cyl["rod_side_area"]
        if A2 >= A1:
            raise InputError("cylinder.rod_side_area", A2, f"must be below the piston area A1 = {A1:g} m^2")
    else:
        A2 = A1 * (cyl["area_ratio"] if cyl["area_ratio"] is not None else 0.5)
    half = plant.stroke / 2.0
    dead1 = cyl["dead_volume_1"] if cyl["dead_volume_1"] is not None else plant.V_t / 2.0 - A1 * half
    dead2 = cyl["dead_volume_2"] if cyl["dead_volume_2"] is not None else plant.V_t / 2.0 - A2 * half
    for i, (dead, area) in enumerate(((dead1, A1), (dead2, A2)), start=1):
        if dead <= 0.0:
            given = cyl[f"dead_volume_{i}"] is not None
            raise InputError(f"cylinder.dead_volume_{i}" if given else "plant.V_t",
                             dead if given else plant.V_t,
                             f"chamber {i} volume V{i} = {dead:.4g} m^3 <= 0 at the end of the stroke "
                             f"{plant.stroke:g} m (A{i} = {area:.4g} m^2{'' if given else ', dead volume V_t/2 - A stroke/2'}): "
                             "give dead_volume_1/2 in [cylinder] or a shorter [plant] stroke")
    spool = valve["spool_limit"]
    values = {
        "m": plant.m, "A1": A1, "A2": A2, "beta_e": plant.beta_e, "V1_0": dead1 + A1 * half,
        "V2_0": dead2 + A2 * half, "k_o": orifice_coefficient(plant.k_t), "P_s": plant.P_s,
        "P_t": cyl["tank_pressure"],
        "C_i": cyl["internal_leakage"] if cyl["internal_leakage"] is not None else plant.C_t,
        "C_e": cyl["external_leakage"], "B": fr["viscous"] if fr["viscous"] is not None else plant.B,
        "F_c": fr["coulomb"], "F_s": fr["stribeck"], "v_s": fr["stribeck_velocity"],
        "v_eps": fr["smoothing_velocity"], "k_s": load["stiffness"],
        "F_g": plant.m * GRAVITY * math.sin(math.radians(load["inclination_deg"])),
        "spool_limit": spool if math.isfinite(spool) else _NO_LIMIT, "R1": jerk_coefficients(plant).R1,
    }
    if values["P_t"] >= plant.P_s:
        raise InputError("cylinder.tank_pressure", values["P_t"], f"must be below the supply pressure {plant.P_s:g} Pa")
    if dynamics == "first_order":
        if valve["time_constant"] is None:
            raise InputError("valve.time_constant", None, "missing (required for dynamics = first_order)")
        values["tau_v"] = valve["time_constant"]
    elif dynamics == "second_order":
        wn, f90 = valve["natural_frequency"], valve["phase_90_frequency"]
        if wn is not None and f90 is not None:
            raise InputError("valve.phase_90_frequency", f90, "give natural_frequency or phase_90_frequency, not both")
        if wn is None and f90 is None:
            raise InputError("valve.natural_frequency", None,
                             "missing (second_order needs natural_frequency or phase_90_frequency)")
        values["omega_v"] = wn if wn is not None else 2.0 * math.pi * f90   # a 2nd-order lag is -90 deg at omega_v
        values["zeta_v"] = valve["damping"]
    else:
        for key in ("time_constant", "natural_frequency", "phase_90_frequency"):
            if valve[key] is not None:
                raise InputError(f"valve.{key}", valve[key], f"does not apply to dynamics = {valve['dynamics']}")
    return values


def _check_volumes(p, tables) -> None:
    """Refuse a chamber volume <= 0 anywhere in the stroke (the ends are the worst points)."""
    stroke = tables["plant"]["stroke"]
    half = stroke / 2.0
    for i, (V, area, end) in enumerate(((p.V1_0 - p.A1 * half, p.A1, -half), (p.V2_0 - p.A2 * half, p.A2, half)),
                                       start=1):
        if V <= 0.0:
            raise InputError(f"actuator: chamber {i} volume", V, f"must stay > 0 over the stroke {stroke:g} m "
                             f"(V{i} = {V:.4g} m^3 at x_p = {end:g} m)")




def _model_name(tables) -> str:
    actuator = _table(tables, "actuator")
    name = actuator["model"]
    if name == "two_chamber":
        dynamics = _table(tables, "valve")["dynamics"]
        return "two_chamber" if dynamics == "static" else f"two_chamber_{dynamics}_valve"
    if name.startswith("two_chamber_"):
        raise InputError("actuator.model", name, "use model = \"two_chamber\" with [valve] dynamics")
    return name


def actuator_of(tables: dict) -> Actuator:
    """The :class:`Actuator` of a design's complete tables (``[actuator]`` and the tables it reads).

    A design without ``[actuator]`` gets the paper's lumped model. Tables of the
    built-in two-chamber model given to another model are refused (they would
    be silently ignored).
    """
    name = _model_name(tables)
    model = get(name)
    actuator = _table(tables, "actuator")
    if model.parameter_values is not None:
        if actuator["parameters"] is not None:
            raise InputError("actuator.parameters", actuator["parameters"],
                             f"the built-in model {name} takes its parameters from its tables, not here")
        values = model.parameter_values(tables)
    else:
        values = actuator["parameters"] or {}
    if not name.startswith("two_chamber"):
        for table in ("valve", "cylinder", "friction", "load"):
            if tables.get(table):
                raise InputError(f"[{table}]", table, f"applies to the two_chamber model, not to {name}")
    bound = model.bind(values)
    if model.validate is not None:
        model.validate(bound.parameters, tables)
    sensors = _table(tables, "sensors")
    filtered = sensor_filter(sensors)                       # its own checks (a missing bandwidth, ...)
    if name == "paper":
        for key, plain in (("velocity", "measured"), ("acceleration", None), ("anti_aliasing_bandwidth", None)):
            value = sensors[key]
            if (key == "acceleration" and value in ("filter", "none")) or (key != "acceleration" and value != plain):
                raise InputError(f"sensors.{key}", value, "needs an [actuator] model (the paper's lumped model runs "
                                 "with exact sensors): add [actuator] model = \"two_chamber\"")
    delay = _table(tables, "valve")["transport_delay"] if name.startswith("two_chamber") else 0.0
    actuator = dataclasses.replace(bound, sensors=sensors, transport_delay=float(delay))
    actuator.__dict__["sensor_filter"] = filtered
    return actuator


# ----------------------------------------------------------------------------- sympy: equations and Jacobians

def _sympy_math():
    import sympy as sp

    shim = types.ModuleType("math_for_sympy")
    for name in ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "atan"):
        setattr(shim, name, getattr(sp, name))
    shim.pi, shim.e, shim.inf = sp.pi, sp.E, sp.oo
    return shim


def _traced(fn, shim, done=None):
    """A copy of ``fn`` (and of the functions of its module it calls) seeing ``shim`` as ``math``.

    ``min``/``max`` of the clipping helpers become sympy's ``Min``/``Max``.
    """
    done = ({_clip: _sympy_clip, _positive_part: _sympy_positive_part,
             plant_equations.valve_flow: _sympy_valve_flow} if done is None else done)
    if fn in done:
        return done[fn]
    namespace = dict(fn.__globals__)
    copy = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    done[fn] = copy
    for name in fn.__code__.co_names:
        value = namespace.get(name)
        if isinstance(value, types.ModuleType) and value.__name__ == "math":
            namespace[name] = shim
        elif isinstance(value, types.ModuleType) and value.__name__.startswith("ehss_design"):
            module = types.ModuleType(value.__name__)
            for key, attr in vars(value).items():
                setattr(module, key, _traced(attr, shim, done) if isinstance(attr, types.FunctionType) else attr)
            namespace[name] = module
        elif isinstance(value, types.FunctionType):
            namespace[name] = _traced(value, shim, done)
    return copy


@dataclasses.dataclass(frozen=True)
class SymbolicModel:
    """A plant model's equations as sympy expressions (:func:`symbolic_equations`)."""

    states: tuple
    command: object
    load: object
    perturbation: object
    parameters: tuple
    derivatives: tuple
    outputs: tuple


@functools.lru_cache(maxsize=32)
def symbolic_equations(name: str) -> SymbolicModel:
    """Trace model ``name``'s equations with sympy symbols (states, ``u``, ``f_d``, ``delta``, parameters)."""
    import sympy as sp

    model = get(name)
    x = tuple(sp.Symbol(s.name, real=True) for s in model.states)
    u, f_d, delta = sp.symbols("u f_d delta", real=True)
    p = model.parameters_type(*(sp.Symbol(q.name, real=True) for q in model.parameters))
    shim = _sympy_math()
    dx = tuple(sp.sympify(e) for e in _traced(model.derivatives, shim)(x, u, f_d, delta, p))
    out = tuple(sp.sympify(e) for e in _traced(model.outputs, shim)(x, f_d, p))
    return SymbolicModel(x, u, f_d, delta, tuple(p), dx, out)


@functools.lru_cache(maxsize=32)
def _jacobian_functions(name: str):
    import sympy as sp

    eq = symbolic_equations(name)
    f = sp.Matrix(eq.derivatives)
    g = sp.Matrix(eq.outputs)
    X, W = sp.Matrix(eq.states), sp.Matrix([eq.command, eq.load])
    args = list(eq.states) + [eq.command, eq.load, eq.perturbation] + list(eq.parameters)
    matrices = (f.jacobian(X), f.jacobian(W), g.jacobian(X), g.jacobian(W))
    return tuple(sp.lambdify(args, M.tolist(), modules=[_NUMERIC, "math"]) for M in matrices)


def _sign(x):
    return math.copysign(1.0, x) if x != 0 else 0.0


def _heaviside(x, at_zero=0.5):
    """The step; at 0 the mean of the two sides (the derivative of ``max(x, 0)`` there)."""
    return 1.0 if x > 0 else (0.0 if x < 0 else float(at_zero))


#: sympy's functions in the lambdified Jacobians (``DiracDelta`` only ever multiplies a vanishing factor,
#: ``u`` times the derivative of ``sign u``, in eq 3).
_NUMERIC = {"Abs": abs, "sign": _sign, "Heaviside": _heaviside, "Max": max, "Min": min,
            "DiracDelta": lambda *args: 0.0}


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """The linearisation of a plant model at a point: ``dx = A dx + B [du, df_d]``, ``y = C dx + D [du, df_d]``.

    The outputs ``y`` are those of :attr:`PlantModel.outputs`: ``x1, x2, x3, P_L, x3_pressures``.
    """

    A: object
    B: object
    C: object
    D: object
    states: tuple
    inputs: tuple = ("u", "f_d")
    outputs: tuple = ("x1", "x2", "x3", "P_L", "x3_pressures")

    def to_dict(self) -> dict:
        """The matrices as lists, with the signal and state names."""
        import numpy as np

        return {"A": np.asarray(self.A).tolist(), "B": np.asarray(self.B).tolist(), "C": np.asarray(self.C).tolist(),
                "D": np.asarray(self.D).tolist(), "states": list(self.states), "inputs": list(self.inputs),
                "outputs": list(self.outputs)}


def linearize(actuator: Actuator, x, u: float = 0.0, f_d: float = 0.0) -> LinearModel:
    """Exact Jacobians of ``actuator``'s equations at state ``x``, command ``u`` [V], load ``f_d`` [N].

    Derived once per model by sympy from the traced definition (the same
    functions the kernels compile) and evaluated with the actuator's
    parameters. At a spool opening of exactly zero the metering edges'
    derivative is the mean of the two sides (``Heaviside(0) = 1/2``), which for
    the centred valve of a loop at rest is the usual flow gain ``k_o
    (sqrt(P_s - P1) + sqrt(P1 - P_t)) / 2`` (and a central difference gives the same).
    """
    import numpy as np

    functions = _jacobian_functions(actuator.model.name)
    args = [float(v) for v in x] + [float(u), float(f_d), 0.0] + [float(v) for v in actuator.parameters]
    A, B, C, D = (np.array(fn(*args), dtype=float) for fn in functions)
    return LinearModel(A, B, C, D, actuator.model.state_names)


_PREAMBLE = """# Actuator models

Generated by `ehss-design schema --models` from the plant-model registry
(`ehss_design.model.actuators`): for each registered model its states, its parameters and its
equations as sympy traces them from the one definition the engine kernel, the scipy reference,
the python-control system and the linearisation are generated from. The controllers are always
designed on the paper's jerk form (eqs 4-5) of `[plant]`; `[actuator] model` picks what they
are verified on (the paper's lumped model by default). Symbols: the state names, `u` the valve
command [V], `f_d` the external load [N], `delta` the paper's relative perturbation (Section 4);
`Max`/`Min` are the metering edges' and the spool stops' clipping.

Choices stated once for the two-chamber models:

* **Orifices.** Each metering edge has the coefficient `k_o = sqrt(2) k_t`: a symmetric
  cylinder at mid-stroke with matched orifices, no tank pressure and no external leakage keeps
  `P1 + P2 = P_s`, so each edge sees `(P_s - P_L)/2` and passes `k_t u sqrt(P_s - P_L)`, eq 3
  (tested against the paper's model on Cases 1 and 2).
* **Friction** `B v + (F_c + F_s exp(-(v/v_s)^2)) tanh(v/v_eps)`: the tanh replaces sign(v) with
  a slope `(F_c + F_s)/v_eps` at rest; RK4 stays accurate (and stable) while `h (F_c + F_s) /
  (m v_eps) <= 1`, which the engine checks before a run.
* **Rest state.** Runs start at `x_p = 0`, `v = 0`, with the pressures that hold the load while the
  valve passes the leakage (or, without leakage, the null-flow ratio of the two edges).
* **A centred ideal valve** holds the pressure level `A2 P1 + A1 P2` by nothing: at rest that
  mode has an eigenvalue at 0, uncontrollable from `u` (the sampled-data check leaves it out).
  With external leakage and no valve underlap the pressures drain to tank at rest.
* **Sensors** (`[sensors]`, `ehss_design.model.sensors`): each controller reads the measurements it
  declares (PID `x1, x2`, LADRC `x1`, CFO-BSMC and ESO-BSMC `x1, x2, x3`); one reading a signal the
  sensors give as `none` is refused, naming the key. The position may be quantised. The velocity is
  measured or estimated by the filter below; the acceleration is measured, reconstructed from the
  pressures as `m x3 = A1 P1 - A2 P2 - friction - spring - gravity` without the unknown external
  `f_d` (which the controllers then see as an acceleration error `f_d / m`), or estimated by the filter.
  *Filtered differentiator* (`derivative_filter_bandwidth` `w_f`): the critically damped state-variable
  filter `dp_f/dt = v_f`, `dv_f/dt = w_f^2 (p - p_f) - 2 w_f v_f` of the position `p`, i.e.
  `H(s) = w_f^2/(s + w_f)^2`; the velocity is `v_f = s H p`, the acceleration `dv_f/dt = s^2 H p`.
  *Anti-aliasing* (`anti_aliasing_bandwidth` `w_a`): a first-order low-pass `w_a/(s + w_a)` on every
  measured channel, before the controller reads (and samples) it; the differentiator reads the
  anti-aliased position. Both are continuous-time filters (analog, or digital far above the control
  rate): the simulations integrate their states with the plant's in the same RK4 steps (the sampled
  controller samples their outputs), the linearised loop has them in series between the plant and the
  controller, and the sampled-data analysis discretises plant and filters together under the
  zero-order hold. Noise enters the raw signals, before the filters.
* **Transport delay** (`[valve] transport_delay` `tau_d`): a pure delay of the command before the valve.
  The continuous margins (gain, phase, delay, modulus) take the exact `e^{-j w tau_d}` on the loop's
  frequency response; every continuous state space (closed-loop poles, disk margins and Nyquist count,
  the envelope's continuous margins) has its (3,3) Pade approximant `P(s) = (1 - x/2 + x^2/10 -
  x^3/120) / (1 + x/2 + x^2/10 + x^3/120)`, `x = s tau_d`, before the valve. The sampled-data analyses
  (the largest stable period at rest and over the envelope, with the computation delay, and `export`'s
  stability gate) discretise the delay exactly instead (zero-order hold of a plant with an input delay,
  Astrom and Wittenmark sec. 2.3): with `tau_d = d T + tau'`, `0 <= tau' < T`, the valve sees
  `u[k-d-1]` for the first `tau'` of each period and `u[k-d]` after it, so
  `x[k+1] = Phi x[k] + Gamma1 u[k-d-1] + Gamma0 u[k-d]`, `Gamma0 = int_0^(T-tau') e^(A s) ds B`,
  `Gamma1 = e^(A (T-tau')) int_0^tau' e^(A s) ds B`, with shift states for the past commands (after the
  computation delay's whole samples); past 64 of them the loop's stability is counted by the argument
  principle. Everything that runs the
  model in time gives the valve `u(t - tau_d)`, and 0 V (the valve centred) before `t = tau_d`: the
  sampled simulations delay the held command by `tau_d`, a whole number of RK4 steps (whole samples
  and fractions of one); the continuous-controller simulation, with `tau_d` a whole number of steps,
  feeds each RK4 stage the command the controller computed at the same stage `tau_d` earlier (RK4
  on the method-of-steps system: fourth order, checked against a method-of-steps scipy reference);
  `simulate --open-loop` solves the centred and the delayed parts in turn; the driven runs of
  identification integrate across the delayed command's switch times, so any `tau_d` is exact and
  `valve.transport_delay` can be fitted. With leakage the rest state needs a small valve opening
  that the centred valve does not give: the actuator then drifts slightly before `tau_d`.
* **End stops** are a validity event (the run records leaving the stroke); a chamber volume at or
  below zero anywhere in the stroke is refused when the design is read.
"""


def models_reference() -> str:
    """The docs page of every registered plant model (markdown), equations traced by sympy."""
    import sympy as sp

    lines = [_PREAMBLE]
    for model in models():
        eq = symbolic_equations(model.name)
        lines += [f"## `{model.name}`: {model.label}", "", model.description + ".", "",
                  "| state | unit | meaning |", "| --- | --- | --- |"]
        lines += [f"| `{s.name}` | {s.unit} | {s.doc} |" for s in model.states]
        lines += ["", "| parameter | unit | meaning | range |", "| --- | --- | --- | --- |"]
        lines += [f"| `{q.name}` | {q.unit} | {q.doc} | [{q.low:g}, {q.high:g}] |" for q in model.parameters]
        lines += ["", "Equations (traced by sympy from the definition):", ""]
        for state, rate in zip(eq.states, eq.derivatives):
            lines += ["$$", f"\\dot{{{sp.latex(state)}}} = {sp.latex(rate)}", "$$", ""]
        names = ("x_1", "x_2", "x_3", "P_L", "x_{3,\\mathrm{pressures}}")
        for name, out in zip(names, eq.outputs):
            lines += ["$$", f"{name} = {sp.latex(out)}", "$$", ""]
    return "\n".join(lines).rstrip() + "\n"


# ----------------------------------------------------------------------------- the built-in models

for _dynamics, _derivatives, _initial in (("static", _static_derivatives, _static_initial),
                                          ("first_order", _first_order_derivatives, _first_order_initial),
                                          ("second_order", _second_order_derivatives, _second_order_initial)):
    register(_two_chamber_model(_dynamics, _derivatives, _initial))
register(PAPER)
