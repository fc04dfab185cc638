"""``ehss-design simulate``: the closed-loop simulations of Section 4 and Table 2."""

import math
import sys

from ehss_design.simulation.engine import SimulationDiverged
from ehss_design.errors import InputError
from ehss_design.model.parameters import Design, check_keys, parse_number, read_toml
from ehss_design.model import scenarios
from ehss_design.simulation.simulate import CONTROLLER_NAMES, simulate
from ehss_design.simulation.metrics import table2
from ehss_design.cli.commands import Output, add_design_file, add_json, add_plot, design_from_args, parse_assignments

_SIMULATION_KEYS = ("duration", "step", "output_period", "u_max", "noise_std", "seed", "sample_period")


def _design(args) -> Design:
    return design_from_args(args, "params")


def _scenario(args, design):
    table = None
    if args.scenario:
        data = read_toml(args.scenario)
        table = data.get("scenario", data)
        if args.case is not None:
            table = dict(table, case=args.case)
    elif "scenario" in design.extra and args.case is None:
        table = design.extra["scenario"]
    if table is not None:
        base = scenarios.from_mapping(table, source=args.scenario or "[scenario]")
    else:
        base = scenarios.case(args.case if args.case is not None else 2)
    if args.x_d is None and args.f_d is None and args.perturbation is None:
        return base
    return scenarios.from_args(args.x_d, args.f_d, args.perturbation, base=base)


def _options(args, design) -> dict:
    table = dict(design.extra.get("simulation", {}))
    check_keys(table, _SIMULATION_KEYS, "simulation", str(args.params))
    for key in ("duration", "step", "output_period", "u_max", "sample_period", "seed"):
        value = getattr(args, key)
        if value is not None:
            table[key] = value
    if args.noise is not None:
        noise = parse_assignments(args.noise, "--noise")
        unknown = set(noise) - {"x1", "x2", "x3"}
        if unknown:
            raise InputError("--noise", ", ".join(sorted(unknown)), "keys must be x1, x2, x3")
        table["noise_std"] = tuple(noise.get(k, 0.0) for k in ("x1", "x2", "x3"))
    out = {}
    for key, value in table.items():
        if key == "seed":
            number = parse_number("seed", value)
            if number != int(number):
                raise InputError("seed", value, "must be an integer")
            out[key] = int(number)
        elif key == "noise_std":
            out[key] = value
        else:
            out[key] = parse_number(key, value)
    return out


def _text(results, failures, table) -> str:
    lines = []
    for controller, r in results.items():
        m = r.metrics
        lines.append(f"{CONTROLLER_NAMES[controller]:>9}: MAE(46) {m.mae:.4e} m, RMSE(47) {m.rmse_eq47:.4e} m, "
                     f"RMS {m.rmse:.4e} m, ITAE(48) {m.itae_eq48:.4e} m s, max|e| {m.max_abs_error:.4e} m, "
                     f"max|u| {r.effort.max_abs_u:.3g} V"
                     + (", |P_L| reached P_s" if r.validity["pressure_limit_reached"] else "")
                     + (", saturated" if r.validity["saturated"] else ""))
    for controller, exc in failures.items():
        lines.append(f"{CONTROLLER_NAMES[controller]:>9}: diverged at t = {exc.time:.6g} s")
    if table is not None:
        lines += ["", table.text()]
    return "\n".join(lines)


class Simulate:
    COMMAND = ("simulate",)
    HELP = "simulate the nonlinear closed loop (Cases 1, 2 or a user scenario); Table 2"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--case", choices=("1", "2"), default=None,
                            help="the paper's Case 1 or Case 2 (default 2, or the --scenario file)")
        parser.add_argument("--controller", choices=("cfo", "eso", "pid", "all"), default="all")
        parser.add_argument("--duration", default=None, metavar="SECONDS", help="simulated time [s] (default 10)")
        parser.add_argument("--step", default=None, metavar="SECONDS", help="RK4 step [s] (default 1e-4)")
        parser.add_argument("--output-period", dest="output_period", default=None, metavar="SECONDS",
                            help="sampling period T_s of the metrics [s] (default 1e-4)")
        parser.add_argument("--u-max", dest="u_max", default=None, metavar="VOLTS",
                            help="valve command limit |u| <= u_max [V] (default none)")
        parser.add_argument("--noise", default=None, metavar="x1=STD,x2=STD,x3=STD",
                            help="measurement-noise standard deviations [m, m/s, m/s^2]")
        parser.add_argument("--seed", default=None, help="noise seed (default 0)")
        parser.add_argument("--sample-period", dest="sample_period", default=None, metavar="SECONDS",
                            help="sampled-data controller with zero-order hold [s] (default continuous)")
        parser.add_argument("--bandwidth", default=None, metavar="OMEGA",
                            help="observer bandwidth [rad/s] (default 450 or the --params file)")
        add_design_file(parser, "design TOML: [plant], [observer], [bsmc], [pid], [simulation], [scenario]",
                        option="--params")
        parser.add_argument("--scenario", metavar="FILE", default=None,
                            help="TOML with a [scenario] table: x_d, f_d, perturbation (expressions of t)")
        parser.add_argument("--x-d", dest="x_d", default=None, metavar="EXPR", help="reference x_d(t) [m]")
        parser.add_argument("--f-d", dest="f_d", default=None, metavar="EXPR", help="load force f_d(t) [N]")
        parser.add_argument("--perturbation", default=None, metavar="EXPR",
                            help="relative perturbation delta(t) of R1, R2 (default 0.1*sin(pi*t))")
        add_plot(parser, "write the figures to DIR")
        add_json(parser)

    @staticmethod
    def run(args):
        design = _design(args)
        scenario = _scenario(args, design)
        options = _options(args, design)
        bandwidth = design.bandwidth if args.bandwidth is None else parse_number("--bandwidth", args.bandwidth)
        controllers = ("pid", "eso", "cfo") if args.controller == "all" else (args.controller,)
        results, failures = {}, {}
        for controller in controllers:
            try:
                results[controller] = simulate(scenario, controller, design.plant, bandwidth=bandwidth,
                                               pattern=design.pattern, bsmc=design.bsmc, pid=design.pid,
                                               **options)
            except SimulationDiverged as exc:
                failures[controller] = exc
                print(f"ehss-design: error: {exc}", file=sys.stderr)
        table = table2({c: r.metrics for c, r in results.items()}, scenario.name) \
            if args.controller == "all" and not failures else None
        data = {"scenario": scenario.to_dict(), "controllers": {}}
        for controller in controllers:
            if controller in results:
                data["controllers"][controller] = dict(results[controller].to_dict(), status="ok")
            else:
                exc = failures[controller]
                data["controllers"][controller] = {"status": "diverged", "error": str(exc),
                                                   "time_s": exc.time if math.isfinite(exc.time) else None}
        if table is not None:
            data["table"] = table.to_dict()
        if args.plot and results:
            from ehss_design.presentation.plots import save_simulation_figures
            data["figures"] = [str(p) for p in save_simulation_figures(results, args.plot)]
        return Output(data, _text(results, failures, table), status=1 if failures else 0)


COMMANDS = [Simulate]
