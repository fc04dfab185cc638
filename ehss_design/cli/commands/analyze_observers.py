"""``ehss-design analyze observers``: error tracking of the CFO against the ESO (issue 3)."""

import math

from ehss_design.model.parameters import PATTERNS, parse_number
from ehss_design.cli.commands import Output, add_json, add_params, add_plot, parse_assignments, plant_from_args


def _fmt(value, spec=".4g") -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return format(value, spec)


class AnalyzeObservers:
    COMMAND = ("analyze", "observers")
    HELP = "system type, steady-state errors, frequency response and noise of the CFO and the ESO"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--bandwidth", default="450", metavar="OMEGA",
                            help="observer bandwidth omega [rad/s] (default 450)")
        parser.add_argument("--frequency", default=str(math.pi), metavar="W",
                            help="frequency [rad/s] for the error gain and phase lag (default pi)")
        parser.add_argument("--pattern", choices=PATTERNS, default="paper",
                            help="observer pole pattern (default paper: (s+w)^2 (s+4w)^2)")
        parser.add_argument("--noise", default="", metavar="x1=S,x2=S,x3=S",
                            help="white-noise intensity per sensor (default 1 each)")
        parser.add_argument("--sensor-bandwidth", default=str(2 * math.pi * 1000), metavar="WC",
                            help="sensor low-pass cut-off [rad/s] for the band-limited RMS (default 2 pi 1000)")
        parser.add_argument("--no-simulate", action="store_true",
                            help="skip the time-domain confirmation")
        parser.add_argument("--sweep", action="store_true",
                            help="include the bandwidth dependence (always computed with --plot)")
        add_plot(parser)
        add_params(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.analysis.tracking import analyze_observers

        plant = plant_from_args(args)
        intensity = parse_assignments(args.noise, "--noise") or None
        result = analyze_observers(
            bandwidth=parse_number("--bandwidth", args.bandwidth), pattern=args.pattern,
            frequency=parse_number("--frequency", args.frequency), plant=plant, intensity=intensity,
            sensor_bandwidth=parse_number("--sensor-bandwidth", args.sensor_bandwidth),
            simulate=not args.no_simulate, sweep=bool(args.sweep or args.plot))
        data = result.to_dict()
        if args.plot:
            from ehss_design.presentation import plots

            written = []
            for name, (draw, kind) in plots.TRACKING_FIGURES.items():
                source = result if kind == "comparison" else result.sweep
                written += [str(p) for p in plots.save_figure(draw(source), args.plot, name)]
            data["figures"] = written
        return Output(data, _text(result, data.get("figures", [])))


def _text(result, figures) -> str:
    s = result.settings
    lines = [f"observers at omega = {s['bandwidth']:g} rad/s, pattern {s['pattern']}, "
             f"analysis frequency {s['frequency']:.6g} rad/s"]
    for name in ("cfo", "eso"):
        o = getattr(result, name)
        lines.append("")
        lines.append(f"{name.upper()}: E/F = {o.error_tf_symbolic}")
        lines.append(f"  type {o.system_type}; steady-state error for t^k/k!, k = 0..4: "
                     + ", ".join(_fmt(e) for e in o.steady_state_error))
        lines.append(f"  |E/F| at w = {_fmt(o.error_gain_at_frequency)}, "
                     f"phase lag of the estimate {_fmt(o.phase_lag_deg_at_frequency)} deg")
        for sensor, c in o.noise.items():
            lines.append(f"  noise {sensor}: peak {_fmt(c.peak_gain)} at {_fmt(c.peak_frequency)} rad/s, "
                         f"H2 {_fmt(c.h2_norm)}, band-limited RMS {_fmt(c.rms_band_limited)}")
        if o.time_domain:
            ok = sum(c.agrees for c in o.time_domain)
            lines.append(f"  time-domain checks: {ok}/{len(o.time_domain)} agree")
    lines.append("")
    lines.append("claims:")
    for c in result.claims:
        lines.append(f"  [{'holds' if c.holds else 'FAILS'}] {c.claim}")
        lines.append(f"      {c.finding}")
    if figures:
        lines.append("")
        lines.append("figures: " + ", ".join(figures))
    return "\n".join(lines)


COMMANDS = [AnalyzeObservers]
