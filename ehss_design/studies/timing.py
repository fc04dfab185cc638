"""How long a Monte Carlo study takes: :func:`monte_carlo_timing`, for the benchmarks.

A plain function (nothing registers itself): the benchmark suite calls it and
compares the numbers with its own references.
"""

import dataclasses
import math
import os
import tempfile
import time
from pathlib import Path

from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.results import Result
from ehss_design.studies.quantities import point_quantities
from ehss_design.studies.runner import run_sweep
from ehss_design.studies.spec import SweepSpec, _rebuild

__all__ = ["BENCH_UNCERTAINTY", "MonteCarloTiming", "monte_carlo_timing"]

#: The timing's uncertainty: the parameters the paper's introduction names (load mass, bulk
#: modulus, leakage, friction).
BENCH_UNCERTAINTY = {"m": "uniform:20%", "beta_e": "normal:10%", "C_t": "uniform:50%", "B": "uniform:30%"}


@dataclasses.dataclass(frozen=True)
class MonteCarloTiming(Result):
    """Wall and CPU time of one Monte Carlo sweep.

    Attributes
    ----------
    runs : int
    controller, scenario : str
    duration_s : float
        Simulated time per run [s].
    wall_s, cpu_s : float
        Wall time and process CPU time (all threads) of :func:`run_sweep`,
        writing its files [s]; compiling and one-off derivations excluded
        (``warm_up_s``).
    per_run_ms : float
        ``wall_s / runs`` [ms].
    failed : int
        Runs that did not finish.
    threads, cores : int
        Engine threads and CPU count.
    warm_up_s : float
        Kernel compilation (or cache load) and the first per-point analysis [s].
    load_average : float
        One-minute load average at the start (NaN where unknown): how busy the machine was.
    uncertainty : dict
    """

    runs: int
    controller: str
    scenario: str
    duration_s: float
    wall_s: float
    cpu_s: float
    per_run_ms: float
    failed: int
    threads: int
    cores: int
    warm_up_s: float
    load_average: float
    uncertainty: dict

    def per_runs_s(self, runs: int = 1000) -> float:
        """Wall time scaled to ``runs`` runs [s]."""
        return self.wall_s * runs / self.runs


def _threads() -> int:
    cores = os.cpu_count() or 1
    return max(1, min(cores, int(os.environ.get("EHSS_DESIGN_THREADS", cores))))


def monte_carlo_timing(design: Design = None, runs: int = 1000, *, controller: str = None, uncertainty=None,
                       seed: int = 0, scenario: str = None, duration: float = None, directory=None
                       ) -> MonteCarloTiming:
    """Time ``runs`` Monte Carlo runs of one controller at the design's point, through :func:`run_sweep`.

    Parameters
    ----------
    design : Design, optional
        Default: the paper's. Its ``[sweep]`` and ``[uncertainty]`` tables are not used.
    runs : int
        Draws of the plant.
    controller : str, optional
        A registered controller (default: the design's own, ``[design] controller``).
    uncertainty : dict, optional
        ``{parameter: distribution}`` (default :data:`BENCH_UNCERTAINTY`).
    seed : int
    scenario : str, optional
        Default: the sweep's default scenario of the design.
    duration : float, optional
        Default: the design's ``[simulation] duration`` (10 s for the paper's).
    directory : path-like, optional
        Where the sweep writes its files (default: a temporary directory, removed).

    Returns
    -------
    MonteCarloTiming
    """
    from ehss_design.simulation import engine

    design = Design.paper() if design is None else design
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InputError("runs", runs, "must be an integer >= 1")
    name = registry.get(controller or design.controller).name
    base = _rebuild(design.source, {k: v for k, v in design.tables.items() if k not in ("sweep", "uncertainty")},
                    design.allow_plugins)
    spec = SweepSpec.from_design(base, controllers=[name], margins=False, scenario=scenario, duration=duration,
                                 uncertainty=dict(uncertainty or BENCH_UNCERTAINTY), draws=runs, seed=seed)
    start = time.perf_counter()
    engine.warm_up([name])
    point_quantities(spec.points(name)[0], spec)      # one-off derivations, cached afterwards
    warm = time.perf_counter() - start
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    with tempfile.TemporaryDirectory(prefix="ehss-mc-timing-") as tmp:
        target = Path(directory) if directory is not None else Path(tmp) / "sweep"
        start, cpu = time.perf_counter(), time.process_time()
        result = run_sweep(spec, target, quiet=True, overwrite=directory is not None and target.exists())
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return MonteCarloTiming(runs, name, spec.scenario, spec.duration, wall, cpu, 1e3 * wall / runs,
                            sum(r["status"] != "ok" for r in result.rows), _threads(), os.cpu_count() or 1,
                            warm, load, spec.uncertainty.to_dict())
