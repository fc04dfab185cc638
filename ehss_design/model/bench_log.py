"""A bench log: the measured signals of a test on the actuator, read from CSV and checked.

A log is a CSV file with a header row naming its columns, one sample a row.
The columns (:data:`COLUMNS`) are ``t`` [s], the valve command ``u`` [V], the
piston position ``x_p`` [m], and optionally the velocity ``v`` [m/s], the load
pressure ``P_L`` [Pa], the chamber pressures ``P1`` and ``P2`` [Pa] and the
reference ``x_ref`` [m] the test followed. A header may give a column's unit
in brackets (``x_p [mm]``, ``P1 [bar]``): the units of :data:`UNITS` for the
column's quantity are converted to SI, any other unit is refused, and so is a
column of the wrong kind (``x_p [bar]``). Columns the toolkit does not use
are refused too (a typo would otherwise drop a signal silently).

Position is measured from the middle of the stroke (``x_p = 0`` at
mid-stroke), as in the model; the load pressure is ``P1 - P2`` for a
symmetric cylinder.
"""

import dataclasses
import io
import math
import os
import re
import stat

import numpy as np

from ehss_design.errors import InputError
from ehss_design.results import Result, attached

__all__ = ["BenchLog", "read_log", "write_log", "COLUMNS", "UNITS", "MAX_LOG_BYTES", "MIN_SAMPLES"]

#: Column name -> (SI unit, meaning, required).
COLUMNS = {
    "t": ("s", "time", True),
    "u": ("V", "valve command", True),
    "x_p": ("m", "piston position from mid-stroke", True),
    "v": ("m/s", "piston velocity", False),
    "P_L": ("Pa", "load pressure P1 - P2", False),
    "P1": ("Pa", "pressure of chamber 1 (the piston side)", False),
    "P2": ("Pa", "pressure of chamber 2 (the rod side)", False),
    "x_ref": ("m", "reference position the test followed", False),
}

#: Accepted units by SI unit: name -> factor to SI.
UNITS = {
    "s": {"s": 1.0, "ms": 1e-3},
    "V": {"V": 1.0, "mV": 1e-3},
    "m": {"m": 1.0, "mm": 1e-3, "um": 1e-6},
    "m/s": {"m/s": 1.0, "mm/s": 1e-3},
    "Pa": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5},
}

#: A log larger than this is refused before it is read [bytes] (1 h at 10 kHz of eight columns is about 400 MB).
MAX_LOG_BYTES = 512 * 2**20
#: Fewest samples a log must have.
MIN_SAMPLES = 50

_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


@dataclasses.dataclass(frozen=True)
class BenchLog(Result):
    """Measured signals of one bench test, SI units, checked.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], strictly increasing.
    signals : dict
        ``{name: array}`` for every column of the log but ``t`` (``u``,
        ``x_p`` and the optional ones), each the length of ``t``.
    source : str
        Where the log came from (quoted in messages).
    """

    t: np.ndarray = attached()
    signals: dict = attached()
    source: str = "log"

    def __post_init__(self):
        t = np.array(self.t, dtype=float)
        t.setflags(write=False)
        object.__setattr__(self, "t", t)
        frozen = {}
        for name, values in self.signals.items():
            values = np.array(values, dtype=float)
            values.setflags(write=False)
            frozen[name] = values
        object.__setattr__(self, "signals", frozen)
        _check(self)

    @property
    def names(self) -> tuple:
        """The logged signals, in :data:`COLUMNS` order (``t`` left out)."""
        return tuple(n for n in COLUMNS if n in self.signals)

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def sample_period(self) -> float:
        """The median sample period [s]."""
        return float(np.median(np.diff(self.t)))

    def __getitem__(self, name):
        if name == "t":
            return self.t
        try:
            return self.signals[name]
        except KeyError:
            raise InputError("signal", name, f"not in the log (logged: {', '.join(self.names)})") from None

    def noise_level(self, name: str) -> float:
        """An estimate of the white measurement noise of signal ``name`` (its standard deviation).

        From the second differences, whose variance is ``6 sigma^2`` for white
        noise on a signal that is smooth at the sampling rate.
        """
        d2 = np.diff(self[name], 2)
        return float(np.std(d2) / math.sqrt(6.0)) if d2.size else 0.0

    def to_dict(self) -> dict:
        return {"source": self.source, "samples": int(self.t.size), "duration_s": self.duration,
                "sample_period_s": self.sample_period, "signals": list(self.names)}

    def with_signals(self, **signals) -> "BenchLog":
        """A copy with signals replaced or added (checked again)."""
        return BenchLog(self.t, dict(self.signals, **signals), self.source)


def _check(log: BenchLog) -> None:
    where = log.source
    t = log.t
    for name in ("u", "x_p"):
        if name not in log.signals:
            raise InputError(f"{where}: columns", ", ".join(["t", *log.signals]),
                             f"missing column '{name}' ({COLUMNS[name][1]}, {COLUMNS[name][0]})")
    if t.ndim != 1 or t.size < MIN_SAMPLES:
        raise InputError(f"{where}: t", int(t.size), f"a log needs at least {MIN_SAMPLES} samples")
    for name, values in (("t", t), *log.signals.items()):
        if name not in COLUMNS:
            raise InputError(f"{where}: column", name, f"unknown column (known: {', '.join(COLUMNS)})")
        if values.shape != t.shape:
            raise InputError(f"{where}: {name}", int(values.size), f"has {values.size} samples where t has {t.size}")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(f"{where}: {name}", float(values[bad[0]]),
                             f"not a finite number at sample {bad[0]} (t row {bad[0] + 1}); "
                             f"{bad.size} such samples: fill or cut the gap")
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0.0)
    if back.size:
        i = int(back[0])
        raise InputError(f"{where}: t", float(t[i + 1]),
                         f"time must increase: sample {i + 1} is at {t[i + 1]:g} s after {t[i]:g} s")


def _parse_header(cells, where) -> list:
    names = []
    factors = []
    for cell in cells:
        match = _HEADER.match(cell)
        if not match:
            raise InputError(f"{where}: header", cell, "expected a column name, optionally with [unit]")
        name, unit = match.group(1), match.group(2)
        if name not in COLUMNS:
            raise InputError(f"{where}: column", name, f"unknown column (known: {', '.join(COLUMNS)})")
        if name in names:
            raise InputError(f"{where}: column", name, "given twice")
        si = COLUMNS[name][0]
        accepted = UNITS[si]
        if unit is None or unit == "":
            factor = 1.0
        elif unit in accepted:
            factor = accepted[unit]
        else:
            raise InputError(f"{where}: {name}", unit,
                             f"unit must be one of {', '.join(accepted)} ({COLUMNS[name][1]} is in {si})")
        names.append(name)
        factors.append(factor)
    return names, factors


def read_log(path) -> BenchLog:
    """Read and check a bench log (CSV with a header row; see the module docstring).

    Refused with an :class:`InputError` naming the file and the column: a file
    that is not a regular file or larger than :data:`MAX_LOG_BYTES`, a missing
    ``t``, ``u`` or ``x_p`` column, an unknown column or unit, a cell that is
    not a number (a gap), time that does not increase, fewer than
    :data:`MIN_SAMPLES` rows.
    """
    where = str(path)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise InputError("--data", where, f"cannot read the log ({exc.strerror or exc})") from None
    if not stat.S_ISREG(info.st_mode):
        raise InputError("--data", where, "must be a regular file")
    if info.st_size > MAX_LOG_BYTES:
        raise InputError("--data", where, f"is {info.st_size} bytes; a log may have at most {MAX_LOG_BYTES}")
    try:
        with open(path, "rb") as handle:
            text = handle.read().decode("utf-8-sig")
    except OSError as exc:
        raise InputError("--data", where, f"cannot read the log ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError("--data", where, "is not UTF-8 text") from None
    lines = [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise InputError("--data", where, "is empty")
    delimiter = "," if "," in lines[0] else None
    cells = [c for c in (lines[0].split(delimiter) if delimiter else lines[0].split())]
    names, factors = _parse_header(cells, where)
    if "t" not in names:
        raise InputError(where, "t", "missing column 't' (time, s)")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        parts = line.split(delimiter) if delimiter else line.split()
        if len(parts) != len(names):
            raise InputError(f"{where}: row {number}", line[:60], f"has {len(parts)} cells, the header {len(names)}")
        row = []
        for name, cell in zip(names, parts):
            cell = cell.strip()
            try:
                row.append(float(cell) if cell else math.nan)
            except ValueError:
                raise InputError(f"{where}: {name}", cell, f"not a number (row {number})") from None
        rows.append(row)
    data = np.array(rows, dtype=float).reshape(-1, len(names)) * np.array(factors)
    columns = dict(zip(names, data.T))
    t = columns.pop("t")
    return BenchLog(t, columns, where)


def write_log(path, t, signals: dict, header: str = "") -> None:
    """Write a log (or an experiment plan) as CSV in SI units, atomically: ``t`` first, then ``signals``.

    ``header`` lines are written as ``#`` comments above the column names.
    """
    from ehss_design.model.schema import atomic_write_text

    names = ["t", *signals]
    for name in names:
        if name not in COLUMNS:
            raise InputError("column", name, f"unknown column (known: {', '.join(COLUMNS)})")
    data = np.column_stack([np.asarray(t, dtype=float), *(np.asarray(signals[n], dtype=float) for n in signals)])
    out = io.StringIO()
    for line in header.splitlines():
        out.write(f"# {line}\n")
    out.write(",".join(f"{n} [{COLUMNS[n][0]}]" for n in names) + "\n")
    np.savetxt(out, data, delimiter=",", fmt="%.17g")
    atomic_write_text(path, out.getvalue())
