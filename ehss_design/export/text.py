"""Shared pieces of the generators: the design record as text, names, numbers, unrolled sums."""

__all__ = ["describe", "class_name", "linear_combination", "ascii_text", "format_pole", "operation_summary",
           "print_expression"]


def print_expression(printer, expr, language: str) -> str:
    """``expr`` printed by a sympy code ``printer``; an expression it cannot print is an InputError."""
    import sympy as sp

    from ehss_design.errors import InputError

    try:
        return printer.doprint(sp.sympify(expr))
    except Exception as exc:  # sympy's PrintMethodNotImplementedError and friends
        raise InputError("controller equations", str(expr)[:80], f"cannot be printed as {language} ({exc})") from None


def ascii_text(text: str) -> str:
    """``text`` with non-ASCII characters replaced (the generated files are plain ASCII)."""
    return str(text).encode("ascii", "replace").decode("ascii")


def class_name(controller: str) -> str:
    """``"cfo"`` -> ``"CFOController"``; ``"my_pi"`` -> ``"MyPiController"``."""
    if "_" not in controller and len(controller) <= 5:
        return controller.upper() + "Controller"
    return "".join(part[:1].upper() + part[1:] for part in controller.split("_") if part) + "Controller"


def format_pole(p) -> str:
    """A pole as text with 10 significant digits: ``-1800`` or ``0.83-0.01j``."""
    p = complex(p)
    if p.imag == 0:
        return f"{p.real:.10g}"
    return f"{p.real:.10g}{p.imag:+.10g}j"


def _value(v) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def operation_summary(ops: dict) -> list:
    """Lines counting the multiplications, additions and comparisons of each part of a step (``ops`` by part)."""
    out = []
    for part in ("output", "state_update", "anti_windup"):
        counts = ops[part]
        shown = ", ".join(f"{v} {k}" for k, v in counts.items() if v)
        if shown or part != "anti_windup":
            out.append(f"  {part.replace('_', ' ')}: {shown or 'none'}")
    out.append(f"  comparisons (saturation, anti-windup): {ops['comparisons']}")
    out.append(f"  total: {ops['total']}")
    return out


_LIMIT_FROM = {"export.u_max": " (the design's [export] u_max)",
               "simulation.u_max": " (the design's [simulation] u_max, the limit of its simulations)",
               "argument": " (given to the export, not the design's)"}


def _stability_lines(stability) -> list:
    """The sampled-data check in the header; a period it refuses is marked as UNSTABLE."""
    if stability is None:
        return []
    if not stability["checked"]:
        return [f"Sampled-data stability: not checked ({stability['reason']}); check the loop in simulation."]
    line = (f"Sampled-data check ({stability['method']}, plant linearised at f_d0 = {stability['load']!r} N): "
            f"spectral radius {stability['spectral_radius']:.6g}; stable for Ts up to "
            f"{stability['max_stable_period_s']:.6g} s at rest")
    if stability.get("envelope_with_delay_max_stable_period_s") is not None:
        line += (f", {stability['envelope_with_delay_max_stable_period_s']:.6g} s over the operating envelope "
                 f"with a computation delay of {stability['delay_samples']} sample(s): the analysis assumes the "
                 f"command computed from the measurements of sample k reaches the valve at sample "
                 f"k + {stability['delay_samples']}")
    if stability["stable"]:
        return [line + "."]
    return ["WARNING: UNSTABLE at this sample period. " + line + ".",
            "Written anyway on request (allow_unstable / --allow-unstable): do not run it on the machine."]


def _tracking_lines(tracking) -> list:
    """The sampled tracking check in the header; a method it refuses is marked as INACCURATE."""
    if tracking is None:
        return []
    if not tracking["checked"]:
        return [f"Sampled tracking: not checked ({tracking['reason']})."]
    ratio = "diverges" if tracking["ratio"] is None else f"{tracking['ratio']:.4g} times the continuous mean error"
    line = (f"Sampled tracking ({tracking['method']}, scenario {tracking['scenario']}): {ratio} "
            f"(the design allows {tracking['ratio_limit']:g}x, or a mean error below {tracking['error_floor']:.3g} m, "
            f"1e-5 of the motion)")
    if tracking["within"]:
        return [line + "."]
    return ["WARNING: INACCURATE at this sample period. " + line + ".",
            "Written anyway on request (allow_inaccurate / --allow-inaccurate)."]


def describe(program, precision: str = "double") -> list:
    """The design record of ``program`` as lines of text (no date: the output is reproducible)."""
    r = program.record
    lines = [
        f"{r['label']} controller ({r['controller']}): {r['description']}",
        f"Design {r['design']!r}; generated by {r['toolkit']} {r['version']} "
        f"(controller source digest {r['source_digest']}).",
        "Do not edit: regenerate with ehss_design.export.export_controller().",
        "",
        f"Sample period Ts = {r['sample_period']!r} s; discretisation: {r['method']}"
        + ("" if program.linear else " (forward Euler of the traced rates: the equations are not linear)")
        + f"; arithmetic: {precision}.",
        "Valve command limit: " + (f"|u| <= {r['u_max']!r} V, with conditional-integration anti-windup"
                                   if program.saturates else "none (no saturation)")
        + _LIMIT_FROM.get(r.get("u_max_from"), "") + ".",
    ]
    lines += _stability_lines(r.get("stability"))
    lines += _tracking_lines(r.get("tracking"))
    lines += [
        "",
        "Plant parameters (SI):",
    ]
    lines += [f"  {name} = {value!r} {unit}  ({doc})" for name, value, unit, doc in r["plant"]]
    lines += ["Nominal model the controller knows (eq 5 at P_L = 0):",
              f"  R1 = {r['model']['R1']!r} 1/s^2, R2 = {r['model']['R2']!r} m/(s^3 V)",
              "Gains:"]
    lines += [f"  {k} = {v!r}" for k, v in r["gains"].items()]
    if r["provenance"]:
        lines.append("Where the gains come from:")
        lines += [f"  {part}: {_value(info)}" for part, info in r["provenance"].items()]
    if r["bandwidths"]:
        lines.append("Bandwidths: " + ", ".join(f"{k} {v!r} rad/s" for k, v in r["bandwidths"].items()))
    states = ", ".join(f"{s} (z[{i}])" for i, s in enumerate(program.states)) or "none"
    lines += ["", f"States: {states}."]
    if program.initial_from_sample:
        lines.append("Initial state: computed from the first measurement and reference.")
    else:
        lines.append("Initial state: " + ", ".join(repr(float(v)) for v in program.initial) + "."
                     if program.states else "Initial state: none.")
    lines += [
        "Measurements used: " + (", ".join(program.measurements_used) or "none")
        + " (of x1 [m], x2 [m/s], x3 [m/s^2]).",
        "Reference used: " + (", ".join(program.references_used) or "none")
        + " (of x_d [m], dx_d [m/s], ddx_d [m/s^2], dddx_d [m/s^3]).",
        "Estimate: " + ("f_hat, the lumped disturbance f_u [m/s^3]" if r["estimates_disturbance"]
                        else "none (f_hat = 0)") + ".",
    ]
    if program.linear:
        lines.append("Continuous controller poles [1/s]: " + (", ".join(map(format_pole, r["continuous_poles"]))
                                                             or "none"))
        lines.append("Discrete controller poles: " + (", ".join(map(format_pole, r["discrete_poles"])) or "none"))
    lines.append("Operations per step:")
    lines += operation_summary(program.operations())
    return [ascii_text(line) for line in lines]


def linear_combination(row, number, zero: str) -> str:
    """``c0*v0 + c1*v1 - ...`` of ``row`` (pairs ``(coefficient, name)``), unit coefficients without a product.

    ``number`` formats a (non-negative) coefficient. ``a - c*v`` equals ``a +
    (-c)*v`` exactly, so the printed sum is the sum of the terms in order.
    """
    out = ""
    for c, name in row:
        magnitude = abs(c)
        term = name if magnitude == 1.0 else f"{number(magnitude)}*{name}"
        if not out:
            out = term if c > 0 else f"-{term}"
        else:
            out += f" + {term}" if c > 0 else f" - {term}"
    return out or zero

