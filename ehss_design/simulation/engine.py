"""Fixed-step integration of the nonlinear closed loop: single runs and parallel batches.

The engine integrates the physical plant of eqs (1)-(3) (states ``x_p, v,
P_L``) with a registered controller's states by the classical fourth-order
Runge-Kutta method at a fixed step. The loop is a kernel generated from the
controller's definition and compiled with numba
(:mod:`ehss_design.simulation.kernels`); nothing of the controller is re-typed
here.

Integrator and accuracy
-----------------------
RK4 at ``h = DEFAULT_STEP = 1e-4 s`` (equal to the metrics' sampling period
``T_s``). The fastest closed-loop modes of the paper's design are the observer
poles at ``4 omega = 1800 rad/s``, the sliding-surface mode near ``-(k2 + c2) =
-2100 rad/s`` and the CFO's algebraic feedthrough (up to about 6000 rad/s at
large load pressure), so ``|h lambda| <= 0.6``, well inside RK4's stability
interval (2.78) and in its accurate range. The tests check the position
against :func:`ehss_design.simulation.reference.reference_solution` (scipy
``LSODA``, ``rtol = 1e-10``) on the same equations: the difference over Case 2
must stay below 1e-9 m (measured: about 4e-11 m).

Reference signals are evaluated once on the grid of the RK stages (every half
step) with numpy-vectorised sympy functions and passed to the kernel as an
array; the grid is cached per (scenario, step, duration).

Modelling choices
-----------------
* True plant: eqs (1)-(3), valve flow ``k_t u sqrt(P_s - P_L sign u)`` (radicand
  clipped at 0, recorded as a validity violation), perturbation
  ``dddx_p += delta(t) (R1 x2 + R2(P_L, u) u)`` (Section 4).
* Controllers know only ``f_k = R1 x2`` and the constant nominal ``R2`` at
  ``P_L = 0`` (:func:`ehss_design.model.jerk_form.jerk_coefficients`) of the
  *nominal* plant (by default the true plant's parameters).
* ``x1, x2, x3`` are measured (``x3`` from eq (1)), optionally with seeded
  Gaussian noise held over each step (continuous controller) or each sample.
* Initial state: at rest, ``x_p = v = 0``, ``P_L = f_d(0)/A``; the controller's
  states from its ``initial_state`` (zeros for every built-in one).
* Sampled-data option: the controller of :mod:`ehss_design.design.discrete`
  (measurements sampled, command held every ``sample_period``, state advanced by
  the chosen discretisation); the plant is integrated between samples.

Batch API
---------
:func:`simulate_batch` runs many closed loops of one scenario on every core
(threads calling the same compiled kernel, which releases the GIL) without
storing trajectories, and returns per-run metric arrays and failure flags (no
exception for a diverging run).
"""

import concurrent.futures
import dataclasses
import functools
import math
import os

import numpy as np

from ehss_design.design import registry
from ehss_design.design.discrete import DEFAULT_METHOD, METHODS as DISCRETE_METHODS, discretize_with_gains, windup_signs
from ehss_design.errors import ComputationError, InputError
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters, check_choice, parse_number
from ehss_design.model.schema import MAX_STEPS
from ehss_design.model.sensors import check_served
from ehss_design.results import Result
from ehss_design.simulation import kernels

__all__ = [
    "DEFAULT_STEP",
    "plant_arguments",
    "steps_per_period",
    "DEFAULT_OUTPUT_PERIOD",
    "OUTPUT_COLUMNS",
    "DIVERGENCE_LIMITS",
    "MAX_SAMPLES",
    "EngineOptions",
    "EngineRun",
    "BatchRun",
    "BatchResult",
    "SimulationDiverged",
    "run",
    "simulate_batch",
    "scenario_options",
    "signal_grid",
    "warm_up",
]

#: Default RK4 step [s].
DEFAULT_STEP = 1e-4
#: Sampling period of the stored trajectories and of the metrics, ``T_s`` [s] (Section 4).
DEFAULT_OUTPUT_PERIOD = 1e-4
OUTPUT_COLUMNS = kernels.OUTPUT_COLUMNS
#: A state beyond these is "absurd" and stops the run: ``|x_p|`` [m] (or 10 strokes, if larger),
#: ``|v|`` [m/s], ``|P_L| / P_s`` [-].
DIVERGENCE_LIMITS = {"position_m": 10.0, "velocity_m_s": 100.0, "pressure_ratio": 100.0}
#: Largest number of stored output samples of one run (9 columns of 8 bytes: 360 MB): one a step
#: and the one at t = 0, so the step limit governs.
MAX_SAMPLES = MAX_STEPS + 1

_A = {name: i for i, name in enumerate(kernels.ACCUMULATORS)}


class SimulationDiverged(ComputationError):
    """A run left the physically meaningful range (non-finite or absurd state).

    Attributes
    ----------
    controller : str
    time : float
        Simulation time [s] at which the state became non-finite or absurd.
    scenario : str
    """

    def __init__(self, controller: str, time: float, scenario: str = ""):
        self.controller = controller
        self.time = float(time)
        self.scenario = scenario
        limits = ", ".join(f"{k} {v:g}" for k, v in DIVERGENCE_LIMITS.items())
        super().__init__(f"{controller} run of {scenario or 'scenario'} diverged at t = {self.time:.6g} s "
                         f"(non-finite state or beyond {limits})")


def _positive(field, value, allow_zero=False, allow_inf=False, high=None):
    number = parse_number(field, value)
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        raise InputError(field, value, "must be finite")
    if number < 0 or (number == 0 and not allow_zero):
        raise InputError(field, value, "must be >= 0" if allow_zero else "must be > 0")
    if high is not None and number > high:
        raise InputError(field, value, f"must be <= {high:g}")
    return number


def steps_per_period(field, period, step) -> int:
    """``period / step`` as a positive integer, or an InputError naming ``field`` when it is not one."""
    ratio = period / step
    k = int(round(ratio))
    if k < 1 or abs(ratio - k) > 1e-9 * max(1.0, ratio):
        raise InputError(field, period, f"must be a positive integer multiple of the step {step:g} s")
    return k


@dataclasses.dataclass(frozen=True)
class EngineOptions(Result):
    """Numerical and modelling options of a run, validated on construction.

    Parameters
    ----------
    duration : float
        Simulated time [s] (Section 4: 10 s).
    step : float
        RK4 step ``h`` [s] (default :data:`DEFAULT_STEP`).
    output_period : float
        Sampling period ``T_s`` of the stored signals and of the metrics [s]
        (default 1e-4 s); an integer multiple of ``step``.
    u_max : float
        Valve command limit ``|u| <= u_max`` [V]; ``inf`` means no limit.
    noise_std : tuple of 3 floats
        Standard deviations of Gaussian measurement noise on ``x1`` [m],
        ``x2`` [m/s], ``x3`` [m/s^2]; zeros mean exact measurements.
    seed : int
        Seed of the noise (a counter-based generator: the same seed gives the
        same noise in single and batch runs).
    sample_period : float
        Controller sampling period ``T_s`` [s] (zero-order hold); ``0`` means a
        continuous controller. An integer multiple of ``step``.
    discretization : {"euler", "foh", "tustin", "zoh"}
        How the sampled controller advances its state (:mod:`ehss_design.design.discrete`).
    computation_delay : int
        Whole samples between reading the measurements and applying the command
        they give (0..10; 1: read-compute-write, the usual timing). The controller's
        own state update uses its command at once, as the exported code does; the
        valve is centred until the first command reaches it. Ignored by a
        continuous controller.

    Raises
    ------
    InputError
        For a bad value, or more than :data:`~ehss_design.model.schema.MAX_STEPS`
        steps or :data:`MAX_SAMPLES` stored samples (checked before anything is
        allocated).
    """

    duration: float = 10.0
    step: float = DEFAULT_STEP
    output_period: float = DEFAULT_OUTPUT_PERIOD
    u_max: float = math.inf
    noise_std: tuple = (0.0, 0.0, 0.0)
    seed: int = 0
    sample_period: float = 0.0
    discretization: str = DEFAULT_METHOD
    computation_delay: int = 0

    def __post_init__(self):
        setattr_ = object.__setattr__
        delay = self.computation_delay
        if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or not 0 <= delay <= kernels.MAX_DELAY:
            raise InputError("computation_delay", delay,
                             f"must be a whole number of samples in 0..{kernels.MAX_DELAY}")
        setattr_(self, "computation_delay", int(delay))
        setattr_(self, "duration", _positive("duration", self.duration, high=1e6))
        setattr_(self, "step", _positive("step", self.step, high=1.0))
        setattr_(self, "output_period", _positive("output_period", self.output_period, high=1e6))
        setattr_(self, "u_max", _positive("u_max", self.u_max, allow_inf=True))
        setattr_(self, "sample_period", _positive("sample_period", self.sample_period, allow_zero=True, high=1e6))
        noise = self.noise_std
        if isinstance(noise, (int, float)) and not isinstance(noise, bool):
            noise = (noise, noise, noise)
        if not isinstance(noise, (list, tuple)) or len(noise) != 3:
            raise InputError("noise_std", self.noise_std, "must be three standard deviations (x1, x2, x3)")
        setattr_(self, "noise_std", tuple(_positive(f"noise_std[{i}]", v, allow_zero=True, high=1e6)
                                          for i, v in enumerate(noise)))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or \
                not 0 <= self.seed < 2**63:
            raise InputError("seed", self.seed, "must be an integer in 0..2^63-1")
        setattr_(self, "seed", int(self.seed))
        check_choice("discretization", self.discretization, DISCRETE_METHODS)
        if self.step > self.output_period:
            raise InputError("step", self.step, f"must not exceed the output period {self.output_period:g} s")
        steps = self.duration / self.step
        if steps > MAX_STEPS:
            raise InputError("duration", self.duration,
                             f"needs {steps:.4g} steps of {self.step:g} s; the limit is {MAX_STEPS} "
                             "(shorten the run or raise the step)")
        self.out_every
        self.hold_steps
        if self.n_steps < self.out_every:
            raise InputError("duration", self.duration, "must cover at least one output period")
        samples = self.n_steps // self.out_every + 1
        if samples > MAX_SAMPLES:
            raise InputError("output_period", self.output_period,
                             f"stores {samples} samples; the limit is {MAX_SAMPLES} (raise the period)")

    @property
    def out_every(self) -> int:
        """Steps per output sample."""
        return steps_per_period("output_period", self.output_period, self.step)

    @property
    def hold_steps(self) -> int:
        """Steps per controller sample (0: continuous)."""
        if self.sample_period == 0:
            return 0
        return steps_per_period("sample_period", self.sample_period, self.step)

    @property
    def noisy(self) -> bool:
        """Whether any measurement has noise (the engine then runs its noisy kernel)."""
        return any(sd > 0 for sd in self.noise_std)

    @property
    def kernel_variant(self) -> dict:
        """Which kernel runs these options: ``{"sampled": ..., "noisy": ...}`` for :mod:`kernels`' functions."""
        return {"sampled": bool(self.hold_steps), "noisy": self.noisy}

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps (``duration`` rounded down to whole output periods)."""
        return int(math.floor(self.duration / self.output_period + 1e-9)) * self.out_every

    def replace(self, **changes) -> "EngineOptions":
        """A copy with ``changes`` (field name -> value)."""
        return dataclasses.replace(self, **changes)

    def settings(self) -> dict:
        """Everything needed to reproduce the numerics, JSON-safe."""
        return {
            "solver": "classical Runge-Kutta 4 (fixed step, numba kernel generated from the controller)",
            "step_s": self.step,
            "duration_s": self.n_steps * self.step,
            "output_period_s": self.output_period,
            "u_max_V": self.u_max,
            "noise_std": {"x1_m": self.noise_std[0], "x2_m_s": self.noise_std[1],
                          "x3_m_s2": self.noise_std[2]},
            "seed": self.seed,
            "sample_period_s": self.sample_period,
            "discretization": self.discretization if self.sample_period else None,
            **({"computation_delay_samples": self.computation_delay} if self.sample_period else {}),
        }


@functools.lru_cache(maxsize=8)
def _cached_grid(scenario, step, n_steps) -> np.ndarray:
    times = np.arange(2 * n_steps + 1) * (0.5 * step)
    grid = np.ascontiguousarray(scenario.signals(times))
    grid.setflags(write=False)
    return grid


def signal_grid(scenario, options: EngineOptions) -> np.ndarray:
    """Scenario signals at every RK stage time ``j h / 2`` (cached per scenario and grid)."""
    return _cached_grid(scenario, options.step, options.n_steps)


def plant_arguments(plant: PlantParameters) -> tuple:
    """The true plant's parameters in the order :func:`ehss_design.model.plant.plant_derivatives` takes them.

    ``(m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)``, SI units; ``R1`` of the derived jerk form.
    """
    return (plant.m, plant.A, plant.B, plant.beta_e, plant.V_t, plant.C_t, plant.k_t, plant.P_s,
            jerk_coefficients(plant).R1)


def _plant_vector(plant: PlantParameters) -> tuple:
    """The kernels' plant tuple: :func:`plant_arguments`, then the divergence and half-stroke limits [m]."""
    return _floats([*plant_arguments(plant), max(DIVERGENCE_LIMITS["position_m"], 10.0 * plant.stroke),
                    plant.stroke / 2.0])


def _floats(values) -> tuple:
    """A tuple of Python floats (one numba type whatever the values' types: no recompilation)."""
    return tuple(float(v) for v in values)


def _prepare(controller, gains, nominal, options):
    """Kernel arguments of one controller: gains, model, discrete matrices, windup signs, options."""
    controller = registry.get(controller)
    gains = registry.ControllerGains.build(controller, gains)   # another controller's gains are refused
    jc = jerk_coefficients(nominal)
    model = registry.NominalModel(jc.R1, jc.R2)
    nz = len(controller.states)
    Ad, Bd = np.zeros((max(nz, 1), max(nz, 1))), np.zeros((max(nz, 1), 15))   # Bd[:, 8:]: the correction K
    mode = 0.0
    linear = None
    if options.sample_period or controller.integrators:   # only the sampled controller and anti-windup need it
        try:
            linear = registry.linear_part(controller.name, gains.values, model)
        except registry.NotLinear:
            linear = None
    if options.sample_period:
        sampled = discretize_with_gains(controller, gains, model, options.sample_period,
                             options.discretization if linear is not None else "euler", options.u_max)
        if sampled.linear:
            Ad[:nz, :nz], Bd[:nz, :8], Bd[:nz, 8:] = sampled.Ad, sampled.Bd, sampled.correction
            mode = 1.0
        else:
            mode = 2.0
    W = windup_signs(controller, linear) if controller.integrators else np.zeros(max(nz, 1))
    opts = _floats([options.u_max if math.isfinite(options.u_max) else 0.0, *options.noise_std, mode,
                    1.0 if controller.estimates_disturbance else 0.0, options.computation_delay])
    return controller, gains, _floats(gains.vector()), _floats([model.R1, model.R2]), Ad, Bd, _floats(W), opts


@dataclasses.dataclass(frozen=True)
class EngineRun(Result):
    """Raw output of one engine run.

    Attributes
    ----------
    controller : str
    scenario : Scenario
    options : EngineOptions
    gains : ControllerGains
    outputs : numpy.ndarray, shape (N + 1, 9)
        Columns :data:`OUTPUT_COLUMNS` at ``t_i = i T_s``: time [s], position
        ``x1`` [m], velocity ``x2`` [m/s], acceleration ``x3`` [m/s^2], load
        pressure ``P_L`` [Pa], applied command ``u`` [V], unsaturated command
        [V], estimate ``fhat_u`` [m/s^3] (0 without one) and the true lumped
        disturbance ``f_u`` [m/s^3] (eqs 6-7 against the nominal model).
    reference : numpy.ndarray, shape (8, N + 1)
        The scenario signals (:data:`~ehss_design.model.scenarios.SIGNALS`) at ``t_i``.
    accumulators : numpy.ndarray
        In-loop sums (metrics and validity) of the compiled run.
    states : numpy.ndarray, shape (N + 1, n), or None
        The actuator model's states at ``t_i`` (columns :attr:`state_names`); None for the
        paper's model, whose states are the outputs ``x1, x2, P_L``.
    state_names : tuple of str
    actuator : str
        The plant model the run integrated (:mod:`ehss_design.model.actuators`).
    """

    controller: str
    scenario: object
    options: EngineOptions
    gains: object
    outputs: np.ndarray
    reference: np.ndarray
    accumulators: np.ndarray
    states: np.ndarray = None
    state_names: tuple = ("x_p", "v", "P_L")
    actuator: str = "paper"

    def column(self, name) -> np.ndarray:
        """One output column by name (see :data:`OUTPUT_COLUMNS`)."""
        return self.outputs[:, OUTPUT_COLUMNS.index(name)]

    def validity(self) -> dict:
        """Physical validity of the run (pressure limit, saturation, stroke), JSON-safe."""
        return _validity(self.accumulators, self.options)


def _validity(acc, options) -> dict:
    steps = max(acc[_A["steps"]], 1.0)
    first_p, first_s, first_x = acc[_A["p_first"]], acc[_A["sat_first"]], acc[_A["x_first"]]
    return {
        "pressure_limit_reached": bool(first_p >= 0),
        "pressure_limit_first_time_s": float(first_p) if first_p >= 0 else None,
        "pressure_limit_fraction": float(acc[_A["p_count"]] / steps),
        "max_abs_P_L_over_P_s": float(acc[_A["p_max"]]),
        "saturated": bool(first_s >= 0),
        "saturation_first_time_s": float(first_s) if first_s >= 0 else None,
        "saturation_fraction": float(acc[_A["sat_count"]] / (steps + 1.0)),
        "u_max_V": options.u_max,
        "stroke_exceeded": bool(first_x >= 0),
        "stroke_first_time_s": float(first_x) if first_x >= 0 else None,
        "max_abs_x_p_over_half_stroke": float(acc[_A["x_max"]]),
    }


def scenario_options(scenario, options):
    """``options`` with the scenario's own duration (when it has one); an error names the scenario."""
    if scenario.duration is not None and scenario.duration != options.duration:
        try:
            return options.replace(duration=scenario.duration)
        except InputError as exc:
            raise InputError(f"scenario {scenario.name}: {exc.field}", exc.value, exc.reason) from None
    return options


def run(scenario, controller, gains, plant: PlantParameters = PlantParameters(), *,
        nominal: PlantParameters = None, options: EngineOptions = EngineOptions(), actuator=None) -> EngineRun:
    """Integrate one closed-loop run.

    Parameters
    ----------
    scenario : Scenario
        A scenario's own ``duration`` (when set) replaces ``options.duration``.
    controller : str or Controller
        A registered controller.
    gains : ControllerGains or mapping
        Its gains (e.g. ``design.gains("cfo")``).
    plant : PlantParameters
        The true plant.
    nominal : PlantParameters, optional
        The model the controller knows (``R1``, ``R2`` at ``P_L = 0``); default ``plant``.
    options : EngineOptions
    actuator : ehss_design.model.actuators.Actuator, optional
        The true plant as an actuator model (e.g. ``design.actuator``); the
        paper's lumped model (the default) runs on ``plant``. ``plant`` then
        gives only the position limits and the supply pressure of the validity checks.

    Returns
    -------
    EngineRun

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite or absurd (:data:`DIVERGENCE_LIMITS`).
    """
    from ehss_design.model.scenarios import resolve

    scenario = resolve(scenario)
    options = scenario_options(scenario, options)
    controller, gains, G, M, Ad, Bd, W, opts = _prepare(controller, gains, nominal or plant, options)
    if actuator is not None and not actuator.is_paper:
        return _run_actuator(scenario, controller, gains, plant, G, M, Ad, Bd, W, opts, options, actuator)
    S = signal_grid(scenario, options)
    n_out = options.n_steps // options.out_every + 1
    out = np.empty((n_out, len(OUTPUT_COLUMNS)))
    acc = np.zeros(kernels.N_ACC)
    status = kernels.kernel(controller, **options.kernel_variant)(
        S, options.step, options.n_steps, options.out_every, options.hold_steps, _plant_vector(plant), G, M, Ad, Bd,
        W, opts, options.seed, 0, True, out, acc)
    if status != 0:
        out[int(acc[_A["steps"]]) // options.out_every + 1:] = np.nan   # the samples never reached
        raise SimulationDiverged(controller.name, acc[_A["fail_t"]], scenario.name)
    reference = S[:, ::2 * options.out_every]
    return EngineRun(controller.name, scenario, options, gains, out, reference, acc)


def _actuator_options(opts, actuator) -> tuple:
    """The actuator kernels' ``opts`` (:mod:`ehss_design.simulation.actuator_kernels`) from the paper's kernels'."""
    sensors = actuator.sensors
    sd3 = opts[3]
    if actuator.acceleration_from_pressures and sensors.get("pressure_noise", 0.0) > 0.0:
        # independent noise sigma_p on each pressure gives x3 noise of sd sqrt(A1^2 + A2^2) sigma_p / m
        p = actuator.parameters
        extra = sensors["pressure_noise"] * math.hypot(p.A1, p.A2) / p.m
        sd3 = math.hypot(sd3, extra)
    return _floats([opts[0], opts[1], opts[2], sd3, opts[5], 1.0 if actuator.acceleration_from_pressures else 0.0,
                    sensors.get("position_resolution", 0.0), opts[4], opts[6], 0.0])


def _transport_delay_steps(actuator, options) -> int:
    """``[valve] transport_delay`` in whole RK4 steps; a fractional step is refused.

    Both kernels hold the delay as a line of past commands
    (:mod:`ehss_design.simulation.actuator_kernels`): the sampled one the held
    command of ``lag`` steps ago, the continuous one the command its controller
    computed at the same Runge-Kutta stage ``lag`` steps ago.
    """
    delay = actuator.transport_delay
    if delay <= 0.0:
        return 0
    steps = delay / options.step
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise InputError("valve.transport_delay", delay, f"must be a whole number of simulation steps "
                         f"({options.step:g} s) in a simulation ({steps:.6g} steps)")
    if round(steps) > MAX_DELAY_STEPS:
        raise InputError("valve.transport_delay", delay, f"is {round(steps)} steps; the limit is {MAX_DELAY_STEPS}")
    return int(round(steps))


#: The longest transport delay a simulation holds [RK4 steps] (its delay line is allocated per run).
MAX_DELAY_STEPS = 1_000_000


def _check_actuator_step(actuator, options) -> None:
    """Refuse a step at which the smoothed Coulomb/Stribeck friction is too stiff for RK4 (see its docstring)."""
    p = actuator.parameters
    if not hasattr(p, "v_eps"):
        return
    stiffness = (p.F_c + p.F_s) / (p.m * p.v_eps)   # |d(dv/dt)/dv| of the friction at rest [1/s]
    if options.step * stiffness > 1.0:
        raise InputError("friction.smoothing_velocity", p.v_eps,
                         f"makes the friction at rest a {stiffness:.4g} 1/s mode, too stiff for the RK4 step "
                         f"{options.step:g} s (needs step x (coulomb + stribeck) / (m v_eps) <= 1): raise it to at "
                         f"least {options.step * (p.F_c + p.F_s) / p.m:.3g} m/s or shorten the step")


def _run_actuator(scenario, controller, gains, plant, G, M, Ad, Bd, W, opts, options, actuator) -> EngineRun:
    from ehss_design.simulation import actuator_kernels

    _check_actuator_step(actuator, options)
    S = signal_grid(scenario, options)
    n_out = options.n_steps // options.out_every + 1
    out = np.empty((n_out, len(OUTPUT_COLUMNS)))
    states = np.empty((n_out, len(actuator.model.states)))
    acc = np.zeros(kernels.N_ACC)
    Q, aopts = _floats(actuator.parameters), _actuator_options(opts, actuator)
    lag = _transport_delay_steps(actuator, options)
    aopts = aopts[:-1] + (float(lag),)
    sensors = actuator.sensor_filter
    check_served(controller, sensors)
    F = (0.0,) if sensors.direct else sensors.flat()
    if options.hold_steps:
        kernel = actuator_kernels.kernel(controller, actuator.model, sampled=True, sensors=sensors)
        status = kernel(S, options.step, options.n_steps, options.out_every, options.hold_steps, _plant_vector(plant),
                        Q, G, M, Ad, Bd, W, aopts, F, options.seed, 0, True, out, states, acc)
    else:
        kernel = actuator_kernels.kernel(controller, actuator.model, noisy=options.noisy, sensors=sensors,
                                         delayed=lag > 0)
        status = kernel(S, options.step, options.n_steps, options.out_every, _plant_vector(plant),
                        Q, G, M, W, aopts, F, options.seed, 0, True, out, states, acc)
    if status != 0:
        reached = int(acc[_A["steps"]]) // options.out_every + 1
        out[reached:] = np.nan
        states[reached:] = np.nan
        raise SimulationDiverged(controller.name, acc[_A["fail_t"]], scenario.name)
    reference = S[:, ::2 * options.out_every]
    return EngineRun(controller.name, scenario, options, gains, out, reference, acc, states,
                     actuator.model.state_names, actuator.name)


def warm_up(controllers=None) -> float:
    """Compile (or load from the cache) the kernels of ``controllers`` (default: every registered one) [s].

    Each kernel runs once on dummy arguments when it is loaded
    (:func:`ehss_design.simulation.kernels.compile_kernel`); nothing else is
    done, so the time returned is the compilation a fresh install pays before
    its first simulation (designing gains is not part of it).
    """
    return kernels.precompile(list(controllers or registry.names()))


# ------------------------------------------------------------------------- batch

@dataclasses.dataclass(frozen=True)
class BatchRun:
    """One run of a batch: a controller with its gains on a true plant, against a nominal model."""

    controller: str
    gains: object
    plant: PlantParameters
    nominal: PlantParameters = None


@dataclasses.dataclass(frozen=True)
class BatchResult(Result):
    """Per-run metrics of :func:`simulate_batch` (arrays of length ``n_runs``).

    Attributes
    ----------
    mae, rmse_eq47, rmse, itae_eq48, itae, max_abs_error : numpy.ndarray
        Tracking metrics as in :mod:`ehss_design.simulation.metrics` (eqs 46-48 and
        the standard definitions) of ``e1 = x1 - x_d`` sampled every ``T_s`` [m, m s, m s^2].
    estimation_rms, estimation_max : numpy.ndarray
        RMS and maximum of ``f_u - fhat_u`` [m/s^3] (NaN without an estimate).
    control_rms, control_peak : numpy.ndarray
        RMS and largest ``|u|`` [V].
    pressure_limit_reached, saturated, stroke_exceeded : numpy.ndarray of bool
        Validity flags.
    failed : numpy.ndarray of bool
        The run diverged (its metrics are those of the part before failing and
        should not be used).
    failure_time : numpy.ndarray
        Time of divergence [s] (NaN when not failed).
    controllers : tuple of str
    settings : dict
    """

    mae: np.ndarray
    rmse_eq47: np.ndarray
    rmse: np.ndarray
    itae_eq48: np.ndarray
    itae: np.ndarray
    max_abs_error: np.ndarray
    estimation_rms: np.ndarray
    estimation_max: np.ndarray
    control_rms: np.ndarray
    control_peak: np.ndarray
    pressure_limit_reached: np.ndarray
    saturated: np.ndarray
    stroke_exceeded: np.ndarray
    failed: np.ndarray
    failure_time: np.ndarray
    controllers: tuple
    settings: dict

    def __len__(self):
        return len(self.mae)


def _batch_metrics(acc: np.ndarray) -> dict:
    a = _A
    n = np.maximum(acc[:, a["n"]], 1.0)
    est_n = acc[:, a["est_n"]]
    with np.errstate(invalid="ignore", divide="ignore"):
        est_rms = np.where(est_n > 0, np.sqrt(acc[:, a["est_sq"]] / np.maximum(est_n, 1.0)), np.nan)
    return {
        "mae": acc[:, a["sum_abs"]] / n,
        "rmse_eq47": np.sqrt(np.maximum(acc[:, a["m2_abs"]], 0.0) / n),
        "rmse": np.sqrt(acc[:, a["sum_sq"]] / n),
        "itae_eq48": acc[:, a["sum_itae48"]].copy(),
        "itae": acc[:, a["itae"]].copy(),
        "max_abs_error": acc[:, a["max_abs"]].copy(),
        "estimation_rms": est_rms,
        "estimation_max": np.where(est_n > 0, acc[:, a["est_max"]], np.nan),
        "control_rms": np.sqrt(acc[:, a["u_sq"]] / n),
        "control_peak": acc[:, a["u_max"]].copy(),
        "pressure_limit_reached": acc[:, a["p_first"]] >= 0,
        "saturated": acc[:, a["sat_first"]] >= 0,
        "stroke_exceeded": acc[:, a["x_first"]] >= 0,
        "failed": acc[:, a["status"]] > 0,
        "failure_time": np.where(acc[:, a["status"]] > 0, acc[:, a["fail_t"]], np.nan),
    }


def _threads() -> int:
    return max(1, min(os.cpu_count() or 1, int(os.environ.get("EHSS_DESIGN_THREADS", os.cpu_count() or 1))))


def simulate_batch(scenario, runs, *, options: EngineOptions = EngineOptions(), threads: int = None) -> BatchResult:
    """Run many closed loops of one scenario in parallel; metrics per run, no trajectories.

    Parameters
    ----------
    scenario : Scenario or int or str
        Shared by every run.
    runs : sequence of BatchRun
        The controller, gains, true plant and nominal plant of each run. A run
        whose nominal is None uses its own plant as the model.
    options : EngineOptions
        Shared numerical options; noise (if any) differs per run (the run index
        enters the counter-based generator) and is reproducible from ``options.seed``.
    threads : int, optional
        Worker threads (default: every core, or ``$EHSS_DESIGN_THREADS``).

    Returns
    -------
    BatchResult
        Arrays of per-run metrics and ``failed`` flags; a diverging run does not raise.

    Examples
    --------
    >>> from ehss_design.design import Design
    >>> from ehss_design.simulation.engine import BatchRun, EngineOptions, simulate_batch
    >>> d = Design.paper()
    >>> runs = [BatchRun("cfo", d.gains("cfo"), d.plant.replace(m=m), d.plant) for m in (27.0, 30.0, 33.0)]
    >>> result = simulate_batch(2, runs, options=EngineOptions(duration=0.1))
    >>> result.mae.shape, bool(result.failed.any())
    ((3,), False)
    """
    from ehss_design.model.scenarios import resolve

    scenario = resolve(scenario)
    options = scenario_options(scenario, options)
    runs = list(runs)
    if not runs:
        raise InputError("runs", 0, "a batch needs at least one run")
    S = signal_grid(scenario, options)
    acc = np.zeros((len(runs), kernels.N_ACC))
    prepared = {}
    jobs = []
    for index, item in enumerate(runs):
        if not isinstance(item, BatchRun):
            raise InputError("runs", type(item).__name__, "must be BatchRun items")
        key = (item.controller, id(item.gains), item.nominal or item.plant)
        if key not in prepared:
            prepared[key] = _prepare(item.controller, item.gains, item.nominal or item.plant, options)
        jobs.append((index, prepared[key], _plant_vector(item.plant)))
    dummy = np.zeros((1, len(OUTPUT_COLUMNS)))
    compiled = {}
    for _, (controller, *_rest), _ in jobs:   # compile once, before the threads start
        if controller.name not in compiled:
            compiled[controller.name] = kernels.kernel(controller, **options.kernel_variant)

    def work(chunk):
        for index, (controller, gains, G, M, Ad, Bd, W, opts), P in chunk:
            compiled[controller.name](S, options.step, options.n_steps, options.out_every, options.hold_steps,
                                      P, G, M, Ad, Bd, W, opts, options.seed, index, False, dummy, acc[index])

    count = min(threads or _threads(), len(jobs))
    if count <= 1:
        work(jobs)
    else:
        chunks = [jobs[i::count] for i in range(count)]
        with concurrent.futures.ThreadPoolExecutor(count) as pool:
            for future in [pool.submit(work, c) for c in chunks]:
                future.result()
    settings = dict(options.settings(), scenario=scenario.to_dict(), runs=len(runs), threads=count)
    return BatchResult(**_batch_metrics(acc), controllers=tuple(r.controller for r in runs), settings=settings)
