"""Performance indices: eqs (46)-(48) as printed, the standard definitions, and the comparison table.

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
    "PerformanceTable",
    "performance_table",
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
        """Unit of each index."""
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
    control_rms : float
        RMS of the applied command over i = 1..N [V].
    control_peak : float
        Largest ``|u|`` over the samples [V].
    energy : float
        ``int u^2 dt`` (trapezoidal) [V^2 s].
    total_variation : float
        ``sum |u(i) - u(i-1)|`` over the samples [V] (smoothness).
    """

    control_rms: float
    control_peak: float
    energy: float
    total_variation: float


def control_metrics(times, u) -> ControlMetrics:
    """Control effort of the command ``u`` sampled at ``times``."""
    times, u = _samples(times, u, "u")
    sq = u ** 2
    return ControlMetrics(
        control_rms=float(np.sqrt(np.mean(sq[1:]))),
        control_peak=float(np.abs(u).max()),
        energy=float(np.sum(0.5 * np.diff(times) * (sq[1:] + sq[:-1]))),
        total_variation=float(np.abs(np.diff(u)).sum()),
    )


def improvement(ours: float, baseline: float) -> float:
    """Improvement of ``ours`` over ``baseline`` in percent, ``100 (1 - ours / baseline)``."""
    if baseline == 0:
        return math.nan
    return 100.0 * (1.0 - ours / baseline)


# ----------------------------------------------------------------------------- comparison table

@dataclasses.dataclass(frozen=True)
class PerformanceTable(Result):
    """The tracking indices of several controllers on one scenario (Table 2's layout), and improvements.

    Attributes
    ----------
    scenario : str
    controllers : tuple of str
        In the order of the runs.
    rows : dict
        Controller -> ``{metric: value}`` for every key of :data:`METRIC_KEYS`.
    reference : str
        The controller whose improvements are given (CFO-BSMC when present).
    improvements : dict
        ``{metric: {baseline: percent}}``: ``100 (1 - reference/baseline)`` for
        every other controller.
    """

    scenario: str
    controllers: tuple
    rows: dict
    reference: str
    improvements: dict

    def value(self, controller: str, metric: str) -> float:
        """The value of ``metric`` for ``controller``."""
        return self.rows[controller][metric]


def performance_table(metrics_by_controller: dict, scenario: str, reference: str = None) -> PerformanceTable:
    """A :class:`PerformanceTable` from ``{controller: TrackingMetrics}``.

    ``reference`` (the controller the improvements are relative to) defaults to the first controller.
    """
    if not metrics_by_controller:
        raise InputError("controllers", "none", "a table needs at least one run")
    names = tuple(metrics_by_controller)
    if reference is None:
        reference = names[0]
    if reference not in names:
        raise InputError("reference", reference, f"must be one of {', '.join(names)}")
    rows = {c: {k: getattr(m, k) for k in METRIC_KEYS} for c, m in metrics_by_controller.items()}
    improvements = {k: {b: improvement(rows[reference][k], rows[b][k]) for b in names if b != reference}
                    for k in METRIC_KEYS}
    return PerformanceTable(str(scenario), names, rows, reference, improvements)
