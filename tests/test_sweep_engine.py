"""Sweeps end to end through the real batch engine (small N, short durations)."""

import json
import math

import numpy as np
import pytest

from ehss_design.design import Design
from ehss_design.errors import InputError
from ehss_design.simulation import engine
from ehss_design.studies import sweep as sw

DURATION = 0.3


def small_spec(design=None, **kw):
    base = dict(controllers=["cfo", "eso", "pid"], bandwidth=[300.0, 450.0], duration=DURATION,
                uncertainty={"m": "uniform:20%", "beta_e": "normal:10%", "C_t": "uniform:50%"}, seed=11, draws=3,
                chunk_size=5, margins=False)
    base.update(kw)
    return sw.SweepSpec.from_design(design or Design.paper(), **base)


def canonical(rows):
    return json.dumps([sw.jsonable(r) for r in rows], sort_keys=True)


def direct_run(spec, row, **options):
    """An independent single engine run of a row's point and drawn plant (the controller knows the design's)."""
    plant = spec.design.plant.replace(**row["plant"])
    gains = spec.point(row["controller"], row["point"]).gains
    return engine.run(spec.scenario_object, row["controller"], gains, plant, nominal=spec.design.plant,
                      options=spec.engine_options().replace(**options))


def error(run):
    return run.column("x1") - run.reference[0]


@pytest.fixture(scope="module")
def local_result(tmp_path_factory):
    directory = tmp_path_factory.mktemp("sweep") / "local"
    return sw.run_sweep(small_spec(), directory, quiet=True)


def test_rows_are_the_runs_they_claim_to_be(local_result):
    spec = small_spec()
    assert local_result.total == (2 + 2 + 1) * 3
    rows = [r for r in local_result.rows if r["draw"] == 2]
    assert {r["controller"] for r in rows} == {"cfo", "eso", "pid"}
    for row in rows:
        run = direct_run(spec, row)
        e = error(run)
        # eq (46): mean |e| over the samples t_k = k T_s, k = 1..N
        assert row["mae"] == pytest.approx(np.mean(np.abs(e[1:])), rel=1e-9)
        assert row["max_abs_error"] == pytest.approx(np.max(np.abs(e)), rel=1e-9)
        assert row["control_peak"] == pytest.approx(np.max(np.abs(run.column("u"))), rel=1e-9)
        validity = run.validity()
        assert row["valid"] is (not (validity["pressure_limit_reached"] or validity["stroke_exceeded"]))
        assert row["saturated"] is validity["saturated"]
    # the draw changes the plant, so the runs differ (the controllers do not know it)
    cfo = [r["mae"] for r in local_result.rows if r["controller"] == "cfo" and r["point"] == 0]
    assert len(set(cfo)) == len(cfo)
    assert all(r["estimation_rms"] is None for r in local_result.rows if r["controller"] == "pid")
    assert all(r["estimation_rms"] > 0 for r in local_result.rows if r["controller"] != "pid")


def test_noise_gain_per_point_when_the_analysis_is_there(local_result):
    pytest.importorskip("ehss_design.analysis.tracking", exc_type=ImportError)
    for controller in ("cfo", "eso"):
        gains = [g.statistics["estimate_noise_gain"]["mean"] for g in local_result.summary
                 if g.controller == controller]
        assert gains[1] > gains[0]   # a wider bandwidth amplifies the position-sensor noise more


def test_local_and_dask_in_process_client_identical_with_the_engine(local_result, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = sw.run_sweep(small_spec(), tmp_path / "dask", quiet=True, dask=client)
    assert canonical(on_dask.rows) == canonical(local_result.rows)


@pytest.mark.slow
def test_dask_local_cluster_of_processes_is_identical_to_local(local_result, tmp_path):
    pytest.importorskip("dask.distributed")
    on_dask = sw.run_sweep(small_spec(), tmp_path / "dask", quiet=True, dask="local")
    assert on_dask.settings["backend"] == "dask local"
    assert canonical(on_dask.rows) == canonical(local_result.rows)
    assert (tmp_path / "dask" / "runs.csv").read_text() == (
        __import__("pathlib").Path(local_result.directory) / "runs.csv").read_text()


def test_interrupted_engine_sweep_resumes_to_the_same_result(local_result, tmp_path):
    partial = sw.run_sweep(small_spec(), tmp_path / "s", quiet=True, stop_after=6)
    assert not partial.complete
    resumed = sw.run_sweep(small_spec(), tmp_path / "s", quiet=True, resume=True)
    assert resumed.complete and canonical(resumed.rows) == canonical(local_result.rows)


def test_a_diverging_run_is_recorded_not_raised():
    spec = sw.SweepSpec.from_design(Design.paper(), controllers=["pid"], gains={"kp": [550.0, 1e7]}, duration=0.05,
                                    chunk_size=10, margins=False)
    result = sw.run_sweep(spec, quiet=True)
    ok, bad = result.rows
    assert ok["status"] == "ok" and math.isfinite(ok["mae"])
    assert bad["status"] == "diverged" and 0 < bad["failure_time"] <= 0.05 and "mae" not in bad
    assert result.summary[1].fraction_unstable == 1.0


def test_measurement_noise_does_not_depend_on_chunking():
    noisy = Design.paper().with_values({"simulation.noise_std": [1e-7, 1e-5, 1e-3]})
    kw = dict(controllers=["cfo"], bandwidth=[450.0], duration=0.05)
    a = sw.run_sweep(small_spec(noisy, chunk_size=1, **kw), quiet=True)
    b = sw.run_sweep(small_spec(noisy, chunk_size=3, **kw), quiet=True)
    assert canonical(a.rows) == canonical(b.rows)
    quiet = sw.run_sweep(small_spec(**kw), quiet=True)
    assert [r["mae"] for r in a.rows] != [r["mae"] for r in quiet.rows]
    assert len({r["mae"] for r in a.rows}) == len(a.rows)


def test_unknown_or_bad_simulation_options_fail_before_any_run():
    with pytest.raises(InputError, match="simulation.stepsize"):
        small_spec(Design.from_dict({"simulation": {"stepsize": 1e-5}}))
    with pytest.raises(InputError, match="output_period"):
        small_spec(Design.paper().with_values({"simulation.output_period": 3e-4, "simulation.step": 2e-4}))


def test_gain_grid_reaches_the_engine():
    spec = sw.SweepSpec.from_design(Design.paper(), controllers=["cfo"], gains={"k3": [100.0, 400.0]}, duration=0.1,
                                    margins=False)
    rows = sw.run_sweep(spec, quiet=True).rows
    assert [r["grid"]["bsmc.k3"] for r in rows] == [100.0, 400.0]
    for row in rows:
        design = Design.paper().with_values({"bsmc.k3": row["grid"]["bsmc.k3"]})
        run = engine.run(2, "cfo", design.gains("cfo"), design.plant, options=engine.EngineOptions(duration=0.1))
        assert row["mae"] == pytest.approx(np.mean(np.abs(error(run)[1:])), rel=1e-9)
    assert rows[0]["mae"] != rows[1]["mae"]


def test_stability_margins_per_point_come_from_the_closed_loop_analysis(tmp_path):
    closed_loop = pytest.importorskip("ehss_design.analysis.closed_loop", exc_type=ImportError)
    spec = sw.SweepSpec.from_design(Design.paper(), controllers=["eso"], duration=0.05, margins=True,
                                    uncertainty={"m": "uniform:5%"}, seed=2, draws=2)
    result = sw.run_sweep(spec, tmp_path / "s", quiet=True)
    direct = closed_loop.analyze_closed_loop(Design.paper(), "eso", sampling=False)
    for row in result.rows:
        assert row["stability_margin"] == direct.margins.disk_margin
        assert row["phase_margin_deg"] == direct.margins.phase_margin_deg
        assert row["linear_stable"] is direct.stable


def test_monte_carlo_timing_numbers_are_consistent():
    timing = sw.monte_carlo_timing(Design.paper(), runs=4, duration=0.1)
    assert timing.runs == 4 and timing.failed == 0 and timing.controller == Design.paper().controller
    assert timing.per_run_ms == pytest.approx(1e3 * timing.wall_s / 4)
    assert timing.per_runs_s(1000) == pytest.approx(timing.wall_s * 250)
    assert timing.duration_s == 0.1 and set(timing.uncertainty["distributions"]) == set(sw.BENCH_UNCERTAINTY)
    assert timing.wall_s > 0 and timing.cpu_s > 0 and timing.threads >= 1
    assert all(isinstance(v, (int, float, str, dict)) for v in timing.to_dict().values())


def test_user_scenario_from_the_design_file(tmp_path):
    config = tmp_path / "design.toml"
    config.write_text('[design]\nextends = "paper"\n[scenario.sine]\nx_d = "0.01*sin(2*pi*t)"\nf_d = "500"\n'
                      '[sweep]\ncontrollers = ["cfo"]\nduration = 0.05\nmargins = false\n')
    design = Design.load(config)
    spec = sw.SweepSpec.from_design(design)
    assert spec.scenario == "sine" and spec.settings()["scenario"]["x_d"] == "0.01*sin(2*pi*t)"
    (row,) = sw.run_sweep(spec, quiet=True).rows
    run = engine.run(design.scenario("sine"), "cfo", design.gains("cfo"), design.plant,
                     options=engine.EngineOptions(duration=0.05))
    assert row["mae"] == pytest.approx(np.mean(np.abs(error(run)[1:])), rel=1e-9)
    config.write_text('[scenario.bad]\nx_d = "sin(("\n')
    with pytest.raises(InputError):
        sw.SweepSpec.from_design(Design.load(config))


def test_simulation_options_reach_the_engine():
    design = Design.paper().with_values({"simulation.u_max": 0.5})
    spec = sw.SweepSpec.from_design(design, duration=0.05, margins=False)
    (row,) = sw.run_sweep(spec, quiet=True).rows
    run = engine.run(2, "cfo", design.gains("cfo"), design.plant,
                     options=engine.EngineOptions(duration=0.05, u_max=0.5))
    assert row["saturated"] is run.validity()["saturated"] is True
    assert row["control_peak"] == pytest.approx(0.5)


def test_a_non_positive_drawn_parameter_is_an_invalid_plant():
    spec = sw.SweepSpec.from_design(Design.paper(), duration=0.02, margins=False, uncertainty={"C_t": "normal:150%"},
                                    seed=0, draws=12)
    result = sw.run_sweep(spec, quiet=True)
    bad = [r for r in result.rows if r["plant"]["C_t"] <= 0]
    good = [r for r in result.rows if r["plant"]["C_t"] > 0]
    assert bad and good  # with sd = 1.5 x nominal, P(C_t <= 0) = 25 %
    assert all(r["status"] == "invalid_plant" and r["invalid_parameter"] == "C_t" for r in bad)
    assert all(r["status"] == "ok" for r in good)
    group = result.summary[0]
    assert group.fraction_failed == len(bad) / 12 and group.invalid_plants == len(bad)
