"""``ehss-design experiment`` and ``ehss-design identify``: a bench test for the actuator, and its parameters from the log."""

from ehss_design.cli.commands import (Output, add_design, add_json, add_plot, check_output, design_from_args,
                                      parse_list)

__all__ = ["Experiment", "Identify", "COMMANDS"]


class Experiment:
    """The ``ehss-design experiment`` command."""

    COMMAND = ("experiment",)
    HELP = "a bench test that identifies the actuator: steps and a multisine around a safe P controller"

    @staticmethod
    def add_arguments(parser):
        add_design(parser)
        parser.add_argument("-o", "--output", metavar="FILE", required=True,
                            help="write the plan (CSV: t [s], x_ref [m]) to FILE")
        parser.add_argument("--duration", default="5", metavar="S", help="length of the test [s] (default 5)")
        parser.add_argument("--sample-period", dest="sample_period", default="1e-3", metavar="S",
                            help="sampling period of the plan and of the log to record [s] (default 1e-3)")
        add_plot(parser, "write the plan's figure (SVG and PNG) to DIR")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.cli.commands import number
        from ehss_design.model.bench_log import write_log
        from ehss_design.studies.experiment import experiment

        check_output(args.output, "--output", kind="file")
        check_output(args.plot, "--plot")
        design = design_from_args(args)
        plan = experiment(design, duration=number("--duration", args.duration),
                          sample_period=number("--sample-period", args.sample_period))
        header = (f"identification test for design {design.name} (ehss-design experiment)\n"
                  f"run it in closed loop: u = K_p (x_ref - x_p) with K_p = {plan.proportional_gain:.6g} V/m\n"
                  "log t, u, x_p (and v, P1, P2 or P_L where measured) at the plan's sampling period")
        write_log(args.output, plan.t, {"x_ref": plan.x_ref}, header=header)
        data = dict(plan.to_dict(), design=design.name, written=args.output)
        if args.plot:
            from ehss_design.presentation.plots import experiment_plot, save_figure

            data["figures"] = [str(p) for p in save_figure(experiment_plot(plan), args.plot, "experiment")]
        pred, lim = plan.predicted, plan.limits
        text = "\n".join([
            f"wrote {args.output}: {plan.t.size} samples over {plan.settings['duration_s']:g} s",
            f"run it around u = K_p (x_ref - x_p), K_p = {plan.proportional_gain:.6g} V/m "
            f"(crossover {plan.crossover_rad_s:.4g} rad/s, gain margin {plan.gain_margin:.3g}, "
            f"omega_h = {plan.natural_frequency_rad_s:.4g} rad/s)",
            f"steps of {plan.step_amplitude_m:.3g} m, then a multisine "
            f"{plan.frequencies_hz[0]:.3g}-{plan.frequencies_hz[-1]:.4g} Hz",
            "predicted peaks (limit): " + ", ".join(
                f"{k.rsplit('_', 1)[0] if k != 'velocity_m_s' else 'velocity'} {pred[k]:.3g} ({lim[k]:.3g})"
                for k in ("position_m", "velocity_m_s", "force_N", "command_V")),
        ])
        return Output(data, text)


class Identify:
    """The ``ehss-design identify`` command."""

    COMMAND = ("identify",)
    HELP = "fit the actuator's parameters to a bench log, with confidence intervals, and write the design file"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--data", metavar="LOG", required=True,
                            help="bench log (CSV with a header: t, u, x_p, and optionally v, P_L, P1, P2; "
                                 "units in brackets, see docs/guide/identification.md)")
        add_design(parser, "design file whose [plant] is the starting point (default: the paper's design)")
        parser.add_argument("-o", "--output", metavar="FILE", default=None,
                            help="write the identified design (its [plant] and an [uncertainty] table) to FILE")
        parser.add_argument("--fit", default=None, metavar="NAME[,NAME...]",
                            help="what to fit: [plant] names, table.key of the actuator's tables (valve.time_constant, "
                                 "friction.coulomb, ...), u_offset (default beta_e,B,C_t,k_t and the valve's time "
                                 "constant or natural frequency when it has dynamics)")
        parser.add_argument("--bootstrap", default="20", metavar="N", help="bootstrap refits (default 20; 0: none)")
        parser.add_argument("--confidence", default="0.95", metavar="C", help="level of the intervals (default 0.95)")
        parser.add_argument("--seed", default="0", metavar="N", help="seed of the bootstrap resampling")
        parser.add_argument("--workers", default="1", metavar="N", help="threads for the bootstrap refits")
        add_plot(parser, "write the measured-against-model figure (SVG and PNG) to DIR")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.cli.commands import number
        from ehss_design.errors import InputError
        from ehss_design.model.bench_log import read_log
        from ehss_design.studies.identify import identify

        check_output(args.output, "--output", kind="file")
        check_output(args.plot, "--plot")

        def integer(field, text):
            try:
                return int(text)
            except ValueError:
                raise InputError(field, text, "must be an integer") from None

        design = design_from_args(args)
        log = read_log(args.data)
        fit = parse_list(args.fit) if args.fit is not None else None
        result = identify(design, log, fit, confidence=number("--confidence", args.confidence),
                          bootstrap=integer("--bootstrap", args.bootstrap), seed=integer("--seed", args.seed),
                          workers=integer("--workers", args.workers))
        data = dict(result.to_dict(), design=design.name, data=args.data)
        if args.output:
            _write_design(result, args)
            data["written"] = args.output
        if args.plot:
            from ehss_design.presentation.plots import save_identification_figures

            data["figures"] = [str(p) for p in save_identification_figures(result, args.plot)]
        lines = [f"identified {', '.join(p.name for p in result.parameters)} from {args.data} "
                 f"({log.t.size} samples, {log.duration:g} s; {result.evaluations} simulations, "
                 f"{result.elapsed_s:.3g} s)"]
        pct = f"{100 * result.confidence:g} %"
        for p in result.parameters:
            if p.identifiable:
                boot = (f", bootstrap [{p.bootstrap_interval[0]:.5g}, {p.bootstrap_interval[1]:.5g}]"
                        if p.bootstrap_interval else "")
                lines.append(f"  {p.name:>8} = {p.estimate:.6g} {p.unit}  ({pct}: [{p.interval[0]:.5g}, "
                             f"{p.interval[1]:.5g}]{boot}; start {p.initial:.4g})")
            else:
                lines.append(f"  {p.name:>8} = {p.estimate:.6g} {p.unit}  NOT IDENTIFIABLE from this log")
        lines.append("fit: " + ", ".join(f"{s.name} {s.fit_percent:.2f} % (RMS {s.rmse:.3g} {s.unit}, "
                                         f"noise {s.noise:.3g})" for s in result.signals))
        lines += [f"warning [{w['code']}]: {w['message']}" for w in result.warnings]
        if args.output:
            lines.append(f"wrote {args.output}")
        return Output(data, "\n".join(lines))


def _write_design(result, args) -> None:
    """The identified design, with a comment block saying how its [plant] and [uncertainty] were found."""
    from ehss_design.model.schema import atomic_write_text, toml_text

    fitted = [p for p in result.parameters if p.identifiable]
    lines = [f"# identified by `ehss-design identify --data {args.data}` from design {result.design.name}",
             f"# fitted: {', '.join(p.name for p in fitted) or 'none'}; "
             f"[uncertainty]: normal, sd = the standard error ({100 * result.confidence:g} % intervals below)"]
    lines += [f"#   {p.name} = {p.estimate:.6g} {p.unit} in [{p.interval[0]:.6g}, {p.interval[1]:.6g}]" for p in fitted]
    lines += [f"#   {p.name}: not identifiable from the log, kept at {p.estimate:.6g} {p.unit}"
              for p in result.parameters if not p.identifiable]
    lines += ["# fit: " + ", ".join(f"{s.name} {s.fit_percent:.2f} %" for s in result.signals), ""]
    atomic_write_text(args.output, "\n".join(lines) + toml_text(result.design.to_dict()))


COMMANDS = [Experiment, Identify]
