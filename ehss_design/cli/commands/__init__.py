"""Command-line commands, one module per group (see :mod:`ehss_design.cli`), and the options they share.

Only :mod:`argparse` and these helpers are imported when the parser is built;
each command imports the computing layers inside its ``run``.
"""

import dataclasses
import re

__all__ = ["Output", "add_json", "add_design", "add_output_dir", "add_plot", "add_quiet", "add_controller",
           "design_from_args", "controllers_from_args", "parse_assignments", "named_values", "parse_list",
           "number", "check_output", "complex_text", "NEGATIVE_VALUE"]

#: Lets option values that start with "-digit" (``--poles -450,...``, ``--load -500``) or are a negative
#: ``-inf``/``-nan`` through as values (the range checks then name the option and the limit).
NEGATIVE_VALUE = re.compile(r"^-(\.?\d|inf|nan)", re.IGNORECASE)


#: Warnings of the designs loaded by the running command (:func:`design_from_args`), printed with its output.
LOADED_WARNINGS = []


@dataclasses.dataclass(frozen=True)
class Output:
    """What a command prints: ``data`` with ``--json``, otherwise ``text``; and its exit status.

    ``warnings`` are :class:`~ehss_design.analysis.limits.DesignWarning` objects
    (or their dictionaries): the JSON carries them as ``warnings: [{code,
    message, ...}]`` and the text prints one line each.
    """

    data: dict
    text: str = ""
    status: int = 0
    warnings: tuple = ()

    def __post_init__(self):
        from ehss_design.results import jsonable

        object.__setattr__(self, "data", jsonable(self.data))
        object.__setattr__(self, "warnings", tuple(w if isinstance(w, dict) else w.to_dict() for w in self.warnings))


def add_json(parser) -> None:
    """Add ``--json`` (print one JSON object on stdout, errors included)."""
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout (errors too)")


def add_design(parser, help: str = None) -> None:
    """Add ``--design FILE`` (a design file; the paper's design without one)."""
    parser.add_argument("--design", metavar="FILE", default=None,
                        help=help or "design file (TOML; see docs/design-file.md); default: the paper's design")
    parser.add_argument("--allow-plugins", action="store_true", default=None,
                        help="let the design file run its [design] plugins (Python files; only for files you trust; "
                             "also EHSS_DESIGN_ALLOW_PLUGINS=1)")


def add_output_dir(parser, help: str) -> None:
    """Add ``-o/--output DIR``."""
    parser.add_argument("-o", "--output", metavar="DIR", default=None, help=help)


def add_plot(parser, help: str = "write the figures (SVG and PNG) to DIR") -> None:
    """Add ``--plot DIR``."""
    parser.add_argument("--plot", metavar="DIR", default=None, help=help)


def add_quiet(parser, help: str = "no progress on the terminal") -> None:
    """Add ``--quiet``."""
    parser.add_argument("--quiet", action="store_true", help=help)


def add_controller(parser, default: str = "all", multiple: bool = True) -> None:
    """Add ``--controller NAME`` (registered names, a comma list, or ``all``)."""
    parser.add_argument("--controller", default=default, metavar="NAME[,NAME...]" if multiple else "NAME",
                        help=("registered controller(s): " if multiple else "registered controller: ")
                        + "pid, eso, cfo, ladrc or your own" + (", or all" if multiple else "")
                        + f" (default {default})")


def design_from_args(args):
    """The :class:`~ehss_design.design.Design` of ``--design`` (the paper's without one)."""
    from ehss_design.design import Design

    path = getattr(args, "design", None)
    design = Design.load(path, allow_plugins=getattr(args, "allow_plugins", None) or None) if path else Design.paper()
    if design.defaulted_plant_keys:
        from ehss_design.analysis.limits import plant_warnings

        LOADED_WARNINGS.extend(w.to_dict() for w in plant_warnings(design))
    return design


def controllers_from_args(args, field: str = "--controller") -> list:
    """The registered controllers named by ``--controller`` (``all``: every registered one, in listing order)."""
    from ehss_design.design import registry
    from ehss_design.errors import InputError

    text = getattr(args, "controller", "all")
    if text == "all":
        return list(registry.names())
    names = parse_list(text)
    if not names:
        raise InputError(field, text, "no controller given")
    if len(set(names)) != len(names):
        raise InputError(field, text, "a controller is given twice")
    for name in names:
        if name not in registry.names():
            raise InputError(field, name, f"must be one of {', '.join(registry.names())} or all")
    return names


def named_values(items, field, expected="expected name=value", convert=None) -> dict:
    """``["a=x", "b=y"]`` -> ``{"a": convert(a, x), ...}``; a missing ``=`` or a repeated name is an InputError."""
    from ehss_design.errors import InputError

    out = {}
    for item in items:
        if "=" not in item:
            raise InputError(field, item, expected)
        key, value = (p.strip() for p in item.split("=", 1))
        if not key:
            raise InputError(field, item, expected)
        if key in out:
            raise InputError(field, key, "given twice")
        out[key] = value if convert is None else convert(key, value)
    return out


def number(field: str, value) -> float:
    """A finite number from the command line (``inf`` is not accepted here)."""
    from ehss_design.model.parameters import check_range

    return check_range(field, value)


def worker_count(field: str, value) -> int:
    """A number of worker processes from the command line: an integer >= 1."""
    from ehss_design.errors import InputError

    try:
        workers = int(value)
    except ValueError:
        workers = 0
    if workers < 1:
        raise InputError(field, value, "must be an integer >= 1")
    return workers


def parse_assignments(text: str, field: str) -> dict:
    """``"a=1,b=2"`` -> ``{"a": 1.0, "b": 2.0}``; bad items are an InputError."""
    from ehss_design.model.parameters import parse_number

    return named_values(filter(None, (p.strip() for p in (text or "").split(","))), field,
                        convert=lambda key, value: parse_number(f"{field} {key}", value))


def parse_list(text: str) -> list:
    """``"a, b,,c"`` -> ``["a", "b", "c"]``."""
    return [p.strip() for p in (text or "").split(",") if p.strip()]


def check_output(path, field: str, kind: str = "directory"):
    """Check an output path before any work (see :func:`ehss_design.model.schema.check_output`)."""
    from ehss_design.model.schema import check_output as check

    return check(path, field, kind) if path is not None else None


def complex_text(value, digits: int = 6) -> str:
    """A pole or root for the terminal: ``a`` or ``a+bj`` to ``digits`` significant figures.

    An imaginary part below 1e-6 of the magnitude (at least 1) is the round-off of a repeated real root
    and is not shown.
    """
    value = complex(value)
    if abs(value.imag) <= 1e-6 * max(1.0, abs(value)):
        return f"{value.real:.{digits}g}"
    return f"{value.real:.{digits}g}{value.imag:+.{digits}g}j"

