"""``ehss-design analyze observers``: error tracking of the CFO against the ESO (issue 3)."""

from ehss_design.cli.commands import (NEGATIVE_VALUE, Output, add_design, add_json, add_plot, check_output,
                                      complex_text,
                                      design_from_args, parse_assignments)

__all__ = ["AnalyzeObservers", "COMMANDS", "add_observer_options", "observer_design"]

_PATTERNS = ("paper", "equal", "butterworth")


def _fmt(value, spec=".4g") -> str:
    if isinstance(value, float) and value in (float("inf"), float("-inf")):
        return "inf" if value > 0 else "-inf"
    return format(value, spec)


def add_observer_options(parser) -> None:
    """Add ``--bandwidth OMEGA`` and ``--pattern NAME``: overrides of the design's ``[observer]`` table."""
    parser.add_argument("--bandwidth", default=None, metavar="OMEGA",
                        help="observer bandwidth omega [rad/s] (default: the design's [observer] bandwidth, 450)")
    parser.add_argument("--pattern", choices=_PATTERNS, default=None,
                        help="observer pole pattern (default: the design's; the paper's (s+w)^2 (s+4w)^2)")


def observer_design(args):
    """The design of ``--design`` with ``--bandwidth`` and ``--pattern`` applied (checked against the schema,
    errors naming the option)."""
    from ehss_design.model.schema import OBSERVER

    design = design_from_args(args)
    values = {}
    if args.bandwidth is not None:
        values["observer.bandwidth"] = OBSERVER.key("bandwidth").check("--bandwidth", args.bandwidth)
    if args.pattern is not None:
        values["observer.pattern"] = args.pattern
    return design.with_values(values) if values else design


def _sweep(args):
    """``--sweep [GRID]`` / ``--no-sweep`` -> the ``sweep`` argument of analyze_observers (None: the design's)."""
    from ehss_design.model.schema import parse_grid

    if args.no_sweep:
        return False
    if args.sweep is None:
        return True if args.plot else None
    if args.sweep == "default":
        return True
    from ehss_design.analysis.tracking import MAX_SWEEP_BANDWIDTHS
    from ehss_design.errors import InputError
    from ehss_design.model.parameters import check_bandwidth

    grid = parse_grid(args.sweep, "--sweep")
    if len(grid) > MAX_SWEEP_BANDWIDTHS:
        raise InputError("--sweep", args.sweep, f"at most {MAX_SWEEP_BANDWIDTHS} bandwidths in one analysis")
    return [check_bandwidth("--sweep", w) for w in grid]


class AnalyzeObservers:
    """The ``ehss-design analyze observers`` command."""

    COMMAND = ("analyze", "observers")
    HELP = "system type, steady-state errors, frequency response and noise of the CFO and the ESO"

    @staticmethod
    def add_arguments(parser):
        parser._negative_number_matcher = NEGATIVE_VALUE
        add_design(parser, "design file: the plant, [observer] bandwidth and pattern, [analysis] frequency and "
                           "bandwidth_sweep (default: the paper's)")
        add_observer_options(parser)
        parser.add_argument("--frequency", default=None, metavar="W",
                            help="frequency [rad/s] for the error gain and phase lag (default: [analysis] "
                                 "frequency, pi)")
        parser.add_argument("--noise", default="", metavar="x1=S,x2=S,x3=S",
                            help="white-noise intensity per sensor (default 1 each)")
        parser.add_argument("--sensor-bandwidth", dest="sensor_bandwidth", default=None, metavar="WC",
                            help="sensor low-pass cut-off [rad/s] for the band-limited RMS (default 2 pi 1000)")
        parser.add_argument("--no-simulate", dest="no_simulate", action="store_true",
                            help="skip the time-domain confirmation")
        sweep = parser.add_mutually_exclusive_group()
        sweep.add_argument("--sweep", nargs="?", const="default", default=None, metavar="GRID",
                           help="include the bandwidth dependence, over GRID [rad/s] (e.g. 50:5000:25:log; default "
                                "25 log-spaced from 50 to 5000); without --sweep or --no-sweep: the design's "
                                "[analysis] bandwidth_sweep, and always with --plot")
        sweep.add_argument("--no-sweep", dest="no_sweep", action="store_true",
                           help="leave out the bandwidth dependence (and its figure)")
        add_plot(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.analysis.noise import SENSOR_BANDWIDTH
        from ehss_design.analysis.tracking import analyze_observers
        from ehss_design.model.parameters import check_bandwidth
        from ehss_design.model.schema import ANALYSIS

        check_output(args.plot, "--plot")
        design = observer_design(args)
        intensity = _intensity(args.noise)
        frequency = None if args.frequency is None else ANALYSIS.key("frequency").check("--frequency", args.frequency)
        sensor_bandwidth = SENSOR_BANDWIDTH if args.sensor_bandwidth is None else \
            check_bandwidth("--sensor-bandwidth", args.sensor_bandwidth)
        result = analyze_observers(design, frequency, _sweep(args), intensity=intensity,
                                   sensor_bandwidth=sensor_bandwidth, simulate=not args.no_simulate)
        data = result.to_dict()
        figures = []
        if args.plot:
            from ehss_design.presentation.plots import save_tracking_figures

            figures = [str(p) for p in save_tracking_figures(result, args.plot)]
            data["figures"] = figures
        return Output(data, _text(result, figures))


#: Largest white-noise intensity per sensor: the noise RMS scales with its square root, so 1e30 keeps
#: every gain times it (observer gains reach 1e30) finite.
MAX_INTENSITY = 1e30


def _intensity(text):
    """``--noise x1=S,...`` -> ``{sensor: S}`` (None when empty); each ``S`` in ``[0, MAX_INTENSITY]``."""
    from ehss_design.errors import InputError
    from ehss_design.model.parameters import check_range

    values = parse_assignments(text, "--noise")
    for sensor, value in values.items():
        if sensor not in ("x1", "x2", "x3"):
            raise InputError("--noise", sensor, "keys must be x1, x2, x3")
        check_range(f"--noise {sensor}", value, 0.0, MAX_INTENSITY, low_inclusive=True)
    return values or None


def _text(result, figures) -> str:
    s = result.settings
    lines = [f"observers of design {s['design']} at omega = {s['bandwidth']:g} rad/s, pattern {s['pattern']}, "
             f"analysis frequency {s['frequency']:.6g} rad/s"]
    for name in ("cfo", "eso"):
        o = getattr(result, name)
        lines.append("")
        lines.append(f"{name.upper()}: E/F = {o.error_tf_symbolic}")
        lines.append("  error poles [rad/s]: " + ", ".join(complex_text(p) for p in o.poles))
        lines.append(f"  type {o.system_type}; steady-state error for f_u = t^k/k!, k = 0..4: "
                     + ", ".join(_fmt(e) for e in o.steady_state_error) + " m/s^3")
        lines.append(f"  |E/F| at w = {_fmt(o.error_gain_at_frequency)}, "
                     f"phase lag of the estimate {_fmt(o.phase_lag_deg_at_frequency)} deg")
        for sensor, c in o.noise.items():
            lines.append(f"  noise {sensor}: peak {_fmt(c.peak_gain)} at {_fmt(c.peak_frequency)} rad/s, "
                         f"H2 {_fmt(c.h2_norm)}, band-limited RMS {_fmt(c.rms_band_limited)}"
                         + (" (the sensor feeds the estimate directly: white noise passes unfiltered)"
                            if c.high_frequency_gain > 0 else ""))
        d = result.doubling[name]
        lines.append(f"  doubling omega: |E/F| x {_fmt(d['error_gain_ratio'])}, peak x1-noise gain "
                     f"x {_fmt(d['noise_peak_ratio'])}")
        if o.time_domain:
            ok = sum(c.agrees for c in o.time_domain)
            lines.append(f"  time-domain checks: {ok}/{len(o.time_domain)} agree with the analytic steady state"
                         + ("" if ok == len(o.time_domain) else " (DISAGREE: "
                            + ", ".join(c.profile.name for c in o.time_domain if not c.agrees) + ")"))
    lines.append("")
    ratios = ", ".join(f"{k} {_fmt(v)}" for k, v in result.peak_gain_ratio.items())
    lines.append(f"ESO / CFO: peak noise gain {ratios}; largest gain {_fmt(result.largest_gain_ratio)}")
    if result.sweep is not None:
        b = result.sweep.bandwidth
        lines.append(f"bandwidth dependence over {len(b)} bandwidths from {b[0]:g} to {b[-1]:g} rad/s "
                     "(in the JSON and the figure)")
    if figures:
        lines.append("")
        lines.append("figures: " + ", ".join(figures))
    return "\n".join(lines)


COMMANDS = [AnalyzeObservers]
