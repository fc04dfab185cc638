"""What a sweep runs: a design, a grid of modified designs, controllers and Monte Carlo draws.

A :class:`SweepSpec` is built from a :class:`~ehss_design.design.Design` and its
``[sweep]`` and ``[uncertainty]`` tables (:meth:`SweepSpec.from_design`, with
keyword overrides that win over the file). Everything a run depends on is in
the spec's design, so ``spec.design.save(path)`` (the ``sweep.toml`` of a
sweep's directory) rebuilds the same spec.

The grid
--------
The axes are the observer bandwidth (``[sweep] bandwidth``, the design key
``observer.bandwidth``) and the controller-table keys of ``[sweep] gains``: a
plain name (``k3``) is the key of the one registered controller table that has
it (``bsmc.k3``); a dotted name (``ladrc.bandwidth``) names the table. A grid
point is the design modified by :meth:`Design.with_values` with one value per
axis (the Cartesian product of the axes, in order, the last axis varying
fastest), and each controller's gains at the point are ``design.gains(controller)``.

Runs that would repeat
----------------------
An axis along which a controller's gains do not change (PID with explicit
gains does not depend on the observer bandwidth; CFO-BSMC does not read
``[ladrc]``) does not multiply that controller's runs: the controller's
*points* are the distinct combinations of the axes that change its gains, each
run once, and the axes that do not are recorded as ``None`` in the point's
``grid``. A one-value axis is recorded with its value.

Draws
-----
Draw ``j`` of the plant is :meth:`ehss_design.model.uncertainty.Uncertainty.draw`
(``default_rng(SeedSequence(seed, spawn_key=(j,)))``): the same plant at every
grid point and for every controller (common random numbers). Without
distributions each point runs once, on the design's plant. The controllers
always know the design's plant (the nominal one).
"""

import dataclasses
import functools
import itertools
import math
import pickle

from ehss_design.design import Design, registry, schema
from ehss_design.design.designs import DEFAULT_SCENARIO
from ehss_design.errors import InputError
from ehss_design.model.schema import FIXED_TABLES, parse_grid
from ehss_design.model.uncertainty import Uncertainty, parse_distribution
from ehss_design.results import Result, attached, jsonable

__all__ = [
    "BANDWIDTH_AXIS",
    "SWEEP_KEYS",
    "Axis",
    "Point",
    "Task",
    "SweepSpec",
    "resolve_gain_key",
    "run_key",
    "point_key",
    "MAX_SWEEP_POINTS",
    "MAX_RUNS",
]

#: Most grid points of one sweep (the product of the axes' lengths). Each point's design and gains
#: are built before any run, a few milliseconds a point and controller, so this bounds the
#: preparation to a minute or two; it is checked before anything is built.
MAX_SWEEP_POINTS = 10_000
#: Most runs of one sweep. Every run is a task (about 1.3 kB) and a result row held in memory, so a
#: million runs need a few GB; split a larger study into several sweeps (each its own directory).
MAX_RUNS = 1_000_000

#: The design key of the ``[sweep] bandwidth`` axis.
BANDWIDTH_AXIS = "observer.bandwidth"
#: The ``[sweep]`` keys :meth:`SweepSpec.from_design` accepts as overrides.
SWEEP_KEYS = ("controllers", "bandwidth", "gains", "scenario", "duration", "chunk_size", "margins")
_UNCERTAINTY_OVERRIDES = ("uncertainty", "draws", "seed")
_FIXED = frozenset(t.name for t in FIXED_TABLES)
_NUMERIC = ("number", "integer")


def run_key(controller: str, point: int, draw: int) -> str:
    """The key of one run in the journal: ``"controller:point:draw"``."""
    return f"{controller}:{int(point)}:{int(draw)}"


def point_key(controller: str, point: int) -> str:
    """The key of one controller's grid point: ``"controller:point"``."""
    return f"{controller}:{int(point)}"


# ----------------------------------------------------------------------------- axes

def _controller_tables(include_fixed: bool) -> dict:
    tables = {}
    for controller in registry.controllers():
        for table in controller.tables:
            if include_fixed or table.name not in _FIXED:
                tables.setdefault(table.name, table)
    return tables


def resolve_gain_key(key: str, field: str = "sweep.gains") -> str:
    """The dotted design key ``table.key`` of a ``[sweep] gains`` entry.

    A plain name must be a numeric key of exactly one registered controller's
    own table (``k3`` -> ``bsmc.k3``); a dotted name must be a numeric key of a
    table some registered controller reads (``ladrc.bandwidth``). The observer
    bandwidth is the ``[sweep] bandwidth`` axis, not a gains entry.

    Raises
    ------
    InputError
        For an unknown, ambiguous or non-numeric key.
    """
    if not isinstance(key, str) or not key.strip():
        raise InputError(field, key, "must be a key name")
    key = key.strip()
    if "." in key:
        table_name, name = key.split(".", 1)
        tables = _controller_tables(include_fixed=True)
        table = tables.get(table_name)
        if table is None:
            raise InputError(f"{field}.{key}", key, f"unknown controller table (known: {', '.join(tables)})")
        if name not in table.key_names():
            raise InputError(f"{field}.{key}", key, f"unknown key of [{table_name}] "
                                                    f"(known: {', '.join(table.key_names())})")
        if table.key(name).kind not in _NUMERIC:
            raise InputError(f"{field}.{key}", key, "is not a number and cannot be a grid axis")
        dotted = f"{table_name}.{name}"
    else:
        tables = _controller_tables(include_fixed=False)
        found = [f"{t.name}.{key}" for t in tables.values()
                 if key in t.key_names() and t.key(key).kind in _NUMERIC]
        if not found:
            known = sorted({f"{t.name}.{k.name}" for t in tables.values() for k in t.keys if k.kind in _NUMERIC})
            raise InputError(f"{field}.{key}", key, f"no controller table has this key (known: {', '.join(known)})")
        if len(found) > 1:
            raise InputError(f"{field}.{key}", key, f"is a key of several tables; give one of {', '.join(found)}")
        dotted = found[0]
    if dotted == BANDWIDTH_AXIS:
        raise InputError(f"{field}.{key}", key, "the observer bandwidth is the [sweep] bandwidth axis")
    return dotted


@dataclasses.dataclass(frozen=True)
class Axis(Result):
    """One axis of the grid: a design key and its values, increasing."""

    key: str
    values: tuple

    @property
    def table(self) -> str:
        """The design-file table of the swept key (``observer`` for ``observer.bandwidth``)."""
        return self.key.split(".", 1)[0]

    @property
    def name(self) -> str:
        """The swept key's name within its table."""
        return self.key.split(".", 1)[1]


def _axis(key: str, values, field: str) -> Axis:
    table_name, name = key.split(".", 1)
    table = _controller_tables(include_fixed=True)[table_name]
    grid = parse_grid(values, field)
    spec = table.key(name)
    return Axis(key, tuple(spec.parse(table_name, v) for v in grid))


# ----------------------------------------------------------------------------- points and tasks

@dataclasses.dataclass(frozen=True)
class Point(Result):
    """One controller at one grid point.

    Attributes
    ----------
    controller : str
    index : int
        Position among the controller's points.
    grid : dict
        Axis key -> value; ``None`` for an axis along which this controller's gains do not change.
    values : dict
        The design values of the grid point the runs use (every axis).
    gains : ControllerGains
        The controller's gains there (values and provenance).
    design : Design
        The modified design (not part of comparisons or :meth:`to_dict`).
    """

    controller: str
    index: int
    grid: dict
    values: dict
    gains: object
    design: object = attached()

    @property
    def key(self) -> str:
        """The point's key in the journal (controller and index)."""
        return point_key(self.controller, self.index)

    def to_dict(self) -> dict:
        """JSON-safe dictionary: controller, point index, grid values, gains and their provenance."""
        return jsonable({"controller": self.controller, "point": self.index, "grid": self.grid,
                         "values": self.values, "gains": self.gains.values, "provenance": self.gains.provenance})


@dataclasses.dataclass(frozen=True)
class Task:
    """One run: a controller at one of its points against one drawn plant.

    Attributes
    ----------
    index : int
        Position in :meth:`SweepSpec.tasks` (fixed by the spec).
    controller : str
    point : int
        Index of the controller's :class:`Point`.
    draw : int
        Monte Carlo draw (0 for the nominal plant without distributions).
    grid : dict
        The point's grid (see :attr:`Point.grid`).
    plant : dict
        The drawn values of the uncertain plant parameters (the rest are the design's).
    """

    index: int
    controller: str
    point: int
    draw: int
    grid: dict
    plant: dict

    @property
    def key(self) -> str:
        """The run's journal key (:func:`run_key`)."""
        return run_key(self.controller, self.point, self.draw)


# ----------------------------------------------------------------------------- the spec

def _rebuild(source, tables: dict, allow_plugins=None) -> Design:
    """A design from complete tables (``None`` meaning "derived", as :meth:`Design.with_values` builds them)."""
    known = {t.name: t for t in schema()}
    clean = {}
    for name, table in tables.items():
        if known[name].named:
            clean[name] = table
        else:
            clean[name] = {k: v for k, v in table.items() if v is not None}
    return Design(clean, source=source, allow_plugins=allow_plugins)


def _ordered(values: dict) -> dict:
    """Grid values in the order :meth:`Design.with_values` keeps them all: bandwidth keys last."""
    return dict(sorted(values.items(), key=lambda kv: kv[0].endswith(".bandwidth")))


def _point_design(base: Design, values: dict) -> Design:
    design = base.with_values(_ordered(values))
    for key, value in values.items():
        table, name = key.split(".", 1)
        held = design.table(table).get(name)
        if held is None or float(held) != float(value):
            others = ", ".join(k for k in values if k != key and k.split(".", 1)[0] == table)
            raise InputError("sweep.gains", key,
                             f"cannot be varied together with {others or 'the other axes'} "
                             "(a table's gains and its bandwidth exclude each other)")
    return design


def _default_scenario(design: Design) -> str:
    if design.tables["scenario"] == Design.paper().tables["scenario"]:
        return DEFAULT_SCENARIO
    return design.scenario_names[0]


@dataclasses.dataclass(frozen=True, eq=False)
class SweepSpec:
    """Everything that defines a sweep, read from a design's ``[sweep]`` and ``[uncertainty]`` tables.

    Construct with :meth:`from_design`. ``SweepSpec(design)`` resolves the
    tables (defaults filled in, names resolved) and keeps the resolved design
    as :attr:`design`, so two specs are equal when their designs are, and
    ``SweepSpec(spec.design) == spec``.

    Attributes
    ----------
    design : Design
        The base design with resolved ``[sweep]`` and ``[uncertainty]`` tables.
    controllers : tuple of str
        Registered controllers swept (``"all"``: every one, in listing order).
    axes : tuple of Axis
        The observer bandwidth first, then the ``[sweep] gains`` keys in their order.
    uncertainty : Uncertainty
    scenario : str
        The scenario of the design every run simulates (default: ``case2`` for a
        design with the paper's scenarios, else the design's first one).
    duration : float
        Simulated time per run [s] (default: the scenario's own duration, else
        ``[simulation] duration``).
    chunk_size : int
        Runs per batch (one engine call, one Dask task).
    margins : bool
        Compute the linearised margins once per point.

    Raises
    ------
    InputError
        For an unknown controller, axis, scenario or engine option, a
        decreasing or repeated grid, a grid point whose gains cannot be
        designed, ``draws`` without a distribution, more than
        :data:`MAX_SWEEP_POINTS` grid points or :data:`MAX_RUNS` runs, or a
        scenario whose load reaches the nominal plant's force capacity
        ``P_s A`` (refused as ``simulate`` refuses it) -- all before any run.
    """

    design: Design
    controllers: tuple = dataclasses.field(init=False)
    axes: tuple = dataclasses.field(init=False)
    uncertainty: Uncertainty = dataclasses.field(init=False)
    scenario: str = dataclasses.field(init=False)
    duration: float = dataclasses.field(init=False)
    chunk_size: int = dataclasses.field(init=False)
    margins: bool = dataclasses.field(init=False)

    def __post_init__(self):
        design = self.design
        if not isinstance(design, Design):
            raise InputError("design", type(design).__name__, "must be a Design")
        set_ = functools.partial(object.__setattr__, self)
        sweep = design.table("sweep")
        names = sweep["controllers"]
        if names is None:
            controllers = (design.controller,)
        elif names == "all":
            controllers = registry.names()
        else:
            controllers = tuple(registry.get(n).name for n in names)
        if not controllers:
            raise InputError("sweep.controllers", names, "no controller is registered")
        bandwidths = sweep["bandwidth"] if sweep["bandwidth"] is not None else (design.observer_bandwidth,)
        axes = [Axis(BANDWIDTH_AXIS, tuple(float(b) for b in bandwidths))]
        for key, values in (sweep["gains"] or {}).items():
            dotted = resolve_gain_key(key)
            if any(a.key == dotted for a in axes):
                raise InputError(f"sweep.gains.{key}", key, f"{dotted} is given twice")
            axes.append(_axis(dotted, values, f"sweep.gains.{key}"))
        uncertainty = Uncertainty.from_table({k: v for k, v in design.table("uncertainty").items() if v is not None})
        scenario = sweep["scenario"] or _default_scenario(design)
        scenario_object = design.scenario(scenario)          # an unknown name is an InputError here
        duration = sweep["duration"]
        if duration is None:
            duration = scenario_object.duration or design.table("simulation")["duration"]
        set_("controllers", controllers)
        set_("axes", tuple(axes))
        set_("uncertainty", uncertainty)
        set_("scenario", scenario)
        set_("duration", float(duration))
        set_("chunk_size", int(sweep["chunk_size"]))
        set_("margins", bool(sweep["margins"]))
        tables = {k: dict(v) for k, v in design.tables.items()}
        tables["sweep"] = {"controllers": list(controllers), "bandwidth": list(axes[0].values),
                           "gains": {a.key: list(a.values) for a in axes[1:]} or None, "scenario": scenario,
                           "duration": float(duration), "chunk_size": self.chunk_size, "margins": self.margins}
        tables["uncertainty"] = {"seed": uncertainty.seed, "draws": uncertainty.draws,
                                 **{d.parameter: d.to_dict() for d in uncertainty.distributions}}
        set_("design", _rebuild(design.source, tables, design.allow_plugins))
        options = self.engine_options()          # [simulation] checked before any run
        grid_points = math.prod(len(a.values) for a in axes)
        if grid_points > MAX_SWEEP_POINTS:       # before a single point's design is built
            raise InputError("sweep", f"{grid_points} grid points",
                             f"at most {MAX_SWEEP_POINTS} grid points in one sweep (the product of the "
                             "bandwidth and gain grids' lengths)")
        count = sum(len(self.points(c)) for c in controllers) * uncertainty.count
        if count > MAX_RUNS:                     # before a single task is built
            raise InputError("sweep", f"{count} runs",
                             f"at most {MAX_RUNS} runs in one sweep (grid points x controllers x draws); "
                             "split the study into several sweeps")
        from ehss_design.simulation.runs import check_load

        check_load(self.scenario_object, self.design.true_plant, options)   # as simulate refuses it

    # -- construction -----------------------------------------------------------------

    @classmethod
    def from_design(cls, design: Design = None, **overrides) -> "SweepSpec":
        """The sweep of ``design`` (default: the paper's), with ``overrides`` winning over its tables.

        Parameters
        ----------
        design : Design, optional
        **overrides
            ``[sweep]`` keys -- ``controllers`` (names, a comma list or
            ``"all"``), ``bandwidth`` (a grid: number, list, ``"start:stop:count"``),
            ``gains`` (``{key: grid}``, merged into the file's; a key given in both
            takes the override), ``scenario``, ``duration``, ``chunk_size``,
            ``margins`` -- and ``uncertainty`` (``{parameter: distribution}``
            merged into the file's, or an :class:`Uncertainty` replacing it),
            ``draws``, ``seed``. ``None`` values are ignored.

        Examples
        --------
        >>> spec = SweepSpec.from_design(Design.paper(), controllers="all", bandwidth="300:600:2",
        ...                              uncertainty={"m": "uniform:10%"}, draws=3)
        >>> [a.key for a in spec.axes], spec.uncertainty.count
        (['observer.bandwidth'], 3)
        """
        design = Design.paper() if design is None else design
        if not isinstance(design, Design):
            raise InputError("design", type(design).__name__, "must be a Design")
        overrides = {k: v for k, v in overrides.items() if v is not None}
        unknown = sorted(set(overrides) - set(SWEEP_KEYS) - set(_UNCERTAINTY_OVERRIDES))
        if unknown:
            raise InputError("sweep option", ", ".join(unknown),
                             f"unknown (known: {', '.join(SWEEP_KEYS + _UNCERTAINTY_OVERRIDES)})")
        tables = {k: dict(v) for k, v in design.tables.items()}
        sweep = tables["sweep"]
        for key in SWEEP_KEYS:
            if key not in overrides:
                continue
            if key == "gains":
                sweep["gains"] = _merge_gains(sweep.get("gains"), overrides["gains"])
            else:
                sweep[key] = list(overrides[key]) if isinstance(overrides[key], tuple) else overrides[key]
        uncertainty = tables["uncertainty"]
        given = overrides.get("uncertainty")
        if isinstance(given, Uncertainty):
            uncertainty = {"seed": given.seed, "draws": given.draws,
                           **{d.parameter: d.to_dict() for d in given.distributions}}
        elif given is not None:
            if not isinstance(given, dict):
                raise InputError("uncertainty", given, "must be {parameter: distribution} or an Uncertainty")
            for parameter, distribution in given.items():
                parse_distribution(parameter, distribution)
                uncertainty[parameter] = distribution
        for key in ("draws", "seed"):
            if key in overrides:
                uncertainty[key] = overrides[key]
        tables["uncertainty"] = uncertainty
        return cls(_rebuild(design.source, tables, design.allow_plugins))

    # -- the grid -------------------------------------------------------------------

    @functools.cached_property
    def _grid(self) -> tuple:
        axes = self.axes
        sizes = [len(a.values) for a in axes]
        if math.prod(sizes) > MAX_SWEEP_POINTS:
            raise InputError("sweep", f"{math.prod(sizes)} grid points",
                             f"at most {MAX_SWEEP_POINTS} grid points in one sweep")
        combos = list(itertools.product(*(range(n) for n in sizes)))
        designs = [_point_design(self.design, {a.key: a.values[i] for a, i in zip(axes, combo)}) for combo in combos]
        return combos, designs

    @functools.cached_property
    def _points(self) -> dict:
        combos, designs = self._grid
        axes = self.axes
        out = {}
        for name in self.controllers:
            gains = []
            for combo, design in zip(combos, designs):
                try:
                    gains.append(design.gains(name))
                except InputError as exc:
                    values = ", ".join(f"{a.key} = {a.values[i]:g}" for a, i in zip(axes, combo))
                    raise InputError(f"sweep point {values}", name, f"gains cannot be designed: {exc}") from None
            by_combo = {combo: g for combo, g in zip(combos, gains)}
            active = []
            for k, axis in enumerate(axes):
                if len(axis.values) == 1:
                    active.append(True)
                    continue
                active.append(any(by_combo[c].values != by_combo[c[:k] + (0,) + c[k + 1:]].values for c in combos))
            points, seen = [], {}
            for combo, design, g in zip(combos, designs, gains):
                signature = tuple(i for i, on in zip(combo, active) if on)
                if signature in seen:
                    continue
                seen[signature] = len(points)
                grid = {a.key: (a.values[i] if on else None) for a, i, on in zip(axes, combo, active)}
                values = {a.key: a.values[i] for a, i in zip(axes, combo)}
                points.append(Point(name, len(points), grid, values, g, design))
            out[name] = tuple(points)
        return out

    def points(self, controller: str = None) -> tuple:
        """The points of ``controller`` (default: of every controller, in controller order)."""
        if controller is None:
            return tuple(p for c in self.controllers for p in self._points[c])
        return self._points[registry.get(controller).name]

    def point(self, controller: str, index: int) -> Point:
        """Point ``index`` of ``controller``."""
        return self._points[controller][index]

    @functools.cached_property
    def draws(self) -> tuple:
        """The drawn parameter values of every draw (``({},)`` without distributions)."""
        return tuple(self.uncertainty.draw(j, self.design.true_plant) for j in range(self.uncertainty.count))

    @functools.cached_property
    def _tasks(self) -> tuple:
        out = []
        for name in self.controllers:
            for point in self._points[name]:
                for j, plant in enumerate(self.draws):
                    out.append(Task(len(out), name, point.index, j, point.grid, plant))
        return tuple(out)

    def tasks(self) -> tuple:
        """Every run, in a fixed order: controller, point, draw."""
        return self._tasks

    @property
    def total(self) -> int:
        """Number of runs."""
        return len(self._tasks)

    @property
    def uncertain(self) -> tuple:
        """Plant parameters with a distribution, in Table 1 order."""
        return tuple(d.parameter for d in self.uncertainty.distributions)

    # -- what the runs use ------------------------------------------------------------

    @functools.cached_property
    def scenario_object(self):
        """The :class:`~ehss_design.model.scenarios.Scenario` of every run (its duration the spec's)."""
        scenario = self.design.scenario(self.scenario)
        return dataclasses.replace(scenario, duration=self.duration)

    def engine_options(self):
        """The engine options of every run: the design's ``[simulation]`` table at the spec's duration."""
        from ehss_design.simulation.runs import engine_options

        return engine_options(self.design, duration=self.duration)

    # -- descriptions ---------------------------------------------------------------

    def settings(self) -> dict:
        """The spec as JSON-safe settings: controllers, axes, points, draws, scenario, engine."""
        return jsonable({
            "design": self.design.name,
            "controllers": list(self.controllers),
            "axes": {a.key: list(a.values) for a in self.axes},
            "points": {c: len(self._points[c]) for c in self.controllers},
            "uncertainty": self.uncertainty.to_dict(),
            "draws_per_point": self.uncertainty.count,
            "runs": self.total,
            "scenario": self.scenario_object.to_dict(),
            "duration_s": self.duration,
            "engine": self.engine_options().settings(),
            "chunk_size": self.chunk_size,
            "margins": self.margins,
        })

    def identity(self) -> dict:
        """What fixes every run's result (``resume`` requires it unchanged): the design without
        ``chunk_size``, every point's gains and the source digest of each controller's equations."""
        tables = self.design.to_dict()
        tables["sweep"] = {k: v for k, v in tables["sweep"].items() if k != "chunk_size"}
        return jsonable({
            "design": tables,
            "gains": {c: [p.gains.values for p in self._points[c]] for c in self.controllers},
            "controllers": {c: registry.source_digest(registry.get(c)) for c in self.controllers},
        })

    def to_design_dict(self) -> dict:
        """The spec as design-file tables (the ``sweep.toml`` of a sweep's directory)."""
        return self.design.to_dict()

    # -- comparison and pickling ------------------------------------------------------

    def __eq__(self, other):
        return isinstance(other, SweepSpec) and self.design == other.design

    def __hash__(self):
        return hash(self.design)

    def __repr__(self):
        axes = ", ".join(f"{a.key}[{len(a.values)}]" for a in self.axes)
        return (f"SweepSpec(design={self.design.name!r}, controllers={self.controllers}, axes=({axes}), "
                f"draws={self.uncertainty.count})")

    def __reduce__(self):
        # A worker rebuilds the spec from its tables once (cached), instead of unpickling every point's design.
        # The consent to run the design's plugins goes with it (a worker imports them again).
        return _spec_from_tables, (pickle.dumps(self.design.to_dict()), self.design.source, self.design.allow_plugins)


def _merge_gains(current, given) -> dict:
    if not isinstance(given, dict):
        raise InputError("sweep.gains", given, "must be a table {key: grid}")
    out = {resolve_gain_key(k): v for k, v in (current or {}).items()}
    new = {}
    for key, values in given.items():
        dotted = resolve_gain_key(key)
        if dotted in new:
            raise InputError(f"sweep.gains.{key}", key, f"{dotted} is given twice")
        new[dotted] = values
    out.update(new)
    return out


@functools.lru_cache(maxsize=16)
def _spec_from_tables(tables: bytes, source, allow_plugins=None) -> SweepSpec:
    return SweepSpec(_rebuild(source, pickle.loads(tables), allow_plugins))
