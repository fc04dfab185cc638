"""Benchmarks, measured in one run: a registry of benchmark functions.

``ehss-design bench`` calls every registered benchmark in order and prints one
object of keys. This module registers

* ``engine``: ``compile_s`` (numba compilation in a fresh process with an empty
  cache), ``cache_load_s`` and ``cache_reused`` (a second process loading the
  cached machine code), and ``engine_ms``, the median wall time of a 10-s
  Case 2 CFO-BSMC :func:`ehss_design.simulation.engine.run` after compilation;
* ``python_control``: ``python_control_ms``, one python-control
  ``input_output_response`` (LSODA, ``rtol = 1e-8``) of the same closed loop
  (:func:`ehss_design.design.iosys.closed_loop`), ``speedup`` = python_control_ms /
  engine_ms, and the accuracy of both against a tight reference (scipy LSODA,
  ``rtol = 1e-10``, :func:`ehss_design.simulation.engine.reference_solution`):
  ``max_abs_difference_m`` (engine) and ``python_control_max_abs_difference_m``.

Adding a benchmark
------------------
Other modules add keys by registering a function that takes the shared
``context`` dict (results of the benchmarks run so far, e.g. ``engine_ms``) and
returns a dict of new keys::

    from ehss_design.studies.bench import benchmark

    @benchmark("monte_carlo", order=50)
    def _monte_carlo(context):
        ...
        return {"monte_carlo_1000_s": seconds, "monte_carlo_speedup": ratio}

and by listing their module in :data:`BENCHMARK_MODULES` so that
:func:`run_benchmarks` imports it (registration happens on import).
"""

import dataclasses
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from ehss_design.errors import InputError
from ehss_design.results import Result

__all__ = ["BENCHMARKS", "BENCHMARK_MODULES", "benchmark", "run_benchmarks", "BenchReport",
           "engine_benchmark", "python_control_benchmark"]

#: name -> (order, function); filled by :func:`benchmark`.
BENCHMARKS: dict = {}

#: Modules imported by :func:`run_benchmarks` so that their benchmarks register.
#: A listed module that does not exist (yet) is skipped.
BENCHMARK_MODULES = ("ehss_design.studies.bench", "ehss_design.studies.sweep", "ehss_design.presentation.report")


def benchmark(name: str, *, order: int = 100):
    """Register ``fn(context) -> dict`` as benchmark ``name``; lower ``order`` runs first."""
    def register(fn):
        if name in BENCHMARKS and BENCHMARKS[name][1] is not fn:
            raise ValueError(f"benchmark {name!r} is already registered")
        BENCHMARKS[name] = (order, fn)
        return fn
    return register


@dataclasses.dataclass(frozen=True)
class BenchReport(Result):
    """Keys of every benchmark run, plus the seconds each benchmark took.

    Attributes
    ----------
    results : dict
        The merged keys (``engine_ms``, ``python_control_ms``, ``speedup``, ...).
    timings_s : dict
        Wall time of each benchmark [s].
    skipped : dict
        Benchmarks not run and why.
    """

    results: dict
    timings_s: dict
    skipped: dict

    def to_dict(self) -> dict:
        from ehss_design.results import jsonable
        return {**jsonable(self.results), "benchmark_timings_s": jsonable(self.timings_s),
                "skipped": jsonable(self.skipped)}

    def text(self) -> str:
        r = self.results
        lines = []
        if "engine_ms" in r:
            lines.append(f"engine: 10-s Case 2 CFO-BSMC run, median {r['engine_ms']:.2f} ms "
                         f"(target <= 15 ms; {r.get('engine_target_met')})")
        if "compile_s" in r:
            lines.append(f"numba: compile {r['compile_s']:.2f} s in a fresh process, second process loads the cache "
                         f"in {r.get('cache_load_s', float('nan')):.2f} s (reused: {r.get('cache_reused')})")
        if "python_control_ms" in r:
            lines.append(f"python-control input_output_response (LSODA, rtol 1e-8): {r['python_control_ms']:.0f} ms; "
                         f"speedup {r['speedup']:.0f}x (target >= 100x)")
            lines.append(f"accuracy vs LSODA rtol 1e-10: engine {r['max_abs_difference_m']:.2e} m, "
                         f"python-control {r['python_control_max_abs_difference_m']:.2e} m "
                         f"(engine at least as accurate: {r['engine_at_least_as_accurate']})")
        known = {"engine_ms", "compile_s", "cache_load_s", "cache_reused", "python_control_ms", "speedup",
                 "max_abs_difference_m", "python_control_max_abs_difference_m", "engine_target_met",
                 "engine_at_least_as_accurate"}
        for key, value in r.items():
            if key not in known and not isinstance(value, (dict, list)):
                lines.append(f"{key}: {value}")
        for name, why in self.skipped.items():
            lines.append(f"skipped {name}: {why}")
        return "\n".join(lines)


def _discover():
    for module in BENCHMARK_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise


def run_benchmarks(names=None, *, repeat: int = 9) -> BenchReport:
    """Run the registered benchmarks (all, or ``names``) in order, in this process.

    Parameters
    ----------
    names : iterable of str, optional
        Benchmark names (default: all registered).
    repeat : int
        Repetitions for medians (passed in the context as ``repeat``).
    """
    _discover()
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise InputError("repeat", repeat, "must be an integer >= 1")
    chosen = sorted(BENCHMARKS.items(), key=lambda item: (item[1][0], item[0]))
    if names is not None:
        names = list(names)
        unknown = [n for n in names if n not in BENCHMARKS]
        if unknown:
            raise InputError("benchmark", ", ".join(unknown), f"unknown (known: {', '.join(sorted(BENCHMARKS))})")
        chosen = [item for item in chosen if item[0] in names]
    context = {"repeat": repeat}
    timings, skipped = {}, {}
    for name, (_, fn) in chosen:
        start = time.perf_counter()
        try:
            keys = fn(context)
        except ImportError as exc:  # a benchmark whose subject is not installed
            skipped[name] = f"{type(exc).__name__}: {exc}"
            continue
        timings[name] = time.perf_counter() - start
        context.update(keys or {})
    results = {k: v for k, v in context.items() if k != "repeat" and not k.startswith("_")}
    return BenchReport(results, timings, skipped)


# ----------------------------------------------------------------------------- engine

_COLD = r"""
import json, time
start = time.perf_counter()
from ehss_design.simulation import engine, observers, plant
imported = time.perf_counter()
plant.jerk_coefficients()                      # sympy work, not numba: done before timing
observers.design_gains("cfo", 450.0, "paper")
observers.design_gains("eso", 450.0, "paper")
symbolic = time.perf_counter()
engine.warm_up()
done = time.perf_counter()
print(json.dumps({"import_s": imported - start, "symbolic_s": symbolic - imported,
                  "warm_up_s": done - symbolic}))
"""


def _cold_process(cache_dir) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-c", _COLD], env=env, capture_output=True, text=True,
                         timeout=900, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"cold-start process failed: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _engine_case2_cfo():
    from ehss_design.simulation import engine
    from ehss_design.model.scenarios import case
    return lambda: engine.run(case(2), "cfo")


@benchmark("engine", order=10)
def engine_benchmark(context) -> dict:
    """Compile time (fresh process), cache reuse (second process), median 10-s run time."""
    from ehss_design.simulation import engine
    with tempfile.TemporaryDirectory(prefix="ehss-numba-cache-") as cache_dir:
        first = _cold_process(cache_dir)
        cached_files = sum(1 for _, _, files in os.walk(cache_dir) for f in files if f.endswith(".nbi"))
        second = _cold_process(cache_dir)
    engine.warm_up()
    run_once = _engine_case2_cfo()
    run_once()  # reference signals computed once per scenario and grid (cached), as in sweeps
    times = []
    for _ in range(context.get("repeat", 9)):
        start = time.perf_counter()
        result = run_once()
        times.append(time.perf_counter() - start)
    engine_ms = 1e3 * statistics.median(times)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    context["_engine_run"] = result
    return {
        "engine_ms": engine_ms,
        "engine_min_ms": 1e3 * min(times),
        "engine_target_met": engine_ms <= 15.0,
        "engine_step_s": result.options.step,
        "compile_s": first["warm_up_s"],
        "cache_load_s": second["warm_up_s"],
        "cache_index_files": cached_files,
        "cache_reused": bool(cached_files > 0 and second["warm_up_s"] < 0.5 * first["warm_up_s"]),
        "import_s": second["import_s"],
        "engine_load_average": load,
        "engine_cpu_count": os.cpu_count(),
    }


# ----------------------------------------------------------------------------- python-control


@benchmark("python_control", order=20)
def python_control_benchmark(context) -> dict:
    """python-control ``input_output_response`` of the same closed loop, and accuracy of both.

    The timed part is :func:`ehss_design.design.iosys.scenario_response` (building the
    interconnection, a few ms, and the LSODA solve).
    """
    import numpy as np

    from ehss_design.simulation import engine
    from ehss_design.design import iosys  # ImportError -> skipped
    from ehss_design.model.scenarios import case

    scenario = case(2)
    result = context.get("_engine_run") or _engine_case2_cfo()()
    times = result.column("t")
    start = time.perf_counter()
    loop, response = iosys.scenario_response(scenario, "cfo", times)
    pc_ms = 1e3 * (time.perf_counter() - start)
    pc_x1 = np.asarray(response.outputs)[list(loop.output_labels).index("x1")]
    start = time.perf_counter()
    reference = engine.reference_solution(scenario, "cfo", times)
    ref_s = time.perf_counter() - start
    engine_diff = float(np.max(np.abs(result.column("x1") - reference.y[0])))
    pc_diff = float(np.max(np.abs(pc_x1 - reference.y[0])))
    engine_ms = context.get("engine_ms")
    return {
        "python_control_ms": pc_ms,
        "speedup": pc_ms / engine_ms if engine_ms else None,
        "speedup_target_met": bool(engine_ms and pc_ms / engine_ms >= 100),
        "max_abs_difference_m": engine_diff,
        "python_control_max_abs_difference_m": pc_diff,
        "engine_at_least_as_accurate": engine_diff <= pc_diff,
        "reference": "scipy solve_ivp LSODA rtol 1e-10 on engine.reference_rhs (dynamics.py functions)",
        "reference_s": ref_s,
    }
