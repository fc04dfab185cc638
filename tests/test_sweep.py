"""Sweep framework: grids, seeded draws, incremental files, resume, failures, Dask.

These tests use a cheap, closed-form point function in place of the simulation
engine, so every expected value is recomputed here from the row's own inputs.
"""

import csv
import io
import json
import math
import statistics
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ehss_design.studies import sweep as sw
from ehss_design.cli import main
from ehss_design.errors import InputError
from ehss_design.model.parameters import PlantParameters


# ------------------------------------------------------------- cheap evaluator

CALLS = []  # indices the evaluator was asked for (local runs only)


def cheap_mae(controller, bandwidth, m, beta_e):
    """Closed-form stand-in for a run's MAE [m]."""
    w = 50.0 if controller == "pid" else bandwidth
    return 1e-3 * (m / 30.0) ** 2 * (7e8 / beta_e) / w


def cheap_evaluate(tasks, spec):
    rows = []
    for t in tasks:
        CALLS.append(t.index)
        m = t.plant.get("m", spec.plant.m)
        beta_e = t.plant.get("beta_e", spec.plant.beta_e)
        if t.controller == "eso" and t.bandwidth >= 1000 and m > 30.0:
            rows.append({"status": "diverged", "reason": f"{t.controller}: |x| > 1 m at t = 0.5 s"})
            continue
        if t.draw == 3 and t.point == 1:
            raise ValueError(f"boom at {t.index}")
        rows.append({"mae": cheap_mae(t.controller, t.bandwidth, m, beta_e),
                     "noise_gain": t.bandwidth ** 2 if t.controller != "pid" else None,
                     "valid": m < 32.0})
    return rows


def make_spec(**kw):
    base = dict(controllers=("cfo", "eso", "pid"), bandwidths=(200.0, 600.0, 1000.0),
                uncertainty=sw.Uncertainty.from_table({"seed": 7, "draws": 6, "m": "uniform:10%",
                                                       "beta_e": "normal:5%"}),
                chunk_size=4, margins=False)
    base.update(kw)
    return sw.SweepSpec(**base)


def canonical(rows):
    return json.dumps([sw.jsonable(r) for r in rows], sort_keys=True)


# ------------------------------------------------------------------- grids

def test_grid_linspace_form_is_inclusive_count():
    values = sw.parse_grid("100:1500:15")
    assert values == tuple(100.0 + 100.0 * k for k in range(15))


def test_grid_log_form_has_constant_ratio():
    values = np.array(sw.parse_grid("10:1000:5:log"))
    np.testing.assert_allclose(values, [10, 10 ** 1.5, 100, 10 ** 2.5, 1000], rtol=1e-12)


@pytest.mark.parametrize("text,expected", [("450", (450.0,)), ("100, 450,900", (100.0, 450.0, 900.0)),
                                           ([1, 2.5], (1.0, 2.5)), (3, (3.0,)), ("5:5:1", (5.0,))])
def test_grid_other_forms(text, expected):
    assert sw.parse_grid(text) == expected


@pytest.mark.parametrize("text", ["", "1,,2", "a:b:3", "1:2:x", "1:2:0", "1:2:1", "1:2:3:lin", "0:10:3:log",
                                  "nan", "1,1", "inf", None])
def test_grid_rejects_bad_text(text):
    with pytest.raises(InputError) as info:
        sw.parse_grid(text, "--bandwidth")
    assert info.value.field == "--bandwidth"


# ------------------------------------------------------------- distributions

@pytest.mark.parametrize("text,kind,spread,relative", [
    ("uniform:10%", "uniform", 10.0, True), ("uniform:10", "uniform", 10.0, True),
    ("normal:5%", "normal", 5.0, True), ("normal:3.5e7", "normal", 3.5e7, False),
    ({"distribution": "normal", "sd": 2.0}, "normal", 2.0, False),
    ({"distribution": "uniform", "percent": 20}, "uniform", 20.0, True)])
def test_distribution_forms(text, kind, spread, relative):
    dist = sw.parse_distribution("m", text)
    assert (dist.kind, dist.spread, dist.relative) == (kind, spread, relative)
    assert sw.parse_distribution("m", dist.describe()) == dist


@pytest.mark.parametrize("name,text", [("mass", "uniform:10%"), ("m", "gauss:3"), ("m", "uniform:-1%"),
                                       ("m", "uniform:150%"), ("m", "uniform"), ("m", {"sd": 1}),
                                       ("m", {"distribution": "normal", "sd": 1, "percent": 2}),
                                       ("m", "normal:abc")])
def test_distribution_rejects(name, text):
    with pytest.raises(InputError):
        sw.parse_distribution(name, text)


def test_uncertainty_table_errors():
    with pytest.raises(InputError):
        sw.Uncertainty.from_table({"draws": 0, "m": "uniform:5%"})
    with pytest.raises(InputError):
        sw.Uncertainty.from_table({"draws": 2.5, "m": "uniform:5%"})
    with pytest.raises(InputError):
        sw.Uncertainty.from_table({"seed": -1, "m": "uniform:5%"})


def test_draws_equal_spawned_children_in_any_order():
    unc = sw.Uncertainty.from_table({"seed": 42, "draws": 8, "beta_e": "normal:4%", "m": "uniform:10%"})
    nominal = PlantParameters()
    children = np.random.SeedSequence(42).spawn(8)
    forward = [unc.draw(j, nominal) for j in range(8)]
    backward = [unc.draw(j, nominal) for j in reversed(range(8))][::-1]
    assert forward == backward
    for j, child in enumerate(children):
        rng = np.random.default_rng(child)
        # Table 1 order: m before beta_e
        m = 30.0 * (1 + 0.1 * rng.uniform(-1, 1))
        beta_e = 7e8 + 0.04 * 7e8 * rng.standard_normal()
        assert forward[j] == {"m": m, "beta_e": beta_e}


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32), percent=st.floats(0.0, 99.0), index=st.integers(0, 10 ** 6))
def test_uniform_draws_stay_within_bounds(seed, percent, index):
    unc = sw.Uncertainty((sw.Distribution("C_t", "uniform", percent),), draws=1, seed=seed)
    value = unc.draw(index, PlantParameters())["C_t"]
    assert 3e-12 * (1 - percent / 100) * (1 - 1e-12) <= value <= 3e-12 * (1 + percent / 100) * (1 + 1e-12)


def test_draw_statistics_match_the_distributions():
    n = 4000
    unc = sw.Uncertainty.from_table({"seed": 1, "draws": n, "m": "uniform:20%", "B": "normal:400"})
    draws = [unc.draw(j, PlantParameters()) for j in range(n)]
    m = np.array([d["m"] for d in draws])
    b = np.array([d["B"] for d in draws])
    # uniform on [24, 36]: mean 30, sd 12/sqrt(12); normal: mean 4000, sd 400
    assert abs(m.mean() - 30) < 4 * (12 / math.sqrt(12)) / math.sqrt(n)
    assert abs(m.std() - 12 / math.sqrt(12)) < 0.05 * 12 / math.sqrt(12)
    assert m.min() >= 24 and m.max() <= 36
    assert abs(b.mean() - 4000) < 4 * 400 / math.sqrt(n)
    assert abs(b.std() - 400) < 0.05 * 400


# ----------------------------------------------------------------------- spec

def test_task_list_layout():
    spec = make_spec(gain_grid={"k3": "100,200", "kp": "400,550"})
    tasks = spec.tasks()
    # cfo, eso: 3 bandwidths x 2 k3 values; pid: 2 kp values; 6 draws each
    assert len(tasks) == (3 * 2 * 2 + 2) * 6
    assert [t.index for t in tasks] == list(range(len(tasks)))
    pid = [t for t in tasks if t.controller == "pid"]
    assert all(math.isnan(t.bandwidth) and t.observer_gains == {} for t in pid)
    assert {t.gains["kp"] for t in pid} == {400.0, 550.0}
    cfo = [t for t in tasks if t.controller == "cfo" and t.bandwidth == 600.0 and t.gains["k3"] == 100.0]
    # the paper's CFO gains scale as l1 = 10 omega (eq 22 at omega = 450: 4.5e3)
    assert cfo[0].observer_gains["l1"] == pytest.approx(10 * 600.0)
    # common random numbers: draw j is the same plant at every point and controller
    by_draw = {}
    for t in tasks:
        by_draw.setdefault(t.draw, []).append(t.plant)
    assert all(all(p == plants[0] for p in plants) for plants in by_draw.values())


def test_spec_bandwidths_accept_grid_text_and_numbers():
    assert make_spec(bandwidths="100:300:3").bandwidths == (100.0, 200.0, 300.0)
    assert make_spec(bandwidths=450).bandwidths == (450.0,)
    assert make_spec(bandwidths=[450, 900]).bandwidths == (450.0, 900.0)


@pytest.mark.parametrize("kw", [dict(controllers=("lqr",)), dict(controllers=()), dict(bandwidths=(-5.0,)),
                                dict(gain_grid={"k9": "1,2"}), dict(gain_grid={"k1": "-1,2"}),
                                dict(case=3), dict(duration=0), dict(chunk_size=0), dict(pattern="x")])
def test_spec_rejects(kw):
    with pytest.raises(InputError):
        make_spec(**kw)


# --------------------------------------------------------------------- running

def test_failures_are_recorded_and_do_not_stop_the_sweep(tmp_path):
    spec = make_spec()
    result = sw.run_sweep(spec, tmp_path / "s", evaluate=cheap_evaluate, progress=False)
    assert result.complete and len(result.rows) == result.total == 7 * 6
    by_status = {}
    for row in result.rows:
        by_status.setdefault(row["status"], []).append(row)
        if row["status"] == "ok":
            expected = cheap_mae(row["controller"], row["grid"].get("bandwidth"),
                                 row["plant"]["m"], row["plant"]["beta_e"])
            assert row["mae"] == expected
            assert row["valid"] is (row["plant"]["m"] < 32.0)
    errors = by_status["error"]
    assert {(r["point"], r["draw"]) for r in errors} == {(1, 3)}
    assert all(r["reason"] == f"ValueError: boom at {r['index']}" for r in errors)
    diverged = by_status["diverged"]
    assert diverged and all(r["controller"] == "eso" and r["grid"]["bandwidth"] == 1000.0 for r in diverged)
    assert all("t = 0.5 s" in r["reason"] for r in diverged)
    # the summary counts them
    eso_1000 = next(g for g in result.summary if g.controller == "eso" and g.grid["bandwidth"] == 1000.0)
    assert eso_1000.failed == len(diverged) and eso_1000.fraction_unstable == len(diverged) / 6


def failing_quantities(task, spec):
    if task.bandwidth == 600.0:
        raise RuntimeError("linearisation failed")
    return {"stability_margin": 1.0 / task.bandwidth if task.controller != "pid" else 2.0}


def test_a_failing_point_quantity_is_recorded_in_its_rows(tmp_path):
    result = sw.run_sweep(make_spec(), tmp_path / "s", evaluate=cheap_evaluate, quantities=failing_quantities,
                          progress=False)
    assert result.complete
    for row in result.rows:
        if row["grid"].get("bandwidth") == 600.0:
            assert row["point_error"] == "RuntimeError: linearisation failed" and "stability_margin" not in row
        else:
            assert "point_error" not in row
            assert row["stability_margin"] == (2.0 if row["controller"] == "pid" else 1.0 / row["grid"]["bandwidth"])
    with open(tmp_path / "s" / "runs.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert {r["point_error"] for r in table} == {"", "RuntimeError: linearisation failed"}
    # the margin's worst case is its smallest value
    cfo = [g for g in result.summary if g.controller == "cfo" and "stability_margin" in g.statistics]
    assert all(g.statistics["stability_margin"]["worst"] == g.statistics["stability_margin"]["min"] for g in cfo)


def test_summary_statistics_against_statistics_module():
    spec = make_spec(controllers=("cfo",), bandwidths=(300.0,), uncertainty=sw.Uncertainty.from_table(
        {"seed": 3, "draws": 41, "m": "uniform:10%"}))
    result = sw.run_sweep(spec, evaluate=cheap_evaluate, progress=False)
    values = [r["mae"] for r in result.rows]
    (group,) = result.summary
    stats = group.statistics["mae"]
    cuts = statistics.quantiles(values, n=20, method="inclusive")  # 5 %, 10 %, ..., 95 %
    assert stats["p5"] == pytest.approx(cuts[0], rel=1e-12)
    assert stats["p95"] == pytest.approx(cuts[-1], rel=1e-12)
    assert stats["p50"] == pytest.approx(statistics.median(values), rel=1e-12)
    assert stats["mean"] == pytest.approx(statistics.fmean(values), rel=1e-12)
    assert stats["std"] == pytest.approx(statistics.pstdev(values), rel=1e-9)
    assert stats["worst"] == max(values)
    invalid = sum(r["plant"]["m"] >= 32.0 for r in result.rows)
    assert group.fraction_invalid == invalid / 41 and invalid > 0


def test_files_are_written_and_csv_matches_rows(tmp_path):
    result = sw.run_sweep(make_spec(), tmp_path / "s", evaluate=cheap_evaluate, progress=False)
    directory = tmp_path / "s"
    assert {"sweep.json", "points.json", "runs.jsonl", "runs.csv", "summary.json"} <= {
        p.name for p in directory.iterdir()}
    with open(directory / "runs.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [int(r["index"]) for r in table] == [r["index"] for r in result.rows]
    for line, row in zip(table, result.rows):
        assert line["status"] == row["status"]
        assert float(line["plant.m"]) == row["plant"]["m"]
        if row["status"] == "ok":
            assert float(line["mae"]) == row["mae"]
        else:
            assert line["mae"] == "" and line["reason"] == row["reason"]
    summary = json.loads((directory / "summary.json").read_text())
    assert summary["complete"] and summary["total"] == len(result.rows)
    loaded = sw.load_sweep(directory)
    assert canonical(loaded.rows) == canonical(result.rows) and loaded.complete


def test_parquet_when_pyarrow_is_installed(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    result = sw.run_sweep(make_spec(), tmp_path / "s", evaluate=cheap_evaluate, progress=False)
    table = pq.read_table(tmp_path / "s" / "runs.parquet").to_pydict()
    assert table["index"] == [r["index"] for r in result.rows]
    assert table["status"] == [r["status"] for r in result.rows]
    assert table["plant.m"] == [r["plant"]["m"] for r in result.rows]
    assert table["bandwidth"] == [r["grid"].get("bandwidth") for r in result.rows]
    for value, row in zip(table["mae"], result.rows):
        assert value == row.get("mae")  # None for failed runs


def test_resume_continues_without_redoing_finished_runs(tmp_path):
    spec = make_spec()
    reference = sw.run_sweep(spec, tmp_path / "full", evaluate=cheap_evaluate, progress=False)
    CALLS.clear()
    partial = sw.run_sweep(spec, tmp_path / "part", evaluate=cheap_evaluate, progress=False, stop_after=10)
    assert not partial.complete and 10 <= len(partial.rows) < reference.total
    assert not (tmp_path / "part" / "summary.json").exists()
    finished = {r["index"] for r in partial.rows}
    # an interruption in the middle of a write leaves a partial line behind
    with open(tmp_path / "part" / "runs.jsonl", "a") as fh:
        fh.write('{"index": 999, "contr')
    with open(tmp_path / "part" / "runs.csv", "a") as fh:
        fh.write("999,cf")
    CALLS.clear()
    resumed = sw.run_sweep(spec, tmp_path / "part", evaluate=cheap_evaluate, progress=False, resume=True)
    assert resumed.complete
    called = set(CALLS)
    assert not called & finished and called | finished == set(range(reference.total))
    assert canonical(resumed.rows) == canonical(reference.rows)
    a = (tmp_path / "part" / "runs.csv").read_text()
    b = (tmp_path / "full" / "runs.csv").read_text()
    assert a == b


def test_resume_and_output_directory_checks(tmp_path):
    spec = make_spec()
    sw.run_sweep(spec, tmp_path / "s", evaluate=cheap_evaluate, progress=False)
    with pytest.raises(InputError, match="--resume or --overwrite"):
        sw.run_sweep(spec, tmp_path / "s", evaluate=cheap_evaluate, progress=False)
    with pytest.raises(InputError, match="differs in: bandwidths"):
        sw.run_sweep(make_spec(bandwidths=(200.0,)), tmp_path / "s", evaluate=cheap_evaluate,
                     progress=False, resume=True)
    with pytest.raises(InputError, match="no sweep"):
        sw.run_sweep(spec, tmp_path / "empty", evaluate=cheap_evaluate, progress=False, resume=True)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="does not hold a sweep"):
        sw.run_sweep(spec, tmp_path / "other", evaluate=cheap_evaluate, progress=False)
    CALLS.clear()
    again = sw.run_sweep(spec, tmp_path / "s", evaluate=cheap_evaluate, progress=False, overwrite=True)
    assert again.complete and set(CALLS) == set(range(again.total))
    # resuming a finished sweep runs nothing; a different chunk size is the same sweep
    CALLS.clear()
    done = sw.run_sweep(make_spec(chunk_size=9), tmp_path / "s", evaluate=cheap_evaluate, progress=False,
                        resume=True)
    assert done.complete and CALLS == []


def test_results_do_not_depend_on_chunking():
    a = sw.run_sweep(make_spec(chunk_size=1), evaluate=cheap_evaluate, progress=False)
    b = sw.run_sweep(make_spec(chunk_size=50), evaluate=cheap_evaluate, progress=False)
    assert canonical(a.rows) == canonical(b.rows)


def test_local_and_dask_local_cluster_give_identical_results(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec = make_spec()
    local = sw.run_sweep(spec, tmp_path / "local", evaluate=cheap_evaluate, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = sw.run_sweep(spec, tmp_path / "dask", evaluate=cheap_evaluate, progress=False, dask=client)
    assert on_dask.complete and on_dask.settings["backend"] == "dask client"
    assert canonical(on_dask.rows) == canonical(local.rows)
    assert (tmp_path / "dask" / "runs.csv").read_text() == (tmp_path / "local" / "runs.csv").read_text()


def test_connect_dask_without_dask_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(InputError, match=r"pip install 'ehss-design\[dask\]'"):
        sw.connect_dask("local")


def test_connect_dask_rejects_bad_address():
    pytest.importorskip("dask.distributed")
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        sw.connect_dask("localhost:8786")


# -------------------------------------------------------------------- progress

class _TTY(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_draws_on_a_tty_only():
    quiet = io.StringIO()
    bar = sw.Progress(10, stream=quiet)
    bar.update(10)
    bar.close()
    assert quiet.getvalue() == ""
    tty = _TTY()
    bar = sw.Progress(10, stream=tty, interval=0.0)
    bar.update(4)
    bar.update(6, failed=2)
    bar.close()
    text = tty.getvalue()
    assert "4/10" in text and "10/10 100%" in text and "2 failed" in text and text.endswith("\n")


# ------------------------------------------------------------------------ CLI

def test_cli_dask_without_dask_is_one_line_exit_2(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    assert main(["sweep", "--dask", "local", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'ehss-design[dask]'" in err


@pytest.mark.parametrize("argv", [["--bandwidth", "100:50:x"], ["--uncertainty", "m=gauss:3"],
                                  ["--uncertainty", "m"], ["--gain", "k1=1:2:0"], ["--controller", "lqr"],
                                  ["--draws", "-3", "--uncertainty", "m=uniform:5%"], ["--resume"]])
def test_cli_bad_input_exit_2(argv, capsys):
    assert main(["sweep", "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ehss-design: error:") and err.count("\n") == 1


def test_cli_spec_from_config_and_options(tmp_path):
    from ehss_design.cli import build_parser
    from ehss_design.cli.commands.sweep import spec_from_args

    config = tmp_path / "design.toml"
    config.write_text('[sweep]\ncontrollers = "all"\nbandwidth = "100:300:3"\ngains = {k3 = [100, 200]}\n'
                      '[uncertainty]\nseed = 5\ndraws = 4\nm = "uniform:10%"\n'
                      'beta_e = {distribution = "normal", sd = 3.5e7}\n')
    args = build_parser().parse_args(["sweep", "--config", str(config), "--uncertainty", "m=uniform:20%",
                                      "--seed", "9", "--gain", "c2=1000,2000"])
    spec = spec_from_args(args)
    assert spec.controllers == ("cfo", "eso", "pid") and spec.bandwidths == (100.0, 200.0, 300.0)
    assert spec.gain_grid == {"k3": (100.0, 200.0), "c2": (1000.0, 2000.0)}
    assert spec.uncertainty == sw.Uncertainty((sw.Distribution("m", "uniform", 20.0),
                                               sw.Distribution("beta_e", "normal", 3.5e7, False)), 4, 9)


# ---------------------------------------------------------------------- plots

def test_sweep_figures(tmp_path):
    from ehss_design.presentation import plots

    result = sw.run_sweep(make_spec(), evaluate=cheap_evaluate, progress=False)
    fig = plots.plot_sweep_metric(result)
    ax = fig.axes[0]
    # CFO and ESO mean lines over the 3 bandwidths, PID horizontal; noise gain on a twin axis
    assert len(fig.axes) == 2
    cfo_line = next(line for line in ax.get_lines() if line.get_label() == "CFO-BSMC")
    cfo_mean = [g.statistics["mae"]["mean"] for g in result.summary if g.controller == "cfo"]
    np.testing.assert_array_equal(cfo_line.get_ydata(), cfo_mean)
    paths = plots.save_figure(fig, tmp_path, "sweep")
    assert all(p.stat().st_size > 0 for p in paths)
    fig = plots.plot_metric_histograms(result, bandwidth=600.0)
    assert len(fig.axes) == 3
    paths = plots.save_figure(fig, tmp_path, "hist")
    assert all(p.stat().st_size > 0 for p in paths)


# ------------------------------------------------------------- interruptions

def calm_evaluate(tasks, spec):
    return [{"mae": cheap_mae(t.controller, t.bandwidth, t.plant.get("m", 30.0), 7e8)} for t in tasks]


class Interrupting:
    """Evaluator that is interrupted (Ctrl-C) when it reaches chunk ``at``."""

    def __init__(self, at):
        self.at, self.calls = at, 0

    def __call__(self, tasks, spec):
        self.calls += 1
        if self.calls > self.at:
            raise KeyboardInterrupt
        return calm_evaluate(tasks, spec)


def test_ctrl_c_keeps_finished_chunks_and_resume_completes(tmp_path):
    spec = make_spec(uncertainty=sw.Uncertainty.from_table({"seed": 7, "draws": 6, "m": "uniform:10%"}))
    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(spec, tmp_path / "s", evaluate=Interrupting(3), progress=False)
    kept = sw.load_sweep(tmp_path / "s")
    assert len(kept.rows) == 3 * spec.chunk_size and not kept.complete
    resumed = sw.run_sweep(spec, tmp_path / "s", evaluate=calm_evaluate, progress=False, resume=True)
    reference = sw.run_sweep(spec, evaluate=calm_evaluate, progress=False)
    assert canonical(resumed.rows) == canonical(reference.rows)


def test_cli_ctrl_c_says_how_to_resume(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sw, "evaluate_engine", Interrupting(1))
    argv = ["sweep", "--controller", "pid", "--gain", "kp=100:1000:10", "--chunk", "2", "--no-margins",
            "--quiet", "-o", str(tmp_path / "s")]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "continue with --resume" in err and "interrupted" in err
    assert len(sw.load_sweep(tmp_path / "s").rows) == 2


def test_dask_scheduler_address(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec = make_spec()
    local = sw.run_sweep(spec, evaluate=cheap_evaluate, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        remote = sw.run_sweep(spec, evaluate=cheap_evaluate, progress=False, dask=address)
    assert remote.settings["backend"] == f"dask {address}"
    assert canonical(remote.rows) == canonical(local.rows)


@pytest.mark.parametrize("kw", [
    dict(),
    dict(gain_grid={"k3": "100,200", "kp": "400,550"}, pattern="butterworth", case=1, duration=2.5,
         simulation={"noise_std": (1e-7, 0.0, 0.0), "u_max": 10.0}, chunk_size=7),
    dict(case=None, scenario={"x_d": "0.01*sin(t)", "f_d": "100"},
         uncertainty=sw.Uncertainty.from_table({"seed": 4, "draws": 3, "B": {"distribution": "normal", "sd": 50.0},
                                                "k_t": "uniform:5%"})),
])
def test_sweep_toml_reproduces_the_spec(tmp_path, kw):
    from ehss_design.model.parameters import Design

    spec = make_spec(**kw)
    sw.run_sweep(spec, tmp_path / "s", evaluate=calm_evaluate, progress=False)
    again = sw.SweepSpec.from_design(Design.load(tmp_path / "s" / "sweep.toml"))
    assert again == spec
