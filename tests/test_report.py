"""The report builder: atomic publication, refusals, the CLI's exit statuses, rendering.

These tests run a reduced set of stages (monkeypatched ``builder.STAGES``) so
each report takes about a second; the full pipeline is exercised in
``test_report_paper.py`` (the paper's design, with its audit).
"""

import json
import os
import re

import pytest

from ehss_design import cli
from ehss_design.design import Design
from ehss_design.errors import ComputationError, InputError
from ehss_design.presentation.report import MANIFEST, build_report, builder, is_report_directory
from ehss_design.presentation.report.blocks import Section
from ehss_design.presentation.report.design_report import inputs_section, plant_section


def mine(**values) -> Design:
    """A small non-paper design (no audit by default): the paper's plant under another name."""
    return Design.paper().with_values({"design.name": "mine", **values})


@pytest.fixture
def fast_stages(monkeypatch):
    """Only the cheap stages (inputs and plant)."""
    monkeypatch.setattr(builder, "STAGES", [("inputs", "The design", inputs_section),
                                            ("plant", "Plant model", plant_section)])


def _snapshot(directory):
    return {p.relative_to(directory).as_posix(): p.read_bytes()
            for p in sorted(directory.rglob("*")) if p.is_file()}


def test_report_files_and_manifest(tmp_path, fast_stages):
    out = tmp_path / "rep"
    result = build_report(mine(), out, quiet=True)
    names = set(_snapshot(out))
    assert {"report.html", "report.md", "results.json", "design.toml", MANIFEST} <= names
    assert not {"audit.html", "audit.md"} & names   # a user's design has no paper audit unless asked
    manifest = json.loads((out / MANIFEST).read_text())
    assert set(manifest["files"]) == names - {MANIFEST} and manifest["design"] == "mine"
    assert is_report_directory(out)
    assert result.directory == out.absolute() and result.audit is False
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]   # staging and old copies removed


def test_design_toml_reproduces_the_design(tmp_path, fast_stages):
    design = mine(**{"plant.m": 12.0, "observer.bandwidth": 300.0, "observer.pattern": "equal",
                     "simulation.duration": 2.0})
    build_report(design, tmp_path / "a", quiet=True)
    again = Design.load(tmp_path / "a" / "design.toml")
    assert again == design and again.name == "mine"
    build_report(again, tmp_path / "b", quiet=True)
    assert (tmp_path / "a" / "design.toml").read_bytes() == (tmp_path / "b" / "design.toml").read_bytes()
    a = json.loads((tmp_path / "a" / "results.json").read_text())
    b = json.loads((tmp_path / "b" / "results.json").read_text())
    assert a["sections"] == b["sections"] and a["design"] == b["design"]


def test_numbers_in_results_follow_the_plant(tmp_path, fast_stages):
    # R1 = -(4 A^2 beta_e m - B^2 V_t)/(V_t m^2), written out here independently of the derivation
    design = mine(**{"plant.m": 10.0})
    p = design.plant
    build_report(design, tmp_path / "r", quiet=True)
    data = json.loads((tmp_path / "r" / "results.json").read_text())
    R1 = data["sections"]["plant"]["numeric"]["R1"]
    assert R1 == pytest.approx(-4 * p.A ** 2 * p.beta_e / (p.V_t * p.m) + p.B ** 2 / p.m ** 2, rel=1e-12)
    assert data["sections"]["plant"]["force_capacity_N"] == pytest.approx(p.P_s * p.A, rel=1e-15)
    html = (tmp_path / "r" / "report.html").read_text()
    md = (tmp_path / "r" / "report.md").read_text()
    from ehss_design.presentation.report.builder import typeset

    assert f"{R1:.6g}" in md and typeset(f"{R1:.6g}") in html      # the HTML prints 1e+07 as 1×10⁷


def test_math_is_mathml_in_html_and_latex_in_markdown(tmp_path, fast_stages):
    build_report(mine(), tmp_path / "r", quiet=True)
    html = (tmp_path / "r" / "report.html").read_text()
    md = (tmp_path / "r" / "report.md").read_text()
    assert html.count('<math xmlns="http://www.w3.org/1998/Math/MathML"') >= 7
    assert "sqrt(" not in html.split("<h2")[2] and "**" not in html   # no sympy code strings in the text
    assert r"\frac{" in md and r"\beta_{e}" in md and "$$" in md


def test_inputs_leave_out_unset_optional_keys(tmp_path, fast_stages):
    build_report(mine(), tmp_path / "r", quiet=True)
    md = (tmp_path / "r" / "report.md").read_text()
    inputs = md.split("## 3. The design")[1].split("\n## ")[0]
    assert "| None |" not in inputs and "[requirements]" not in inputs   # all unset
    assert "| bandwidth | 450 |" in inputs                              # set ones stay


def test_an_earlier_report_of_the_same_design_is_replaced(tmp_path, fast_stages):
    out = tmp_path / "rep"
    build_report(mine(), out, quiet=True)
    build_report(mine(**{"observer.bandwidth": 500.0}), out, quiet=True)
    data = json.loads((out / "results.json").read_text())
    assert data["design"]["observer"]["bandwidth"] == 500.0


def test_another_designs_report_is_replaced_only_with_overwrite(tmp_path, fast_stages):
    out = tmp_path / "rep"
    build_report(mine(), out, quiet=True)
    before = _snapshot(out)
    other = Design.paper().with_values({"design.name": "other"})
    with pytest.raises(InputError, match="holds the report of design 'mine'"):
        build_report(other, out, quiet=True)
    assert _snapshot(out) == before
    build_report(other, out, quiet=True, overwrite=True, audit=False)
    assert json.loads((out / MANIFEST).read_text())["design"] == "other"


def test_a_failed_stage_leaves_the_earlier_report_untouched(tmp_path, fast_stages, monkeypatch):
    out = tmp_path / "rep"
    build_report(mine(), out, quiet=True)
    before = _snapshot(out)

    def broken(ctx):
        raise RuntimeError("stage failed")

    monkeypatch.setattr(builder, "STAGES", builder.STAGES + [("broken", "Broken", broken)])
    with pytest.raises(RuntimeError, match="stage failed"):
        build_report(mine(**{"observer.bandwidth": 600.0}), out, quiet=True)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_a_failure_while_writing_leaves_the_earlier_report_untouched(tmp_path, fast_stages, monkeypatch):
    out = tmp_path / "rep"
    build_report(mine(), out, quiet=True)
    before = _snapshot(out)

    def broken_render(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(builder, "render_html", broken_render)
    with pytest.raises(OSError, match="disk full"):
        build_report(mine(**{"observer.bandwidth": 600.0}), out, quiet=True)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_stale_staging_of_a_killed_run_is_removed(tmp_path, fast_stages):
    import json as json_module

    from ehss_design.presentation.report import output

    stale = output.staging_directory(tmp_path / "rep")          # a build of a run that was killed since
    (stale / "report.md").write_text("half")
    marker = json_module.loads((stale / output.STAGING_MARKER).read_text())
    (stale / output.STAGING_MARKER).write_text(json_module.dumps({**marker, "pid": 999999999}))   # no such process
    output.release(stale)
    alive = output.staging_directory(tmp_path / "rep")          # a running build (this process) is kept
    lookalike = tmp_path / ".rep.building-dead"                  # named like one, but not created by the toolkit
    lookalike.mkdir()
    (lookalike / ".owner").write_text("999999999")
    build_report(mine(), tmp_path / "rep", quiet=True)
    assert not stale.exists() and alive.exists() and lookalike.exists()
    output.discard(alive)
    assert not alive.exists()


@pytest.mark.parametrize("foreign", ["notes.txt", "figures/mine.svg"])
def test_a_directory_with_foreign_files_is_refused(tmp_path, fast_stages, foreign):
    out = tmp_path / "rep"
    build_report(mine(), out, quiet=True)
    (out / foreign).parent.mkdir(exist_ok=True)
    (out / foreign).write_text("mine")
    before = _snapshot(out)
    with pytest.raises(InputError, match=f"files it did not write \\({foreign};"):
        build_report(mine(), out, quiet=True)
    assert _snapshot(out) == before


def test_a_non_report_directory_is_refused_before_any_stage(tmp_path, monkeypatch):
    (tmp_path / "data.csv").write_text("1,2\n")
    ran = []
    monkeypatch.setattr(builder, "STAGES", [("x", "x", lambda ctx: ran.append(1) or Section("x", "x"))])
    with pytest.raises(InputError):
        build_report(mine(), tmp_path, quiet=True)
    assert ran == []


def test_an_empty_directory_is_accepted(tmp_path, fast_stages):
    (tmp_path / "empty").mkdir()
    build_report(mine(), tmp_path / "empty", quiet=True)
    assert (tmp_path / "empty" / "report.html").exists()


def test_a_forged_manifest_without_generator_is_refused(tmp_path, fast_stages):
    (tmp_path / MANIFEST).write_text(json.dumps({"files": []}))
    with pytest.raises(InputError):
        build_report(mine(), tmp_path, quiet=True)


def _design_file(tmp_path, text="[design]\nname = 'mine'\nextends = 'paper'\n"):
    path = tmp_path / "mine.toml"
    path.write_text(text)
    return str(path)


def test_cli_prints_the_summary_and_is_silent_with_quiet(tmp_path, fast_stages, capsys):
    assert cli.main(["report", "--design", _design_file(tmp_path), "-o", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "report of design mine" in out and "design checks:" in out
    assert cli.main(["report", "--design", _design_file(tmp_path), "-o", str(tmp_path / "b"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""


def test_cli_json(tmp_path, fast_stages, capsys):
    assert cli.main(["report", "--design", _design_file(tmp_path), "-o", str(tmp_path / "a"), "--json"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["directory"] == str((tmp_path / "a").absolute()) and data["exit_status"] == 0
    assert data["audit"] is False and captured.err == ""


def test_the_design_name_defaults_to_the_file_name(tmp_path, fast_stages, capsys):
    path = tmp_path / "press-7.toml"
    path.write_text("[plant]\nm = 40.0\n")
    assert cli.main(["report", "--design", str(path), "-o", str(tmp_path / "r"), "--quiet"]) == 0
    assert json.loads((tmp_path / "r" / MANIFEST).read_text())["design"] == "press-7"


@pytest.mark.parametrize("content, field", [
    ("[plant]\nmass = 3\n", "mass"),
    ("[plant]\nm = -3\n", "plant.m"),
    ("[observer]\nbandwidth = 0\n", "bandwidth"),
    ("[observer]\npattern = 'bessel'\n", "pattern"),
    ("[desing]\nname = 'x'\n", "desing"),
    ("[plant\n", "mine.toml"),
    ("[analysis]\nfrequncy = 3\n", "frequncy"),
    ("[simulation]\nduration = -1\n", "duration"),
    ("[requirements]\nmax_command = {nowhere = 1.0}\n", "requirements.max_command.nowhere"),
])
def test_cli_bad_design_file_is_one_line_exit_2_before_any_stage(tmp_path, monkeypatch, capsys, content, field):
    ran = []
    monkeypatch.setattr(builder, "STAGES", [("x", "x", lambda ctx: ran.append(1) or Section("x", "x"))])
    text = content if "[plant" in content or "[desing" in content else "[design]\nextends = 'paper'\n" + content
    assert cli.main(["report", "--design", _design_file(tmp_path, text), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and field in err and "Traceback" not in err
    assert ran == [] and not (tmp_path / "out").exists()


def test_cli_refusal_is_exit_2(tmp_path, fast_stages, capsys):
    (tmp_path / "keep.txt").write_text("x")
    assert cli.main(["report", "--design", _design_file(tmp_path), "-o", str(tmp_path), "--quiet"]) == 2
    assert "not an earlier report" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "x"


def test_html_is_self_contained(tmp_path, fast_stages):
    build_report(mine(), tmp_path / "r", quiet=True)
    html = (tmp_path / "r" / "report.html").read_text()
    for attr in re.findall(r'(?:src|href)="([^"]*)"', html):
        assert attr.startswith(("data:", "#")) or attr in ("report.md", "results.json", "design.toml"), attr
    assert "<script" not in html and "@import" not in html and "url(http" not in html


def _unstable_stage(ctx):
    """A stage whose gate check fails, as the closed-loop stage does for an unstable own controller."""
    sec = Section("closed_loop", "Closed loop")
    sec.check("CFO-BSMC closed loop stable", False, "largest real part 12.5 1/s", gate=True)
    sec.check("PID margins", False, "Ms = 40")
    return sec


def test_an_unstable_design_stops_early_with_exit_1(tmp_path, monkeypatch, capsys):
    ran = []
    monkeypatch.setattr(builder, "STAGES", [
        ("inputs", "The design", inputs_section), ("closed_loop", "Closed loop", _unstable_stage),
        ("later", "Later", lambda ctx: ran.append(1) or Section("later", "Later"))])
    with pytest.raises(ComputationError, match="--allow-unstable"):
        build_report(mine(), tmp_path / "api", quiet=True)
    assert cli.main(["report", "--design", _design_file(tmp_path), "-o", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "CFO-BSMC closed loop stable fails" in err and "--allow-unstable" in err
    assert ran == [] and not (tmp_path / "out").exists() and not (tmp_path / "api").exists()


def test_allow_unstable_writes_it_prominently_and_still_exits_1(tmp_path, monkeypatch):
    monkeypatch.setattr(builder, "STAGES", [
        ("inputs", "The design", inputs_section), ("closed_loop", "Closed loop", _unstable_stage)])
    out = tmp_path / "out"
    assert cli.main(["report", "--design", _design_file(tmp_path), "-o", str(out), "--quiet",
                     "--allow-unstable"]) == 1
    html = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    summary = json.loads((out / "results.json").read_text())["sections"]["summary"]
    assert html.index("UNSTABLE DESIGN") < html.index("<nav")   # before the contents
    assert "**UNSTABLE DESIGN**" in md.split("## Contents")[0]
    assert summary["unstable"] and not summary["all_passed"] and summary["failed"] == 2


def test_a_stable_design_has_no_banner(tmp_path, fast_stages):
    build_report(mine(), tmp_path / "r", quiet=True)
    assert "UNSTABLE" not in (tmp_path / "r" / "report.html").read_text()


def test_markdown_contents_links_match_the_headings(tmp_path, fast_stages):
    build_report(mine(), tmp_path / "r", quiet=True)
    md = (tmp_path / "r" / "report.md").read_text()
    assert "\n\n## Contents\n\n" in md
    links = re.findall(r"^\d+\. \[[^\]]+\]\(#([^)]+)\)$", md, re.M)
    headings = re.findall(r"^## (\d+\. .+)$", md, re.M)
    assert len(links) == len(headings) >= 4
    for link, heading in zip(links, headings):
        # GitHub: lower case, punctuation other than - and _ dropped, spaces to hyphens
        assert link == re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")


def test_audit_on_request_for_another_design(tmp_path, monkeypatch):
    from ehss_design.presentation.report import audit_report

    calls = []
    stage = ("audit_probe", "Audit probe", lambda ctx: calls.append(ctx.design.name) or Section("audit_probe", "x"))
    monkeypatch.setattr(builder, "STAGES", [("inputs", "The design", inputs_section)])
    monkeypatch.setattr(builder, "AUDIT_STAGES", [stage])
    assert audit_report.AUDIT_STAGES   # the real audit has stages; the probe stands in for them here
    build_report(mine(), tmp_path / "a", quiet=True)
    assert calls == [] and not (tmp_path / "a" / "audit.md").exists()
    build_report(mine(), tmp_path / "b", quiet=True, audit=True)
    assert calls == ["mine"] and (tmp_path / "b" / "audit.md").exists() and (tmp_path / "b" / "audit.html").exists()


def test_verdict_cells_are_coloured_by_their_answer_numbers_kept_whole_units_typeset():
    """A "no" that is the good answer (not saturated) is good, not red; numbers get the nowrap class; the HTML
    prints m^2 as m² and 1e+07 as 1×10⁷ while the Markdown keeps the plain forms."""
    import re as re_

    from ehss_design.presentation.report.blocks import Section, Verdict
    from ehss_design.presentation.report.builder import _environment

    sec = Section("validity", "Validity")
    sec.table(["saturated", "stable", "A [m^2]", "note"],
              [[Verdict(False, good=True), Verdict(True), "1e+07", "PASS"],
               [Verdict(True, good=False), Verdict(False), "-2.5e-05 + 3j", "plain no"]], "Validity [m/s^3]")
    html = str(_environment().get_template("blocks.html.j2").module.render_block(sec.blocks[0]))
    cells = re_.findall(r"<td(?: class=\"(\w+)\")?>(.*?)</td>", html)
    assert cells == [("good", "no"), ("good", "yes"), ("num", "1×10⁷"), ("good", "PASS"),
                     ("bad", "yes"), ("bad", "no"), ("num", "-2.5×10⁻⁵ + 3j"), ("", "plain no")]
    assert "<th>A [m²]</th>" in html and "Validity [m/s³]" in html
    assert sec.blocks[0]["rows"][0][0] == "no" and isinstance(sec.blocks[0]["rows"][0][0], Verdict)
