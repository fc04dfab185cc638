"""``ehss-design simulate``: the nonlinear closed loop of a design's controllers on one scenario."""

import sys

from ehss_design.cli.commands import (NEGATIVE_VALUE, Output, add_controller, add_design, add_json, add_plot,
                                      check_output, controllers_from_args, design_from_args, parse_assignments)

__all__ = ["Simulate", "COMMANDS"]

_OPTIONS = ("duration", "step", "output_period", "u_max", "seed", "sample_period", "discretization")


def _scenario(args, design):
    from ehss_design.model import scenarios

    base = design.scenario(args.scenario) if args.scenario else design.scenarios[0]
    if args.x_d is None and args.f_d is None and args.perturbation is None:
        return base
    return scenarios.from_args(args.x_d, args.f_d, args.perturbation, base=base)


def _options(args, design):
    from ehss_design.errors import InputError
    from ehss_design.model.parameters import check_range
    from ehss_design.model.schema import ANALYSIS, SIMULATION
    from ehss_design.simulation.runs import engine_options

    overrides = {}
    for key in _OPTIONS:
        value = getattr(args, key)
        if value is not None:
            overrides[key] = SIMULATION.key(key).check("--" + key.replace("_", "-"), value)
    if args.computation_delay is not None:
        overrides["computation_delay"] = ANALYSIS.key("computation_delay").check("--computation-delay",
                                                                               args.computation_delay)
    if args.noise is not None:
        noise = parse_assignments(args.noise, "--noise")
        unknown = set(noise) - {"x1", "x2", "x3"}
        if unknown:
            raise InputError("--noise", ", ".join(sorted(unknown)), "keys must be x1, x2, x3")
        key = SIMULATION.key("noise_std")
        overrides["noise_std"] = tuple(check_range(f"--noise {k}", noise.get(k, 0.0), key.low, key.high,
                                                   low_inclusive=key.low_inclusive) for k in ("x1", "x2", "x3"))
    return engine_options(design, **overrides)


def _text(results, failures, table) -> str:
    from ehss_design.design import registry

    lines = []
    for controller, r in results.items():
        m = r.metrics
        v = r.validity
        lines.append(f"{registry.get(controller).label:>9}: MAE(46) {m.mae:.4e} m, RMSE(47) {m.rmse_eq47:.4e} m, "
                     f"RMS {m.rmse:.4e} m, ITAE(48) {m.itae_eq48:.4e} m s, max|e| {m.max_abs_error:.4e} m, "
                     f"max|u| {r.effort.control_peak:.3g} V"
                     + (", INVALID: |P_L| reached P_s" if v["pressure_limit_reached"] else "")
                     + (", saturated" if v["saturated"] else "")
                     + (", beyond the stroke" if v["stroke_exceeded"] else ""))
    for controller, exc in failures.items():
        lines.append(f"{registry.get(controller).label:>9}: diverged at t = {exc.time:.6g} s")
    if table is not None and len(table.controllers) > 1:
        lines.append("")
        ref = registry.get(table.reference).label
        for metric in ("mae", "rmse_eq47"):
            parts = [f"vs {registry.get(b).label} {p:.2f} %" for b, p in table.improvements[metric].items()]
            lines.append(f"{ref} improvement in {metric}: " + ", ".join(parts))
    return "\n".join(lines)


def _open_loop(args):
    from ehss_design.errors import InputError
    from ehss_design.model.schema import SIMULATION
    from ehss_design.simulation.runs import simulate_open_loop

    text = args.open_loop.strip()
    name, sep, expression = text.partition("=")
    if not sep or name.strip() != "u" or not expression.strip():
        raise InputError("--open-loop", args.open_loop, 'must be "u=EXPR", a valve command of t [V]')
    for option in ("scenario", "x_d", "perturbation", "noise", "sample_period", "discretization", "u_max", "plot"):
        if getattr(args, option, None) is not None:
            raise InputError(f"--{option.replace('_', '-')}", getattr(args, option), "does not apply to --open-loop")
    overrides = {k: SIMULATION.key(k).check("--" + k.replace("_", "-"), getattr(args, k))
                 for k in ("duration", "output_period") if getattr(args, k) is not None}
    design = design_from_args(args)
    result = simulate_open_loop(design, expression.strip(), load=args.f_d if args.f_d is not None else "0",
                                **overrides)
    data = {"design": design.name, "actuator": design.actuator.name, "time": result.time,
            "command": result.command, "states": result.states, "final_state": result.final_state,
            "settings": result.settings}
    units = {s.name: s.unit for s in design.actuator.model.states}
    lines = [f"{design.actuator.model.label}, u(t) = {result.settings['command']} V, "
             f"f_d(t) = {result.settings['load']} N, {result.settings['duration_s']:g} s"
             + (f" (reaching the valve {result.settings['transport_delay_s']:g} s later)"
                if result.settings["transport_delay_s"] > 0.0 else "") + ":"]
    lines += [f"  {n} = {v:.6g} {units[n]}" for n, v in result.final_state.items()]
    return Output(data, "\n".join(lines))


class Simulate:
    """The ``ehss-design simulate`` command."""

    COMMAND = ("simulate",)
    HELP = "simulate the nonlinear closed loop of a design's controllers on one scenario"

    @staticmethod
    def add_arguments(parser):
        parser._negative_number_matcher = NEGATIVE_VALUE
        add_design(parser)
        parser.add_argument("--scenario", default=None, metavar="NAME",
                            help="a scenario of the design ([scenario.NAME]; case1 and case2 are the paper's); "
                                 "default: the design's first")
        add_controller(parser)
        parser.add_argument("--x-d", dest="x_d", default=None, metavar="EXPR", help="reference x_d(t) [m]")
        parser.add_argument("--f-d", dest="f_d", default=None, metavar="EXPR", help="load force f_d(t) [N]")
        parser.add_argument("--perturbation", default=None, metavar="EXPR",
                            help="relative perturbation delta(t) of R1, R2")
        parser.add_argument("--duration", default=None, metavar="S",
                            help="simulated time [s] (default: the scenario's own, else [simulation] duration)")
        parser.add_argument("--step", default=None, metavar="S", help="RK4 step [s]")
        parser.add_argument("--output-period", dest="output_period", default=None, metavar="S",
                            help="sampling period T_s of the stored signals and metrics [s]")
        parser.add_argument("--u-max", dest="u_max", default=None, metavar="V", help="valve command limit [V]")
        parser.add_argument("--noise", default=None, metavar="x1=SD,x2=SD,x3=SD",
                            help="measurement-noise standard deviations [m, m/s, m/s^2]")
        parser.add_argument("--seed", default=None, help="noise seed")
        parser.add_argument("--sample-period", dest="sample_period", default=None, metavar="S",
                            help="sampled-data controller at this period [s] (default continuous)")
        parser.add_argument("--discretization", default=None, choices=("euler", "foh", "tustin", "zoh"),
                            help="how the sampled controller advances its state (default: [simulation] discretization, euler)")
        parser.add_argument("--computation-delay", dest="computation_delay", default=None, metavar="N",
                            help="whole samples from a measurement to its command reaching the valve "
                                 "(default: [analysis] computation_delay, 1)")
        parser.add_argument("--open-loop", dest="open_loop", default=None, metavar='"u=EXPR"',
                            help="no controller: drive the design's actuator model with the valve command "
                                 "u(t) [V] (and the load --f-d, default 0) and report its states by name")
        add_plot(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        if args.open_loop is not None:
            return _open_loop(args)
        from ehss_design.design import registry
        from ehss_design.simulation.engine import SimulationDiverged
        from ehss_design.simulation.runs import simulate_all

        check_output(args.plot, "--plot")
        design = design_from_args(args)
        scenario = _scenario(args, design)
        options = _options(args, design)
        if args.duration is not None:     # --duration wins over the scenario's own (as in sweep)
            import dataclasses

            scenario = dataclasses.replace(scenario, duration=options.duration)
        controllers = controllers_from_args(args)
        runs = simulate_all(design, scenario, controllers, options=options, on_divergence="record")
        results, table = runs.results, runs.table
        failures = {c: SimulationDiverged(c, t, scenario.name) for c, t in runs.diverged.items()}
        for exc in failures.values():
            print(f"ehss-design: error: {exc}", file=sys.stderr)   # the failed run's one line
        data = {"design": design.name, "scenario": scenario.to_dict(), "controllers": {}}
        invalid = []
        for controller in controllers:
            if controller in results:
                r = results[controller]
                valid = not r.validity["pressure_limit_reached"]
                if not valid:
                    invalid.append(controller)
                data["controllers"][controller] = dict(r.to_dict(), status="ok" if valid else "invalid")
            else:
                exc = failures[controller]
                data["controllers"][controller] = {"status": "diverged", "error": str(exc), "time_s": exc.time}
        if table is not None:
            data["table"] = table.to_dict()
        if args.plot and results:
            from ehss_design.presentation.plots import save_simulation_figures

            data["figures"] = [str(p) for p in save_simulation_figures(results, args.plot)]
        status = 1 if failures or invalid else 0
        data["exit_status"] = status
        text = _text(results, failures, table)
        if invalid:
            text += ("\nINVALID: " + ", ".join(registry.get(c).label for c in invalid)
                     + ": |P_L| reached the supply pressure, where the valve formula eq (3) no longer holds")
        return Output(data, text, status=status)


COMMANDS = [Simulate]
