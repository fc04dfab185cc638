"""``ehss-design simulate`` and ``bench``: JSON shape, files, bad input, divergence."""

import json

import pytest

from ehss_design.studies import bench
from ehss_design.cli import main


def _json(capsys, argv):
    status = main(argv)
    out = capsys.readouterr()
    return status, json.loads(out.out), out.err


def test_simulate_all_json(capsys, tmp_path):
    status, data, _ = _json(capsys, ["simulate", "--case", "2", "--controller", "all", "--duration", "0.5",
                                     "--json", "--plot", str(tmp_path)])
    assert status == 0
    assert set(data["controllers"]) == {"pid", "eso", "cfo"}
    for entry in data["controllers"].values():
        assert {"mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error"} <= set(entry["metrics"])
        assert {"settings", "estimation", "control", "validity"} <= set(entry)
        assert entry["settings"]["duration_s"] == 0.5
    assert [r["controller"] for r in data["table"]["rows"]] == ["pid", "eso", "cfo"]
    assert len(data["figures"]) == 8 and (tmp_path / "case2_tracking.svg").exists()


def test_simulate_text_and_scenario_file(capsys, tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text('[scenario]\nname = "slow"\nx_d = "0.02*sin(0.5*pi*t)"\nf_d = "500"\n')
    params = tmp_path / "d.toml"
    params.write_text("[plant]\nm = 32.0\n[observer]\nbandwidth = 300\n[simulation]\nstep = 5e-5\n")
    status = main(["simulate", "--scenario", str(scenario), "--params", str(params), "--controller", "cfo",
                   "--duration", "0.3", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["scenario"]["name"] == "slow"
    s = data["controllers"]["cfo"]["settings"]
    assert s["plant"]["m"] == 32.0 and s["bandwidth"] == 300.0 and s["step_s"] == 5e-5
    assert main(["simulate", "--case", "1", "--controller", "pid", "--duration", "0.2"]) == 0
    assert "PID" in capsys.readouterr().out


@pytest.mark.parametrize("argv, field", [
    (["--x-d", "sin("], "x_d"),
    (["--f-d", "y*2"], "f_d"),
    (["--duration", "-1"], "duration"),
    (["--noise", "x4=1"], "--noise"),
])
def test_bad_input_is_one_line_exit_2(capsys, argv, field):
    assert main(["simulate", "--controller", "cfo", "--duration", "0.1", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


def test_divergence_is_reported(capsys, tmp_path):
    params = tmp_path / "p.toml"
    params.write_text("[pid]\nkp = 1e7\n")
    status = main(["simulate", "--controller", "pid", "--duration", "0.1", "--params", str(params), "--json"])
    out = capsys.readouterr()
    assert status == 1
    assert json.loads(out.out)["controllers"]["pid"]["status"] == "diverged"
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and "pid" in lines[0] and "diverged at t =" in lines[0]


def test_bench_registry_runs_registered_functions(capsys):
    calls = []

    @bench.benchmark("_test_dummy", order=1)
    def _dummy(context):
        calls.append(dict(context))
        return {"dummy_key": 42}

    try:
        report = bench.run_benchmarks(["_test_dummy"], repeat=1)
        assert report.results == {"dummy_key": 42} and calls == [{"repeat": 1}]
        assert main(["bench", "--only", "_test_dummy", "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["dummy_key"] == 42
        assert main(["bench", "--only", "no_such_bench"]) == 2
    finally:
        bench.BENCHMARKS.pop("_test_dummy", None)
