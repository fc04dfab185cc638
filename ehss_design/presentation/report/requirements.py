"""The user's ``[requirements]``, each checked against the design's own controller: pass or fail, with the value.

The keys (see the design-file reference, and
:mod:`ehss_design.studies.requirements`, which measures them for ``tune`` too)
are compared with the results the report computed once: the linearised margins and the noise gain of the
closed-loop analysis, the sampled-data check, and every scenario's largest
tracking error and command. A key that is not given is not checked; a
per-scenario table naming a scenario the design does not have is refused
before any work.
"""

from ehss_design.presentation.report.blocks import Section, fmt
from ehss_design.studies.requirements import REQUIREMENTS, check_requirement_tables, requirement_values

__all__ = ["check_requirement_tables", "requirements_section", "REQUIREMENTS"]


def requirements_section(ctx) -> Section:
    """The requirements, evaluated; the summary lists them first."""
    d = ctx.design
    table = {k: v for k, v in d.table("requirements").items() if v is not None}
    sec = Section("requirements", "Requirements")
    controller = d.controller
    from ehss_design.design import registry

    label = registry.get(controller).label
    closed = ctx.results.get("closed_loop", {}).get(controller)
    sims = ctx.results.get("simulation", {})
    rows = []
    if not table:
        sec.p("The design file has no [requirements]; only the toolkit's own checks apply.")
    for key, limit in table.items():
        what, unit, op = REQUIREMENTS[key]
        measured = []
        if key in ("max_tracking_error", "max_command"):
            runs = {scenario: result.results.get(controller) for scenario, result in sims.items()
                    if result.results.get(controller) is not None}
            measured = [(f"{what}, scenario {scenario}", value, bound)
                        for scenario, value, bound in requirement_values(key, limit, runs=runs)]
        elif closed is not None:
            measured = [(what, value, bound) for _, value, bound in requirement_values(key, limit, closed=closed)]
        for name, value, bound in measured:
            passed = None if value is None else (value >= bound if op == ">=" else value <= bound)
            suffix = f" {unit}" if unit else ""
            detail = f"{label}: {fmt(value, 4)}{suffix} (required {op} {fmt(bound)}{suffix})"
            sec.check(name, passed, detail, kind="requirement", measured=value, limit=bound)
            rows.append([name, f"{op} {fmt(bound)} {unit}".strip(), f"{fmt(value, 4)} {unit}".strip(),
                         {True: "PASS", False: "FAIL", None: "N/A"}[passed]])
    if rows:
        sec.table(["requirement", "required", f"measured ({label})", "result"], rows,
                  f"Requirements of design {d.name}, checked on {label}")
    sec.data = {"controller": controller, "requirements": table,
                "checks": [c.to_dict() for c in sec.checks]}
    return sec
