"""The command line, thin: parse, call the API, print.

Each command lives in a module of :mod:`ehss_design.cli.commands` that defines
``COMMANDS``: classes with ``COMMAND`` (a tuple such as ``("gains",)`` or
``("analyze", "observers")``), ``HELP``, ``add_arguments(parser)`` and
``run(args) -> Output``. The command modules import only :mod:`argparse` and the
small helpers of :mod:`ehss_design.cli.commands` at import time, and the
computing layers inside ``run``, so ``--help`` and ``--version`` load none of
python-control, scipy, sympy or numba.

Exit statuses
-------------
``0``   success;
``1``   a failed verdict or computation: an unstable design, a failed requirement
        or gate, a diverged simulation, an internal error (one line; ``--debug``
        shows the traceback);
``2``   bad input (one line naming the field and the value; nothing is written);
``130`` interrupted (Ctrl-C).

With ``--json`` the output is one JSON object on stdout, errors included:
``{"error": {"message", "field", "value", "exit_status"}}`` (the line also goes to stderr).
Every answer carries ``warnings: [{code, message, ...}]`` (the codes of
:data:`ehss_design.analysis.limits.THRESHOLDS`); the text output ends with one
``warning [code]: message`` line each.
"""

import argparse
import importlib
import json
import os
import sys
import warnings

__all__ = ["main", "build_parser", "COMMAND_MODULES", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT",
           "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

#: Command modules, in the order ``--help`` lists them.
COMMAND_MODULES = ("design", "analyze_observers", "analyze_closed_loop", "analyze_sampled", "simulate", "sweep",
                   "tune", "report", "export", "bench", "schema", "identify", "app")


class UsageError(Exception):
    """argparse rejected the command line (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as an exception (turned into one line, exit status 2)."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The full ``ehss-design`` parser (imports the command modules, which are light)."""
    from ehss_design import __version__

    parser = _Parser(prog="ehss-design",
                     description="Design and verify observer-based controllers for electro-hydraulic servo "
                                 "systems (CFO/ESO-BSMC, PID, LADRC and your own).",
                     epilog="Exit status: 0 ok, 1 failed verdict or computation, 2 bad input, 130 interrupted.")
    parser.add_argument("--version", action="version", version=f"ehss-design {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    top = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    groups = {}
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"ehss_design.cli.commands.{name}")
        for command in module.COMMANDS:
            path = command.COMMAND
            if len(path) == 1:
                sub = top.add_parser(path[0], help=command.HELP, description=command.HELP)
            else:
                if path[0] not in groups:
                    group = top.add_parser(path[0], help=f"{path[0]} commands")
                    groups[path[0]] = group.add_subparsers(dest="subcommand", metavar="WHAT",
                                                           parser_class=_Parser, required=True)
                sub = groups[path[0]].add_parser(path[1], help=command.HELP, description=command.HELP)
            sub.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show the Python traceback of an error")
            command.add_arguments(sub)
            sub.set_defaults(_run=command.run, _command=" ".join(path))
    return parser


class OutputFailed(Exception):
    """stdout could not take the output (closed, a full disk, a failing device): exit status 1, one line."""


def _write(stream, text: str, required: bool = False) -> None:
    """Write and flush ``text``; a reader that closed the pipe (``| head``) ends the output quietly.

    Characters the stream's encoding cannot show (``PYTHONIOENCODING=ascii``) are
    written as backslash escapes. A closed stream (``>&-``) or a write that fails
    (``> /dev/full``) on stdout raises :class:`OutputFailed` after the stream has
    been pointed at ``/dev/null`` (so nothing fails again at exit) when ``required``
    (the command's answer on stdout); otherwise (stderr) it is ignored: there is
    nowhere left to say it.
    """
    if stream is None or getattr(stream, "closed", False):
        if required:
            raise OutputFailed("stdout is closed")
        return
    try:
        try:
            stream.write(text)
        except UnicodeEncodeError:
            encoding = getattr(stream, "encoding", None) or "ascii"
            stream.write(text.encode(encoding, "backslashreplace").decode(encoding))
        stream.flush()
    except BrokenPipeError:
        _quiet_broken_pipe(stream)
    except (OSError, ValueError) as exc:
        _quiet_broken_pipe(stream)
        if required:
            raise OutputFailed(getattr(exc, "strerror", None) or str(exc)) from None


def _emit_json(data) -> None:
    from ehss_design.results import json_text

    _write(sys.stdout, json_text(data, indent=2) + "\n", required=True)


def _fail(message: str, status: int, as_json: bool, field=None, value=None) -> int:
    _write(sys.stderr, f"ehss-design: error: {message}\n")
    if as_json:
        from ehss_design.results import jsonable

        try:
            shown = jsonable(value)
            json.dumps(shown, allow_nan=False)
        except (TypeError, ValueError):
            shown = repr(value)
        try:
            _emit_json({"error": {"message": message, "field": field, "value": shown, "exit_status": status}})
        except OutputFailed:         # the error is on stderr already: that is the one line
            pass
    return status


def _quiet_broken_pipe(stream=None) -> None:
    """``stream`` (stdout by default) was closed by its reader: send the rest to /dev/null, as Unix tools do."""
    stream = sys.stdout if stream is None else stream
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    _write(sys.stderr, f"ehss-design: warning: {category.__name__}: {message}\n")


class _Unraisable:
    """``sys.unraisablehook`` while a command runs.

    Python cannot raise an exception out of a ``__del__`` method or a weakref
    callback; it hands it to this hook instead. A Ctrl-C that lands there would
    be lost (the command would go on and exit 0) and the default hook prints a
    traceback: here it is remembered, and the command ends as interrupted. Any
    other such exception is one line on stderr (the previous hook's output,
    traceback included, with ``--debug``, or when a test runner installed its own).
    """

    def __init__(self, debug: bool):
        self.debug = debug
        self.interrupted = False
        self.previous = sys.unraisablehook

    def __call__(self, unraisable):
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            self.interrupted = True
        elif self.debug or self.previous is not sys.__unraisablehook__:
            self.previous(unraisable)
        else:
            exc = unraisable.exc_value
            _write(sys.stderr, f"ehss-design: warning: ignored {type(exc).__name__}: {exc}\n")

    def __enter__(self):
        sys.unraisablehook = self
        return self

    def __exit__(self, *exc):
        sys.unraisablehook = self.previous
        return False


def main(argv=None) -> int:
    """Entry point of the ``ehss-design`` console script; returns the exit status.

    Never raises (``--debug`` re-raises the error of a command, with its traceback)
    and never prints a traceback otherwise: ``--help`` and ``--version`` return 0,
    every error is one line on stderr (and a JSON object on stdout with ``--json``).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    # every matrix is small: BLAS threads only cost time (ehss_design.threads); set before numpy loads
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    as_json = "--json" in argv
    debug = "--debug" in argv
    status = EXIT_FAILED
    try:
        with _Unraisable(debug) as unraisable, warnings.catch_warnings():
            if not debug:                    # a library's warning: one line, not its source line
                warnings.showwarning = _warning_line
            try:
                status = _main(argv, as_json, debug, unraisable)
            except KeyboardInterrupt:        # outside a command: while starting, parsing or printing
                if debug:
                    raise
                status = _fail("interrupted", EXIT_INTERRUPTED, as_json)
            except OutputFailed as exc:      # stdout closed or full: say so on stderr (if there is one)
                _write(sys.stderr, f"ehss-design: error: cannot write the output to stdout: {exc}\n")
                status = EXIT_FAILED
    except BrokenPipeError:              # a command's own progress or warning output hit a closed pipe
        _quiet_broken_pipe()
        _quiet_broken_pipe(sys.stderr)
    return status


def _main(argv, as_json, debug, unraisable) -> int:
    from ehss_design.errors import ComputationError, InputError

    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except UsageError as exc:
        return _fail(str(exc), EXIT_BAD_INPUT, as_json, field="arguments", value=" ".join(argv))
    except SystemExit as exc:            # --help, --version: argparse printed them and asks to exit
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    if not getattr(args, "_run", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    command = args._command
    try:
        output = args._run(args)
    except InputError as exc:
        if debug:
            raise
        return _fail(str(exc), EXIT_BAD_INPUT, as_json, field=exc.field, value=exc.value)
    except ComputationError as exc:
        if debug:
            raise
        return _fail(f"{command}: {exc}", EXIT_FAILED, as_json)
    except KeyboardInterrupt:
        if debug:
            raise
        return _fail(f"{command}: interrupted", EXIT_INTERRUPTED, as_json)
    except BrokenPipeError:
        raise
    except MemoryError:
        if debug:
            raise
        return _fail(f"{command}: out of memory (reduce the duration, the grid or the number of draws)",
                     EXIT_FAILED, as_json)
    except SystemExit as exc:            # sys.exit() in code the command called (a plugin's), never the toolkit's
        if debug:
            raise
        return _fail(f"{command}: stopped by sys.exit({exc.code!r}) in code the toolkit called (a plugin's?)",
                     EXIT_FAILED, as_json)
    except OSError as exc:               # the file system refused a read or write the checks could not foresee
        if debug:
            raise
        where = f" {exc.filename}" if exc.filename else ""
        return _fail(f"{command}: cannot access{where}: {exc.strerror or exc} (run with --debug for the traceback)",
                     EXIT_FAILED, as_json, field="file", value=exc.filename)
    except Exception as exc:  # noqa: BLE001 - the last resort: one line, never a traceback
        if debug:
            raise
        return _fail(f"{command}: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
                     EXIT_FAILED, as_json)
    if unraisable.interrupted:           # a Ctrl-C that Python could not raise (it hit a __del__ or a callback)
        return _fail(f"{command}: interrupted", EXIT_INTERRUPTED, as_json)
    if output is None:
        return EXIT_OK
    from ehss_design.cli.commands import LOADED_WARNINGS

    warned, seen = [], set()
    for w in list(LOADED_WARNINGS) + list(output.warnings):
        key = (w["code"], w["message"])
        if key not in seen:
            seen.add(key)
            warned.append(w)
    LOADED_WARNINGS.clear()
    if as_json:
        data = output.data
        if isinstance(data, dict) and "exit_status" not in data:   # every JSON answer says how it ended
            data = {**data, "exit_status": output.status}
        if isinstance(data, dict):
            data = {**data, "warnings": warned}
        _emit_json(data)
    elif output.text:                   # (nothing at all with --quiet)
        _write(sys.stdout, output.text + "".join(f"\nwarning [{w['code']}]: {w['message']}" for w in warned) + "\n",
               required=True)
    return output.status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
