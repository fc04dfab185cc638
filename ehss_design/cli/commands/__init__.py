"""Command-line commands, one module per group (see :mod:`ehss_design.cli`)."""

import dataclasses

from ehss_design.errors import InputError
from ehss_design.model.parameters import Design, load_plant, parse_number
from ehss_design.results import jsonable

__all__ = ["Output", "add_json", "add_params", "add_design_file", "add_output_dir", "add_plot", "add_quiet",
           "plant_from_args", "design_from_args", "parse_assignments", "named_values", "parse_list"]


@dataclasses.dataclass(frozen=True)
class Output:
    """What a command prints: ``data`` with ``--json``, otherwise ``text``."""

    data: dict
    text: str = ""
    status: int = 0

    def __post_init__(self):
        object.__setattr__(self, "data", jsonable(self.data))


def add_json(parser) -> None:
    """Add ``--json`` (print one JSON object on stdout)."""
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def add_params(parser) -> None:
    """Add ``--params FILE.toml`` (plant parameters from a ``[plant]`` table)."""
    parser.add_argument("--params", metavar="FILE", default=None,
                        help="TOML file with a [plant] table (default: the paper's Table 1)")


def add_design_file(parser, help, option="--config", metavar="FILE") -> None:
    """Add the design-file option (``--config`` or ``--params``) read by :func:`design_from_args`."""
    parser.add_argument(option, metavar=metavar, default=None, help=help)


def add_output_dir(parser, help) -> None:
    """Add ``-o/--output DIR`` (default none)."""
    parser.add_argument("-o", "--output", metavar="DIR", default=None, help=help)


def add_plot(parser, help="write the figures (SVG and PNG) to DIR") -> None:
    """Add ``--plot DIR`` (write the command's figures into DIR)."""
    parser.add_argument("--plot", metavar="DIR", default=None, help=help)


def add_quiet(parser, help) -> None:
    """Add ``--quiet``."""
    parser.add_argument("--quiet", action="store_true", help=help)


def plant_from_args(args):
    """The :class:`~ehss_design.model.parameters.PlantParameters` chosen by ``--params``."""
    return load_plant(getattr(args, "params", None))


def design_from_args(args, option="config") -> Design:
    """The :class:`~ehss_design.model.parameters.Design` of the design-file option (the paper's without one)."""
    path = getattr(args, option)
    return Design.load(path) if path else Design()


def named_values(items, field, expected="expected name=value", convert=None) -> dict:
    """``["a=x", "b=y"]`` -> ``{"a": convert(a, x), ...}``; a missing ``=`` or a repeated name is an InputError."""
    out = {}
    for item in items:
        if "=" not in item:
            raise InputError(field, item, expected)
        key, value = (p.strip() for p in item.split("=", 1))
        if key in out:
            raise InputError(field, key, "given twice")
        out[key] = value if convert is None else convert(key, value)
    return out


def parse_assignments(text: str, field: str) -> dict:
    """Parse ``"a=1,b=2"`` into ``{"a": 1.0, "b": 2.0}``; bad items are an InputError."""
    return named_values(filter(None, (p.strip() for p in (text or "").split(","))), field,
                        convert=lambda key, value: parse_number(f"{field} {key}", value))


def parse_list(text: str) -> list:
    """``"a, b,,c"`` -> ``["a", "b", "c"]``."""
    return [p.strip() for p in text.split(",") if p.strip()]
