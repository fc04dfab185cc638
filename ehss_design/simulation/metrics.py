"""Performance indices: eqs (46)-(48) as printed, the standard definitions, and Table 2.

The tracking error is ``e1(i) = x1(t_i) - x_d(t_i)`` sampled at ``t_i = i T_s``,
``i = 1..N`` (Section 4: ``T_s = 1e-4 s`` over 10 s, ``N = 1e5``).

What the printed indices measure
--------------------------------
* Eq (46) ``E_MAE = (1/N) sum |e1(i)|`` is the mean absolute error [m].
* Eq (47), called "root mean square error", is
  ``sqrt((1/N) sum (|e1(i)| - E_MAE)^2)``: the (population) *standard deviation
  of |e1|*, not an RMS. It is zero for a constant error of any size.
  ``E_RMSE^2 = RMS^2 - E_MAE^2``, so it is always <= the RMS error
  (:attr:`TrackingMetrics.rmse`).
* Eq (48) ``E_ITAE = sum i T_s |e1(i)| = sum t_i |e1(i)|`` is a plain sum of
  time-weighted errors, in **m s** (the paper labels it m). It equals
  ``(1/T_s)`` times the rectangle-rule value of the integral
  ``int_0^T t |e1| dt`` [m s^2], so it scales with the number of samples: halving
  ``T_s`` doubles it. The standard ITAE is that integral
  (:attr:`TrackingMetrics.itae`, trapezoidal rule on the samples); the two are
  related by ``itae_eq48 ~= itae / T_s``.
"""

import dataclasses
import math

import numpy as np

from ehss_design.errors import InputError
from ehss_design.results import Result

__all__ = [
    "TrackingMetrics",
    "EstimationMetrics",
    "ControlMetrics",
    "tracking_metrics",
    "estimation_metrics",
    "control_metrics",
    "improvement",
    "Table2Row",
    "Table2",
    "table2",
    "METRIC_KEYS",
]

#: JSON keys of the tracking metrics, in table order.
METRIC_KEYS = ("mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error")


def _samples(times, values, name):
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    if times.ndim != 1 or values.shape != times.shape or times.size < 2:
        raise InputError(name, values.shape, f"must be a 1-D array matching times {times.shape} (>= 2 samples)")
    if not np.all(np.isfinite(values)):
        raise InputError(name, "non-finite", "samples must be finite")
    return times, values


@dataclasses.dataclass(frozen=True)
class TrackingMetrics(Result):
    """Tracking-error indices of one run.

    Attributes
    ----------
    mae : float
        Eq (46), mean of ``|e1(i)|``, i = 1..N [m].
    rmse_eq47 : float
        Eq (47) as printed: standard deviation of ``|e1(i)|`` [m].
    rmse : float
        Root mean square of ``e1(i)`` [m] (the standard RMSE).
    itae_eq48 : float
        Eq (48) as printed: ``sum_i i T_s |e1(i)|`` [m s].
    itae : float
        ``int_0^T t |e1(t)| dt`` by the trapezoidal rule on the samples [m s^2].
    max_abs_error : float
        ``max_i |e1(i)|`` [m].
    samples : int
        ``N``.
    sample_period : float
        ``T_s`` [s].
    """

    mae: float
    rmse_eq47: float
    rmse: float
    itae_eq48: float
    itae: float
    max_abs_error: float
    samples: int
    sample_period: float

    def units(self) -> dict:
        return {"mae": "m", "rmse_eq47": "m", "rmse": "m", "itae_eq48": "m s", "itae": "m s^2",
                "max_abs_error": "m"}


def tracking_metrics(times, error) -> TrackingMetrics:
    """Eqs (46)-(48) and the standard indices of the error ``e1`` sampled at ``times``.

    Parameters
    ----------
    times : array_like, shape (N + 1,)
        Uniform sample times ``t_0 = 0, t_1 = T_s, ..., t_N`` [s].
    error : array_like, shape (N + 1,)
        ``e1(t_i) = x1 - x_d`` [m]; the sums of eqs (46)-(48) run over i = 1..N
        (the sample at ``t_0`` enters only the trapezoidal ITAE, with weight 0).

    Examples
    --------
    A constant error: eq (47) is zero while the RMS equals the error.

    >>> m = tracking_metrics([0.0, 0.5, 1.0], [2.0, 2.0, 2.0])
    >>> m.mae, m.rmse_eq47, m.rmse, m.itae_eq48
    (2.0, 0.0, 2.0, 3.0)
    """
    times, error = _samples(times, error, "error")
    steps = np.diff(times)
    ts = float(steps.mean())
    if not np.allclose(steps, ts, rtol=1e-9, atol=0):
        raise InputError("times", "non-uniform", "samples must be uniformly spaced")
    a = np.abs(error[1:])
    mae = float(a.mean())
    weighted = times * np.abs(error)
    return TrackingMetrics(
        mae=mae,
        rmse_eq47=float(np.sqrt(np.mean((a - mae) ** 2))),
        rmse=float(np.sqrt(np.mean(error[1:] ** 2))),
        itae_eq48=float(np.sum(times[1:] * a)),
        itae=float(np.sum(0.5 * steps * (weighted[1:] + weighted[:-1]))),
        max_abs_error=float(a.max()),
        samples=int(a.size),
        sample_period=ts,
    )


@dataclasses.dataclass(frozen=True)
class EstimationMetrics(Result):
    """Disturbance-estimation error ``f_u - fhat_u`` of one run (i = 1..N) [m/s^3].

    Attributes
    ----------
    rms_error, max_abs_error : float
        RMS and maximum of ``f_u - fhat_u``.
    rms_disturbance : float
        RMS of the true ``f_u`` (scale for the above).
    relative_rms_error : float
        ``rms_error / rms_disturbance`` [-].
    """

    rms_error: float
    max_abs_error: float
    rms_disturbance: float
    relative_rms_error: float


def estimation_metrics(times, true_disturbance, estimate) -> EstimationMetrics:
    """RMS and maximum of the estimation error of the lumped disturbance."""
    times, f_u = _samples(times, true_disturbance, "f_u")
    _, f_hat = _samples(times, estimate, "f_hat")
    err = (f_u - f_hat)[1:]
    rms_fu = float(np.sqrt(np.mean(f_u[1:] ** 2)))
    rms = float(np.sqrt(np.mean(err ** 2)))
    return EstimationMetrics(rms, float(np.abs(err).max()), rms_fu,
                             rms / rms_fu if rms_fu > 0 else math.inf)


@dataclasses.dataclass(frozen=True)
class ControlMetrics(Result):
    """Control effort of one run.

    Attributes
    ----------
    rms_u : float
        RMS of the applied command over i = 1..N [V].
    max_abs_u : float
        Peak ``|u|`` over the samples [V].
    energy : float
        ``int u^2 dt`` (trapezoidal) [V^2 s].
    total_variation : float
        ``sum |u(i) - u(i-1)|`` over the samples [V] (smoothness).
    """

    rms_u: float
    max_abs_u: float
    energy: float
    total_variation: float


def control_metrics(times, u) -> ControlMetrics:
    """Control effort of the command ``u`` sampled at ``times``."""
    times, u = _samples(times, u, "u")
    sq = u ** 2
    return ControlMetrics(
        rms_u=float(np.sqrt(np.mean(sq[1:]))),
        max_abs_u=float(np.abs(u).max()),
        energy=float(np.sum(0.5 * np.diff(times) * (sq[1:] + sq[:-1]))),
        total_variation=float(np.abs(np.diff(u)).sum()),
    )


def improvement(ours: float, baseline: float) -> float:
    """Improvement of ``ours`` over ``baseline`` in percent, ``100 (1 - ours / baseline)``."""
    if baseline == 0:
        return math.nan
    return 100.0 * (1.0 - ours / baseline)


# ----------------------------------------------------------------------------- Table 2

_TABLE_METRICS = ("mae", "rmse_eq47", "itae_eq48")
_CLAIMS = (  # (metric, baseline, paper key of the printed percentage)
    ("mae", "pid", "Section 4: E_MAE improvement CFO-BSMC vs PID (%)"),
    ("mae", "eso", "Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)"),
    ("rmse_eq47", "pid", "Section 4: E_RMSE improvement CFO-BSMC vs PID (%)"),
    ("rmse_eq47", "eso", "Section 4: E_RMSE improvement CFO-BSMC vs ESO-BSMC (%)"),
)


@dataclasses.dataclass(frozen=True)
class Table2Row(Result):
    """One controller's row: our indices and, for Case 2, the paper's printed ones.

    ``ours`` has every key of :data:`METRIC_KEYS`; ``printed`` has ``mae``,
    ``rmse_eq47``, ``itae_eq48`` (Table 2) or is empty (Case 1: not printed).
    ``ratio`` is ours / printed per printed key.
    """

    controller: str
    ours: dict
    printed: dict
    ratio: dict


@dataclasses.dataclass(frozen=True)
class Table2(Result):
    """Table 2 recomputed, with the improvement percentages and the paper's claims.

    Attributes
    ----------
    case : str
    rows : list of Table2Row
        PID, ESO-BSMC, CFO-BSMC.
    improvements : dict
        ``{"mae": {"pid": %, "eso": %}, ...}``: CFO-BSMC over each baseline,
        from our numbers, for every metric of :data:`METRIC_KEYS`.
    printed_improvements : dict
        The same percentages computed from the paper's printed Table 2 (Case 2).
    comparisons : list of Comparison
        The paper's 99.93 % / 99.76 % (MAE) and 98.75 % / 97.02 % (eq 47)
        claims against our percentages, and each printed Table 2 entry against ours.
    note : str
    """

    case: str
    rows: list
    improvements: dict
    printed_improvements: dict
    comparisons: list
    note: str

    def text(self) -> str:
        """A plain-text rendering (used by the command line)."""
        lines = [f"Table 2 ({self.case}): ours [printed]",
                 f"{'controller':<10} " + " ".join(f"{k:>24}" for k in ("E_MAE (46) m", "E_RMSE (47) m",
                                                                        "E_ITAE (48) m s", "RMS m"))]
        for row in self.rows:
            cells = []
            for key in (*_TABLE_METRICS, "rmse"):
                printed = row.printed.get(key)
                cell = f"{row.ours[key]:.4e}" + (f" [{printed:.4e}]" if printed is not None else "")
                cells.append(f"{cell:>24}")
            lines.append(f"{row.controller:<10} " + " ".join(cells))
        for metric in ("mae", "rmse_eq47"):
            imp = self.improvements[metric]
            pr = self.printed_improvements.get(metric, {})
            lines.append(f"CFO-BSMC improvement in {metric}: vs PID {imp['pid']:.2f} %"
                         + (f" [paper {pr['pid']:.2f} %]" if pr else "")
                         + f", vs ESO-BSMC {imp['eso']:.2f} %"
                         + (f" [paper {pr['eso']:.2f} %]" if pr else ""))
        return "\n".join(lines)


def table2(metrics_by_controller: dict, case: str) -> Table2:
    """Table 2 from :class:`TrackingMetrics` of ``"pid"``, ``"eso"`` and ``"cfo"``.

    The printed values (:data:`ehss_design.studies.paper.PRINTED`) are the paper's
    Case 2 table; for Case 1 the paper prints no table, so only our numbers and
    percentages are given.
    """
    from ehss_design.studies.paper import PRINTED, Comparison

    missing = [c for c in ("pid", "eso", "cfo") if c not in metrics_by_controller]
    if missing:
        raise InputError("controllers", ", ".join(missing), "Table 2 needs pid, eso and cfo runs")
    is_case2 = str(case) in ("case2", "2")
    rows = []
    for controller in ("pid", "eso", "cfo"):
        m = metrics_by_controller[controller]
        ours = {k: getattr(m, k) for k in METRIC_KEYS}
        printed = dict(PRINTED[f"Table 2: {controller}"]) if is_case2 else {}
        ratio = {k: ours[k] / v for k, v in printed.items()}
        rows.append(Table2Row(controller, ours, printed, ratio))
    by = {r.controller: r for r in rows}
    improvements = {k: {b: improvement(by["cfo"].ours[k], by[b].ours[k]) for b in ("pid", "eso")}
                    for k in METRIC_KEYS}
    printed_improvements = {}
    comparisons = []
    if is_case2:
        printed_improvements = {k: {b: improvement(by["cfo"].printed[k], by[b].printed[k])
                                    for b in ("pid", "eso")} for k in _TABLE_METRICS}
        for metric, base, key in _CLAIMS:
            claimed = PRINTED[key]
            ours = improvements[metric][base]
            from_table = printed_improvements[metric][base]
            comparisons.append(Comparison(
                equation=key, printed=f"{claimed:.2f} %", derived=f"{ours:.2f} %",
                agrees=abs(ours - claimed) <= 0.05,
                note=(f"100 (1 - CFO/{base.upper()}) from our {metric}; agreement within 0.05 "
                      f"percentage points. From the paper's own Table 2 the percentage is "
                      f"{from_table:.3f} %.")))
        for row in rows:
            m = metrics_by_controller[row.controller]
            duration = getattr(m, "samples", 0) * getattr(m, "sample_period", 0.0)
            for k, v in row.printed.items():
                note = "agreement within 10 %"
                if k == "itae_eq48":
                    note += ("; eq (48) is sum t_i |e1(i)| in m s (printed unit: m) and grows with the number "
                             "of samples N")
                    if duration > 0:
                        # ITAE_48 / MAE = N * (|e|-weighted mean time); ~ N T / 2 for a spread-out error
                        ours_ratio = row.ours["itae_eq48"] / row.ours["mae"]
                        printed_ratio = v / row.printed["mae"]
                        implied = printed_ratio / ours_ratio * getattr(m, "samples")
                        note += (f"; ITAE/MAE: printed {printed_ratio:.4g} s, ours {ours_ratio:.4g} s with "
                                 f"N = {getattr(m, 'samples')}; were the paper's error distributed in time like ours, "
                                 f"its value would correspond to N = {implied:.3g} samples")
                comparisons.append(Comparison(
                    equation=f"Table 2: {row.controller} {k}", printed=f"{v:.6g}",
                    derived=f"{row.ours[k]:.6g}", agrees=abs(row.ours[k] / v - 1.0) <= 0.1, note=note))
    note = ("ours: e1 sampled every T_s over the run, eqs (46)-(48) as printed; eq (47) is the standard "
            "deviation of |e1| (rmse is the true RMS); eq (48) is sum t_i |e1(i)| in m s.")
    if not is_case2:
        note += " The paper prints Table 2 for Case 2 only."
    return Table2(str(case), rows, improvements, printed_improvements, comparisons, note)
