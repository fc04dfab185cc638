"""``ehss-design gains``, ``check`` and ``derive`` through ``cli.main`` and one real subprocess."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from ehss_design import cli
from ehss_design.design import Design

ROOT = Path(__file__).resolve().parent.parent

#: Section 4's gains at omega = 450 rad/s (the paper's lambda is ``filter_gain``).
SECTION4_CFO = {"l1": 4.5e3, "l2": 5.0625e6, "l3": 1.8225e9, "filter_gain": 360.0}
SECTION4_ESO = {"le1": 4.5e3, "le2": 6.6825e6, "le3": 3.645e9, "le4": 6.561e11}

#: The symbols ``derive`` may use (issue 2), plus the plant's own x2 and df_d in F and the jerk.
ALLOWED = {"s", "omega", "l1", "l2", "l3", "lam", "le1", "le2", "le3", "le4", "m", "A", "B",
           "beta_e", "V_t", "C_t", "k_t", "P_s", "P_L", "u", "f_d", "x2", "df_d"}


def run(argv, capsys):
    """``cli.main(argv)`` -> (status, stdout, stderr); argparse exits count as a status."""
    try:
        status = cli.main(argv)
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


def run_json(argv, capsys, status=0):
    got, out, err = run([*argv, "--json"], capsys)
    assert got == status, err
    return json.loads(out)


def test_gains_paper_450_are_section_4(capsys):
    data = run_json(["gains", "--observer", "cfo", "--bandwidth", "450"], capsys)
    printed = SECTION4_CFO
    assert set(data["gains"]) == {"l1", "l2", "l3", "filter_gain"}
    for key in data["gains"]:
        assert data["gains"][key] == pytest.approx(printed[key], rel=1e-12)
    assert data["poles"] == [[-450.0, 0.0], [-450.0, 0.0], [-1800.0, 0.0], [-1800.0, 0.0]]
    np.testing.assert_allclose(data["polynomial"], np.poly([-450, -450, -1800, -1800]), rtol=1e-12)
    assert data["stable"] is True and data["unique"] is True


def test_gains_eso(capsys):
    data = run_json(["gains", "--observer", "eso", "--bandwidth", "450", "--pattern", "paper"], capsys)
    assert data["gains"] == pytest.approx(SECTION4_ESO, rel=1e-12)


@pytest.mark.parametrize("pattern", ["equal", "butterworth"])
@pytest.mark.parametrize("observer", ["cfo", "eso"])
def test_gains_patterns(pattern, observer, capsys):
    data = run_json(["gains", "--observer", observer, "--bandwidth", "200", "--pattern", pattern], capsys)
    poles = np.array([complex(*p) for p in data["poles"]])
    np.testing.assert_allclose(abs(poles), 200.0, rtol=1e-12)
    np.testing.assert_allclose(data["polynomial"], np.poly(poles).real, rtol=1e-9)
    assert data["stable"] is True


def test_gains_from_poles_with_leading_minus(capsys):
    data = run_json(["gains", "--poles", "-450,-450,-1800,-1800"], capsys)
    assert data["gains"] == pytest.approx(SECTION4_CFO, rel=1e-12)
    assert data["pattern"] is None and data["bandwidth"] is None
    data = run_json(["gains", "--observer", "eso", "--poles=-300+400j,-300-400j,-900,-1200"], capsys)
    np.testing.assert_allclose([1, *data["gains"].values()],
                               np.poly([-300 + 400j, -300 - 400j, -900, -1200]).real, rtol=1e-12)


def test_gains_text_output(capsys):
    status, out, _ = run(["gains", "--bandwidth", "450"], capsys)
    assert status == 0 and "filter_gain = 360" in out and "stable: yes" in out


def test_law_gains_from_a_bandwidth(capsys):
    """gains --controller bsmc|pid|ladrc: poles placed where the bandwidth says (default: the design's
    observer bandwidth / 10)."""
    data = run_json(["gains", "--controller", "bsmc", "--bandwidth", "50"], capsys)
    poles = sorted(complex(*p).real for p in data["poles"])
    np.testing.assert_allclose(poles, [-2000.0, -200.0, -50.0], rtol=1e-9)
    assert data["theorem2"]["satisfied"] is True and data["gains"]["c1"] == pytest.approx(20.0)
    assert run_json(["gains", "--controller", "bsmc"], capsys)["bandwidth"] == 45.0
    data = run_json(["gains", "--controller", "ladrc", "--bandwidth", "30", "--observer-bandwidth", "300",
                     "--order", "3"], capsys)
    g = data["gains"]
    np.testing.assert_allclose([g["beta1"], g["beta2"], g["beta3"], g["beta4"]],
                               [4 * 300, 6 * 300 ** 2, 4 * 300 ** 3, 300 ** 4], rtol=1e-12)
    np.testing.assert_allclose([g["kp"], g["kv"], g["ka"]], [30 ** 3, 3 * 30 ** 2, 3 * 30], rtol=1e-12)
    assert data["order"] == 3 and data["order_from"] == "--order" and len(data["poles"]) == 7
    # 300 rad/s is below half the resonance (1780 rad/s): the rule takes order 1, b0 = -R2/R1, (s + w)^2 and s + w_c
    data = run_json(["gains", "--controller", "ladrc", "--bandwidth", "30", "--observer-bandwidth", "300"], capsys)
    model = Design.paper().nominal_model
    assert data["order"] == 1 and data["order_from"] == "rule" and set(data["gains"]) == {"beta1", "beta4", "kp", "b0"}
    np.testing.assert_allclose([data["gains"][k] for k in ("beta1", "beta4", "kp", "b0")],
                               [2 * 300, 300 ** 2, 30, -model.R2 / model.R1], rtol=1e-12)
    assert sorted(complex(*p).real for p in data["poles"]) == [-300.0, -300.0, -30.0]
    data = run_json(["gains", "--controller", "pid", "--bandwidth", "10"], capsys)
    assert data["rule"]["loop_gain"] == 10.0 and data["rule"]["capped"] is False
    assert data["gains"]["kp"] == pytest.approx(10.0 / data["rule"]["velocity_gain"], rel=1e-12)
    assert all(complex(*p).real < 0 for p in data["poles"])


def test_check_still_reads_lambda_with_a_deprecation_line(capsys):
    """``lambda=`` (0.2's spelling of filter_gain) works one more release: same result, one warning line."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("default", DeprecationWarning)
        old = run(["check", "--gains", "l1=3,l2=1,l3=10,lambda=2", "--json"], capsys)
    new = run(["check", "--gains", "l1=3,l2=1,l3=10,filter_gain=2", "--json"], capsys)
    assert old[0] == new[0] == 1 and json.loads(old[1]) == json.loads(new[1])
    assert "DeprecationWarning" in old[2] and "filter_gain=" in old[2] and new[2] == ""


def test_check_keys_and_counterexample(capsys):
    """An unstable observer is a failed verdict: exit status 1, the data still printed."""
    data = run_json(["check", "--observer", "cfo", "--gains", "l1=3,l2=1,l3=10,filter_gain=2"], capsys, status=1)
    assert set(data) >= {"stable", "routh_first_column", "conditions", "roots"}
    assert data["stable"] is False
    assert all(set(c) == {"expression", "value", "satisfied"} for c in data["conditions"])
    roots = np.array([complex(*r) for r in data["roots"]])
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(np.roots([1, 3, 7, 12, 20])))
    status, out, err = run(["check", "--gains", "l1=3,l2=1,l3=10,filter_gain=2"], capsys)
    assert status == 1 and "NOT stable" in out and err == ""


def test_check_eso_stable_and_lam_alias(capsys):
    import warnings

    data = run_json(["check", "--observer", "eso", "--gains",
                     "le1=4500,le2=6.6825e6,le3=3.645e9,le4=6.561e11"], capsys)
    assert data["stable"] is True and all(c["satisfied"] for c in data["conditions"])
    with warnings.catch_warnings():
        warnings.simplefilter("default", DeprecationWarning)   # lam= is deprecated like lambda=
        data = run_json(["check", "--gains", "l1=4500,l2=5.0625e6,l3=1.8225e9,lam=360"], capsys)
    assert data["stable"] is True and data["gains"]["filter_gain"] == 360.0
    status, _, err = run(["check", "--gains", "l1=4500,l2=5.0625e6,l3=1.8225e9,lam=360,filter_gain=360"], capsys)
    assert status == 2 and "not both" in err


def test_derive(capsys):
    data = run_json(["derive"], capsys)
    assert set(data) >= {"plant", "plant_numeric", "characteristic_polynomials", "routh_conditions"}
    texts = list(data["plant"].values()) + list(data["characteristic_polynomials"].values())
    texts += [c for conds in data["routh_conditions"].values() for c in conds]
    for text in texts:
        names = {str(x) for x in sp.sympify(text).free_symbols}
        assert names <= ALLOWED, (text, names - ALLOWED)
    l1, l2, l3, lam, s = sp.symbols("l1 l2 l3 lam s")
    cfo = sp.sympify(data["characteristic_polynomials"]["cfo"])
    assert sp.expand(cfo - (s**4 + l1 * s**3 + (l2 + lam * l1) * s**2 + (l3 + lam * l2) * s + lam * l3)) == 0
    assert data["plant_numeric"]["natural_frequency"] == pytest.approx(1797.8726857179286, rel=1e-12)


def test_derive_with_design(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("[plant]\nm = 60.0\n")
    data = run_json(["derive", "--design", str(f)], capsys)
    base = run_json(["derive"], capsys)
    assert data["plant_numeric"]["natural_frequency"] == pytest.approx(
        base["plant_numeric"]["natural_frequency"] / np.sqrt(2), rel=1e-3)  # omega_h ~ 1/sqrt(m)


@pytest.mark.parametrize("argv, word", [
    (["gains", "--bandwidth", "0"], "bandwidth"),
    (["gains", "--bandwidth", "-450"], "bandwidth"),
    (["gains", "--bandwidth", "nan"], "bandwidth"),
    (["gains", "--bandwidth", "inf"], "bandwidth"),
    (["gains", "--bandwidth", "fast"], "bandwidth"),
    (["gains", "--observer", "pid"], "observer"),
    (["gains", "--pattern", "chebyshev"], "pattern"),
    (["gains", "--poles", "-1,-2,-3"], "--poles"),
    (["gains", "--poles", "-1,-2,x,-4"], "--poles"),
    (["gains", "--poles", "-1+1j,-1,-2,-3"], "conjugate"),
    (["gains", "--poles", "1,2,3,4", "--observer", "eso"], "--poles"),
    (["gains", "--poles", "-1,-2,-3,-4", "--bandwidth", "5"], "--poles"),
    (["check", "--gains", "l1=1,l2=2,l3=3"], "filter_gain"),
    (["check", "--gains", "l1=1,l2=2,l3=3,filter_gain=4,l4=5"], "l4"),
    (["check", "--gains", "l1=1,l2=2,l3=3,filter_gain=four"], "filter_gain"),
    (["check", "--gains", "l1=1,l2=2,l3=3,filter_gain=-4"], "filter_gain"),
    (["check", "--gains", "l1=1,l2=2,l3=3,filter_gain=nan"], "filter_gain"),
    (["check", "--observer", "eso", "--gains", "le1=1,le2=2,le3=3"], "le4"),
    (["check", "--gains", "l1"], "l1"),
    (["check"], "--gains"),
    (["gains", "--controller", "bsmc", "--bandwidth", "0.01"], "--bandwidth"),
    (["gains", "--controller", "pid", "--pattern", "equal"], "--pattern"),
    (["gains", "--observer-bandwidth", "300"], "--observer-bandwidth"),
    (["gains", "--controller", "lqr"], "--controller"),
])
def test_bad_input_is_one_line_and_status_2(argv, word, capsys):
    status, out, err = run(argv, capsys)
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in err


@pytest.mark.parametrize("command", ["gains", "derive"])
def test_malformed_or_missing_design_file(command, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant\nm = ")
    utf16 = tmp_path / "utf16.toml"
    utf16.write_bytes("[plant]\nm = 30\n".encode("utf-16"))
    for path, word in ((bad, "malformed"), (tmp_path / "none.toml", "does not exist"), (utf16, "UTF-8")):
        status, _, err = run([command, "--design", str(path)], capsys)
        assert status == 2 and len(err.strip().splitlines()) == 1 and word in err


@pytest.mark.slow
def test_console_script_subprocess():
    exe = shutil.which("ehss-design")
    assert exe, "the ehss-design console script is not installed (pip install -e '.[test]')"
    env = dict(os.environ, PYTHONPATH=str(ROOT))      # this checkout, whichever one is installed
    done = subprocess.run([exe, "gains", "--bandwidth", "450", "--json"], capture_output=True,
                          text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["gains"]["filter_gain"] == pytest.approx(360.0)
    done = subprocess.run([exe, "check", "--gains", "l1=1"], capture_output=True, text=True, timeout=300,
                          env=env)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
