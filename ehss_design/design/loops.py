"""The plant and any registered controller as python-control I/O systems, interconnected by name.

The plant block calls the plain functions of :mod:`ehss_design.model.plant`;
a controller block calls the registered definition's ``output`` and ``rates``
(:mod:`ehss_design.design.registry`). Nothing is re-typed here. Systems are
joined with :func:`control.interconnect` by signal name.

Signals
-------
plant: states ``x_p, v, P_L``; inputs ``u, f_d``; outputs ``x1, x2, x3, P_L``
    (``x1 = x_p``, ``x2 = v``, ``x3`` = the acceleration of eq (1)).

controller: inputs ``x1, x2, x3, x_d, dx_d, ddx_d, dddx_d``; outputs ``u`` (clipped to
    ``+-u_max``) and ``f_hat``; states the controller's (prefixed by its name in
    the closed loop). The controller's state equations receive its own
    (saturated) command, as an implementation would.

closed loops: inputs ``x_d, dx_d, ddx_d, dddx_d, f_d``; outputs ``x1, x2, x3, u, f_hat, P_L``.

Modelling choices: the controller knows only the nominal ``f_k = R1 x2`` and the
constant nominal ``R2`` at ``P_L = 0`` of the design's plant; ``x1, x2, x3``
are measured exactly; the true plant is eqs (1)-(3) with a relative
perturbation ``delta(t)`` (a function of time; none by default).
"""

import dataclasses
import math

import numpy as np

from ehss_design.design import registry
from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters, check_range

__all__ = [
    "PLANT_STATES", "PLANT_OUTPUTS", "CONTROLLER_INPUTS", "REFERENCE_INPUTS", "CLOSED_LOOP_INPUTS",
    "CLOSED_LOOP_OUTPUTS", "plant_system", "actuator_system", "design_plant_system", "nominal_plant_system", "controller_system", "closed_loop",
    "open_loop_at_input", "scenario_response",
]

PLANT_STATES = ["x_p", "v", "P_L"]
PLANT_OUTPUTS = ["x1", "x2", "x3", "P_L"]
REFERENCE_INPUTS = list(registry.REFERENCES)
CONTROLLER_INPUTS = list(registry.MEASUREMENTS) + REFERENCE_INPUTS
CLOSED_LOOP_INPUTS = REFERENCE_INPUTS + ["f_d"]
CLOSED_LOOP_OUTPUTS = ["x1", "x2", "x3", "u", "f_hat", "P_L"]


def plant_system(plant: PlantParameters = PlantParameters(), *, perturbation=None, u_name: str = "u",
                 name: str = "plant"):
    """The physical plant, eqs (1)-(3), as a :class:`control.NonlinearIOSystem`.

    Parameters
    ----------
    plant : PlantParameters
        [SI].
    perturbation : callable, optional
        ``delta(t)``, the relative perturbation of Section 4 (``Delta R1 = delta
        R1``, ``Delta R2 = delta R2``); none by default.
    u_name : str
        Name of the valve-command input.

    Returns
    -------
    control.NonlinearIOSystem
        States ``x_p`` [m], ``v`` [m/s], ``P_L`` [Pa]; inputs ``u`` [V], ``f_d`` [N];
        outputs ``x1, x2, x3`` [m/s^2] (eq 1), ``P_L``.
    """
    import control

    if perturbation is not None and not callable(perturbation):
        raise InputError("perturbation", perturbation, "must be a function of time t [s]")
    R1 = jerk_coefficients(plant).R1
    p = plant
    eq = plant_equations

    def updfcn(t, x, w, params):
        delta = perturbation(t) if perturbation is not None else 0.0
        return np.array(eq.plant_derivatives(float(x[0]), float(x[1]), float(x[2]), float(w[0]), float(w[1]),
                                             delta, p.m, p.A, p.B, p.beta_e, p.V_t, p.C_t, p.k_t, p.P_s, R1))

    def outfcn(t, x, w, params):
        x3 = eq.plant_acceleration(float(x[1]), float(x[2]), float(w[1]), p.m, p.A, p.B)
        return np.array([x[0], x[1], x3, x[2]], dtype=float)

    return control.nlsys(updfcn, outfcn, inputs=[u_name, "f_d"], outputs=PLANT_OUTPUTS, states=PLANT_STATES,
                         name=name)


def actuator_system(actuator, *, perturbation=None, u_name: str = "u", name: str = "plant", noise_inputs=False):
    """An actuator model (:mod:`ehss_design.model.actuators`) and its sensors as a :class:`control.NonlinearIOSystem`.

    Generated from the model's one definition, its ``derivatives`` and
    ``outputs``, with the sensors' filter in series
    (:class:`~ehss_design.model.sensors.SensorFilter`: ``ds/dt = A s + B m``).
    States the model's (``x_p, v, P1, P2, x_v ...``), then the sensors' (none
    without filters); inputs ``u`` [V], ``f_d`` [N]; outputs ``x1, x2, x3``, what
    the controllers receive (``C s + D m`` of the raw signals ``m``: position,
    velocity, and the true acceleration or the one reconstructed from the
    chamber pressures), and ``P_L``. With ``[valve] transport_delay`` the command
    passes its (:data:`~ehss_design.model.actuators.PADE_ORDER`) Pade approximant
    first (states ``delay_1 ...`` after the sensors'; the sampled-data check takes
    the system without them, :func:`design_plant_system`). With ``noise_inputs`` the
    inputs ``n1, n2, n3`` add to the raw signals, before the sensors' filter (as
    in the simulations).
    """
    import control

    if perturbation is not None and not callable(perturbation):
        raise InputError("perturbation", perturbation, "must be a function of time t [s]")
    model, p = actuator.model, actuator.parameters
    n = len(model.states)
    sensors = actuator.sensor_filter
    ns = sensors.n_states
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sensors.A, sensors.B, sensors.C, sensors.D))
    delay = actuator.delay_state_space()      # the transport delay's Pade approximant before the valve

    def valve_command(x, w):
        if delay is None:
            return float(w[0])
        Ad, Bd, Cd, Dd = delay
        return float(Cd[0] @ np.asarray(x[n + ns:], float) + Dd[0, 0] * w[0])

    def updfcn(t, x, w, params):
        delta = perturbation(t) if perturbation is not None else 0.0
        q = tuple(map(float, x[:n]))
        rates = [np.array(model.derivatives(q, valve_command(x, w), float(w[1]), delta, p), dtype=float)]
        if ns:
            raw = np.array(actuator.raw_measurements(q, float(w[1])))
            if noise_inputs:
                raw = raw + np.asarray(w[2:5], float)
            rates.append(A @ np.asarray(x[n:n + ns], float) + B @ raw)
        if delay is not None:
            rates.append(delay[0] @ np.asarray(x[n + ns:], float) + delay[1][:, 0] * float(w[0]))
        return np.concatenate(rates)

    def outfcn(t, x, w, params):
        q = tuple(map(float, x[:n]))
        out = model.outputs(q, float(w[1]), p)
        raw = np.array([out[0], out[1], out[4] if actuator.acceleration_from_pressures else out[2]])
        if noise_inputs:
            raw = raw + np.asarray(w[2:5], float)
        y = C @ np.asarray(x[n:n + ns], float) + D @ raw if not sensors.direct else raw
        return np.array([y[0], y[1], y[2], out[3]], dtype=float)

    inputs = [u_name, "f_d"] + (["n1", "n2", "n3"] if noise_inputs else [])
    return control.nlsys(updfcn, outfcn, inputs=inputs, outputs=PLANT_OUTPUTS,
                         states=list(actuator.loop_state_names), name=name)


def design_plant_system(design, *, perturbation=None, u_name: str = "u", name: str = "plant",
                        transport_delay: bool = True):
    """The plant a design's controllers are verified on: :func:`plant_system` of ``design.true_plant``
    for the paper's model (eqs 1-3, unchanged), else :func:`actuator_system` of ``design.actuator``.

    With ``transport_delay=False`` the actuator's ``[valve] transport_delay`` is left out (no Pade states):
    the plant the sampled-data check discretises exactly with its input delay
    (:func:`ehss_design.analysis.sampled.zoh_with_input_delay`)."""
    if design.actuator.is_paper:
        return plant_system(design.true_plant, perturbation=perturbation, u_name=u_name, name=name)
    actuator = design.actuator
    if not transport_delay and actuator.transport_delay > 0.0:
        actuator = dataclasses.replace(actuator, transport_delay=0.0)
    return actuator_system(actuator, perturbation=perturbation, u_name=u_name, name=name)


def nominal_plant_system(plant: PlantParameters = PlantParameters()):
    """The nominal jerk model (7) with ``f_u = 0``: ``dx1 = x2, dx2 = x3, dx3 = R1 x2 + R2 u``.

    ``R1`` and ``R2`` (at ``P_L = 0``) from the derived jerk form. Inputs ``u,
    f_d`` (``f_d`` has no effect: it belongs to ``f_u``); outputs ``x1, x2, x3``.
    The loop around it gives the designed closed-loop poles.
    """
    import control

    jc = jerk_coefficients(plant)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, jc.R1, 0.0]])
    B = np.array([[0.0, 0.0], [0.0, 0.0], [jc.R2, 0.0]])
    return control.ss(A, B, np.eye(3), np.zeros((3, 2)), inputs=["u", "f_d"], outputs=["x1", "x2", "x3"],
                      states=["x1", "x2", "x3"], name="nominal_plant")


def _u_max(u_max):
    return check_range("u_max", u_max, 0.0, math.inf, unit="V")


def controller_rhs(controller, gains, model, u_max: float = math.inf):
    """The continuous controller in closed loop, as one pure-Python function of its state and signals.

    Returns ``step(z, y, r) -> (u_raw, u, f_hat, dz)``: the unsaturated command,
    the command after the valve limit ``u_max`` [V], the estimate, and the state
    rates with the conditional-integration anti-windup of the controller's
    integrators (an integrator is frozen while the limit is active and its rate
    would push further into it). The python-control block and the scipy
    reference both use it; the engine kernel generates the same steps.
    """
    from ehss_design.design.discrete import windup_signs

    c = registry.get(controller)
    gains = registry.ControllerGains.build(c, gains)   # another controller's gains are refused
    g = gains.as_tuple(c)
    m = registry.NominalModel(*model)
    limit = u_max if math.isfinite(u_max) else 0.0
    try:
        signs = windup_signs(c, registry.linear_part(c.name, gains.values, m))
    except registry.NotLinear:
        signs = windup_signs(c, None)
    integrators = [c.states.index(s) for s in c.integrators]

    def step(z, y, r):
        u_raw, f_hat = c.output(z, y, r, g, m)
        u = plant_equations.saturate(u_raw, limit)
        dz = list(c.rates(z, y, r, u, g, m))
        for i in integrators:
            if u != u_raw and signs[i] * (u_raw - u) * dz[i] > 0:
                dz[i] = 0.0
        return u_raw, u, f_hat, dz

    return step


def controller_system(controller, gains, model, *, u_max=math.inf, name: str = None, measurements=None):
    """A registered controller as a :class:`control.NonlinearIOSystem` (continuous time).

    Parameters
    ----------
    controller : str or Controller
    gains : ControllerGains or mapping
    model : NominalModel or (R1, R2)
        What the controller knows of the plant.
    u_max : float
        Valve command limit [V] (``inf``: none).
    measurements : list of 3 str, optional
        Names of the measurement inputs (default ``x1, x2, x3``; the loops with
        measurement noise use ``y1, y2, y3``).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``x1, x2, x3, x_d, dx_d, ddx_d, dddx_d``; outputs ``u``, ``f_hat``;
        states the controller's.
    """
    import control

    c = registry.get(controller)
    step = controller_rhs(c, gains, model, _u_max(u_max))

    def signals(w):
        return registry.Measurement(*map(float, w[:3])), registry.Reference(*map(float, w[3:7]))

    def updfcn(t, z, w, params):
        return np.array(step(tuple(map(float, z)), *signals(w))[3], dtype=float)

    def outfcn(t, z, w, params):
        _, u, f_hat, _ = step(tuple(map(float, z)), *signals(w))
        return np.array([u, f_hat], dtype=float)

    inputs = (list(measurements) + REFERENCE_INPUTS) if measurements is not None else CONTROLLER_INPUTS
    if not c.states:    # a static controller: no update function (python-control refuses one with states=0)
        return control.nlsys(None, outfcn, inputs=inputs, outputs=["u", "f_hat"], name=name or c.name)
    return control.nlsys(updfcn, outfcn, inputs=inputs, outputs=["u", "f_hat"], states=list(c.states),
                         name=name or c.name)


def _blocks(design, controller, u_max, measurements=None):
    from ehss_design.model.sensors import check_served

    c = registry.get(controller)
    check_served(c, design.actuator.sensor_filter)
    return c, controller_system(c, design.gains(c), design.nominal_model, u_max=u_max, measurements=measurements)


def closed_loop(design, controller, *, plant_model: str = "physical", perturbation=None, u_max=math.inf,
                measurement_noise: bool = False):
    """The closed loop of one registered controller of ``design``, joined by signal name.

    Parameters
    ----------
    design : Design
    controller : str or Controller
    plant_model : {"physical", "nominal"}
        The true plant (1)-(3), or the nominal jerk model (7) with ``f_u = 0``
        (:func:`nominal_plant_system`; then the output ``P_L`` is absent).
    perturbation : callable, optional
        ``delta(t)`` of the true plant.
    u_max : float
        Valve command limit [V] (``inf``: none).
    measurement_noise : bool
        Add inputs ``n1, n2, n3`` [m, m/s, m/s^2] to the measurements the
        controller receives (``y_i = x_i + n_i``), for noise gains; with a sensor
        filter they add to the raw signals before it (as in the simulations).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``x_d, dx_d, ddx_d, dddx_d`` (the reference [m] and its first three
        derivatives), ``f_d`` [N] (and ``n1, n2, n3``); outputs ``x1, x2, x3, u,
        f_hat, P_L``. States: the plant's, then the controller's.
    """
    import control

    # noise before a sensor filter enters the plant block's raw signals; without one it adds to x1, x2, x3
    filtered = measurement_noise and plant_model == "physical" and not design.actuator.sensor_filter.direct
    noisy = ["y1", "y2", "y3"] if measurement_noise and not filtered else None
    c, block = _blocks(design, controller, u_max, measurements=noisy)
    if filtered:
        plant_block = actuator_system(design.actuator, perturbation=perturbation, noise_inputs=True)
        outputs = CLOSED_LOOP_OUTPUTS
    elif plant_model == "physical":
        plant_block = design_plant_system(design, perturbation=perturbation)
        outputs = CLOSED_LOOP_OUTPUTS
    elif plant_model == "nominal":
        plant_block = nominal_plant_system(design.plant)
        outputs = CLOSED_LOOP_OUTPUTS[:-1]
    else:
        raise InputError("plant_model", plant_model, "must be physical or nominal")
    systems, inputs = [plant_block, block], list(CLOSED_LOOP_INPUTS)
    if measurement_noise:
        if not filtered:
            systems += [control.summing_junction(inputs=[f"x{i}", f"n{i}"], output=f"y{i}", name=f"sensor{i}")
                        for i in (1, 2, 3)]
        inputs += ["n1", "n2", "n3"]
    return control.interconnect(systems, inplist=inputs, outlist=outputs, inputs=inputs, outputs=outputs,
                                name=f"{c.name}_closed_loop")


def open_loop_at_input(design, controller, *, u_max=math.inf):
    """The loop of :func:`closed_loop` broken at the plant input.

    The plant is driven by the external input ``u_p`` instead of the
    controller's ``u``; the controller still uses its own ``u`` internally (as
    an implementation would). Inputs ``u_p, x_d, dx_d, ddx_d, dddx_d, f_d``;
    outputs ``u, x1, x2, x3, f_hat, P_L``. Linearised, the loop transfer function
    is ``L = -du/du_p`` (negative-feedback convention).
    """
    import control

    c, block = _blocks(design, controller, u_max)
    plant_block = design_plant_system(design, u_name="u_p")
    outputs = ["u", "x1", "x2", "x3", "f_hat", "P_L"]
    inputs = ["u_p"] + CLOSED_LOOP_INPUTS
    return control.interconnect([plant_block, block], inplist=inputs, outlist=outputs, inputs=inputs,
                                outputs=outputs, name=f"{c.name}_open_loop")


def scenario_response(design, controller, scenario, times, *, method: str = "LSODA", rtol: float = 1e-8,
                      u_max=math.inf):
    """python-control :func:`~control.input_output_response` of :func:`closed_loop` on a scenario.

    The closed loop gets the scenario's perturbation ``delta(t)`` and its
    reference, derivatives and load force as inputs on ``times`` [s], and starts
    at rest (``P_L(0) = f_d(0)/A``, the controller's initial state), as the engine does.

    Returns
    -------
    (loop, response) : (control.InterconnectedSystem, control.TimeResponseData)
    """
    import control

    from ehss_design.model.scenarios import SIGNALS, resolve

    scenario = resolve(scenario)
    delta = scenario.scalar_functions()[SIGNALS.index("delta")]
    loop = closed_loop(design, controller, perturbation=delta, u_max=u_max)
    times = np.asarray(times, dtype=float)
    signals = scenario.signals(times)
    inputs = signals[[SIGNALS.index(name) for name in CLOSED_LOOP_INPUTS]]
    c = registry.get(controller)
    x0 = np.zeros(loop.nstates)
    f_d0 = signals[SIGNALS.index("f_d"), 0]
    actuator = design.actuator
    n = len(actuator.loop_state_names)
    x0[:n] = actuator.loop_initial_state(f_d0)
    meas0 = registry.Measurement(0.0, *actuator.measurements_at_rest(f_d0)[1:])
    ref0 = registry.Reference(*signals[:4, 0])
    x0[n:] = c.initial_values(meas0, ref0, design.gains(c).as_tuple(c), design.nominal_model)
    response = control.input_output_response(loop, times, inputs, x0, solve_ivp_method=method,
                                             solve_ivp_kwargs={"rtol": rtol})
    return loop, response
