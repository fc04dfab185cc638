"""The command line, thin: parse, call the API, print.

Each command lives in a module of :mod:`ehss_design.cli.commands` that defines
``COMMAND`` (a tuple such as ``("gains",)`` or ``("analyze", "observers")``),
``HELP``, ``add_arguments(parser)`` and ``run(args) -> Output``. This module builds
the parser from them and turns :class:`~ehss_design.errors.InputError` into one
line on stderr and exit status 2.
"""

import argparse
import importlib
import json
import sys

from ehss_design.errors import InputError

__all__ = ["main", "build_parser"]

#: Command modules, in the order ``--help`` lists them.
COMMAND_MODULES = (
    "design",
    "analyze_observers",
    "analyze_closed_loop",
    "sweep",
    "report",
    "simulate",
    "bench",
)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line with exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The full ``ehss-design`` parser."""
    parser = _Parser(prog="ehss-design",
                     description="Design and verify observer-based EHSS controllers (CFO/ESO + BSMC).")
    from ehss_design import __version__
    parser.add_argument("--version", action="version", version=f"ehss-design {__version__}")
    top = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    groups = {}
    for name in COMMAND_MODULES:
        module = importlib.import_module(f".commands.{name}", __package__)
        for command in getattr(module, "COMMANDS", [module]):
            path = command.COMMAND
            if len(path) == 1:
                sub = top.add_parser(path[0], help=command.HELP, description=command.HELP)
            else:
                if path[0] not in groups:
                    group = top.add_parser(path[0], help=f"{path[0]} commands")
                    groups[path[0]] = group.add_subparsers(dest="subcommand", metavar="WHAT",
                                                           parser_class=_Parser, required=True)
                sub = groups[path[0]].add_parser(path[1], help=command.HELP, description=command.HELP)
            command.add_arguments(sub)
            sub.set_defaults(_run=command.run)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``ehss-design`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        output = args._run(args)
    except InputError as exc:
        print(f"ehss-design: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ehss-design: interrupted", file=sys.stderr)
        return 130
    if output is None:
        return 0
    if getattr(args, "json", False):
        print(json.dumps(output.data, indent=2, allow_nan=False))
    elif output.text:
        print(output.text)
    return output.status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
