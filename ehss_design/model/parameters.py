"""Plant parameters (Table 1) and the number checks every parameter set shares.

Every quantity is in SI units. A parameter set is a frozen dataclass whose
constructor validates each value against the range its physics and the
arithmetic of the toolkit need (the range is stored with the field, so the
design-file reference and the error messages quote the same limits), so an
invalid set cannot exist.
"""

import dataclasses
import math

from ehss_design.errors import InputError

__all__ = [
    "PlantParameters",
    "Validated",
    "field",
    "parse_number",
    "check_choice",
    "check_range",
    "check_bandwidth",
    "MIN_BANDWIDTH",
    "MAX_BANDWIDTH",
]

#: Lower limit of every bandwidth and analysis frequency [rad/s]: 1e-3 rad/s (a period of 100 min)
#: is far below any hydraulic actuator, and keeps omega^4 (the ESO's le4, the CFO's error gain at
#: low frequency) well above the double-precision underflow.
MIN_BANDWIDTH = 1e-3
#: Upper limit of every bandwidth [rad/s]: 1e6 rad/s is far above any hydraulic actuator,
#: and keeps the observer gains (up to 16 omega^4) and their Routh products finite.
MAX_BANDWIDTH = 1e6


def parse_number(field: str, value) -> float:
    """``value`` as a float, or an :class:`InputError` naming ``field``."""
    if isinstance(value, bool):
        raise InputError(field, value, "must be a number")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(field, value, "must be a number") from None


def check_choice(field: str, value, choices):
    """``value`` if it is one of ``choices``, else an InputError naming them."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(field, value, f"must be one of {', '.join(choices)}")
    return value


def check_range(field: str, value, low=None, high=None, *, low_inclusive=False, unit: str = "") -> float:
    """``value`` as a float in ``(low, high]`` (``[low, high]`` with ``low_inclusive``).

    The value must be finite, except that ``high = inf`` admits ``inf`` itself
    (e.g. "no valve limit"). The message names the field, the value and the
    violated limit with its unit.
    """
    number = parse_number(field, value)
    suffix = f" {unit}" if unit else ""
    if not math.isfinite(number) and not (number == math.inf and high == math.inf):
        raise InputError(field, value, "must be finite")
    if low is not None:
        if low_inclusive and number < low:
            raise InputError(field, value, f"must be >= {low:g}{suffix}")
        if not low_inclusive and number <= low:
            raise InputError(field, value, f"must be > {low:g}{suffix}")
    if high is not None and number > high:
        raise InputError(field, value, f"must be <= {high:g}{suffix}")
    return number


def check_bandwidth(field: str, value) -> float:
    """A bandwidth or frequency [rad/s] in ``[MIN_BANDWIDTH, MAX_BANDWIDTH]``; an InputError names ``field``."""
    return check_range(field, value, MIN_BANDWIDTH, MAX_BANDWIDTH, low_inclusive=True, unit="rad/s")


def field(default, *, unit: str, doc: str, low=0.0, high=None, low_inclusive=False, symbol: str = ""):
    """A dataclass field with its unit, meaning and admissible range (read by :class:`Validated`)."""
    return dataclasses.field(default=default, metadata={
        "unit": unit, "doc": doc, "low": low, "high": high, "low_inclusive": low_inclusive,
        "symbol": symbol})


class Validated:
    """Mixin: check every float field against the range in its metadata on construction.

    Fields without metadata must be finite and > 0. ``_table`` prefixes the
    field name in messages (``"plant.m"``).
    """

    _table: str = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if f.type not in (float, "float"):
                continue
            name = f"{self._table}.{f.name}" if self._table else f.name
            meta = f.metadata
            value = check_range(name, getattr(self, f.name), meta.get("low", 0.0), meta.get("high"),
                                low_inclusive=meta.get("low_inclusive", False), unit=meta.get("unit", ""))
            object.__setattr__(self, f.name, value)

    def to_dict(self) -> dict:
        """The fields as a dictionary (:func:`dataclasses.asdict`)."""
        return dataclasses.asdict(self)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def describe(cls) -> list:
        """``[{"name", "unit", "doc", "default", "low", "high", "low_inclusive", "symbol"}]`` of the fields."""
        return [{"name": f.name, "default": f.default, **f.metadata} for f in dataclasses.fields(cls)]


@dataclasses.dataclass(frozen=True)
class PlantParameters(Validated):
    """Physical parameters of the electro-hydraulic servo system (Table 1), SI units.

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
        Valve flow gain ``k_t`` [m^3/(s V Pa^0.5)] (eq 3).
    P_s : float
        Supply pressure ``P_s`` [Pa] (Table 1: 10 MPa).
    C_t : float
        Total internal leakage coefficient ``C_t`` [m^3/(s Pa)]; may be 0.
    B : float
        Viscous friction coefficient ``B`` [N s/m]; may be 0.
    stroke : float
        Usable piston travel [m], centred on ``x_p = 0`` (not in the paper;
        0.2 m so that Case 2's +-5 cm uses half of it). It sizes the default
        scenarios of a design and bounds the position in the validity checks.

    The ranges (in the field metadata and the design-file reference) span the
    actuators the toolkit is meant for with margin; they keep every derived
    quantity (``R1, R2``, the hydraulic natural frequency, the gains) finite in
    double precision. Each range is closed at a positive lower limit where a
    smaller value would make a derived quantity vanish: ``R2`` (eq 5, with
    ``beta_e``, ``k_t`` and ``sqrt(P_s)`` in its numerator) divides the
    control laws, so ``beta_e >= 1 Pa``, ``k_t >= 1e-15`` and ``P_s >= 1 kPa``
    keep ``1/R2`` below 1e33 even at the opposite corners of the other ranges.
    """

    m: float = field(30.0, unit="kg", doc="load mass", low=1e-6, high=1e7, low_inclusive=True, symbol="m")
    V_t: float = field(2.398e-5, unit="m^3", doc="total actuator volume", low=1e-15, low_inclusive=True, high=10.0, symbol="V_t")
    beta_e: float = field(7e8, unit="Pa", doc="effective bulk modulus", low=1.0, low_inclusive=True, high=1e11,
                         symbol="beta_e")
    A: float = field(9.047e-4, unit="m^2", doc="ram area", low=1e-12, low_inclusive=True, high=10.0, symbol="A")
    k_t: float = field(1e-8, unit="m^3/(s V Pa^0.5)", doc="valve flow gain (eq 3)", low=1e-15, low_inclusive=True,
                       high=1.0, symbol="k_t")
    P_s: float = field(10e6, unit="Pa", doc="supply pressure", low=1e3, low_inclusive=True, high=1e9, symbol="P_s")
    C_t: float = field(3e-12, unit="m^3/(s Pa)", doc="total internal leakage coefficient", low=0.0,
                       high=1e-3, low_inclusive=True, symbol="C_t")
    B: float = field(4e3, unit="N s/m", doc="viscous friction coefficient", low=0.0, high=1e10,
                     low_inclusive=True, symbol="B")
    stroke: float = field(0.2, unit="m", doc="usable piston travel, centred on x_p = 0 (not in the paper)",
                          low=1e-6, low_inclusive=True, high=100.0)

    _table = "plant"

    @property
    def force_capacity(self) -> float:
        """The largest force the actuator can hold, ``P_s A`` [N]."""
        return self.P_s * self.A

    @classmethod
    def from_mapping(cls, mapping: dict, source: str = "plant") -> "PlantParameters":
        """Parameters from a ``[plant]`` table; an unknown key is an :class:`InputError`."""
        names = [f.name for f in dataclasses.fields(cls)]
        for key in mapping:
            if key not in names:
                raise InputError(f"{source}.{key}", mapping[key], f"unknown key (known: {', '.join(names)})")
        return cls(**mapping)
