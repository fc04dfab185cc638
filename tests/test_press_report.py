"""A design that is not the paper's (issue 16): ``examples/press.toml``, a 500 kg press, end to end.

The fast test loads the file: its plant is far heavier than the paper's, its
scenarios are the sized ones and every controller's gains come from its
bandwidths. The slow tests build the report once through the CLI and check,
each against numbers derived here from the file and the documented rules
(never from the code's own run):

* no comparison with the paper anywhere (no audit, none of Table 2's printed
  numbers, the word "paper" only as the observer pattern's name or in a
  citation of an equation's number);
* the simulated scenarios are the sizing rule's, re-derived from the stroke,
  ``P_s A`` and the tracking bandwidth (the slowest root of the tracking
  polynomial of the reported gains);
* the gains are the bandwidth rules' (tracking polynomial roots on the pattern,
  the observers' closed forms, Gao's LADRC, the velocity-gain PID from the
  plant's physics);
* every requirement of the file is in the summary with its measured value, which
  is the number the report's own analysis or run shows, and its verdict;
* an impossible requirement makes ``report`` exit 1 and the summary says FAILED.
"""

import contextlib
import html as html_module
import io
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from ehss_design.cli import main
from ehss_design.design import Design, registry
from ehss_design.studies.printed import PRINTED

ROOT = Path(__file__).resolve().parents[1]
PRESS = ROOT / "examples" / "press.toml"
BUILT_IN = ("pid", "eso", "cfo", "ladrc")


def _raw():
    return tomllib.loads(PRESS.read_text(encoding="utf-8"))


# ----------------------------------------------------------------------------- independent rules

def _tracking_roots(g) -> np.ndarray:
    """Roots of (s + k3)(s^2 + (k1 + k2 + c2) s + k1 k2 + c2 k1 + c1 + 1), the BSMC tracking polynomial."""
    quadratic = [1.0, g["k1"] + g["k2"] + g["c2"], g["k1"] * g["k2"] + g["c2"] * g["k1"] + g["c1"] + 1.0]
    return np.sort(np.roots(np.polymul([1.0, g["k3"]], quadratic)).real)


def _expected_scenarios(stroke, capacity, bandwidth, plant=None, u_max=math.inf):
    """The sizing rule as documented (model/scenarios.py, sized_scenarios), written out here.

    The sine's amplitude is a quarter of the stroke unless its peak velocity would exceed half the
    flow-limited velocity k_t u_max sqrt(P_s - P_peak)/A at its peak load pressure (0.4 P_s A plus the
    inertia and friction of the quarter-stroke sine, over A); the load is unchanged while the peak force
    stays within 2/3 P_s A.
    """
    rise = 10.0 / bandwidth
    w = bandwidth / 10.0
    period = 2 * np.pi / w
    amplitude = 0.25 * stroke
    if plant is not None and math.isfinite(u_max):
        peak = (0.4 * capacity + plant["m"] * amplitude * w ** 2 + plant["B"] * amplitude * w) / plant["A"]
        assert peak * plant["A"] <= 2 / 3 * capacity
        amplitude = min(amplitude, 0.5 * plant["k_t"] * u_max * math.sqrt(plant["P_s"] - peak) / plant["A"] / w)
    return {
        "step": {"amplitude": 0.1 * stroke, "rise": rise, "t0": 0.1, "load": 0.1 * capacity,
                 "duration": 0.1 + 6 * rise},
        # faded in over the first period T by (1 + tanh(k (t - T/2)))/2, k T = ln(999)
        "sine": {"x_d": lambda t: amplitude * 0.5 * (1 + np.tanh(np.log(999.0) / period * (t - period / 2)))
                 * np.sin(w * t),
                 "f_d": lambda t: capacity * (0.1 + 0.3 * np.sin(w * t)),
                 "duration": 3 * period},
    }


def _check_scenario(scenario: dict, expected: dict):
    t = sp.Symbol("t")
    times = np.linspace(0.0, 5.0, 41)

    def smooth_step(time, t0, duration):   # the documented form, written out here
        return (1 + sp.tanh(sp.log(999) / duration * (time - t0 - duration / 2))) / 2

    def values(text):
        expr = sp.sympify(text, locals={"t": t, "smooth_step": smooth_step})
        return np.broadcast_to(sp.lambdify(t, expr, "numpy")(times), times.shape)

    if scenario["name"] == "step":
        traj = scenario["trajectory"]
        assert traj["kind"] == "smooth_step" and values(scenario["x_d"]).tolist() == [0.0] * times.size
        params = traj["parameters"]
        assert params["amplitude"] == pytest.approx(expected["amplitude"], rel=1e-12)
        assert params["duration"] == pytest.approx(expected["rise"], rel=1e-9)
        assert params["t0"] == pytest.approx(expected["t0"], rel=1e-12)
        np.testing.assert_allclose(values(scenario["f_d"]), expected["load"], rtol=1e-12)
    else:
        # (the bandwidth may come from polynomial roots: compare to 1e-9 of each signal's amplitude)
        x_d, f_d = expected["x_d"](times), expected["f_d"](times)
        np.testing.assert_allclose(values(scenario["x_d"]), x_d, rtol=0, atol=1e-9 * np.max(np.abs(x_d)))
        np.testing.assert_allclose(values(scenario["f_d"]), f_d, rtol=0, atol=1e-9 * np.max(np.abs(f_d)))
    np.testing.assert_allclose(values(scenario["perturbation"]), 0.1 * np.sin(np.pi * times), atol=1e-15)
    assert scenario["duration"] == pytest.approx(expected["duration"], rel=1e-9)


def _pid_rule(plant: dict, bandwidth: float, integral_ratio: float = 5.0) -> dict:
    """The velocity-gain rule from the plant's physics at rest (eqs 1-3 linearised, not the jerk form).

    ``x1/u = K_v / (s (s^2/w_h^2 + 2 zeta s/w_h + 1))`` with ``c = 4 beta_e/V_t``:
    ``K_v = k_t sqrt(P_s) A / (A^2 + B C_t)``, ``w_h^2 = c (A^2 + B C_t)/m``,
    ``2 zeta w_h = B/m + c C_t``; loop gain ``min(omega_c, zeta w_h)``.
    """
    p = plant
    c = 4 * p["beta_e"] / p["V_t"]
    velocity_gain = p["k_t"] * math.sqrt(p["P_s"]) * p["A"] / (p["A"] ** 2 + p["B"] * p["C_t"])
    wh = math.sqrt(c * (p["A"] ** 2 + p["B"] * p["C_t"]) / p["m"])
    zeta = (p["B"] / p["m"] + c * p["C_t"]) / (2 * wh)
    loop_gain = min(bandwidth, zeta * wh)
    kp = loop_gain / velocity_gain
    return {"kp": kp, "ki": kp * loop_gain / integral_ratio, "kd": 0.0}


# ----------------------------------------------------------------------------- the file (fast)

def test_the_press_is_a_heavier_actuator_with_sized_scenarios_and_bandwidth_gains():
    raw = _raw()
    design, paper = Design.load(PRESS), Design.paper()
    assert design.plant.m >= 10 * paper.plant.m and design.plant.force_capacity > 5 * paper.plant.force_capacity
    assert not design.is_paper and design.controller == "cfo"
    # no scenario tables: the sized ones, from the file's stroke, P_s A and [bsmc] bandwidth
    assert "scenario" not in raw and design.scenario_names == ("step", "sine")
    plant = raw["plant"]
    expected = _expected_scenarios(plant["stroke"], plant["P_s"] * plant["A"], raw["bsmc"]["bandwidth"], plant,
                                   raw["simulation"]["u_max"])
    for scenario in design.scenarios:
        _check_scenario(scenario.to_dict(), expected[scenario.name])
    # no explicit gains in the file: every controller's come from a bandwidth, and differ from the paper's
    assert not {"k1", "k2", "k3", "c1", "c2"} & set(raw["bsmc"]) and not {"kp", "ki", "kd"} & set(raw["pid"])
    for name in BUILT_IN:
        gains = design.gains(name)
        assert gains.values != paper.gains(name).values, name
        methods = [part["method"] for part in gains.provenance.values()]
        assert methods and "explicit" not in methods, (name, methods)
    bsmc = design.gains("cfo").values
    np.testing.assert_allclose(_tracking_roots(bsmc), [-1200.0, -120.0, -30.0], rtol=1e-9)
    assert design.gains("pid").values == pytest.approx(_pid_rule(plant, raw["pid"]["bandwidth"]), rel=1e-9)


# ----------------------------------------------------------------------------- the report (slow)

def _cli(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(list(argv))
    return status, out.getvalue()


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The press report, built once through the CLI (``report --design examples/press.toml -o DIR --json``)."""
    directory = tmp_path_factory.mktemp("press") / "press"
    status, out = _cli("report", "--design", str(PRESS), "-o", str(directory), "--quiet", "--json")
    data = json.loads(out)
    assert status == 0 and data["exit_status"] == 0, data
    results = json.loads((directory / "results.json").read_text(encoding="utf-8"))
    return {"directory": directory, "cli": data, "results": results,
            "md": (directory / "report.md").read_text(encoding="utf-8"),
            "html": (directory / "report.html").read_text(encoding="utf-8")}


def _summary_section(md: str) -> str:
    """The Markdown report's summary section."""
    found = re.search(r"^## (?:\d+\. )?Summary\n(.*?)^## ", md, flags=re.S | re.M)
    assert found, "no summary section"
    return found.group(1)


def _visible_html(html: str) -> str:
    """The HTML's text: no figures (data URIs), no tags, no style sheet."""
    html = re.sub(r"<style.*?</style>", " ", html, flags=re.S)
    html = re.sub(r"data:[^\"']+", " ", html)
    return html_module.unescape(re.sub(r"<[^>]+>", " ", html))


def _normalised(text: str) -> str:
    return re.sub(r"\s+", " ", text.replace("|", " ").replace("`", " ").replace("*", " "))


#: The only admissible uses of the word "paper" in a report about another design: the observer pole
#: pattern's name (``[observer] pattern = "paper"``) and a citation of an equation by its number (the
#: definition of an index). Anything else -- Table 2, a figure, printed values, "as in the paper" -- is a
#: comparison with the paper, which belongs to the audit.
ALLOWED_PAPER = (r"pattern:? paper\b", r"\bpaper pattern", r"paper's eqs? \(\d+\)")


def _numbers(value):
    if isinstance(value, bool):
        return
    if isinstance(value, (int, float)):
        yield float(value)
    elif isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, list):
        for v in value:
            yield from _numbers(v)


def _strings(value, key=None):
    if isinstance(value, str):
        yield key, value
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from _strings(k, None)
            yield from _strings(v, k)
    elif isinstance(value, list):
        for v in value:
            yield from _strings(v, key)


@pytest.mark.slow
def test_the_report_makes_no_comparison_with_the_paper(report):
    directory, results = report["directory"], report["results"]
    # no audit files, no audit data
    assert not (directory / "audit.html").exists() and not (directory / "audit.md").exists()
    assert results["meta"]["audit"] is False and "audit" not in results and report["cli"]["audit"] is False
    assert results["sections"]["summary"]["audit_checks"] == []
    # none of Table 2's printed numbers (nor the printed improvements): in results.json exactly, in the
    # text as the audit would show them (4 to 6 significant figures, or as printed)
    printed = [v for c in ("pid", "eso", "cfo") for v in PRINTED[f"Table 2: {c}"].values()]
    printed += [v for k, v in PRINTED.items() if "improvement" in k]
    numbers = set(_numbers(results))
    assert not numbers & set(printed)
    texts = {"report.md": report["md"], "report.html": _visible_html(report["html"])}
    for name, text in texts.items():
        for value in printed:
            for form in {f"{value:.4g}", f"{value:.5g}", f"{value:.6g}", repr(value)}:
                assert not re.search(rf"(?<![\d.]){re.escape(form)}(?!\d)", text), (name, value, form)
    # no words of a comparison, and "paper" only in the admissible uses
    for name, text in texts.items():
        plain = _normalised(text)
        for word in ("audit", "printed", "table 2", "figure 1", "as in the paper", "the paper reports", "ours"):
            assert word not in plain.lower(), (name, word)
        rest = plain
        for pattern in ALLOWED_PAPER:
            rest = re.sub(pattern, " ", rest, flags=re.I)
        leftover = [rest[max(0, m.start() - 60):m.end() + 60] for m in re.finditer("paper", rest, flags=re.I)]
        assert not leftover, (name, leftover)
    for key, text in _strings(results):
        if "paper" in text.lower():
            assert (key == "pattern" and text == "paper") or re.search(r"paper's eqs? \(\d+\)", text) \
                or re.fullmatch(r".*pattern:? paper\b.*", text), (key, text)


@pytest.mark.slow
def test_the_simulated_scenarios_are_the_sized_ones(report):
    raw, results = _raw(), report["results"]
    # the tracking bandwidth: the slowest root of the tracking polynomial of the reported CFO-BSMC gains
    bandwidth = float(np.min(np.abs(_tracking_roots(results["sections"]["gains"]["cfo"]["gains"]))))
    assert bandwidth == pytest.approx(raw["bsmc"]["bandwidth"], rel=1e-9)
    plant = raw["plant"]
    expected = _expected_scenarios(plant["stroke"], plant["P_s"] * plant["A"], bandwidth, plant,
                                   raw["simulation"]["u_max"])
    simulation = results["sections"]["simulation"]
    assert set(simulation) - {"options"} == {"step", "sine"}
    for name, scenario_set in simulation.items():
        if name == "options":
            continue
        _check_scenario(scenario_set["scenario"], expected[name])
        assert set(scenario_set["controllers"]) == set(registry.names())
        for run in scenario_set["controllers"].values():
            assert run["scenario"] == scenario_set["scenario"]
            # the run covers the scenario's duration, to a whole number of output periods
            period = run["settings"]["output_period_s"]
            assert expected[name]["duration"] - period - 1e-12 <= run["settings"]["duration_s"] \
                <= expected[name]["duration"] + 1e-12
    # the validity of the runs uses the press's stroke: the step moves the piston by 0.1 stroke from the
    # centre, so CFO-BSMC (which tracks it to a fraction of a millimetre) reaches 0.2 of the half stroke
    step = simulation["step"]["controllers"]["cfo"]
    assert step["validity"]["max_abs_x_p_over_half_stroke"] == pytest.approx(0.2, abs=1e-3)


@pytest.mark.slow
def test_the_reported_gains_are_the_bandwidth_rules(report):
    raw, gains = _raw(), report["results"]["sections"]["gains"]
    wc, wo = raw["bsmc"]["bandwidth"], raw["observer"]["bandwidth"]
    for name in ("cfo", "eso"):
        g = gains[name]["gains"]
        np.testing.assert_allclose(_tracking_roots(g), [-40 * wc, -4 * wc, -wc], rtol=1e-9)
        assert g["c1"] == pytest.approx(0.4 * wc, rel=1e-12) and g["c2"] == pytest.approx(20 * g["k2"], rel=1e-12)
    # the observers on the paper's pattern (s + w)^2 (s + 4w)^2: CFO eq (22), ESO eq (21) with lambda = 0
    cfo = gains["cfo"]["gains"]
    np.testing.assert_allclose([cfo["l1"], cfo["l2"], cfo["l3"], cfo["filter_gain"]],
                               [10 * wo, 25 * wo ** 2, 20 * wo ** 3, 0.8 * wo], rtol=1e-12)
    cfo_polynomial = [1.0, cfo["l1"], cfo["l2"] + cfo["filter_gain"] * cfo["l1"],
                      cfo["l3"] + cfo["filter_gain"] * cfo["l2"], cfo["filter_gain"] * cfo["l3"]]
    np.testing.assert_allclose(cfo_polynomial, np.poly([-wo, -wo, -4 * wo, -4 * wo]), rtol=1e-12)
    eso = gains["eso"]["gains"]
    np.testing.assert_allclose([eso["le1"], eso["le2"], eso["le3"], eso["le4"]],
                               [10 * wo, 33 * wo ** 2, 40 * wo ** 3, 16 * wo ** 4], rtol=1e-12)
    # LADRC: Gao's parameterisation at the file's two bandwidths
    lo, lc = raw["ladrc"]["observer_bandwidth"], raw["ladrc"]["bandwidth"]
    ladrc = gains["ladrc"]["gains"]
    np.testing.assert_allclose([ladrc[k] for k in ("beta1", "beta2", "beta3", "beta4", "kp", "kv", "ka")],
                               [4 * lo, 6 * lo ** 2, 4 * lo ** 3, lo ** 4, lc ** 3, 3 * lc ** 2, 3 * lc], rtol=1e-12)
    assert gains["pid"]["gains"] == pytest.approx(_pid_rule(raw["plant"], raw["pid"]["bandwidth"]), rel=1e-9)


@pytest.mark.slow
def test_every_requirement_is_checked_with_its_measured_value(report):
    raw, sections = _raw(), report["results"]["sections"]
    checks = sections["summary"]["requirements"]
    required = raw["requirements"]
    closed = sections["closed_loop"]["cfo"]
    simulation = sections["simulation"]
    # where each requirement's measured value is shown elsewhere in the report, and its direction
    # the margins at their worst over the operating envelope (or at rest, where that is worse)
    envelope = sections["summary"]["limits"]["controllers"]["cfo"]["envelope_margins"]
    sources = {
        "phase_margin_deg": [(min(closed["margins"]["phase_margin_deg"], envelope["phase_margin_deg"]["worst"]), ">=")],
        "disk_margin_deg": [(min(closed["margins"]["disk_phase_margin_deg"],
                                 envelope["disk_phase_margin_deg"]["worst"]), ">=")],
        "sensitivity_peak": [(max(closed["margins"]["sensitivity_peak"], envelope["sensitivity_peak"]["worst"]), "<=")],
        "noise_gain": [(closed["noise_gain"], "<=")],
        # the phase margin at rest, and stability over the operating envelope with the computation delay
        "sampling_period": [(min(closed["sampling"][closed["sampling_method"]]["max_period_for_phase_margin_s"],
                                 sections["sampled"]["cfo"][closed["sampling_method"]]["envelope_with_delay"]), ">=")],
        "max_tracking_error": [(simulation[s]["controllers"]["cfo"]["metrics"]["max_abs_error"], "<=", s)
                               for s in ("step", "sine")],
        "max_command": [(simulation[s]["controllers"]["cfo"]["effort"]["control_peak"], "<=", s)
                        for s in ("step", "sine")],
    }
    assert set(required) == set(sources)       # the file states every kind of requirement
    expected = []
    for key, values in sources.items():
        for value, op, *scenario in values:
            limit = required[key][scenario[0]] if isinstance(required[key], dict) else required[key]
            expected.append((value, limit, value >= limit if op == ">=" else value <= limit))
    found = sorted((c["measured"], c["limit"], c["passed"]) for c in checks)
    assert found == sorted(expected) and len(checks) == 9
    assert all(c["passed"] is True for c in checks)           # the press design meets what it requires
    assert not [c["detail"] for c in checks if re.search(r"\s\)|\s{2}", c["detail"])]   # "1 (required <= 1.6)"
    assert sections["summary"]["requirements_failed"] == 0 and report["cli"]["requirements_failed"] == 0
    # the summary of the Markdown report lists each requirement with PASS
    summary = _summary_section(report["md"])
    for check in checks:
        row = rf"^\| {re.escape(check['name'].replace('|', chr(92) + '|'))} \| \*\*PASS\*\* \|"
        assert re.search(row, summary, flags=re.M), check["name"]


@pytest.mark.slow
def test_an_impossible_requirement_fails_the_report_with_exit_1(tmp_path):
    text = PRESS.read_text(encoding="utf-8")
    changed, count = re.subn(r"(?m)^phase_margin_deg = [0-9.]+", "phase_margin_deg = 89.0", text)
    assert count == 1
    design = tmp_path / "press.toml"
    design.write_text(changed, encoding="utf-8")
    status, out = _cli("report", "--design", str(design), "-o", str(tmp_path / "report"))
    assert status == 1
    results = json.loads((tmp_path / "report" / "results.json").read_text(encoding="utf-8"))
    summary = results["sections"]["summary"]
    failed = [c for c in summary["requirements"] if c["passed"] is False]
    assert len(failed) == 1 and summary["requirements_failed"] == 1 and summary["all_passed"] is False
    assert failed[0]["limit"] == 89.0 and failed[0]["measured"] < 89.0
    assert "cause: margins" in failed[0]["detail"] and "change: the tracking and observer" in failed[0]["detail"]
    assert [d["requirement"] for d in results["sections"]["requirements"]["diagnosis"]] == [failed[0]["name"]]
    assert all(c["passed"] for c in summary["requirements"] if c is not failed[0])
    # the command's output and the report's summary name it
    line = next(line for line in out.splitlines() if line.startswith("requirements:"))
    assert "8 of 9 met" in line and f"FAILED: {failed[0]['name']}" in line
    md = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert f"FAILED: {failed[0]['name']}" in _summary_section(md)
