"""Build the design report (and the paper audit): run the stages once, render HTML and Markdown, publish.

The stages of :mod:`~ehss_design.presentation.report.design_report` run in
order; a failing gate (the design's own controller unstable) stops the report
early unless ``allow_unstable``. The requirements are then checked on the
results, the summary is written (requirements first), and -- for the paper's
design, or on request -- the audit's sections are built from the same runs.
Everything is written into a staging directory next to the target and moved
into place only when complete (:mod:`~ehss_design.presentation.report.output`).
"""

import base64
import contextlib
import dataclasses
import math
import re
import shutil
import time
from pathlib import Path

import jinja2

from ehss_design.presentation.report import output
from ehss_design.presentation.report.audit_report import AUDIT_STAGES
from ehss_design.presentation.report.blocks import Context, Math, Section, Verdict, fmt
from ehss_design.presentation.report.design_report import STAGES, implementation_section, kernel_compilation, \
    left_out, simulation_section
from ehss_design.presentation.report.figures import EMBED_SVG_LIMIT, FigureWriter
from ehss_design.presentation.report.requirements import check_requirement_tables, requirements_section
from ehss_design.presentation.report.tuning import tune_record, tuning_section
from ehss_design.results import json_text, jsonable
from ehss_design.threads import on_one_blas_thread

__all__ = ["build_report", "ReportResult", "default_directory", "render_html", "render_markdown",
           "EMBED_SVG_LIMIT", "DISPLAY_ORDER"]

#: Section order of the design report (the summary first).
DISPLAY_ORDER = ("summary", "requirements", "tuning", "inputs", "plant", "observers", "gains", "tracking", "closed_loop",
                 "sampled", "simulation", "validity", "implementation", "settings")


@dataclasses.dataclass(frozen=True)
class ReportResult:
    """Where the report went and what it found.

    Attributes
    ----------
    directory : pathlib.Path
    results : dict
        The content of ``results.json``.
    checks_passed, checks_failed : int
        All checks of the summary.
    requirements_failed : int
        Failed requirements (``[requirements]``).
    unstable : list of str
        What is unstable (empty for a stable design).
    audit : bool
        Whether the paper audit was written (``audit.html``, ``audit.md``).
    """

    directory: Path
    results: dict
    checks_passed: int
    checks_failed: int
    requirements_failed: int
    unstable: list
    audit: bool

    def to_dict(self) -> dict:
        """JSON-safe dictionary: directory, check counts, failed requirements, unstable loops, audit and summary."""
        return {"directory": str(self.directory), "checks_passed": self.checks_passed,
                "checks_failed": self.checks_failed, "requirements_failed": self.requirements_failed,
                "unstable": list(self.unstable), "audit": self.audit,
                "summary": self.results["sections"]["summary"]}


def default_directory(design) -> Path:
    """``reports/<design name>`` (relative to the working directory)."""
    return Path("reports") / design.name


class _Stages:
    """Stage timing and the one progress reporter (a tqdm bar on a terminal, silent otherwise)."""

    def __init__(self, total, quiet):
        from ehss_design.studies.progress import Progress

        self.timings = {}
        self.start = time.perf_counter()
        self.bar = Progress(total, label="report", quiet=quiet, unit="stage")

    def run(self, key, title, fn, *args):
        t0 = time.perf_counter()
        self.bar.describe(title)
        try:
            return fn(*args)
        finally:
            self.timings[key] = time.perf_counter() - t0
            self.bar.update(1)

    def close(self):
        self.timings["total"] = time.perf_counter() - self.start
        self.bar.close()


def _gate(ctx, section) -> None:
    bad = [c for c in section.checks if c.passed is False and c.gate]
    for check in bad:
        ctx.results.setdefault("unstable", []).append(f"{check.name} fails ({check.detail})")
        if not ctx.allow_unstable:
            from ehss_design.errors import ComputationError

            raise ComputationError(f"design {ctx.design.name}: {check.name} fails ({check.detail}); "
                                   "use --allow-unstable to report it anyway")


def _limits(ctx, sec) -> tuple:
    """The design's limits and warnings at the top of the summary: ``(limits data, warnings data)``."""
    from ehss_design.design import registry

    limits = ctx.results.get("limits")
    warnings = ctx.results.get("design_warnings", [])
    if limits is None:
        return None, [w.to_dict() for w in warnings]
    L = limits
    envelopes = ctx.results.get("sampled_envelope", {})
    method = ctx.design.table("simulation")["discretization"]
    ends = L.stroke_ends
    sec.table(["limit", "value"], [
        ["hydraulic natural frequency omega_h (mid-stroke)", f"{fmt(L.natural_frequency_rad_s, 4)} rad/s "
                                                             f"({fmt(L.natural_frequency_rad_s / (2 * math.pi), 4)} Hz)"],
        ["hydraulic damping zeta_h (mid-stroke)", fmt(L.damping_ratio, 3)],
        ["omega_h, zeta_h at the stroke ends", ", ".join(f"{fmt(w, 4)} rad/s, {fmt(z, 3)}" for w, z in
                                                         zip(ends["natural_frequency_rad_s"], ends["damping_ratio"]))],
        ["valve bandwidth", "ideal valve (eq 3)" if L.valve_bandwidth_rad_s is None
         else f"{fmt(L.valve_bandwidth_rad_s, 4)} rad/s"],
        ["sampling Nyquist frequency pi/Ts", f"{fmt(L.nyquist_frequency_rad_s, 4)} rad/s (Ts = {fmt(L.sampling_period_s)} s)"],
        ["flow-limited velocity k_t u_max sqrt(P_s)/A", "no command limit" if not math.isfinite(L.max_velocity_m_s)
         else f"{fmt(L.max_velocity_m_s, 4)} m/s (u_max = {fmt(L.u_max_V)} V)"],
        ["force capacity P_s A", f"{fmt(L.force_capacity_N, 4)} N"],
    ], "What limits the design: the actuator and the sampling")
    rows = []
    for name, c in L.controllers.items():
        tau = c.get("max_valve_time_constant_s") or {}
        e = envelopes.get(name)
        m = e.methods.get(method) if e is not None else None
        rows.append([registry.get(name).label, fmt(c["crossover_rad_s"], 4), fmt(c["closed_loop_bandwidth_rad_s"], 4),
                     fmt(c["delay_margin_s"], 4), fmt(tau.get("at_rest"), 4), fmt(tau.get("envelope"), 4),
                     fmt(m["at_rest"], 4) if m else "-", fmt(m["envelope_with_delay"], 4) if m else "-"])
    sec.table(["controller", "loop crossover [rad/s]", "closed-loop -3 dB bandwidth x_d -> x_p [rad/s]",
               "delay margin [s]", "largest valve lag tau, at rest [s]", "tau, envelope [s]",
               f"largest stable Ts, at rest [s] ({method})", "Ts, envelope with delay [s]"], rows,
              "What limits each controller (inf: no limit within the analysed range)")
    rows = []
    for name, c in L.controllers.items():
        em = c.get("envelope_margins")
        if not em:
            continue
        p = em["phase_margin_deg"]["worst_point"]
        where = "at rest" if p.get("kind") == "rest" else f"{p.get('scenario')}, t = {fmt(p.get('time'), 4)} s"
        rows.append([registry.get(name).label]
                    + [f"{fmt(em[k]['at_rest'], 4)} / {fmt(em[k]['worst'], 4)}"
                       for k in ("phase_margin_deg", "disk_phase_margin_deg", "sensitivity_peak", "delay_margin_s")]
                    + [where])
    if rows:
        sec.table(["controller", "phase margin [deg]", "disk phase margin [deg]", "Ms", "delay margin [s]",
                   "worst phase margin at"], rows, "Margins at rest / worst over the operating envelope")
    for w in warnings:
        sec.p(f"Warning `{w.code}`: {w.message}.", style="warning")
    data = L.to_dict()
    for name, entry in data["controllers"].items():
        e = envelopes.get(name)
        if e is not None:
            entry["sampling_period_s"] = {k: {kk: vv for kk, vv in v.items() if "worst" not in kk}
                                          for k, v in e.to_dict()["methods"].items()}
    return data, [w.to_dict() for w in warnings]


def _compared_label(design, controller) -> str:
    """A compared controller's label; LADRC's with its order and bandwidths (which LADRC is compared)."""
    if controller.name != "ladrc":
        return controller.label
    from ehss_design.design import ladrc

    return f"{controller.label} ({ladrc.describe(design.gains('ladrc').provenance)})"


def _summary(ctx, sections, audit_sections) -> Section:
    checks = [c for s in sections for c in s.checks]
    requirements = [c for c in checks if c.kind == "requirement"]
    design_checks = [c for c in checks if c.kind != "requirement"]
    audit_checks = [c for s in audit_sections for c in s.checks]
    d = ctx.design
    from ehss_design.design import registry

    omitted = left_out(d)
    sec = Section("summary", "Summary")
    sec.p(f"Design `{d.name}`: {registry.get(d.controller).label} on the actuator of {fmt(d.plant.m)} kg, "
          f"ram area {fmt(d.plant.A)} m^2, supply {fmt(d.plant.P_s)} Pa; observer bandwidth "
          f"{fmt(d.observer_bandwidth)} rad/s; compared with "
          + ", ".join(_compared_label(d, c) for c in registry.controllers()
                      if c.name != d.controller and c.name not in omitted) + ".")
    if omitted:
        sec.p("Left out, their signals not measured: " + "; ".join(
            f"{registry.get(name).label} {why}" for name, why in omitted.items()) + ".")
    limits_data, warnings_data = _limits(ctx, sec)
    unstable = ctx.results.get("unstable", [])
    if unstable:
        sec.p("UNSTABLE DESIGN: " + "; ".join(unstable) + ". This report was produced on request "
              "(--allow-unstable); its simulations and margins describe an unstable system.", style="warning")
    if requirements:
        failed = [c for c in requirements if c.passed is False]
        sec.p(f"Requirements: {len(requirements) - len(failed)} of {len(requirements)} met"
              + (f"; FAILED: {', '.join(c.name for c in failed)}." if failed else "."),
              style="warning" if failed else "note")
        sec.blocks.append({"kind": "checks", "checks": requirements})
    failed = [c for c in design_checks if c.passed is False]
    sec.p(f"The toolkit's design checks: {len(design_checks) - len(failed)} of {len(design_checks)} pass"
          + (f"; failing: {', '.join(c.name for c in failed)}." if failed else "."),
          style="warning" if failed else "note")
    sec.blocks.append({"kind": "checks", "checks": design_checks})
    summary = ctx.results.get("audit_summary") if audit_sections else None
    if summary is not None:
        sec.p(f"The paper audit (`audit.html`, `audit.md`): {summary.total} items, {summary.errors} errors, "
              + ", ".join(f"{v} {k}" for k, v in summary.others.items()) + ".")
    for w in ctx.warnings:
        sec.p(w, style="warning")
    all_checks = requirements + design_checks
    sec.data = {"requirements": [c.to_dict() for c in requirements],
                "checks": [c.to_dict() for c in design_checks],
                "audit_checks": [c.to_dict() for c in audit_checks],
                "passed": sum(1 for c in all_checks if c.passed), "failed": sum(1 for c in all_checks if c.passed is False),
                "requirements_failed": sum(1 for c in requirements if c.passed is False),
                "unstable": list(unstable), "limits": limits_data, "warnings": warnings_data, "left_out": omitted,
                "all_passed": not any(c.passed is False for c in all_checks) and not unstable}
    return sec


# ----------------------------------------------------------------------------- rendering

def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("ehss_design.presentation.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "html.j2"]),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    env.filters["inline"] = _inline_html
    env.filters["cell_html"] = _cell_html
    env.filters["cell_class"] = _cell_class
    env.filters["cell_md"] = _cell_md
    env.filters["slug"] = _github_slug
    env.tests["math"] = lambda value: isinstance(value, Math)
    return env


def _github_slug(text) -> str:
    kept = "".join(c for c in str(text).lower() if c.isalnum() or c in " -_")
    return kept.replace(" ", "-")


_SUPERSCRIPT = str.maketrans("0123456789-+", "\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079\u207b\u207a")
#: A unit's power (``m^2``, ``s^-1``, ``(m/s)^3``).
_UNIT_POWER = re.compile(r"(?<=[A-Za-z)\]])\^(-?\d+)")
#: A number in e-notation as ``fmt`` writes it (``1e+07``, ``-2.5e-05``), not inside a name (``le1``).
_E_NOTATION = re.compile(r"(?<![\w.])(-?\d+(?:\.\d+)?)e([-+]?)0*(\d+)(?![\w.])")


def typeset(text: str) -> str:
    """Units and numbers as they are printed, for the HTML report: ``m^2`` -> m², ``1e+07`` -> 1×10⁷,
    ``-2.5e-05`` -> −2.5×10⁻⁵ (the Markdown report, results.json and code keep the plain forms).

    Examples
    --------
    >>> typeset("A [m^2] = 1e+07, s^-1, 2.5e-05, l1e2, le1")
    'A [m²] = 1×10⁷, s⁻¹, 2.5×10⁻⁵, l1e2, le1'
    """
    def power(match):
        sign = "-" if match.group(2) == "-" else ""
        return f"{match.group(1)}\u00d710{(sign + match.group(3)).translate(_SUPERSCRIPT)}"

    text = _E_NOTATION.sub(power, text)
    return _UNIT_POWER.sub(lambda m: m.group(1).translate(_SUPERSCRIPT), text)


def _inline_html(text):
    from markupsafe import Markup, escape

    parts = str(text).split("`")
    return Markup("".join(f"<code>{escape(p)}</code>" if i % 2 else str(escape(typeset(p)))
                          for i, p in enumerate(parts)))


def _cell_html(cell):
    from markupsafe import Markup

    if isinstance(cell, Math):
        return Markup(cell.mathml())
    return _inline_html(cell)


#: A table cell that is one number (real or complex, as ``fmt`` writes it) or a list of them: kept on one line.
_NUMBER_CELL = re.compile(r"^\s*-?(?:\d[\d.]*(?:e[-+]?\d+)?|inf|nan)(?:\s*[-+]\s*(?:\d[\d.]*(?:e[-+]?\d+)?|inf|nan)j)?"
                          r"(?:\s*\(.*\))?\s*$", re.I)


def _cell_class(cell):
    """The cell's ``class`` attribute: a :class:`Verdict` by whether its answer is the good one, PASS/FAIL,
    ``num`` for a number (never broken across lines)."""
    from markupsafe import Markup

    if isinstance(cell, Verdict):
        kind = "good" if cell.good else "bad"
    elif isinstance(cell, str) and cell in ("PASS", "FAIL"):
        kind = "good" if cell == "PASS" else "bad"
    elif isinstance(cell, str) and _NUMBER_CELL.match(cell):
        kind = "num"
    else:
        return ""
    return Markup(f' class="{kind}"')


def _cell_md(cell) -> str:
    if isinstance(cell, Math):
        return "$" + cell.latex().replace("|", r"\vert ") + "$"
    return str(cell).replace("|", "\\|").replace("\n", " ")


def _figure_source(directory: Path, block: dict) -> tuple:
    svg = directory / block["svg"]
    if svg.stat().st_size <= EMBED_SVG_LIMIT or not block.get("png"):
        raw, mime = svg.read_bytes(), "image/svg+xml"
    else:
        raw, mime = (directory / block["png"]).read_bytes(), "image/png"
    return mime, f"data:{mime};base64,{base64.b64encode(raw).decode('ascii')}"


def render_html(directory: Path, design, sections: list, results: dict, title: str, kind: str = "design") -> str:
    """A self-contained HTML report (figures as data URIs, inline CSS, MathML, no scripts)."""
    for sec in sections:
        for block in sec.blocks:
            if block["kind"] == "figure":
                block["mime"], block["src"] = _figure_source(directory, block)
    return _environment().get_template("report.html.j2").render(design=design, sections=sections, results=results,
                                                              title=title, kind=kind)


def render_markdown(design, sections: list, results: dict, title: str, kind: str = "design") -> str:
    """The Markdown report (figures linked from ``figures/``, math as ``$...$``, which GitHub renders)."""
    return _environment().get_template("report.md.j2").render(design=design, sections=sections, results=results,
                                                            title=title, kind=kind)


def _hand_over_figures(writer, section) -> None:
    """Give the section's new figures to the writer (saved while the next stages compute)."""
    for block in section.blocks:
        if block["kind"] == "figure" and "figure" in block:
            block["name"] = writer.unique_name(block["name"])     # one file per figure, whatever the scenarios
            writer.submit(block.pop("figure"), block["name"])


def _figure_files(sections, files: dict) -> None:
    for sec in sections:
        for block in sec.blocks:
            if block["kind"] == "figure" and block["name"] in files:
                block.update(files[block["name"]])


# ----------------------------------------------------------------------------- entry point

def _design_sections(ctx, stages, writer, staging) -> list:
    """The design's stages in order; a helper process compiles the engine kernels until the simulation stage."""
    sections = []
    with contextlib.ExitStack() as compiling:
        compiling.enter_context(kernel_compilation(ctx))
        for key, title, function in STAGES:
            if function is simulation_section:
                stages.run("kernels", "Compiling the engine", compiling.close)
            args = (ctx, staging) if function is implementation_section else (ctx,)
            section = stages.run(key, title, function, *args)
            sections.append(section)
            _hand_over_figures(writer, section)
            _gate(ctx, section)
    return sections


@on_one_blas_thread
def build_report(design, directory=None, *, audit=None, allow_unstable: bool = False, overwrite: bool = False,
                 quiet: bool = False, parallel_figures: bool = True) -> ReportResult:
    """Run the whole pipeline for ``design`` and publish its report in ``directory``.

    Parameters
    ----------
    design : ehss_design.design.Design
    directory : path-like, optional
        Default ``reports/<design name>``. It may be missing, empty, or an
        earlier report of the same design; an earlier report of another design
        is replaced only with ``overwrite``, and anything else is refused.
    audit : bool, optional
        Also write the paper audit (``audit.html``, ``audit.md``); default: for
        the paper's design only.
    allow_unstable : bool
        Produce the report even when the design's own controller is unstable
        (the summary then says so prominently); otherwise a
        :class:`~ehss_design.errors.ComputationError` stops it early.
    overwrite : bool
        Replace an earlier report of another design.
    quiet : bool
        No progress bar.
    parallel_figures : bool
        Save the figures in a helper process while the report computes
        (:class:`~ehss_design.presentation.report.figures.FigureWriter`); the
        files are the same without it.

    Returns
    -------
    ReportResult
    """
    target = Path(directory) if directory is not None else default_directory(design)
    output.check_target(target, design.name, overwrite=overwrite)   # a bad path is refused before anything moves
    target = output.resolve_target(target)        # a symbolic link: the report goes where it points
    output.recover(target)                        # a publish a killed run left half-way is completed or undone
    output.check_target(target, design.name, overwrite=overwrite)
    check_requirement_tables(design)
    tuned = tune_record(design) is not None                 # an unreadable record is refused before any work
    want_audit = design.is_paper if audit is None else bool(audit)
    ctx = Context(design=design, allow_unstable=allow_unstable, audit=want_audit)
    stages = _Stages(len(STAGES) + 2 + (len(AUDIT_STAGES) if want_audit else 0) + 1 + tuned, quiet)
    staging = output.staging_directory(target)
    writer = FigureWriter(staging / "figures", parallel=parallel_figures)
    import matplotlib

    # the writer keeps every figure open until its file is written: a report has more than pyplot's 20
    with matplotlib.rc_context({"figure.max_open_warning": 0}):
        try:
            sections = _design_sections(ctx, stages, writer, staging)
            sections.append(stages.run("requirements", "Requirements", requirements_section, ctx))
            if tuned:
                section = stages.run("tuning", "How the gains were chosen", tuning_section, ctx)
                _hand_over_figures(writer, section)
                sections.append(section)
            audit_sections = [stages.run(key, title, fn, ctx) for key, title, fn in AUDIT_STAGES] if want_audit else []
            for section in audit_sections:
                _hand_over_figures(writer, section)
            rank = {key: i for i, key in enumerate(DISPLAY_ORDER)}
            sections.sort(key=lambda sec: rank.get(sec.key, len(rank)))
            sections = [_summary(ctx, sections, audit_sections)] + sections

            def write():
                _figure_files(sections + audit_sections, writer.close())
                results = {"design": jsonable(design.to_dict()),
                           "sections": {s.key: jsonable(s.data) for s in sections},
                           "meta": {"versions": ctx.results.get("versions", {}), "audit": want_audit}}
                if want_audit:
                    results["audit"] = {s.key: jsonable(s.data) for s in audit_sections}
                title = f"Design report: {design.name}"
                (staging / "report.md").write_text(render_markdown(design, sections, results, title), encoding="utf-8")
                (staging / "report.html").write_text(render_html(staging, design, sections, results, title),
                                                     encoding="utf-8")
                if want_audit:
                    atitle = "The paper audit: printed against derived"
                    (staging / "audit.md").write_text(render_markdown(design, audit_sections, results, atitle, "audit"),
                                                      encoding="utf-8")
                    (staging / "audit.html").write_text(render_html(staging, design, audit_sections, results, atitle,
                                                                    "audit"), encoding="utf-8")
                design.save(staging / "design.toml")
                results["meta"]["timings_s"] = dict(stages.timings)
                (staging / "results.json").write_text(json_text(results, indent=1) + "\n",
                                                      encoding="utf-8")
                return results

            results = stages.run("write", "Figures, HTML, Markdown, JSON", write)
            from ehss_design import __version__

            output.write_manifest(staging, {"toolkit_version": __version__, "design": design.name})
            output.normalise_permissions(staging)
            published = output.publish_directory(staging, target, design.name, overwrite=overwrite)
        except BaseException:
            writer.abort()
            try:
                output.discard(staging)
            except OSError:                           # left marked: the next run's recover() removes it
                output.release(staging)
            raise
        finally:
            stages.close()
    summary = results["sections"]["summary"]
    return ReportResult(published, results, summary["passed"], summary["failed"], summary["requirements_failed"],
                        list(summary["unstable"]), want_audit)

