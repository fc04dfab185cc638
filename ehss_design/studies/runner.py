"""Running a sweep: per-point quantities, then the runs in chunks through the batch engine.

:func:`run_sweep` evaluates a :class:`~ehss_design.studies.spec.SweepSpec`:

1. the per-point quantities (:func:`~ehss_design.studies.quantities.point_quantities`),
   once per controller and point, stored in ``points.json``;
2. the runs, in chunks of ``chunk_size``: each chunk is one
   :func:`~ehss_design.simulation.engine.simulate_batch` call (every core, or one
   thread inside a Dask worker, where Dask supplies the parallelism). Each
   finished row is appended to the journal at once, so an interrupted sweep
   keeps what it finished and ``resume=True`` continues where it stopped.
   A resumed sweep reuses the stored per-point quantities as they are (also
   those listed as unavailable), so every row of a point carries the same values.

Failures never stop a sweep: a diverging run is a row with ``status =
"diverged"`` and its ``failure_time``; a drawn plant outside the parameters'
ranges (a normal draw can make ``C_t`` negative) one with ``"invalid_plant"``
and the parameter; an evaluation that raises one with ``"error"`` and the
exception's type and text (a chunk that raises is evaluated again run by run,
so only the culprit fails).

Measurement noise
-----------------
With noise in ``[simulation]``, the noise of draw ``j`` is seeded by
``SeedSequence([simulation seed, uncertainty seed], spawn_key=(j,))`` and each
noisy run is a batch of its own, so the noise depends on neither chunking nor
backend, and is the same for every controller and point (common random numbers).
"""

import contextlib
import math
import time

import numpy as np

from ehss_design.errors import InputError
from ehss_design.model.schema import atomic_write_text
from ehss_design.results import json_text, jsonable
from ehss_design.studies import journal as files
from ehss_design.studies.dask_backend import backend_name, dask_client, inside_worker, map_unordered
from ehss_design.studies.progress import Progress
from ehss_design.studies.quantities import PointQuantities, point_quantities
from ehss_design.studies.spec import SweepSpec, point_key
from ehss_design.studies.summary import FLAGS, METRICS, STATUSES, SweepResult, summarize
from ehss_design.threads import on_one_blas_thread

__all__ = ["evaluate_engine", "run_sweep", "noise_seed", "POINT_WRITE_INTERVAL"]

#: Least time between two rewrites of ``points.json`` while per-point quantities arrive [s].
POINT_WRITE_INTERVAL = 1.0


def noise_seed(simulation_seed: int, uncertainty_seed: int, draw: int) -> int:
    """The measurement-noise seed of draw ``draw`` (a 63-bit integer, see the module docstring)."""
    state = np.random.SeedSequence([int(simulation_seed), int(uncertainty_seed)],
                                   spawn_key=(int(draw),)).generate_state(2, np.uint32)
    return ((int(state[0]) << 32) | int(state[1])) & ((1 << 63) - 1)


def _finite_or_none(value: float):
    value = float(value)
    return None if math.isnan(value) else value


def _engine_row(batch, j: int) -> dict:
    flags = {name: bool(getattr(batch, name)[j]) for name in FLAGS}
    if batch.failed[j]:
        return {"status": "diverged", "failure_time": float(batch.failure_time[j]), "valid": None, **flags}
    row = {"status": "ok"}
    row.update({name: _finite_or_none(getattr(batch, name)[j]) for name in METRICS})
    row.update(flags)
    row["valid"] = not (flags["pressure_limit_reached"] or flags["stroke_exceeded"])
    return row


def _invalid_parameter(exc: InputError, drawn: dict):
    name = str(exc.field).rsplit(".", 1)[-1]
    return name if name in drawn else str(exc.field)


def evaluate_engine(tasks, spec: SweepSpec) -> list:
    """Evaluate tasks with the batch engine (the default evaluator of :func:`run_sweep`).

    Every run uses its point's gains and the drawn true plant; the controller
    knows the design's plant (``nominal``).

    Returns
    -------
    list of dict
        One row per task: ``status``, the :data:`~ehss_design.studies.summary.METRICS`
        and :data:`~ehss_design.studies.summary.FLAGS`, ``valid`` (neither the
        pressure limit ``|P_L| >= P_s`` nor the stroke was reached);
        ``failure_time`` for a diverged run; ``invalid_parameter`` for an
        invalid drawn plant.
    """
    from ehss_design.simulation.engine import BatchRun, simulate_batch

    if not spec.design.actuator.is_paper:
        return _evaluate_on_actuator(tasks, spec)
    options = spec.engine_options()
    scenario = spec.scenario_object
    nominal = spec.design.plant
    threads = 1 if inside_worker() else None
    rows = [None] * len(tasks)
    runnable = []
    for i, task in enumerate(tasks):
        try:
            plant = nominal.replace(**task.plant)
        except InputError as exc:
            rows[i] = {"status": "invalid_plant", "invalid_parameter": _invalid_parameter(exc, task.plant)}
            continue
        gains = spec.point(task.controller, task.point).gains
        runnable.append((i, BatchRun(task.controller, gains, plant, nominal)))
    noisy = any(v > 0 for v in options.noise_std)
    groups = [[item] for item in runnable] if noisy else ([runnable] if runnable else [])
    for group in groups:
        opts = options
        if noisy:
            opts = options.replace(seed=noise_seed(options.seed, spec.uncertainty.seed, tasks[group[0][0]].draw))
        batch = simulate_batch(scenario, [run for _, run in group], options=opts, threads=threads)
        for j, (i, _) in enumerate(group):
            rows[i] = _engine_row(batch, j)
    return rows


def _simulation_row(run) -> dict:
    """A row of :func:`evaluate_engine` from one :class:`~ehss_design.simulation.simulate.SimulationResult`."""
    m, e, est = run.metrics, run.effort, run.estimation
    values = {"mae": m.mae, "rmse_eq47": m.rmse_eq47, "rmse": m.rmse, "itae_eq48": m.itae_eq48, "itae": m.itae,
              "max_abs_error": m.max_abs_error, "control_rms": e.control_rms, "control_peak": e.control_peak,
              "estimation_rms": est.rms_error if est is not None else None,
              "estimation_max": est.max_abs_error if est is not None else None}
    row = {"status": "ok", **{name: _finite_or_none(values[name]) if values[name] is not None else None
                              for name in METRICS}}
    row.update({name: bool(run.validity[name]) for name in FLAGS})
    row["valid"] = not (row["pressure_limit_reached"] or row["stroke_exceeded"])
    return row


def _evaluate_on_actuator(tasks, spec) -> list:
    """:func:`evaluate_engine` for a design with an ``[actuator]``: each run on that model, one at a time.

    The drawn plant is the design's ``[true_plant]`` (the actuator model takes its ``[plant]``-derived
    parameters from it); the controller keeps the design's nominal model.
    """
    from ehss_design.simulation.engine import SimulationDiverged
    from ehss_design.simulation.runs import simulate

    options = spec.engine_options()
    rows = []
    for task in tasks:
        try:
            design = spec.design.with_values({f"true_plant.{k}": v for k, v in task.plant.items()})
            design.actuator
        except InputError as exc:
            rows.append({"status": "invalid_plant", "invalid_parameter": _invalid_parameter(exc, task.plant)})
            continue
        gains = spec.point(task.controller, task.point).gains
        opts = options
        if any(v > 0 for v in options.noise_std):
            opts = options.replace(seed=noise_seed(options.seed, spec.uncertainty.seed, task.draw))
        try:
            run = simulate(design, task.controller, spec.scenario_object, options=opts, gains=gains)
        except SimulationDiverged as exc:
            rows.append({"status": "diverged", "failure_time": float(exc.time), "valid": None,
                         **{name: None for name in FLAGS}})
            continue
        rows.append(_simulation_row(run))
    return rows


def _error_row(exc: BaseException) -> dict:
    return {"status": "error", "error_type": type(exc).__name__, "error_message": str(exc)}


def _raw_rows(tasks, spec, evaluate) -> list:
    try:
        rows = list(evaluate(tasks, spec))
        if len(rows) != len(tasks):
            raise RuntimeError(f"the evaluator returned {len(rows)} rows for {len(tasks)} runs")
        return rows
    except Exception as exc:  # recorded, never stops the sweep; a chunk is retried run by run
        if len(tasks) == 1:
            return [_error_row(exc)]
        return [_raw_rows([task], spec, evaluate)[0] for task in tasks]


def _clean(value):
    if isinstance(value, (float, np.floating)):
        return None if math.isnan(value) else float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def run_chunk(tasks, spec: SweepSpec, evaluate=None) -> list:
    """Evaluate a chunk of tasks and return their rows with the run's identification (a Dask task)."""
    out = []
    for task, raw in zip(tasks, _raw_rows(list(tasks), spec, evaluate or evaluate_engine)):
        row = {k: _clean(v) for k, v in dict(raw or {}).items()}
        row.setdefault("status", "ok")
        if row["status"] not in STATUSES:
            row = {"status": "error", "error_type": "InvalidStatus", "error_message": str(row["status"])}
        row.setdefault("valid", None)
        ident = {"index": task.index, "key": task.key, "controller": task.controller, "point": task.point,
                 "draw": task.draw, "grid": dict(task.grid), "plant": dict(task.plant)}
        out.append({**ident, **{k: v for k, v in row.items() if k not in ident}})   # the run's identity wins
    return out


def point_job(key: str, spec: SweepSpec, quantities=None) -> PointQuantities:
    """The per-point quantities of point ``key`` (``"controller:point"``; a Dask task)."""
    controller, index = key.rsplit(":", 1)
    point = spec.point(controller, int(index))
    try:
        result = (quantities or point_quantities)(point, spec)
    except Exception as exc:  # recorded for the point, never stops the sweep
        return PointQuantities({}, {"quantities": {"type": type(exc).__name__, "message": str(exc)}})
    if isinstance(result, PointQuantities):
        return result
    return PointQuantities({k: _clean(v) for k, v in dict(result or {}).items()})


def _point_fields(quantities: PointQuantities) -> dict:
    out = dict(quantities.values)
    if quantities.errors:
        out["point_errors"] = sorted(quantities.errors)
    return out


def _progress(progress, quiet, total, initial, label, unit):
    if callable(progress):
        return Progress(total, initial=initial, label=label, quiet=True, callback=progress, unit=unit)
    return Progress(total, initial=initial, label=label, quiet=quiet or not progress, unit=unit)


@on_one_blas_thread
def run_sweep(spec: SweepSpec, directory=None, *, resume: bool = False, overwrite: bool = False, dask=None,
              progress=True, quiet: bool = False, evaluate=None, quantities=None, stop_after: int = None
              ) -> SweepResult:
    """Run (or resume) a sweep, writing its directory as runs finish.

    Parameters
    ----------
    spec : SweepSpec
    directory : path-like, optional
        The output directory (see :mod:`ehss_design.studies.journal` for its
        files). It is checked (:func:`~ehss_design.studies.journal.check_output_directory`)
        and locked (:class:`~ehss_design.studies.journal.SweepLock`) before
        anything runs. Without one nothing is written.
    resume : bool
        Continue the sweep in ``directory``: it must hold the same sweep (same
        identity; ``chunk_size`` may differ); finished runs and computed
        per-point quantities are kept, duplicate journal lines count once.
    overwrite : bool
        Replace the sweep in ``directory`` (otherwise an existing sweep is an
        error). Not together with ``resume``.
    dask : None, str or distributed.Client
        ``None``: in this process. ``"local"`` or ``"tcp://HOST:PORT"``: see
        :func:`~ehss_design.studies.dask_backend.connect_dask` (the client is
        closed at the end); a ``Client`` is used as given.
    progress : bool or callable
        ``True``: tqdm bars on stderr when it is a terminal; ``False``: none; a
        callable ``progress(label, done, total, failed)`` is called instead.
    quiet : bool
        No bars.
    evaluate : callable, optional
        ``evaluate(tasks, spec) -> list of dict`` rows (default
        :func:`evaluate_engine`); on Dask it must be importable by the workers.
    quantities : callable, optional
        ``quantities(point, spec) -> PointQuantities or dict`` (default
        :func:`~ehss_design.studies.quantities.point_quantities`).
    stop_after : int, optional
        Stop as if interrupted once this many new runs have finished (tests, time boxes).

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        For ``resume`` with ``overwrite`` or without a directory, an unusable or
        locked directory, a directory holding a different sweep -- before any run.
    KeyboardInterrupt
        Passed on after the finished runs are written and the lock is released.

    Examples
    --------
    >>> from ehss_design.design import Design
    >>> spec = SweepSpec.from_design(Design.paper(), bandwidth="300:600:2", duration=0.05, margins=False,
    ...                              uncertainty={"m": "uniform:10%"}, draws=2)
    >>> result = run_sweep(spec, quiet=True)
    >>> len(result.rows), result.complete
    (4, True)
    """
    start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        raise InputError("spec", type(spec).__name__, "must be a SweepSpec")
    if resume and overwrite:
        raise InputError("resume", True, "cannot be combined with overwrite (resume continues the sweep in "
                                         "the directory, overwrite discards it)")
    if resume and directory is None:
        raise InputError("resume", True, "needs an output directory")
    tasks = spec.tasks()
    settings = dict(spec.settings(), backend=backend_name(dask))
    written = {}
    if directory is not None:
        directory = files.check_output_directory(directory)
    lock = files.SweepLock(directory) if directory is not None else contextlib.nullcontext()
    with lock:
        rows, stored = [], {}
        if directory is not None:
            rows, stored = files.prepare_directory(directory, spec, resume=resume, overwrite=overwrite,
                                                   settings=settings)
            written.update({"spec": str(directory / files.SPEC_TOML),
                            "settings": str(directory / files.SETTINGS_JSON),
                            "points": str(directory / files.POINTS_JSON),
                            "runs_jsonl": str(directory / files.RUNS_JSONL)})
        known = {p.key for p in spec.points()}
        computed = {k: v for k, v in stored.items() if k in known}
        journal = None
        try:
            with dask_client(dask) as client:
                _compute_points(spec, directory, computed, client, quantities, progress, quiet)
                if directory is not None:
                    journal = files.Journal(directory / files.RUNS_JSONL, rows)
                finished = {r["key"] for r in rows}
                todo = [t for t in tasks if t.key not in finished]
                size = spec.chunk_size
                chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
                new = 0
                with _progress(progress, quiet, len(tasks), len(rows), "runs", "run") as bar, \
                        contextlib.closing(map_unordered(client, run_chunk, chunks, range(len(chunks)), spec=spec,
                                                         evaluate=evaluate)) as results:
                    for _, out in results:
                        lines = []
                        for row in out:
                            extra = _point_fields(computed[point_key(row["controller"], row["point"])])
                            row.update({k: v for k, v in extra.items() if k not in row})
                            line = files.encode_row(row)
                            lines.append(line)
                            rows.append(files.decode_row(line))
                        if journal is not None:
                            journal.append(lines)
                        bar.update(len(out), sum(r["status"] != "ok" for r in out))
                        new += len(out)
                        if stop_after is not None and new >= stop_after:
                            break
        finally:
            if journal is not None:
                journal.close()
            rows.sort(key=lambda r: r["index"])
            if directory is not None:
                written.update(files.write_tables(directory, spec, rows) if len(rows) == len(tasks) else
                               {"runs_csv": _write_csv(directory, spec, rows)})
        complete = len(rows) == len(tasks)
        unavailable = sorted({name for q in computed.values() for name in q.unavailable})
        settings["unavailable_quantities"] = unavailable
        if directory is not None and complete:
            written["summary"] = str(directory / files.SUMMARY_JSON)
        result = SweepResult(settings, rows, summarize(rows), complete, len(tasks),
                             None if directory is None else str(directory), written,
                             time.perf_counter() - start)
        if directory is not None and complete:
            _write_summary(directory / files.SUMMARY_JSON, result)
    return result


def _write_csv(directory, spec, rows) -> str:
    path = directory / files.RUNS_CSV
    atomic_write_text(path, files.csv_text(rows, files.csv_columns(spec)))
    return str(path)


def _write_summary(path, result: SweepResult) -> None:
    data = jsonable(result.to_dict())
    data.pop("runs")
    atomic_write_text(path, json_text(data, indent=1) + "\n")


def _compute_points(spec, directory, computed: dict, client, quantities, progress, quiet) -> None:
    points = spec.points()
    missing = [p.key for p in points if p.key not in computed]
    path = None if directory is None else directory / files.POINTS_JSON
    if path is not None:
        files.write_points(path, spec, computed)
    if not missing:
        return
    last = time.monotonic()
    with _progress(progress, quiet, len(points), len(points) - len(missing), "points", "point") as bar, \
            contextlib.closing(map_unordered(client, point_job, missing, missing, spec=spec,
                                             quantities=quantities)) as results:
        try:
            for key, value in results:
                computed[key] = value
                bar.update(1, 1 if value.errors else 0)
                if path is not None and time.monotonic() - last >= POINT_WRITE_INTERVAL:
                    files.write_points(path, spec, computed)
                    last = time.monotonic()
        finally:
            if path is not None:
                files.write_points(path, spec, computed)
