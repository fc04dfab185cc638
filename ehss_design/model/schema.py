"""The design-file schema: every table and key with its type, unit, default, range and meaning.

A design file is TOML. This module holds the schema as data (:class:`Table`
and :class:`Key`), the tables that do not belong to one controller
(``[design]``, ``[plant]``, ``[observer]``, ``[scenario.NAME]``,
``[simulation]``, ``[analysis]``, ``[requirements]``, ``[sweep]``,
``[uncertainty]``, ``[export]``), the strict UTF-8 TOML reader and the atomic
writer. The controllers' own tables (``[bsmc]``, ``[pid]``, ``[ladrc]``, a
user's) are defined with their controllers in :mod:`ehss_design.design`, and
:func:`ehss_design.design.schema` joins the two; the loader and the generated
design-file reference both read that one schema, so they cannot drift.

Every value is checked by :meth:`Key.parse`: a wrong type, a value out of range
or an unknown key is an :class:`~ehss_design.errors.InputError` naming the
table, the key and the value.
"""

import dataclasses
import math
import os
import shutil
import tempfile
import tomllib
from pathlib import Path

import numpy as np

from ehss_design.errors import InputError
from ehss_design.model.parameters import (MAX_BANDWIDTH, MIN_BANDWIDTH, PlantParameters, check_range,
                                          parse_number)

__all__ = [
    "Key",
    "Table",
    "REQUIRED",
    "FIXED_TABLES",
    "MAX_STEPS",
    "MAX_DESIGN_FILE_BYTES",
    "MAX_GRID_POINTS",
    "MIN_SAMPLE_PERIOD",
    "BANDWIDTH_RANGE",
    "parse_grid",
    "read_toml",
    "write_toml",
    "toml_text",
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_write_files",
    "check_output",
]

#: Marks a key without a default.
REQUIRED = object()

#: Largest number of integration steps of one run (10 s at 1e-5 s is 1e6): the signal grid of a run
#: holds 16 floats a step, so this bounds it at 640 MB.
MAX_STEPS = 5_000_000
#: Largest number of values in one grid.
MAX_GRID_POINTS = 100_000
#: Shortest controller sampling period a design may ask for [s] (10 MHz): below it the discrete
#: poles exp(p Ts) of a loop with poles of a few rad/s round to 1 in double precision, and no
#: stability verdict can be read from them.
MIN_SAMPLE_PERIOD = 1e-7

_KINDS = ("number", "integer", "boolean", "string", "choice", "expression", "numbers", "grid",
          "distribution", "table", "names", "number_or_table")


@dataclasses.dataclass(frozen=True)
class Key:
    """One key of a design-file table.

    Parameters
    ----------
    name : str
    kind : str
        ``number``, ``integer``, ``boolean``, ``string``, ``choice``,
        ``expression`` (of ``t``), ``numbers`` (a list of ``length`` numbers, or
        one number for all), ``grid`` (a number, a list, or ``"start:stop:count"``),
        ``distribution`` (``"uniform:10%"``...), ``table`` (an inline table,
        checked by the consumer named in ``doc``), ``names`` (a list of names or
        ``"all"``), ``number_or_table`` (one number, or a table of numbers by
        scenario name).
    doc : str
        Meaning, in one sentence.
    unit : str
        SI unit, or ``""``.
    default :
        The default, :data:`REQUIRED`, or ``None`` when the default is derived
        (``default_doc`` says how).
    low, high, low_inclusive :
        Range of numbers (``(low, high]``, ``[low, high]`` with ``low_inclusive``).
    choices : tuple
        For ``choice``.
    length : int
        For ``numbers``.
    default_doc : str
        How a derived default (``default=None``) is obtained.
    """

    name: str
    kind: str
    doc: str
    unit: str = ""
    default: object = None
    low: float = None
    high: float = None
    low_inclusive: bool = False
    choices: tuple = ()
    length: int = 0
    default_doc: str = ""

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"unknown key kind {self.kind!r}")

    def parse(self, table: str, value, source: str = ""):
        """``value`` checked and converted (floats, ints, tuples); an InputError names ``table.name``."""
        field = f"{table}.{self.name}"
        where = f"{source}: " if source else ""
        try:
            return self._parse(field, value)
        except InputError as exc:
            if where and not exc.field.startswith(where):
                raise InputError(where + exc.field, exc.value, exc.reason) from None
            raise

    def check(self, field: str, value):
        """``value`` checked and converted, with errors naming ``field`` (e.g. a CLI option)."""
        return self._parse(field, value)

    def _parse(self, field, value):
        kind = self.kind
        if kind in ("number", "integer"):
            number = check_range(field, value, self.low, self.high, low_inclusive=self.low_inclusive,
                                 unit=self.unit)
            if kind == "integer":
                if number != int(number):
                    raise InputError(field, value, "must be an integer")
                return int(number)
            return number
        if kind == "boolean":
            if not isinstance(value, bool):
                raise InputError(field, value, "must be true or false")
            return value
        if kind in ("string", "choice", "expression"):
            if kind == "expression" and isinstance(value, (int, float)) and not isinstance(value, bool):
                value = repr(float(value))
            if not isinstance(value, str) or not value.strip():
                raise InputError(field, value, "must be a non-empty string")
            if kind == "choice" and value not in self.choices:
                raise InputError(field, value, f"must be one of {', '.join(self.choices)}")
            if kind == "expression":
                from ehss_design.model.expressions import parse_expression

                parse_expression(field, value)
            if len(value) > 2000:
                raise InputError(field, value[:40] + "...", "must be at most 2000 characters")
            return value
        if kind == "numbers":
            values = value if isinstance(value, (list, tuple)) else [value] * self.length
            if len(values) != self.length:
                raise InputError(field, value, f"must be {self.length} numbers (or one for all)")
            return tuple(check_range(f"{field}[{i}]", v, self.low, self.high, low_inclusive=self.low_inclusive,
                                     unit=self.unit) for i, v in enumerate(values))
        if kind == "grid":
            grid = parse_grid(value, field)
            for v in grid:
                check_range(field, v, self.low, self.high, low_inclusive=self.low_inclusive, unit=self.unit)
            return grid
        if kind == "distribution":
            from ehss_design.model.uncertainty import parse_distribution

            parse_distribution(field.split(".", 1)[1], value)
            return dict(value) if isinstance(value, dict) else value
        if kind == "table":
            if not isinstance(value, dict):
                raise InputError(field, value, "must be a table")
            return dict(value)
        if kind == "names":
            if value == "all":
                return "all"
            items = value.split(",") if isinstance(value, str) else value
            if not isinstance(items, (list, tuple)) or not items or \
                    not all(isinstance(v, str) and v.strip() for v in items):
                raise InputError(field, value, 'must be a list of names or "all"')
            names = tuple(v.strip() for v in items)
            if len(set(names)) != len(names):
                raise InputError(field, value, "a name is given twice")
            return names
        if kind == "number_or_table":
            if isinstance(value, dict):
                return {str(k): check_range(f"{field}.{k}", v, self.low, self.high,
                                            low_inclusive=self.low_inclusive, unit=self.unit)
                        for k, v in value.items()}
            return check_range(field, value, self.low, self.high, low_inclusive=self.low_inclusive, unit=self.unit)
        raise AssertionError(kind)  # pragma: no cover

    def describe(self) -> dict:
        """JSON-safe description (for the design-file reference)."""
        default = "(required)" if self.default is REQUIRED else self.default
        if isinstance(default, tuple):
            default = list(default)
        return {"name": self.name, "kind": self.kind, "unit": self.unit, "default": default,
                "default_doc": self.default_doc, "low": self.low, "high": self.high,
                "low_inclusive": self.low_inclusive, "choices": list(self.choices), "doc": self.doc}


@dataclasses.dataclass(frozen=True)
class Table:
    """One table of the design file.

    Parameters
    ----------
    name : str
    doc : str
    keys : tuple of Key
    named : bool
        The table holds named sub-tables (``[scenario.NAME]``), each with ``keys``.
    open_keys : Key, optional
        A key description for names not in ``keys`` (``[uncertainty]``: any
        plant parameter); ``open_names`` limits them.
    open_names : tuple of str
    owner : str
        Which part of the toolkit reads the table (for the reference).
    exclusive : tuple of tuples of str
        Groups of keys that are alternative ways to give the same thing (e.g.
        the five BSMC gains, or a bandwidth): :meth:`Design.with_values` setting
        a key of one group clears the keys of the others.
    """

    name: str
    doc: str
    keys: tuple
    named: bool = False
    open_keys: Key = None
    open_names: tuple = ()
    owner: str = ""
    exclusive: tuple = ()

    def key(self, name: str) -> Key:
        """The key named ``name`` of this table."""
        for k in self.keys:
            if k.name == name:
                return k
        raise KeyError(name)

    def key_names(self) -> tuple:
        """The names of the table's keys, in schema order."""
        return tuple(k.name for k in self.keys)

    def parse(self, mapping, source: str = "", complete: bool = True) -> dict:
        """Check a parsed TOML table: unknown keys, types, ranges; fill defaults when ``complete``.

        For a ``named`` table, ``mapping`` maps names to sub-tables and the
        result does the same.
        """
        where = f"{source}: " if source else ""
        if not isinstance(mapping, dict):
            raise InputError(f"{where}[{self.name}]", mapping, "must be a TOML table")
        if self.named:
            out = {}
            for name, sub in mapping.items():
                if not isinstance(sub, dict):
                    raise InputError(f"{where}[{self.name}.{name}]", sub,
                                     f"must be a table [{self.name}.NAME] with keys {', '.join(self.key_names())}")
                _check_name(f"{where}[{self.name}.{name}]", name)
                out[name] = self._parse_one(sub, f"{self.name}.{name}", source, complete)
            return out
        return self._parse_one(mapping, self.name, source, complete)

    def _parse_one(self, mapping, label, source, complete):
        known = {k.name: k for k in self.keys}
        out = {}
        for key, value in mapping.items():
            spec = known.get(key)
            if spec is None and self.open_keys is not None and (not self.open_names or key in self.open_names):
                spec = dataclasses.replace(self.open_keys, name=key)
            if spec is None:
                names = list(known) + (list(self.open_names) if self.open_names else [])
                where = f"{source}: " if source else ""
                raise InputError(f"{where}{label}.{key}", value, f"unknown key (known: {', '.join(names)})")
            out[key] = spec.parse(label, value, source)
        if complete:
            for spec in self.keys:
                if spec.name not in out:
                    if spec.default is REQUIRED:
                        where = f"{source}: " if source else ""
                        raise InputError(f"{where}{label}.{spec.name}", None, f"missing ({spec.doc})")
                    out[spec.name] = spec.default
        return out

    def describe(self) -> dict:
        """JSON-safe description of the table and its keys (for the design-file reference)."""
        return {"name": self.name, "doc": self.doc, "named": self.named, "owner": self.owner,
                "keys": [k.describe() for k in self.keys],
                "open_keys": self.open_keys.describe() if self.open_keys else None,
                "open_names": list(self.open_names)}


def _check_name(field, name):
    if not name or not all(c.isalnum() or c in "_-" for c in name) or len(name) > 64:
        raise InputError(field, name, "a name must be 1-64 letters, digits, '-' or '_'")


def parse_grid(text, field: str = "--bandwidth") -> tuple:
    """Parse a grid of values.

    Accepted forms: a number (``"450"``), a comma list (``"100,450,900"``),
    ``"start:stop:count"`` (``count`` evenly spaced values from ``start`` to
    ``stop`` inclusive, as :func:`numpy.linspace`; ``"100:1500:15"`` gives
    100, 200, ..., 1500), and ``"start:stop:count:log"`` (geometric spacing).
    A list or tuple of numbers is accepted as it is.

    Returns
    -------
    tuple of float
        Finite values in increasing order. Repeated values, a decreasing list
        or range (``stop < start``) and more than :data:`MAX_GRID_POINTS` values
        are errors.
    """
    if isinstance(text, (list, tuple)):
        values = [parse_number(field, v) for v in text]
    elif isinstance(text, (int, float)) and not isinstance(text, bool):
        values = [float(text)]
    elif isinstance(text, str) and ":" in text:
        parts = [p.strip() for p in text.split(":")]
        log = len(parts) == 4 and parts[3].lower() == "log"
        if len(parts) not in (3, 4) or (len(parts) == 4 and not log):
            raise InputError(field, text, "expected start:stop:count or start:stop:count:log")
        start, stop = parse_number(field, parts[0]), parse_number(field, parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            raise InputError(field, text, "count must be an integer") from None
        if count < 1 or (count == 1 and start != stop):
            raise InputError(field, text, "count must be >= 2 (or 1 with start == stop)")
        if count > MAX_GRID_POINTS:
            raise InputError(field, text, f"count must be <= {MAX_GRID_POINTS}")
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise InputError(field, text, "start and stop must be finite")
        if stop < start:
            raise InputError(field, text, "stop must not be below start (grids run upwards)")
        if log:
            if start <= 0 or stop <= 0:
                raise InputError(field, text, "a log grid needs start, stop > 0")
            values = np.geomspace(start, stop, count).tolist()
        else:
            values = np.linspace(start, stop, count).tolist()
    elif isinstance(text, str):
        items = [p.strip() for p in text.split(",")]
        if not all(items):
            raise InputError(field, text, "empty item in list")
        values = [parse_number(field, v) for v in items]
    else:
        raise InputError(field, text, "expected a number, a list or start:stop:count")
    if not values:
        raise InputError(field, text, "no values")
    if len(values) > MAX_GRID_POINTS:
        raise InputError(field, f"{len(values)} values", f"must be at most {MAX_GRID_POINTS}")
    for v in values:
        if not math.isfinite(v):
            raise InputError(field, v, "must be finite")
    if len(set(values)) != len(values):
        raise InputError(field, text, "repeated values")
    if any(b < a for a, b in zip(values, values[1:])):
        raise InputError(field, text, "values must be given in increasing order")
    return tuple(float(v) for v in values)


# ----------------------------------------------------------------------------- the fixed tables

def _plant_keys():
    keys = []
    for f in PlantParameters.describe():
        keys.append(Key(f["name"], "number", f["doc"], f["unit"], f["default"], f["low"], f["high"],
                        f["low_inclusive"]))
    return tuple(keys)


#: The range of every bandwidth key (and of the analysis frequency) [rad/s].
BANDWIDTH_RANGE = dict(unit="rad/s", low=MIN_BANDWIDTH, high=MAX_BANDWIDTH, low_inclusive=True)
_PATTERNS = ("paper", "equal", "butterworth")

DESIGN = Table("design", "The design's name, its controller, and Python files that register controllers.", (
    Key("name", "string", "short name of the design (letters, digits, '-', '_'); the report goes to "
        "reports/NAME", default=None, default_doc="the design file's name without .toml; 'paper' for the "
        "paper's design"),
    Key("controller", "string", "the controller being designed: the one the requirements, the export and "
        "the summary are about (a registered name)", default="cfo"),
    Key("extends", "string", "\"paper\": the file starts from the paper's design on purpose, so that the "
        "[plant] keys it leaves out take Table 1's values without a plant_default_used warning (a file without "
        "[plant] and without this is refused)", default=None,
        default_doc="none: the file describes its own actuator"),
    Key("plugins", "names", "Python files (relative to the design file) that register controllers with "
        "ehss_design.design.registry.register; they run only when allowed (--allow-plugins or "
        "EHSS_DESIGN_ALLOW_PLUGINS=1), after the rest of the file is checked",
        default=None, default_doc="none"),
), owner="design")

PLANT = Table("plant", "Physical parameters of the actuator (the paper's Table 1 by default), SI units.",
              _plant_keys(), owner="model")

TRUE_PLANT = Table("true_plant", "The plant the loop is verified on (simulations, linearised and sampled "
                   "analyses) where it differs from [plant], which the controllers are designed on and know: e.g. "
                   "a corner of [uncertainty], m = 600.0. ehss-design tune writes one design file per corner this "
                   "way.", (), open_keys=Key("parameter", "number", "true value of a [plant] parameter (SI; its "
                                              "range is [plant]'s)"),
                   open_names=tuple(f["name"] for f in PlantParameters.describe()), owner="design")

OBSERVER = Table("observer", "The observers (CFO of eq 9 and linear ESO): poles on a pattern scaled by a "
                 "bandwidth (Remark 1).", (
    Key("bandwidth", "number", "observer bandwidth omega_o", default=450.0, **BANDWIDTH_RANGE),
    Key("pattern", "choice", "pole pattern: paper (s+w)^2 (s+4w)^2 (eq 20), equal (s+w)^4, or Butterworth",
        default="paper", choices=_PATTERNS),
), owner="design.observers")

SCENARIO = Table("scenario", "Named scenarios [scenario.NAME]: reference position, load force and "
                 "parameter perturbation as expressions of t (or a trajectory), simulated by the report "
                 "for every controller.", (
    Key("case", "integer", "start from the paper's Case 1 or 2 and override some of its expressions",
        default=None, low=1, high=2, low_inclusive=True, default_doc="none"),
    Key("x_d", "expression", "reference position x_d(t), four times differentiable", "m", default=None,
        default_doc="the case's, or 0 with a trajectory"),
    Key("trajectory", "table", "a reference from the trajectory generator instead of x_d: "
        "{kind = \"point_to_point\", start, end, max_velocity, max_acceleration, max_jerk}, "
        "{kind = \"smooth_step\", amplitude, duration, t0} or {kind = \"ramp\", slope, blend, t0}",
        default=None, default_doc="none"),
    Key("f_d", "expression", "load force f_d(t) (eq 1), once differentiable", "N", default=None,
        default_doc="the case's, or 0"),
    Key("perturbation", "expression", "relative perturbation delta(t) of R1 and R2 (Section 4)", "",
        default=None, default_doc="the case's, or 0.1 sin(pi t) as in Section 4"),
    Key("duration", "number", "simulated time of this scenario", "s", default=None, low=0.0, high=1e6,
        default_doc="[simulation] duration"),
), named=True, owner="model.scenarios")

SIMULATION = Table("simulation", "Numerical options of the nonlinear simulations (compiled RK4 engine).", (
    Key("duration", "number", "simulated time", "s", 10.0, 0.0, 1e6),
    Key("step", "number", "RK4 step h", "s", 1e-4, 0.0, 1.0),
    Key("output_period", "number", "sampling period T_s of the stored signals and the metrics (a multiple "
        "of step)", "s", 1e-4, 0.0, 1.0),
    Key("u_max", "number", "valve command limit |u| <= u_max (inf: none)", "V", math.inf, 0.0, math.inf),
    Key("noise_std", "numbers", "standard deviations of Gaussian measurement noise on x1, x2, x3",
        "m, m/s, m/s^2", (0.0, 0.0, 0.0), 0.0, 1e6, True, length=3),
    Key("seed", "integer", "seed of the measurement noise", "", 0, 0, 2**63 - 1, True),
    Key("sample_period", "number", "controller sampling period with zero-order hold (0: continuous)", "s",
        0.0, 0.0, 1.0, True),
    Key("discretization", "choice", "discretisation of the sampled controller: euler (forward Euler, tracks "
        "best), foh (measurements linear between samples), tustin (trapezoidal with the current sample) or "
        "zoh (measurements held)", default="euler", choices=("euler", "foh", "tustin", "zoh")),
), owner="simulation")

ANALYSIS = Table("analysis", "Options and thresholds of the toolkit's own design checks.", (
    Key("frequency", "number", "frequency of the error gain and phase lag of the estimate",
        default=math.pi, **BANDWIDTH_RANGE),
    Key("load", "number", "constant load force f_d0 of the linearisation", "N", 0.0, -1e12, 1e12, True),
    Key("bandwidth_sweep", "boolean", "draw the error-tracking figures over the observer bandwidth",
        default=True),
    Key("sampling_period", "number", "controller sampling period the design must support", "s", 1e-4,
        MIN_SAMPLE_PERIOD, 1.0, True),
    Key("min_phase_margin_deg", "number", "required phase margin (continuous and sampled)", "deg", 30.0,
        0.0, 180.0),
    Key("max_sensitivity_peak", "number", "largest acceptable sensitivity peak Ms", "", 2.0, 1.0, 1e6, True),
    Key("computation_delay", "integer", "whole samples between reading the measurements and applying the "
        "command they give (1: read-compute-write, the command goes out at the next sample; 0: at once)",
        "samples", 1, 0, 10, True),
), owner="analysis")

REQUIREMENTS = Table("requirements", "The user's requirements, checked first in the report's summary "
                     "(pass or fail with the measured value); `ehss-design report` exits 1 when one "
                     "fails. Every key is optional; a missing key is not checked.", (
    Key("phase_margin_deg", "number", "smallest phase margin of the loop broken at the valve input", "deg",
        None, 0.0, 180.0, default_doc="not checked"),
    Key("disk_margin_deg", "number", "smallest disk phase margin", "deg", None, 0.0, 90.0,
        default_doc="not checked"),
    Key("sensitivity_peak", "number", "largest sensitivity peak Ms", "", None, 1.0, 1e6, True,
        default_doc="not checked"),
    Key("max_tracking_error", "number_or_table", "largest |x1 - x_d| in a scenario (one number for all, or "
        "a table by scenario name)", "m", None, 0.0, 100.0, default_doc="not checked"),
    Key("max_command", "number_or_table", "largest |u| in a scenario (one number, or a table by scenario "
        "name)", "V", None, 0.0, 1e9, default_doc="not checked"),
    Key("sampling_period", "number", "the controller must stay stable, with the required phase margin, "
        "when sampled at this period", "s", None, MIN_SAMPLE_PERIOD, 1.0, True, default_doc="not checked"),
    Key("noise_gain", "number", "largest H-infinity gain from position-sensor noise to the valve command",
        "V/m", None, 0.0, 1e30, default_doc="not checked"),
), owner="presentation.report")

SWEEP = Table("sweep", "A bandwidth/gain sweep with Monte Carlo draws (`ehss-design sweep --design FILE`).", (
    Key("controllers", "names", "controllers to sweep (names, or \"all\")", default=None,
        default_doc="[design] controller"),
    Key("bandwidth", "grid", "observer bandwidths omega_o", default=None, **BANDWIDTH_RANGE,
        default_doc="[observer] bandwidth"),
    Key("gains", "table", "grids of controller-table keys, e.g. {k1 = \"30:70:5\"} or "
        "{\"ladrc.bandwidth\" = [30, 60]}", default=None, default_doc="none"),
    Key("scenario", "string", "the [scenario.NAME] (or case1, case2) every run simulates", default=None,
        default_doc="case2 for the paper's design, else the design's first scenario"),
    Key("duration", "number", "simulated time of each run", "s", None, 0.0, 1e6,
        default_doc="[simulation] duration"),
    Key("chunk_size", "integer", "runs per task sent to a worker", "", 100, 1, 1_000_000, True),
    Key("margins", "boolean", "compute the linearised margins once per grid point", default=True),
), owner="studies.sweep")

TUNE = Table("tune", "What `ehss-design tune` chooses and how: the controller's free design parameters "
             "(its tunables: bandwidths, ratios), the objective among the designs that meet every "
             "[requirements] entry at every corner of [uncertainty], and the search's bounds.", (
    Key("objective", "choice", "tracking_bandwidth: the largest tracking bandwidth; scenario_error: the smallest "
        "largest |x1 - x_d| of the scenarios (relative to its requirement); noise_gain: the smallest noise gain "
        "to u", default=None, default_doc="tracking_bandwidth",
        choices=("tracking_bandwidth", "scenario_error", "noise_gain")),
    Key("parameters", "names", "the tunables chosen (design-file keys, e.g. [\"observer.bandwidth\", "
        "\"bsmc.bandwidth\"]); the others keep the design's values", default=None,
        default_doc="every tunable of the controller"),
    Key("bounds", "table", "search range per tunable, {\"bsmc.bandwidth\" = [10, 200]} (within the tunable's "
        "declared range)", default=None, default_doc="each tunable's declared range"),
    Key("tolerance", "number", "relative resolution of the search (the tuned values lie on a log grid of this "
        "step)", "", None, 1e-4, 0.5, True, default_doc="0.01"),
    Key("worst_case", "boolean", "after the corners, search inside the uncertainty box for the worst margin "
        "and the worst scenario error", default=None, default_doc="true"),
    Key("monte_carlo_draws", "integer", "plants drawn from [uncertainty] to confirm the tuned design "
        "(0: none)", "", None, 0, 100_000, True, default_doc="16"),
    Key("max_rounds", "integer", "rounds of search -> check at every corner -> add the worst corner", "", None,
        1, 20, True, default_doc="4"),
    Key("record", "string", "the JSON result of the tune run that chose this design (written by tune, "
        "relative to the design file); the report's 'How the gains were chosen' section reads it",
        default=None, default_doc="none"),
), owner="studies.tune")

#: The defaults of ``[tune]`` (its keys are left out of a design that does not set them).
TUNE_DEFAULTS = {"objective": "tracking_bandwidth", "parameters": None, "bounds": None, "tolerance": 0.01,
                 "worst_case": True, "monte_carlo_draws": 16, "max_rounds": 4, "record": None}

UNCERTAINTY = Table("uncertainty", "Monte Carlo distributions of plant parameters, e.g. m = \"uniform:20%\", "
                    "beta_e = \"normal:10%\", or {distribution = \"normal\", sd = 3.5e7}.", (
    Key("seed", "integer", "root seed of numpy.random.SeedSequence", "", 0, 0, 2**63 - 1, True),
    Key("draws", "integer", "plants drawn per grid point", "", None, 0, 1_000_000, True,
        default_doc="100 with distributions, else 0"),
), open_keys=Key("parameter", "distribution", "distribution of a plant parameter: uniform:P% (+-P %), "
                 "normal:P% or normal:SD (SI)"),
    open_names=tuple(f.name for f in dataclasses.fields(PlantParameters)), owner="model.uncertainty")

EXPORT = Table("export", "The designed controller exported for hardware (`ehss-design export`).", (
    Key("controller", "string", "registered controller to export", default=None,
        default_doc="[design] controller"),
    Key("sample_period", "number", "sampling period Ts", "s", 1e-4, MIN_SAMPLE_PERIOD, 1.0, True),
    Key("method", "choice", "discretisation: euler (forward Euler, tracks best), foh (measurements linear "
        "between samples), tustin (trapezoidal with the current sample) or zoh (measurements held)",
        default="euler", choices=("euler", "foh", "tustin", "zoh")),
    Key("language", "choice", "generated code: c (C99 header and source) or python", default="c",
        choices=("c", "python")),
    Key("precision", "choice", "floating-point type of the generated C", default="double",
        choices=("double", "float")),
    Key("u_max", "number", "valve command limit of the exported controller (inf: the [simulation] u_max the "
        "design's simulations use)", "V", math.inf, 0.0, math.inf),
), owner="export")

#: The tables that are not a controller's, in the order the reference lists them.
FIXED_TABLES = (DESIGN, PLANT, TRUE_PLANT, OBSERVER, SCENARIO, SIMULATION, ANALYSIS, REQUIREMENTS, TUNE, SWEEP, UNCERTAINTY, EXPORT)


# ----------------------------------------------------------------------------- files

#: The largest design file read [bytes] (the commented paper design is about 10 kB).
MAX_DESIGN_FILE_BYTES = 1 << 20


def _read_regular_file(path: Path, field: str, limit: int) -> bytes:
    """The bytes of ``path`` when it is a regular file of at most ``limit`` bytes (else an InputError).

    Opened without blocking, so a FIFO (``mkfifo``) is refused at once instead of
    waiting for a writer; a device (``/dev/zero``, ``/dev/stdin``) or a directory
    is refused before anything is read, and at most ``limit + 1`` bytes are read.
    """
    import stat

    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(field, str(path), "does not exist") from None
    except IsADirectoryError:
        raise InputError(field, str(path), "is a directory, not a file") from None
    except OSError as exc:
        raise InputError(field, str(path), f"cannot be read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputError(field, str(path), "is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            kind = "a FIFO" if stat.S_ISFIFO(info.st_mode) else "a device" if stat.S_ISCHR(info.st_mode) or \
                stat.S_ISBLK(info.st_mode) else "a socket" if stat.S_ISSOCK(info.st_mode) else "not a regular file"
            raise InputError(field, str(path), f"is {kind}; a design file must be a regular file")
        if info.st_size > limit:
            raise InputError(field, str(path), f"is {info.st_size} bytes; a design file may have at most {limit} "
                                               "(MAX_DESIGN_FILE_BYTES)")
        with os.fdopen(os.dup(fd), "rb") as handle:
            raw = handle.read(limit + 1)
    except OSError as exc:
        raise InputError(field, str(path), f"cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(raw) > limit:
        raise InputError(field, str(path), f"is larger than {limit} bytes (MAX_DESIGN_FILE_BYTES)")
    return raw


def read_toml(path, field: str = "design file") -> dict:
    """Parse a TOML file strictly: a regular UTF-8 file of at most :data:`MAX_DESIGN_FILE_BYTES`; else an InputError."""
    path = Path(path)
    raw = _read_regular_file(path, field, MAX_DESIGN_FILE_BYTES)
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(field, str(path), "is UTF-16 text; TOML files must be UTF-8")
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(field, str(path), f"is not UTF-8 text (byte {exc.start}); TOML files must be UTF-8") from None
    if "\x00" in text:
        raise InputError(field, str(path), "contains NUL bytes; not a TOML text file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(field, str(path), f"malformed TOML ({exc})") from None
    except RecursionError:
        raise InputError(field, str(path), "malformed TOML (nested too deeply)") from None


def toml_text(data: dict) -> str:
    """``data`` as TOML text (tomli-w); ``None`` values are left out, tuples become arrays.

    tomli-w quotes every key that needs it (``"ladrc.bandwidth" = [30, 60]``) and
    writes ``inf`` (e.g. ``u_max``, no limit) as TOML's ``inf``. A NaN is refused
    (an :class:`InputError` naming the key): :func:`read_toml`'s loader refuses
    it in every table, so a file holding one could not be read back.
    """
    import tomli_w

    def clean(value, where):
        if isinstance(value, dict):
            return {str(k): clean(v, f"{where}.{k}" if where else str(k)) for k, v in value.items()
                    if v is not None}
        if isinstance(value, (list, tuple)):
            return [clean(v, f"{where}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and math.isnan(value):
            raise InputError(where, value, "is not a number (NaN); a design file cannot hold it")
        return value

    return tomli_w.dumps(clean(data, ""))


def write_toml(path, data: dict) -> None:
    """Write ``data`` as TOML, atomically."""
    atomic_write_text(path, toml_text(data))


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same directory and ``os.replace``."""
    atomic_write_bytes(path, text.encode("utf-8"))


def _temporary_copy(path: Path, data: bytes) -> str:
    """``data`` in a new temporary file beside ``path`` (ordinary permissions); its name."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())   # mkstemp's 0600 is for the temporary name only
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return tmp


def _named(exc: OSError, path: Path) -> OSError:
    """``exc`` about ``path`` (the file the user asked for), not about a temporary file beside it."""
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a reader sees the old file or the new one, never a part)."""
    atomic_write_files({path: data})


def atomic_write_files(files: dict) -> None:
    """Write several files as one unit: afterwards all are new, or (on any failure) all are as before.

    Every file is first written in full to a temporary file beside it; only
    then are they renamed into place. When a rename fails, the files already
    replaced are put back from hard links (copies where links are not possible)
    of their previous contents, and files that did not exist are removed. An
    ``OSError`` names the file the caller asked for, never a temporary one.

    Parameters
    ----------
    files : dict
        Path -> ``bytes`` (or ``str``, written as UTF-8).
    """
    items = [(Path(path), data.encode("utf-8") if isinstance(data, str) else data) for path, data in files.items()]
    staged, backups, replaced = [], {}, []
    current = None
    try:
        for path, data in items:
            current = path
            path.parent.mkdir(parents=True, exist_ok=True)
            staged.append((path, _temporary_copy(path, data)))
        for path, tmp in staged:
            current = path
            if len(staged) > 1 and (path.exists() or path.is_symlink()):
                backup = f"{tmp}.previous"
                try:
                    os.link(path, backup, follow_symlinks=False)
                except OSError:
                    shutil.copy2(path, backup, follow_symlinks=False)
                backups[path] = backup
        for path, tmp in staged:
            current = path
            os.replace(tmp, path)
            replaced.append(path)
    except BaseException as exc:
        for path in reversed(replaced):             # undo: the previous contents, or no file as before
            try:
                if path in backups:
                    os.replace(backups.pop(path), path)
                else:
                    os.unlink(path)
            except OSError:
                pass
        if isinstance(exc, OSError) and current is not None:
            raise _named(exc, current) from None
        raise
    finally:
        for _, tmp in staged:
            for leftover in (tmp, f"{tmp}.previous"):
                if os.path.lexists(leftover):
                    os.unlink(leftover)


def name_limits(path: Path) -> tuple:
    """``(longest name, longest path)`` in bytes on the file system of ``path`` (POSIX 255 and 4096 by default)."""
    probe = path
    while probe.parent != probe:
        try:
            if probe.exists():
                break
        except OSError:            # the name itself is too long to ask about
            pass
        probe = probe.parent
    limits = []
    for key, default in (("PC_NAME_MAX", 255), ("PC_PATH_MAX", 4096)):
        try:
            limits.append(int(os.pathconf(probe, key)) or default)
        except (OSError, ValueError, AttributeError):
            limits.append(default)
    return tuple(limits)


#: Room kept in a name for the toolkit's temporary names beside it (``.NAME.building-<16 hex>``) [bytes].
TEMPORARY_NAME_ROOM = 32


def _check_length(field: str, shown: str, path: Path) -> None:
    """Refuse a path the file system cannot hold (a name or the whole path too long), naming ``field``."""
    name_max, path_max = name_limits(path)
    for number, part in enumerate(path.parts, 1):
        size = len(os.fsencode(part))
        room = TEMPORARY_NAME_ROOM if number == len(path.parts) else 0   # temporary names go beside the last
        if size > name_max:
            raise InputError(field, shown, f"has a name of {size} bytes; the file system allows {name_max}")
        if size + room > name_max:
            raise InputError(field, shown, f"has a name of {size} bytes; at most {name_max - TEMPORARY_NAME_ROOM} "
                                           f"(the file system allows {name_max}, and the toolkit's temporary files "
                                           "add to the name)")
    size = len(os.fsencode(str(path)))
    if size + 2 * TEMPORARY_NAME_ROOM > path_max:
        raise InputError(field, shown, f"is {size} bytes long; at most {path_max - 2 * TEMPORARY_NAME_ROOM}")


def check_output(path, field: str, kind: str = "directory") -> Path:
    """Check, before any work, that ``path`` can be written as a ``kind`` (``"directory"`` or ``"file"``).

    Refuses (with an :class:`InputError` naming ``field``): an empty path, a
    directory path that is an existing file, a file path that is an existing
    directory, a path below an existing file, and a location whose nearest
    existing directory does not let this process create a file there. The last
    is tested by creating and removing a temporary file, so it holds for root
    and for read-only or special file systems (``/proc``) as well; nothing else
    is created.

    Returns
    -------
    pathlib.Path
        The absolute path (it may not exist yet).
    """
    if path is None or not str(path).strip():
        raise InputError(field, "" if path is None else str(path), "must be a path")
    shown = str(path)
    path = Path(path).expanduser().absolute()
    _check_length(field, shown, path)
    if kind == "directory" and path.exists() and not path.is_dir():
        raise InputError(field, shown, "is a file, not a directory")
    if kind == "file" and path.is_dir():
        raise InputError(field, shown, "is a directory, not a file")
    probe = path if kind == "directory" else path.parent
    while not probe.exists() and not probe.is_symlink() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(field, shown, f"lies below {probe}, which is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(field, shown, f"is not writable ({probe} does not allow creating files)")
    try:
        fd, name = tempfile.mkstemp(dir=probe, prefix=".ehss-write-check-")
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise InputError(field, shown, f"is not writable ({probe}: {exc.strerror or exc})") from None
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
