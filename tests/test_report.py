"""The report builder: atomic publication, refusal of foreign directories, CLI behaviour.

These tests run a reduced set of stages (monkeypatched ``STAGES``) so they are
fast; the full pipeline is exercised once in ``test_report_paper.py``.
"""

import json
import re

import pytest

from ehss_design import cli
from ehss_design.errors import InputError
from ehss_design.model.parameters import Design, PlantParameters
from ehss_design.presentation.report import builder, build_report, is_report_directory, MANIFEST
from ehss_design.presentation.report.sections import inputs_section, plant_section, Section
from ehss_design.presentation.report.analysis import ANALYSIS_DEFAULTS, SIMULATION_KEYS


@pytest.fixture
def fast_stages(monkeypatch):
    """Only the cheap stages (inputs and plant), so each report takes well under a second."""
    monkeypatch.setattr(builder, "STAGES", [
        ("inputs", "Inputs", inputs_section),
        ("plant", "Plant model", plant_section),
    ])


def _snapshot(directory):
    return {p.relative_to(directory).as_posix(): p.read_bytes()
            for p in sorted(directory.rglob("*")) if p.is_file()}


def test_report_files_and_manifest(tmp_path, fast_stages):
    out = tmp_path / "rep"
    result = build_report(Design(), out, quiet=True)
    names = set(_snapshot(out))
    assert {"report.html", "report.md", "results.json", "design.toml", MANIFEST} <= names
    manifest = json.loads((out / MANIFEST).read_text())
    assert set(manifest["files"]) == names - {MANIFEST}
    assert is_report_directory(out)
    assert result.directory == out.absolute()
    # nothing left behind next to the target (staging and old copies are removed)
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]


def test_design_toml_reproduces_the_inputs(tmp_path, fast_stages):
    design = Design(name="mine", plant=PlantParameters(m=12.0), bandwidth=300.0, pattern="equal",
                    extra={"simulation": {"duration": 2.0}})
    build_report(design, tmp_path / "a", quiet=True)
    again = Design.load(tmp_path / "a" / "design.toml")
    # the inputs given, plus every default the report used, made explicit
    assert (again.name, again.plant, again.bandwidth, again.pattern) == ("mine", design.plant, 300.0, "equal")
    assert again.extra["simulation"]["duration"] == 2.0
    assert set(again.extra["analysis"]) == set(ANALYSIS_DEFAULTS)
    assert set(again.extra["simulation"]) == set(SIMULATION_KEYS)
    build_report(again, tmp_path / "b", quiet=True)
    assert Design.load(tmp_path / "b" / "design.toml") == again  # a fixed point
    a = json.loads((tmp_path / "a" / "results.json").read_text())
    b = json.loads((tmp_path / "b" / "results.json").read_text())
    assert a["sections"] == b["sections"] and a["design"] == b["design"]


def test_numbers_in_results_follow_the_plant(tmp_path, fast_stages):
    # the plant section's numbers must be the derived coefficients, which depend on m as R1 ~ 1/m
    # (R1 = -(4 A^2 beta_e m - B^2 V_t)/(V_t m^2)); check the 1/m^2 term by an independent formula
    p = PlantParameters(m=10.0)
    build_report(Design(plant=p), tmp_path / "r", quiet=True)
    data = json.loads((tmp_path / "r" / "results.json").read_text())
    R1 = data["sections"]["plant"]["numeric"]["R1"]
    expected = -4 * p.A ** 2 * p.beta_e / (p.V_t * p.m) + p.B ** 2 / p.m ** 2
    assert R1 == pytest.approx(expected, rel=1e-12)
    # every number of the table appears in both the HTML and the Markdown
    html = (tmp_path / "r" / "report.html").read_text()
    md = (tmp_path / "r" / "report.md").read_text()
    assert f"{R1:.6g}" in html and f"{R1:.6g}" in md


def test_earlier_report_is_replaced(tmp_path, fast_stages):
    out = tmp_path / "rep"
    build_report(Design(bandwidth=300.0), out, quiet=True)
    build_report(Design(bandwidth=500.0), out, quiet=True)
    data = json.loads((out / "results.json").read_text())
    assert data["design"]["observer"]["bandwidth"] == 500.0


def test_failed_run_leaves_earlier_report_untouched(tmp_path, fast_stages, monkeypatch):
    out = tmp_path / "rep"
    build_report(Design(), out, quiet=True)
    before = _snapshot(out)

    def broken(ctx):
        raise RuntimeError("stage failed")

    monkeypatch.setattr(builder, "STAGES", builder.STAGES + [("broken", "Broken", broken)])
    with pytest.raises(RuntimeError, match="stage failed"):
        build_report(Design(bandwidth=600.0), out, quiet=True)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_failure_while_writing_leaves_earlier_report_untouched(tmp_path, fast_stages, monkeypatch):
    out = tmp_path / "rep"
    build_report(Design(), out, quiet=True)
    before = _snapshot(out)

    def broken_render(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(builder, "render_html", broken_render)
    with pytest.raises(OSError, match="disk full"):
        build_report(Design(bandwidth=600.0), out, quiet=True)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


@pytest.mark.parametrize("foreign", ["notes.txt", "figures/mine.svg"])
def test_refuses_directory_with_foreign_files(tmp_path, fast_stages, foreign):
    out = tmp_path / "rep"
    build_report(Design(), out, quiet=True)
    (out / foreign).parent.mkdir(exist_ok=True)
    (out / foreign).write_text("mine")
    before = _snapshot(out)
    with pytest.raises(InputError, match="not an earlier report"):
        build_report(Design(), out, quiet=True)
    assert _snapshot(out) == before


def test_refuses_non_report_directory_before_running(tmp_path, monkeypatch):
    (tmp_path / "data.csv").write_text("1,2\n")
    ran = []
    monkeypatch.setattr(builder, "STAGES", [("x", "x", lambda ctx: ran.append(1) or Section("x", "x"))])
    with pytest.raises(InputError):
        build_report(Design(), tmp_path, quiet=True)
    assert ran == []  # refused before any stage ran


def test_empty_directory_is_accepted(tmp_path, fast_stages):
    (tmp_path / "empty").mkdir()
    build_report(Design(), tmp_path / "empty", quiet=True)
    assert (tmp_path / "empty" / "report.html").exists()


def test_a_forged_manifest_without_generator_is_refused(tmp_path, fast_stages):
    (tmp_path / MANIFEST).write_text(json.dumps({"files": []}))
    with pytest.raises(InputError):
        build_report(Design(), tmp_path, quiet=True)


def test_cli_progress_and_quiet(tmp_path, fast_stages, capsys):
    assert cli.main(["report", "-o", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "Inputs" in err and "Plant model" in err
    assert re.search(r"Plant model: done in \d+\.\d\d s", err)
    assert cli.main(["report", "-o", str(tmp_path / "b"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""


def test_cli_json(tmp_path, fast_stages, capsys):
    assert cli.main(["report", "-o", str(tmp_path / "a"), "--json"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["directory"] == str((tmp_path / "a").absolute())
    assert captured.err == ""


@pytest.mark.parametrize("content, field", [
    ("[plant]\nmass = 3\n", "mass"),
    ("[plant]\nm = -3\n", "plant.m"),
    ("[observer]\nbandwidth = 0\n", "bandwidth"),
    ("[observer]\npattern = 'bessel'\n", "pattern"),
    ("[desing]\nname = 'x'\n", "desing"),
    ("[plant\n", "malformed"),
])
def test_cli_bad_design_file_is_one_line_exit_2(tmp_path, fast_stages, capsys, content, field):
    config = tmp_path / "d.toml"
    config.write_text(content)
    assert cli.main(["report", "--config", str(config), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and field in err
    assert not (tmp_path / "out").exists()


def test_cli_refusal_is_exit_2(tmp_path, fast_stages, capsys):
    (tmp_path / "keep.txt").write_text("x")
    assert cli.main(["report", "-o", str(tmp_path), "--quiet"]) == 2
    assert "not an earlier report" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "x"


def test_html_is_self_contained(tmp_path, fast_stages):
    build_report(Design(), tmp_path / "r", quiet=True)
    html = (tmp_path / "r" / "report.html").read_text()
    # no external resource of any kind: every src/href is a data URI or an in-page anchor
    for attr in re.findall(r'(?:src|href)="([^"]*)"', html):
        assert attr.startswith(("data:", "#")), attr
    assert "<script" not in html and "@import" not in html and "url(http" not in html
    assert "@media print" in html


@pytest.mark.parametrize("content, field", [
    ("[analysis]\nfrequncy = 3\n", "analysis.frequncy"),
    ("[analysis]\nfrequency = 'fast'\n", "analysis.frequency"),
    ("[analysis]\nbandwidth_sweep = 1\n", "analysis.bandwidth_sweep"),
])
def test_bad_analysis_table_stops_before_any_stage(tmp_path, monkeypatch, capsys, content, field):
    ran = []
    monkeypatch.setattr(builder, "STAGES", [("x", "x", lambda ctx: ran.append(1) or Section("x", "x"))])
    config = tmp_path / "d.toml"
    config.write_text(content)
    assert cli.main(["report", "--config", str(config), "-o", str(tmp_path / "out")]) == 2
    assert field in capsys.readouterr().err
    assert ran == []


def _unstable_stage(ctx):
    """A stage whose design check says the design is unstable (a gate check fails)."""
    sec = Section("closed_loop", "Closed loop")
    sec.check("CFO-BSMC closed loop stable", False, "largest real part 12.5 1/s", gate=True)
    sec.check("CFO-BSMC margins", False, "Ms = 40")
    return sec


def test_unstable_design_stops_with_exit_2(tmp_path, monkeypatch, capsys):
    ran = []
    monkeypatch.setattr(builder, "STAGES", [
        ("inputs", "Inputs", inputs_section), ("closed_loop", "Closed loop", _unstable_stage),
        ("later", "Later", lambda ctx: ran.append(1) or Section("later", "Later"))])
    assert cli.main(["report", "-o", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "CFO-BSMC closed loop stable fails" in err and "--allow-unstable" in err
    assert ran == [] and not (tmp_path / "out").exists()  # stopped before the later stages


def test_allow_unstable_reports_it_prominently(tmp_path, monkeypatch):
    monkeypatch.setattr(builder, "STAGES", [
        ("inputs", "Inputs", inputs_section), ("closed_loop", "Closed loop", _unstable_stage)])
    assert cli.main(["report", "-o", str(tmp_path / "out"), "--quiet", "--allow-unstable"]) == 0
    html = (tmp_path / "out" / "report.html").read_text()
    md = (tmp_path / "out" / "report.md").read_text()
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert '<div class="banner">UNSTABLE DESIGN' in html
    assert html.index("UNSTABLE DESIGN") < html.index("<nav>")  # before the contents: the first thing seen
    assert "**UNSTABLE DESIGN**" in md.split("## Contents")[0]
    summary = results["sections"]["summary"]
    assert summary["unstable"] and not summary["all_passed"] and summary["failed"] == 2


def test_a_stable_design_has_no_banner(tmp_path, fast_stages):
    build_report(Design(), tmp_path / "r", quiet=True)
    assert "UNSTABLE" not in (tmp_path / "r" / "report.html").read_text()


def test_readme_first_command_is_the_report_and_ci_runs_the_readme_tests():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    block = readme.split("```bash", 1)[1].split("```", 1)[0].strip().splitlines()
    assert block[0] == 'pip install -e ".[test]" && ehss-design report'
    assert block[1] == "python -m pytest -q"
    ci = (root / ".ci" / "run").read_text()
    assert 'pip install -e ".[test]"' in ci
    commands = [line.strip() for line in ci.splitlines() if line.strip().startswith("python -m pytest")]
    assert commands == ["python -m pytest -q"]
    assert "apt-get install -y chromium" in ci


@pytest.mark.parametrize("content, field", [
    ("[scenario]\nx_d = '0.01*sin(t'\nf_d = '0'\n", "x_d"),
    ("[scenario]\nx_d = 't'\nf_d = '0'\ncolour = 'red'\n", "colour"),
    ("[simulation]\nduration = -1\n", "duration"),
    ("[simulation]\nsteps = 3\n", "simulation.steps"),
])
def test_bad_scenario_or_simulation_table_stops_early(tmp_path, monkeypatch, capsys, content, field):
    ran = []
    monkeypatch.setattr(builder, "STAGES", [("x", "x", lambda ctx: ran.append(1) or Section("x", "x"))])
    config = tmp_path / "d.toml"
    config.write_text(content)
    assert cli.main(["report", "--config", str(config), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1
    assert ran == []


def test_a_diverging_simulation_is_a_failed_gate(tmp_path, monkeypatch, capsys):
    from ehss_design.simulation import engine, simulate as simulation
    from ehss_design.presentation.report.analysis import simulation_section

    def diverging(scenario, **kwargs):
        raise engine.SimulationDiverged("cfo", 1.25, "case1")

    monkeypatch.setattr(simulation, "simulate_all", diverging)
    monkeypatch.setattr(builder, "STAGES", [("inputs", "Inputs", inputs_section),
                                            ("simulation", "Simulation", simulation_section)])
    assert cli.main(["report", "-o", str(tmp_path / "a"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "diverged at t = 1.25" in err and len(err.strip().splitlines()) == 1
    assert cli.main(["report", "-o", str(tmp_path / "b"), "--quiet", "--allow-unstable"]) == 0
    html = (tmp_path / "b" / "report.html").read_text()
    assert "UNSTABLE DESIGN" in html and "diverged at t = 1.25" in html


def test_markdown_contents_links_match_the_headings(tmp_path, fast_stages):
    build_report(Design(), tmp_path / "r", quiet=True)
    md = (tmp_path / "r" / "report.md").read_text()
    links = re.findall(r"^\d+\. \[[^\]]+\]\(#([^)]+)\)$", md, re.M)
    headings = re.findall(r"^## (\d+\. .+)$", md, re.M)
    assert len(links) == len(headings) >= 3
    for link, heading in zip(links, headings):
        # GitHub: lower case, punctuation other than - and _ dropped, spaces to hyphens
        expected = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        assert link == expected


def test_report_benchmark_is_registered():
    from ehss_design.studies import bench

    bench._discover()
    assert "report" in bench.BENCHMARKS
    from ehss_design.presentation.report.bench import COLD_BUDGET_S

    assert COLD_BUDGET_S == 60.0


def test_user_scenario_is_simulated_next_to_the_cases(tmp_path, monkeypatch):
    from ehss_design.presentation.report.analysis import simulation_section

    monkeypatch.setattr(builder, "STAGES", [("inputs", "Inputs", inputs_section),
                                            ("simulation", "Simulation", simulation_section)])
    design = Design(extra={"scenario": {"name": "mine", "x_d": "0.01*sin(2*pi*t)", "f_d": "100"},
                           "simulation": {"duration": 0.5}})
    build_report(design, tmp_path / "r", quiet=True)
    data = json.loads((tmp_path / "r" / "results.json").read_text())["sections"]["simulation"]
    assert {"case1", "case2", "mine"} <= set(data)
    assert data["mine"]["scenario"]["x_d"] == "0.01*sin(2*pi*t)"
    run = data["mine"]["controllers"]["cfo"]
    assert run["settings"]["duration_s"] == 0.5
    assert run["metrics"]["samples"] == 5000  # 0.5 s sampled every 1e-4 s
    assert (tmp_path / "r" / "figures" / "mine_tracking.svg").exists()
