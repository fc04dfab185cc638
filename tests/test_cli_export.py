"""``ehss-design export``: files that compile, JSON fields, the sampled-data gate, design-file defaults, bad input."""

import cmath
import json
import shutil
import subprocess

import pytest

from ehss_design.cli import main

CC = shutil.which("cc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c"]
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler `cc` on PATH: the generated C is not compiled")


def _export(capsys, *argv):
    status = main(["export", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def _json(capsys, *argv):
    status, out, err = _export(capsys, *argv, "--json")
    return status, json.loads(out), err


@pytest.fixture(scope="module")
def cfo_c(tmp_path_factory):
    """``export --controller cfo --sample-period 1e-4 --json`` into a fresh directory (once for the module)."""
    import contextlib
    import io

    directory = tmp_path_factory.mktemp("cfo_c")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = main(["export", "--controller", "cfo", "--sample-period", "1e-4", "--method", "zoh",
                       "--allow-inaccurate", "--language", "c", "-o", str(directory), "--json"])
    return status, json.loads(buf.getvalue()), directory


def test_json_fields(cfo_c):
    status, data, directory = cfo_c
    assert status == 0
    assert data["files"] == [str(directory / "cfo_controller.h"), str(directory / "cfo_controller.c")]
    ops = data["operations"]
    assert set(ops) == {"discrete", "generated"}
    assert {"output", "state_update", "total"} <= set(ops["generated"]) and ops["generated"]["total"] > 0
    poles = data["poles"]
    assert set(poles) == {"continuous", "discrete", "exact", "largest_difference"}
    assert len(poles["continuous"]) == len(poles["discrete"]) == len(poles["exact"]) == 4
    for p, z in zip(poles["continuous"], poles["exact"]):   # exact: exp(p Ts)
        assert abs(cmath.exp(complex(*p) * 1e-4) - complex(*z)) < 1e-12
    gate = data["stability"]
    assert gate["checked"] is True and gate["stable"] is True and gate["allowed_unstable"] is False
    assert gate["spectral_radius"] < 1 and gate["max_stable_period_s"] > 1e-4 and gate["method"] == "zoh"
    assert data["settings"]["sample_period_s"] == 1e-4 and data["settings"]["controller"] == "cfo"
    assert data["compile"].startswith("compile: cc -std=c99 -c ")


@needs_cc
def test_generated_c_compiles_warning_free(cfo_c, tmp_path):
    _, data, _ = cfo_c
    source = next(f for f in data["files"] if f.endswith(".c"))
    done = subprocess.run([CC, *FLAGS, "-o", str(tmp_path / "cfo.o"), source], capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr


@needs_cc
@pytest.mark.parametrize("controller", ["pid", "ladrc"])
def test_float_c_of_other_controllers_compiles(capsys, tmp_path, controller):
    status, data, _ = _json(capsys, "--controller", controller, "--precision", "float", "--u-max", "10",
                            "-o", str(tmp_path))
    assert status == 0 and data["precision"] == "float" and data["settings"]["u_max_V"] == 10.0
    source = next(f for f in data["files"] if f.endswith(".c"))
    done = subprocess.run([CC, *FLAGS, "-o", str(tmp_path / "out.o"), source], capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr


def test_text_lists_files_ops_poles_and_how_to_compile(capsys, tmp_path):
    status, out, _ = _export(capsys, "--controller", "pid", "-o", str(tmp_path))
    assert status == 0
    assert f"wrote {tmp_path / 'pid_controller.c'}" in out and "operations per step:" in out
    assert "controller poles: continuous" in out and "sampled-data check (euler" in out
    assert f"cc -std=c99 -c {tmp_path / 'pid_controller.c'}" in out


def test_unstable_sample_period_is_refused_with_exit_1(capsys, tmp_path):
    """CFO-BSMC is stable sampled up to ~3.4e-4 s (zoh): 5e-3 s is refused and nothing is written."""
    target = tmp_path / "build"
    status, out, err = _export(capsys, "--controller", "cfo", "--sample-period", "5e-3", "-o", str(target))
    assert status == 1 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "unstable" in lines[0] and "--allow-unstable" in lines[0]
    assert "5e-3" in lines[0] or "0.005" in lines[0]
    assert not target.exists()
    status, data, _ = _json(capsys, "--controller", "cfo", "--sample-period", "5e-3", "-o", str(target))
    assert status == 1 and data["error"]["exit_status"] == 1 and "unstable" in data["error"]["message"]
    assert not target.exists()


def test_allow_unstable_writes_with_a_warning(capsys, tmp_path):
    status, data, err = _json(capsys, "--controller", "cfo", "--sample-period", "5e-3", "--language", "python",
                              "-o", str(tmp_path), "--allow-unstable")
    assert status == 0 and "warning" in err and "unstable" in err
    assert data["files"] == [str(tmp_path / "cfo_controller.py")] and (tmp_path / "cfo_controller.py").exists()
    gate = data["stability"]
    assert gate["stable"] is False and gate["allowed_unstable"] is True and gate["spectral_radius"] >= 1
    assert gate["max_stable_period_s"] < 5e-3
    assert "from cfo_controller import CFOController" in data["compile"]


def test_defaults_come_from_the_export_table(capsys, tmp_path):
    design = tmp_path / "hw.toml"
    design.write_text('[design]\nextends = "paper"\ncontroller = "eso"\n[export]\nsample_period = 2e-4\nmethod = "tustin"\n'
                      'language = "python"\n')
    status, data, _ = _json(capsys, "--design", str(design), "-o", str(tmp_path / "out"))
    assert status == 0 and data["controller"] == "eso" and data["language"] == "python"
    assert data["settings"]["sample_period_s"] == 2e-4 and data["settings"]["method"] == "tustin"
    assert data["settings"]["design"] == "hw" and data["stability"]["method"] == "tustin"
    design.write_text('[design]\nextends = "paper"\ncontroller = "eso"\n[export]\ncontroller = "pid"\n')
    status, data, _ = _json(capsys, "--design", str(design), "-o", str(tmp_path / "out2"), "--language", "c")
    assert status == 0 and data["controller"] == "pid" and data["language"] == "c"


@pytest.mark.parametrize("argv, field", [
    (["--controller", "lqr"], "--controller"),
    (["--controller", "all"], "--controller"),
    (["--controller", "cfo,pid"], "--controller"),
    (["--sample-period", "0"], "--sample-period"),
    (["--sample-period", "x"], "--sample-period"),
    (["--u-max", "-1"], "--u-max"),
    (["--language", "python", "--precision", "float"], "--precision"),
    (["--method", "bilinear"], "--method"),
])
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, argv, field):
    target = tmp_path / "never"
    status, out, err = _export(capsys, *argv, "-o", str(target))
    lines = err.strip().splitlines()
    assert status == 2 and out == "" and len(lines) == 1 and field in lines[0]
    assert not target.exists()


def test_output_is_required_and_checked_first(capsys, tmp_path):
    status, _, err = _export(capsys, "--controller", "cfo")
    assert status == 2 and "-o/--output" in err
    blocker = tmp_path / "file"
    blocker.write_text("")
    status, _, err = _export(capsys, "--controller", "cfo", "-o", str(blocker))
    assert status == 2 and "--output" in err and "is a file" in err
