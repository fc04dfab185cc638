"""The design report: run the whole pipeline for one design and write HTML, Markdown and JSON.

:func:`build_report` runs every stage for a :class:`~ehss_design.model.parameters.Design`
(symbolic derivation, observer design, error tracking, closed loop, nonlinear
simulation), collects the result objects of the computing modules into
sections (:mod:`ehss_design.presentation.report.sections`), renders them with the jinja2
templates in ``templates/`` and publishes the report directory atomically
(:mod:`ehss_design.presentation.report.output`).

The report directory holds ``report.html`` (self-contained), ``report.md`` with
``figures/`` (SVG and PNG), ``results.json`` (every number shown),
``design.toml`` (the complete inputs) and ``manifest.json`` (marks the
directory as a report so a later run may replace it).
"""

from ehss_design.presentation.report.builder import build_report, collect_sections, ReportResult, Progress, default_directory
from ehss_design.presentation.report.output import publish_directory, check_target, is_report_directory, MANIFEST
from ehss_design.presentation.report.sections import Section, Check, MODELLING_CHOICES
try:  # registers the report_cold_s benchmark with ehss_design.studies.bench
    from ehss_design.presentation.report import bench as _bench  # noqa: F401
except ModuleNotFoundError as _exc:  # pragma: no cover - toolkit without the benchmark module
    if _exc.name != "ehss_design.studies.bench":
        raise

__all__ = [
    "build_report",
    "collect_sections",
    "ReportResult",
    "Progress",
    "default_directory",
    "publish_directory",
    "check_target",
    "is_report_directory",
    "MANIFEST",
    "Section",
    "Check",
    "MODELLING_CHOICES",
]
