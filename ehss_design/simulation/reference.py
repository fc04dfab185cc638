"""The tight-tolerance scipy reference of the closed loop, built from the same controller definition.

:func:`reference_rhs` is the closed loop's right-hand side in plain Python: the
plant functions of :mod:`ehss_design.model.plant` and the registered
controller's own ``output`` and ``rates`` (not the compiled kernel), with the
scenario's signals from ``math``-lambdified sympy expressions evaluated at the
solver's times. :func:`reference_solution` integrates it with an adaptive
scipy solver at ``rtol = 1e-10``; the tests hold the engine to it.
"""

import math

import numpy as np

from ehss_design.design import registry
from ehss_design.design.loops import controller_rhs
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters

__all__ = ["reference_rhs", "reference_solution", "open_loop_rhs"]


def reference_rhs(scenario, controller, gains, plant: PlantParameters = PlantParameters(), *,
                  nominal: PlantParameters = None, u_max: float = math.inf, actuator=None, with_command=False):
    """Pure-Python closed-loop right-hand side ``f(t, y)`` and the initial state.

    Continuous controller, no noise. The state is ``y = [x_p, v, P_L, z...]``
    (the controller's states after the plant's). With ``actuator`` (an
    :class:`~ehss_design.model.actuators.Actuator` other than the paper's) the
    plant is that model's definition and its sensors' filter
    (:mod:`ehss_design.model.sensors`), ``y = [its states..., sensor states...,
    z...]``, and the controller receives what the sensors give (no quantisation
    or noise here).

    The valve receives the controller's command at once: a ``[valve]
    transport_delay`` is :func:`reference_solution`'s (the method of steps),
    for which ``with_command=True`` returns ``(make_rhs, command, y0)``:
    ``make_rhs(valve)`` the right-hand side with the valve receiving
    ``valve(t)`` (None: the controller's command) and ``command(t, y)`` the
    controller's command at the loop state ``y`` (actuator models only).

    Returns
    -------
    (rhs, y0) : (callable, numpy.ndarray)
    """
    from ehss_design.model.scenarios import resolve

    scenario = resolve(scenario)
    controller = registry.get(controller)
    gains = registry.ControllerGains.build(controller, gains)   # another controller's gains are refused
    jc = jerk_coefficients(nominal or plant)
    m = registry.NominalModel(jc.R1, jc.R2)
    true_r1 = jerk_coefficients(plant).R1
    xd_f, dxd_f, ddxd_f, dddxd_f, _, fd_f, _, delta_f = scenario.scalar_functions()
    p = plant
    step = controller_rhs(controller, gains, m, u_max)
    eq = plant_equations
    if actuator is not None and not actuator.is_paper:
        make_rhs, command, y0 = _actuator_loop(actuator, controller, gains, m, step, xd_f, dxd_f, ddxd_f, dddxd_f,
                                               fd_f, delta_f)
        if with_command:
            return make_rhs, command, y0
        return make_rhs(), y0

    def rhs(t, y):
        x_p, v, P_L = float(y[0]), float(y[1]), float(y[2])
        z = tuple(float(q) for q in y[3:])
        f_d = fd_f(t)
        meas = registry.Measurement(x_p, v, eq.plant_acceleration(v, P_L, f_d, p.m, p.A, p.B))
        ref = registry.Reference(xd_f(t), dxd_f(t), ddxd_f(t), dddxd_f(t))
        _, u, _, dz = step(z, meas, ref)
        dplant = eq.plant_derivatives(x_p, v, P_L, u, f_d, delta_f(t), p.m, p.A, p.B, p.beta_e, p.V_t, p.C_t,
                                      p.k_t, p.P_s, true_r1)
        return [*dplant, *dz]

    pl0 = eq.load_pressure_at_rest(fd_f(0.0), p.A)
    meas0 = registry.Measurement(0.0, 0.0, eq.plant_acceleration(0.0, pl0, fd_f(0.0), p.m, p.A, p.B))
    ref0 = registry.Reference(xd_f(0.0), dxd_f(0.0), ddxd_f(0.0), dddxd_f(0.0))
    y0 = np.array([0.0, 0.0, pl0, *controller.initial_values(meas0, ref0, gains.as_tuple(controller), m)],
                  dtype=float)
    return rhs, y0


def _actuator_loop(actuator, controller, gains, m, step, xd_f, dxd_f, ddxd_f, dddxd_f, fd_f, delta_f):
    """The closed loop on an actuator model: ``(make_rhs, command, y0)``.

    ``make_rhs(valve)`` is :func:`reference_rhs`'s right-hand side; with ``valve`` (a function of
    ``t``) the valve receives ``valve(t)`` in place of the controller's command (the delayed command
    of :func:`_method_of_steps`) while the controller's rates see its own. ``command(t, y)`` is the
    controller's command (after ``u_max``) at the loop state ``y``.
    """
    from ehss_design.model.sensors import check_served

    model, p = actuator.model, actuator.parameters
    n = len(model.states)
    sensors = actuator.sensor_filter
    check_served(controller, sensors)
    ns = sensors.n_states
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sensors.A, sensors.B, sensors.C, sensors.D))

    def loop(t, y):
        x = tuple(float(q) for q in y[:n])
        s = np.asarray(y[n:n + ns], dtype=float)
        z = tuple(float(q) for q in y[n + ns:])
        f_d = fd_f(t)
        raw = np.array(actuator.raw_measurements(x, f_d))
        meas = registry.Measurement(*(float(v) for v in C @ s + D @ raw))
        ref = registry.Reference(xd_f(t), dxd_f(t), ddxd_f(t), dddxd_f(t))
        _, u, _, dz = step(z, meas, ref)
        return x, s, raw, f_d, u, dz

    def make_rhs(valve=None):
        def rhs(t, y):
            x, s, raw, f_d, u, dz = loop(t, y)
            return [*model.derivatives(x, u if valve is None else float(valve(t)), f_d, delta_f(t), p),
                    *(A @ s + B @ raw), *dz]
        return rhs

    def command(t, y):
        return loop(t, y)[4]

    x0 = actuator.loop_initial_state(fd_f(0.0))[:n + ns]        # not the Pade states of a transport delay
    meas0 = registry.Measurement(*actuator.measurements_at_rest(fd_f(0.0)))
    ref0 = registry.Reference(xd_f(0.0), dxd_f(0.0), ddxd_f(0.0), dddxd_f(0.0))
    y0 = np.array([*x0, *controller.initial_values(meas0, ref0, gains.as_tuple(controller), m)], dtype=float)
    return make_rhs, command, y0


def _method_of_steps(make_rhs, command, y0, times, delay, solve) -> np.ndarray:
    """The closed loop with the valve ``delay`` = tau_d [s] behind the controller, interval by interval.

    The valve receives ``u(t - tau_d)``, and 0 V (the valve centred: the command of the rest state the
    run starts in) before ``t0 + tau_d``. On each interval ``[t0 + k tau_d, t0 + (k + 1) tau_d]`` the
    delayed command is the controller's command along the previous interval's dense output -- a
    known function of ``t`` -- so the interval is an ordinary ODE, solved by ``solve(rhs, span, y)``
    (:func:`scipy.integrate.solve_ivp` with ``dense_output=True``) from the previous interval's end
    state. The jumps of the derivatives (the first command's arrival at ``t0 + tau_d`` and its
    echoes at later multiples) fall on the solver's restarts. Returns ``y`` at ``times``, shape
    ``(len(y0), len(times))``.
    """
    t0, t_end = float(times[0]), float(times[-1])
    out = np.empty((len(y0), len(times)))
    y, previous, k = np.asarray(y0, dtype=float), None, 0
    while True:
        start, end = t0 + k * delay, min(t0 + (k + 1) * delay, t_end)
        if previous is None:
            rhs = make_rhs(lambda t: 0.0)
        else:
            rhs = make_rhs(lambda t, past=previous: command(t - delay, past(t - delay)))
        solution = solve(rhs, (start, end), y)
        inside = (times >= start if k == 0 else times > start) & (times <= end)
        if inside.any():
            out[:, inside] = solution.sol(times[inside])
        if end >= t_end:
            return out
        y, previous, k = solution.y[:, -1], solution.sol, k + 1


def open_loop_rhs(actuator, command, load=None):
    """Right-hand side ``f(t, x)`` of ``actuator`` driven by ``command(t)`` [V] under ``load(t)`` [N] (default 0).

    For checking a model against a bench measurement (``simulate --open-loop``).
    Returns ``(rhs, x0)`` with ``x0`` the model's state at rest under ``load(0)``.
    """
    model, p = actuator.model, actuator.parameters
    load = load or (lambda t: 0.0)

    def rhs(t, x):
        return list(model.derivatives(tuple(float(q) for q in x), float(command(t)), float(load(t)), 0.0, p))

    return rhs, np.array(actuator.initial_state(load(0.0)), dtype=float)


def reference_solution(scenario, controller, gains, times, plant: PlantParameters = PlantParameters(), *,
                       method: str = "LSODA", rtol: float = 1e-10, atol=None, **kwargs):
    """Tight-tolerance :func:`scipy.integrate.solve_ivp` solution of :func:`reference_rhs` at ``times`` [s].

    ``atol`` defaults to ``1e-12`` of each state's largest magnitude in a first,
    coarser solve (``rtol = 1e-7``), floored at 1e-18, so every state -- metres
    to pascals, and whatever units a user's controller uses -- is held to about
    twelve significant digits. With an ``actuator`` whose valve has a transport
    delay tau_d (``[valve] transport_delay``) the loop is a delay differential
    equation, solved by the method of steps (:func:`_method_of_steps`: the
    valve receives ``u(t - tau_d)``, 0 V before ``times[0] + tau_d``), both
    passes. Returns an object with ``.t`` and ``.y`` (shape (n_states,
    len(times))): scipy's solution, or for a delay the same two fields.
    """
    import types

    from scipy.integrate import solve_ivp

    times = np.asarray(times, dtype=float)
    span = (float(times[0]), float(times[-1]))
    actuator = kwargs.get("actuator")
    delay = actuator.transport_delay if actuator is not None and not actuator.is_paper else 0.0
    if delay > 0.0:
        make_rhs, command, y0 = reference_rhs(scenario, controller, gains, plant, with_command=True, **kwargs)

        def solve(rtol, atol, at=times):
            at = times if at is None else at

            def interval(rhs, piece, y):
                solution = solve_ivp(rhs, piece, y, method=method, rtol=rtol, atol=atol, dense_output=True)
                if not solution.success:
                    raise RuntimeError(f"reference solver failed on [{piece[0]:g}, {piece[1]:g}] s: "
                                       f"{solution.message}")
                return solution

            return types.SimpleNamespace(t=at, y=_method_of_steps(make_rhs, command, y0, at, delay, interval),
                                         success=True)
    else:
        rhs, y0 = reference_rhs(scenario, controller, gains, plant, **kwargs)

        def solve(rtol, atol, at=times):
            solution = solve_ivp(rhs, span, y0, method=method, t_eval=at, rtol=rtol, atol=atol)
            if not solution.success:
                raise RuntimeError(f"reference solver failed: {solution.message}")
            return solution
    if atol is None:
        try:
            coarse = solve(1e-7, 1e-12 * (1.0 + np.abs(y0)), None)     # every step of the solver
            scale = np.max(np.abs(coarse.y), axis=1)
        except RuntimeError:
            scale = np.abs(y0) + 1.0
        atol = np.maximum(1e-12 * scale, 1e-18)
    return solve(rtol, atol)
