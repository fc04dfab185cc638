"""Does the sampled controller keep the continuous design's tracking? Per discretisation, on one scenario.

:func:`sampled_tracking` runs the nonlinear closed loop of one scenario with
the continuous controller and with the controller sampled at ``Ts`` by each
method of :mod:`ehss_design.design.discrete` (the engine's sampled option: the
measurements sampled, the command held, the plant integrated in between), and
compares the mean absolute tracking errors. For each method it also scans the
periods ``k h`` (``h`` the RK4 step, ``k = 1, 2, 3...``: the engine samples at
multiples of its step) from the shortest up and reports the longest period
before the first one at which the sampled error exceeds ``ratio_limit`` (2)
times the continuous one, or the run diverges.
"""

import dataclasses
import math

from ehss_design.design.discrete import METHODS
from ehss_design.results import Result
from ehss_design.simulation.engine import SimulationDiverged
from ehss_design.simulation.runs import engine_options, simulate

__all__ = ["SampledTracking", "sampled_tracking", "RATIO_LIMIT", "MAX_STEPS_PER_PERIOD"]

#: Largest acceptable sampled / continuous mean error.
RATIO_LIMIT = 2.0
#: The scan of the periods ``k h`` stops at this ``k``.
MAX_STEPS_PER_PERIOD = 64


@dataclasses.dataclass(frozen=True)
class SampledTracking(Result):
    """The scenario's mean tracking error, continuous and sampled by each method.

    Attributes
    ----------
    controller, scenario : str
    sample_period_s : float
        The period compared [s].
    continuous_mae : float
        E_MAE of the continuous controller [m].
    sampled_mae : dict
        Method -> E_MAE sampled at ``sample_period_s`` [m] (None: the run diverged).
    ratio : dict
        Method -> ``sampled_mae / continuous_mae`` (None: diverged).
    within_limit : dict
        Method -> ``ratio <= ratio_limit``.
    max_period_s : dict
        Method -> the longest scanned period ``k h`` with every period up to it within the limit
        (None: not even ``h``); ``k`` at most :data:`MAX_STEPS_PER_PERIOD`.
    limited_by_scan : dict
        Method -> the scan reached :data:`MAX_STEPS_PER_PERIOD` (``max_period_s`` is a lower bound).
    ratio_limit : float
    step_s : float
        The engine's step ``h``: the resolution of ``max_period_s`` [s].
    duration_s : float
    """

    controller: str
    scenario: str
    sample_period_s: float
    continuous_mae: float
    sampled_mae: dict
    ratio: dict
    within_limit: dict
    max_period_s: dict
    limited_by_scan: dict
    ratio_limit: float
    step_s: float
    duration_s: float


def _mae(design, controller, scenario, options):
    try:
        return float(simulate(design, controller, scenario, options=options).metrics.mae)
    except SimulationDiverged:
        return None


def sampled_tracking(design, controller, scenario=None, sample_period: float = None, methods=METHODS, *,
                     duration: float = None, ratio_limit: float = RATIO_LIMIT) -> SampledTracking:
    """Compare the sampled controller's tracking with the continuous one's, per method.

    Parameters
    ----------
    design : Design
    controller : str or Controller
    scenario : optional
        As :func:`~ehss_design.simulation.runs.simulate` (default: the design's first scenario).
    sample_period : float, optional
        ``Ts`` [s], a multiple of the ``[simulation] step`` (default: ``[analysis] sampling_period``).
    methods : sequence of str
    duration : float, optional
        Simulated time [s] (default: the scenario's or ``[simulation] duration``).
    ratio_limit : float

    Returns
    -------
    SampledTracking
    """
    period = design.table("analysis")["sampling_period"] if sample_period is None else float(sample_period)
    base = engine_options(design, duration=duration, sample_period=0.0)
    continuous = _mae(design, controller, scenario, base)
    h = base.step
    sampled, ratio, within, longest, limited = {}, {}, {}, {}, {}

    def run(method, Ts):
        mae = _mae(design, controller, scenario, dataclasses.replace(base, sample_period=Ts, discretization=method))
        r = None if mae is None or continuous is None or continuous == 0 else mae / continuous
        return mae, r

    for method in methods:
        mae, r = run(method, period)
        sampled[method], ratio[method] = mae, r
        within[method] = r is not None and r <= ratio_limit
        best, k = None, 1
        while k <= MAX_STEPS_PER_PERIOD:
            Ts = k * h
            r_k = r if math.isclose(Ts, period, rel_tol=1e-9) else run(method, Ts)[1]
            if r_k is None or r_k > ratio_limit:
                break
            best, k = Ts, k + 1
        longest[method] = best
        limited[method] = k > MAX_STEPS_PER_PERIOD
    name = scenario if isinstance(scenario, str) or scenario is None else getattr(scenario, "name", str(scenario))
    return SampledTracking(
        controller=str(getattr(controller, "name", controller)), scenario=name or design.scenarios[0].name,
        sample_period_s=period, continuous_mae=continuous, sampled_mae=sampled, ratio=ratio, within_limit=within,
        max_period_s=longest, limited_by_scan=limited, ratio_limit=float(ratio_limit), step_s=h,
        duration_s=base.duration)
