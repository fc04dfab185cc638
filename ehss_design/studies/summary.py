"""The results of a sweep: per-run rows, and statistics per controller and point.

A *row* is one run, as a JSON-native dict (numbers, booleans, strings, ``None``
for "not applicable"; never NaN):

``index``, ``key`` (``"controller:point:draw"``), ``controller``, ``point``,
``draw``, ``grid`` (axis -> value or ``None``), ``plant`` (the drawn values),
``status`` (one of :data:`STATUSES`), ``valid``, the :data:`METRICS` and
:data:`FLAGS` of a finished run, ``failure_time`` [s] of a diverged one,
``invalid_parameter`` of an invalid drawn plant, ``error_type`` and
``error_message`` of a run whose evaluation raised, and the point's
:data:`~ehss_design.studies.quantities.QUANTITIES` (with ``point_errors``, the
analyses that raised for the point).
"""

import dataclasses
import math

import numpy as np

from ehss_design.results import Result
from ehss_design.studies.quantities import QUANTITIES

__all__ = ["METRICS", "FLAGS", "STATUSES", "LOWER_IS_BETTER", "STATISTICS", "GroupSummary", "SweepResult",
           "summarize", "number"]

#: Per-run metrics of a finished run, in column order (units as in :mod:`ehss_design.simulation.metrics`).
METRICS = (
    "mae",             # eq (46) [m]
    "rmse_eq47",       # eq (47) as printed [m]
    "rmse",            # RMS tracking error [m]
    "itae_eq48",       # eq (48) as printed
    "itae",            # integral of t |e| dt [m s^2]
    "max_abs_error",   # max |e| [m]
    "estimation_rms",  # RMS of f_u - fhat_u [m/s^3] (None without an estimate)
    "estimation_max",  # max |f_u - fhat_u| [m/s^3] (None without an estimate)
    "control_rms",     # RMS of u [V]
    "control_peak",    # max |u| [V]
)
#: Validity flags of a run, after the metrics.
FLAGS = ("pressure_limit_reached", "saturated", "stroke_exceeded")
#: ``status`` of a row: finished, diverged (non-finite or absurd state), drawn plant invalid, evaluation raised.
STATUSES = ("ok", "diverged", "invalid_plant", "error")
#: Values whose largest is the worst case (the rest -- margins -- the smallest).
LOWER_IS_BETTER = frozenset(METRICS + QUANTITIES) - {"stability_margin", "phase_margin_deg", "linear_stable"}
#: The statistics of :attr:`GroupSummary.statistics`, per value.
STATISTICS = ("mean", "std", "min", "p5", "p50", "p95", "max", "worst")


def number(value) -> float:
    """A row value as a float: ``None`` and non-numbers -> NaN; ``"inf"`` strings parsed."""
    if value is None or isinstance(value, bool):
        return math.nan
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return math.nan
    return float(value)


@dataclasses.dataclass(frozen=True)
class GroupSummary(Result):
    """One controller at one point, over its Monte Carlo runs.

    Attributes
    ----------
    controller : str
    point : int
    grid : dict
    runs, ok, diverged, invalid_plants, errors : int
        Runs, and how many finished, diverged, had an invalid drawn plant, raised.
    fraction_unstable : float
        Diverged runs / runs.
    fraction_failed : float
        Runs that did not finish / runs.
    fraction_invalid : float
        Finished runs that left the physically valid range (``valid`` false) / runs.
    fraction_saturated : float
        Finished runs whose command saturated / runs.
    linear_stable : bool or None
        The point's linearised verdict (None when not computed).
    statistics : dict
        ``{value: {mean, std, min, p5, p50, p95, max, worst}}`` over the finished
        runs, for every metric and per-point quantity present; ``worst`` is the
        largest for errors and gains, the smallest for margins.
    """

    controller: str
    point: int
    grid: dict
    runs: int
    ok: int
    diverged: int
    invalid_plants: int
    errors: int
    fraction_unstable: float
    fraction_failed: float
    fraction_invalid: float
    fraction_saturated: float
    linear_stable: object
    statistics: dict

    @property
    def failed(self) -> int:
        """Runs that did not finish."""
        return self.runs - self.ok


def summarize(rows, values=None) -> list:
    """Statistics per (controller, point) over the runs, in order of first appearance.

    Parameters
    ----------
    rows : iterable of dict
    values : sequence of str, optional
        Values to summarise (default: :data:`METRICS` and the numeric per-point quantities).

    Returns
    -------
    list of GroupSummary
    """
    names = tuple(values) if values is not None else METRICS + tuple(q for q in QUANTITIES if q != "linear_stable")
    groups = {}
    for row in rows:
        groups.setdefault((row["controller"], row["point"]), []).append(row)
    out = []
    for (controller, point), members in groups.items():
        n = len(members)
        ok = [r for r in members if r["status"] == "ok"]
        stats = {}
        for name in names:
            data = np.array([number(r.get(name)) for r in ok], dtype=float)
            data = data[~np.isnan(data)]
            if not data.size:
                continue
            lo, hi = float(data.min()), float(data.max())
            with np.errstate(invalid="ignore", over="ignore"):   # infinite values give NaN statistics
                p5, p50, p95 = np.percentile(data, [5, 50, 95])
                mean, std = float(data.mean()), float(data.std())
            stats[name] = {"mean": mean, "std": std, "min": lo, "p5": float(p5), "p50": float(p50),
                           "p95": float(p95), "max": hi, "worst": hi if name in LOWER_IS_BETTER else lo}
        count = {s: sum(r["status"] == s for r in members) for s in ("diverged", "invalid_plant", "error")}
        verdicts = {r.get("linear_stable") for r in members} - {None}
        out.append(GroupSummary(
            controller, point, dict(members[0].get("grid", {})), n, len(ok), count["diverged"],
            count["invalid_plant"], count["error"], count["diverged"] / n, (n - len(ok)) / n,
            sum(r.get("valid") is False for r in ok) / n, sum(r.get("saturated") is True for r in ok) / n,
            None if not verdicts else all(verdicts), stats))
    return out


@dataclasses.dataclass(frozen=True)
class SweepResult(Result):
    """A sweep's runs and their summary (:func:`~ehss_design.studies.runner.run_sweep`, :func:`load_sweep`).

    Attributes
    ----------
    settings : dict
        :meth:`SweepSpec.settings` and the ``backend``.
    rows : list of dict
        One per finished run, sorted by ``index`` (see the module docstring).
    summary : list of GroupSummary
    complete : bool
        Every run of the spec has a row.
    total : int
        Runs of the spec.
    directory : str or None
    files : dict
        ``{kind: path}`` of the files written.
    elapsed_s : float
        Wall time of this call [s] (not of earlier, resumed parts).
    """

    settings: dict
    rows: list
    summary: list
    complete: bool
    total: int
    directory: object = None
    files: dict = dataclasses.field(default_factory=dict)
    elapsed_s: float = 0.0

    def to_dict(self) -> dict:
        """JSON-safe dictionary of the data fields, the rows under ``runs``."""
        out = super().to_dict()
        out["runs"] = out.pop("rows")
        return out

    def metric(self, name: str, controller: str, point: int = None) -> np.ndarray:
        """``name`` over the finished runs of ``controller`` (at ``point``), NaN where absent."""
        return np.array([number(r.get(name)) for r in self.rows
                         if r["controller"] == controller and r["status"] == "ok"
                         and (point is None or r["point"] == point)], dtype=float)

    def group(self, controller: str, point: int) -> GroupSummary:
        """The summary of ``controller`` at ``point``."""
        for g in self.summary:
            if g.controller == controller and g.point == point:
                return g
        raise KeyError((controller, point))
