"""``ehss-design bench``: the benchmarks of :mod:`ehss_design.studies.bench`, measured in one run."""

from ehss_design.studies.bench import run_benchmarks
from ehss_design.cli.commands import Output, add_json, parse_list


class Bench:
    COMMAND = ("bench",)
    HELP = "benchmark the engine against python-control (and other registered benchmarks)"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--only", metavar="NAMES", default=None,
                            help="comma-separated benchmark names (default: all registered)")
        parser.add_argument("--repeat", type=int, default=9, metavar="N",
                            help="repetitions for the median engine time (default 9)")
        add_json(parser)

    @staticmethod
    def run(args):
        names = parse_list(args.only) if args.only else None
        report = run_benchmarks(names, repeat=args.repeat)
        return Output(report.to_dict(), report.text())


COMMANDS = [Bench]
