"""Build the design report: run the stages, save figures, render, publish atomically.

The stages run in order (see :data:`STAGES`); each produces a
:class:`~ehss_design.presentation.report.sections.Section`. The report is written into a
staging directory next to the target and moved into place only when every file
is complete (:func:`~ehss_design.presentation.report.output.publish_directory`).
"""

import base64
import dataclasses
import json
import os
import shutil
import sys
import time
from pathlib import Path

import jinja2

from ehss_design.errors import InputError
from ehss_design.results import jsonable
from ehss_design.presentation.report import output
from ehss_design.presentation.report.analysis import analysis_options, closed_loop_section, complete_design, observers_section, scenarios_of, simulation_options, simulation_section, tracking_section
from ehss_design.presentation.report.sections import Context, Section, PendingAPI, errata_section, inputs_section, pending_section, plant_section, settings_section, summary_section

__all__ = ["STAGES", "DISPLAY_ORDER", "Progress", "ReportResult", "build_report", "collect_sections",
           "default_directory", "render_html", "render_markdown", "EMBED_SVG_LIMIT"]

#: The stages in the order they run: (key, title, section function). The stability of the
#: design (observers, closed loop) is known before the slower stages run, so an unstable design
#: stops early; the sections are shown in :data:`DISPLAY_ORDER`.
STAGES = [
    ("inputs", "Inputs", inputs_section),
    ("plant", "Plant model and the derived jerk form", plant_section),
    ("observers", "Observer design", observers_section),
    ("closed_loop", "Closed loop (linearised)", closed_loop_section),
    ("errata", "The paper's printed equations against the derived ones", errata_section),
    ("tracking", "Error-tracking analysis", tracking_section),
    ("simulation", "Nonlinear simulation, Cases 1 and 2", simulation_section),
]

#: Section order in the report (sections not listed follow in the order they ran).
DISPLAY_ORDER = ("summary", "inputs", "plant", "errata", "observers", "tracking", "closed_loop",
                 "simulation", "settings")

#: SVG figures up to this size [bytes] are embedded as SVG in the HTML, larger ones as PNG.
EMBED_SVG_LIMIT = 600_000


class Progress:
    """Stage-by-stage progress on a stream (stderr by default); silent when ``quiet``."""

    def __init__(self, quiet: bool = False, stream=None):
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.timings = {}
        self._start = time.perf_counter()

    def _say(self, text):
        if not self.quiet:
            print(text, file=self.stream, flush=True)

    #: Number of stages of a full report (set by :func:`build_report`), for the ``[i/n]`` prefix.
    total = None

    def stage(self, key: str, title: str):
        """Context manager announcing a stage and recording how long it took."""
        count = len(self.timings) + 1
        prefix = f"[{count}/{self.total}] " if self.total else ""
        return _Stage(self, key, prefix + title)

    def done(self, text: str):
        self.timings["total"] = time.perf_counter() - self._start
        self._say(f"{text} ({self.timings['total']:.1f} s)")


class _Stage:
    def __init__(self, progress, key, title):
        self.progress, self.key, self.title = progress, key, title

    def __enter__(self):
        self.t0 = time.perf_counter()
        self.progress._say(f"  {self.title} ...")
        return self

    def __exit__(self, exc_type, exc, tb):
        elapsed = time.perf_counter() - self.t0
        self.progress.timings[self.key] = elapsed
        state = "failed" if exc_type else "done"
        self.progress._say(f"  {self.title}: {state} in {elapsed:.2f} s")
        return False


@dataclasses.dataclass(frozen=True)
class ReportResult:
    """Where the report went and what it found.

    Attributes
    ----------
    directory : pathlib.Path
        The published report directory.
    results : dict
        The content of ``results.json``.
    checks_passed, checks_failed : int
        Design checks of the summary.
    unstable : list of str
        What is unstable (empty for a stable design).
    """

    directory: Path
    results: dict
    checks_passed: int
    checks_failed: int
    unstable: list

    def to_dict(self) -> dict:
        return {"directory": str(self.directory), "checks_passed": self.checks_passed,
                "checks_failed": self.checks_failed, "unstable": list(self.unstable),
                "summary": self.results["sections"]["summary"]}


def default_directory(design) -> Path:
    """``reports/<design name>`` (relative to the working directory)."""
    return Path("reports") / design.name


def collect_sections(design, *, allow_unstable: bool = False, progress: Progress | None = None):
    """Run every stage for ``design``; return the context and the sections (summary first).

    Raises
    ------
    InputError
        When the design is unstable and ``allow_unstable`` is false (checked as
        soon as the stability is known, before the long stages run).
    """
    progress = progress or Progress(quiet=True)
    analysis_options(design)  # bad [analysis] / [simulation] / [scenario] tables stop here, before any stage
    simulation_options(design)
    scenarios_of(design)
    ctx = Context(design=design, allow_unstable=allow_unstable)
    sections = []
    for key, title, function in STAGES:
        with progress.stage(key, title):
            try:
                section = function(ctx)
            except PendingAPI as missing:
                section = pending_section(key, title, str(missing))
        sections.append(section)
        _gate_stability(ctx, section)
    with progress.stage("settings", "Settings and versions"):
        sections.append(settings_section(ctx))
    rank = {key: i for i, key in enumerate(DISPLAY_ORDER)}
    sections.sort(key=lambda sec: rank.get(sec.key, len(rank)))  # stable: unlisted keep their order
    summary = summary_section(ctx, sections)
    return ctx, [summary] + sections


def _gate_stability(ctx: Context, section: Section) -> None:
    """Stop early on an unstable design unless it was asked for."""
    bad = [c for c in section.checks if c.passed is False and c.gate]
    for check in bad:
        text = f"{check.name} fails ({check.detail})"
        ctx.results.setdefault("unstable", []).append(text)
        if not ctx.allow_unstable:
            raise InputError("design", ctx.design.name,
                             f"{check.name} fails ({check.detail}); use --allow-unstable to report it anyway")


# ----------------------------------------------------------------------------- rendering

def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("ehss_design.presentation.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "html.j2"]),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
        keep_trailing_newline=True)
    env.filters["inline"] = _inline_html
    env.filters["md_cell"] = lambda text: str(text).replace("|", "\\|").replace("\n", " ")
    env.filters["slug"] = _github_slug
    return env


def _github_slug(text) -> str:
    """The anchor a code-hosting site gives a Markdown heading (GitHub's rule)."""
    kept = "".join(c for c in str(text).lower() if c.isalnum() or c in " -_")
    return kept.replace(" ", "-")


def _inline_html(text) -> "jinja2.utils.Markup":
    """Escape ``text`` and turn ```code``` spans into ``<code>`` elements."""
    from markupsafe import Markup, escape

    parts = str(text).split("`")
    out = []
    for i, part in enumerate(parts):
        out.append(f"<code>{escape(part)}</code>" if i % 2 else str(escape(part)))
    return Markup("".join(out))


def _figure_source(directory: Path, block: dict) -> tuple:
    """``(mime, data-uri)`` for a saved figure: SVG when small enough, otherwise PNG."""
    svg = directory / block["svg"]
    if svg.stat().st_size <= EMBED_SVG_LIMIT:
        raw, mime = svg.read_bytes(), "image/svg+xml"
    else:
        raw, mime = (directory / block["png"]).read_bytes(), "image/png"
    return mime, f"data:{mime};base64,{base64.b64encode(raw).decode('ascii')}"


def render_html(directory: Path, design, sections: list, results: dict) -> str:
    """The self-contained HTML report (figures as data URIs, inline CSS, no scripts)."""
    for sec in sections:
        for block in sec.blocks:
            if block["kind"] == "figure":
                block["mime"], block["src"] = _figure_source(directory, block)
    return _environment().get_template("report.html.j2").render(
        design=design, sections=sections, results=results)


def render_markdown(design, sections: list, results: dict) -> str:
    """The Markdown report (figures linked from ``figures/``)."""
    return _environment().get_template("report.md.j2").render(
        design=design, sections=sections, results=results)


#: Lines with more points than this are rasterised inside the SVG (a 10-s run has 1e5 samples).
RASTERIZE_POINTS = 5000


def _rasterize_long_lines(fig) -> None:
    """Rasterise very long lines (time histories) so the SVG stays small; axes and text stay vector."""
    for ax in fig.axes:
        for line in ax.get_lines():
            if len(line.get_xdata()) > RASTERIZE_POINTS:
                line.set_rasterized(True)
        for collection in ax.collections:
            offsets = collection.get_offsets()
            if offsets is not None and len(offsets) > RASTERIZE_POINTS:
                collection.set_rasterized(True)


#: Drawing options of every report figure: deterministic SVG ids, text as paths, and a
#: simplification threshold of 1 px that keeps dense time histories fast to draw.
FIGURE_RC = {"svg.hashsalt": "ehss-design", "svg.fonttype": "path",
             "path.simplify": True, "path.simplify_threshold": 1.0}


def _save_one(payload) -> None:
    """Save one pickled figure (runs in a worker process)."""
    import pickle

    import matplotlib

    from ehss_design.presentation import plots

    data, directory, name = payload
    with matplotlib.rc_context(FIGURE_RC):
        plots.save_figure(pickle.loads(data), directory, name)


def _save_figures(sections: list, directory: Path, workers: int | None = None) -> None:
    """Save every figure block as SVG and PNG under ``directory/figures``.

    Drawing SVG and PNG of the long time histories is the slowest part of the
    report, so the figures are saved by ``workers`` processes (default: up to two,
    the cores the issue budgets for); with one worker, or when a figure cannot
    be pickled, they are saved here.
    """
    import pickle

    import matplotlib

    from ehss_design.presentation import plots

    figures = directory / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    jobs = []
    for sec in sections:
        for block in sec.blocks:
            if block["kind"] == "figure" and "figure" in block:
                fig = block.pop("figure")
                _rasterize_long_lines(fig)
                jobs.append((fig, block["name"]))
                block["svg"] = f"figures/{block['name']}.svg"
                block["png"] = f"figures/{block['name']}.png"
    if workers is None:
        workers = min(2, os.cpu_count() or 1, len(jobs))
    if workers > 1:
        try:
            payloads = [(pickle.dumps(fig), figures, name) for fig, name in jobs]
        except Exception:  # an unpicklable artist: draw here
            payloads = None
        if payloads is not None:
            import concurrent.futures
            import multiprocessing

            import matplotlib.pyplot as plt

            context = multiprocessing.get_context("spawn")
            with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
                # largest first, so the two workers finish together
                order = sorted(range(len(payloads)), key=lambda i: -len(payloads[i][0]))
                list(pool.map(_save_one, [payloads[i] for i in order]))
            for fig, _ in jobs:
                plt.close(fig)
            return
    with matplotlib.rc_context(FIGURE_RC):
        for fig, name in jobs:
            plots.save_figure(fig, figures, name)


# ----------------------------------------------------------------------------- entry point

def build_report(design, directory=None, *, allow_unstable: bool = False, quiet: bool = False,
                 progress: Progress | None = None) -> ReportResult:
    """Run the whole pipeline for ``design`` and publish the report in ``directory``.

    Parameters
    ----------
    design : ehss_design.model.parameters.Design
        The design (plant, observer bandwidth and pattern, controller gains, extra tables).
    directory : path-like, optional
        Target directory; default ``reports/<design.name>``. It may be missing,
        empty or an earlier report; anything else is refused.
    allow_unstable : bool
        Produce the report even when the observer or the closed loop is unstable
        (the summary then says so prominently). Otherwise an unstable design
        raises :class:`~ehss_design.errors.InputError` before the long stages.
    quiet : bool
        No progress on stderr.
    progress : Progress, optional
        Progress reporter (overrides ``quiet``).

    Returns
    -------
    ReportResult
    """
    target = Path(directory) if directory is not None else default_directory(design)
    output.check_target(target)
    scenarios_of(design)  # a bad [scenario] stops here, like the other tables below
    design = complete_design(design)  # every input made explicit (validates [analysis], [simulation])
    progress = progress or Progress(quiet=quiet)
    progress.total = len(STAGES) + 2  # the stages, settings, and writing the files
    progress._say(f"ehss-design report: design {design.name!r} -> {target}")
    import matplotlib

    # the figures stay open until they are saved together; a report with an extra scenario has
    # more than matplotlib's default 20, which is expected here
    with matplotlib.rc_context({"figure.max_open_warning": 0}):
        ctx, sections = collect_sections(design, allow_unstable=allow_unstable, progress=progress)
    staging = output.staging_directory(target)
    try:
        with progress.stage("write", "Figures, HTML, Markdown, JSON"):
            _save_figures(sections, staging)
            results = {
                "design": jsonable(design.to_dict()),
                "sections": {s.key: jsonable(s.data) for s in sections},
                "meta": {"timings_s": dict(progress.timings), "versions": ctx.results.get("versions", {})},
            }
            (staging / "report.md").write_text(render_markdown(design, sections, results), encoding="utf-8")
            (staging / "report.html").write_text(render_html(staging, design, sections, results),
                                                 encoding="utf-8")
            design.save(staging / "design.toml")
            for leftover in staging.glob(".*.tmp"):
                leftover.unlink()
            results["meta"]["timings_s"] = dict(progress.timings)
            (staging / "results.json").write_text(
                json.dumps(results, indent=1, allow_nan=False, sort_keys=False) + "\n", encoding="utf-8")
            from ehss_design import __version__
            output.write_manifest(staging, {"toolkit_version": __version__, "design": design.name})
            output.normalise_permissions(staging)
        published = output.publish_directory(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    summary = results["sections"]["summary"]
    progress.done(f"report written to {target}")
    return ReportResult(published, results, summary["passed"], summary["failed"], list(summary["unstable"]))
