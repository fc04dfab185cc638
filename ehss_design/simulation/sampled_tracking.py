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

A ratio of two errors at the engine's numerical floor means nothing (the
press example's continuous CFO-BSMC tracks its step to 9e-10 m, a forward
Euler sampled one to 4e-8 m: 44 times more, and 40 nm): a sampled error below
``ERROR_FLOOR_FRACTION`` (1e-5) times the reference's peak ``|x_d|`` (0.5 um
for a 5 cm motion, the resolution of a 17-bit position sensor over it) keeps
the design whatever the ratio. For the paper's Case 2 the floor is 5e-7 m,
below the 3.5e-6 m that 2x of CFO-BSMC's continuous error allows, so the ratio
decides there.

:func:`check_tracking` is the verdict the export applies: the controller
sampled at ``Ts`` by one method must keep the continuous design's mean error
within ``ratio_limit`` on the design's tracking scenario
(:func:`tracking_scenario`: ``case2`` when the design has it, else its first),
or the export refuses that method at that period, saying by how much it
misses and which method keeps the design there. What each method assumes, and
so why one misses (a command held over the sample that the update does not
account for, or measurements held as well), is in
:mod:`ehss_design.design.discrete`.
"""

import dataclasses
import math

from ehss_design.design.discrete import DEFAULT_METHOD, METHODS
from ehss_design.errors import InputError
from ehss_design.results import Result
from ehss_design.simulation.engine import SimulationDiverged
from ehss_design.simulation.runs import engine_options, simulate

__all__ = ["SampledTracking", "sampled_tracking", "TrackingCheck", "check_tracking", "tracking_scenario",
           "RATIO_LIMIT", "MAX_STEPS_PER_PERIOD", "ERROR_FLOOR_FRACTION"]

#: Largest acceptable sampled / continuous mean error.
RATIO_LIMIT = 2.0
#: The scan of the periods ``k h`` stops at this ``k``.
MAX_STEPS_PER_PERIOD = 64
#: A sampled mean error below this fraction of the reference's peak ``|x_d|`` keeps the design (module docstring).
ERROR_FLOOR_FRACTION = 1e-5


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
        Method -> ``ratio <= ratio_limit``, or the sampled error below ``error_floor``.
    max_period_s : dict
        Method -> the longest scanned period ``k h`` with every period up to it within the limit
        (None: not even ``h``); ``k`` at most :data:`MAX_STEPS_PER_PERIOD`.
    limited_by_scan : dict
        Method -> the scan reached :data:`MAX_STEPS_PER_PERIOD` (``max_period_s`` is a lower bound).
    ratio_limit : float
    step_s : float
        The engine's step ``h``: the resolution of ``max_period_s`` [s].
    duration_s : float
    error_floor : float
        ``ERROR_FLOOR_FRACTION`` times the reference's peak ``|x_d|`` [m] (module docstring).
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
    error_floor: float = 0.0


def _mae(design, controller, scenario, options):
    return _run(design, controller, scenario, options)[0]


def _run(design, controller, scenario, options):
    """``(E_MAE, peak |x_d|)`` of one run, ``(None, None)`` when it diverged."""
    try:
        result = simulate(design, controller, scenario, options=options)
    except SimulationDiverged:
        return None, None
    return float(result.metrics.mae), float(max(abs(result.reference).max(), 0.0))


def _keeps(mae, continuous, ratio_limit, floor) -> bool:
    """The sampled run keeps the design: within ``ratio_limit`` of the continuous error, or below the floor."""
    return mae is not None and continuous is not None and (mae <= ratio_limit * continuous or mae <= floor)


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
    continuous, peak = _run(design, controller, scenario, base)
    floor = ERROR_FLOOR_FRACTION * (peak or 0.0)
    h = base.step
    sampled, ratio, within, longest, limited = {}, {}, {}, {}, {}

    def run(method, Ts):
        mae = _mae(design, controller, scenario, dataclasses.replace(base, sample_period=Ts, discretization=method))
        r = None if mae is None or continuous is None or continuous == 0 else mae / continuous
        return mae, r

    for method in methods:
        mae, r = run(method, period)
        sampled[method], ratio[method] = mae, r
        within[method] = _keeps(mae, continuous, ratio_limit, floor)
        best, k = None, 1
        while k <= MAX_STEPS_PER_PERIOD:
            Ts = k * h
            mae_k = mae if math.isclose(Ts, period, rel_tol=1e-9) else run(method, Ts)[0]
            if not _keeps(mae_k, continuous, ratio_limit, floor):
                break
            best, k = Ts, k + 1
        longest[method] = best
        limited[method] = k > MAX_STEPS_PER_PERIOD
    name = scenario if isinstance(scenario, str) or scenario is None else getattr(scenario, "name", str(scenario))
    return SampledTracking(
        controller=str(getattr(controller, "name", controller)), scenario=name or design.scenarios[0].name,
        sample_period_s=period, continuous_mae=continuous, sampled_mae=sampled, ratio=ratio, within_limit=within,
        max_period_s=longest, limited_by_scan=limited, ratio_limit=float(ratio_limit), step_s=h,
        duration_s=base.duration, error_floor=floor)


def tracking_scenario(design) -> str:
    """The scenario the sampled tracking is judged on: ``case2`` when the design has it, else its first."""
    names = [s.name for s in design.scenarios]
    return "case2" if "case2" in names else names[0]


@dataclasses.dataclass(frozen=True)
class TrackingCheck(Result):
    """The verdict of :func:`check_tracking`: does the sampled controller keep the continuous tracking?

    Attributes
    ----------
    checked : bool
        The sampled run could be made (False when ``Ts`` is not a multiple of
        the engine's step; then ``reason`` says why and the numbers are None).
    within : bool or None
        ``sampled_mae <= ratio_limit * continuous_mae``, or ``sampled_mae <= error_floor`` (False when
        the sampled run diverged).
    controller, method, scenario : str
    sample_period_s : float
    continuous_mae, sampled_mae : float or None
        E_MAE [m] (``sampled_mae`` None: the sampled run diverged).
    ratio : float or None
        ``sampled_mae / continuous_mae``.
    ratio_limit : float
    default_ratio : float or None
        The ratio of :data:`~ehss_design.design.discrete.DEFAULT_METHOD` at the same period (None when
        ``method`` is the default), for the refusal's advice.
    default_within : bool or None
        Whether the default method keeps the design there.
    error_floor : float or None
        ``ERROR_FLOOR_FRACTION`` times the reference's peak ``|x_d|`` [m].
    reason : str or None
    """

    checked: bool
    within: object
    controller: str
    method: str
    scenario: str
    sample_period_s: float
    continuous_mae: object = None
    sampled_mae: object = None
    ratio: object = None
    ratio_limit: float = RATIO_LIMIT
    default_ratio: object = None
    default_within: object = None
    error_floor: object = None
    reason: object = None

    @property
    def refused(self) -> bool:
        """The check ran and the sampled controller misses the continuous tracking by more than the limit."""
        return bool(self.checked and not self.within)

    def refusal(self, label: str) -> str:
        """One sentence: by how much the method misses, and what keeps the design at this period."""
        how = ("diverges" if self.sampled_mae is None else
               f"tracks with {self.ratio:.3g} times the continuous mean error ({self.sampled_mae:.3g} m against "
               f"{self.continuous_mae:.3g} m)")
        advice = "; use a shorter period"
        if self.default_within:
            advice = (f"; {DEFAULT_METHOD} keeps the design ({self.default_ratio:.3g} times it"
                      + (", below the floor" if self.default_ratio > self.ratio_limit else "") + ")")
        return (f"{label} sampled at Ts = {self.sample_period_s:g} s by {self.method} {how} on scenario "
                f"{self.scenario}, beyond the {self.ratio_limit:g}x the design allows (and above "
                f"{self.error_floor:.3g} m, 1e-5 of the motion){advice}")


def check_tracking(design, controller, sample_period: float, method: str, scenario=None, *,
                   ratio_limit: float = RATIO_LIMIT) -> TrackingCheck:
    """Whether ``controller`` sampled at ``sample_period`` by ``method`` keeps the continuous tracking.

    Two runs of ``scenario`` (default :func:`tracking_scenario`), continuous and
    sampled (three when the method is not the default: the refusal names the
    default's ratio).

    Parameters
    ----------
    design : Design
    controller : str or Controller
    sample_period : float
        ``Ts`` [s].
    method : str
        One of :data:`~ehss_design.design.discrete.METHODS`.
    scenario : optional
        As :func:`~ehss_design.simulation.simulate.simulate`.
    ratio_limit : float

    Returns
    -------
    TrackingCheck
    """
    name = str(getattr(controller, "name", controller))
    scenario = tracking_scenario(design) if scenario is None else scenario
    label = scenario if isinstance(scenario, str) else getattr(scenario, "name", str(scenario))
    period = float(sample_period)
    base = engine_options(design, sample_period=0.0)
    steps = period / base.step
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or round(steps) < 1:
        return TrackingCheck(checked=False, within=None, controller=name, method=method, scenario=label,
                             sample_period_s=period, ratio_limit=float(ratio_limit),
                             reason=f"the engine samples at multiples of its step {base.step:g} s, not at {period:g} s")
    continuous, peak = _run(design, controller, scenario, base)
    floor = ERROR_FLOOR_FRACTION * (peak or 0.0)
    if not continuous:
        return TrackingCheck(checked=False, within=None, controller=name, method=method, scenario=label,
                             sample_period_s=period, continuous_mae=continuous, ratio_limit=float(ratio_limit),
                             reason="the continuous run diverged or tracks exactly")

    def ratio_of(m):
        try:
            mae = _mae(design, controller, scenario, dataclasses.replace(base, sample_period=period, discretization=m))
        except InputError:
            return None, None
        return mae, None if mae is None else mae / continuous

    sampled, ratio = ratio_of(method)
    within = _keeps(sampled, continuous, ratio_limit, floor)
    default_ratio = default_within = None
    if not within and method != DEFAULT_METHOD:
        default_mae, default_ratio = ratio_of(DEFAULT_METHOD)
        default_within = _keeps(default_mae, continuous, ratio_limit, floor)
    return TrackingCheck(checked=True, within=bool(within), controller=name, method=method, scenario=label,
                         sample_period_s=period, continuous_mae=continuous, sampled_mae=sampled, ratio=ratio,
                         ratio_limit=float(ratio_limit), default_ratio=default_ratio, default_within=default_within,
                         error_floor=floor)
