"""``ehss-design analyze closed-loop``: linearised closed-loop verification of a design's controllers."""

from ehss_design.cli.commands import (NEGATIVE_VALUE, Output, add_controller, add_design, add_json, add_plot,
                                      check_output, controllers_from_args, parse_list)
from ehss_design.cli.commands.analyze_observers import add_observer_options, observer_design

__all__ = ["AnalyzeClosedLoop", "COMMANDS"]

_METHODS = ("euler", "foh", "tustin", "zoh")


def _fmt(x, digits=4) -> str:
    if x is None:
        return "none"
    if isinstance(x, float) and x != x:
        return "nan"
    if isinstance(x, float) and x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def _c(z) -> str:
    z = complex(z)
    imag = 0.0 if abs(z.imag) <= 1e-6 * max(1.0, abs(z)) else z.imag   # round-off of a repeated real root
    return f"{z.real:11.5g} {imag:+11.5g}j"


def _sampling(args, design):
    """``--sampling`` -> the ``sampling`` argument of analyze_closed_loop (default: the design's method)."""
    from ehss_design.errors import InputError

    text = args.sampling
    if text is None:
        return [design.table("simulation")["discretization"]]
    if text == "all":
        return True
    if text == "none":
        return False
    methods = parse_list(text)
    for m in methods:
        if m not in _METHODS:
            raise InputError("--sampling", m, f"must be {', '.join(_METHODS)}, a comma list of them, all or none")
    if not methods or len(set(methods)) != len(methods):
        raise InputError("--sampling", text, "give each method once")
    return methods


def _load(args, design):
    from ehss_design.analysis.linearize import check_load
    from ehss_design.errors import InputError
    from ehss_design.model.schema import ANALYSIS

    if args.load is None:
        return None
    value = ANALYSIS.key("load").check("--load", args.load)
    try:
        return check_load(value, design.plant)
    except InputError as exc:
        raise InputError("--load", args.load, exc.reason) from None


def _check_lines(name, check) -> list:
    """A controller's design condition (e.g. Theorem 2) in one line, from its numbers."""
    satisfied = getattr(check, "satisfied", None)
    parts = []
    for c in getattr(check, "conditions", ()) or ():
        condition = getattr(c, "condition", None) or (c.get("condition") if isinstance(c, dict) else None)
        ok = getattr(c, "satisfied", None) if not isinstance(c, dict) else c.get("satisfied")
        if condition is not None:
            parts.append(f"{condition} {'ok' if ok else 'VIOLATED'}")
    head = f"  {name}: " + ("satisfied" if satisfied else "NOT satisfied" if satisfied is not None else "checked")
    if parts:
        head += " (" + ", ".join(parts) + ")"
    if getattr(check, "alpha0", None) is not None:
        head += f"; alpha0 (eq 44) = {_fmt(check.alpha0)} 1/s"
    return [head]


def _text(results, settings) -> str:
    from ehss_design.design import registry

    lines = [f"design {settings['design']}: operating point at rest, load f_d0 = {settings['load']:g} N; observer "
             f"bandwidth {settings['observer_bandwidth']:g} rad/s ({settings['pattern']} pattern)"]
    for c, r in results.items():
        m = r.margins
        lines.append("")
        lines.append(f"{registry.get(c).label}: linearised closed loop {'STABLE' if r.stable else 'UNSTABLE'}"
                     + ("" if r.designed_stable else " (the designed loop on the nominal model is NOT stable)"))
        lines.append("  eigenvalues [1/s]            designed ->               linearised")
        for p in r.eigenvalue_pairs:
            lines.append(f"    {_c(p['designed'])} -> {_c(p['linearised'])}")
        if r.neutral_modes:
            lines.append(f"  neutral: {len(r.neutral_modes)} eigenvalue(s) at the origin that the valve command does not "
                         "reach (a line of equilibria of the actuator); the verdict is on the others")
        for name, check in r.checks.items():
            lines += _check_lines(name, check)
        lines.append(f"  margins at u: GM {_fmt(m.gain_margin)} ({_fmt(m.gain_margin_db)} dB) at "
                     f"{_fmt(m.phase_crossover_frequency)} rad/s, PM {_fmt(m.phase_margin_deg)} deg at "
                     f"{_fmt(m.gain_crossover_frequency)} rad/s, delay margin {_fmt(m.delay_margin_s)} s")
        lines.append(f"                Ms {_fmt(m.sensitivity_peak)} at {_fmt(m.sensitivity_peak_frequency)} rad/s, "
                     f"disk GM {_fmt(m.disk_gain_margin)} ({_fmt(m.disk_gain_margin_db)} dB), disk PM "
                     f"{_fmt(m.disk_phase_margin_deg)} deg")
        if m.gain_margin < 1:
            lines.append("                (GM < 1: reducing the loop gain by that factor destabilises the loop)")
        if len(m.gain_crossover_frequencies) > 1:
            lines.append("                gain crossovers at " + ", ".join(_fmt(w) for w in m.gain_crossover_frequencies)
                         + " rad/s with PM " + ", ".join(_fmt(p) for p in m.phase_margins_deg) + " deg")
        lines.append(f"  Nyquist: {m.nyquist_encirclements} clockwise encirclements, {m.open_loop_rhp_poles} "
                     f"open-loop RHP poles ({m.open_loop_axis_poles} on the axis) -> "
                     f"{'consistent with stability' if m.nyquist_stable else 'closed loop unstable'}"
                     + ("" if m.nyquist_stable == r.stable else " -- DISAGREES with the eigenvalues (the count "
                        "depends on which side of the contour the poles at the origin fall; trust the eigenvalues)"))
        for method, s in (r.sampling or {}).items():
            bound = " (at least: stable over the whole grid)" if s.limited_by_grid else ""
            if s.max_period_for_phase_margin_s is not None:
                keep = f"up to Ts = {_fmt(s.max_period_for_phase_margin_s)} s"
            elif not m.phase_margin_deg >= s.min_phase_margin_deg:
                keep = "not even continuous"
            else:
                keep = f"not even at Ts = {_fmt(s.periods[0])} s"
            lines.append(f"  sampled ({method}): stable up to Ts = {_fmt(s.max_stable_period_s)} s{bound}; "
                         f"PM >= {_fmt(s.min_phase_margin_deg)} deg {keep}")
        if r.sampling is None and settings["sampling"] is not False:
            lines.append("  sampled: not checked (the controller's equations are not linear)")
        w, f = r.worst_shift, r.lumped_disturbance
        if w:
            lines.append(f"  largest eigenvalue shift {_fmt(100 * w['relative_shift'], 3)} %: "
                         f"{' '.join(_c(w['designed']).split())} -> {' '.join(_c(w['linearised']).split())}")
            lines.append(f"  why they differ: the true f_u depends on the state (df_u/dx3 = {_fmt(f.dfu_dx3)} 1/s, "
                         f"df_u/dx2 = {_fmt(f.dfu_dx2)} 1/s^2, df_u/du = {_fmt(f.dfu_du)} m/(s^3 V)), "
                         "the nominal model (7) takes f_u = 0")
    unstable = [registry.get(c).label for c, r in results.items() if not r.stable]
    if unstable:
        lines.append("")
        lines.append("UNSTABLE linearised closed loop: " + ", ".join(unstable))
    return "\n".join(lines)


class AnalyzeClosedLoop:
    """The ``ehss-design analyze closed-loop`` command."""

    COMMAND = ("analyze", "closed-loop")
    HELP = "linearised closed loops: eigenvalues, design conditions, margins at u, Nyquist, sampled-data check"

    @staticmethod
    def add_arguments(parser):
        parser._negative_number_matcher = NEGATIVE_VALUE
        add_design(parser, "design file: plant, gains, [observer], [analysis] load and min_phase_margin_deg, "
                           "[simulation] discretization (default: the paper's)")
        add_controller(parser)
        parser.add_argument("--load", default=None, metavar="N",
                            help="constant load force f_d0 of the operating point [N] (default: [analysis] load, 0)")
        add_observer_options(parser)
        parser.add_argument("--min-phase-margin", dest="min_phase_margin", default=None, metavar="DEG",
                            help="phase margin the sampled loop must keep [deg] (default: [analysis] "
                                 "min_phase_margin_deg, 30)")
        parser.add_argument("--sampling", default=None, metavar="METHODS",
                            help="sampled-data check for euler, foh, tustin, zoh (a comma list), all or none "
                                 "(default: the design's [simulation] discretization)")
        add_plot(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.analysis.closed_loop import analyze_all
        from ehss_design.model.schema import ANALYSIS

        check_output(args.plot, "--plot")
        design = observer_design(args)
        controllers = controllers_from_args(args)
        load = _load(args, design)
        min_pm = None if args.min_phase_margin is None else \
            ANALYSIS.key("min_phase_margin_deg").check("--min-phase-margin", args.min_phase_margin)
        sampling = _sampling(args, design)
        results = analyze_all(design, controllers, load=load, min_phase_margin_deg=min_pm, sampling=sampling)
        first = next(iter(results.values()))
        settings = {"design": design.name, "controllers": list(results), "load": first.settings["load"],
                    "observer_bandwidth": design.observer_bandwidth, "pattern": design.pattern,
                    "min_phase_margin_deg": first.settings["min_phase_margin_deg"],
                    "sampling": sampling, "sampling_method": first.sampling_method}
        status = 0 if all(r.stable for r in results.values()) else 1
        data = {"settings": settings, "controllers": {c: r.to_dict() for c, r in results.items()},
                "exit_status": status}
        text = _text(results, settings)
        if args.plot:
            from ehss_design.presentation.plots import save_closed_loop_figures

            data["figures"] = [str(p) for p in save_closed_loop_figures(results, args.plot)]
            text += "\n\nfigures: " + ", ".join(data["figures"])
        from ehss_design.analysis.limits import direction_warning

        return Output(data, text, status=status, warnings=direction_warning(design, settings["load"]))


COMMANDS = [AnalyzeClosedLoop]
