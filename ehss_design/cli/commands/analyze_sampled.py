"""``ehss-design analyze sampled``: the largest stable sampling period at rest, over the operating envelope, with the computation delay."""

from ehss_design.cli.commands import Output, add_design, add_json, parse_list

__all__ = ["AnalyzeSampled", "COMMANDS"]

_METHODS = ("zoh", "tustin", "euler")


def _fmt(x, digits=4) -> str:
    if x is None:
        return "none"
    return f"{x:.{digits}g}"


def _point(p) -> str:
    if not p:
        return "none (stable over the whole period range)"
    where = "at rest" if p["kind"] == "rest" else f"{p['scenario']} at t = {p['time']:.4g} s"
    corner = (", uncertainty corner " + ", ".join(f"{k} = {v:.4g}" for k, v in p["uncertainty"].items())
              if p["uncertainty"] else "")
    return (f"{where}: x_p = {p['x_p']:.4g} m, v = {p['v']:.4g} m/s, P_L = {p['P_L']:.4g} Pa, "
            f"f_d = {p['f_d']:.4g} N, delta = {p['delta']:.3g}, u = {p['u']:.4g} V, valve opening "
            f"{'u > 0' if p['valve_direction'] > 0 else 'u < 0'}{corner}")


class AnalyzeSampled:
    """``ehss-design analyze sampled``: per method, the largest stable period at rest, over the envelope, with the delay."""

    COMMAND = ("analyze", "sampled")
    HELP = ("largest stable sampling period of a controller: at rest, over the operating envelope (scenario "
            "points, both valve directions, uncertainty corners) and with the computation delay")

    @staticmethod
    def add_arguments(parser):
        add_design(parser, "design file: plant, gains, scenarios, [uncertainty], [analysis] load and "
                           "computation_delay (default: the paper's)")
        parser.add_argument("--controller", default=None, metavar="NAME",
                            help="registered controller (default: [design] controller)")
        parser.add_argument("--scenario", default=None, metavar="S",
                            help="only this scenario's operating points (with those at rest); default: every scenario")
        parser.add_argument("--method", default="all", metavar="METHODS",
                            help="discretisation methods: zoh, tustin, euler (a comma list) or all (default)")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.analysis.sampled import analyze_sampled
        from ehss_design.cli.commands import design_from_args
        from ehss_design.design import registry
        from ehss_design.errors import InputError

        design = design_from_args(args)
        name = args.controller or design.controller
        if name not in registry.names():
            raise InputError("--controller", name, f"must be one of {', '.join(registry.names())}")
        methods = _METHODS if args.method == "all" else parse_list(args.method)
        for m in methods:
            if m not in _METHODS:
                raise InputError("--method", m, f"must be {', '.join(_METHODS)}, a comma list of them, or all")
        if not methods or len(set(methods)) != len(methods):
            raise InputError("--method", args.method, "give each method once")
        result = analyze_sampled(design, name, methods=methods, scenario=args.scenario)
        data = {"design": design.name, "controller": result.controller, "delay_samples": result.delay_samples,
                "scenario": result.scenario, "points": result.points}
        lines = [f"{registry.get(name).label} of design {design.name}: largest stable sampling period [s], "
                 f"{result.points} operating points, computation delay {result.delay_samples} sample(s)",
                 f"  {'method':8s} {'at rest':>11s} {'envelope':>11s} {'with delay':>11s}"]
        for method, m in result.methods.items():
            data[method] = {"at_rest": m["at_rest"], "envelope": m["envelope"],
                            "envelope_with_delay": m["envelope_with_delay"], "worst_point": m["worst_point"],
                            "at_rest_with_delay": m["at_rest_with_delay"],
                            "worst_point_without_delay": m["worst_point_without_delay"]}
            lines.append(f"  {method:8s} {_fmt(m['at_rest']):>11s} {_fmt(m['envelope']):>11s} "
                         f"{_fmt(m['envelope_with_delay']):>11s}")
        first = next(iter(result.methods.values()))
        lines.append(f"worst operating point (with the delay): {_point(first['worst_point'])}")
        from ehss_design.analysis.limits import scenario_warnings

        return Output(data, "\n".join(lines), warnings=scenario_warnings(design))


COMMANDS = [AnalyzeSampled]
