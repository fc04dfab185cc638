"""``ehss-design sweep`` end to end (small: 2 bandwidths, 2 draws, 0.05 s), resume, design files, bad input."""

import json

import pytest

from ehss_design.cli import main
from ehss_design.studies.sweep import load_sweep

SMALL = ["--bandwidth", "300,600", "--uncertainty", "m=uniform:10%", "--draws", "2", "--duration", "0.05",
         "--quiet"]


def _sweep(capsys, *argv):
    status = main(["sweep", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.mark.slow
def test_end_to_end_json_files_and_figures(capsys, tmp_path):
    out_dir, plot_dir = tmp_path / "sweep", tmp_path / "figures"
    status, out, _ = _sweep(capsys, "--controller", "cfo,pid", *SMALL, "-o", str(out_dir), "--plot", str(plot_dir),
                            "--json")
    data = json.loads(out)
    assert status == 0 and data["exit_status"] == 0 and data["complete"] is True
    assert "runs" not in data                                 # the runs are in the directory's files
    assert data["settings"]["axes"] == {"observer.bandwidth": [300.0, 600.0]}
    assert data["settings"]["controllers"] == ["cfo", "pid"] and data["settings"]["draws_per_point"] == 2
    # PID's explicit gains do not follow the observer bandwidth: one point, run once
    assert data["total"] == 2 * 2 + 1 * 2
    groups = {(g["controller"], g["grid"]["observer.bandwidth"]) for g in data["summary"]}
    assert groups == {("cfo", 300.0), ("cfo", 600.0), ("pid", None)}
    for name in ("sweep.toml", "sweep.json", "runs.jsonl", "runs.csv", "summary.json"):
        assert (out_dir / name).exists(), name
    loaded = load_sweep(out_dir)
    assert loaded.complete and len(loaded.rows) == data["total"]
    names = {p.rsplit("/", 1)[-1] for p in data["figures"]}
    assert {"sweep_mae.svg", "sweep_mae.png", "sweep_mae_histograms.png", "sweep_stability_margin.png"} <= names
    # the summary table: one line per controller and grid point
    status, out, _ = _sweep(capsys, "--controller", "cfo,pid", *SMALL, "-o", str(out_dir), "--resume")
    lines = out.splitlines()
    assert status == 0 and lines[0].split()[:5] == ["controller", "omega", "runs", "failed", "invalid"]
    rows = [line.split() for line in lines[1:4]]
    assert [r[:2] for r in rows] == [["cfo", "300"], ["cfo", "600"], ["pid", "-"]]
    assert "6 runs in" in out and "complete" in out and str(out_dir) in out


@pytest.mark.slow
def test_design_file_sweep_and_overwrite(capsys, tmp_path):
    """[sweep] and [uncertainty] of the design give the defaults; an existing sweep needs --resume or --overwrite."""
    design = tmp_path / "study.toml"
    design.write_text('[design]\nextends = "paper"\n[sweep]\ncontrollers = ["eso"]\nbandwidth = [200, 400]\nduration = 0.05\nmargins = false\n'
                      '[uncertainty]\ndraws = 2\nbeta_e = "normal:5%"\n')
    out_dir = tmp_path / "s"
    status, out, _ = _sweep(capsys, "--design", str(design), "-o", str(out_dir), "--quiet", "--json")
    data = json.loads(out)
    assert status == 0 and data["settings"]["design"] == "study" and data["settings"]["controllers"] == ["eso"]
    assert data["settings"]["axes"]["observer.bandwidth"] == [200.0, 400.0] and data["total"] == 4
    assert data["settings"]["uncertainty"]["distributions"] == {"beta_e": {"distribution": "normal",
                                                                           "percent": 5.0}}
    assert data["settings"]["margins"] is False
    status, _, err = _sweep(capsys, "--design", str(design), "-o", str(out_dir), "--quiet")
    assert status == 2 and "holds a sweep already" in err
    status, out, _ = _sweep(capsys, "--design", str(design), "-o", str(out_dir), "--quiet", "--overwrite",
                            "--bandwidth", "300", "--json")
    data = json.loads(out)
    assert status == 0 and data["settings"]["axes"]["observer.bandwidth"] == [300.0] and data["total"] == 2


def test_resume_and_overwrite_are_refused_together(capsys, tmp_path):
    status, out, err = _sweep(capsys, *SMALL, "-o", str(tmp_path / "s"), "--resume", "--overwrite")
    assert status == 2 and out == "" and "--resume" in err and "--overwrite" in err
    assert not (tmp_path / "s").exists()


def test_output_is_required_and_checked_before_any_run(capsys, tmp_path):
    status, _, err = _sweep(capsys, *SMALL)
    assert status == 2 and "-o/--output" in err
    blocker = tmp_path / "file"
    blocker.write_text("")
    status, _, err = _sweep(capsys, *SMALL, "-o", str(blocker))
    assert status == 2 and "is a file" in err
    status, _, err = _sweep(capsys, *SMALL, "-o", str(tmp_path / "ok"), "--plot", str(blocker / "x"))
    assert status == 2 and "--plot" in err and not (tmp_path / "ok").exists()


@pytest.mark.parametrize("argv, field", [
    (["--bandwidth", "600,300"], "--bandwidth"),
    (["--gain", "k9=1:2:2"], "k9"),
    (["--gain", "k3"], "--gain"),
    (["--gain", "k3=1,2", "--gain", "k3=3,4"], "--gain"),
    (["--uncertainty", "m=foo"], "uncertainty.m"),
    (["--uncertainty", "mass=uniform:10%"], "mass"),
    (["--draws", "1.5"], "--draws"),
    (["--seed", "-1"], "--seed"),
    (["--duration", "0"], "--duration"),
    (["--scenario", "nope"], "scenario"),
    (["--controller", "lqr"], "--controller"),
    (["--workers", "2"], "--workers"),
    (["--dask", "local", "--workers", "0"], "--workers"),
])
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, argv, field):
    target = tmp_path / "never"
    status, out, err = _sweep(capsys, "--duration", "0.05", "--quiet", "-o", str(target), *argv)
    lines = err.strip().splitlines()
    assert status == 2 and out == "" and len(lines) == 1 and field in lines[0], err
    assert not target.exists()


def test_gain_axis(capsys, tmp_path):
    status, out, _ = _sweep(capsys, "--controller", "cfo", "--bandwidth", "450", "--gain", "k3=100,300",
                            "--duration", "0.05", "--no-margins", "--quiet", "-o", str(tmp_path / "g"), "--json")
    data = json.loads(out)
    assert status == 0 and data["settings"]["axes"] == {"observer.bandwidth": [450.0], "bsmc.k3": [100.0, 300.0]}
    assert [g["grid"]["bsmc.k3"] for g in data["summary"]] == [100.0, 300.0]
