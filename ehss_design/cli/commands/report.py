"""``ehss-design report``: the whole pipeline for one design, written as a report directory."""

from ehss_design.cli.commands import Output, add_design_file, add_json, add_output_dir, add_quiet, design_from_args


class Report:
    COMMAND = ("report",)
    HELP = "run the whole pipeline for one design and write the design report (HTML, Markdown, JSON)"

    @staticmethod
    def add_arguments(parser):
        add_design_file(parser, "design file (tables design, plant, observer, bsmc, pid, ...); "
                                "default: the paper's design", metavar="DESIGN.toml")
        add_output_dir(parser, "report directory (default reports/<design name>); must be missing, "
                               "empty or an earlier report")
        add_quiet(parser, "no progress on the terminal")
        parser.add_argument("--allow-unstable", action="store_true",
                            help="write the report even when the design is unstable (it says so prominently)")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.presentation.report import build_report

        design = design_from_args(args)
        result = build_report(design, args.output, allow_unstable=args.allow_unstable,
                              quiet=args.quiet or args.json)
        text = (f"{result.directory}: {result.checks_passed} design checks pass, "
                f"{result.checks_failed} fail")
        if result.unstable:
            text += "; UNSTABLE: " + "; ".join(result.unstable)
        return Output(result.to_dict(), "" if args.quiet else text)


COMMANDS = [Report]
