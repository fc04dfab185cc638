"""The user's ``[requirements]``, each checked against the design's own controller: pass or fail, with the value.

The keys (see the design-file reference, and
:mod:`ehss_design.studies.requirements`, which defines them and measures them for ``tune`` too)
are compared with the results the report computed once: the linearised margins (the worst over
the operating envelope where the report has it) and the noise gain of the closed-loop analysis,
the sampled-data check (at rest, and over the envelope with the computation delay), and every
scenario's largest tracking error and command. A key that is not given is not checked; a
per-scenario table naming a scenario the design does not have is refused before any work. A
failed requirement names its measured cause and the knob that moves it (:func:`diagnose`).
"""

import math

from ehss_design.presentation.report.blocks import Section, fmt
from ehss_design.studies.requirements import REQUIREMENTS, _limit_for, check_requirement_tables, requirement_values

__all__ = ["diagnose", "check_requirement_tables", "requirements_section", "REQUIREMENTS"]


def diagnose(ctx, key, scenario=None) -> dict:
    """The limiting cause a failed requirement's measurement points to, and the knob that moves it.

    Returns ``{"cause", "knob", "value"}`` (``value``: the setting that would
    meet it where one can be computed, else None), from what the report
    measured: the scenario's flow and force capacity, the run's saturation
    and pressure limit, the sensor noise, the margins at rest and over the
    operating envelope, the envelope's sampled-data limit with the delay.
    """
    d = ctx.design
    controller = d.controller
    closed = ctx.results.get("closed_loop", {}).get(controller)
    limits = ctx.results.get("limits")
    warnings = {(w.code, w.details.get("scenario")): w for w in ctx.results.get("design_warnings", [])}
    if key in ("max_tracking_error", "max_command"):
        flow = warnings.get(("scenario_beyond_flow_capacity", scenario))
        if flow is not None:
            need = flow.details.get("peak_command_V")
            return {"cause": f"flow limit: the scenario needs a valve command of {fmt(need, 4)} V "
                             f"beyond u_max = {fmt(flow.details.get('u_max_V'))} V",
                    "knob": f"the valve (a command range or flow gain k_t at least {fmt(need, 3)} / "
                            f"{fmt(flow.details.get('u_max_V'))} times larger) or a slower scenario", "value": need}
        force = warnings.get(("scenario_beyond_force_capacity", scenario))
        if force is not None:
            return {"cause": f"pressure limit: the scenario needs {fmt(100 * force.details['fraction'], 3)} % of "
                             "the force capacity P_s A", "knob": "the supply pressure or the ram area",
                    "value": force.details["peak_force_N"] / (2.0 / 3.0)}
        run = ctx.results.get("simulation", {}).get(scenario)
        run = run.results.get(controller) if run is not None else None
        validity = run.validity if run is not None else {}
        if validity.get("saturated"):
            return {"cause": f"saturation: the command is at u_max {fmt(100 * validity.get('saturation_fraction', 0), 3)}"
                             " % of the time", "knob": "the valve's command range, or a lower tracking bandwidth",
                    "value": None}
        if validity.get("pressure_limit_reached"):
            return {"cause": "pressure limit: |P_L| reached P_s in the run", "knob": "the supply pressure or the area",
                    "value": None}
        if any(d.table("simulation")["noise_std"]):
            return {"cause": "sensor noise ([simulation] noise_std)", "knob": "the sensor, or a lower observer "
                                                                               "bandwidth", "value": None}
        return {"cause": "the tracking bandwidth: the error is the loop's own response to this reference",
                "knob": "the tracking or observer bandwidth", "value": None}
    if key == "sampling_period":
        envelope = ctx.results.get("sampled_envelope", {}).get(controller)
        method = closed.sampling_method if closed is not None else "zoh"
        if envelope is not None and method in envelope.methods:
            m = envelope.methods[method]
            p = m["worst_point"] or {}
            where = "at rest" if p.get("kind") == "rest" else f"scenario {p.get('scenario')} at t = {fmt(p.get('time'), 4)} s"
            return {"cause": f"sampling: stable over the operating envelope with the computation delay up to "
                             f"Ts = {fmt(m['envelope_with_delay'], 4)} s (worst point {where})",
                    "knob": f"the sampling period (Ts <= {fmt(m['envelope_with_delay'], 3)} s) or a lower "
                            "tracking bandwidth", "value": m["envelope_with_delay"]}
        return {"cause": "sampling", "knob": "the sampling period", "value": None}
    if key == "noise_gain":
        return {"cause": f"noise: the gain from position noise to u peaks at {fmt(closed.noise_gain_frequency, 4)} "
                         "rad/s" if closed is not None else "noise", "knob": "the observer bandwidth, or the sensor",
                "value": None}
    # margins
    where = ""
    if closed is not None:
        m = closed.margins
        where = f" (crossover {fmt(m.gain_crossover_frequency, 4)} rad/s"
        if limits is not None:
            where += f", hydraulic natural frequency {fmt(limits.natural_frequency_rad_s, 4)} rad/s"
        where += ")"
    envelope_key = {"disk_margin_deg": "disk_phase_margin_deg"}.get(key, key)
    worst = ((limits.controllers.get(controller, {}).get("envelope_margins") or {}).get(envelope_key)
             if limits is not None else None)
    if worst is not None and worst.get("worst") != worst.get("at_rest") and worst.get("worst_point"):
        p = worst["worst_point"]
        at = (f"at rest at x_p = {fmt(p.get('x_p'), 3)} m" if p.get("kind") == "rest"
              else f"scenario {p.get('scenario')} at t = {fmt(p.get('time'), 4)} s")
        cause = (f"margins over the operating envelope: worst {fmt(worst['worst'], 4)} {at}, valve opening "
                 f"{'u > 0' if p.get('valve_direction', 1) > 0 else 'u < 0'}" + where)
    else:
        cause = "margins at rest under the [analysis] load" + where
    return {"cause": cause, "knob": "the tracking and observer bandwidths (a lower loop crossover)", "value": None}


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
    rows, diagnoses = [], []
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
                measured.append((f"{what}, scenario {scenario}", value, bound, scenario))
        elif closed is not None:
            # the margins' worst case over the operating envelope, the sampling period's envelope limit
            limits = ctx.results.get("limits")
            worst = (limits.controllers.get(controller, {}).get("envelope_margins") or {}) if limits else {}
            sampled = ctx.results.get("sampled_envelope", {}).get(controller)
            [(_, value, _)] = requirement_values(key, limit, closed=closed, envelope_margins=worst, sampled=sampled)
            measured.append((what, value, limit, None))
        for name, value, bound, scenario in measured:
            passed = None if value is None else (value >= bound if op == ">=" else value <= bound)
            suffix = f" {unit}" if unit else ""
            detail = f"{label}: {fmt(value, 4)}{suffix} (required {op} {fmt(bound)}{suffix})"
            if passed is False:
                found = diagnose(ctx, key, scenario)
                diagnoses.append({"requirement": name, **found})
                detail += f"; cause: {found['cause']}; change: {found['knob']}"
            sec.check(name, passed, detail, kind="requirement", measured=value, limit=bound)
            rows.append([name, f"{op} {fmt(bound)} {unit}".strip(), f"{fmt(value, 4)} {unit}".strip(),
                         {True: "PASS", False: "FAIL", None: "N/A"}[passed]])
    if rows:
        sec.table(["requirement", "required", f"measured ({label})", "result"], rows,
                  f"Requirements of design {d.name}, checked on {label}")
    sec.data = {"controller": controller, "requirements": table, "diagnosis": diagnoses,
                "checks": [c.to_dict() for c in sec.checks]}
    return sec
