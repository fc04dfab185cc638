"""``ehss-design analyze closed-loop``: JSON, design files and overrides, exit status of the verdict, figures."""

import json

import pytest

from ehss_design.cli import main
from ehss_design.design import registry


def _json(capsys, *argv):
    status = main(["analyze", "closed-loop", *argv, "--json"])
    out = capsys.readouterr()
    return status, json.loads(out.out), out.err


def test_cli_json(capsys):
    status, data, _ = _json(capsys, "--controller", "pid", "--load", "200")
    assert status == 0 and data["exit_status"] == 0
    assert set(data) == {"settings", "controllers", "exit_status", "warnings", "null_reasons"}
    assert [w["code"] for w in data["warnings"]] == ["one_valve_direction"]      # under 200 N
    # strict JSON: the non-finite numbers (e.g. a margin without a crossover) are nulls listed with their reason
    assert data["null_reasons"]
    for pointer, reason in data["null_reasons"].items():
        node = data
        for token in pointer[1:].split("/"):
            node = node[int(token)] if isinstance(node, list) else node[token]
        assert pointer.startswith("/controllers/pid/") and node is None and reason in ("inf", "-inf", "nan"), pointer
    assert list(data["controllers"]) == ["pid"]
    assert data["settings"]["load"] == 200.0 and data["settings"]["design"] == "paper"
    pid = data["controllers"]["pid"]
    assert pid["stable"] is True and pid["settings"]["load"] == 200.0
    assert pid["max_sampling_period_s"] > 0 and list(pid["sampling"]) == ["euler"]
    assert {"eigenvalues", "designed_eigenvalues", "eigenvalue_pairs", "margins", "checks",
            "lumped_disturbance"} <= set(pid)


def test_cli_bad_load(capsys):
    assert main(["analyze", "closed-loop", "--controller", "pid", "--load", "abc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--load" in err[0]
    assert main(["analyze", "closed-loop", "--controller", "pid", "--load", "1e5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--load" in err[0] and "A P_s" in err[0]


@pytest.mark.parametrize("argv, field", [
    (["--controller", "lqr"], "--controller"),
    (["--sampling", "bilinear"], "--sampling"),
    (["--min-phase-margin", "200"], "--min-phase-margin"),
    (["--bandwidth", "0"], "--bandwidth"),
])
def test_bad_input_is_one_line_exit_2(capsys, argv, field):
    assert main(["analyze", "closed-loop", *argv]) == 2
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert out.out == "" and len(lines) == 1 and field in lines[0]


def test_design_file_options_and_overrides(capsys, tmp_path):
    """Load and phase margin from [analysis], the method from [simulation]; the options win over them."""
    design = tmp_path / "loop.toml"
    design.write_text("[design]\nextends = 'paper'\n[observer]\nbandwidth = 300\n[analysis]\nload = 500\nmin_phase_margin_deg = 20\n"
                      '[simulation]\ndiscretization = "tustin"\n')
    status, data, _ = _json(capsys, "--design", str(design), "--controller", "cfo")
    cfo = data["controllers"]["cfo"]
    assert status == 0 and data["settings"]["design"] == "loop"
    assert data["settings"]["load"] == 500.0 and data["settings"]["observer_bandwidth"] == 300.0
    assert cfo["settings"]["min_phase_margin_deg"] == 20.0 and list(cfo["sampling"]) == ["tustin"]
    assert cfo["settings"]["provenance"]["observer"]["bandwidth"] == 300.0
    status, data, _ = _json(capsys, "--design", str(design), "--controller", "cfo", "--load", "0",
                            "--bandwidth", "450", "--pattern", "equal", "--sampling", "none")
    cfo = data["controllers"]["cfo"]
    assert data["settings"]["load"] == 0.0 and data["settings"]["pattern"] == "equal"
    assert cfo["settings"]["provenance"]["observer"]["bandwidth"] == 450.0
    assert cfo["sampling"] is None and cfo["max_sampling_period_s"] is None


def test_unstable_loop_exits_1(capsys, tmp_path):
    """A PID gain far too high: the linearised loop is unstable, a failed verdict (exit 1), not bad input."""
    design = tmp_path / "hot.toml"
    design.write_text("[design]\nextends = 'paper'\n[pid]\nkp = 1e7\nki = 1600\nkd = 0\n")
    status, data, _ = _json(capsys, "--design", str(design), "--controller", "pid", "--sampling", "none")
    assert status == 1 and data["exit_status"] == 1 and data["controllers"]["pid"]["stable"] is False
    assert main(["analyze", "closed-loop", "--design", str(design), "--controller", "pid", "--sampling", "none"]) == 1
    out = capsys.readouterr().out
    assert "UNSTABLE" in out and out.rstrip().endswith("UNSTABLE linearised closed loop: PID")


@pytest.mark.slow
def test_text_of_every_controller(capsys):
    assert main(["analyze", "closed-loop"]) == 0
    out = capsys.readouterr().out
    for c in registry.controllers():
        assert f"{c.label}: linearised closed loop STABLE" in out
    assert "theorem2: satisfied" in out and "sampled (euler): stable up to Ts" in out and "Nyquist:" in out


@pytest.mark.slow
def test_figures(capsys, tmp_path):
    from ehss_design.presentation.plots import CLOSED_LOOP_PLOTS

    status, data, _ = _json(capsys, "--controller", "cfo,pid", "--plot", str(tmp_path))
    assert status == 0 and len(data["figures"]) == 2 * len(CLOSED_LOOP_PLOTS)
    for name in CLOSED_LOOP_PLOTS:
        assert (tmp_path / f"{name}.png").stat().st_size > 1000 and (tmp_path / f"{name}.svg").exists()


def test_plot_directory_is_checked_before_any_work(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["analyze", "closed-loop", "--controller", "pid", "--plot", str(blocker)]) == 2
    assert "--plot" in capsys.readouterr().err
