"""The plant, observers and controllers as python-control I/O systems, interconnected by name.

Every update and output function below calls the plain numeric functions of
:mod:`ehss_design.model.dynamics` (the single source of the equations); nothing is
re-typed here. Systems are joined with :func:`control.interconnect` by signal
name.

Signals
-------
plant: states ``x_p, v, P_L``; inputs ``u, f_d``; outputs ``x1, x2, x3, P_L``
    (``x1 = x_p``, ``x2 = v``, ``x3`` = the acceleration of eq (1)).
observers (CFO, ESO, and the null observer of the PID loop): inputs
    ``x1, x2, x3, u``; outputs ``f_hat`` (then ``z1..z4`` for CFO/ESO).
controllers (BSMC, PID): inputs ``x1, x2, x3, xd, dxd, ddxd, dddxd`` (+ ``f_hat``
    for the BSMC); output ``u``.
closed loops: inputs ``xd, dxd, ddxd, dddxd, f_d``; outputs
    ``x1, x2, x3, u, f_hat, P_L``.

Modelling choices: the observers and the BSMC know only the nominal
``f_k = R1 x2`` and the constant nominal ``R2`` at ``P_L = 0``
(:func:`ehss_design.model.plant.jerk_coefficients`); ``x1, x2, x3`` are measured
exactly; the ESO uses the measured ``x2`` in ``f_k`` and ``x1`` alone for its
correction; ESO-BSMC is the same law and gains with the ESO's ``z4`` as the
estimate; the true plant is eqs (1)-(3) with the relative perturbation
``delta(t) = perturbation_amplitude * sin(perturbation_frequency t)`` (0.1 and
pi in Section 4; 0 by default here).
"""

import math

import control
import numpy as np

from ehss_design.model import dynamics
from ehss_design.errors import InputError
from ehss_design.design.observers import design_gains
from ehss_design.model.parameters import DEFAULT_BANDWIDTH, BSMCGains, CFOGains, ESOGains, PIDGains, PlantParameters, PATTERNS, check_choice, parse_number
from ehss_design.model.plant import jerk_coefficients

__all__ = [
    "PLANT_STATES",
    "PLANT_OUTPUTS",
    "OBSERVER_INPUTS",
    "CONTROLLER_INPUTS",
    "REFERENCE_INPUTS",
    "CLOSED_LOOP_INPUTS",
    "CLOSED_LOOP_OUTPUTS",
    "CONTROLLERS",
    "plant_system",
    "nominal_plant_system",
    "cfo_system",
    "eso_system",
    "null_observer_system",
    "bsmc_system",
    "pid_system",
    "closed_loop",
    "open_loop_at_input",
    "sinusoidal_perturbation",
    "scenario_response",
]

PLANT_STATES = ["x_p", "v", "P_L"]
PLANT_OUTPUTS = ["x1", "x2", "x3", "P_L"]
OBSERVER_INPUTS = ["x1", "x2", "x3", "u"]
REFERENCE_INPUTS = ["xd", "dxd", "ddxd", "dddxd"]
CONTROLLER_INPUTS = ["x1", "x2", "x3"] + REFERENCE_INPUTS
CLOSED_LOOP_INPUTS = REFERENCE_INPUTS + ["f_d"]
CLOSED_LOOP_OUTPUTS = ["x1", "x2", "x3", "u", "f_hat", "P_L"]
CONTROLLERS = ("cfo", "eso", "pid")
_OBSERVER_STATES = ["z1", "z2", "z3", "z4"]


def _plant_args(plant: PlantParameters):
    """Positional parameters of :func:`dynamics.plant_derivatives` after ``perturbation``."""
    R1 = jerk_coefficients(plant).R1
    return (plant.m, plant.A, plant.B, plant.beta_e, plant.V_t, plant.C_t, plant.k_t, plant.P_s, R1)


def _check_perturbation(amplitude, frequency):
    amplitude = parse_number("perturbation_amplitude", amplitude)
    frequency = parse_number("perturbation_frequency", frequency)
    if not math.isfinite(amplitude):
        raise InputError("perturbation_amplitude", amplitude, "must be finite")
    if not math.isfinite(frequency):
        raise InputError("perturbation_frequency", frequency, "must be finite")
    return amplitude, frequency


def _plant(plant, amplitude, frequency, u_name="u", name="plant"):
    args = _plant_args(plant)
    m, A, B = plant.m, plant.A, plant.B

    def updfcn(t, x, w, params):
        delta = amplitude * math.sin(frequency * t) if amplitude else 0.0
        return np.array(dynamics.plant_derivatives(float(x[0]), float(x[1]), float(x[2]),
                                                   float(w[0]), float(w[1]), delta, *args))

    def outfcn(t, x, w, params):
        x3 = dynamics.plant_acceleration(float(x[1]), float(x[2]), float(w[1]), m, A, B)
        return np.array([x[0], x[1], x3, x[2]], dtype=float)

    return control.nlsys(updfcn, outfcn, inputs=[u_name, "f_d"], outputs=PLANT_OUTPUTS,
                         states=PLANT_STATES, name=name)


def plant_system(plant: PlantParameters = PlantParameters(), *, perturbation_amplitude=0.0,
                 perturbation_frequency=math.pi) -> control.NonlinearIOSystem:
    """The physical plant, eqs (1)-(3), as a python-control ``NonlinearIOSystem``.

    Parameters
    ----------
    plant : PlantParameters
        Table 1 parameters [SI].
    perturbation_amplitude : float
        Amplitude of the relative perturbation ``delta(t)`` of Section 4
        (``Delta R1 = delta R1``, ``Delta R2 = delta R2``); 0.1 in the paper,
        0 (nominal plant) by default.
    perturbation_frequency : float
        Its angular frequency [rad/s] (pi in the paper).

    Returns
    -------
    control.NonlinearIOSystem
        States ``x_p`` [m], ``v`` [m/s], ``P_L`` [Pa]; inputs ``u`` [V],
        ``f_d`` [N]; outputs ``x1 = x_p``, ``x2 = v``, ``x3`` [m/s^2] (eq 1),
        ``P_L``. Right-hand side: :func:`ehss_design.model.dynamics.plant_derivatives`.
    """
    amplitude, frequency = _check_perturbation(perturbation_amplitude, perturbation_frequency)
    return _plant(plant, amplitude, frequency)


def nominal_plant_system(plant: PlantParameters = PlantParameters()) -> control.StateSpace:
    """The nominal jerk model (7) with ``f_u = 0``, the model the controllers are designed on.

    ``dx1 = x2, dx2 = x3, dx3 = R1 x2 + R2 u`` with ``R1`` and ``R2`` (at
    ``P_L = 0``) from :func:`ehss_design.model.plant.jerk_coefficients`. Inputs
    ``u, f_d`` (``f_d`` has no effect: it belongs to ``f_u``); outputs
    ``x1, x2, x3``. Used for the designed closed-loop poles.
    """
    jc = jerk_coefficients(plant)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, jc.R1, 0.0]])
    Bm = np.array([[0.0, 0.0], [0.0, 0.0], [jc.R2, 0.0]])
    return control.ss(A, Bm, np.eye(3), np.zeros((3, 2)), inputs=["u", "f_d"],
                      outputs=["x1", "x2", "x3"], states=["x1", "x2", "x3"], name="nominal_plant")


def cfo_system(gains: CFOGains, plant: PlantParameters = PlantParameters()) -> control.NonlinearIOSystem:
    """The compensation function observer, eq (9), as an I/O system.

    Inputs ``x1, x2, x3, u``; states ``z1..z4``; outputs ``f_hat`` (the estimate
    ``L e_c + z4`` of eq 9) and ``z1..z4``. Nominal ``f_k = R1 x2`` and ``R2`` at
    ``P_L = 0``. Right-hand side :func:`ehss_design.model.dynamics.cfo_derivatives`,
    estimate :func:`ehss_design.model.dynamics.cfo_estimate`.
    """
    if not isinstance(gains, CFOGains):
        raise InputError("gains", gains, "must be CFOGains")
    jc = jerk_coefficients(plant)
    g = (gains.l1, gains.l2, gains.l3)

    def updfcn(t, z, w, params):
        return np.array(dynamics.cfo_derivatives(*map(float, z), *map(float, w), *g,
                                                 gains.filter_gain, jc.R1, jc.R2))

    def outfcn(t, z, w, params):
        f_hat = dynamics.cfo_estimate(*map(float, z), float(w[0]), float(w[1]), float(w[2]), *g)
        return np.array([f_hat, *z], dtype=float)

    return control.nlsys(updfcn, outfcn, inputs=OBSERVER_INPUTS, outputs=["f_hat"] + _OBSERVER_STATES,
                         states=_OBSERVER_STATES, name="cfo")


def eso_system(gains: ESOGains, plant: PlantParameters = PlantParameters()) -> control.NonlinearIOSystem:
    """The fourth-order linear ESO as an I/O system (estimate ``z4``).

    Inputs ``x1, x2, x3, u`` (``x3`` unused: the ESO corrects with ``x1`` only
    and uses the measured ``x2`` in ``f_k = R1 x2``); states ``z1..z4``; outputs
    ``f_hat = z4`` and ``z1..z4``. Right-hand side
    :func:`ehss_design.model.dynamics.eso_derivatives`.
    """
    if not isinstance(gains, ESOGains):
        raise InputError("gains", gains, "must be ESOGains")
    jc = jerk_coefficients(plant)
    g = (gains.le1, gains.le2, gains.le3, gains.le4)

    def updfcn(t, z, w, params):
        return np.array(dynamics.eso_derivatives(*map(float, z), float(w[0]), float(w[1]), float(w[3]),
                                                 *g, jc.R1, jc.R2))

    def outfcn(t, z, w, params):
        return np.array([z[3], *z], dtype=float)

    return control.nlsys(updfcn, outfcn, inputs=OBSERVER_INPUTS, outputs=["f_hat"] + _OBSERVER_STATES,
                         states=_OBSERVER_STATES, name="eso")


def null_observer_system() -> control.NonlinearIOSystem:
    """The PID loop's "observer": same inputs as the CFO/ESO, output ``f_hat = 0``, no states."""
    return control.nlsys(None, lambda t, x, w, params: np.zeros(1), inputs=OBSERVER_INPUTS,
                         outputs=["f_hat"], name="no_observer")


def _check_u_max(u_max):
    u_max = parse_number("u_max", u_max)
    if not u_max > 0:
        raise InputError("u_max", u_max, "must be > 0 (inf for no limit)")
    return u_max


def bsmc_system(bsmc: BSMCGains = BSMCGains(), plant: PlantParameters = PlantParameters(), *,
                u_max=math.inf) -> control.NonlinearIOSystem:
    """The backstepping sliding mode law (37) as a static I/O system.

    Inputs ``x1, x2, x3, xd, dxd, ddxd, dddxd, f_hat``; output ``u`` [V], clipped
    to ``+-u_max``. Law :func:`ehss_design.model.dynamics.bsmc_control` with the
    nominal ``f_k = R1 x2`` and ``R2`` at ``P_L = 0``.
    """
    jc = jerk_coefficients(plant)
    u_max = _check_u_max(u_max)
    g = (bsmc.k1, bsmc.k2, bsmc.k3, bsmc.c1, bsmc.c2)

    def outfcn(t, x, w, params):
        u = dynamics.bsmc_control(*map(float, w), *g, jc.R1, jc.R2)
        return np.array([dynamics.saturate(u, u_max)])

    return control.nlsys(None, outfcn, inputs=CONTROLLER_INPUTS + ["f_hat"], outputs=["u"], name="bsmc")


def pid_system(pid: PIDGains = PIDGains(), *, u_max=math.inf) -> control.NonlinearIOSystem:
    """The PID baseline ``u = kp e + ki int(e) + kd de/dt``, ``e = x_d - x1``, as an I/O system.

    Inputs ``x1, x2, x3, xd, dxd, ddxd, dddxd`` (the BSMC's, so the loops are
    wired alike; ``x3, ddxd, dddxd`` unused); state ``integral`` [m s] with
    derivative ``e``; output ``u`` [V], clipped to ``+-u_max``. Law
    :func:`ehss_design.model.dynamics.pid_control` (derivative from the measured ``x2``).
    """
    u_max = _check_u_max(u_max)

    def updfcn(t, x, w, params):
        return np.array([float(w[3]) - float(w[0])])

    def outfcn(t, x, w, params):
        u = dynamics.pid_control(float(w[0]), float(w[1]), float(w[3]), float(w[4]), float(x[0]),
                                 pid.kp, pid.ki, pid.kd)
        return np.array([dynamics.saturate(u, u_max)])

    return control.nlsys(updfcn, outfcn, inputs=CONTROLLER_INPUTS, outputs=["u"], states=["integral"],
                         name="pid")


def _blocks(controller, plant, bandwidth, pattern, bsmc, pid, u_max):
    """Observer and control-law blocks of one closed loop."""
    check_choice("controller", controller, CONTROLLERS)
    check_choice("pattern", pattern, PATTERNS)
    if controller == "pid":
        return [null_observer_system(), pid_system(pid, u_max=u_max)]
    gains = design_gains(controller, bandwidth, pattern)
    observer = cfo_system(gains, plant) if controller == "cfo" else eso_system(gains, plant)
    return [observer, bsmc_system(bsmc, plant, u_max=u_max)]


def _join(blocks, plant_block, inputs, outputs, name):
    present = {name for block in blocks for name in block.output_labels}
    ignore = [s for s in _OBSERVER_STATES if s in present and s not in outputs]
    return control.interconnect([plant_block, *blocks], inplist=inputs, outlist=outputs,
                                inputs=inputs, outputs=outputs, ignore_outputs=ignore or None,
                                name=name)


def closed_loop(controller: str, plant: PlantParameters = PlantParameters(), *, bandwidth=DEFAULT_BANDWIDTH,
                pattern="paper", bsmc: BSMCGains = BSMCGains(), pid: PIDGains = PIDGains(),
                perturbation_amplitude=0.0, perturbation_frequency=math.pi, u_max=math.inf,
                plant_model="physical") -> control.InterconnectedSystem:
    """One closed loop (CFO-BSMC, ESO-BSMC or PID) joined by signal name.

    Parameters
    ----------
    controller : {"cfo", "eso", "pid"}
        CFO-BSMC, ESO-BSMC (same law and gains, estimate ``z4``) or PID.
    plant : PlantParameters
    bandwidth : float
        Observer bandwidth ``omega`` [rad/s] (Remark 1); ignored for PID.
    pattern : {"paper", "equal", "butterworth"}
        Observer pole pattern.
    bsmc, pid : BSMCGains, PIDGains
        Controller gains (defaults: Section 4).
    perturbation_amplitude, perturbation_frequency : float
        ``delta(t)`` of the true plant (see :func:`plant_system`).
    u_max : float
        Valve command limit [V] (``inf``: none).
    plant_model : {"physical", "nominal"}
        The true plant (1)-(3), or the nominal jerk model (7) with ``f_u = 0``
        (:func:`nominal_plant_system`; then the output ``P_L`` is absent).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``xd, dxd, ddxd, dddxd`` (reference [m] and its first three
        derivatives) and ``f_d`` [N]; outputs ``x1, x2, x3, u, f_hat, P_L``
        (``f_hat = 0`` for PID). States: the plant's, then the observer's
        ``z1..z4`` or the PID ``integral``.
    """
    blocks = _blocks(controller, plant, bandwidth, pattern, bsmc, pid, u_max)
    if plant_model == "physical":
        plant_block = plant_system(plant, perturbation_amplitude=perturbation_amplitude,
                                   perturbation_frequency=perturbation_frequency)
        outputs = CLOSED_LOOP_OUTPUTS
    elif plant_model == "nominal":
        plant_block = nominal_plant_system(plant)
        outputs = CLOSED_LOOP_OUTPUTS[:-1]
    else:
        raise InputError("plant_model", plant_model, "must be physical or nominal")
    return _join(blocks, plant_block, CLOSED_LOOP_INPUTS, outputs, f"{controller}_closed_loop")


def open_loop_at_input(controller: str, plant: PlantParameters = PlantParameters(), *, bandwidth=DEFAULT_BANDWIDTH,
                       pattern="paper", bsmc: BSMCGains = BSMCGains(), pid: PIDGains = PIDGains(),
                       u_max=math.inf) -> control.InterconnectedSystem:
    """The loop of :func:`closed_loop` broken at the plant input.

    The plant is driven by the external input ``u_p`` instead of the
    controller's ``u``; the observer still receives the controller's own ``u``
    (as it would in an implementation). Inputs ``u_p, xd, dxd, ddxd, dddxd,
    f_d``; outputs ``u, x1, x2, x3, f_hat, P_L``. Linearised, the loop transfer
    function is ``L = -du/du_p`` (negative-feedback convention).
    """
    blocks = _blocks(controller, plant, bandwidth, pattern, bsmc, pid, u_max)
    plant_block = _plant(plant, 0.0, math.pi, u_name="u_p")
    outputs = ["u", "x1", "x2", "x3", "f_hat", "P_L"]
    return _join(blocks, plant_block, ["u_p"] + CLOSED_LOOP_INPUTS, outputs, f"{controller}_open_loop")


def sinusoidal_perturbation(scenario) -> tuple:
    """``(amplitude, frequency)`` of a scenario's ``delta(t) = a sin(w t)`` [-, rad/s].

    :func:`plant_system` takes the perturbation in that form; ``delta = 0``
    gives ``(0.0, pi)``. Any other form is an :class:`InputError`.
    """
    import sympy as sp

    from ehss_design.model.symbolic import t

    delta = sp.sympify(scenario.expressions()["delta"])
    if delta == 0:
        return 0.0, math.pi
    a, w = sp.Wild("a", exclude=[t]), sp.Wild("w", exclude=[t])
    match = delta.match(a * sp.sin(w * t))
    if not match or not match[a].is_number or not match[w].is_number:
        raise InputError(f"scenario {scenario.name}: perturbation", scenario.perturbation,
                         "the python-control plant takes only a sin(w t)")
    return float(match[a]), float(match[w])


def scenario_response(scenario, controller: str, times, plant: PlantParameters = PlantParameters(), *,
                      method: str = "LSODA", rtol: float = 1e-8, **loop_options):
    """python-control ``input_output_response`` of :func:`closed_loop` for a scenario.

    The closed loop gets the scenario's perturbation, the reference and its
    derivatives and ``f_d`` as inputs on ``times`` [s], and starts at rest
    (``P_L(0) = f_d(0)/A``, every other state zero), as the engine does.
    ``loop_options`` go to :func:`closed_loop`.

    Returns
    -------
    (loop, response) : (control.InterconnectedSystem, control.TimeResponseData)
    """
    from ehss_design.model.scenarios import SIGNALS

    amplitude, frequency = sinusoidal_perturbation(scenario)
    loop = closed_loop(controller, plant, perturbation_amplitude=amplitude,
                       perturbation_frequency=frequency, **loop_options)
    signals = scenario.signals(times)
    inputs = signals[[SIGNALS.index(name) for name in CLOSED_LOOP_INPUTS]]
    x0 = np.zeros(loop.nstates)
    pressure = next(i for i, label in enumerate(loop.state_labels) if label.endswith("P_L"))
    x0[pressure] = dynamics.load_pressure_at_rest(signals[SIGNALS.index("f_d"), 0], plant.A)
    response = control.input_output_response(loop, times, inputs, x0, solve_ivp_method=method,
                                             solve_ivp_kwargs={"rtol": rtol})
    return loop, response
