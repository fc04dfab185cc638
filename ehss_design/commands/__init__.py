"""Command-line commands, one module per group (see :mod:`ehss_design.cli`)."""

import dataclasses

from ..errors import InputError
from ..params import load_plant, from_mapping, parse_number
from ..results import jsonable

__all__ = ["Output", "add_json", "add_params", "plant_from_args", "parse_assignments"]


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


def plant_from_args(args):
    """The :class:`~ehss_design.params.PlantParameters` chosen by ``--params``."""
    return load_plant(getattr(args, "params", None))


def parse_assignments(text: str, field: str) -> dict:
    """Parse ``"a=1,b=2"`` into ``{"a": 1.0, "b": 2.0}``; bad items are an InputError."""
    out = {}
    for item in filter(None, (p.strip() for p in (text or "").split(","))):
        if "=" not in item:
            raise InputError(field, item, "expected name=value")
        key, value = (p.strip() for p in item.split("=", 1))
        if key in out:
            raise InputError(field, key, "given twice")
        out[key] = parse_number(f"{field} {key}", value)
    return out
