"""``examples/example.py`` (the README's Python example) runs as a script and prints what the API computes."""

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "example.py"
BANDWIDTH = 600.0   # the observer bandwidth the script sets


def test_the_script_is_short_enough_for_the_readme():
    code = [line for line in SCRIPT.read_text(encoding="utf-8").splitlines() if line.strip()]
    assert len(code) <= 32


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("example")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    # a deprecated name used by the script (the README's example) is an error: it uses the consistent API only
    done = subprocess.run([sys.executable, "-W", "error::DeprecationWarning:__main__", str(SCRIPT), str(out)], cwd=out,
                          env=env, capture_output=True, text=True, timeout=600)
    return done, out


@pytest.mark.slow
def test_the_script_runs_and_writes_the_report(run):
    done, out = run
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    for name in ("report.html", "report.md", "results.json", "design.toml"):
        assert (out / "report" / name).is_file(), name


@pytest.mark.slow
def test_the_printed_gains_are_the_closed_form_of_eq_22(run):
    done, _ = run
    line = next(l for l in done.stdout.splitlines() if l.startswith("CFO gains:"))
    gains = ast.literal_eval(re.search(r"\{.*\}", line).group(0))
    w = BANDWIDTH
    # (s + w)^2 (s + 4 w)^2 placed on eq (16): l1 = 10 w, l2 = 25 w^2, l3 = 20 w^3, lambda = 0.8 w
    expected = {"l1": 10 * w, "l2": 25 * w**2, "l3": 20 * w**3, "filter_gain": 0.8 * w}
    assert gains.keys() == expected.keys()
    for key, value in expected.items():
        assert gains[key] == pytest.approx(value, rel=1e-12), key
    assert line.endswith("stable: True")


@pytest.mark.slow
def test_the_printed_numbers_are_the_reports(run):
    done, out = run
    results = json.loads((out / "report" / "results.json").read_text(encoding="utf-8"))
    sections = results["sections"]
    line = next(l for l in done.stdout.splitlines() if l.startswith("closed loop"))
    margins = sections["closed_loop"]["cfo"]["margins"]
    assert f"phase margin {margins['phase_margin_deg']:.1f} deg" in line
    assert line.startswith("closed loop stable: True")
    assert sections["gains"]["cfo"]["gains"]["l1"] == pytest.approx(10 * BANDWIDTH, rel=1e-12)
    mae, largest = (float(v) for v in re.search(r"MAE (\S+) m, max \|e1\| (\S+) m", done.stdout).groups())
    assert 0 < mae <= largest   # a mean of |e1| never exceeds its largest value


def test_the_deprecation_filter_of_the_run_does_fail_on_an_old_name():
    """The ``-W error::DeprecationWarning:__main__`` the script runs under refuses a deprecated name it uses."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    old = "from ehss_design.design import Design; Design.paper().nominal_model()"
    done = subprocess.run([sys.executable, "-W", "error::DeprecationWarning:__main__", "-c", old], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "DeprecationWarning" in done.stderr and "nominal_model" in done.stderr
    new = "from ehss_design.design import Design; Design.paper().nominal_model"
    done = subprocess.run([sys.executable, "-W", "error::DeprecationWarning:__main__", "-c", new], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
