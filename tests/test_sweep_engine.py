"""Sweeps end to end through the real batch engine (small N, short durations)."""

import json
import math

import numpy as np
import pytest

from ehss_design.studies import sweep as sw
from ehss_design.cli import main
from ehss_design.model.parameters import BSMCGains, PlantParameters

from ehss_design.simulation import engine

DURATION = 0.3


def small_spec(**kw):
    base = dict(controllers=("cfo", "eso", "pid"), bandwidths=(300.0, 450.0), duration=DURATION,
                uncertainty=sw.Uncertainty.from_table({"seed": 11, "draws": 3, "m": "uniform:20%",
                                                       "beta_e": "normal:10%", "C_t": "uniform:50%"}),
                chunk_size=5, margins=False)
    base.update(kw)
    return sw.SweepSpec(**base)


def canonical(rows):
    return json.dumps([sw.jsonable(r) for r in rows], sort_keys=True)


@pytest.fixture(scope="module")
def local_result(tmp_path_factory):
    directory = tmp_path_factory.mktemp("sweep") / "local"
    return sw.run_sweep(small_spec(), directory, progress=False)


def test_rows_are_the_runs_they_claim_to_be(local_result):
    """Each row equals an independent single engine run of its recorded plant and gains,
    with the controller knowing only the nominal plant."""
    nominal = PlantParameters()
    rows = [r for r in local_result.rows if r["draw"] == 2]
    assert {r["controller"] for r in rows} == {"cfo", "eso", "pid"}
    options = engine.EngineOptions(duration=DURATION)
    for row in rows:
        plant = nominal.replace(**row["plant"])
        run = engine.run(2, row["controller"], plant, bandwidth=row["grid"].get("bandwidth", 450.0),
                         nominal=nominal, options=options)
        e = run.column("x1") - run.reference[0]
        # eq (46): mean |e| over the samples t_k = k T_s, k = 1..N
        assert row["mae"] == pytest.approx(np.mean(np.abs(e[1:])), rel=1e-9)
        assert row["max_abs_error"] == pytest.approx(np.max(np.abs(e)), rel=1e-9)
        assert row["control_max"] == pytest.approx(np.max(np.abs(run.column("u"))), rel=1e-9)
        assert row["valid"] is (not run.validity()["pressure_limit_reached"])
    # the draw changes the plant, so the runs differ (the controllers do not know it)
    cfo = [r["mae"] for r in local_result.rows if r["controller"] == "cfo" and r["point"] == 0]
    assert len(set(cfo)) == len(cfo)


def test_noise_gain_per_point_and_no_estimate_for_pid(local_result):
    from ehss_design.design.observers import design_gains
    from ehss_design.analysis.tracking import noise_analysis

    for row in local_result.rows:
        if row["controller"] == "pid":
            assert row["estimation_rms"] is None and "noise_gain" not in row
            continue
        gains = design_gains(row["controller"], row["grid"]["bandwidth"])
        assert row["noise_gain"] == noise_analysis(gains)["x1"].peak_gain
    # the trade-off: a wider bandwidth amplifies the position-sensor noise more
    for controller in ("cfo", "eso"):
        gains = [g.statistics["noise_gain"]["mean"] for g in local_result.summary if g.controller == controller]
        assert gains[1] > gains[0]


def test_local_and_local_cluster_identical_with_the_engine(local_result, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = sw.run_sweep(small_spec(), tmp_path / "dask", progress=False, dask=client)
    assert canonical(on_dask.rows) == canonical(local_result.rows)


def test_interrupted_engine_sweep_resumes_to_the_same_result(local_result, tmp_path):
    partial = sw.run_sweep(small_spec(), tmp_path / "s", progress=False, stop_after=6)
    assert not partial.complete
    resumed = sw.run_sweep(small_spec(), tmp_path / "s", progress=False, resume=True)
    assert resumed.complete and canonical(resumed.rows) == canonical(local_result.rows)


def test_a_diverging_run_is_recorded_not_raised():
    spec = sw.SweepSpec(controllers=("pid",), gain_grid={"kp": (550.0, 1e7)}, duration=0.05, chunk_size=10,
                        margins=False)
    result = sw.run_sweep(spec, progress=False)
    ok, bad = result.rows
    assert ok["status"] == "ok" and math.isfinite(ok["mae"])
    assert bad["status"] == "diverged" and "pid run diverged at t = " in bad["reason"]
    assert result.summary[1].fraction_unstable == 1.0


def test_measurement_noise_does_not_depend_on_chunking():
    noisy = dict(simulation={"noise_std": (1e-7, 1e-5, 1e-3)}, controllers=("cfo",), bandwidths=(450.0,),
                 duration=0.05)
    a = sw.run_sweep(small_spec(chunk_size=1, **noisy), progress=False)
    b = sw.run_sweep(small_spec(chunk_size=3, **noisy), progress=False)
    assert canonical(a.rows) == canonical(b.rows)
    quiet = sw.run_sweep(small_spec(**dict(noisy, simulation={})), progress=False)
    assert [r["mae"] for r in a.rows] != [r["mae"] for r in quiet.rows]


def test_unknown_simulation_option_is_an_input_error():
    with pytest.raises(sw.InputError, match="simulation.stepsize"):
        sw.engine_options(small_spec(simulation={"stepsize": 1e-5}))


def test_gain_grid_reaches_the_engine():
    spec = sw.SweepSpec(controllers=("cfo",), gain_grid={"k3": (100.0, 400.0)}, duration=0.1, margins=False)
    rows = sw.run_sweep(spec, progress=False).rows
    options = engine.EngineOptions(duration=0.1)
    for row in rows:
        run = engine.run(2, "cfo", bsmc=BSMCGains(k3=row["grid"]["k3"]), options=options)
        e = run.column("x1") - run.reference[0]
        assert row["mae"] == pytest.approx(np.mean(np.abs(e[1:])), rel=1e-9)


def test_cli_sweep_end_to_end(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["sweep", "--case", "2", "--controller", "cfo,pid", "--bandwidth", "300:450:2",
            "--uncertainty", "m=uniform:10%", "--draws", "2", "--duration", "0.1", "-o", str(out), "--no-margins",
            "--plot", str(tmp_path / "fig"), "--quiet", "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["complete"] and data["total"] == (2 + 1) * 2 and "runs" not in data
    assert {g["controller"] for g in data["summary"]} == {"cfo", "pid"}
    assert (out / "runs.csv").read_text().count("\n") == 1 + 6
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == [
        "sweep_mae.png", "sweep_mae.svg", "sweep_mae_histograms.png", "sweep_mae_histograms.svg"]
    # same command again: refuses; with --resume: nothing left to do, same summary
    assert main(argv) == 2
    capsys.readouterr()
    assert main(argv + ["--resume"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["summary"] == data["summary"]
    assert main(["sweep", "--case", "2", "--controller", "pid", "--duration", "0.05", "--quiet",
                 "--no-margins"]) == 0
    assert "pid" in capsys.readouterr().out


def test_stability_margins_per_point_come_from_the_closed_loop_analysis(tmp_path):
    from ehss_design.analysis import closed_loop
    spec = sw.SweepSpec(controllers=("eso",), bandwidths=(450.0,), duration=0.05, margins=True,
                        uncertainty=sw.Uncertainty.from_table({"seed": 2, "draws": 2, "m": "uniform:5%"}))
    result = sw.run_sweep(spec, tmp_path / "s", progress=False)
    direct = closed_loop.analyze_closed_loop("eso", PlantParameters(), 450.0)
    for row in result.rows:
        assert row["stability_margin"] == direct.margins.disk_margin
        assert row["phase_margin_deg"] == direct.margins.phase_margin_deg
        assert row["linear_stable"] is direct.stable
    # resuming reuses the stored per-point values instead of recomputing them
    stored = json.loads((tmp_path / "s" / "points.json").read_text())
    assert stored["eso:0"]["stability_margin"] == direct.margins.disk_margin


def test_monte_carlo_benchmark_keys_are_consistent():
    keys = sw.monte_carlo_benchmark({"python_control_ms": 5000.0}, runs=4, python_control_runs=0)
    assert keys["monte_carlo_failed_runs"] == 0 and keys["monte_carlo_runs"] == 4
    assert keys["monte_carlo_1000_s"] == pytest.approx(keys["monte_carlo_per_run_ms"])  # 1000 x ms/1e3
    assert keys["monte_carlo_python_control_1000_s_estimated"] == pytest.approx(5000.0)
    assert keys["monte_carlo_speedup"] == pytest.approx(5000.0 / keys["monte_carlo_1000_s"])
    assert "extrapolated" in keys["monte_carlo_speedup_basis"]


def test_user_scenario_from_the_design_file(tmp_path, capsys):
    config = tmp_path / "design.toml"
    config.write_text('[scenario]\nx_d = "0.01*sin(2*pi*t)"\nf_d = "500"\n'
                      '[sweep]\ncontrollers = ["cfo"]\nduration = 0.05\nmargins = false\n')
    assert main(["sweep", "--config", str(config), "--quiet", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["settings"]["case"] is None
    assert data["settings"]["scenario_resolved"]["x_d"] == "0.01*sin(2*pi*t)"
    (row,) = data["runs"]
    run = engine.run({"x_d": "0.01*sin(2*pi*t)", "f_d": "500"}, "cfo", options=engine.EngineOptions(duration=0.05))
    e = run.column("x1") - run.reference[0]
    assert row["mae"] == pytest.approx(np.mean(np.abs(e[1:])), rel=1e-9)
    # a bad expression or engine option stops before any run, one line, exit 2
    config.write_text('[scenario]\nx_d = "sin(("\nf_d = "0"\n')
    assert main(["sweep", "--config", str(config), "--quiet"]) == 2
    config.write_text('[simulation]\nstep = -1\n')
    assert main(["sweep", "--config", str(config), "--quiet"]) == 2
    assert capsys.readouterr().err.count("\n") == 2


def test_cli_simulation_options_reach_the_engine(capsys):
    argv = ["sweep", "--controller", "cfo", "--duration", "0.05", "--no-margins", "--quiet", "--json"]
    assert main(argv + ["--simulation", "u_max=0.5"]) == 0
    (row,) = json.loads(capsys.readouterr().out)["runs"]
    run = engine.run(2, "cfo", options=engine.EngineOptions(duration=0.05, u_max=0.5))
    assert row["saturated"] is run.validity()["saturated"] is True
    assert row["control_max"] == pytest.approx(0.5)
    assert main(argv + ["--simulation", "u_mx=1"]) == 2
    assert "simulation.u_mx" in capsys.readouterr().err


def test_a_non_positive_drawn_parameter_is_a_failed_run():
    spec = sw.SweepSpec(controllers=("cfo",), duration=0.02, margins=False,
                        uncertainty=sw.Uncertainty.from_table({"seed": 0, "draws": 12, "C_t": "normal:150%"}))
    result = sw.run_sweep(spec, progress=False)
    bad = [r for r in result.rows if r["plant"]["C_t"] <= 0]
    good = [r for r in result.rows if r["plant"]["C_t"] > 0]
    assert bad and good  # with sd = 1.5 x nominal, P(C_t <= 0) = 25 %
    assert all(r["status"] == "error" and "invalid drawn plant" in r["reason"] and "C_t" in r["reason"]
               for r in bad)
    assert all(r["status"] == "ok" for r in good)
    assert result.summary[0].fraction_failed == len(bad) / 12
