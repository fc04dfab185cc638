"""The design report and the paper audit: every stage for one design, written as HTML, Markdown and JSON.

:func:`build_report` runs the stages of :mod:`~ehss_design.presentation.report.design_report`
for a :class:`~ehss_design.design.Design` (plant, observers, gains, error
tracking, closed loop, sampled data, simulations of its scenarios, physical
validity, implementation), checks its ``[requirements]``, and -- for the
paper's design, or on request -- writes the paper audit from the same runs. The
report directory holds ``report.html`` (self-contained, MathML), ``report.md``
with ``figures/``, ``audit.html``/``audit.md`` (with the audit),
``results.json`` (every number shown), ``design.toml`` (the complete inputs),
``implementation/`` (the exported controller) and ``manifest.json``.
"""

from ehss_design.presentation.report.builder import ReportResult, build_report, default_directory
from ehss_design.presentation.report.output import MANIFEST, check_target, is_report_directory, publish_directory

__all__ = ["build_report", "ReportResult", "default_directory", "publish_directory", "check_target",
           "is_report_directory", "MANIFEST"]
