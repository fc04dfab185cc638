"""What the design page computes, without the page: parameters, stages, the latest-change-only worker.

The page (:mod:`ehss_design.presentation.app.page`) is a view of one
:class:`DesignSession`: the design being explored, changed one design-file key
at a time with :meth:`DesignSession.propose` (checked exactly as the design
file is, so a bad value raises the same :class:`~ehss_design.errors.InputError`
the command line prints), and the stages computed for it by
:func:`compute_stages`, each by the computing layers the command line calls:

1. ``linear``: :func:`ehss_design.analysis.closed_loop.analyze_closed_loop`
   without the sampled-data check (the loop's Bode and Nyquist curves, the
   margins, the linearised and designed eigenvalues), and the observer's own
   poles (:func:`ehss_design.design.observers.check_stability`);
2. ``sampled``: :func:`~ehss_design.analysis.closed_loop.with_sampling_check`
   for the design's ``[simulation] discretization``;
3. ``step`` and one stage per scenario: :func:`ehss_design.simulation.simulate_all`
   of the design's controller on the engine (the report's call);
4. ``limits``: the report's :func:`ehss_design.analysis.limits.design_limits`
   (the hydraulic natural frequency and damping, the valve bandwidth, the
   sampling Nyquist frequency, the flow-limited velocity, the force capacity,
   and the controller's crossover, closed-loop bandwidth and margins over the
   operating envelope) of the linear stage's loop, with the report's warnings
   (:func:`~ehss_design.analysis.limits.design_warnings` and
   :func:`~ehss_design.analysis.limits.direction_warning`) for the design's
   controller;
5. ``sampled_envelope``: the report's
   :func:`ehss_design.analysis.sampled.analyze_sampled` of the controller for
   the design's ``[simulation] discretization`` (the largest stable sampling
   period over the operating envelope, with the computation delay), or None
   when the ``sampled`` stage did not check the loop;
6. ``requirements``: the report's own evaluation
   (:func:`ehss_design.presentation.report.requirements.requirements_section`)
   of the results above (a margin requirement at its worst over the operating
   envelope, ``sampling_period`` also bounded by the envelope's limit, as in
   the report).

:class:`LatestOnly` runs them on one worker thread: a newer change replaces
a waiting one, and a computation whose change is no longer the latest stops at
its next stage boundary (its results are never shown).
"""

import dataclasses
import math
import threading
import time
import types

from ehss_design.design import Design, registry
from ehss_design.errors import ComputationError, InputError
from ehss_design.model.parameters import check_range

__all__ = ["Parameter", "parameters", "plant_parameters", "setting_parameters", "SETTINGS", "DesignSession", "Stage", "compute_stages",
           "LatestOnly", "step_scenario", "decimate", "STAGES",
           "design_limits_and_warnings"]

#: The stages of :func:`compute_stages`, in order (``scenario:NAME`` stands for one stage per scenario).
STAGES = ("linear", "sampled", "step", "scenario:NAME", "limits", "sampled_envelope", "requirements")


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One design-file key the page offers as a slider (or a number field): its range and scale.

    Parameters
    ----------
    key : str
        ``"table.key"`` as :meth:`~ehss_design.design.Design.with_values` takes it.
    label, unit : str
    lower, upper : float
        The slider's range (a typed value outside it is accepted when the design file accepts it).
    scale : {"log", "linear"}
    kind : {"float", "int"}
    slider : bool
        False for a plain field (the plant's parameters, the settings).
    choices : tuple of str
        For a key with a fixed set of values (a selector instead of a field).
    """

    key: str
    label: str
    unit: str
    lower: float
    upper: float
    scale: str = "log"
    kind: str = "float"
    slider: bool = True
    choices: tuple = ()

    def text(self, value) -> str:
        """``value`` as the page shows it (``""`` for None: the design does not use the key)."""
        if value is None:
            return ""
        if self.choices or isinstance(value, str):
            return str(value)
        return str(int(value)) if self.kind == "int" else f"{float(value):.6g}"

    def from_position(self, position: float):
        """The value at slider position ``position`` (``log10`` of the value on a log scale), to 3 figures."""
        value = 10.0 ** position if self.scale == "log" else position
        if self.kind == "int":
            return int(round(value))
        return float(f"{value:.3g}")

    def position(self, value) -> float:
        """The slider position of ``value`` (clipped into the range)."""
        value = min(max(float(value), self.lower), self.upper)
        return math.log10(value) if self.scale == "log" else value

    @property
    def positions(self) -> tuple:
        """``(start, end, step)`` of the slider."""
        if self.scale == "log":
            return math.log10(self.lower), math.log10(self.upper), 0.005
        step = 1 if self.kind == "int" else (self.upper - self.lower) / 400.0
        return self.lower, self.upper, step


def parameters(controller) -> tuple:
    """The free design parameters of ``controller``, from the registry's one declaration.

    :func:`ehss_design.design.registry.tunables` (:attr:`Controller.tunables`):
    the set ``ehss-design tune`` searches, with the same ranges and scales.
    """
    return tuple(Parameter(t.key, t.label, t.unit, t.lower, t.upper, t.scale, t.kind)
                 for t in registry.tunables(registry.get(controller).name))


def plant_parameters() -> tuple:
    """The plant's parameters (``[plant]`` keys of the design-file schema) as number fields."""
    from ehss_design.model.schema import PLANT

    return tuple(Parameter(f"plant.{k.name}", f"{k.name}: {k.doc}", k.unit, k.low, k.high, "linear", slider=False)
                 for k in PLANT.keys)


#: Further design-file keys the page offers as fields, when the design's schema has their table
#: (``TABLE.*``: every number and choice key of the table, e.g. a valve model's).
SETTINGS = ("observer.pattern", "simulation.sample_period", "simulation.discretization", "simulation.u_max",
            "analysis.load", "actuator.*", "valve.*")


def setting_parameters() -> tuple:
    """The :data:`SETTINGS` keys of the design-file schema (:func:`ehss_design.design.schema`) as fields."""
    from ehss_design.design import schema

    tables = {t.name: t for t in schema()}
    out = []
    for spec in SETTINGS:
        table, name = spec.split(".")
        if table not in tables or tables[table].named:
            continue
        keys = tables[table].keys if name == "*" else [tables[table].key(name)]
        for k in keys:
            if k.kind not in ("number", "integer", "choice"):
                continue
            out.append(Parameter(f"{table}.{k.name}", f"{k.name}: {k.doc}", k.unit, k.low, k.high, "linear",
                                 kind="int" if k.kind == "integer" else "float", slider=False,
                                 choices=tuple(k.choices) if k.kind == "choice" else ()))
    return tuple(out)


def _parameter_values(design, controller, listed) -> dict:
    """``{key: value}`` of the listed parameters in ``design`` (None where the design does not use one).

    The tunables' values are :func:`ehss_design.design.registry.tunable_values`
    (the bandwidth the gains were placed with); the plant's, its ``[plant]`` table.
    """
    values = dict(registry.tunable_values(controller, design))
    for p in listed:
        if p.key not in values:
            table, name = p.key.split(".", 1)
            values[p.key] = design.table(table).get(name)
    return values


class DesignSession:
    """The design a page explores: the last good design and the changes proposed to it.

    Parameters
    ----------
    design : Design
        The starting point (from ``--design``, or the paper's).
    """

    def __init__(self, design: Design):
        self.design = design

    @property
    def controller(self) -> str:
        """The design's controller (``[design] controller``), whose parameters the page offers."""
        return self.design.controller

    @property
    def parameters(self) -> tuple:
        """The controller's free parameters (:func:`parameters`)."""
        return parameters(self.controller)

    def values(self, design: Design = None) -> dict:
        """``{key: value}`` of :attr:`parameters` and the plant's in ``design`` (default the current one)."""
        design = design or self.design
        listed = self.parameters + plant_parameters() + setting_parameters()
        return _parameter_values(design, self.controller, listed)

    def propose(self, key: str, text) -> Design:
        """The current design with ``key`` set to ``text`` (as typed), checked as the design file is.

        Raises
        ------
        InputError
            The message the command line prints for the same value in a design file.
        """
        value = text
        if isinstance(text, str):
            stripped = text.strip()
            try:
                value = float(stripped)
                if value.is_integer() and "." not in stripped and "e" not in stripped.lower():
                    value = int(value)
            except ValueError:
                value = stripped
        return self.design.with_values({key: value})

    def accept(self, design: Design) -> None:
        """Make ``design`` (a proposal whose stages computed) the current one."""
        self.design = design


@dataclasses.dataclass(frozen=True)
class Stage:
    """One computed stage: its name, the result, how long it took [s] and the CPU time of its thread [s]."""

    name: str
    result: object
    seconds: float
    cpu_seconds: float = 0.0


def step_scenario(design: Design):
    """The step the page shows: the design's ``step`` scenario, or the step sized for its actuator.

    :func:`ehss_design.model.scenarios.sized_scenarios` (a smooth step of a
    tenth of the stroke against a tenth of the force capacity) at the design's
    tracking bandwidth.
    """
    from ehss_design.model.scenarios import sized_scenarios

    if "step" in design.scenario_names:
        return design.scenario("step")
    return sized_scenarios(design.plant, design.tracking_bandwidth)[0]


def _observer_poles(design, controller):
    """The observer's error-dynamics roots (eq 16) from the design's gains, or () without an observer."""
    from ehss_design.design import observers

    c = registry.get(controller)
    if c.observer not in ("cfo", "eso"):
        return ()
    values = design.gains(c).values
    names = ("l1", "l2", "l3", "filter_gain") if c.observer == "cfo" else ("le1", "le2", "le3", "le4")
    if not all(n in values for n in names):
        return ()
    gains = observers.make_gains(c.observer, [values[n] for n in names])
    return tuple(complex(r) for r in observers.check_stability(gains).roots)


def compute_stages(design: Design, controller: str = None, current=lambda: True):
    """Compute the page's stages for ``design`` (see the module docstring); a generator of :class:`Stage`.

    ``current()`` is asked before each stage: when it returns False (a newer
    change arrived) the generator stops. A stage that fails on this design
    yields ``Stage(name, exception, seconds)`` with the
    :class:`~ehss_design.errors.InputError` or
    :class:`~ehss_design.errors.ComputationError`, and the later stages that
    need it are not computed.
    """
    from ehss_design.analysis.closed_loop import analyze_closed_loop, with_sampling_check
    from ehss_design.analysis.sampled import analyze_sampled
    from ehss_design.presentation.report.requirements import requirements_section
    from ehss_design.simulation.runs import engine_options, simulate_all

    controller = controller or design.controller

    def timed(name, call):
        start, cpu = time.perf_counter(), time.thread_time()
        try:
            result = call()
        except (InputError, ComputationError) as exc:
            result = exc
        return Stage(name, result, time.perf_counter() - start, time.thread_time() - cpu)

    if not current():
        return
    linear = timed("linear", lambda: (analyze_closed_loop(design, controller, sampling=False),
                                      _observer_poles(design, controller)))
    yield linear
    if isinstance(linear.result, Exception) or not current():
        return
    closed = linear.result[0]
    sampled = timed("sampled", lambda: with_sampling_check(design, closed, [closed.sampling_method]))
    yield sampled
    if not isinstance(sampled.result, Exception):
        closed = sampled.result
    options = engine_options(design)
    runs = {}
    scenarios = [("step", lambda: step_scenario(design))] + \
        [(f"scenario:{name}", lambda name=name: design.scenario(name)) for name in design.scenario_names]
    for name, scenario in scenarios:
        if not current():
            return
        stage = timed(name, lambda scenario=scenario: simulate_all(design, scenario(), [controller], options=options,
                                                                   on_divergence="record"))
        yield stage
        if name.startswith("scenario:") and not isinstance(stage.result, Exception):
            runs[name.split(":", 1)[1]] = stage.result
    if not current():
        return
    limits = timed("limits", lambda: design_limits_and_warnings(design, controller, linear.result[0]))
    yield limits
    results = {"closed_loop": {controller: closed}, "simulation": runs}
    if not isinstance(limits.result, Exception):
        results["limits"], results["design_warnings"] = limits.result
    if not current():
        return
    method = closed.sampling_method      # the report's condition: the loop's sampled check ran (else None)
    envelope = timed("sampled_envelope", lambda: analyze_sampled(design, controller, methods=(method,))
                     if closed.sampling else None)
    yield envelope
    if envelope.result is not None and not isinstance(envelope.result, Exception):
        results["sampled_envelope"] = {controller: envelope.result}
    if not current():
        return
    context = types.SimpleNamespace(design=design, results=results)
    yield timed("requirements", lambda: requirements_section(context))


def design_limits_and_warnings(design: Design, controller: str, closed) -> tuple:
    """``(DesignLimits, [DesignWarning])`` of ``design`` for ``controller``, as the report computes them.

    The report's calls (:func:`ehss_design.presentation.report.design_report.closed_loop_section`):
    :func:`~ehss_design.analysis.limits.design_limits` with the controller's
    linearised loop ``closed`` (its ``ClosedLoopAnalysis``) and the design's
    operating envelope, then :func:`~ehss_design.analysis.limits.design_warnings`
    and :func:`~ehss_design.analysis.limits.direction_warning`. The report
    passes every controller's loop; the page the design's controller's only,
    so its limits hold that controller's entry and its warnings concern it.
    """
    from ehss_design.analysis.envelope import operating_envelope
    from ehss_design.analysis.limits import design_limits, design_warnings, direction_warning

    envelope = operating_envelope(design)
    limits = design_limits(design, {controller: closed}, envelope)
    return limits, design_warnings(design, limits, envelope) + direction_warning(design)


def decimate(time_values, *signals, points: int = 1000):
    """At most about ``points`` samples of each signal for drawing, keeping each bucket's extremes.

    The runs hold one sample per output period (100 001 for the paper's 10-s
    cases); the page draws each bucket's first sample and the samples where
    the first signal is lowest and highest, in time order, so peaks stay visible.
    """
    import numpy as np

    t = np.asarray(time_values)
    n = t.size
    if n <= points:
        return (t,) + tuple(np.asarray(s) for s in signals)
    bucket = max(1, (3 * n) // points)
    starts = np.arange(0, n, bucket)
    keep = [starts]
    first = np.asarray(signals[0]) if signals else t
    for reduce in (np.minimum, np.maximum):
        which = np.argmin if reduce is np.minimum else np.argmax
        ends = np.minimum(starts + bucket, n)
        keep.append(np.array([s + which(first[s:e]) for s, e in zip(starts, ends)]))
    index = np.unique(np.concatenate(keep + [np.array([n - 1])]))
    return (t[index],) + tuple(np.asarray(s)[index] for s in signals)


class LatestOnly:
    """One worker thread that computes only the latest request; older ones are dropped or stopped.

    Parameters
    ----------
    work : callable
        ``work(request, current) -> iterable``: the stages of ``request``;
        ``current()`` tells whether ``request`` is still the latest (the work
        stops at its next check when it is not).
    deliver : callable
        ``deliver(generation, item)`` for each item of a request that is still
        the latest when the item is ready; ``deliver(generation, None)`` once the
        request is done.
    """

    def __init__(self, work, deliver):
        self._work, self._deliver = work, deliver
        self._lock = threading.Condition()
        self._pending = None
        self._generation = 0
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name="ehss-design-app-worker", daemon=True)
        self._thread.start()

    @property
    def generation(self) -> int:
        """The number of the latest request."""
        return self._generation

    def submit(self, request) -> int:
        """Queue ``request`` in place of any waiting one; returns its generation number."""
        with self._lock:
            self._generation += 1
            self._pending = (self._generation, request)
            self._lock.notify()
            return self._generation

    def close(self) -> None:
        """Stop the worker after its current stage."""
        with self._lock:
            self._closed = True
            self._generation += 1
            self._lock.notify()

    def _loop(self):
        while True:
            with self._lock:
                while self._pending is None and not self._closed:
                    self._lock.wait()
                if self._closed:
                    return
                generation, request = self._pending
                self._pending = None

            def current(generation=generation):
                return generation == self._generation and not self._closed

            try:
                for item in self._work(request, current):
                    if not current():
                        break
                    self._deliver(generation, item)
                else:
                    if current():
                        self._deliver(generation, None)
            except Exception as exc:  # noqa: BLE001 - shown on the page as one line, never a traceback
                if current():
                    self._deliver(generation, Stage("error", exc, 0.0))
                    self._deliver(generation, None)


def check_port(field: str, value) -> int:
    """A TCP port number 1..65535 (0 is refused: the page's address must be known)."""
    number = check_range(field, value, 1, 65535, low_inclusive=True)
    if number != int(number):
        raise InputError(field, value, "must be an integer")
    return int(number)
