"""``ehss-design bench``: speed against python-control, compile and cache times, the report; with targets."""

from ehss_design.cli.commands import Output, add_json, parse_list

__all__ = ["Bench", "COMMANDS"]


def _text(report) -> str:
    lines = []
    units = {"_s": "s", "_ms": "ms", "_m": "m"}
    for key, value in report.results.items():
        if key.startswith("_") or isinstance(value, (dict, list)) or value is None:
            continue
        unit = next((u for suffix, u in units.items() if key.endswith(suffix)), "")
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        mark = ""
        if key in report.targets:
            t = report.targets[key]
            mark = f"   target {t['target']}: {'met' if t['met'] else 'MISSED'}"
        lines.append(f"{key:<36} {shown} {unit}{mark}")
    for group, why in report.skipped.items():
        lines.append(f"skipped {group}: {why}")
    loads = {k: v["load_average"] for k, v in report.results.items() if isinstance(v, dict) and "load_average" in v}
    lines.append("load average (before, after): " + ", ".join(f"{k} {v[0]:.2f}/{v[1]:.2f}" for k, v in loads.items())
                 + f"; {report.machine['cpu_count']} CPUs")
    return "\n".join(lines)


class Bench:
    """The ``ehss-design bench`` command."""

    COMMAND = ("bench",)
    HELP = ("benchmarks with targets: CLI start, compile and cache, engine vs minimal and python-control, Monte Carlo, "
            "report, identification, the design page's latency")

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--only", metavar="GROUPS", default=None,
                            help="comma list of cli, compile, engine, python_control, monte_carlo, report, identify, "
                                 "app (default all)")
        parser.add_argument("--repeat", type=int, default=9, metavar="N", help="repetitions of timed runs (default 9)")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.studies.bench import run_benchmarks

        report = run_benchmarks(parse_list(args.only) if args.only else None, repeat=args.repeat)
        return Output(report.to_dict(), _text(report), status=0)   # a missed target is data, not a failure


COMMANDS = [Bench]
