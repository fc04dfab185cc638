"""``ehss-design report``: the design report of one design (and, for the paper's design, the paper audit)."""

from ehss_design.cli.commands import Output, add_design, add_json, add_output_dir, add_quiet

__all__ = ["Report", "COMMANDS"]


class Report:
    """The ``ehss-design report`` command."""

    COMMAND = ("report",)
    HELP = ("the design report: plant, observers, gains, error tracking, closed loop, sampling, simulations, "
            "validity, implementation and your requirements (HTML, Markdown, JSON)")

    @staticmethod
    def add_arguments(parser):
        add_design(parser)
        add_output_dir(parser, "report directory (default reports/<design name>); missing, empty, or an earlier "
                               "report of the same design")
        audit = parser.add_mutually_exclusive_group()
        audit.add_argument("--audit", dest="audit", action="store_true", default=None,
                           help="also write the paper audit (default: for the paper's design only)")
        audit.add_argument("--no-audit", dest="audit", action="store_false", help="never write the paper audit")
        parser.add_argument("--allow-unstable", action="store_true",
                            help="write the report even when the design's controller is unstable (it says so)")
        parser.add_argument("--overwrite", action="store_true",
                            help="replace an earlier report of another design in the output directory")
        add_quiet(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.cli.commands import check_output, design_from_args
        from ehss_design.presentation.report import build_report

        from ehss_design.simulation.runs import check_scenarios

        check_output(args.output, "--output")
        design = design_from_args(args)
        check_scenarios(design)         # a scenario simulate would refuse stops the report before its first stage
        result = build_report(design, args.output, audit=args.audit, allow_unstable=args.allow_unstable,
                              overwrite=args.overwrite, quiet=args.quiet or args.json)
        summary = result.results["sections"]["summary"]
        lines = [f"{result.directory}: report of design {design.name}"
                 + (" with the paper audit" if result.audit else "")]
        requirements = summary["requirements"]
        if requirements:
            failed = [r for r in requirements if r["passed"] is False]
            lines.append(f"requirements: {len(requirements) - len(failed)} of {len(requirements)} met"
                         + ("; FAILED: " + "; ".join(f"{r['name']} ({r['detail']})" for r in failed) if failed else ""))
        checks = summary["checks"]
        failed = [c for c in checks if c["passed"] is False]
        lines.append(f"design checks: {len(checks) - len(failed)} of {len(checks)} pass"
                     + ("; failing: " + "; ".join(c["name"] for c in failed) if failed else ""))
        if result.unstable:
            lines.append("UNSTABLE: " + "; ".join(result.unstable))
        status = 1 if result.requirements_failed or result.unstable else 0
        data = dict(result.to_dict(), exit_status=status)
        return Output(data, "" if args.quiet else "\n".join(lines), status=status)


COMMANDS = [Report]
