"""``ehss-design analyze closed-loop``: linearised closed-loop verification of the three controllers."""

import math

from ehss_design.analysis.closed_loop import CONTROLLERS, analyze_all
from ehss_design.model.parameters import PATTERNS, parse_number
from ehss_design.cli.commands import Output, add_design_file, add_json, add_plot, design_from_args

_NAMES = {"cfo": "CFO-BSMC", "eso": "ESO-BSMC", "pid": "PID"}


def _fmt(x, digits=4):
    if x is None:
        return "none"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x:.{digits}g}"


def _text(results, settings) -> str:
    lines = [f"operating point at rest, load f_d0 = {settings['load']:g} N; observer bandwidth "
             f"{settings['bandwidth']:g} rad/s ({settings['pattern']} pattern)"]
    for c, r in results.items():
        m, s = r.margins, r.sampling
        lines.append("")
        lines.append(f"{_NAMES[c]}: linearised closed loop {'STABLE' if r.stable else 'UNSTABLE'}")
        lines.append("  eigenvalues [1/s]   designed -> linearised")
        for p in r.eigenvalue_pairs:
            d, e = p["designed"], p["linearised"]
            lines.append(f"    {d.real:11.5g}{d.imag:+11.5g}j -> {e.real:11.5g}{e.imag:+11.5g}j")
        if r.theorem2.get("applicable"):
            t2 = r.theorem2
            conds = ", ".join(f"{k['condition']} {'ok' if k['satisfied'] else 'VIOLATED'}" for k in t2["conditions"])
            lines.append(f"  Theorem 2: {conds}; alpha0 (eq 44) = {_fmt(t2['alpha0'])} 1/s")
        lines.append(f"  margins at u: GM {_fmt(m.gain_margin)} ({_fmt(m.gain_margin_db)} dB) at "
                     f"{_fmt(m.phase_crossover_frequency)} rad/s, PM {_fmt(m.phase_margin_deg)} deg at "
                     f"{_fmt(m.gain_crossover_frequency)} rad/s, delay margin {_fmt(m.delay_margin_s)} s")
        lines.append(f"                Ms {_fmt(m.sensitivity_peak)} at {_fmt(m.sensitivity_peak_frequency)} rad/s, "
                     f"disk GM {_fmt(m.disk_gain_margin)} ({_fmt(m.disk_gain_margin_db)} dB), disk PM "
                     f"{_fmt(m.disk_phase_margin_deg)} deg")
        lines.append(f"  Nyquist: {m.nyquist_encirclements} clockwise encirclements, {m.open_loop_rhp_poles} "
                     f"open-loop RHP poles ({m.open_loop_axis_poles} on the axis) -> "
                     f"{'consistent with stability' if m.nyquist_stable else 'closed loop unstable'}")
        bound = " (at least: stable over the whole grid)" if s.limited_by_grid else ""
        lines.append(f"  sampled (ZOH): stable up to Ts = {_fmt(s.max_stable_period_s)} s{bound}; PM >= "
                     f"{_fmt(s.min_phase_margin_deg)} deg up to Ts = {_fmt(s.max_period_for_phase_margin_s)} s")
        lines.append(f"  why the eigenvalues differ: {r.explanation}")
        lines.append(f"  which margins to trust: {m.trust}")
    return "\n".join(lines)


class AnalyzeClosedLoop:
    COMMAND = ("analyze", "closed-loop")
    HELP = "linearised closed loops: eigenvalues, margins at u, Nyquist, sampled-data check"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--controller", choices=(*CONTROLLERS, "all"), default="all")
        parser.add_argument("--load", default=None, metavar="N",
                            help="constant load force f_d0 of the operating point [N] (default 0, or "
                                 "[analysis] load of the design file)")
        parser.add_argument("--bandwidth", default=None, metavar="OMEGA",
                            help="observer bandwidth omega [rad/s] (default 450, or the design file's)")
        parser.add_argument("--pattern", choices=PATTERNS, default=None,
                            help="observer pole pattern (default paper, or the design file's)")
        parser.add_argument("--min-phase-margin", default=None, metavar="DEG",
                            help="phase margin the sampled loop must keep [deg] (default 30)")
        add_design_file(parser, "TOML design file: [plant] and optionally [observer], [bsmc], [pid], "
                                "[analysis] (default: the paper's values)", option="--params")
        add_plot(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        design = design_from_args(args, "params")
        analysis = design.extra.get("analysis", {})
        load = parse_number("--load", args.load if args.load is not None else analysis.get("load", 0.0))
        bandwidth = args.bandwidth if args.bandwidth is not None else design.bandwidth
        pattern = args.pattern or design.pattern
        min_pm = parse_number("--min-phase-margin", args.min_phase_margin if args.min_phase_margin is not None
                              else analysis.get("min_phase_margin_deg", 30.0))
        controllers = CONTROLLERS if args.controller == "all" else (args.controller,)
        results = analyze_all(design.plant, bandwidth, pattern, design.bsmc, design.pid, load,
                              controllers=controllers, min_phase_margin_deg=min_pm)
        first = next(iter(results.values()))
        settings = {k: v for k, v in first.settings.items() if k not in ("controller", "observer_gains")}
        data = {"settings": settings, **{c: r.to_dict() for c, r in results.items()}}
        text = _text(results, settings)
        if args.plot:
            from ehss_design.presentation import plots

            written = []
            for name, function in plots.CLOSED_LOOP_FIGURES.items():
                written += plots.save_figure(function(results), args.plot, name)
            data["figures"] = [str(p) for p in written]
            text += "\n\nfigures: " + ", ".join(str(p) for p in written)
        return Output(data, text)


COMMANDS = [AnalyzeClosedLoop]
