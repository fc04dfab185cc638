"""Benchmarks measured in one run, with python-control as the yardstick, and their targets as data.

:func:`run_benchmarks` measures, in this order (each group can be run alone):

``cli``
    ``cli_help_s``, ``cli_gains_s``: fresh ``python -m ehss_design`` processes, median of five;
``compile``
    ``compile_s``: :func:`ehss_design.simulation.engine.warm_up` in a fresh process with empty
    kernel and numba caches (every registered controller, what a report needs), and
    ``cache_load_s``: the same in a second process that loads the cache;
``engine``
    ``engine_ms``: median of 10-s Case 2 CFO-BSMC runs (RK4, h = 1e-4 s, every sample
    recorded, metrics in the loop); ``engine_minimal_ms``: the same closed loop in the bare
    kernel (no recording, metrics or options), in the same process; ``engine_vs_minimal``;
    ``max_abs_difference_m``: the engine's x1 against scipy LSODA at ``rtol = 1e-10``;
``actuator``
    ``actuator_engine_ms``: median of 10-s Case 2 ESO-BSMC runs on :data:`ACTUATOR_DESIGN` (a
    second-order valve, a single-rod two-chamber cylinder); ``actuator_hand_written_ms``: the same
    closed loop written out by hand (:mod:`ehss_design.studies.bench_hand_written`), interleaved in
    the same process, and ``actuator_vs_hand_written``; ``actuator_minimal_ms`` and
    ``actuator_vs_minimal``: the generated bare loop; ``actuator_hand_written_difference_m``: the
    hand-written positions against the engine's; ``actuator_max_abs_difference_m``: the engine
    against the scipy reference;
``python_control``
    ``python_control_ms``: :func:`control.input_output_response` of the same closed loop
    (LSODA, ``rtol = 1e-8``), ``speedup`` = python_control_ms / engine_ms, and its own error
    against the same reference;
``monte_carlo``
    ``monte_carlo_1000_s``: 1000 Case 2 CFO-BSMC runs of 10 s on plants drawn from four
    parameter distributions, on every core;
``report``
    ``report_cold_s`` (fresh caches) and ``report_warm_s``: ``ehss-design report`` in fresh
    processes;
``identify``
    ``identify_s``: :func:`ehss_design.studies.identify.identify` of the five default parameters
    (``beta_e``, ``B``, ``C_t``, ``k_t``, ``valve.time_constant``) of the press as a two-chamber
    cylinder behind a first-order valve, from a 5-s log at 1 kHz (the actuator driven by a
    multisine command; position and chamber pressures with sensor noise), with 20 bootstrap refits
    on every core, the compiled model warm;
``app``
    ``app_linear_ms``, ``app_runs_ms`` and ``app_all_views_ms``: the design page's linear
    views, its nonlinear runs and every view (the limits and the requirements included) after a
    change of the observer bandwidth of the paper's design, median of seven changes, in a fresh
    process (``python -m ehss_design.presentation.app.latency``: the server side, without the
    browser's drawing), each with its CPU time (``app_*_cpu_ms``); skipped without Bokeh;
``tune``
    ``tune_s``: ``ehss-design tune --workers 2`` of :data:`TUNE_DESIGN` (the press with four
    uncertain parameters: 16 corners) in a fresh process with empty caches (kernel
    compilation included), and ``tune_changed_s``: the same design with one requirement changed,
    in a second process that finds the first run's measurements in the cache
    (``tune_changed_fraction`` = ``tune_changed_s / tune_s``); ``tune_valve_s``: the same of
    :data:`TUNE_VALVE_DESIGN`, the press verified on its actuator (two chambers that hold the
    stroke, a first-order servo valve) with the same four uncertain parameters.

Every measurement records the load average and the CPU count around it, and
:data:`TARGETS` says what each key must reach; the result says met or missed.
Timings move with the machine's load: compare them on an otherwise idle machine.
"""

import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

from ehss_design.errors import InputError
from ehss_design.results import Result

__all__ = ["GROUPS", "TARGETS", "BenchReport", "run_benchmarks", "MONTE_CARLO_UNCERTAINTY"]

#: Key -> (comparison, limit, unit): "<=" keys must not exceed the limit, ">=" keys must reach it.
TARGETS = {
    "cli_help_s": ("<=", 0.3, "s"),
    "cli_gains_s": ("<=", 1.0, "s"),
    "compile_s": ("<=", 5.0, "s"),
    "engine_ms": ("<=", 10.0, "ms"),
    "engine_vs_minimal": ("<=", 1.3, ""),
    "max_abs_difference_m": ("<=", 1e-9, "m"),
    "speedup": (">=", 100.0, ""),
    "actuator_engine_ms": ("<=", 15.0, "ms"),
    "actuator_vs_hand_written": ("<=", 1.3, ""),
    "monte_carlo_1000_s": ("<=", 15.0, "s"),
    "report_cold_s": ("<=", 20.0, "s"),
    "report_warm_s": ("<=", 10.0, "s"),
    "identify_s": ("<=", 30.0, "s"),
    "app_linear_ms": ("<=", 300.0, "ms"),
    "app_runs_ms": ("<=", 1000.0, "ms"),
    "app_all_views_ms": ("<=", 1000.0, "ms"),
    "tune_s": ("<=", 60.0, "s"),
    "tune_changed_fraction": ("<=", 0.5, ""),
    "tune_valve_s": ("<=", 60.0, "s"),
}

#: The design ``tune`` is benchmarked on (relative to the repository), and the requirement the second run changes.
TUNE_DESIGN = "examples/press_tune.toml"
#: The press with a valve model and its actuator's volumes (issue 25's speed target).
TUNE_VALVE_DESIGN = "examples/press_valve_tune.toml"
TUNE_CHANGE = ("noise_gain", 4.0e4)

#: The Monte Carlo benchmark's plant distributions (seed 0).
MONTE_CARLO_UNCERTAINTY = {"seed": 0, "draws": 1000, "m": "uniform:20%", "beta_e": "normal:10%",
                           "C_t": "uniform:50%", "B": "uniform:30%"}


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


class _Conditions:
    """Load average and CPU count before and after a measurement."""

    def __enter__(self):
        self.before = _load()
        return self

    def __exit__(self, *exc):
        self.after = _load()
        return False

    def data(self) -> dict:
        return {"load_average": [self.before, self.after], "cpu_count": os.cpu_count()}


def _fresh_environment(cache: str) -> dict:
    return dict(os.environ, EHSS_DESIGN_CACHE=cache, NUMBA_CACHE_DIR=os.path.join(cache, "numba"),
                MPLBACKEND="Agg")


def _timed(command, env=None, timeout=900) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"{' '.join(command[:4])} failed: {tail[0]}")
    return elapsed


def _cli(repeat) -> dict:
    python = [sys.executable, "-m", "ehss_design"]
    with _Conditions() as c:
        help_s = statistics.median(_timed(python + ["--help"]) for _ in range(max(repeat, 1)))
        gains_s = statistics.median(_timed(python + ["gains", "--observer", "cfo", "--bandwidth", "450"])
                                    for _ in range(max(repeat, 1)))
    return {"cli_help_s": help_s, "cli_gains_s": gains_s, "cli": c.data()}


_WARM_UP = ("import json, time; t = time.perf_counter(); from ehss_design.simulation import engine; "
            "i = time.perf_counter() - t; w = engine.warm_up(); print(json.dumps({'import_s': i, 'warm_up_s': w}))")


def _warm_up_process(env) -> dict:
    done = subprocess.run([sys.executable, "-c", _WARM_UP], env=env, capture_output=True, text=True, timeout=900,
                          check=False)
    if done.returncode != 0:
        raise RuntimeError(f"warm-up process failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _compile() -> dict:
    with tempfile.TemporaryDirectory(prefix="ehss-bench-cache-") as cache:
        env = _fresh_environment(cache)
        with _Conditions() as c:
            cold = _warm_up_process(env)
            warm = _warm_up_process(env)
    return {"compile_s": cold["warm_up_s"], "cache_load_s": warm["warm_up_s"], "import_s": warm["import_s"],
            "cache_reused": warm["warm_up_s"] < 0.5 * cold["warm_up_s"], "compile": c.data()}


def _case2():
    from ehss_design.design import Design
    from ehss_design.model.scenarios import case

    return Design.paper(), case(2)


def _interleaved(run, yardsticks, count) -> tuple:
    """``count`` timings [s] of ``run()`` and of each of ``yardsticks``, interleaved; the last result; the conditions."""
    full, bare = [], [[] for _ in yardsticks]
    with _Conditions() as c:
        for _ in range(count):
            start = time.perf_counter()
            result = run()
            full.append(time.perf_counter() - start)
            for timings, yardstick in zip(bare, yardsticks):
                start = time.perf_counter()
                yardstick()
                timings.append(time.perf_counter() - start)
    return full, bare, result, c.data()


def _engine(repeat, context) -> dict:
    import numpy as np

    from ehss_design.simulation import engine, kernels, reference

    design, scenario = _case2()
    gains = design.gains("cfo")
    options = engine.EngineOptions()
    engine.run(scenario, "cfo", gains, design.plant, options=options)      # compile or load; signals cached
    minimal = kernels.kernel("cfo", minimal=True)
    _, _, G, M, *_ = engine._prepare("cfo", gains, design.plant, options)
    S, P = engine.signal_grid(scenario, options), engine._plant_vector(design.plant)
    minimal(S, options.step, options.n_steps, P, G, M)
    full, (bare,), result, conditions = _interleaved(      # 15 ms each: enough runs for a stable median
        lambda: engine.run(scenario, "cfo", gains, design.plant, options=options),
        [lambda: minimal(S, options.step, options.n_steps, P, G, M)], max(5 * repeat, 15))
    engine_ms, minimal_ms = 1e3 * statistics.median(full), 1e3 * statistics.median(bare)
    times = np.arange(result.outputs.shape[0]) * options.output_period
    start = time.perf_counter()
    tight = reference.reference_solution(scenario, "cfo", gains, times, design.plant)
    context["_run"], context["_reference"] = result, tight
    return {"engine_ms": engine_ms, "engine_min_ms": 1e3 * min(full), "engine_minimal_ms": minimal_ms,
            "engine_vs_minimal": engine_ms / minimal_ms,
            "max_abs_difference_m": float(np.max(np.abs(result.column("x1") - tight.y[0]))),
            "reference_s": time.perf_counter() - start, "engine_step_s": options.step, "engine": conditions}


#: The actuator the ``actuator`` group runs (issue 21's benchmark), relative to the repository: a
#: second-order valve (-90 deg at 200 Hz), a single-rod cylinder (area ratio 0.5), Coulomb friction, a
#: spring, the acceleration from the chamber pressures; and the controller it runs Case 2 with.
ACTUATOR_DESIGN = "examples/servo_actuator.toml"
ACTUATOR_BENCH_CONTROLLER = "eso"


def _actuator(repeat) -> dict:
    """A 10-s Case 2 on :data:`ACTUATOR_DESIGN`: the engine, the hand-written kernel, the bare generated loop, scipy.

    ``actuator_vs_hand_written`` (the issue's target) is the engine's median over
    the median of :func:`ehss_design.studies.bench_hand_written.eso_bsmc_two_chamber`,
    the same closed loop written out by hand (same model, sensors, controller,
    step and signal grid; it stores only the position); ``actuator_vs_minimal``
    is over the generated bare loop (the same generated plant and controller
    functions without recording, metrics or options: what the template costs).
    """
    import numpy as np

    from pathlib import Path

    from ehss_design.design import Design
    from ehss_design.model.scenarios import case
    from ehss_design.simulation import actuator_kernels, engine, reference
    from ehss_design.studies import bench_hand_written

    source = Path(__file__).resolve().parents[2] / ACTUATOR_DESIGN
    if not source.is_file():
        raise RuntimeError(f"{ACTUATOR_DESIGN} is not in this installation")
    design, scenario = Design.load(source), case(2)
    name = ACTUATOR_BENCH_CONTROLLER
    actuator, gains, options = design.actuator, design.gains(name), engine.EngineOptions()
    def run():
        return engine.run(scenario, name, gains, design.plant, options=options, actuator=actuator)

    run()                                                                # compile or load; signals cached
    minimal = actuator_kernels.kernel(name, actuator.model, minimal=True)
    _, _, G, M, *_ = engine._prepare(name, gains, design.plant, options)
    S, Q = engine.signal_grid(scenario, options), tuple(float(v) for v in actuator.parameters)
    hand_arguments = bench_hand_written.arguments(design, S[5, 0], name)
    positions = np.empty(options.n_steps // options.out_every + 1)

    def hand_written():
        return bench_hand_written.eso_bsmc_two_chamber(S, options.step, options.n_steps, options.out_every,
                                                       *hand_arguments, positions)

    minimal(S, options.step, options.n_steps, Q, G, M)
    hand_written()
    full, (bare, hand), result, conditions = _interleaved(
        run, [lambda: minimal(S, options.step, options.n_steps, Q, G, M), hand_written], max(3 * repeat, 9))
    engine_ms, minimal_ms = 1e3 * statistics.median(full), 1e3 * statistics.median(bare)
    hand_ms = 1e3 * statistics.median(hand)
    times = np.arange(result.outputs.shape[0]) * options.output_period
    tight = reference.reference_solution(scenario, name, gains, times, design.plant, actuator=actuator)
    return {"actuator_engine_ms": engine_ms, "actuator_hand_written_ms": hand_ms,
            "actuator_vs_hand_written": engine_ms / hand_ms,
            "actuator_minimal_ms": minimal_ms, "actuator_vs_minimal": engine_ms / minimal_ms,
            # the same trajectory: the hand-written loop's positions against the engine's
            "actuator_hand_written_difference_m": float(np.max(np.abs(positions - result.column("x1")))),
            # RK4 at the engine's step against the tight reference: the valve's and the friction's fast modes
            # (h omega ~ 0.13) leave ~1e-8 m; the tests check 1e-9 m at a finer step
            "actuator_max_abs_difference_m": float(np.max(np.abs(result.column("x1") - tight.y[0]))),
            "actuator_step_s": options.step,
            "actuator_model": actuator.name, "actuator_controller": name, "actuator": conditions}


def _python_control(context) -> dict:
    import numpy as np

    from ehss_design.design import loops

    design, scenario = _case2()
    result, tight = context.get("_run"), context.get("_reference")
    if result is None:
        _engine(3, context)
        result, tight = context["_run"], context["_reference"]
    times = result.column("t")
    with _Conditions() as c:
        start = time.perf_counter()
        loop, response = loops.scenario_response(design, "cfo", scenario, times)
        pc_ms = 1e3 * (time.perf_counter() - start)
    x1 = np.asarray(response.outputs)[list(loop.output_labels).index("x1")]
    engine_ms = context.get("engine_ms")
    return {"python_control_ms": pc_ms, "speedup": pc_ms / engine_ms if engine_ms else None,
            "python_control_max_abs_difference_m": float(np.max(np.abs(x1 - tight.y[0]))),
            "python_control": c.data()}


def _monte_carlo(context) -> dict:
    from ehss_design.model.uncertainty import Uncertainty
    from ehss_design.simulation import engine

    design, scenario = _case2()
    uncertainty = Uncertainty.from_table(MONTE_CARLO_UNCERTAINTY)
    gains = design.gains("cfo")
    runs = [engine.BatchRun("cfo", gains, design.plant.replace(**uncertainty.draw(j, design.plant)), design.plant)
            for j in range(uncertainty.draws)]
    engine.simulate_batch(scenario, runs[:2])        # compiled and signals cached before timing
    with _Conditions() as c:
        start = time.perf_counter()
        batch = engine.simulate_batch(scenario, runs)
        seconds = time.perf_counter() - start
        cpu = time.process_time()
    single = context.get("python_control_ms")
    return {"monte_carlo_1000_s": seconds, "monte_carlo_runs": len(runs), "monte_carlo_failed": int(batch.failed.sum()),
            "monte_carlo_threads": batch.settings["threads"],
            "monte_carlo_speedup_estimate": (single / 1e3 * len(runs) / seconds) if single else None,
            "monte_carlo_speedup_note_key": "extrapolated from one python-control run" if single else None,
            "monte_carlo": dict(c.data(), process_cpu_s=cpu)}


def _report() -> dict:
    with tempfile.TemporaryDirectory(prefix="ehss-bench-report-") as root:
        cache = os.path.join(root, "cache")
        env = _fresh_environment(cache)
        command = [sys.executable, "-m", "ehss_design", "report", "--quiet", "-o", os.path.join(root, "paper")]
        with _Conditions() as c:
            cold = _timed(command, env=env)
            warm = _timed(command, env=env)
    return {"report_cold_s": cold, "report_warm_s": warm, "report": c.data()}


def _app() -> dict:
    import importlib.util

    if importlib.util.find_spec("bokeh") is None:
        raise RuntimeError("the design page needs Bokeh (pip install \"ehss-design[app]\")")
    with _Conditions() as c:
        done = subprocess.run([sys.executable, "-m", "ehss_design.presentation.app.latency"], capture_output=True,
                              text=True, timeout=900, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the page's latency process failed: {done.stderr.strip().splitlines()[-1:]}")
    found = json.loads(done.stdout.strip().splitlines()[-1])
    keys = [f"app_{k}{cpu}_ms" for cpu in ("", "_cpu") for k in ("linear", "runs", "all_views")]
    return {key: found[key] for key in keys} | {"app": dict(c.data(), warm_up_s=found["warm_up_s"])}


def _identify() -> dict:
    import numpy as np

    from ehss_design.design import Design
    from ehss_design.model.bench_log import BenchLog
    from ehss_design.simulation.driven import driven_response
    from ehss_design.studies.identify import default_fit, identify

    design = Design.from_dict({"design": {"name": "press"}, "plant": IDENTIFY_PLANT, **IDENTIFY_ACTUATOR})
    hidden = design.with_values({"plant.beta_e": 0.82e9, "plant.B": 6.5e3, "plant.C_t": 6e-12,
                                 "plant.k_t": 4.3e-8, "valve.time_constant": 3.5e-3}).actuator
    t = np.arange(5001) * 1e-3
    f = np.geomspace(0.4, 150.0, 20)
    u = 2.0 * np.sum(np.sin(2 * np.pi * f[:, None] * t - np.pi * np.arange(20)[:, None] ** 2 / 20), axis=0) / 20
    response = driven_response(hidden, t, u)
    rng = np.random.default_rng(0)
    log = BenchLog(t, {"u": u, "x_p": response["x_p"] + rng.normal(0, 2e-6, t.size),
                       "P1": response["P1"] + rng.normal(0, 2e4, t.size),
                       "P2": response["P2"] + rng.normal(0, 2e4, t.size)}, "bench")
    identify(design, log, ("beta_e", "k_t"), bootstrap=0)              # compiled before timing
    fit = default_fit(design)
    with _Conditions() as c:
        start = time.perf_counter()
        result = identify(design, log, fit, bootstrap=20, workers=os.cpu_count() or 1)
        seconds = time.perf_counter() - start
    return {"identify_s": seconds, "identify_parameters": list(fit), "identify_simulations": result.evaluations,
            "identify": c.data()}


#: The plant of the identification benchmark: examples/press.toml's over a 4 cm stroke (which its V_t holds
#: as two chambers)...
IDENTIFY_PLANT = {"m": 500.0, "A": 2.5e-3, "P_s": 21e6, "V_t": 1.2e-4, "beta_e": 1e9, "k_t": 4e-8, "C_t": 2e-12,
                  "B": 5e3, "stroke": 0.04}
#: ... as a two-chamber cylinder behind a first-order valve (five parameters by default).
IDENTIFY_ACTUATOR = {"actuator": {"model": "two_chamber"},
                     "valve": {"dynamics": "first_order", "time_constant": 5e-3}}


def _tune() -> dict:
    from pathlib import Path

    from ehss_design.model.schema import read_toml, write_toml

    source, valve = (Path(__file__).resolve().parents[2] / name for name in (TUNE_DESIGN, TUNE_VALVE_DESIGN))
    for name, path in ((TUNE_DESIGN, source), (TUNE_VALVE_DESIGN, valve)):
        if not path.exists():
            raise RuntimeError(f"{name} is not in this installation")
    with tempfile.TemporaryDirectory(prefix="ehss-bench-tune-") as root:
        env = _fresh_environment(os.path.join(root, "cache"))
        changed = read_toml(source)
        changed["requirements"][TUNE_CHANGE[0]] = TUNE_CHANGE[1]
        other = os.path.join(root, "changed.toml")
        write_toml(other, changed)
        command = [sys.executable, "-m", "ehss_design", "tune", "--workers", "2", "--quiet", "--json", "--design"]
        with _Conditions() as c:
            first = _timed(command + [str(source)], env=env)
            second = _timed(command + [other], env=env)
            with_valve = _timed(command + [str(valve)], env=_fresh_environment(os.path.join(root, "valve-cache")))
    return {"tune_s": first, "tune_changed_s": second, "tune_changed_fraction": second / first,
            "tune_valve_s": with_valve, "tune": c.data()}


#: Benchmark groups in the order they run.
GROUPS = ("cli", "compile", "engine", "actuator", "python_control", "monte_carlo", "report", "identify", "app",
          "tune")


@dataclasses.dataclass(frozen=True)
class BenchReport(Result):
    """The measured keys, the targets with met or missed, what was skipped, and the machine.

    Attributes
    ----------
    results : dict
        Every measured key (plus per-group ``load_average`` and ``cpu_count``).
    targets : dict
        Key -> ``{"target": "<= 10 ms", "value": ..., "met": bool}`` for the measured keys of :data:`TARGETS`.
    skipped : dict
        Group -> why it did not run.
    machine : dict
        CPU count, Python, numba and python-control versions.
    """

    results: dict
    targets: dict
    skipped: dict
    machine: dict

    def to_dict(self) -> dict:
        """JSON-safe dictionary of every measurement and target."""
        from ehss_design.results import jsonable

        flat = {k: v for k, v in self.results.items() if not k.startswith("_")}
        return {**jsonable(flat), "targets": jsonable(self.targets), "skipped": self.skipped,
                "machine": jsonable(self.machine)}


def run_benchmarks(groups=None, *, repeat: int = 9) -> BenchReport:
    """Run the benchmark ``groups`` (default all of :data:`GROUPS`) in this process and its children."""
    groups = list(GROUPS if groups is None else groups)
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        raise InputError("--only", ", ".join(unknown), f"must be among {', '.join(GROUPS)}")
    if isinstance(repeat, bool) or not isinstance(repeat, int) or not 1 <= repeat <= 1000:
        raise InputError("--repeat", repeat, "must be an integer in 1..1000")
    results, skipped = {}, {}
    for group in GROUPS:
        if group not in groups:
            continue
        try:
            if group == "cli":
                found = _cli(min(repeat, 5))
            elif group == "compile":
                found = _compile()
            elif group == "engine":
                found = _engine(repeat, results)
            elif group == "actuator":
                found = _actuator(repeat)
            elif group == "python_control":
                found = _python_control(results)
            elif group == "monte_carlo":
                found = _monte_carlo(results)
            elif group == "identify":
                found = _identify()
            elif group == "report":
                found = _report()
            else:
                found = _app() if group == "app" else _tune()
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            skipped[group] = str(exc)
            continue
        results.update(found)
    targets = {}
    for key, (op, limit, unit) in TARGETS.items():
        value = results.get(key)
        if value is None:
            continue
        met = value <= limit if op == "<=" else value >= limit
        targets[key] = {"target": f"{op} {limit:g} {unit}".strip(), "value": value, "met": bool(met)}
    import numba

    import control

    machine = {"cpu_count": os.cpu_count(), "python": sys.version.split()[0], "numba": numba.__version__,
               "python_control": control.__version__}
    return BenchReport(results, targets, skipped, machine)
