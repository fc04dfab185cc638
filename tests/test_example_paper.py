"""``examples/paper.toml`` (issue 14): the paper's design as a complete, commented design file.

The file holds every table of the schema and names every key (set or in a
comment). Where it gives the paper's design it is the paper's design: the
tables equal those of ``Design.paper()``, the scenarios are Cases 1 and 2, and
the numbers are the ones the paper prints (``studies.printed``: Table 1 and the
Section 4 gains, an independent source). It runs through ``gains``,
``analyze closed-loop``, a short ``simulate`` (equal to the paper's design's
run) and a tiny ``sweep`` with its own ``[sweep]`` and ``[uncertainty]``; the
paper's design meets the ``[requirements]`` it states.
"""

import contextlib
import io
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ehss_design.cli import main
from ehss_design.design import Design, schema
from ehss_design.studies.printed import PRINTED

ROOT = Path(__file__).resolve().parents[1]
PAPER_FILE = ROOT / "examples" / "paper.toml"

#: The tables in which the file gives the paper's design; the others are additions (and [design] differs
#: in its name only, so that its report does not replace the paper's reports/paper).
IDENTICAL = ("plant", "observer", "bsmc", "pid", "ladrc", "simulation", "analysis")
ADDED = ("requirements", "sweep", "uncertainty", "export")


def _cli(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main([str(a) for a in argv])
    return status, out.getvalue()


def _sections(text: str) -> dict:
    """The file's text by table header (``[plant]``, ``[scenario.case1]``...)."""
    out, current = {}, None
    for line in text.splitlines():
        header = re.match(r"^\[([A-Za-z0-9_.]+)\]", line)
        if header:
            current = header.group(1)
            out[current] = ""
        elif current is not None:
            out[current] += line + "\n"
    return out


@pytest.fixture(scope="module")
def loaded():
    return Design.load(PAPER_FILE)


def test_the_file_holds_every_table_and_names_every_key():
    text = PAPER_FILE.read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    sections = _sections(text)
    for table in schema():
        assert table.name in raw, table.name
        bodies = [body for name, body in sections.items() if name == table.name or
                  (table.named and name.startswith(table.name + "."))]
        assert bodies, table.name
        # every key of the table is set or shown in a comment (for named tables, in the first sub-table)
        body = bodies[0]
        for key in table.keys:
            assert re.search(rf"(?m)^\s*#?\s*{re.escape(key.name)}\s*=", body), f"[{table.name}] {key.name}"
        # and every line that sets a key explains it (a comment on the line, or just above it)
        lines = body.splitlines()
        for i, line in enumerate(lines):
            if re.match(r"^[A-Za-z_][A-Za-z0-9_]*\s*=", line) and not table.named:
                assert "#" in line or (i > 0 and lines[i - 1].lstrip().startswith("#")), line


def test_where_it_gives_the_paper_s_design_it_is_the_paper_s_design(loaded):
    paper = Design.paper()
    for name in IDENTICAL:
        assert loaded.table(name) == paper.table(name), name
    assert {k: v for k, v in loaded.table("design").items() if k != "name"} == \
        {k: v for k, v in paper.table("design").items() if k != "name"}
    assert loaded.name == "paper_example"
    # explicit scenarios, equal to the paper's Cases 1 and 2
    assert loaded.scenario_names == ("case1", "case2") and loaded.scenarios == paper.scenarios
    assert loaded.tables["scenario"]["case1"] != {"case": 1}
    for controller in ("pid", "eso", "cfo", "ladrc"):
        assert loaded.gains(controller).values == paper.gains(controller).values, controller
    # the numbers as the paper prints them (Table 1 with P_s in MPa; Section 4)
    table1 = dict(PRINTED["Table 1"], P_s=PRINTED["Table 1"]["P_s"] * 1e6)
    assert {k: v for k, v in loaded.plant.to_dict().items() if k != "stroke"} == pytest.approx(table1, rel=1e-15)
    assert loaded.table("bsmc")["k1"] == PRINTED["Section 4: BSMC gains"]["k1"]
    assert {k: loaded.table("bsmc")[k] for k in ("k1", "k2", "k3", "c1", "c2")} == PRINTED["Section 4: BSMC gains"]
    assert {k: loaded.table("pid")[k] for k in ("kp", "ki", "kd")} == PRINTED["Section 4: PID gains"]
    cfo = PRINTED["Section 4: CFO gains"]
    assert loaded.observer_bandwidth == cfo["omega"]
    assert loaded.gains("cfo").values["filter_gain"] == cfo["lambda"]
    assert [loaded.gains("cfo").values[k] for k in ("l1", "l2", "l3")] == [cfo["l1"], cfo["l2"], cfo["l3"]]
    for case in ("case1", "case2"):
        printed = PRINTED[f"Section 4.{case[-1]}: Case {case[-1]}"]
        scenario = loaded.scenario(case)
        assert (scenario.x_d, scenario.f_d) == (printed["x_d"], printed["f_d"])


def test_the_added_tables_are_what_the_file_says(loaded):
    raw = tomllib.loads(PAPER_FILE.read_text(encoding="utf-8"))
    for name in ADDED:
        table = loaded.table(name)
        for key, value in raw[name].items():
            got = table[key]
            if isinstance(got, tuple):
                got = list(got)
            if name == "sweep" and key == "bandwidth":
                start, stop, count = (float(v) for v in value.split(":"))
                value = np.linspace(start, stop, int(count)).tolist()
            assert got == value, (name, key)
    assert loaded.table("sweep")["scenario"] == "case2"


def test_gains_from_a_bandwidth_with_the_file(loaded):
    status, out = _cli("gains", "--design", PAPER_FILE, "--controller", "bsmc", "--bandwidth", "50", "--json")
    data = json.loads(out)
    assert status == 0
    g = data["gains"]
    # the tracking polynomial (s + k3)(s^2 + (k1 + k2 + c2) s + k1 k2 + c2 k1 + c1 + 1) on the file's ratios
    roots = np.roots(np.polymul([1, g["k3"]], [1, g["k1"] + g["k2"] + g["c2"],
                                                g["k1"] * g["k2"] + g["c2"] * g["k1"] + g["c1"] + 1]))
    ratios = loaded.table("bsmc")
    np.testing.assert_allclose(np.sort(roots.real), [-50 * ratios["surface_ratio"], -50 * ratios["reaching_ratio"],
                                                     -50.0], rtol=1e-9)


@pytest.mark.slow
def test_quick_commands_run_the_paper_s_design(loaded):
    status, out = _cli("analyze", "closed-loop", "--design", PAPER_FILE, "--controller", "cfo", "--json")
    data = json.loads(out)
    assert status == 0 and data["settings"]["design"] == "paper_example"
    status, out = _cli("analyze", "closed-loop", "--controller", "cfo", "--json")     # the built-in paper's
    paper = json.loads(out)
    assert data["controllers"]["cfo"]["eigenvalues"] == paper["controllers"]["cfo"]["eigenvalues"]
    assert data["controllers"]["cfo"]["margins"] == paper["controllers"]["cfo"]["margins"]
    status, out = _cli("simulate", "--design", PAPER_FILE, "--scenario", "case1", "--duration", "0.2", "--json")
    run = json.loads(out)
    status_paper, out = _cli("simulate", "--scenario", "case1", "--duration", "0.2", "--json")
    assert status == status_paper == 0
    assert run["table"] == json.loads(out)["table"] and set(run["controllers"]) == {"pid", "eso", "cfo", "ladrc"}


@pytest.mark.slow
def test_a_tiny_sweep_with_the_file_s_sweep_and_uncertainty(loaded, tmp_path):
    status, out = _cli("sweep", "--design", PAPER_FILE, "--bandwidth", "300,450", "--draws", "2", "--duration",
                       "0.05", "--no-margins", "-o", tmp_path / "sweep", "--quiet", "--json")
    data = json.loads(out)
    assert status == 0 and data["complete"] is True
    settings = data["settings"]
    assert settings["controllers"] == ["cfo", "eso"] and settings["scenario"]["name"] == "case2"
    assert settings["axes"] == {"observer.bandwidth": [300.0, 450.0]}
    assert set(settings["uncertainty"]["distributions"]) == {"m", "beta_e", "B", "C_t"}
    assert data["total"] == 2 * 2 * 2
    runs = [json.loads(line) for line in (tmp_path / "sweep" / "runs.jsonl").read_text().splitlines() if line]
    nominal = loaded.plant
    for run in runs:
        assert run["status"] == "ok"
        assert abs(run["plant"]["m"] / nominal.m - 1) <= 0.2 and abs(run["plant"]["B"] / nominal.B - 1) <= 0.5
        assert abs(run["plant"]["C_t"] / nominal.C_t - 1) <= 0.5


@pytest.mark.slow
def test_the_paper_s_design_meets_the_file_s_requirements(loaded):
    """The file says the paper's design meets its [requirements]: measured here with the API."""
    from ehss_design.analysis.closed_loop import analyze_closed_loop
    from ehss_design.simulation.runs import simulate

    required = loaded.table("requirements")
    closed = analyze_closed_loop(Design.paper(), "cfo")
    assert closed.margins.phase_margin_deg >= required["phase_margin_deg"]
    assert closed.margins.disk_phase_margin_deg >= required["disk_margin_deg"]
    assert closed.margins.sensitivity_peak <= required["sensitivity_peak"]
    assert closed.noise_gain <= required["noise_gain"]
    sampled = closed.sampling[closed.sampling_method]
    assert sampled.max_period_for_phase_margin_s >= required["sampling_period"]
    for case in ("case1", "case2"):
        run = simulate(Design.paper(), "cfo", case)
        assert run.metrics.max_abs_error <= required["max_tracking_error"][case], case
        assert run.effort.control_peak <= required["max_command"], case
