"""The user's ``[requirements]``, each checked against the design's own controller: pass or fail, with the value.

The keys (see the design-file reference) are compared with the results the
report computed once: the linearised margins and the noise gain of the
closed-loop analysis, the sampled-data check, and every scenario's largest
tracking error and command. A key that is not given is not checked; a
per-scenario table naming a scenario the design does not have is refused
before any work.
"""

from ehss_design.errors import InputError
from ehss_design.presentation.report.blocks import Section, fmt

__all__ = ["check_requirement_tables", "requirements_section", "REQUIREMENTS"]

#: key -> (what is measured, unit, comparison): ">=" the measured value must reach the limit, "<=" stay below.
REQUIREMENTS = {
    "phase_margin_deg": ("phase margin", "deg", ">="),
    "disk_margin_deg": ("disk phase margin", "deg", ">="),
    "sensitivity_peak": ("sensitivity peak Ms", "", "<="),
    "max_tracking_error": ("largest |x1 - x_d|", "m", "<="),
    "max_command": ("largest |u|", "V", "<="),
    "sampling_period": ("longest sampling period keeping the phase margin", "s", ">="),
    "noise_gain": ("peak gain from position-sensor noise to u", "V/m", "<="),
}


def check_requirement_tables(design) -> None:
    """Refuse per-scenario requirements that name a scenario the design does not have (before any work)."""
    table = design.table("requirements")
    names = set(design.scenario_names)
    for key in ("max_tracking_error", "max_command"):
        value = table.get(key)
        if isinstance(value, dict):
            for name in value:
                if name not in names:
                    raise InputError(f"requirements.{key}.{name}", value[name],
                                     f"names no scenario of the design (scenarios: {', '.join(sorted(names))})")


def _limit_for(value, scenario):
    if isinstance(value, dict):
        return value.get(scenario)
    return value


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
            for scenario, result in sims.items():
                bound = _limit_for(limit, scenario)
                run = result.results.get(controller)
                if bound is None or run is None:
                    continue
                value = run.metrics.max_abs_error if key == "max_tracking_error" else run.effort.control_peak
                measured.append((f"{what}, scenario {scenario}", value, bound))
        elif closed is not None:
            if key == "phase_margin_deg":
                value = closed.margins.phase_margin_deg
            elif key == "disk_margin_deg":
                value = closed.margins.disk_phase_margin_deg
            elif key == "sensitivity_peak":
                value = closed.margins.sensitivity_peak
            elif key == "noise_gain":
                value = closed.noise_gain
            else:  # sampling_period
                check = (closed.sampling or {}).get(closed.sampling_method)
                value = check.max_period_for_phase_margin_s if check is not None else None
            measured.append((what, value, limit))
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
