"""``ehss-design simulate`` and ``bench``: JSON shape, design files, files, bad input, divergence."""

import json

import pytest

from ehss_design.cli import main
from ehss_design.design import registry
from ehss_design.studies import bench


def _json(capsys, argv):
    status = main(argv)
    out = capsys.readouterr()
    return status, json.loads(out.out), out.err


def test_simulate_all_json(capsys):
    status, data, _ = _json(capsys, ["simulate", "--scenario", "case2", "--controller", "all", "--duration", "0.5",
                                     "--json"])
    assert status == 0 and data["exit_status"] == 0 and data["design"] == "paper"
    assert set(data["controllers"]) == set(registry.names())
    for entry in data["controllers"].values():
        assert {"mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error"} <= set(entry["metrics"])
        assert {"settings", "estimation", "effort", "validity"} <= set(entry)
        assert entry["settings"]["duration_s"] == 0.5 and entry["status"] == "ok"
    assert data["table"]["controllers"] == list(registry.names())
    assert data["table"]["reference"] == "cfo"


@pytest.mark.slow
def test_simulate_plot(capsys, tmp_path):
    status, data, _ = _json(capsys, ["simulate", "--scenario", "case2", "--controller", "cfo,pid",
                                     "--duration", "0.2", "--json", "--plot", str(tmp_path)])
    assert status == 0 and set(data["controllers"]) == {"cfo", "pid"}
    assert len(data["figures"]) == 8 and (tmp_path / "case2_tracking.svg").exists()


def test_simulate_text_and_design_file_scenario(capsys, tmp_path):
    design = tmp_path / "d.toml"
    design.write_text('[plant]\nm = 32.0\n[observer]\nbandwidth = 300\n[simulation]\nstep = 5e-5\n'
                      '[scenario.slow]\nx_d = "0.02*sin(0.5*pi*t)"\nf_d = "500"\n')
    status = main(["simulate", "--scenario", "slow", "--design", str(design), "--controller", "cfo",
                   "--duration", "0.3", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["scenario"]["name"] == "slow" and data["design"] == "d"
    s = data["controllers"]["cfo"]["settings"]
    assert s["plant"]["m"] == 32.0 and s["step_s"] == 5e-5
    assert s["gains_provenance"]["observer"]["bandwidth"] == 300.0
    # without --scenario: the design's first scenario
    status = main(["simulate", "--design", str(design), "--controller", "pid", "--duration", "0.1", "--json"])
    assert status == 0 and json.loads(capsys.readouterr().out)["scenario"]["name"] == "slow"
    assert main(["simulate", "--scenario", "case1", "--controller", "pid", "--duration", "0.2"]) == 0
    assert "PID" in capsys.readouterr().out


def test_design_without_scenarios_simulates_its_sized_defaults(capsys, tmp_path):
    design = tmp_path / "mine.toml"
    design.write_text("[design]\nextends = 'paper'\n[observer]\nbandwidth = 300\n")
    status, data, _ = _json(capsys, ["simulate", "--design", str(design), "--controller", "cfo", "--json"])
    assert status == 0 and data["scenario"]["name"] == "step" and data["design"] == "mine"
    status, data, _ = _json(capsys, ["simulate", "--design", str(design), "--scenario", "sine",
                                     "--controller", "cfo", "--duration", "0.5", "--json"])
    assert status == 0 and data["scenario"]["name"] == "sine"


@pytest.mark.parametrize("argv, field", [
    (["--x-d", "sin("], "x_d"),
    (["--f-d", "y*2"], "f_d"),
    (["--duration", "-1"], "duration"),
    (["--noise", "x4=1"], "--noise"),
    (["--scenario", "nope"], "scenario"),
    (["--controller", "lqr"], "--controller"),
    (["--discretization", "bilinear"], "discretization"),
])
def test_bad_input_is_one_line_exit_2(capsys, argv, field):
    assert main(["simulate", "--controller", "cfo", "--duration", "0.1", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


def test_load_beyond_the_force_capacity_is_refused_with_exit_2(capsys):
    """A load force that reaches P_s A = 9047 N: bad input, nothing simulated."""
    status = main(["simulate", "--scenario", "case2", "--controller", "cfo", "--duration", "1",
                   "--f-d", "9500*sin(pi*t)", "--json"])
    out = capsys.readouterr()
    assert status == 2
    error = json.loads(out.out)["error"]
    assert "force capacity" in error["message"] and error["field"].endswith("f_d") and error["exit_status"] == 2
    assert len(out.err.strip().splitlines()) == 1


def test_partial_gains_in_a_design_are_bad_input(capsys, tmp_path):
    design = tmp_path / "p.toml"
    design.write_text("[design]\nextends = 'paper'\n[pid]\nkp = 1e7\n")
    assert main(["simulate", "--controller", "pid", "--duration", "0.1", "--design", str(design)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ki, kd" in err[0] and "missing" in err[0]


def test_divergence_is_reported(capsys, tmp_path):
    design = tmp_path / "p.toml"
    design.write_text("[design]\nextends = 'paper'\n[pid]\nkp = 1e7\nki = 1600\nkd = 0\n")
    status = main(["simulate", "--controller", "pid", "--duration", "0.1", "--design", str(design), "--json"])
    out = capsys.readouterr()
    assert status == 1
    data = json.loads(out.out)
    assert data["controllers"]["pid"]["status"] == "diverged" and data["exit_status"] == 1
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and "pid" in lines[0] and "diverged at t =" in lines[0]


def test_bench_runs_the_groups_asked_for(capsys, monkeypatch):
    """The bench command runs the named groups only, reports each target met or missed, and refuses an
    unknown group with exit status 2 (the cli group is stubbed: it times fresh processes)."""
    calls = []

    def fake_cli(repeat):
        calls.append(repeat)
        return {"cli_help_s": 0.1, "cli_gains_s": 2.0, "cli": {"load_average": [0.0, 0.0], "cpu_count": 1}}

    monkeypatch.setattr(bench, "_cli", fake_cli)
    report = bench.run_benchmarks(["cli"], repeat=1)
    assert calls == [1] and report.results["cli_help_s"] == 0.1
    assert report.targets["cli_help_s"]["met"] is True and report.targets["cli_gains_s"]["met"] is False
    assert set(report.targets) == {"cli_help_s", "cli_gains_s"} and not report.skipped
    assert main(["bench", "--only", "cli", "--repeat", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["cli_gains_s"] == 2.0 and data["targets"]["cli_gains_s"]["target"] == "<= 1 s"
    assert calls[-1] == 3
    assert main(["bench", "--only", "no_such_bench"]) == 2
    assert "no_such_bench" in capsys.readouterr().err
    assert main(["bench", "--only", "cli", "--repeat", "0"]) == 2
