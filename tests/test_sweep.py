"""Sweep framework: spec, grids, seeded draws, files, resume, failures, Dask, progress.

These tests use a cheap, closed-form evaluator in place of the simulation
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

from ehss_design.design import Design
from ehss_design.errors import InputError
from ehss_design.model.parameters import PlantParameters
from ehss_design.studies import sweep as sw

BW = "observer.bandwidth"

# ------------------------------------------------------------- cheap evaluator

CALLS = []  # indices the evaluator was asked for (local runs only)


def cheap_mae(bandwidth, m, beta_e):
    """Closed-form stand-in for a run's MAE [m]."""
    w = 50.0 if bandwidth is None else bandwidth
    return 1e-3 * (m / 30.0) ** 2 * (7e8 / beta_e) / w


def cheap_evaluate(tasks, spec):
    rows = []
    for t in tasks:
        CALLS.append(t.index)
        m = t.plant.get("m", spec.design.plant.m)
        beta_e = t.plant.get("beta_e", spec.design.plant.beta_e)
        bw = t.grid[BW]
        if t.controller == "eso" and bw >= 1000 and m > 30.0:
            rows.append({"status": "diverged", "failure_time": 0.5})
            continue
        if t.draw == 3 and t.point == 1:
            raise ValueError(f"boom at {t.index}")
        rows.append({"mae": cheap_mae(bw, m, beta_e), "valid": m < 32.0})
    return rows


def calm_evaluate(tasks, spec):
    return [{"mae": cheap_mae(t.grid[BW], t.plant.get("m", 30.0), 7e8)} for t in tasks]


def make_spec(design=None, **kw):
    base = dict(controllers=["cfo", "eso", "pid"], bandwidth=[200.0, 600.0, 1000.0],
                uncertainty={"m": "uniform:10%", "beta_e": "normal:5%"}, seed=7, draws=6, chunk_size=4,
                margins=False)
    base.update(kw)
    return sw.SweepSpec.from_design(design or Design.paper(), **base)


def canonical(rows):
    return json.dumps([sw.jsonable(r) for r in rows], sort_keys=True)


def run(spec, directory=None, **kw):
    kw.setdefault("evaluate", cheap_evaluate)
    kw.setdefault("quiet", True)
    return sw.run_sweep(spec, directory, **kw)


# ------------------------------------------------------------------- grids

def test_grid_linspace_form_is_inclusive_count():
    assert sw.parse_grid("100:1500:15") == tuple(100.0 + 100.0 * k for k in range(15))


def test_grid_log_form_has_constant_ratio():
    values = np.array(sw.parse_grid("10:1000:5:log"))
    np.testing.assert_allclose(values, [10, 10 ** 1.5, 100, 10 ** 2.5, 1000], rtol=1e-12)


@pytest.mark.parametrize("text,expected", [("450", (450.0,)), ("100, 450,900", (100.0, 450.0, 900.0)),
                                           ([1, 2.5], (1.0, 2.5)), (3, (3.0,)), ("5:5:1", (5.0,))])
def test_grid_other_forms(text, expected):
    assert sw.parse_grid(text) == expected


@pytest.mark.parametrize("text", ["", "1,,2", "a:b:3", "1:2:x", "1:2:0", "1:2:1", "1:2:3:lin", "0:10:3:log",
                                  "nan", "1,1", "inf", None, "900,450", "10:5:3"])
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
    for table in ({"draws": 0, "m": "uniform:5%"}, {"draws": 2.5, "m": "uniform:5%"},
                  {"seed": -1, "m": "uniform:5%"}, {"draws": 5}):
        with pytest.raises(InputError):
            sw.Uncertainty.from_table(table)


def test_draws_equal_spawned_children_in_any_order():
    unc = sw.Uncertainty.from_table({"seed": 42, "draws": 8, "beta_e": "normal:4%", "m": "uniform:10%"})
    nominal = PlantParameters()
    children = np.random.SeedSequence(42).spawn(8)
    forward = [unc.draw(j, nominal) for j in range(8)]
    backward = [unc.draw(j, nominal) for j in reversed(range(8))][::-1]
    assert forward == backward
    for j, child in enumerate(children):
        rng = np.random.default_rng(child)
        m = 30.0 * (1 + 0.1 * rng.uniform(-1, 1))      # Table 1 order: m before beta_e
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
    assert abs(m.mean() - 30) < 4 * (12 / math.sqrt(12)) / math.sqrt(n)   # uniform on [24, 36]
    assert abs(m.std() - 12 / math.sqrt(12)) < 0.05 * 12 / math.sqrt(12)
    assert m.min() >= 24 and m.max() <= 36
    assert abs(b.mean() - 4000) < 4 * 400 / math.sqrt(n)
    assert abs(b.std() - 400) < 0.05 * 400


# ----------------------------------------------------------------------- spec

def test_task_list_layout():
    spec = make_spec(gains={"k3": "100,200", "kp": "400,550"})
    assert [a.key for a in spec.axes] == [BW, "bsmc.k3", "pid.kp"]
    tasks = spec.tasks()
    # cfo, eso: 3 bandwidths x 2 k3 values; pid: only its 2 kp values (its gains ignore omega and k3); 6 draws
    assert len(tasks) == spec.total == (3 * 2 * 2 + 2) * 6
    assert [t.index for t in tasks] == list(range(len(tasks)))
    pid = spec.points("pid")
    assert [p.grid for p in pid] == [{BW: None, "bsmc.k3": None, "pid.kp": 400.0},
                                     {BW: None, "bsmc.k3": None, "pid.kp": 550.0}]
    assert {p.gains.values["kp"] for p in pid} == {400.0, 550.0}
    assert all(p.gains.values["ki"] == 1600.0 for p in pid)
    cfo = [p for p in spec.points("cfo") if p.grid[BW] == 600.0 and p.grid["bsmc.k3"] == 100.0]
    # the paper's CFO gains scale as l1 = 10 omega (eq 22 at omega = 450: 4.5e3)
    assert cfo[0].gains.values["l1"] == pytest.approx(10 * 600.0) and cfo[0].gains.values["k3"] == 100.0
    assert cfo[0].grid["pid.kp"] is None
    # common random numbers: draw j is the same plant at every point and controller
    by_draw = {}
    for t in tasks:
        by_draw.setdefault(t.draw, []).append(t.plant)
    assert all(all(p == plants[0] for p in plants) for plants in by_draw.values())
    assert len({json.dumps(p[0], sort_keys=True) for p in by_draw.values()}) == 6


def test_pid_with_explicit_gains_runs_once_over_the_bandwidth_grid():
    spec = make_spec(controllers=["pid"], bandwidth="100:1000:10", draws=3)
    assert spec.total == 3 and spec.points("pid")[0].grid == {BW: None}
    # a PID tuned from the observer bandwidth does depend on it
    derived = Design.paper().with_values({"pid.bandwidth": 40.0})
    design = Design.from_dict({})                  # no [pid] gains: designed from omega / 10
    spec = make_spec(design, controllers=["pid"], bandwidth="100:1000:10", draws=3)
    assert spec.total == 30 and [p.grid[BW] for p in spec.points("pid")] == list(sw.parse_grid("100:1000:10"))
    assert make_spec(derived, controllers=["pid"], bandwidth="100:1000:10", draws=3).total == 3


def test_controllers_all_are_the_registry():
    from ehss_design.design import registry

    spec = make_spec(controllers="all")
    assert spec.controllers == registry.names()
    assert spec.design.table("sweep")["controllers"] == registry.names()


def test_spec_bandwidths_accept_grid_text_and_numbers():
    assert make_spec(bandwidth="100:300:3").axes[0].values == (100.0, 200.0, 300.0)
    assert make_spec(bandwidth=450).axes[0].values == (450.0,)
    assert make_spec(bandwidth=[450, 900]).axes[0].values == (450.0, 900.0)
    assert sw.SweepSpec.from_design(Design.paper()).axes[0].values == (450.0,)


def test_gain_keys_resolve_to_their_table():
    assert sw.resolve_gain_key("k3") == "bsmc.k3"
    assert sw.resolve_gain_key("kp") == "pid.kp"
    assert sw.resolve_gain_key("ladrc.bandwidth") == "ladrc.bandwidth"
    with pytest.raises(InputError, match="give one of"):
        sw.resolve_gain_key("bandwidth")            # bsmc, pid and ladrc have one
    with pytest.raises(InputError, match=r"\[sweep\] bandwidth"):
        sw.resolve_gain_key("observer.bandwidth")


@pytest.mark.parametrize("kw", [
    dict(controllers=["lqr"]), dict(controllers=[]), dict(bandwidth=[-5.0]), dict(bandwidth="900,300"),
    dict(bandwidth="600:300:4"), dict(bandwidth=[300, 300]), dict(gains={"k9": "1,2"}),
    dict(gains={"k1": "-1,2"}), dict(gains={"k1": "2,1"}), dict(gains={"pattern": "1,2"}),
    dict(gains={"k1": [10, 20], "bsmc.bandwidth": [30, 40]}), dict(gains={"k1": [1], "bsmc.k1": [2]}),
    dict(scenario="case3"), dict(duration=0), dict(chunk_size=0), dict(uncertainty={"m": "gauss:3"}),
    dict(margins="yes"), dict(controllers="all", gains={"ladrc.bandwidth": [30, 6000]}), dict(steps=3)])
def test_spec_rejects(kw):
    with pytest.raises(InputError):
        make_spec(**kw)


def test_draws_without_a_distribution_are_refused():
    with pytest.raises(InputError, match="no plant parameter has a distribution"):
        sw.SweepSpec.from_design(Design.paper(), draws=5)


def test_spec_from_the_design_file_with_overrides(tmp_path):
    config = tmp_path / "design.toml"
    config.write_text('[design]\nextends = "paper"\n[bsmc]\nk1 = 50\nk2 = 100\nk3 = 200\nc1 = 20\nc2 = 2000\n'
                      '[sweep]\ncontrollers = "all"\nbandwidth = "100:300:3"\ngains = {k3 = [100, 200]}\n'
                      '[uncertainty]\nseed = 5\ndraws = 4\nm = "uniform:10%"\n'
                      'beta_e = {distribution = "normal", sd = 3.5e7}\n')
    spec = sw.SweepSpec.from_design(Design.load(config), uncertainty={"m": "uniform:20%"}, seed=9,
                                    gains={"c2": "1000,2000", "bsmc.k3": [150, 250]})
    assert spec.axes[0].values == (100.0, 200.0, 300.0)
    assert {a.key: a.values for a in spec.axes[1:]} == {"bsmc.k3": (150.0, 250.0), "bsmc.c2": (1000.0, 2000.0)}
    assert spec.uncertainty == sw.Uncertainty((sw.Distribution("m", "uniform", 20.0),
                                               sw.Distribution("beta_e", "normal", 3.5e7, False)), 4, 9)
    assert sw.SweepSpec(spec.design) == spec


@pytest.mark.parametrize("kw", [
    dict(),
    dict(gains={"k3": "100,200", "kp": "400,550"}, scenario="case1", duration=2.5, chunk_size=7),
    dict(controllers="all", gains={"ladrc.bandwidth": [20, 40]},
         uncertainty={"B": {"distribution": "normal", "sd": 50.0}, "k_t": "uniform:5%"}, seed=4, draws=3),
])
def test_sweep_toml_reproduces_the_spec(tmp_path, kw):
    design = Design.paper().with_values({"simulation.u_max": 10.0, "simulation.noise_std": [1e-7, 0.0, 0.0],
                                         "observer.pattern": "butterworth"})
    spec = make_spec(design, **kw)
    run(spec, tmp_path / "s", evaluate=calm_evaluate)
    again = sw.SweepSpec.from_design(Design.load(tmp_path / "s" / "sweep.toml"))
    assert again == spec and again.tasks() == spec.tasks()


def test_a_user_scenario_is_the_default_of_a_design_with_scenarios():
    design = Design.from_dict({"scenario": {"slow": {"x_d": "0.01*sin(t)", "f_d": "100"}}})
    spec = sw.SweepSpec.from_design(design, margins=False)
    assert spec.scenario == "slow" and spec.scenario_object.x_d == "0.01*sin(t)"
    assert sw.SweepSpec.from_design(Design.paper()).scenario == "case2"


# --------------------------------------------------------------------- running

def test_failures_are_recorded_and_do_not_stop_the_sweep(tmp_path):
    spec = make_spec()
    result = run(spec, tmp_path / "s")
    assert result.complete and len(result.rows) == result.total == 7 * 6
    by_status = {}
    for row in result.rows:
        by_status.setdefault(row["status"], []).append(row)
        if row["status"] == "ok":
            assert row["mae"] == cheap_mae(row["grid"][BW], row["plant"]["m"], row["plant"]["beta_e"])
            assert row["valid"] is (row["plant"]["m"] < 32.0)
    errors = by_status["error"]
    assert {(r["point"], r["draw"]) for r in errors} == {(1, 3)}
    assert all(r["error_type"] == "ValueError" and r["error_message"] == f"boom at {r['index']}" for r in errors)
    diverged = by_status["diverged"]
    assert diverged and all(r["controller"] == "eso" and r["grid"][BW] == 1000.0 for r in diverged)
    assert all(r["failure_time"] == 0.5 for r in diverged)
    eso_1000 = next(g for g in result.summary if g.controller == "eso" and g.grid[BW] == 1000.0)
    assert eso_1000.failed == eso_1000.diverged == len(diverged) and eso_1000.fraction_unstable == len(diverged) / 6
    cfo_600 = result.group("cfo", 1)
    assert cfo_600.errors == 1 and cfo_600.fraction_failed == 1 / 6


def failing_quantities(point, spec):
    if point.grid[BW] == 600.0:
        raise RuntimeError("linearisation failed")
    return {"stability_margin": 1.0 / point.grid[BW] if point.grid[BW] else 2.0}


def test_a_failing_point_quantity_is_recorded_in_its_rows(tmp_path):
    result = run(make_spec(), tmp_path / "s", quantities=failing_quantities)
    assert result.complete
    for row in result.rows:
        if row["grid"][BW] == 600.0:
            assert row["point_errors"] == ["quantities"] and "stability_margin" not in row
        else:
            assert "point_errors" not in row
            assert row["stability_margin"] == (2.0 if row["grid"][BW] is None else 1.0 / row["grid"][BW])
    with open(tmp_path / "s" / "runs.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert {r["point_errors"] for r in table} == {"", "quantities"}
    stored = json.loads((tmp_path / "s" / "points.json").read_text())
    assert stored["cfo:1"]["quantities"]["errors"]["quantities"] == {"type": "RuntimeError",
                                                                     "message": "linearisation failed"}
    assert stored["cfo:1"]["gains"]["l1"] == pytest.approx(6000.0)
    # the margin's worst case is its smallest value
    cfo = [g for g in result.summary if g.controller == "cfo" and "stability_margin" in g.statistics]
    assert cfo and all(g.statistics["stability_margin"]["worst"] == g.statistics["stability_margin"]["min"]
                       for g in cfo)


def test_summary_statistics_against_statistics_module():
    spec = sw.SweepSpec.from_design(Design.paper(), controllers=["cfo"], bandwidth=[300.0],
                                    uncertainty={"m": "uniform:10%"}, seed=3, draws=41, margins=False)
    result = run(spec)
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
    result = run(make_spec(), tmp_path / "s")
    directory = tmp_path / "s"
    assert {"sweep.toml", "sweep.json", "points.json", "runs.jsonl", "runs.csv", "summary.json"} <= {
        p.name for p in directory.iterdir()}
    assert not (directory / "sweep.lock").exists()
    with open(directory / "runs.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [int(r["index"]) for r in table] == [r["index"] for r in result.rows]
    for line, row in zip(table, result.rows):
        assert line["status"] == row["status"] and line["key"] == row["key"]
        assert float(line["plant.m"]) == row["plant"]["m"]
        if row["status"] == "ok":
            assert float(line["mae"]) == row["mae"]
        else:
            assert line["mae"] == ""
    summary = json.loads((directory / "summary.json").read_text())
    assert summary["complete"] and summary["total"] == len(result.rows) and "runs" not in summary
    loaded = sw.load_sweep(directory)
    assert canonical(loaded.rows) == canonical(result.rows) and loaded.complete
    assert loaded.summary == result.summary


def test_parquet_table_equals_the_rows(tmp_path):
    import pyarrow.parquet as pq   # a test dependency: the sweep writes runs.parquet whenever pyarrow is there

    result = run(make_spec(), tmp_path / "s")
    table = pq.read_table(tmp_path / "s" / "runs.parquet").to_pydict()
    assert table["index"] == [r["index"] for r in result.rows]
    assert table["status"] == [r["status"] for r in result.rows]
    assert table["plant.m"] == [r["plant"]["m"] for r in result.rows]
    assert table[BW] == [r["grid"][BW] for r in result.rows]
    for value, row in zip(table["mae"], result.rows):
        assert value == row.get("mae")  # None for failed runs


def test_resume_continues_without_redoing_finished_runs(tmp_path):
    spec = make_spec()
    reference = run(spec, tmp_path / "full")
    CALLS.clear()
    partial = run(spec, tmp_path / "part", stop_after=10)
    assert not partial.complete and 10 <= len(partial.rows) < reference.total
    assert not (tmp_path / "part" / "summary.json").exists()
    assert not (tmp_path / "part" / "sweep.lock").exists()
    finished = {r["index"] for r in partial.rows}
    # an interruption in the middle of a write leaves a partial line behind
    with open(tmp_path / "part" / "runs.jsonl", "a") as fh:
        fh.write('{"index": 999, "contr')
    with open(tmp_path / "part" / "runs.csv", "a") as fh:
        fh.write("999,cf")
    CALLS.clear()
    resumed = run(spec, tmp_path / "part", resume=True)
    assert resumed.complete
    called = set(CALLS)
    assert not called & finished and called | finished == set(range(reference.total))
    assert canonical(resumed.rows) == canonical(reference.rows)
    assert (tmp_path / "part" / "runs.csv").read_text() == (tmp_path / "full" / "runs.csv").read_text()
    assert (tmp_path / "part" / "points.json").read_text() == (tmp_path / "full" / "points.json").read_text()


def test_resume_and_output_directory_checks(tmp_path):
    spec = make_spec()
    run(spec, tmp_path / "s")
    with pytest.raises(InputError, match="resume or overwrite"):
        run(spec, tmp_path / "s")
    with pytest.raises(InputError, match="differs in: design.sweep.bandwidth"):
        run(make_spec(bandwidth=[200.0]), tmp_path / "s", resume=True)
    with pytest.raises(InputError, match="no sweep"):
        run(spec, tmp_path / "empty", resume=True)
    with pytest.raises(InputError, match="cannot be combined with overwrite"):
        run(spec, tmp_path / "s", resume=True, overwrite=True)
    with pytest.raises(InputError, match="needs an output directory"):
        run(spec, resume=True)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not a sweep"):
        run(spec, tmp_path / "other")
    CALLS.clear()
    again = run(spec, tmp_path / "s", overwrite=True)
    assert again.complete and set(CALLS) == set(range(again.total))
    # resuming a finished sweep runs nothing; a different chunk size is the same sweep
    CALLS.clear()
    done = run(make_spec(chunk_size=9), tmp_path / "s", resume=True)
    assert done.complete and CALLS == []


def test_results_do_not_depend_on_chunking():
    a = run(make_spec(chunk_size=1))
    b = run(make_spec(chunk_size=50))
    assert canonical(a.rows) == canonical(b.rows)


def test_rows_survive_the_journal_round_trip_exactly(tmp_path):
    def extreme(tasks, spec):
        return [{"mae": math.inf, "rmse": -math.inf, "itae": float("nan"), "control_peak": 1e-300,
                 "valid": None} for _ in tasks]

    result = run(make_spec(draws=1), tmp_path / "s", evaluate=extreme)
    loaded = sw.load_sweep(tmp_path / "s")
    assert loaded.rows == result.rows
    assert result.rows[0]["mae"] == math.inf and result.rows[0]["itae"] is None


# ------------------------------------------------------------------------ Dask

def test_local_and_dask_in_process_cluster_give_identical_results(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec = make_spec()
    local = run(spec, tmp_path / "local")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = run(spec, tmp_path / "dask", dask=client)
    assert on_dask.complete and on_dask.settings["backend"] == "dask client"
    assert canonical(on_dask.rows) == canonical(local.rows)
    assert (tmp_path / "dask" / "runs.csv").read_text() == (tmp_path / "local" / "runs.csv").read_text()


def test_dask_scheduler_address():
    distributed = pytest.importorskip("dask.distributed")
    spec = make_spec()
    local = run(spec)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        remote = run(spec, dask=address)
    assert remote.settings["backend"] == f"dask {address}"
    assert canonical(remote.rows) == canonical(local.rows)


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
    with sw.Progress(10, stream=quiet) as bar:
        bar.update(10)
    assert quiet.getvalue() == ""
    tty = _TTY()
    with sw.Progress(10, stream=tty) as bar:
        bar.update(4)
        bar.update(6, failed=2)
    text = tty.getvalue()
    assert "10/10" in text and "failed=2" in text
    silenced = _TTY()
    with sw.Progress(10, stream=silenced, quiet=True) as bar:
        bar.update(10)
    assert silenced.getvalue() == ""


def test_progress_callback_counts_points_and_runs():
    seen = []
    spec = make_spec(draws=2)
    run(spec, progress=lambda label, done, total, failed: seen.append((label, done, total)))
    assert ("points", len(spec.points()), len(spec.points())) in seen
    assert seen[-1] == ("runs", spec.total, spec.total)


# ------------------------------------------------------------- interruptions

class Interrupting:
    """Evaluator that is interrupted (Ctrl-C) when it reaches chunk ``at``."""

    def __init__(self, at):
        self.at, self.calls = at, 0

    def __call__(self, tasks, spec):
        self.calls += 1
        if self.calls > self.at:
            raise KeyboardInterrupt
        return calm_evaluate(tasks, spec)


def test_ctrl_c_keeps_finished_chunks_releases_the_lock_and_resume_completes(tmp_path):
    spec = make_spec(uncertainty={"m": "uniform:10%"})
    with pytest.raises(KeyboardInterrupt):
        run(spec, tmp_path / "s", evaluate=Interrupting(3))
    assert not (tmp_path / "s" / "sweep.lock").exists()
    kept = sw.load_sweep(tmp_path / "s")
    assert len(kept.rows) == 3 * spec.chunk_size and not kept.complete and kept.total == spec.total
    csv_rows = (tmp_path / "s" / "runs.csv").read_text().count("\n") - 1
    assert csv_rows == len(kept.rows)
    resumed = run(spec, tmp_path / "s", evaluate=calm_evaluate, resume=True)
    reference = run(spec, evaluate=calm_evaluate)
    assert canonical(resumed.rows) == canonical(reference.rows)


def test_an_error_outside_the_runs_releases_the_lock(tmp_path, monkeypatch):
    from ehss_design.studies import journal

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(journal, "write_points", broken)
    with pytest.raises(OSError, match="disk full"):
        run(make_spec(), tmp_path / "s")
    assert not (tmp_path / "s" / "sweep.lock").exists()


def test_an_evaluator_cannot_change_a_rows_identity():
    def liar(tasks, spec):
        return [{"mae": 1.0, "index": 0, "key": "x", "controller": "y", "plant": {}} for _ in tasks]

    spec = make_spec(draws=2)
    result = run(spec, evaluate=liar)
    assert [r["key"] for r in result.rows] == [t.key for t in spec.tasks()]
    assert all(r["plant"] == t.plant and r["mae"] == 1.0 for r, t in zip(result.rows, spec.tasks()))
