"""Bandwidth and gain sweeps with Monte Carlo draws: the public API of the studies' sweeps.

A sweep evaluates a grid of modified designs (the observer bandwidth and
controller-table keys) for registered controllers, each against plants drawn
from distributions of Table 1's parameters, and records every run. The parts:

* :mod:`~ehss_design.studies.spec` -- :class:`SweepSpec`, from a design's
  ``[sweep]`` and ``[uncertainty]`` tables: the grid, the points (runs that
  would repeat are made once), the tasks;
* :mod:`~ehss_design.studies.runner` -- :func:`run_sweep`: per-point
  quantities, then the runs in chunks through the batch engine, locally or on Dask;
* :mod:`~ehss_design.studies.journal` -- the directory: lock, journal,
  tables, resume, :func:`load_sweep`, :func:`check_output_directory`;
* :mod:`~ehss_design.studies.summary` -- :class:`SweepResult`, :class:`GroupSummary`;
* :mod:`~ehss_design.studies.quantities` -- the per-point analyses;
* :mod:`~ehss_design.studies.dask_backend`, :mod:`~ehss_design.studies.progress`;
* :mod:`~ehss_design.studies.timing` -- :func:`monte_carlo_timing` for the benchmarks.

Examples
--------
>>> from ehss_design.design import Design
>>> from ehss_design.studies import sweep
>>> spec = sweep.SweepSpec.from_design(Design.paper(), controllers="all", bandwidth="300:600:2",
...                                    uncertainty={"m": "uniform:10%"}, draws=2, duration=0.05, margins=False)
>>> result = sweep.run_sweep(spec, quiet=True)
>>> result.complete, result.total == len(result.rows)
(True, True)
"""

from ehss_design.errors import InputError
from ehss_design.model.schema import parse_grid
from ehss_design.model.uncertainty import Distribution, Uncertainty, parse_distribution
from ehss_design.results import jsonable
from ehss_design.studies.dask_backend import DASK_INSTALL_HINT, close_dask, connect_dask
from ehss_design.studies.journal import SweepLock, check_output_directory, load_sweep
from ehss_design.studies.progress import Progress
from ehss_design.studies.quantities import QUANTITIES, PointQuantities, point_quantities
from ehss_design.studies.runner import evaluate_engine, run_sweep
from ehss_design.studies.spec import (BANDWIDTH_AXIS, Axis, Point, SweepSpec, Task,
                                      resolve_gain_key)
from ehss_design.studies.summary import (FLAGS, LOWER_IS_BETTER, METRICS, STATUSES, GroupSummary, SweepResult,
                                         summarize)
from ehss_design.studies.timing import BENCH_UNCERTAINTY, MonteCarloTiming, monte_carlo_timing

__all__ = [
    "SweepSpec", "Axis", "Point", "Task", "BANDWIDTH_AXIS", "resolve_gain_key",
    "run_sweep", "evaluate_engine", "load_sweep", "check_output_directory", "SweepLock",
    "SweepResult", "GroupSummary", "summarize", "METRICS", "FLAGS", "STATUSES", "LOWER_IS_BETTER",
    "QUANTITIES", "PointQuantities", "point_quantities",
    "connect_dask", "close_dask", "DASK_INSTALL_HINT", "Progress",
    "monte_carlo_timing", "MonteCarloTiming", "BENCH_UNCERTAINTY",
    "parse_grid", "Distribution", "Uncertainty", "parse_distribution", "InputError", "jsonable",
]
