"""Nonlinear closed-loop simulations of a design: one controller, or several with their comparison table.

:func:`simulate` runs the compiled engine (:mod:`ehss_design.simulation.engine`)
for one registered controller of a :class:`~ehss_design.design.Design` on one
of its scenarios and returns a :class:`SimulationResult`: the time histories
(tracking, error, true lumped disturbance against the estimate, command, load
pressure), the metrics of :mod:`ehss_design.simulation.metrics`, the
physical-validity record and every setting needed to reproduce it.
:func:`simulate_all` runs several controllers on one scenario and builds the
comparison table (Table 2's layout). Results convert to
:class:`control.TimeResponseData` (and so to pandas) and plot themselves.

Modelling choices (see also :mod:`ehss_design.simulation.engine`): the true
plant is eqs (1)-(3) with the scenario's perturbation ``delta(t)``; the
controllers know only ``f_k = R1 x2`` and the nominal ``R2`` at ``P_L = 0`` of
the design's plant; ``x1, x2, x3`` are measured; the run starts at rest; the
metrics use ``e1 = x1 - x_d`` sampled every output period ``T_s``.
"""

import dataclasses
import math

import numpy as np

from ehss_design.design import Design, registry
from ehss_design.errors import ComputationError, InputError
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.results import Result, jsonable
from ehss_design.simulation import engine
from ehss_design.simulation.metrics import (ControlMetrics, EstimationMetrics, PerformanceTable, TrackingMetrics,
                                            control_metrics, estimation_metrics, performance_table,
                                            tracking_metrics)

__all__ = ["SimulationResult", "SimulationSet", "simulate", "simulate_all", "engine_options", "check_load",
           "OpenLoopResult", "simulate_open_loop",
           "check_scenarios", "ARRAYS"]

#: The time histories of a :class:`SimulationResult`, with their units.
ARRAYS = {"time": "s", "reference": "m", "position": "m", "error": "m", "disturbance": "m/s^3",
          "estimate": "m/s^3", "control": "V", "load_pressure": "Pa"}


def engine_options(design: Design, **overrides) -> engine.EngineOptions:
    """The :class:`~ehss_design.simulation.engine.EngineOptions` of the design's ``[simulation]`` table.

    A sampled controller's computation delay is the design's ``[analysis] computation_delay``
    (default one sample), the delay its sampled-data limits are computed with.
    """
    table = design.table("simulation")
    table["computation_delay"] = design.table("analysis")["computation_delay"]
    table.update({k: v for k, v in overrides.items() if v is not None})
    return engine.EngineOptions(**table)


@dataclasses.dataclass(frozen=True)
class SimulationResult(Result):
    """One closed-loop run of one controller.

    Attributes
    ----------
    controller : str
    scenario : Scenario
    time, reference, position, error, disturbance, estimate, control, load_pressure : numpy.ndarray
        Sampled every ``T_s``: ``t_i`` [s], ``x_d`` [m], ``x1`` [m], ``e1 = x1 - x_d``
        [m], the true lumped disturbance ``f_u`` [m/s^3] (eqs 6-7 against the
        nominal model), the controller's estimate ``fhat_u`` [m/s^3] (zeros
        without one), the applied command ``u`` [V], ``P_L`` [Pa].
    settings : dict
        Solver, step, duration, gains (and where they came from), plant,
        nominal model, scenario.
    metrics : TrackingMetrics
    estimation : EstimationMetrics or None
        None for a controller without an estimate (PID).
    effort : ControlMetrics
    validity : dict
        Pressure limit (``|P_L| >= P_s``), saturation and stroke record.
    """

    controller: str
    scenario: object
    time: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    error: np.ndarray
    disturbance: np.ndarray
    estimate: np.ndarray
    control: np.ndarray
    load_pressure: np.ndarray
    settings: dict
    metrics: TrackingMetrics
    estimation: EstimationMetrics
    effort: ControlMetrics
    validity: dict

    @property
    def label(self) -> str:
        """The controller's display name (``"CFO-BSMC"``, ...)."""
        return registry.get(self.controller).label

    def to_dict(self, arrays: bool = False) -> dict:
        """Settings, metrics, estimation, effort and validity (and the arrays with ``arrays=True``)."""
        out = {
            "controller": self.controller,
            "scenario": self.scenario.to_dict(),
            "settings": jsonable(self.settings),
            "metrics": self.metrics.to_dict(),
            "metric_units": self.metrics.units(),
            "estimation": self.estimation.to_dict() if self.estimation is not None else None,
            "effort": self.effort.to_dict(),
            "validity": jsonable(self.validity),
        }
        if arrays:
            out["arrays"] = {key: jsonable(getattr(self, key)) for key in ARRAYS}
        return out

    def to_timeresponse(self):
        """The run as a :class:`control.TimeResponseData` (outputs ``x1, e1, u, f_u, f_hat, P_L``; input ``x_d``)."""
        import control

        outputs = np.vstack([self.position, self.error, self.control, self.disturbance, self.estimate,
                             self.load_pressure])
        return control.TimeResponseData(
            self.time, outputs, inputs=self.reference[np.newaxis, :],
            output_labels=["x1", "e1", "u", "f_u", "f_hat", "P_L"], input_labels=["x_d"],
            title=f"{self.label}, {self.scenario.name}", sysname=self.controller,
            plot_inputs=False)

    def to_pandas(self):
        """The time histories as a :class:`pandas.DataFrame` (via :meth:`to_timeresponse`).

        Needs pandas: ``pip install "ehss-design[pandas]"``.
        """
        try:
            import pandas  # noqa: F401
        except ImportError:
            raise ImportError('to_pandas() needs pandas: pip install "ehss-design[pandas]"') from None
        return self.to_timeresponse().to_pandas()

    def plot(self, *args, **kwargs):
        """Plot the run (:func:`ehss_design.presentation.plots.simulation_plot` if available, else python-control's)."""
        return self.to_timeresponse().plot(*args, **kwargs)


@dataclasses.dataclass(frozen=True)
class SimulationSet(Result):
    """Several controllers on one scenario, with the comparison table.

    Attributes
    ----------
    scenario : Scenario
    results : dict
        ``{controller: SimulationResult}``.
    table : PerformanceTable or None
        Of the runs that finished (None if none did); the improvements are relative to the
        design's own controller when it finished.
    diverged : dict
        ``{controller: time [s]}`` of the runs that diverged (only with
        ``on_divergence="record"``).
    """

    scenario: object
    results: dict
    table: PerformanceTable
    diverged: dict = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-safe dictionary of every controller's run (without the time series)."""
        return {"scenario": self.scenario.to_dict(),
                "controllers": {k: v.to_dict() for k, v in self.results.items()},
                "table": None if self.table is None else self.table.to_dict(), "diverged": dict(self.diverged)}


def _scenario(design: Design, scenario):
    from ehss_design.model.scenarios import Scenario

    if scenario is None:
        return design.scenarios[0]
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        from ehss_design.model.scenarios import from_mapping

        return from_mapping(scenario)
    return design.scenario(str(scenario) if not isinstance(scenario, int) else f"case{scenario}")


def simulate(design: Design, controller, scenario=None, *, options: engine.EngineOptions = None,
             plant=None, gains=None) -> SimulationResult:
    """Simulate one controller of ``design`` on one scenario.

    Parameters
    ----------
    design : Design
        The plant (the true plant unless ``plant`` is given, and always the model
        the controller knows), the gains and the ``[simulation]`` options.
    controller : str or Controller
        A registered controller.
    scenario : str, int, Scenario or dict, optional
        A scenario of the design by name (``"case2"``, ``"step"``...), a paper
        case number, a :class:`~ehss_design.model.scenarios.Scenario`, or a
        ``[scenario]`` mapping. Default: the design's first scenario.
    options : EngineOptions, optional
        Default: the design's ``[simulation]`` table.
    plant : PlantParameters, optional
        A different true plant (robustness); the controller still knows the design's.
    gains : ControllerGains or mapping, optional
        Default: ``design.gains(controller)``.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ehss_design.simulation.engine.SimulationDiverged
        When the run diverges (names the controller and time).
    InputError
        For invalid inputs.

    Examples
    --------
    The first 0.2 s of the paper's Case 2 with CFO-BSMC, sampled every 0.1 ms:

    >>> design = Design.paper()
    >>> run = simulate(design, "cfo", "case2", options=engine_options(design, duration=0.2))
    >>> float(run.time[-1]), run.metrics.samples
    (0.2, 2000)
    >>> bool(np.isclose(run.metrics.mae, np.mean(np.abs(run.error[1:]))))   # eq (46)
    True
    >>> run.validity["saturated"], run.validity["pressure_limit_reached"]
    (False, False)
    """
    controller = registry.get(controller)
    scenario = _scenario(design, scenario)
    options = options or engine_options(design)
    gains = gains if gains is not None else design.gains(controller)
    true_plant = plant or design.true_plant
    check_load(scenario, true_plant, options)
    # the design's actuator model is the true plant (a different `plant` is a variation of the paper's model)
    actuator = design.actuator if plant is None and not design.actuator.is_paper else None
    raw = engine.run(scenario, controller, gains, true_plant, nominal=design.plant, options=options,
                     actuator=actuator)
    return _result(raw, true_plant, design.plant)


#: The lowest relative perturbation delta(t) a scenario may reach (R2 (1 + delta) must stay positive) [-].
MIN_PERTURBATION = -0.9


def check_load(scenario, plant, options) -> None:
    """Refuse a scenario whose load force reaches the actuator's force capacity ``P_s A`` [N].

    No valve command can hold such a force (``|P_L| >= P_s``, where eq (3) no
    longer holds); the linearised analyses refuse the same load.
    """
    from ehss_design.model.scenarios import SIGNALS

    grid = engine.signal_grid(scenario, engine.scenario_options(scenario, options))
    peak = float(np.max(np.abs(grid[SIGNALS.index("f_d")])))
    capacity = plant.force_capacity
    if peak >= capacity:
        raise InputError(f"scenario {scenario.name}: f_d", scenario.f_d,
                         f"peaks at {peak:.6g} N, at or beyond the force capacity P_s A = {capacity:.6g} N")
    # delta scales R1 and R2 by (1 + delta): at delta <= -1 the valve gain is zero or reversed, and the
    # controller's command no longer moves the actuator (a run would "succeed" with an unbounded command)
    delta = grid[SIGNALS.index("delta")]
    lowest = int(np.argmin(delta))
    if not delta[lowest] > MIN_PERTURBATION:
        raise InputError(f"scenario {scenario.name}: perturbation", scenario.perturbation,
                         f"reaches {float(delta[lowest]):.6g} at t = {lowest * 0.5 * options.step:.6g} s; the valve "
                         f"gain R2 (1 + delta) must stay positive: delta > {MIN_PERTURBATION:g}")


def check_scenarios(design: Design, options: engine.EngineOptions = None) -> None:
    """Refuse, before any run, a design scenario that :func:`simulate` would refuse.

    Every scenario of ``design`` is checked against the engine's limits (its own
    duration with the ``[simulation]`` step and output period) and its load
    against the force capacity (:func:`check_load`). The report runs this before
    its first stage, so a bad scenario costs no analysis.
    """
    options = options or engine_options(design)
    for scenario in design.scenarios:
        check_load(scenario, design.true_plant, options)


def _result(raw: engine.EngineRun, plant, nominal) -> SimulationResult:
    t = raw.column("t")
    x1 = raw.column("x1")
    x_d = raw.reference[0]
    error = x1 - x_d
    u = raw.column("u")
    f_u = raw.column("f_u")
    f_hat = raw.column("f_hat")
    coefficients = jerk_coefficients(nominal)
    controller = registry.get(raw.controller)
    settings = dict(raw.options.settings())
    settings.update({
        "scenario": raw.scenario.to_dict(),
        "controller": raw.controller,
        "gains": dict(raw.gains.values),
        "gains_provenance": raw.gains.provenance,
        "plant": plant.to_dict(),
        "nominal_plant": nominal.to_dict(),
        "nominal_R1": coefficients.R1,
        "nominal_R2": coefficients.R2,
    })
    if raw.actuator != "paper":   # (the paper's model is implied, so its results stay as they were)
        settings["actuator"] = raw.actuator
    return SimulationResult(
        controller=raw.controller, scenario=raw.scenario, time=t, reference=x_d, position=x1,
        error=error, disturbance=f_u, estimate=f_hat, control=u, load_pressure=raw.column("P_L"),
        settings=settings, metrics=tracking_metrics(t, error),
        estimation=estimation_metrics(t, f_u, f_hat) if controller.estimates_disturbance else None,
        effort=control_metrics(t, u), validity=raw.validity(),
    )


def simulate_all(design: Design, scenario=None, controllers=None, *, options: engine.EngineOptions = None,
                 plant=None, on_divergence: str = "raise") -> SimulationSet:
    """Run several controllers (default: every registered one) on one scenario, with the comparison table.

    Parameters
    ----------
    design : Design
    scenario : str, int, Scenario or dict, optional
        Default: the design's first scenario.
    controllers : list of str, optional
        Default: every registered controller.
    options : EngineOptions, optional
        Default: from the design's ``[simulation]`` table.
    plant : PlantParameters, optional
        The true plant, if not the design's.
    on_divergence : {"raise", "record"}
        ``"raise"``: :class:`~ehss_design.simulation.engine.SimulationDiverged`
        on the first run that diverges. ``"record"``: keep the other runs and
        list the diverged ones in ``SimulationSet.diverged`` (the table is
        None when no run finished).

    Returns
    -------
    SimulationSet
    """
    from ehss_design.simulation import kernels

    if on_divergence not in ("raise", "record"):
        raise InputError("on_divergence", on_divergence, "must be 'raise' or 'record'")
    names = [registry.get(c).name for c in (controllers or registry.names())]
    options = options or engine_options(design)
    if design.actuator.is_paper:      # (an actuator model's kernels compile when first run: the paper's are not used)
        kernels.precompile(names, **options.kernel_variant)
    scenario = _scenario(design, scenario)
    results, diverged = {}, {}
    for c in names:
        try:
            results[c] = simulate(design, c, scenario, options=options, plant=plant)
        except engine.SimulationDiverged as exc:
            if on_divergence == "raise":
                raise
            diverged[c] = exc.time
    reference = design.controller if design.controller in results else None
    table = performance_table({c: r.metrics for c, r in results.items()}, scenario.name, reference) \
        if results else None
    return SimulationSet(scenario, results, table, diverged)


@dataclasses.dataclass(frozen=True)
class OpenLoopResult(Result):
    """The design's actuator model driven by a valve command ``u(t)``, without a controller.

    For checking a model against a bench measurement. Attributes: ``time`` [s]
    and ``command`` [V] at the output samples, ``states`` (state name ->
    array, in the model's units: ``x_p`` [m], ``v`` [m/s], ``P1``/``P2`` or
    ``P_L`` [Pa], ``x_v`` [V] ...), ``final_state`` (name -> value at the end),
    ``settings`` (model, parameters, command, load, solver).
    """

    time: np.ndarray
    command: np.ndarray
    states: dict
    final_state: dict
    settings: dict


def simulate_open_loop(design: Design, command: str, *, load: str = "0", duration: float = None,
                       output_period: float = None, rtol: float = 1e-9) -> OpenLoopResult:
    """Integrate ``design.actuator`` under the valve command ``command`` (an expression of ``t`` [V]).

    Parameters
    ----------
    design : Design
        Its actuator model (the paper's lumped model without ``[actuator]``)
        and the ``[simulation]`` duration and output period (defaults).
    command : str
        ``u(t)`` [V], e.g. ``"0.5*smooth_step(t, 0.1, 0.01)"``.
    load : str
        External force ``f_d(t)`` [N] (default 0).
    rtol : float
        Relative tolerance of the scipy solver (LSODA, stiff-capable; the
        absolute tolerance is 1e-12 of each state's size at rest plus a unit).

    With a ``[valve] transport_delay`` tau_d the valve receives ``u(t - tau_d)``,
    and 0 V (the valve centred) before ``t = tau_d``: the two parts are solved in
    turn, so the command's arrival is a restart of the solver. ``command`` in
    the result is ``u(t)`` as issued.

    Returns
    -------
    OpenLoopResult
    """
    import sympy as sp
    from scipy.integrate import solve_ivp

    from ehss_design.model.expressions import T, parse_expression
    from ehss_design.simulation.reference import open_loop_rhs

    table = design.table("simulation")
    duration = engine._positive("duration", table["duration"] if duration is None else duration, high=1e6)
    period = engine._positive("output_period", table["output_period"] if output_period is None else output_period,
                              high=1e6)
    samples = int(math.floor(duration / period + 1e-9)) + 1
    if samples > engine.MAX_SAMPLES:
        raise InputError("output_period", period, f"stores {samples} samples; the limit is {engine.MAX_SAMPLES}")
    u_expr, f_expr = parse_expression("--open-loop u", command), parse_expression("--load", load)
    u_f, f_f = sp.lambdify(T, u_expr, modules="math"), sp.lambdify(T, f_expr, modules="math")
    actuator = design.actuator
    delay = actuator.transport_delay
    times = np.arange(samples) * period
    end = float(times[-1])
    x = None
    y = np.empty((len(actuator.model.states), times.size))
    # the valve centred before the first command arrives at tau_d, then u(t - tau_d): two ODEs, solved in turn
    pieces = [((0.0, min(delay, end)), lambda t: 0.0), ((delay, end), lambda t: float(u_f(t - delay)))] \
        if delay > 0.0 else [((0.0, end), lambda t: float(u_f(t)))]
    for (start, stop), valve in pieces:
        if x is not None and start >= stop:
            break
        rhs, x0 = open_loop_rhs(actuator, valve, lambda t: float(f_f(t)))
        x = x0 if x is None else x
        inside = (times >= start) & (times <= stop) if start == 0.0 else (times > start) & (times <= stop)
        atol = 1e-12 * (np.abs(x0) + np.array([1e-3 if s.unit in ("m", "m/s") else 1.0
                                               for s in actuator.model.states]))
        solution = solve_ivp(rhs, (start, stop), x, method="LSODA", t_eval=times[inside], rtol=rtol,
                             atol=np.maximum(atol, 1e-18), dense_output=True)
        if not solution.success:
            raise ComputationError(f"open-loop run of {actuator.name} failed: {solution.message}")
        y[:, inside] = solution.y
        x = solution.sol(stop)
    names = actuator.model.state_names
    states = {name: y[i] for i, name in enumerate(names)}
    settings = {"actuator": actuator.to_dict(), "command": str(u_expr), "load": str(f_expr),
                "solver": "scipy LSODA", "rtol": rtol, "duration_s": end, "output_period_s": period,
                "transport_delay_s": delay}
    return OpenLoopResult(time=times, command=np.array([u_f(t) for t in times], dtype=float) * np.ones_like(times),
                          states=states, final_state={n: float(v[-1]) for n, v in states.items()}, settings=settings)
