"""Plant parameters (Table 1), observer and controller gains, and TOML design files.

Every quantity is in SI units. Each parameter set is a frozen dataclass whose
constructor validates its values (finite and > 0 unless stated), so an invalid
set cannot exist.
"""

import dataclasses
import math
import os
import tempfile
import tomllib
from pathlib import Path

from ehss_design.errors import InputError

__all__ = [
    "PlantParameters",
    "CFOGains",
    "ESOGains",
    "BSMCGains",
    "PIDGains",
    "Design",
    "PATTERNS",
    "DEFAULT_BANDWIDTH",
    "check_choice",
    "check_keys",
    "from_mapping",
    "read_toml",
    "write_toml",
    "load_plant",
    "save_plant",
    "atomic_write_text",
    "parse_number",
]

#: Named pole patterns for observer design (see :mod:`ehss_design.model.symbolic`).
PATTERNS = ("paper", "equal", "butterworth")

#: The paper's observer bandwidth ``omega`` [rad/s] (Section 4), the default of every design.
DEFAULT_BANDWIDTH = 450.0


def check_choice(field: str, value, choices):
    """``value`` if it is one of ``choices``, else an InputError naming them."""
    if value not in choices:
        raise InputError(field, value, f"must be one of {', '.join(choices)}")
    return value


def parse_number(field: str, value) -> float:
    """Parse a user value as a float, raising :class:`InputError` naming ``field``."""
    if isinstance(value, bool):
        raise InputError(field, value, "must be a number")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(field, value, "must be a number") from None


class _Validated:
    """Mixin: validate every float field on construction.

    Subclasses list fields that may be zero in ``_nonnegative`` and fields that
    may take any finite sign in ``_any_sign``; every other field must be > 0.
    """

    _nonnegative: tuple = ()
    _any_sign: tuple = ()
    _table: str = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if f.type not in (float, "float"):
                continue
            name = f"{self._table}.{f.name}" if self._table else f.name
            value = parse_number(name, getattr(self, f.name))
            object.__setattr__(self, f.name, value)
            if not math.isfinite(value):
                raise InputError(name, value, "must be finite")
            if f.name in self._any_sign:
                continue
            if f.name in self._nonnegative:
                if value < 0:
                    raise InputError(name, value, "must be >= 0")
            elif value <= 0:
                raise InputError(name, value, "must be > 0")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def replace(self, **changes):
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True)
class PlantParameters(_Validated):
    """Physical parameters of the EHSS (paper Table 1), SI units.

    Parameters
    ----------
    m : float
        Load mass ``m`` [kg].
    V_t : float
        Total actuator volume ``V_t`` [m^3].
    beta_e : float
        Effective bulk modulus ``beta_e`` [Pa].
    A : float
        Ram area ``A`` [m^2].
    k_t : float
        Valve flow gain ``k_t`` [m^3/s/V/Pa^0.5].
    P_s : float
        Supply pressure ``P_s`` [Pa] (Table 1: 10 MPa).
    C_t : float
        Total internal leakage coefficient ``C_t`` [m^3/s/Pa].
    B : float
        Viscous friction coefficient ``B`` [N s/m].
    """

    m: float = 30.0
    V_t: float = 2.398e-5
    beta_e: float = 7e8
    A: float = 9.047e-4
    k_t: float = 1e-8
    P_s: float = 10e6
    C_t: float = 3e-12
    B: float = 4e3

    _table = "plant"


@dataclasses.dataclass(frozen=True)
class CFOGains(_Validated):
    """Gains of the compensation function observer, eq (9).

    ``L = [l3, l2, l1]`` multiplies ``e_c = [x1 - z1, x2 - z2, x3 - z3]``;
    ``filter_gain`` is the paper's filtering factor ``lambda``.
    """

    l1: float
    l2: float
    l3: float
    filter_gain: float

    _table = "cfo"

    @property
    def lam(self) -> float:
        """The paper's ``lambda`` (alias of :attr:`filter_gain`)."""
        return self.filter_gain

    def to_dict(self) -> dict:
        return {"l1": self.l1, "l2": self.l2, "l3": self.l3, "lambda": self.filter_gain}


@dataclasses.dataclass(frozen=True)
class ESOGains(_Validated):
    """Gains ``le1..le4`` of the fourth-order linear ESO driven by ``x1`` only."""

    le1: float
    le2: float
    le3: float
    le4: float

    _table = "eso"


@dataclasses.dataclass(frozen=True)
class BSMCGains(_Validated):
    """Backstepping sliding mode controller gains, eqs (26), (30), (32), (37).

    Defaults are the paper's Section 4 values.
    """

    k1: float = 50.0
    k2: float = 100.0
    k3: float = 200.0
    c1: float = 20.0
    c2: float = 2000.0

    _table = "bsmc"


@dataclasses.dataclass(frozen=True)
class PIDGains(_Validated):
    """PID baseline ``u = kp e + ki int(e) + kd de/dt``, ``e = x_d - x1``.

    Gains in V/m, V/(m s) and V s/m; defaults are the paper's Section 4 values.
    """

    kp: float = 550.0
    ki: float = 1600.0
    kd: float = 0.0

    _nonnegative = ("ki", "kd")
    _table = "pid"


@dataclasses.dataclass(frozen=True)
class Design:
    """One complete design: plant, observer bandwidth and pattern, controller gains.

    Parameters
    ----------
    name : str
        Short name, used for the report directory.
    plant : PlantParameters
    bandwidth : float
        Observer bandwidth ``omega`` [rad/s] (Remark 1).
    pattern : str
        Observer pole pattern, one of :data:`PATTERNS`.
    bsmc : BSMCGains
    pid : PIDGains
    extra : dict
        Further tables of the design file (e.g. ``simulation``, ``scenario``),
        validated by the modules that use them.
    """

    name: str = "paper"
    plant: PlantParameters = dataclasses.field(default_factory=PlantParameters)
    bandwidth: float = DEFAULT_BANDWIDTH
    pattern: str = "paper"
    bsmc: BSMCGains = dataclasses.field(default_factory=BSMCGains)
    pid: PIDGains = dataclasses.field(default_factory=PIDGains)
    extra: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        bw = parse_number("observer.bandwidth", self.bandwidth)
        if not (math.isfinite(bw) and bw > 0):
            raise InputError("observer.bandwidth", self.bandwidth, "must be finite and > 0")
        object.__setattr__(self, "bandwidth", bw)
        check_choice("observer.pattern", self.pattern, PATTERNS)
        if not isinstance(self.name, str) or not self.name or "/" in self.name or self.name.startswith("."):
            raise InputError("design.name", self.name, "must be a non-empty name without '/'")

    #: tables a design file may hold besides the ones parsed here
    EXTRA_TABLES = ("simulation", "scenario", "uncertainty", "sweep", "analysis")

    @classmethod
    def from_dict(cls, data: dict, source: str = "design") -> "Design":
        """Build a design from a parsed TOML mapping; unknown tables or keys are errors."""
        known = {"design", "plant", "observer", "bsmc", "pid", *cls.EXTRA_TABLES}
        for key in data:
            if key not in known:
                raise InputError(f"{source}: [{key}]", key, f"unknown table (known: {', '.join(sorted(known))})")
        design_table = _table(data, "design", source)
        observer = _table(data, "observer", source)
        check_keys(design_table, ("name",), "design", source)
        check_keys(observer, ("bandwidth", "pattern"), "observer", source)
        return cls(
            name=design_table.get("name", "paper"),
            plant=from_mapping(PlantParameters, _table(data, "plant", source), source),
            bandwidth=observer.get("bandwidth", DEFAULT_BANDWIDTH),
            pattern=observer.get("pattern", "paper"),
            bsmc=from_mapping(BSMCGains, _table(data, "bsmc", source), source),
            pid=from_mapping(PIDGains, _table(data, "pid", source), source),
            extra={k: data[k] for k in cls.EXTRA_TABLES if k in data},
        )

    def to_dict(self) -> dict:
        out = {
            "design": {"name": self.name},
            "plant": self.plant.to_dict(),
            "observer": {"bandwidth": self.bandwidth, "pattern": self.pattern},
            "bsmc": self.bsmc.to_dict(),
            "pid": self.pid.to_dict(),
        }
        out.update(self.extra)
        return out

    @classmethod
    def load(cls, path) -> "Design":
        """Read a design TOML file."""
        return cls.from_dict(read_toml(path), source=str(path))

    def save(self, path) -> None:
        """Write the design as TOML (atomically)."""
        write_toml(path, self.to_dict())


def _table(data: dict, name: str, source: str) -> dict:
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise InputError(f"{source}: {name}", table, "must be a TOML table")
    return table


def check_keys(mapping: dict, allowed, table: str, source: str) -> None:
    """An InputError for the first key of ``mapping`` (the TOML table ``table`` of ``source``) not in ``allowed``."""
    for key in mapping:
        if key not in allowed:
            raise InputError(f"{source}: {table}.{key}", mapping[key],
                             f"unknown key (known: {', '.join(allowed)})")


def from_mapping(cls, mapping: dict, source: str = "input"):
    """Build a parameter dataclass from a mapping; unknown keys are an error.

    ``CFOGains`` also accepts ``lambda`` or ``lam`` for ``filter_gain``.
    """
    mapping = dict(mapping)
    if cls is CFOGains:
        for alias in ("lambda", "lam"):
            if alias in mapping:
                mapping["filter_gain"] = mapping.pop(alias)
    names = [f.name for f in dataclasses.fields(cls)]
    table = cls._table
    check_keys(mapping, names, table, source)
    missing = [n for n in names
               if n not in mapping and dataclasses.fields(cls)[names.index(n)].default is dataclasses.MISSING]
    if missing:
        shown = ["lambda" if n == "filter_gain" else n for n in missing]
        raise InputError(f"{source}: {table}", ", ".join(shown), "missing value(s)")
    return cls(**{k: parse_number(f"{table}.{k}", v) for k, v in mapping.items()})


def read_toml(path) -> dict:
    """Parse a TOML file; a missing or malformed file is an :class:`InputError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError("file", str(path), "does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError("file", str(path), f"malformed TOML ({exc})") from None
    except OSError as exc:
        raise InputError("file", str(path), f"cannot be read ({exc.strerror})") from None


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _toml_lines(prefix: str, table: dict) -> list:
    scalars = [(k, v) for k, v in table.items() if not isinstance(v, dict)]
    tables = [(k, v) for k, v in table.items() if isinstance(v, dict)]
    lines = [f"[{prefix}]"] if prefix else []
    lines += [f"{k} = {_toml_value(v)}" for k, v in scalars]
    for key, sub in tables:
        lines += [""] + _toml_lines(f"{prefix}.{key}" if prefix else key, sub)
    return lines


def write_toml(path, data: dict) -> None:
    """Write nested tables of numbers, strings and lists as TOML, atomically."""
    text = "\n".join(_toml_lines("", data)).lstrip("\n") + "\n"
    atomic_write_text(path, text)


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load_plant(path=None) -> PlantParameters:
    """Plant parameters from the ``[plant]`` table of a TOML file (Table 1 if ``path`` is None).

    Other tables in the file are ignored, so a full design file can be passed.
    """
    if path is None:
        return PlantParameters()
    data = read_toml(path)
    return from_mapping(PlantParameters, _table(data, "plant", str(path)), str(path))


def save_plant(path, plant: PlantParameters) -> None:
    """Write ``plant`` as a ``[plant]`` table (atomically)."""
    write_toml(path, {"plant": plant.to_dict()})
