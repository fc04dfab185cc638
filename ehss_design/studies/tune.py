"""Tuning from requirements: the best design whose every requirement holds over the uncertainty.

:func:`tune` chooses the free parameters of a controller's design -- its
:attr:`~ehss_design.design.registry.Controller.tunables` (bandwidths, ratios),
those ``[tune] parameters`` names, within ``[tune] bounds`` -- so that every
``[requirements]`` entry (and a stable linearised loop) holds on the design's
plant and at every corner of ``[uncertainty]``, and among those designs takes
the best ``[tune] objective``. Every candidate is a
``design.with_values({...})`` copy measured by the ordinary analyses
(:func:`ehss_design.studies.requirements.measure`: the linearised loop, the
sampled check, the scenarios' simulations), at a corner with the corner's
values in ``[true_plant]`` (the controllers keep the nominal model), so the
search sees exactly what ``analyze``, ``simulate`` and ``report`` would.

The search
----------
Values live on a logarithmic grid of step ``1 + [tune] tolerance`` (a linear
grid for a linear tunable, the integers for an integer one), so a second run
meets the same points and reads them from the cache.

* **Largest tracking bandwidth** (the default objective). Margins, noise gain
  and the command fall as the tracking bandwidth rises, so for fixed other
  parameters the feasible bandwidths end at one largest value: a scan of
  :data:`SCAN_POINTS` points finds the largest feasible one, bisection on the
  grid (two interior points per step, one per worker) the edge. Over the other
  parameters (e.g. the observer bandwidth) a scan of :data:`OUTER_POINTS` (the
  first point's search alone, then the others side by side from its edge, each
  step's points of all of them measured in one batch) and
  then :func:`scipy.optimize.minimize_scalar` (bounded Brent) on the logarithm
  of the best one's neighbourhood; with more than one, Nelder-Mead
  (:func:`scipy.optimize.minimize`).
* **Smallest scenario error / noise gain**: a scan over every parameter, then
  Nelder-Mead from the best feasible point with infeasible points penalised.

Robustness is an active set, as MATLAB's ``systune`` does it: the search runs
on the nominal plant and the corners found binding so far; the best design is
then checked at every corner; the worst violated corner joins the set and the
search runs again (at most ``[tune] max_rounds``). Then
:func:`worst_case` searches inside the uncertainty box (bounded L-BFGS-B from
the worst corner) for the worst margin and the worst scenario error; a point
there that violates a requirement joins the set like a corner. A Monte Carlo
of ``[tune] monte_carlo_draws`` plants confirms the result.

Why scipy
---------
The problem has one to three parameters, each evaluation is an analysis of a
few hundred milliseconds, and the structure (monotone in the tracking
bandwidth) matters more than a general optimiser: a bracketed bisection, a
bounded Brent search and a bounded quasi-Newton step cover it, and scipy,
already a dependency, provides the last two. A global or derivative-free
optimisation library (nevergrad, Optuna, pymoo) would spend hundreds of
evaluations learning what the monotonicity gives for free.

Caching
-------
Every measurement (one design at one plant) is stored as JSON under
``$EHSS_DESIGN_CACHE/tune`` keyed by the package's source digest, the
controller's definition and the complete design (the requirement *limits*
are not part of it): a second run with a changed requirement recomputes only
the points its search has not visited.
"""

import concurrent.futures
import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from ehss_design.design import Design, registry
from ehss_design.errors import ComputationError, InputError
from ehss_design.model.cache import cache_root, package_digest
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.schema import TUNE_DEFAULTS
from ehss_design.model.uncertainty import Uncertainty
from ehss_design.results import Result
from ehss_design.studies.requirements import (LOOP_REQUIREMENTS, REQUIREMENTS, SCENARIO_REQUIREMENTS,
                                              check_requirement_tables, check_requirements, measure)

__all__ = ["OBJECTIVES", "SCAN_POINTS", "OUTER_POINTS", "TuneSettings", "TuneResult", "Evaluator", "tune",
           "tune_settings", "frozen_scenarios", "tuned_design", "tuned_design_text", "corner_design",
           "physical_limits"]

#: ``[tune] objective`` -> (what, unit, direction): ``max`` the largest is best, ``min`` the smallest.
OBJECTIVES = {
    "tracking_bandwidth": ("tracking bandwidth", "rad/s", "max"),
    "scenario_error": ("largest |x1 - x_d| over the scenarios, relative to its requirement", "", "min"),
    "noise_gain": ("peak gain from position-sensor noise to u", "V/m", "min"),
}
#: Points of the first scan of the tracking bandwidth (for fixed other parameters).
SCAN_POINTS = 5
#: Points of the first scan of each other parameter.
OUTER_POINTS = 4
#: Largest number of L-BFGS-B evaluations (each a point and its forward-difference gradient) of a worst-case search.
WORST_CASE_CALLS = 4


# ----------------------------------------------------------------------------- settings

@dataclasses.dataclass(frozen=True)
class TuneSettings(Result):
    """What :func:`tune` searches: the controller, its tunables with their bounds, the objective.

    Attributes
    ----------
    controller : str
    tunables : tuple of Tunable
        The chosen parameters, with the bounds searched.
    tracking : str or None
        The key of the tracking bandwidth among them (the default objective's).
    objective : str
        A key of :data:`OBJECTIVES`.
    tolerance : float
    worst_case : bool
    monte_carlo_draws : int
    max_rounds : int
    """

    controller: str
    tunables: tuple
    tracking: object
    objective: str
    tolerance: float
    worst_case: bool
    monte_carlo_draws: int
    max_rounds: int


def tune_settings(design, controller=None) -> TuneSettings:
    """``[tune]`` of ``design`` checked against the controller's tunables (an :class:`InputError` names the key)."""
    c = registry.get(controller or design.controller)
    table = {k: (TUNE_DEFAULTS[k] if v is None else v) for k, v in design.table("tune").items()}
    declared = {t.key: t for t in c.tunables}
    if not declared:
        raise InputError("--controller", c.name, "declares no tunables (Controller.tunables): nothing to tune")
    names = table["parameters"] or tuple(declared)
    for name in names:
        if name not in declared:
            raise InputError("tune.parameters", name, f"is not a tunable of {c.name} (tunables: {', '.join(declared)})")
    bounds = dict(table["bounds"] or {})
    chosen = []
    for name in names:
        tunable = declared[name]
        if name in bounds:
            pair = bounds.pop(name)
            if not (isinstance(pair, (list, tuple)) and len(pair) == 2):
                raise InputError(f"tune.bounds.{name}", pair, "must be [lower, upper]")
            low, high = pair
            for value in pair:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not tunable.contains(value):
                    raise InputError(f"tune.bounds.{name}", pair, f"must lie within the declared range "
                                     f"[{tunable.lower:g}, {tunable.upper:g}] {tunable.unit}".rstrip())
            if not low < high:
                raise InputError(f"tune.bounds.{name}", pair, "lower must be below upper (leave the key out of "
                                                              "[tune] parameters to keep it fixed)")
            tunable = tunable.with_bounds(low, high)
        chosen.append(tunable)
    if bounds:
        name = next(iter(bounds))
        raise InputError(f"tune.bounds.{name}", bounds[name], f"is not a tuned parameter (tuned: {', '.join(names)})")
    tracking = next((t.key for t in chosen if t.role == "tracking_bandwidth"), None)
    objective = table["objective"]
    if objective == "tracking_bandwidth" and tracking is None:
        raise InputError("tune.objective", objective, f"needs a tuned tracking bandwidth; {c.name}'s tuned "
                                                      f"parameters ({', '.join(names)}) have none: name another objective")
    if objective == "scenario_error" and not design.table("requirements").get("max_tracking_error"):
        raise InputError("tune.objective", objective, "needs [requirements] max_tracking_error (the scale of each "
                                                      "scenario's error)")
    return TuneSettings(c.name, tuple(chosen), tracking, objective, float(table["tolerance"]),
                        bool(table["worst_case"]), int(table["monte_carlo_draws"]), int(table["max_rounds"]))


# ----------------------------------------------------------------------------- designs

def frozen_scenarios(design) -> Design:
    """``design`` with its scenarios written out as ``[scenario.NAME]`` tables.

    A design without scenario tables simulates scenarios sized from its
    tracking bandwidth (:func:`~ehss_design.model.scenarios.sized_scenarios`);
    a tuned copy keeps the base design's motion, so that its requirements stay
    about the same scenarios.
    """
    if design.table("scenario"):
        return design
    data = _without_none(design.to_dict())
    data["scenario"] = {s.name: _scenario_table(s) for s in design.scenarios}
    return Design.from_dict(data, source=design.source)


def _scenario_table(scenario) -> dict:
    """A ``[scenario.NAME]`` table giving ``scenario`` (a trajectory by its constructor's arguments when they read back)."""
    from ehss_design.model.trajectories import from_table

    table = {k: v for k, v in scenario.to_dict().items() if k != "name"}
    if scenario.trajectory is not None:
        table.pop("x_d", None) if table.get("x_d") == "0" else None
        exact = scenario.trajectory.to_dict()
        readable = {"kind": exact["kind"], **exact.get("parameters", {})}
        try:
            same = from_table(readable).to_dict() == exact
        except InputError:
            same = False
        table["trajectory"] = readable if same else exact
    return table


def _without_none(data: dict) -> dict:
    """Design tables without their ``None`` (derived) values, as a design file leaves them out."""
    return {name: ({k: v for k, v in table.items() if v is not None} if isinstance(table, dict) else table)
            for name, table in data.items()}


def corner_design(design, corner: dict) -> Design:
    """``design`` verified on the plant ``corner`` (``{parameter: value}`` in ``[true_plant]``)."""
    if not corner:
        return design
    return design.with_values({f"true_plant.{k}": float(v) for k, v in corner.items()})


def physical_limits(design) -> dict:
    """The actuator's limits a tuning runs into: natural frequency, flow-limited velocity, force capacity, Nyquist.

    ``natural_frequency_rad_s`` and ``damping_ratio`` of the hydraulic
    resonance (the jerk form of eq 5), ``max_velocity_m_s`` = ``k_t u_max
    sqrt(P_s) / A`` (None without a command limit), ``force_capacity_N`` =
    ``P_s A``, ``nyquist_rad_s`` = ``pi / [analysis] sampling_period``.
    """
    plant = design.plant
    jc = jerk_coefficients(plant)
    u_max = design.table("simulation")["u_max"]
    velocity = plant.k_t * u_max * math.sqrt(plant.P_s) / plant.A if math.isfinite(u_max) else None
    return {"natural_frequency_rad_s": float(jc.natural_frequency), "damping_ratio": float(jc.damping_ratio),
            "max_velocity_m_s": velocity, "force_capacity_N": float(plant.force_capacity),
            "nyquist_rad_s": math.pi / design.table("analysis")["sampling_period"]}


# ----------------------------------------------------------------------------- measurements (cached, parallel)

def _canonical(data) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)


def _measure_task(task):
    """Worker side: ``(tables, source, controller, requirements) -> measurement`` (the ordinary analyses)."""
    tables, source, controller, requirements, loop = task
    return _measure(Design.from_dict(tables, source=source), controller, requirements, loop)


def _measure(design, controller, requirements, loop=True):
    try:
        # the nominal design's envelope covers every corner of [uncertainty]: a corner leaves it out
        return measure(design, controller, table=requirements, loop=loop, envelope=not design.tables["true_plant"])
    except (ComputationError, InputError) as exc:   # the analysis itself failed: nothing met
        return {"stable": False, "error": f"{type(exc).__name__}: {exc}"}


class Evaluator:
    """Measures designs at plants, caching each measurement on disk, on a pool or Dask.

    Parameters
    ----------
    base : Design
        The design being tuned (its scenarios frozen, see :func:`frozen_scenarios`).
    controller : str
    workers : int
        Processes measuring in parallel (1: this process).
    client : distributed.Client, optional
        Measure on Dask instead.
    progress : Progress, optional
        Counts every measurement.
    """

    def __init__(self, base, controller, *, workers: int = 1, client=None, progress=None):
        self.base = base
        self.controller = controller
        self.requirements = {k: v for k, v in base.table("requirements").items() if v is not None}
        self.flags = {"sampling": "sampling_period" in self.requirements,
                      "scenarios": any(k in self.requirements for k in SCENARIO_REQUIREMENTS)}
        self.workers = max(1, int(workers))
        self.client = client
        self.progress = progress
        self.computed = 0
        self.cached = 0
        self._memory = {}
        self._pool = None
        self._digest = registry.source_digest(registry.get(controller))
        self._directory = cache_root() / "tune"

    def design(self, values: dict, corner: dict = None) -> Design:
        """The base design with ``values`` (``{key: value}``) at plant ``corner``."""
        return corner_design(self.base.with_values(dict(values)), corner or {})

    def _key(self, design, loop=True) -> str:
        data = design.to_dict()
        data["design"] = {k: v for k, v in data["design"].items() if k != "name"}
        data.pop("requirements", None)
        data.pop("tune", None)
        text = _canonical([package_digest(), self._digest, self.controller, self.flags, loop, data])
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def _read(self, key):
        if key in self._memory:
            return self._memory[key]
        if os.environ.get("EHSS_DESIGN_NO_CACHE"):
            return None
        try:
            value = json.loads((self._directory / f"{key}.json").read_text())
        except (OSError, ValueError):
            return None
        self._memory[key] = value
        return value

    def _write(self, key, value):
        self._memory[key] = value
        if os.environ.get("EHSS_DESIGN_NO_CACHE"):
            return
        try:
            self._directory.mkdir(parents=True, exist_ok=True)
            tmp = self._directory / f".{key}.{os.getpid()}.tmp"
            tmp.write_text(json.dumps(value))
            os.replace(tmp, self._directory / f"{key}.json")
        except OSError:
            pass

    def measure(self, items, loop: bool = True) -> list:
        """Measurements of ``[(values, corner)]``, in order (cached ones read, the rest computed in parallel).

        ``loop=False``: the scenarios only (see :func:`~ehss_design.studies.requirements.measure`).
        """
        designs = [self.design(values, corner) for values, corner in items]
        keys = [self._key(d, loop) for d in designs]
        out = [self._read(k) for k in keys]
        todo = {}
        for i, (key, value) in enumerate(zip(keys, out)):
            if value is None:
                todo.setdefault(key, i)
        self.cached += len(items) - sum(1 for k in keys if k in todo)
        for key, value in zip(todo, self._map([designs[i] for i in todo.values()], loop)):
            self._write(key, value)
        self.computed += len(todo)
        if self.progress is not None:
            self.progress.update(len(items))
        return [self._read(k) if v is None else v for k, v in zip(keys, out)]

    def _map(self, designs, loop):
        if not designs:
            return []
        if self.workers == 1 and self.client is None or len(designs) == 1:
            return [_measure(d, self.controller, self.requirements, loop) for d in designs]
        tasks = [(_without_none(d.to_dict()), d.source, self.controller, self.requirements, loop) for d in designs]
        if self.client is not None:
            futures = self.client.map(_measure_task, tasks, pure=False)
            return self.client.gather(futures)
        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(self.workers)
        return list(self._pool.map(_measure_task, tasks))

    def close(self):
        """Stop the worker processes (if any)."""
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


# ----------------------------------------------------------------------------- one candidate

@dataclasses.dataclass(frozen=True)
class Candidate(Result):
    """One set of values measured at the plants of the active set.

    Attributes
    ----------
    values : dict
    checks : list of dict
        Per plant: ``{"corner": {...}, "checks": [RequirementCheck...]}``.
    feasible : bool
        Every requirement met at every plant of the set.
    worst_slack : float
        The smallest slack over the requirements and plants.
    binding : dict
        The requirement of the smallest slack: ``name``, ``measured``, ``limit``, ``op``, ``corner``.
    measured : dict
        The nominal plant's measurement.
    measurements : list of dict
        Every plant's, in the order of ``checks``.
    """

    values: dict
    checks: list
    feasible: bool
    worst_slack: float
    binding: dict
    measured: dict
    measurements: list = dataclasses.field(default_factory=list, compare=False, repr=False)


def _candidate(values, plants, measurements, requirements) -> Candidate:
    per_plant, worst = [], None
    for corner, measured in zip(plants, measurements):
        checks = check_requirements(requirements, measured)
        per_plant.append({"corner": dict(corner), "checks": checks})
        for c in checks:
            if worst is None or c.slack < worst[0].slack:
                worst = (c, corner)
    check, corner = worst
    binding = {"name": check.name, "key": check.key, "scenario": check.scenario, "measured": check.measured,
               "limit": check.limit, "op": check.op, "slack": check.slack, "corner": dict(corner)}
    return Candidate(dict(values), per_plant, check.slack >= 0.0, float(check.slack), binding, measurements[0],
                     list(measurements))


# ----------------------------------------------------------------------------- grids

class _Axis:
    """A tunable's search grid: log steps of ``1 + tolerance`` (linear steps, integers)."""

    def __init__(self, tunable, tolerance):
        self.tunable = tunable
        self.log = tunable.scale == "log"
        if tunable.kind == "int":
            self.step = 1.0
        elif self.log:
            self.step = math.log1p(tolerance)
        else:
            self.step = tolerance * (tunable.upper - tunable.lower)
        self.origin = math.log(tunable.lower) if self.log and tunable.kind != "int" else float(tunable.lower)
        self.top = int(math.floor((self._coordinate(tunable.upper) - self.origin) / self.step + 1e-9))

    def _coordinate(self, value):
        return math.log(value) if self.log and self.tunable.kind != "int" else float(value)

    def value(self, index: int):
        index = min(max(int(index), 0), self.top)
        x = self.origin + index * self.step
        value = math.exp(x) if self.log and self.tunable.kind != "int" else x
        value = self.tunable.clip(value)
        return int(round(value)) if self.tunable.kind == "int" else float(f"{value:.6g}")

    def index(self, value) -> int:
        return min(max(int(round((self._coordinate(value) - self.origin) / self.step)), 0), self.top)

    def spread(self, count: int) -> list:
        """``count`` indices spread evenly over the grid (ends included)."""
        if self.top + 1 <= count:
            return list(range(self.top + 1))
        return sorted({int(round(i * self.top / (count - 1))) for i in range(count)})


# ----------------------------------------------------------------------------- the search

class _Search:
    def __init__(self, evaluator, settings, fixed_values):
        self.evaluator = evaluator
        self.settings = settings
        self.fixed = dict(fixed_values)
        self.axes = {t.key: _Axis(t, settings.tolerance) for t in settings.tunables}
        self.explored = {}         # (values tuple, plants tuple) -> Candidate
        self.iterations = 0
        self._slow_plants = 1

    def score(self, candidate) -> float:
        """The objective of ``candidate`` as a number to maximise (worst over its plants)."""
        objective = self.settings.objective
        if objective == "tracking_bandwidth":
            return float(candidate.values[self.settings.tracking])
        if objective == "noise_gain":
            gains = [m.get("noise_gain") for m in candidate.measurements]
            return -max((g for g in gains if g is not None), default=math.inf)
        ratios = [c.measured / c.limit if c.limit else c.measured for plant in candidate.checks
                  for c in plant["checks"] if c.key == "max_tracking_error" and c.measured is not None]
        return -max(ratios, default=math.inf)

    @staticmethod
    def _values_key(values):
        return tuple(sorted(values.items()))

    def evaluate_many(self, value_sets, plants) -> list:
        """Candidates for several value sets at the plants (one batch of measurements)."""
        plants = [dict(p) for p in plants]
        # the nominal plant's measurement (margins and sampling over the whole envelope) is the slow one
        self._slow_plants = max(1, sum(1 for p in plants if not p))
        items = [({**self.fixed, **values}, plant) for values in value_sets for plant in plants]
        measured = self.evaluator.measure(items)
        out = []
        self.iterations += 1
        for i, values in enumerate(value_sets):
            chunk = measured[i * len(plants):(i + 1) * len(plants)]
            candidate = _candidate(values, plants, chunk, self.evaluator.requirements)
            self.explored[(self._values_key(values), _canonical(plants))] = candidate
            out.append(candidate)
        return out

    def _upper_index(self, tracking_axis, values):
        """The largest tracking index allowed by a ``below`` constraint."""
        tunable = tracking_axis.tunable
        top = tracking_axis.top
        if tunable.below is not None:
            limit = values.get(tunable.below, self.fixed.get(tunable.below))
            if limit is not None:
                while top > 0 and tracking_axis.value(top) >= limit:
                    top -= 1
        return top

    def largest_tracking(self, others: dict, plants, guess: int = None, upper: int = None):
        """The candidate of the largest feasible tracking bandwidth for the ``others`` values (or the closest miss).

        ``upper``: the edge found at these values on fewer plants (more plants can
        only lower it); ``guess``: the edge at neighbouring values. Without
        either, a scan of :data:`SCAN_POINTS`; then steps of doubling size
        from the guess to bracket the edge, and bisection inside the bracket.
        """
        return self._lockstep([self._tracking_steps(others, guess, upper)], plants)[0]

    def _lockstep(self, searches, plants) -> list:
        """Run :meth:`_tracking_steps` searches side by side, each step's points of all of them in one batch.

        Each search asks for the same points as it would alone; measuring them together keeps every worker
        busy while one search brackets its edge a point at a time. Returns each search's ``(candidate, ok)``.
        """
        results, asked = [None] * len(searches), {}
        for k, search in enumerate(searches):
            try:
                asked[k] = next(search)
            except StopIteration as done:
                results[k] = done.value
        while asked:
            batch = [(k, values) for k, value_sets in asked.items() for values in value_sets]
            candidates = self.evaluate_many([values for _, values in batch], plants)
            for k in list(asked):
                answer = [c for (owner, _), c in zip(batch, candidates) if owner == k]
                try:
                    asked[k] = searches[k].send(answer)
                except StopIteration as done:
                    results[k] = done.value
                    del asked[k]
        return results

    def _tracking_steps(self, others: dict, guess: int = None, upper: int = None):
        """:meth:`largest_tracking` as a generator: yields the value sets to measure, is sent their candidates."""
        axis = self.axes[self.settings.tracking]
        top = self._upper_index(axis, others)
        if upper is not None:
            top = min(top, upper)
        values = lambda i: {**others, axis.tunable.key: axis.value(i)}    # noqa: E731
        tried = {}

        def run(indices):
            indices = [i for i in dict.fromkeys(indices) if i not in tried]
            if indices:
                for i, c in zip(indices, (yield [values(i) for i in indices])):
                    tried[i] = c

        def miss():
            return max(tried.values(), key=lambda c: c.worst_slack), False

        start = upper if guess is None else guess
        if start is None:
            yield from run([i for i in axis.spread(SCAN_POINTS) if i <= top] + [top])
            feasible = [i for i in sorted(tried) if tried[i].feasible]
            if not feasible:
                return miss()
            low = feasible[-1]
            above = [i for i in sorted(tried) if i > low]
            if not above:
                return tried[low], True
            return (yield from self._bisect(run, tried, low, above[0]))
        span = max(1, int(round(math.log(1.1) / axis.step))) if axis.log else max(1, top // 16)
        first = min(max(start, 0), top)
        yield from run([first])
        if tried[first].feasible:
            low = first
            while low < top:
                high = min(top, low + span)
                yield from run([high])
                if not tried[high].feasible:
                    return (yield from self._bisect(run, tried, low, high))
                low, span = high, span * 2
            return tried[top], True
        high = first
        while high > 0:
            low = max(0, high - span)
            yield from run([low])
            if tried[low].feasible:
                return (yield from self._bisect(run, tried, low, high))
            high, span = low, span * 2
        return miss()

    def _bisect(self, run, tried, low, high):
        """``low`` feasible, ``high`` not: one interior point per worker and step, until they are neighbours.

        A worker per point counts only the nominal plant's measurements: a corner's is a few times cheaper,
        so points measured at the nominal plant and a corner keep both workers busy.
        """
        parts = max(2, min(self.evaluator.workers // self._slow_plants, 4) + 1)
        while high - low > 1:
            points = sorted({low + (high - low) * k // parts for k in range(1, parts)} - {low, high})
            yield from run(points)
            for i in points:
                if tried[i].feasible:
                    low = max(low, i)
            high = min([i for i in tried if i > low and not tried[i].feasible], default=high)
        return tried[low], True

    def search(self, plants, previous=None):
        """The best candidate at ``plants`` (and whether it meets every requirement there)."""
        if self.settings.objective == "tracking_bandwidth":
            return self._search_tracking(plants, previous)
        return self._search_general(plants, previous)

    def _others(self):
        return [t for t in self.settings.tunables if t.key != self.settings.tracking]

    def _search_tracking(self, plants, previous):
        others = self._others()
        tracking_axis = self.axes[self.settings.tracking]
        upper = {} if previous is None else previous.get("hints", {})
        hints, results = {}, {}

        def at(indices):
            at_many([indices])
            return results[tuple(indices)]

        def at_many(points):
            """Each point's largest tracking bandwidth, from the hints known before any of them (side by side)."""
            keys = list(dict.fromkeys(tuple(p) for p in points if tuple(p) not in results))
            searches = []
            for key in keys:
                values = {t.key: self.axes[t.key].value(i) for t, i in zip(others, key)}
                near = min(hints, key=lambda k: sum(abs(a - b) for a, b in zip(k, key)), default=None)
                guess = hints[near] if near is not None else None
                if key in upper:
                    guess = min(upper[key], guess) if guess is not None else upper[key]
                searches.append(self._tracking_steps(values, guess, upper.get(key)))
            for key, (candidate, ok) in zip(keys, self._lockstep(searches, plants)):
                results[key] = (candidate, ok)
                if ok:
                    hints[key] = tracking_axis.index(candidate.values[self.settings.tracking])

        if not others:
            at(())
        else:
            grids = [self.axes[t.key].spread(OUTER_POINTS) for t in others]
            if previous is not None and previous.get("best") is not None:
                best = previous["best"]
                centre = [self.axes[t.key].index(best.values[t.key]) for t in others]
                grids = [sorted({max(0, c - d), c, min(self.axes[t.key].top, c + d)})
                         for t, c, d in zip(others, centre, [max(1, a.top // (OUTER_POINTS - 1)) for a in
                                                             (self.axes[t.key] for t in others)])]
            points = [list(indices) for indices in itertools.product(*grids)]
            at(points[0])
            at_many(points[1:])
            self._refine_outer(others, at, results)
        feasible = [c for c, ok in results.values() if ok]
        if feasible:
            best = max(feasible, key=lambda c: (self.score(c), c.worst_slack))
        else:
            best = max((c for c, _ in results.values()), key=lambda c: c.worst_slack)
        return best, bool(feasible), {"hints": {**upper, **hints}, "best": best}

    def _refine_outer(self, others, at, results):
        """Brent (one other parameter) or Nelder-Mead (more) on the grid coordinates around the best scan point."""
        import scipy.optimize

        def score_of(indices):
            candidate, ok = at([int(round(i)) for i in indices])
            return -self.score(candidate) if ok else 1e30 - candidate.worst_slack

        feasible = [(k, c) for k, (c, ok) in results.items() if ok]
        if not feasible:
            return
        centre, _ = max(feasible, key=lambda kc: self.score(kc[1]))
        if len(others) == 1:
            axis = self.axes[others[0].key]
            width = max(1, axis.top // (OUTER_POINTS - 1))
            lo, hi = max(0, centre[0] - width), min(axis.top, centre[0] + width)
            if hi - lo < 2:
                return
            scipy.optimize.minimize_scalar(lambda x: score_of([x]), bounds=(lo, hi), method="bounded",
                                           options={"xatol": 1.0, "maxiter": 4})
        else:
            simplex_step = [max(1, self.axes[t.key].top // (2 * (OUTER_POINTS - 1))) for t in others]
            start = np.array(centre, dtype=float)
            simplex = [start] + [start + np.eye(len(others))[j] * simplex_step[j] for j in range(len(others))]
            scipy.optimize.minimize(score_of, start, method="Nelder-Mead",
                                    options={"initial_simplex": np.array(simplex), "xatol": 1.0, "maxfev": 12})

    def _search_general(self, plants, previous):
        import scipy.optimize

        tunables = list(self.settings.tunables)
        axes = [self.axes[t.key] for t in tunables]

        def values_of(indices):
            values = {t.key: a.value(int(round(i))) for t, a, i in zip(tunables, axes, indices)}
            for t in tunables:          # keep a `below` tunable below its partner
                if t.below in values and values[t.key] >= values[t.below]:
                    values[t.key] = self.axes[t.key].value(self.axes[t.key].index(values[t.below]) - 1)
            return values

        if previous is not None and previous.get("best") is not None:
            start = [a.index(previous["best"].values[t.key]) for t, a in zip(tunables, axes)]
            grid = [start]
        else:
            grid = [list(p) for p in itertools.product(*(a.spread(OUTER_POINTS if len(axes) > 1 else SCAN_POINTS + 4)
                                                         for a in axes))]
        candidates = self.evaluate_many([values_of(i) for i in grid], plants)
        scored = list(zip(grid, candidates))

        def objective(indices):
            [c] = self.evaluate_many([values_of(indices)], plants)
            scored.append((list(indices), c))
            return -self.score(c) if c.feasible else 1e30 - c.worst_slack

        feasible = [(i, c) for i, c in scored if c.feasible]
        start = max(feasible, key=lambda ic: self.score(ic[1]))[0] if feasible else \
            max(scored, key=lambda ic: ic[1].worst_slack)[0]
        steps = [max(1, a.top // (2 * (OUTER_POINTS - 1))) for a in axes]
        x0 = np.array(start, dtype=float)
        simplex = [x0] + [x0 + np.eye(len(axes))[j] * steps[j] for j in range(len(axes))]
        scipy.optimize.minimize(objective, x0, method="Nelder-Mead",
                                options={"initial_simplex": np.array(simplex), "xatol": 1.0, "maxfev": 16})
        feasible = [c for _, c in scored if c.feasible]
        if feasible:
            best = max(feasible, key=lambda c: (self.score(c), c.worst_slack))
        else:
            best = max((c for _, c in scored), key=lambda c: c.worst_slack)
        return best, bool(feasible), {"best": best}


# ----------------------------------------------------------------------------- worst case inside the box

def _unit_to_plant(box, x):
    return {name: lo + (hi - lo) * (float(xi) + 1.0) / 2.0 for (name, (lo, hi)), xi in zip(box.items(), x)}


class _Budget(Exception):
    """The worst-case search has used its evaluations."""


def worst_case(evaluator, values, box, requirements, start_corner, which: str) -> dict:
    """The worst slack of the ``which`` requirements (``"loop"`` or ``"scenario"``) inside the uncertainty box.

    Bounded L-BFGS-B on the box scaled to ``[-1, 1]^k``, from ``start_corner``,
    minimising the smallest slack; its gradient is a forward difference
    measured in one parallel batch with the point itself, and it stops after
    :data:`WORST_CASE_CALLS` such batches. The scenario requirements are
    measured without the linearised loop; the loop's, at rest at each plant of
    the box (the operating envelope, which holds every corner already, is
    measured with the nominal plant), so a margin found here can be better than
    the nominal plant's worst over its envelope.

    Returns
    -------
    dict
        ``requirement`` (name), ``measured``, ``limit``, ``slack``, ``passed``,
        ``plant`` (the parameter values where it occurs), ``evaluations``.
    """
    import scipy.optimize

    keys = LOOP_REQUIREMENTS if which == "loop" else SCENARIO_REQUIREMENTS
    table = {k: v for k, v in requirements.items() if k in keys}
    if not table or not box:
        return {}
    names = list(box)
    seen, calls = [], [0]
    step = 0.05

    def slack_and_gradient(x):
        if calls[0] >= WORST_CASE_CALLS:
            raise _Budget
        calls[0] += 1
        x = np.clip(np.asarray(x, dtype=float), -1.0, 1.0)
        steps = [step if xi + step <= 1.0 else -step for xi in x]
        points = [x] + [x + np.eye(len(x))[i] * steps[i] for i in range(len(x))]
        plants = [_unit_to_plant(box, p) for p in points]
        measured = evaluator.measure([(values, p) for p in plants], loop=which == "loop")
        slacks = []
        for plant, m in zip(plants, measured):
            checks = [c for c in check_requirements(table, m) if c.key != "closed_loop_stable" or which == "loop"]
            worst = min(checks, key=lambda c: c.slack)
            seen.append((worst, plant))
            slacks.append(max(min(worst.slack, 1e6), -1e6))
        gradient = np.array([(slacks[i + 1] - slacks[0]) / steps[i] for i in range(len(x))])
        return slacks[0], gradient

    x0 = np.array([-1.0 if start_corner.get(n, sum(box[n]) / 2) <= sum(box[n]) / 2 else 1.0 for n in names])
    try:
        scipy.optimize.minimize(slack_and_gradient, x0, jac=True, method="L-BFGS-B",
                                bounds=[(-1.0, 1.0)] * len(names), options={"maxfun": WORST_CASE_CALLS})
    except _Budget:
        pass
    check, plant = min(seen, key=lambda cp: cp[0].slack)
    return {"requirement": check.name, "measured": check.measured, "limit": check.limit, "op": check.op,
            "slack": check.slack, "passed": check.passed, "plant": plant, "evaluations": len(seen)}


# ----------------------------------------------------------------------------- the result

@dataclasses.dataclass(frozen=True)
class TuneResult(Result):
    """What :func:`tune` chose and why.

    Attributes
    ----------
    design : str
        The tuned design's name.
    controller : str
    feasible : bool
        Every requirement met at every corner (and at the worst cases found inside the box).
    values : dict
        The chosen values (``{key: value}``); for an infeasible problem, the closest miss.
    objective : dict
        ``name``, ``quantity``, ``unit``, ``direction``, ``value``.
    parameters : list of dict
        The tuned tunables with the bounds searched.
    requirements : list of dict
        Per requirement (and scenario): ``name``, ``op``, ``limit``, ``nominal``
        (measured on the design's plant), ``worst`` (over every corner and the
        worst-case points), ``worst_plant`` (where), ``passed``.
    binding : dict
        The requirement of the smallest slack over the corners: ``name``,
        ``measured``, ``limit``, ``slack``, ``corner`` (for an infeasible problem:
        how close the best design came).
    worst_case : dict
        ``loop`` and ``scenario``: the worst slack found inside the box (see :func:`worst_case`).
    monte_carlo : dict
        ``draws``, ``met`` (draws meeting every requirement), ``worst`` (the worst
        draw's binding requirement).
    corners : list of dict
        Every corner of ``[uncertainty]`` (the active ones marked).
    limits : dict
        :func:`physical_limits` of the actuator.
    explored : list of dict
        Every candidate the search measured on the nominal plant: ``values``,
        ``feasible`` (at the plants of its round), ``worst_slack``,
        ``phase_margin_deg``, ``noise_gain``.
    rounds : int
    evaluations : dict
        ``computed`` and ``cached`` measurements, ``iterations`` (batches).
    elapsed_s : float
    settings : dict
    """

    design: str
    controller: str
    feasible: bool
    values: dict
    objective: dict
    parameters: list
    requirements: list
    binding: dict
    worst_case: dict
    monte_carlo: dict
    corners: list
    limits: dict
    explored: list
    rounds: int
    evaluations: dict
    elapsed_s: float
    settings: dict


def _requirement_summary(final_checks) -> list:
    """Per requirement name: nominal, worst (and where), passed -- from ``[(plant, checks)]``."""
    out = {}
    for index, (plant, checks) in enumerate(final_checks):
        for c in checks:
            entry = out.setdefault(c.name, {"name": c.name, "key": c.key, "scenario": c.scenario,
                                            "quantity": c.quantity, "unit": c.unit, "op": c.op, "limit": c.limit,
                                            "nominal": None, "worst": None, "worst_slack": math.inf,
                                            "worst_plant": {}, "passed": True})
            if index == 0:
                entry["nominal"] = c.measured
            if c.slack < entry["worst_slack"]:
                entry.update(worst=c.measured, worst_slack=c.slack, worst_plant=dict(plant))
            entry["passed"] = entry["passed"] and c.passed
    return list(out.values())


def tune(design, controller=None, *, workers: int = 1, dask=None, progress=None, quiet: bool = True) -> TuneResult:
    """Choose ``controller``'s tunables of ``design`` from its ``[requirements]`` (see the module docstring).

    Parameters
    ----------
    design : Design
    controller : str, optional
        Default ``[design] controller``.
    workers : int
        Processes measuring in parallel.
    dask : None, str or distributed.Client
        Measure on Dask (see :func:`~ehss_design.studies.dask_backend.dask_client`).
    progress : callable, optional
        ``progress(label, done, total, failed)`` (see :class:`~ehss_design.studies.progress.Progress`).
    quiet : bool
        No progress bar.

    Returns
    -------
    TuneResult
        ``feasible`` False when no design in the bounds meets the requirements
        (``binding`` says which requirement, how close, ``limits`` the actuator's limits).
    """
    from ehss_design.studies.dask_backend import dask_client
    from ehss_design.studies.progress import Progress
    from ehss_design.threads import single_blas_thread

    start = time.perf_counter()
    settings = tune_settings(design, controller)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError("--workers", workers, "must be an integer >= 1")
    check_requirement_tables(design)
    base = frozen_scenarios(design)
    fixed = {k: v for k, v in registry.tunable_values(settings.controller, base).items()
             if k not in {t.key for t in settings.tunables} and v is not None}
    uncertainty = Uncertainty.from_table({k: v for k, v in base.table("uncertainty").items() if v is not None})
    corners = uncertainty.corners(base.plant)
    box = uncertainty.box(base.plant)
    with dask_client(dask) as client, single_blas_thread(), \
            Progress(0, label="tune", quiet=quiet, callback=progress, unit="measurement") as bar:
        evaluator = Evaluator(base, settings.controller, workers=workers, client=client, progress=bar)
        try:
            result = _run(evaluator, settings, fixed, corners, box, uncertainty, base)
        finally:
            evaluator.close()
    values, feasible, best, final_checks, rounds, active, worst, monte_carlo, search = result
    scores = search.score(best) if feasible else None
    quantity, unit, direction = OBJECTIVES[settings.objective]
    objective_value = None
    if scores is not None:
        objective_value = scores if direction == "max" else -scores
    explored = {}
    for (values_key, _), c in search.explored.items():      # the last round's verdict of each point
        explored[values_key] = {"values": dict(values_key), "feasible": c.feasible, "worst_slack": c.worst_slack,
                                "phase_margin_deg": c.measured.get("phase_margin_deg"),
                                "noise_gain": c.measured.get("noise_gain"), "binding": c.binding["name"]}
    explored = list(explored.values())
    tuned = tuned_design(base, values) if feasible else base
    return TuneResult(
        design=tuned.name, controller=settings.controller, feasible=feasible, values=dict(values),
        objective={"name": settings.objective, "quantity": quantity, "unit": unit, "direction": direction,
                   "value": objective_value},
        parameters=[t.to_dict() for t in settings.tunables],
        requirements=_requirement_summary(final_checks), binding=dict(best.binding), worst_case=worst,
        monte_carlo=monte_carlo,
        corners=[{"plant": c, "active": c in active} for c in corners],
        limits=physical_limits(base), explored=explored, rounds=rounds,
        evaluations={"computed": evaluator.computed, "cached": evaluator.cached, "iterations": search.iterations},
        elapsed_s=time.perf_counter() - start,
        settings={**settings.to_dict(), "fixed": fixed, "uncertainty": uncertainty.to_dict(),
                  "workers": workers, "backend": "local" if dask is None else "dask",
                  "requirements": evaluator.requirements})


def _run(evaluator, settings, fixed, corners, box, uncertainty, base):
    """Search on the active plants, check every corner and the box, grow the active set; then the Monte Carlo."""
    search = _Search(evaluator, settings, fixed)
    active, previous, worst = [{}], None, {}
    if corners:             # start with the corner the design as given is worst at (one parallel batch)
        start = {**fixed, **{t.key: v for t, v in zip(settings.tunables, _start_values(settings, base))}}
        first = _candidate(start, corners, evaluator.measure([(start, c) for c in corners]), evaluator.requirements)
        active.append(first.binding["corner"])
    for rounds in range(1, settings.max_rounds + 1):
        best, found, previous = search.search(active, previous)
        values = {**fixed, **best.values}
        if not found:
            final = best
            break
        extra = [p for p in active[1:] if p not in corners]
        plants = [{}] + corners + extra
        final = _candidate(best.values, plants, evaluator.measure([(values, p) for p in plants]),
                           evaluator.requirements)
        if not final.feasible:
            active.append(final.binding["corner"])
            continue
        if settings.worst_case and box:
            start = final.binding["corner"] or (corners[0] if corners else {})
            worst = {}
            for which in ("loop", "scenario"):
                point = worst_case(evaluator, values, box, evaluator.requirements, start, which)
                if point:
                    worst[which] = point
            violating = [w for w in worst.values() if not w["passed"]]
            if violating:
                point = min(violating, key=lambda w: w["slack"])["plant"]
                active.append(point)
                final = _candidate(best.values, plants + [point],
                                   evaluator.measure([(values, p) for p in plants + [point]]), evaluator.requirements)
                continue
        break
    feasible = final.feasible
    final_checks = [(p["corner"], p["checks"]) for p in final.checks]
    monte_carlo = _monte_carlo(evaluator, values, uncertainty, base, settings.monte_carlo_draws) if feasible else {}
    return values, feasible, final, final_checks, rounds, active, worst, monte_carlo, search


def _start_values(settings, base) -> list:
    """The design's own values of the tuned parameters, moved into their bounds (the middle when unset)."""
    given = registry.tunable_values(settings.controller, base)
    out = []
    for t in settings.tunables:
        value = given.get(t.key)
        if value is None:
            value = math.sqrt(t.lower * t.upper) if t.scale == "log" else (t.lower + t.upper) / 2
        out.append(t.clip(value))
    for i, t in enumerate(settings.tunables):      # a `below` partner's order kept
        if t.below is not None:
            partner = next((j for j, u in enumerate(settings.tunables) if u.key == t.below), None)
            if partner is not None and out[i] >= out[partner]:
                out[i] = t.clip(out[partner] / 2)
    return out


def _monte_carlo(evaluator, values, uncertainty, base, draws) -> dict:
    """``draws`` plants of ``[uncertainty]`` (its seed): how many meet every requirement, and the worst draw."""
    if not uncertainty.distributions or draws == 0:
        return {}
    sampler = dataclasses.replace(uncertainty, draws=draws)
    plants = [sampler.draw(j, base.plant) for j in range(draws)]
    measured = evaluator.measure([(values, p) for p in plants])
    met, worst = 0, None
    for plant, m in zip(plants, measured):
        checks = check_requirements(evaluator.requirements, m)
        c = min(checks, key=lambda c: c.slack)
        met += c.slack >= 0
        if worst is None or c.slack < worst["slack"]:
            worst = {"requirement": c.name, "measured": c.measured, "limit": c.limit, "slack": c.slack, "plant": plant}
    return {"draws": draws, "met": met, "seed": uncertainty.seed, "worst": worst}


# ----------------------------------------------------------------------------- the tuned design file

def tuned_design(base, values) -> Design:
    """``base`` (scenarios frozen) with the chosen ``values``."""
    return frozen_scenarios(base).with_values(dict(values))


def tuned_design_text(result: TuneResult, base, path=None, record=None) -> str:
    """The tuned design as TOML: a comment block of how the values were chosen, then every table.

    ``path`` is where the file will be written (plugins are re-pointed relative
    to it); ``record`` the JSON result's path, stored as ``[tune] record``
    (relative to the file) for the report's "How the gains were chosen".
    """
    from ehss_design.model.schema import toml_text

    design = tuned_design(base, result.values)
    data = design.to_dict()
    folder = Path(path).resolve().parent if path is not None else None
    plugins = data.get("design", {}).get("plugins")
    if plugins and base.source and folder is not None:
        origin = Path(base.source).resolve().parent
        data["design"]["plugins"] = [os.path.relpath((origin / p).resolve(), folder) for p in plugins]
    if path is not None:            # a tuned design is a design of its own: its report goes to reports/<file stem>
        from ehss_design.design.designs import _name_from_source

        data["design"]["name"] = _name_from_source(str(path))
    if record is not None and folder is not None:
        data.setdefault("tune", {})["record"] = os.path.relpath(Path(record).resolve(), folder)
    lines = [f"# Design {data['design']['name']}: {base.name} tuned by `ehss-design tune` ({result.controller}).", "#"]
    objective = result.objective
    lines.append(f"# Objective: {objective['name']} ({objective['quantity']}) = {objective['value']:.6g} "
                 f"{objective['unit']}".rstrip())
    lines.append("# Chosen: " + ", ".join(f"{k} = {v:g}" for k, v in result.values.items()))
    bounds = ", ".join(f"{p['key']} in [{p['lower']:g}, {p['upper']:g}]" for p in result.parameters)
    lines.append(f"# Searched: {bounds}; grid step {result.settings['tolerance']:g} (relative).")
    lines.append(f"# Checked at the nominal plant and {len(result.corners)} corners of [uncertainty]"
                 + (", then a worst-case search inside the box" if result.worst_case else "")
                 + (f", then {result.monte_carlo['met']} of {result.monte_carlo['draws']} Monte Carlo plants "
                    "meet every requirement" if result.monte_carlo else "") + ".")
    lines.append("# Requirements (worst case over the plants checked, and where):")
    for r in result.requirements:
        if r["key"] == "closed_loop_stable":
            continue
        where = ", ".join(f"{k} = {v:.6g}" for k, v in r["worst_plant"].items()) or "nominal plant"
        lines.append(f"#   {r['name']}: {r['op']} {r['limit']:.6g} {r['unit']}".rstrip()
                     + f"; worst {_fmt(r['worst'])} at {where}")
    lines.append(f"# Binding: {result.binding['name']} (slack {result.binding['slack']:.3g}).")
    lines.append(f"# {result.evaluations['computed']} measurements computed, {result.evaluations['cached']} "
                 f"read from the cache, {result.rounds} round(s), {result.elapsed_s:.1f} s.")
    if not base.table("scenario"):
        lines.append("# The scenarios are the ones sized for the design before tuning, written out so that the "
                     "requirements stay about the same motion.")
    return "\n".join(lines) + "\n\n" + toml_text(data)


def _fmt(value):
    return "n/a" if value is None else f"{value:.6g}"
