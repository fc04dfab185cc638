"""Bandwidth / gain sweeps and Monte Carlo robustness studies, locally or on Dask.

A sweep evaluates a grid of designs (observer bandwidth ``omega``, Remark 1, and
optionally controller gains) for a set of controllers, each against ``N`` plants
drawn from per-parameter distributions of Table 1's parameters. Every run is one
*task*; tasks are evaluated in chunks by an *evaluator* (by default the batch
simulation engine, :func:`evaluate_engine`), and the finished rows are appended
to the output directory as they arrive, so an interrupted sweep keeps what it
finished and ``resume=True`` continues without redoing a finished task.

Modelling choices (also in :meth:`SweepSpec.settings`):

* The controllers and observers know only the nominal plant (the ``plant`` of
  the spec): nominal ``f_k = R1 x2`` and constant nominal ``R2`` at ``P_L = 0``.
  The true plant of a Monte Carlo run has the drawn parameters.
* Draw ``j`` uses ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(j,)))``
  (the ``j``-th child of ``SeedSequence(seed).spawn``), so a run's plant depends
  only on ``(seed, j)``: results are identical whatever the execution order,
  chunking or backend, and the same draw ``j`` is used at every grid point and
  for every controller (common random numbers, so designs are compared on the
  same plants).
* Uniform draws are ``nominal * (1 + p U(-1, 1))`` for ``+/- p``; normal draws
  are ``nominal + sd N(0, 1)`` (``sd`` absolute or a percentage of nominal).
  A draw that makes a parameter non-positive is recorded as a failed run.
* PID has no observer: its runs do not depend on ``omega`` and are made once
  per PID gain point (bandwidth recorded as NaN).
* Per-point quantities that do not depend on the draw (the noise gain of the
  estimate, the linearised stability margin) are computed once per grid point
  for the nominal plant.

Files (see :func:`run_sweep`): ``sweep.toml`` (the inputs, as a design file
that ``--config`` reads back), ``sweep.json`` (settings), ``points.json``,
``runs.jsonl`` and ``runs.csv`` (appended as runs finish), and at the end
``summary.json`` and ``runs.parquet`` (when pyarrow is importable).

Execution: in this process by default (the batch engine uses every core), or on
dask.distributed (:func:`connect_dask`: a ``LocalCluster`` or a running
scheduler; an optional extra, ``pip install 'ehss-design[dask]'``).

Examples
--------
>>> from ehss_design.studies import sweep
>>> spec = sweep.SweepSpec(controllers=("cfo", "eso"), bandwidths=sweep.parse_grid("300:600:2"),
...                        uncertainty=sweep.Uncertainty.from_table({"seed": 1, "draws": 2, "m": "uniform:10%"}),
...                        duration=0.05, margins=False)
>>> result = sweep.run_sweep(spec, progress=False)
>>> len(result.rows), result.complete
(8, True)
"""

import csv
import dataclasses
import io
import itertools
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ehss_design.errors import InputError
from ehss_design.model.parameters import DEFAULT_BANDWIDTH, BSMCGains, PIDGains, PlantParameters, atomic_write_text, from_mapping, check_choice, parse_number, PATTERNS
from ehss_design.results import Result, jsonable

__all__ = [
    "CONTROLLERS",
    "METRICS",
    "LOWER_IS_BETTER",
    "parse_grid",
    "Distribution",
    "parse_distribution",
    "Uncertainty",
    "SweepSpec",
    "Task",
    "Progress",
    "GroupSummary",
    "SweepResult",
    "run_sweep",
    "load_sweep",
    "summarize",
    "evaluate_engine",
    "engine_options",
    "FLAGS",
    "point_quantities",
    "connect_dask",
    "close_dask",
    "DASK_INSTALL_HINT",
    "monte_carlo_benchmark",
    "BENCH_UNCERTAINTY",
]

#: Controllers a sweep can run (same names as the simulation engine).
CONTROLLERS = ("cfo", "eso", "pid")

#: Per-run metrics written to the run table, in column order. An evaluator
#: returns any subset of them; missing ones are left blank.
METRICS = (
    "mae",            # eq (46) [m]
    "rmse_eq47",      # eq (47) as printed [m]
    "rmse",           # standard RMS tracking error [m]
    "itae_eq48",      # eq (48) as printed
    "itae",           # integral of t |e| dt [m s^2]
    "max_abs_error",  # max |e| [m]
    "estimation_rms",  # RMS of f_u - fhat_u [m/s^3]
    "estimation_max",  # max |f_u - fhat_u| [m/s^3]
    "control_rms",    # RMS of u [V]
    "control_max",    # max |u| [V]
    "noise_gain",     # peak gain from x1 sensor noise to the estimate (per grid point)
    "noise_gain_x1", "noise_gain_x2", "noise_gain_x3",  # per sensor (per grid point)
    "stability_margin",  # balanced disk margin alpha of the linearised loop at u (per grid point)
    "phase_margin_deg",  # classical phase margin of the same loop [deg] (per grid point)
    "sensitivity_peak",  # Ms = max |S(jw)| of the same loop (per grid point)
)

#: Per-run validity flags written to the run table after the metrics.
FLAGS = ("pressure_limit_reached", "saturated", "linear_stable")

#: Metrics for which the largest value is the worst case (the rest: the smallest).
LOWER_IS_BETTER = frozenset(METRICS) - {"stability_margin", "phase_margin_deg"}

#: Gain names a sweep grid may vary, per controller family.
_BSMC_NAMES = tuple(f.name for f in dataclasses.fields(BSMCGains))
_PID_NAMES = tuple(f.name for f in dataclasses.fields(PIDGains))
_PLANT_NAMES = tuple(f.name for f in dataclasses.fields(PlantParameters))

DASK_INSTALL_HINT = "needs dask.distributed: pip install 'ehss-design[dask]'"


# --------------------------------------------------------------------------- grids

def parse_grid(text, field: str = "--bandwidth") -> tuple:
    """Parse a grid of values.

    Accepted forms: a number (``"450"``), a comma list (``"100,450,900"``),
    ``"start:stop:count"`` (``count`` evenly spaced values from ``start`` to
    ``stop`` inclusive, as :func:`numpy.linspace`; ``"100:1500:15"`` gives
    100, 200, ..., 1500), and ``"start:stop:count:log"`` (geometric spacing).
    A list or tuple of numbers is accepted as it is.

    Returns
    -------
    tuple of float
        Finite values in the given order; duplicates are an error.
    """
    if isinstance(text, (list, tuple)):
        values = [parse_number(field, v) for v in text]
    elif isinstance(text, (int, float)) and not isinstance(text, bool):
        values = [float(text)]
    elif isinstance(text, str) and ":" in text:
        parts = [p.strip() for p in text.split(":")]
        log = len(parts) == 4 and parts[3].lower() == "log"
        if len(parts) not in (3, 4) or (len(parts) == 4 and not log):
            raise InputError(field, text, "expected start:stop:count or start:stop:count:log")
        start, stop = parse_number(field, parts[0]), parse_number(field, parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            raise InputError(field, text, "count must be an integer") from None
        if count < 1 or (count == 1 and start != stop):
            raise InputError(field, text, "count must be >= 2 (or 1 with start == stop)")
        if log:
            if start <= 0 or stop <= 0:
                raise InputError(field, text, "a log grid needs start, stop > 0")
            values = np.geomspace(start, stop, count).tolist()
        else:
            values = np.linspace(start, stop, count).tolist()
    elif isinstance(text, str):
        items = [p.strip() for p in text.split(",")]
        if not all(items):
            raise InputError(field, text, "empty item in list")
        values = [parse_number(field, v) for v in items]
    else:
        raise InputError(field, text, "expected a number, a list or start:stop:count")
    if not values:
        raise InputError(field, text, "no values")
    for v in values:
        if not math.isfinite(v):
            raise InputError(field, v, "must be finite")
    if len(set(values)) != len(values):
        raise InputError(field, text, "repeated values")
    return tuple(float(v) for v in values)


# ------------------------------------------------------------------- uncertainty

@dataclasses.dataclass(frozen=True)
class Distribution:
    """Distribution of one plant parameter of Table 1.

    Parameters
    ----------
    parameter : str
        Field of :class:`~ehss_design.model.parameters.PlantParameters` (``m``, ``beta_e``, ...).
    kind : {"uniform", "normal"}
        ``uniform``: ``nominal (1 + p U(-1, 1))`` with ``p = spread / 100``
        (``spread`` is a +/- percentage). ``normal``: ``nominal + sd N(0, 1)``.
    spread : float
        Percentage (uniform; normal with ``relative``) or the absolute standard
        deviation in the parameter's SI unit (normal, not ``relative``).
    relative : bool
        Whether ``spread`` is a percentage of the nominal value.
    """

    parameter: str
    kind: str
    spread: float
    relative: bool = True

    def __post_init__(self):
        field = f"uncertainty.{self.parameter}"
        if self.parameter not in _PLANT_NAMES:
            raise InputError("uncertainty", self.parameter,
                             f"unknown plant parameter (known: {', '.join(_PLANT_NAMES)})")
        if self.kind not in ("uniform", "normal"):
            raise InputError(field, self.kind, "distribution must be uniform or normal")
        spread = parse_number(field, self.spread)
        if not (math.isfinite(spread) and spread >= 0):
            raise InputError(field, self.spread, "spread must be finite and >= 0")
        if self.kind == "uniform" and not self.relative:
            raise InputError(field, self.spread, "a uniform spread is a +/- percentage")
        if self.kind == "uniform" and spread >= 100:
            raise InputError(field, self.spread, "a uniform +/- percentage must be < 100")
        object.__setattr__(self, "spread", spread)

    def sample(self, nominal: float, variate: float) -> float:
        """The parameter value for a standard variate (``U(-1, 1)`` or ``N(0, 1)``)."""
        if self.kind == "uniform":
            return nominal * (1.0 + self.spread / 100.0 * variate)
        sd = nominal * self.spread / 100.0 if self.relative else self.spread
        return nominal + sd * variate

    def describe(self) -> str:
        """Canonical text form, as :func:`parse_distribution` reads it."""
        unit = "%" if self.relative else ""
        return f"{self.kind}:{self.spread:g}{unit}"

    def to_dict(self) -> dict:
        return {"distribution": self.kind,
                ("percent" if self.relative else "sd"): self.spread}


def parse_distribution(parameter: str, spec) -> Distribution:
    """Parse one entry of the ``[uncertainty]`` table or of ``--uncertainty``.

    Forms: ``"uniform:10%"`` (or ``"uniform:10"``: +/- 10 %), ``"normal:5%"``
    (sd 5 % of nominal), ``"normal:3.5e7"`` (absolute sd, SI), or a table
    ``{distribution = "uniform", percent = 10}`` /
    ``{distribution = "normal", sd = 3.5e7}`` / ``{distribution = "normal", percent = 5}``.
    """
    field = f"uncertainty.{parameter}"
    if isinstance(spec, dict):
        table = dict(spec)
        kind = table.pop("distribution", None)
        if kind is None:
            raise InputError(field, spec, "missing 'distribution' (uniform or normal)")
        keys = set(table)
        if keys == {"percent"}:
            return Distribution(parameter, kind, table["percent"], True)
        if keys == {"sd"}:
            return Distribution(parameter, kind, table["sd"], False)
        raise InputError(field, spec, "give exactly one of 'percent' or 'sd'")
    if not isinstance(spec, str) or ":" not in spec:
        raise InputError(field, spec, "expected uniform:P% or normal:SD or normal:P%")
    kind, _, value = (p.strip() for p in spec.partition(":"))
    relative = value.endswith("%") or kind == "uniform"
    return Distribution(parameter, kind, value.rstrip("%").strip(), relative)


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """Monte Carlo set-up: distributions, number of draws and seed.

    Parameters
    ----------
    distributions : tuple of Distribution
        At most one per plant parameter.
    draws : int
        Number of plants drawn per grid point ``N``. With no distributions (or
        ``draws == 0``) every grid point runs once, on the nominal plant.
    seed : int
        Root seed of ``numpy.random.SeedSequence``.
    """

    distributions: tuple = ()
    draws: int = 0
    seed: int = 0

    def __post_init__(self):
        names = [d.parameter for d in self.distributions]
        if len(set(names)) != len(names):
            raise InputError("uncertainty", ", ".join(names), "a parameter is given twice")
        for name, value, low in (("uncertainty.draws", self.draws, 0), ("uncertainty.seed", self.seed, 0)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise InputError(name, value, f"must be an integer >= {low}")
        if self.distributions and self.draws == 0:
            raise InputError("uncertainty.draws", self.draws, "must be >= 1 when distributions are given")
        object.__setattr__(self, "distributions",
                           tuple(sorted(self.distributions, key=lambda d: _PLANT_NAMES.index(d.parameter))))
        object.__setattr__(self, "draws", int(self.draws))
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def count(self) -> int:
        """Runs per grid point: ``draws``, or 1 (the nominal plant) without distributions."""
        return self.draws if self.distributions else 1

    @classmethod
    def from_table(cls, table: dict, source: str = "uncertainty") -> "Uncertainty":
        """Build from a TOML ``[uncertainty]`` table (keys ``seed``, ``draws`` and parameters)."""
        table = dict(table or {})
        seed = table.pop("seed", 0)
        draws = table.pop("draws", None)
        dists = tuple(parse_distribution(k, v) for k, v in table.items())
        if draws is None:
            draws = 100 if dists else 0
        return cls(dists, draws, seed)

    def draw(self, index: int, nominal: PlantParameters) -> dict:
        """Drawn values of the uncertain parameters for draw ``index``.

        Uses ``default_rng(SeedSequence(seed, spawn_key=(index,)))``; one standard
        variate per uncertain parameter, in Table 1 order. Returns
        ``{name: value}`` (empty without distributions).
        """
        if not self.distributions:
            return {}
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(int(index),)))
        out = {}
        for dist in self.distributions:
            variate = rng.uniform(-1.0, 1.0) if dist.kind == "uniform" else rng.standard_normal()
            out[dist.parameter] = float(dist.sample(getattr(nominal, dist.parameter), variate))
        return out

    def to_dict(self) -> dict:
        return {"seed": self.seed, "draws": self.draws,
                "distributions": {d.parameter: d.to_dict() for d in self.distributions}}


# ------------------------------------------------------------------------- spec

@dataclasses.dataclass(frozen=True)
class Task:
    """One run of a sweep: a controller, a grid point and a drawn plant.

    Attributes
    ----------
    index : int
        Position in the sweep's task list (stable for a given spec; the key of
        ``resume``).
    controller : str
        ``"cfo"``, ``"eso"`` or ``"pid"``.
    point : int
        Grid point index within the controller's grid.
    draw : int
        Monte Carlo draw index (0 for the nominal plant without uncertainty).
    bandwidth : float
        Observer bandwidth ``omega`` [rad/s] (NaN for PID).
    gains : dict
        The controller gains (``k1..c2`` or ``kp, ki, kd``), all of them.
    observer_gains : dict
        CFO ``l1, l2, l3, lambda`` or ESO ``le1..le4`` (empty for PID).
    plant : dict
        The drawn plant parameters (only the uncertain ones; the rest nominal).
    grid : dict
        The values that vary over the grid (for the run table).
    """

    index: int
    controller: str
    point: int
    draw: int
    bandwidth: float
    gains: dict
    observer_gains: dict
    plant: dict
    grid: dict


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """Everything that defines a sweep (and so the result of every run).

    Parameters
    ----------
    controllers : tuple of str
        Subset of :data:`CONTROLLERS`.
    bandwidths : tuple of float, float or str
        Observer bandwidths ``omega`` [rad/s] (a grid text is parsed by :func:`parse_grid`).
    gain_grid : dict
        ``{gain name: tuple of values}`` for BSMC gains (``k1, k2, k3, c1, c2``)
        and/or PID gains (``kp, ki, kd``); the grid is the Cartesian product.
    uncertainty : Uncertainty
    plant : PlantParameters
        The nominal plant (what the controllers know; the Monte Carlo centre).
    bsmc, pid : BSMCGains, PIDGains
        Gains not varied by the grid.
    pattern : str
        Observer pole pattern (:data:`~ehss_design.model.parameters.PATTERNS`).
    case : int or None
        The paper's Case 1 or 2; ``None`` with a user ``scenario``.
    scenario : dict
        A user scenario table (``reference``, ``disturbance`` expressions), or empty.
    duration : float
        Simulated time per run [s].
    simulation : dict
        Further options passed to the engine (step, saturation, noise, ...).
    chunk_size : int
        Tasks per evaluator call (one batch of the engine; one Dask task).
    margins : bool
        Compute the linearised stability margins per grid point
        (:func:`point_quantities`; a few seconds per point).
    """

    controllers: tuple = ("cfo",)
    bandwidths: tuple = (DEFAULT_BANDWIDTH,)
    gain_grid: dict = dataclasses.field(default_factory=dict)
    uncertainty: Uncertainty = dataclasses.field(default_factory=Uncertainty)
    plant: PlantParameters = dataclasses.field(default_factory=PlantParameters)
    bsmc: BSMCGains = dataclasses.field(default_factory=BSMCGains)
    pid: PIDGains = dataclasses.field(default_factory=PIDGains)
    pattern: str = "paper"
    case: int = 2
    scenario: dict = dataclasses.field(default_factory=dict)
    duration: float = 10.0
    simulation: dict = dataclasses.field(default_factory=dict)
    chunk_size: int = 100
    margins: bool = True

    def __post_init__(self):
        controllers = tuple(self.controllers)
        if not controllers:
            raise InputError("--controller", "", "no controller given")
        for c in controllers:
            if c not in CONTROLLERS:
                raise InputError("--controller", c, f"must be one of {', '.join(CONTROLLERS)} or all")
        if len(set(controllers)) != len(controllers):
            raise InputError("--controller", ",".join(controllers), "a controller is given twice")
        object.__setattr__(self, "controllers", controllers)
        bws = self.bandwidths
        bws = parse_grid(bws if isinstance(bws, (str, int, float)) else tuple(bws), "--bandwidth")
        for bw in bws:
            if bw <= 0:
                raise InputError("--bandwidth", bw, "must be > 0")
        object.__setattr__(self, "bandwidths", bws)
        grid = {}
        for name, values in dict(self.gain_grid).items():
            if name not in _BSMC_NAMES + _PID_NAMES:
                raise InputError("--gain", name, f"unknown gain (known: {', '.join(_BSMC_NAMES + _PID_NAMES)})")
            grid[name] = parse_grid(values, f"--gain {name}")
            base = self.bsmc if name in _BSMC_NAMES else self.pid
            for v in grid[name]:  # validate each value through the gain dataclass
                base.replace(**{name: v})
        object.__setattr__(self, "gain_grid", dict(sorted(grid.items(), key=lambda kv: (_BSMC_NAMES + _PID_NAMES).index(kv[0]))))
        check_choice("--pattern", self.pattern, PATTERNS)
        if self.case is not None and self.case not in (1, 2):
            raise InputError("--case", self.case, "must be 1 or 2")
        if self.case is None and not self.scenario:
            raise InputError("--case", None, "give a case (1 or 2) or a scenario")
        duration = parse_number("--duration", self.duration)
        if not (math.isfinite(duration) and duration > 0):
            raise InputError("--duration", self.duration, "must be finite and > 0")
        object.__setattr__(self, "duration", duration)
        if isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, (int, np.integer)) \
                or self.chunk_size < 1:
            raise InputError("--chunk", self.chunk_size, "must be an integer >= 1")
        if not isinstance(self.simulation, dict) or not isinstance(self.scenario, dict):
            raise InputError("simulation/scenario", type(self.simulation).__name__, "must be tables")
        object.__setattr__(self, "simulation", {k: tuple(v) if isinstance(v, list) else v
                                                for k, v in self.simulation.items()})
        if not isinstance(self.margins, bool):
            raise InputError("sweep.margins", self.margins, "must be true or false")

    # -- grid ---------------------------------------------------------------

    def grid_points(self, controller: str) -> list:
        """The grid points of ``controller`` as ``[(bandwidth, {gain: value})]``.

        Observer-based controllers vary over the bandwidths and the BSMC gains of
        the grid; PID only over the PID gains (bandwidth NaN).
        """
        names = _PID_NAMES if controller == "pid" else _BSMC_NAMES
        varied = [(n, v) for n, v in self.gain_grid.items() if n in names]
        bws = (math.nan,) if controller == "pid" else self.bandwidths
        points = []
        for bw in bws:
            for combo in itertools.product(*(v for _, v in varied)):
                points.append((bw, dict(zip((n for n, _ in varied), combo))))
        return points

    def tasks(self) -> list:
        """Every run of the sweep, in a fixed order (controller, grid point, draw)."""
        from ehss_design.design.observers import design_gains

        draws = [self.uncertainty.draw(j, self.plant) for j in range(self.uncertainty.count)]
        out = []
        for controller in self.controllers:
            base = self.pid if controller == "pid" else self.bsmc
            for point, (bw, varied) in enumerate(self.grid_points(controller)):
                gains = base.replace(**varied).to_dict()
                obs = {} if controller == "pid" else design_gains(controller, bw, self.pattern).to_dict()
                grid = {} if controller == "pid" else {"bandwidth": bw}
                grid.update(varied)
                for j, plant in enumerate(draws):
                    out.append(Task(len(out), controller, point, j, bw, gains, obs, plant, grid))
        return out

    @property
    def varied_gains(self) -> tuple:
        """Names of the gains the grid varies."""
        return tuple(self.gain_grid)

    @property
    def uncertain(self) -> tuple:
        """Names of the plant parameters with a distribution."""
        return tuple(d.parameter for d in self.uncertainty.distributions)

    def settings(self) -> dict:
        """JSON-safe description of the spec (what reproduces every run) and the modelling choices.

        Includes the resolved scenario (its expressions) and the engine's
        numerical settings, so an invalid ``[scenario]`` or ``[simulation]``
        entry is reported before any run.
        """
        from ehss_design.model.scenarios import resolve

        return jsonable({
            "controllers": list(self.controllers),
            "bandwidths": list(self.bandwidths),
            "gain_grid": {k: list(v) for k, v in self.gain_grid.items()},
            "uncertainty": self.uncertainty.to_dict(),
            "plant": self.plant.to_dict(),
            "bsmc": self.bsmc.to_dict(),
            "pid": self.pid.to_dict(),
            "pattern": self.pattern,
            "case": self.case,
            "scenario": self.scenario,
            "duration_s": self.duration,
            "simulation": self.simulation,
            "scenario_resolved": resolve(self.scenario if self.case is None else self.case).to_dict(),
            "engine": engine_options(self).settings(),
            "chunk_size": self.chunk_size,
            "margins": bool(self.margins),
            "seeding": "draw j: default_rng(SeedSequence(seed, spawn_key=(j,))); same draws at every grid point",
            "choices": ("controllers/observers know the nominal plant only (f_k = R1 x2, R2 at P_L = 0); "
                        "true plant: drawn parameters, eqs (1)-(3) with delta(t) = 0.1 sin(pi t); "
                        "PID runs once per PID gain point (no bandwidth); "
                        "noise gain and stability margin per grid point, nominal plant"),
        })

    def identity(self) -> dict:
        """The part of :meth:`settings` that fixes the task list and results (``resume`` checks it)."""
        out = dict(self.settings())
        out.pop("chunk_size")
        return out

    def to_design_dict(self) -> dict:
        """The spec as design-file tables; ``SweepSpec.from_design(Design.from_dict(...))`` rebuilds it.

        Written as ``sweep.toml`` into a sweep's directory, so
        ``ehss-design sweep --config DIR/sweep.toml`` repeats the sweep.
        """
        sweep = {"controllers": list(self.controllers), "bandwidth": list(self.bandwidths),
                 "duration": self.duration, "chunk_size": int(self.chunk_size), "margins": bool(self.margins)}
        if self.case is not None:
            sweep["case"] = self.case
        if self.gain_grid:
            sweep["gains"] = {k: list(v) for k, v in self.gain_grid.items()}
        uncertainty = {"seed": self.uncertainty.seed, "draws": self.uncertainty.draws}
        uncertainty.update({d.parameter: d.to_dict() for d in self.uncertainty.distributions})
        out = {"design": {"name": "sweep"}, "plant": self.plant.to_dict(),
               "observer": {"bandwidth": self.bandwidths[0], "pattern": self.pattern},
               "bsmc": self.bsmc.to_dict(), "pid": self.pid.to_dict(), "sweep": sweep,
               "uncertainty": uncertainty}
        if self.simulation:
            out["simulation"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.simulation.items()}
        if self.scenario:
            out["scenario"] = dict(self.scenario)
        return out

    @classmethod
    def from_design(cls, design, **overrides) -> "SweepSpec":
        """Build a spec from a :class:`~ehss_design.model.parameters.Design` and its ``[sweep]``,
        ``[uncertainty]``, ``[simulation]`` and ``[scenario]`` tables.

        ``[sweep]`` keys: ``controllers`` (list or ``"all"``), ``bandwidth`` (grid
        text or list), ``gains`` (table of grids), ``case``, ``duration``,
        ``chunk_size``, ``margins`` (bool). Keyword ``overrides`` (spec field names) win over the file.
        """
        sweep = dict(design.extra.get("sweep", {}))
        known = ("controllers", "bandwidth", "gains", "case", "duration", "chunk_size", "margins")
        for key in sweep:
            if key not in known:
                raise InputError(f"sweep.{key}", sweep[key], f"unknown key (known: {', '.join(known)})")
        controllers = sweep.get("controllers", ["cfo"])
        if controllers == "all":
            controllers = list(CONTROLLERS)
        fields = dict(
            controllers=tuple(controllers),
            bandwidths=parse_grid(sweep.get("bandwidth", design.bandwidth), "sweep.bandwidth"),
            gain_grid={k: parse_grid(v, f"sweep.gains.{k}") for k, v in sweep.get("gains", {}).items()},
            uncertainty=Uncertainty.from_table(design.extra.get("uncertainty", {})),
            plant=design.plant, bsmc=design.bsmc, pid=design.pid, pattern=design.pattern,
            case=sweep.get("case", None if design.extra.get("scenario") else 2),
            scenario=dict(design.extra.get("scenario", {})),
            duration=sweep.get("duration", design.extra.get("simulation", {}).get("duration", 10.0)),
            simulation={k: v for k, v in design.extra.get("simulation", {}).items() if k != "duration"},
            chunk_size=sweep.get("chunk_size", 100),
            margins=sweep.get("margins", True),
        )
        fields.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**fields)


# ------------------------------------------------------------------- progress

class Progress:
    """A one-line progress bar on a terminal stream (stderr by default).

    Disabled when ``enabled`` is False or, with ``enabled=None``, when the stream
    is not a TTY. Redraws at most every ``interval`` seconds.
    """

    def __init__(self, total: int, done: int = 0, *, stream=None, enabled=None, label="sweep",
                 interval=0.1, width=30):
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.total, self.done, self.start_done = total, done, done
        self.failed = 0
        self.label, self.interval, self.width = label, interval, width
        self.t0 = time.perf_counter()
        self._last = -math.inf
        self._draw()

    def update(self, n: int = 1, failed: int = 0) -> None:
        """Count ``n`` more finished runs (``failed`` of them failed)."""
        self.done += n
        self.failed += failed
        self._draw()

    def text(self) -> str:
        """The bar as text, e.g. ``sweep [#####-----] 50/100  50%  2.0 s  eta 2.0 s``."""
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        new = self.done - self.start_done
        eta = elapsed / new * (self.total - self.done) if new else math.nan
        eta_text = f"  eta {eta:.1f} s" if math.isfinite(eta) and self.done < self.total else ""
        failed = f"  {self.failed} failed" if self.failed else ""
        return (f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] "
                f"{self.done}/{self.total} {100 * frac:3.0f}%  {elapsed:.1f} s{eta_text}{failed}")

    def _draw(self, force=False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if force or now - self._last >= self.interval or self.done >= self.total:
            self._last = now
            self.stream.write("\r" + self.text() + "\x1b[K")
            self.stream.flush()

    def close(self) -> None:
        """Draw the final state and end the line."""
        if self.enabled:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


# -------------------------------------------------------------------- results

@dataclasses.dataclass(frozen=True)
class GroupSummary(Result):
    """Statistics of one controller at one grid point, over its Monte Carlo runs.

    Attributes
    ----------
    controller : str
    point : int
    grid : dict
        Bandwidth and varied gains of the point.
    runs, ok, failed : int
        Number of runs, finished runs and failed runs (diverged or errors).
    fraction_unstable : float
        Fraction of runs that diverged.
    fraction_invalid : float
        Fraction of finished runs that violated physical validity
        (``|P_L|`` reached ``P_s``).
    fraction_failed : float
        Fraction of runs that failed for any reason.
    fraction_saturated : float
        Fraction of finished runs whose valve command saturated (``u_max``).
    linear_stable : bool or None
        Verdict of the linearised closed loop at the point (nominal plant), or
        None when the margins were not computed.
    statistics : dict
        ``{metric: {mean, std, min, p5, p50, p95, max, worst}}`` over the finished
        runs; ``worst`` is ``max`` for error metrics and ``min`` for margins.
    """

    controller: str
    point: int
    grid: dict
    runs: int
    ok: int
    failed: int
    fraction_unstable: float
    fraction_invalid: float
    fraction_failed: float
    fraction_saturated: float
    linear_stable: object
    statistics: dict


@dataclasses.dataclass(frozen=True)
class SweepResult(Result):
    """Outcome of :func:`run_sweep` (or :func:`load_sweep`).

    Attributes
    ----------
    settings : dict
        :meth:`SweepSpec.settings` plus the execution backend.
    rows : list of dict
        One row per finished task, sorted by ``index`` (see :data:`METRICS`).
    summary : list of GroupSummary
    complete : bool
        Whether every task has a row.
    total : int
        Number of tasks of the sweep.
    directory : str or None
    files : dict
        ``{kind: path}`` of the written files.
    elapsed_s : float
        Wall time of this call [s] (not of earlier, resumed parts).
    """

    settings: dict
    rows: list
    summary: list
    complete: bool
    total: int
    directory: object = None
    files: dict = dataclasses.field(default_factory=dict)
    elapsed_s: float = 0.0

    def to_dict(self) -> dict:
        out = super().to_dict()
        out["runs"] = out.pop("rows")
        return out

    def metric(self, name: str, controller: str) -> np.ndarray:
        """Values of ``name`` over the finished runs of ``controller`` (NaN where missing)."""
        return np.array([_float(r.get(name)) for r in self.rows
                         if r["controller"] == controller and r["status"] == "ok"], dtype=float)


def _float(value) -> float:
    """A float from a row value: None/"" -> NaN; strings ("inf", "nan", "1e-3") parsed."""
    if value is None or value == "":
        return math.nan
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return math.nan
    return float(value)


def summarize(rows, metrics=METRICS) -> list:
    """Summary statistics per (controller, grid point) over Monte Carlo runs.

    Parameters
    ----------
    rows : iterable of dict
        Run rows (``controller``, ``point``, ``grid``, ``status``, ``valid`` and metrics).
    metrics : sequence of str
        Metrics to summarise (those absent from every row are skipped).

    Returns
    -------
    list of GroupSummary
        In order of first appearance.
    """
    groups = {}
    for row in rows:
        groups.setdefault((row["controller"], row["point"]), []).append(row)
    out = []
    for (controller, point), members in groups.items():
        ok = [r for r in members if r["status"] == "ok"]
        n = len(members)
        stats = {}
        for name in metrics:
            values = np.array([_float(r.get(name)) for r in ok], dtype=float)
            values = values[~np.isnan(values)]
            if not values.size:
                continue
            p5, p50, p95 = np.percentile(values, [5, 50, 95])
            lo, hi = float(values.min()), float(values.max())
            stats[name] = {"mean": float(values.mean()), "std": float(values.std()),
                           "min": lo, "p5": float(p5), "p50": float(p50), "p95": float(p95),
                           "max": hi, "worst": hi if name in LOWER_IS_BETTER else lo}
        diverged = sum(r["status"] == "diverged" for r in members)
        invalid = sum(1 for r in ok if r.get("valid") is False)
        saturated = sum(1 for r in ok if r.get("saturated") is True)
        verdicts = {r.get("linear_stable") for r in members} - {None}
        linear = None if not verdicts else all(verdicts)
        out.append(GroupSummary(controller, point, dict(members[0].get("grid", {})), n, len(ok),
                                n - len(ok), diverged / n, invalid / n, (n - len(ok)) / n,
                                saturated / n, linear, stats))
    return out


# ------------------------------------------------------------------ evaluation

def point_quantities(task: Task, spec: SweepSpec) -> dict:
    """Per-grid-point quantities for the nominal plant: noise gains and stability margins.

    * ``noise_gain_x1``, ``noise_gain_x2``, ``noise_gain_x3``: peak (H-infinity)
      gains from white measurement noise on each sensor to the disturbance
      estimate ``fhat_u`` [(m/s^3) per m, m/s, m/s^2], from
      :func:`ehss_design.analysis.tracking.noise_analysis`; ``noise_gain`` is the one of
      the position sensor ``x1``, the sensor both observers use (the ESO uses
      ``x2`` only through ``f_k``). PID has no estimate (no noise gain).
    * With ``spec.margins``: from :func:`ehss_design.analysis.closed_loop.analyze_closed_loop`
      (linearised at rest, no load, nominal plant, loop broken at ``u``):
      ``stability_margin`` = the balanced disk margin ``alpha`` (the figure that
      does not mislead when the open loop has poles near the origin),
      ``phase_margin_deg``, ``sensitivity_peak`` and ``linear_stable`` (all
      closed-loop eigenvalues in the open left half-plane).

    A quantity whose module is unavailable is left out; one whose computation
    fails is left out and the failure is recorded in ``point_error``.
    """
    out, errors = {}, []
    if task.controller != "pid":
        try:
            from ehss_design.model.parameters import CFOGains, ESOGains
            from ehss_design.analysis.tracking import noise_analysis
        except ImportError:  # pragma: no cover - tracking is part of the package
            noise_analysis = None
        if noise_analysis is not None:
            try:
                cls = CFOGains if task.controller == "cfo" else ESOGains
                channels = noise_analysis(from_mapping(cls, task.observer_gains), spec.plant)
                for sensor, channel in channels.items():
                    out[f"noise_gain_{sensor}"] = float(channel.peak_gain)
                if "x1" in channels:
                    out["noise_gain"] = float(channels["x1"].peak_gain)
            except Exception as exc:  # recorded, never stops the sweep
                errors.append(f"noise gain: {type(exc).__name__}: {exc}")
    if spec.margins:
        try:
            out.update(_margins(task, spec))
        except Exception as exc:  # recorded, never stops the sweep
            errors.append(f"stability margins: {type(exc).__name__}: {exc}")
    if errors:
        out["point_error"] = "; ".join(errors)
    return out


def _margins(task: Task, spec: SweepSpec) -> dict:
    try:
        from ehss_design.analysis.closed_loop import analyze_closed_loop
    except ImportError:
        return {}
    bsmc = spec.bsmc.replace(**task.gains) if task.controller != "pid" else spec.bsmc
    pid = spec.pid.replace(**task.gains) if task.controller == "pid" else spec.pid
    bandwidth = task.bandwidth if task.controller != "pid" else DEFAULT_BANDWIDTH  # unused by PID
    analysis = analyze_closed_loop(task.controller, spec.plant, bandwidth, spec.pattern, bsmc, pid)
    return {"stability_margin": float(analysis.margins.disk_margin),
            "phase_margin_deg": float(analysis.margins.phase_margin_deg),
            "sensitivity_peak": float(analysis.margins.sensitivity_peak),
            "linear_stable": bool(analysis.stable)}


def engine_options(spec: SweepSpec):
    """The :class:`ehss_design.simulation.engine.EngineOptions` of a spec (``duration`` and ``[simulation]``)."""
    from ehss_design.simulation.engine import EngineOptions

    names = [f.name for f in dataclasses.fields(EngineOptions)]
    options = dict(spec.simulation)
    for key in options:
        if key not in names or key == "duration":
            raise InputError(f"simulation.{key}", options[key],
                             f"unknown engine option (known: {', '.join(n for n in names if n != 'duration')})")
    return EngineOptions(duration=spec.duration, **options)


def _noise_seed(seed: int, draw: int) -> int:
    """Noise seed of draw ``draw``: a 63-bit integer from ``SeedSequence(seed, spawn_key=(draw, 1))``."""
    state = np.random.SeedSequence(seed, spawn_key=(int(draw), 1)).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1])) & ((1 << 63) - 1)


def _inside_dask_worker() -> bool:
    """Whether this code runs in a dask.distributed worker."""
    if "distributed" not in sys.modules:
        return False
    try:
        from distributed import get_worker

        get_worker()
        return True
    except (ImportError, ValueError):
        return False


def evaluate_engine(tasks, spec: SweepSpec) -> list:
    """Evaluate tasks with the batch simulation engine (the default evaluator).

    All tasks of the chunk go to one :func:`ehss_design.simulation.engine.simulate_batch`
    call (numba ``prange`` over the cores), each with its controller, gains and
    drawn true plant; the controllers know ``spec.plant`` (``nominal``). With
    measurement noise in ``[simulation]``, each run gets its own noise seed
    derived from ``(uncertainty.seed, draw)`` and runs in a batch of its own, so
    the noise does not depend on the chunking. In a Dask worker the batch uses
    one numba thread (Dask runs one chunk per worker thread).

    Returns
    -------
    list of dict
        One row per task: ``status`` (``"ok"`` or ``"diverged"`` with the time
        in ``reason``; ``"error"`` for an invalid drawn plant), :data:`METRICS`
        of the run, ``valid`` (``|P_L|`` stayed below ``P_s``),
        ``pressure_limit_reached`` and ``saturated``.
    """
    from ehss_design.simulation.engine import simulate_batch
    from ehss_design.model.parameters import CFOGains, ESOGains

    if _inside_dask_worker():
        # Dask supplies the parallelism (one task per worker thread): one numba
        # thread per task, or the batches oversubscribe the cores. Thread-local.
        import numba

        numba.set_num_threads(1)
    options = engine_options(spec)
    scenario = spec.scenario if spec.case is None else spec.case
    rows = [None] * len(tasks)
    runnable = []
    plants = []
    for i, task in enumerate(tasks):
        try:
            plants.append(spec.plant.replace(**task.plant))
            runnable.append(i)
        except InputError as exc:
            rows[i] = {"status": "error", "reason": f"invalid drawn plant: {exc}"}
    if not runnable:
        return rows
    chosen = [tasks[i] for i in runnable]
    observer = [None if t.controller == "pid"
                else from_mapping(CFOGains if t.controller == "cfo" else ESOGains, t.observer_gains)
                for t in chosen]
    bsmc = [spec.bsmc.replace(**t.gains) if t.controller != "pid" else spec.bsmc for t in chosen]
    pid = [spec.pid.replace(**t.gains) if t.controller == "pid" else spec.pid for t in chosen]
    noisy = any(v > 0 for v in options.noise_std)
    if noisy:
        parts = [[k] for k in range(len(chosen))]
    else:
        parts = [list(range(len(chosen)))]
    for part in parts:
        opts = options if not noisy else dataclasses.replace(
            options, seed=_noise_seed(spec.uncertainty.seed, chosen[part[0]].draw))
        batch = simulate_batch(scenario, [chosen[k].controller for k in part], [plants[k] for k in part],
                               observer_gains=[observer[k] for k in part], bsmc=[bsmc[k] for k in part],
                               pid=[pid[k] for k in part], nominal=spec.plant, options=opts)
        for j, k in enumerate(part):
            task = chosen[k]
            if batch.failed[j]:
                row = {"status": "diverged",
                       "reason": f"{task.controller} run diverged at t = {batch.failure_time[j]:.6g} s"}
            else:
                row = {name: float(getattr(batch, name)[j]) for name in
                       ("mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error",
                        "estimation_rms", "estimation_max")}
                row["control_rms"] = float(batch.u_rms[j])
                row["control_max"] = float(batch.u_max_abs[j])
                if task.controller == "pid":
                    row["estimation_rms"] = row["estimation_max"] = None
            row["pressure_limit_reached"] = bool(batch.pressure_limit_reached[j])
            row["saturated"] = bool(batch.saturated[j])
            row["valid"] = not row["pressure_limit_reached"]
            rows[runnable[k]] = row
    return rows


def _evaluate_chunk(tasks, spec, evaluate):
    """Evaluate a chunk; on an exception, evaluate task by task so only the culprit fails.

    Returns rows with the identification columns filled in.
    """
    try:
        rows = list(evaluate(tasks, spec))
        if len(rows) != len(tasks):
            raise RuntimeError(f"evaluator returned {len(rows)} rows for {len(tasks)} tasks")
    except Exception:
        if len(tasks) == 1:
            import traceback

            exc = sys.exc_info()[1]
            rows = [{"status": "error", "reason": f"{type(exc).__name__}: {exc}".strip(),
                     "_traceback": traceback.format_exc(limit=3)}]
        else:
            rows = [_evaluate_chunk([t], spec, evaluate)[0] for t in tasks]
    out = []
    for task, row in zip(tasks, rows):
        row = dict(row)
        row.pop("_traceback", None)
        row.setdefault("status", "ok")
        if row["status"] not in ("ok", "diverged", "error"):
            row["reason"] = f"evaluator returned status {row['status']!r}"
            row["status"] = "error"
        row.setdefault("reason", "")
        row.setdefault("valid", None)  # unknown unless the evaluator says
        out.append({"index": task.index, "controller": task.controller, "point": task.point,
                    "draw": task.draw, "grid": task.grid, "plant": task.plant, **row})
    return out


# --------------------------------------------------------------------- files

RUNS_JSONL = "runs.jsonl"
RUNS_CSV = "runs.csv"
RUNS_PARQUET = "runs.parquet"
SETTINGS_JSON = "sweep.json"
SUMMARY_JSON = "summary.json"
POINTS_JSON = "points.json"
SPEC_TOML = "sweep.toml"


def _csv_columns(spec: SweepSpec) -> list:
    grid = (["bandwidth"] if any(c != "pid" for c in spec.controllers) else []) + list(spec.varied_gains)
    return (["index", "controller", "point", "draw"] + grid
            + [f"plant.{p}" for p in spec.uncertain] + ["status", "reason", "valid"] + list(METRICS)
            + ["point_error"]
            + list(FLAGS))


def _csv_record(row: dict, columns) -> list:
    flat = _flat(row)
    out = []
    for c in columns:
        v = flat.get(c)
        if v is None:
            out.append("")
        elif isinstance(v, float):
            out.append(repr(v) if math.isfinite(v) else str(v))
        else:
            out.append(v)
    return out


def _csv_text(rows, columns) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(_csv_record(row, columns))
    return buf.getvalue()


class _Journal:
    """Append-only record of finished rows: ``runs.jsonl`` (exact) and ``runs.csv``.

    Each append is flushed and fsync'ed, so an interruption loses at most the
    chunk being written (a partial last line, which :func:`_read_journal` drops).
    """

    def __init__(self, directory: Path, columns, rows):
        self.directory = directory
        self.columns = columns
        # rewrite both files from the clean rows (drops any partial last line)
        atomic_write_text(directory / RUNS_JSONL, "".join(_json_line(r) for r in rows))
        atomic_write_text(directory / RUNS_CSV, _csv_text(rows, columns))
        self.jsonl = open(directory / RUNS_JSONL, "a", encoding="utf-8")
        self.csv = open(directory / RUNS_CSV, "a", encoding="utf-8", newline="")
        self.writer = csv.writer(self.csv, lineterminator="\n")

    def append(self, rows) -> None:
        for row in rows:
            self.jsonl.write(_json_line(row))
            self.writer.writerow(_csv_record(row, self.columns))
        for fh in (self.jsonl, self.csv):
            fh.flush()
            os.fsync(fh.fileno())

    def close(self) -> None:
        self.jsonl.close()
        self.csv.close()


def _json_line(row: dict) -> str:
    return json.dumps(jsonable(row), allow_nan=False, separators=(",", ":")) + "\n"


def _read_journal(path: Path) -> list:
    """Rows of a ``runs.jsonl`` journal; unreadable (partial) lines are skipped."""
    rows = []
    if not path.exists():
        return rows
    with path.open(encoding="utf-8") as fh:
        for line in fh:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and "index" in row:
                rows.append(_restore(row))
    return rows


def _restore(row: dict) -> dict:
    """Undo :func:`jsonable` on the numeric fields of a row read back from JSON."""
    for key, value in list(row.items()):
        if isinstance(value, str) and key in METRICS:
            row[key] = _float(value)
    grid = row.get("grid", {})
    for key, value in list(grid.items()):
        grid[key] = _float(value)
    return row


def _flat(row: dict) -> dict:
    flat = dict(row)
    flat.update(row.get("grid", {}))
    flat.update({f"plant.{k}": v for k, v in row.get("plant", {}).items()})
    return flat


def _write_parquet(path: Path, rows, columns) -> bool:
    """Write the run table as Parquet (typed columns) when pyarrow is importable."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    flats = [_flat(r) for r in rows]
    data = {}
    for c in columns:
        values = [f.get(c) for f in flats]
        if c in ("index", "point", "draw"):
            data[c] = pa.array(values, type=pa.int64())
        elif c in ("controller", "status", "reason", "point_error"):
            data[c] = pa.array(values, type=pa.string())
        elif c == "valid" or c in FLAGS:
            data[c] = pa.array(values, type=pa.bool_())
        else:
            data[c] = pa.array([None if v is None else _float(v) for v in values], type=pa.float64())
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(pa.table(data), tmp)
    os.replace(tmp, path)
    return True


# ------------------------------------------------------------------- execution

def connect_dask(address, **cluster_options):
    """A ``dask.distributed.Client`` for ``address``.

    ``"local"`` starts a ``LocalCluster`` (default 2 single-threaded worker
    processes; ``cluster_options`` override, e.g. ``processes=False``);
    ``"tcp://HOST:PORT"`` connects to a running scheduler. Without
    dask.distributed installed this raises :class:`InputError` saying how to
    install it.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--dask", address, DASK_INSTALL_HINT) from None
    if address == "local":
        options = {"n_workers": 2, "threads_per_worker": 1, "processes": True,
                   "dashboard_address": None}
        options.update(cluster_options)
        cluster = LocalCluster(**options)
        client = Client(cluster)
        client._ehss_owns_cluster = cluster
        client._ehss_label = "local"
        return client
    if not isinstance(address, str) or not address.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise InputError("--dask", address, "expected 'local' or a scheduler address tcp://HOST:PORT")
    try:
        client = Client(address, timeout=cluster_options.get("timeout", 10))
        client._ehss_label = address
        return client
    except OSError as exc:
        raise InputError("--dask", address, f"cannot connect to the scheduler ({exc})") from None


def close_dask(client) -> None:
    """Close a client from :func:`connect_dask` (and the ``LocalCluster`` it started)."""
    cluster = getattr(client, "_ehss_owns_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def run_sweep(spec: SweepSpec, directory=None, *, evaluate=None, quantities=None, dask=None,
              resume: bool = False, overwrite: bool = False, progress=None, stop_after=None) -> SweepResult:
    """Run (or resume) a sweep.

    Parameters
    ----------
    spec : SweepSpec
    directory : path-like, optional
        Output directory. Written: ``sweep.toml`` (the inputs as a design file)
        and ``sweep.json`` (settings) at the start,
        ``points.json`` (per-point quantities, as they are computed),
        ``runs.jsonl`` and ``runs.csv`` (appended as chunks finish), and when the
        sweep completes ``runs.csv`` sorted, ``runs.parquet`` (with pyarrow) and
        ``summary.json``. Without a directory nothing is written.
    evaluate : callable, optional
        ``evaluate(tasks, spec) -> list of dict`` (one row per task with
        ``status`` in ``{"ok", "diverged", "error"}``, ``reason``, ``valid`` and
        any of :data:`METRICS`). Default :func:`evaluate_engine`. With Dask it
        must be importable by the workers (a module-level function).
    quantities : callable, optional
        ``quantities(task, spec) -> dict`` of per-grid-point values added to
        every row of the point (default :func:`point_quantities`).
    dask : None, str or dask.distributed.Client
        ``None``: run in this process (the batch engine uses both cores).
        ``"local"`` or ``"tcp://HOST:PORT"``: see :func:`connect_dask`; a
        ``Client`` is used as given (and not closed). Both the runs and the
        per-point quantities are computed on the cluster.
    resume : bool
        Continue the sweep in ``directory``: its ``sweep.json`` must describe the
        same sweep; finished tasks (and computed point quantities) are not
        computed again.
    overwrite : bool
        Replace an earlier sweep in ``directory`` (otherwise that is an error).
    progress : bool or None
        ``None`` draws progress bars on stderr when it is a TTY, ``True`` always,
        ``False`` never.
    stop_after : int, optional
        Stop (as if interrupted) once at least this many new runs have finished
        (for tests and time-boxed runs); the result has ``complete=False``.

    Returns
    -------
    SweepResult
    """
    t0 = time.perf_counter()
    evaluate = evaluate or evaluate_engine
    quantities = quantities or point_quantities
    if resume and directory is None:
        raise InputError("--resume", True, "needs an output directory (-o DIR)")
    tasks = spec.tasks()
    settings = spec.settings()
    settings["backend"] = "local" if dask is None else (
        "dask " + (dask if isinstance(dask, str) else getattr(dask, "_ehss_label", "client")))
    rows, files, journal, points = [], {}, None, {}
    if directory is not None:
        directory = Path(directory)
        rows = _prepare_directory(directory, spec, resume, overwrite)
        files = {"settings": str(directory / SETTINGS_JSON), "points": str(directory / POINTS_JSON),
                 "runs_jsonl": str(directory / RUNS_JSONL), "runs_csv": str(directory / RUNS_CSV)}
        known = {t.index for t in tasks}
        rows = [r for r in rows if r["index"] in known]
        points = _read_points(directory / POINTS_JSON) if resume else {}
    enabled = None if progress is None else bool(progress)
    client = connect_dask(dask) if isinstance(dask, str) else dask
    try:
        firsts = {}
        for task in tasks:
            firsts.setdefault(f"{task.controller}:{task.point}", task)
        missing = [(key, task) for key, task in firsts.items() if key not in points]
        if missing:
            bar = Progress(len(firsts), len(firsts) - len(missing), enabled=enabled, label="points")
            try:
                for key, values in _map(client, _point_quantities, [t for _, t in missing],
                                        [k for k, _ in missing], spec=spec, quantities=quantities):
                    points[key] = values
                    if directory is not None:
                        atomic_write_text(directory / POINTS_JSON,
                                          json.dumps(jsonable(points), allow_nan=False) + "\n")
                    bar.update(1)
            finally:
                bar.close()
        if directory is not None:
            journal = _Journal(directory, _csv_columns(spec), sorted(rows, key=lambda r: r["index"]))
        finished = {r["index"] for r in rows}
        todo = [t for t in tasks if t.index not in finished]
        chunks = [todo[i:i + spec.chunk_size] for i in range(0, len(todo), spec.chunk_size)]
        bar = Progress(len(tasks), len(finished), enabled=enabled, label="runs")
        new = 0
        try:
            for _, out in _map(client, _evaluate_chunk, chunks, range(len(chunks)), spec=spec,
                               evaluate=evaluate):
                for row in out:
                    row.update({k: v for k, v in points[f"{row['controller']}:{row['point']}"].items()
                                if k not in row})
                rows.extend(out)
                if journal is not None:
                    journal.append(out)
                bar.update(len(out), sum(r["status"] != "ok" for r in out))
                new += len(out)
                if stop_after is not None and new >= stop_after:
                    break
        finally:
            if journal is not None:
                journal.close()
            bar.close()
    finally:
        if isinstance(dask, str):
            close_dask(client)
    rows.sort(key=lambda r: r["index"])
    complete = len(rows) == len(tasks)
    summary = summarize(rows)
    if directory is not None and complete:
        columns = _csv_columns(spec)
        atomic_write_text(directory / RUNS_CSV, _csv_text(rows, columns))
        if _write_parquet(directory / RUNS_PARQUET, rows, columns):
            files["runs_parquet"] = str(directory / RUNS_PARQUET)
        files["summary"] = str(directory / SUMMARY_JSON)
    result = SweepResult(settings, rows, summary, complete, len(tasks),
                         None if directory is None else str(directory), files,
                         time.perf_counter() - t0)
    if directory is not None and complete:
        data = result.to_dict()
        data.pop("runs")
        atomic_write_text(directory / SUMMARY_JSON, json.dumps(data, indent=1, allow_nan=False) + "\n")
    return result


def _point_quantities(task, spec, quantities):
    try:
        return jsonable(quantities(task, spec))
    except Exception as exc:  # recorded in every row of the point, never stops the sweep
        return {"point_error": f"{type(exc).__name__}: {exc}"}


def _map(client, fn, items, keys, **kwargs):
    """Yield ``(key, fn(item, **kwargs))`` as results arrive: in order locally, as completed on Dask.

    On Dask, results not consumed when the caller stops are cancelled.
    """
    if client is None:
        for key, item in zip(keys, items):
            yield key, fn(item, **kwargs)
        return
    from dask.distributed import as_completed

    keys = list(keys)
    futures = client.map(fn, list(items), **kwargs, pure=False)
    index = {f.key: k for f, k in zip(futures, keys)}
    try:
        for future in as_completed(futures):
            yield index[future.key], future.result()
    finally:
        client.cancel(futures)


def _read_points(path: Path) -> dict:
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    return {k: {n: _float(v) if isinstance(v, str) else v for n, v in values.items()}
            for k, values in data.items()} if isinstance(data, dict) else {}


def _prepare_directory(directory: Path, spec: SweepSpec, resume: bool, overwrite: bool) -> list:
    """Check or initialise the output directory; return the rows finished earlier."""
    settings_path = directory / SETTINGS_JSON
    identity = jsonable(spec.identity())
    if resume:
        if not settings_path.exists():
            raise InputError("--resume", str(directory), "holds no sweep to resume (no sweep.json)")
        try:
            earlier = json.loads(settings_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError("--resume", str(settings_path), f"cannot be read ({exc})") from None
        if earlier.get("identity") != identity:
            diff = sorted(k for k in set(identity) | set(earlier.get("identity", {}))
                          if identity.get(k) != earlier.get("identity", {}).get(k))
            raise InputError("--resume", str(directory),
                             f"holds a different sweep (differs in: {', '.join(diff)})")
        return _read_journal(directory / RUNS_JSONL)
    if directory.exists() and any(directory.iterdir()):
        if not settings_path.exists():
            raise InputError("-o", str(directory), "exists and does not hold a sweep; choose another directory")
        if not overwrite:
            raise InputError("-o", str(directory), "holds a sweep already; use --resume or --overwrite")
        for name in (RUNS_JSONL, RUNS_CSV, RUNS_PARQUET, SUMMARY_JSON, POINTS_JSON, SPEC_TOML):
            if (directory / name).exists():
                (directory / name).unlink()
    directory.mkdir(parents=True, exist_ok=True)
    from ehss_design.model.parameters import write_toml

    write_toml(directory / SPEC_TOML, spec.to_design_dict())
    atomic_write_text(settings_path, json.dumps({"identity": identity, "settings": spec.settings()},
                                                indent=1, allow_nan=False) + "\n")
    return []


def load_sweep(directory) -> SweepResult:
    """Read a sweep directory (finished or not) back as a :class:`SweepResult`."""
    directory = Path(directory)
    path = directory / SETTINGS_JSON
    if not path.exists():
        raise InputError("sweep directory", str(directory), "holds no sweep (no sweep.json)")
    meta = json.loads(path.read_text(encoding="utf-8"))
    rows = sorted(_read_journal(directory / RUNS_JSONL), key=lambda r: r["index"])
    summary_path = directory / SUMMARY_JSON
    total = json.loads(summary_path.read_text(encoding="utf-8"))["total"] if summary_path.exists() else None
    complete = total is not None and len(rows) == total
    files = {k: str(directory / n) for k, n in (("settings", SETTINGS_JSON), ("runs_jsonl", RUNS_JSONL),
                                                 ("runs_csv", RUNS_CSV), ("runs_parquet", RUNS_PARQUET),
                                                 ("summary", SUMMARY_JSON)) if (directory / n).exists()}
    return SweepResult(meta["settings"], rows, summarize(rows), complete,
                       total if total is not None else len(rows), str(directory), files)


# ------------------------------------------------------------------- benchmark

#: The Monte Carlo benchmark's uncertainty: the parameters the paper's
#: introduction names (load mass, bulk modulus, leakage, friction).
BENCH_UNCERTAINTY = {"m": "uniform:20%", "beta_e": "normal:10%", "C_t": "uniform:50%", "B": "uniform:30%"}


def _python_control_seconds(plant: PlantParameters, duration: float = 10.0) -> float:
    """Wall time of one python-control ``input_output_response`` of the Case 2 CFO-BSMC loop.

    LSODA, ``rtol = 1e-8``, outputs every ``T_s = 1e-4 s``, the closed loop of
    :func:`ehss_design.design.iosys.closed_loop` for ``plant`` (there the controller
    knows the same plant; for timing purposes the difference does not matter).
    """
    from ehss_design.design import iosys
    from ehss_design.simulation.engine import DEFAULT_OUTPUT_PERIOD
    from ehss_design.model.scenarios import case

    scenario = case(2)
    times = np.arange(int(round(duration / DEFAULT_OUTPUT_PERIOD)) + 1) * DEFAULT_OUTPUT_PERIOD
    start = time.perf_counter()
    iosys.scenario_response(scenario, "cfo", times, plant)
    return time.perf_counter() - start


def monte_carlo_benchmark(context, runs: int = 1000, python_control_runs: int = 1) -> dict:
    """1000 Monte Carlo runs of Case 2 (10 s, CFO-BSMC) through :func:`run_sweep`, and the speed-up.

    The sweep runs locally (batch engine, all cores), writing its files to a
    temporary directory, after the engine is compiled and the one-off sympy
    derivations (gain placement, noise transfer functions) are cached (their
    time is reported as ``monte_carlo_first_call_s``); the timed part includes
    drawing the plants, the per-point noise gain, the batches and the
    incremental writing (margins off).
    ``monte_carlo_cpu_s`` is the process CPU time of the timed part (all
    threads), and ``monte_carlo_1000_s_if_idle_estimated`` that divided by the
    number of cores: the wall time on an otherwise idle machine, an estimate
    for shared machines (``monte_carlo_load_average`` says how busy it was).
    The python-control figure is an *estimate*: the mean wall time of a few
    ``input_output_response`` runs (``python_control_runs`` drawn plants, plus
    the ``python_control_ms`` of the ``python_control`` benchmark when it ran)
    times ``runs``, extrapolated, not measured.
    """
    import tempfile

    from ehss_design.simulation import engine

    engine.warm_up()
    spec = SweepSpec(controllers=("cfo",), bandwidths=(DEFAULT_BANDWIDTH,), case=2, duration=10.0, margins=False,
                     uncertainty=Uncertainty.from_table({"seed": 0, "draws": runs, **BENCH_UNCERTAINTY}))
    start = time.perf_counter()
    point_quantities(spec.tasks()[0], spec)  # one-off sympy derivations, cached afterwards
    first_call = time.perf_counter() - start
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    with tempfile.TemporaryDirectory(prefix="ehss-mc-bench-") as tmp:
        start, cpu_start = time.perf_counter(), time.process_time()
        result = run_sweep(spec, Path(tmp) / "sweep", progress=False)
        total, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    samples = [_python_control_seconds(spec.plant.replace(**spec.uncertainty.draw(j, spec.plant)))
               for j in range(python_control_runs)]
    if context.get("python_control_ms"):
        samples.append(context["python_control_ms"] / 1e3)
    per_run_pc = statistics.fmean(samples) if samples else math.nan
    failed = sum(r["status"] != "ok" for r in result.rows)
    return {
        "monte_carlo_1000_s": total if runs == 1000 else total * 1000 / runs,
        "monte_carlo_runs": runs,
        "monte_carlo_per_run_ms": 1e3 * total / runs,
        "monte_carlo_failed_runs": failed,
        "monte_carlo_target_met": (total * 1000 / runs) <= 30.0,
        "monte_carlo_threads": int(__import__("numba").get_num_threads()),
        "monte_carlo_python_control_per_run_s": per_run_pc,
        "monte_carlo_python_control_1000_s_estimated": 1000 * per_run_pc,
        "monte_carlo_speedup": 1000 * per_run_pc / (total * 1000 / runs),
        "monte_carlo_speedup_basis": (f"python-control estimated: mean of {len(samples)} timed "
                                      "input_output_response runs (LSODA, rtol 1e-8) x 1000, extrapolated; "
                                      "sweep measured"),
        "monte_carlo_uncertainty": dict(BENCH_UNCERTAINTY),
        "monte_carlo_first_call_s": first_call,
        "monte_carlo_cpu_s": cpu * 1000 / runs,
        "monte_carlo_1000_s_if_idle_estimated": cpu * 1000 / runs / max(os.cpu_count() or 1, 1),
        "monte_carlo_target_met_if_idle": cpu * 1000 / runs / max(os.cpu_count() or 1, 1) <= 30.0,
        "monte_carlo_load_average": load,
    }


try:  # register with ``ehss-design bench`` (bench.py imports this module to discover it)
    from ehss_design.studies.bench import benchmark as _register
except ImportError:  # pragma: no cover - bench.py not present
    _register = None
if _register is not None:
    _register("monte_carlo", order=50)(monte_carlo_benchmark)
