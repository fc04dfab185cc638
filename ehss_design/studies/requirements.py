"""The user's ``[requirements]``, measured and checked: one definition for the report and for ``tune``.

Each key of ``[requirements]`` (:data:`REQUIREMENTS`) names a quantity the
toolkit measures on the design's own controller -- a margin, the noise gain or
the longest sampling period of the linearised loop
(:func:`~ehss_design.analysis.closed_loop.analyze_closed_loop`), or a
scenario's largest tracking error or command (:func:`~ehss_design.simulation.simulate`)
-- and a limit it must reach (``>=``) or stay below (``<=``).
:func:`requirement_values` reads the measured values out of those results;
:func:`check_requirements` turns them into :class:`RequirementCheck` results
with a pass/fail verdict and a *slack*, the relative distance to the limit
(positive: met with room to spare, negative: missed), which the search of
:mod:`ehss_design.studies.tune` works with.
"""

import dataclasses
import math

from ehss_design.errors import InputError
from ehss_design.results import Result

__all__ = ["REQUIREMENTS", "SCENARIO_REQUIREMENTS", "LOOP_REQUIREMENTS", "RequirementCheck", "requirement_values",
           "check_requirements", "check_requirement_tables", "measure", "slack"]

#: key -> (what is measured, unit, comparison): ">=" the measured value must reach the limit, "<=" stay below.
REQUIREMENTS = {
    "phase_margin_deg": ("phase margin", "deg", ">="),
    "disk_margin_deg": ("disk phase margin", "deg", ">="),
    "sensitivity_peak": ("sensitivity peak Ms", "", "<="),
    "max_tracking_error": ("largest |x1 - x_d|", "m", "<="),
    "max_command": ("largest |u|", "V", "<="),
    "sampling_period": ("longest sampling period keeping the phase margin (at rest) and stability over the "
                        "operating envelope with the computation delay", "s", ">="),
    "noise_gain": ("peak gain from position-sensor noise to u", "V/m", "<="),
}
#: The requirements measured on the scenarios' simulations (one number, or a table by scenario).
SCENARIO_REQUIREMENTS = ("max_tracking_error", "max_command")
#: The requirements measured on the linearised loop.
LOOP_REQUIREMENTS = tuple(k for k in REQUIREMENTS if k not in SCENARIO_REQUIREMENTS)


@dataclasses.dataclass(frozen=True)
class RequirementCheck(Result):
    """One requirement (for one scenario) against its measured value.

    Attributes
    ----------
    key : str
        The ``[requirements]`` key, or ``"closed_loop_stable"`` (the linearised
        loop's eigenvalues, which every margin presumes).
    scenario : str or None
        The scenario of a per-scenario requirement.
    quantity, unit, op : str
        What is measured, its unit, and ``">="`` or ``"<="``.
    limit : float
    measured : float or None
        ``None`` when it could not be measured (a diverged run, no sampled check).
    passed : bool
    slack : float
        ``(measured - limit)/|limit|`` for ``>=``, ``(limit - measured)/|limit|``
        for ``<=`` (``-inf`` when not measured): positive when met. The
        stability check's is ``inf`` (stable) or ``-1``.
    """

    key: str
    scenario: object
    quantity: str
    unit: str
    op: str
    limit: float
    measured: object
    passed: bool
    slack: float

    @property
    def name(self) -> str:
        """``key`` or ``key[scenario]``."""
        return self.key if self.scenario is None else f"{self.key}[{self.scenario}]"


def slack(measured, limit, op) -> float:
    """The relative distance of ``measured`` to ``limit`` (positive: met); ``-inf`` when not measured."""
    if measured is None or (isinstance(measured, float) and math.isnan(measured)):
        return -math.inf
    scale = abs(limit) if limit else 1.0
    value = (measured - limit) / scale if op == ">=" else (limit - measured) / scale
    return float(value) if not math.isnan(value) else -math.inf


def check_requirement_tables(design) -> None:
    """Refuse per-scenario requirements that name a scenario the design does not have (before any work)."""
    table = design.table("requirements")
    names = set(design.scenario_names)
    for key in SCENARIO_REQUIREMENTS:
        value = table.get(key)
        if isinstance(value, dict):
            for name in value:
                if name not in names:
                    raise InputError(f"requirements.{key}.{name}", value[name],
                                     f"names no scenario of the design (scenarios: {', '.join(sorted(names))})")


def _limit_for(value, scenario):
    if isinstance(value, dict):
        return value.get(scenario)
    return value


def requirement_values(key, limit, closed=None, runs=None, *, envelope_margins=None, sampled=None) -> list:
    """``[(scenario or None, measured, limit)]`` of one requirement from the results of the ordinary analyses.

    Parameters
    ----------
    key : str
        A key of :data:`REQUIREMENTS`.
    limit : float or dict
        The requirement's value (a table by scenario for the per-scenario keys).
    closed : ClosedLoopAnalysis, optional
        The linearised loop of the design's controller (for the loop requirements).
    runs : dict, optional
        ``{scenario: SimulationResult or None}`` (None: the run diverged), for
        the per-scenario requirements.
    envelope_margins : dict, optional
        :func:`ehss_design.analysis.limits.envelope_margins` of the controller: a margin
        requirement is then its worst case over the operating envelope (or at rest, if worse).
    sampled : SampledEnvelope, optional
        :func:`ehss_design.analysis.sampled.analyze_sampled` of the controller with the
        design's discretisation: ``sampling_period`` is then also bounded by the
        envelope's largest stable period with the computation delay.
    """
    if key in SCENARIO_REQUIREMENTS:
        out = []
        for scenario, run in (runs or {}).items():
            bound = _limit_for(limit, scenario)
            if bound is None:
                continue
            if run is None:
                out.append((scenario, None, bound))
            else:
                out.append((scenario, run.metrics.max_abs_error if key == "max_tracking_error"
                            else run.effort.control_peak, bound))
        return out
    if closed is None:
        return []
    worst = envelope_margins or {}
    if key == "phase_margin_deg":
        value = min(closed.margins.phase_margin_deg, worst.get("phase_margin_deg", {}).get("worst", math.inf))
    elif key == "disk_margin_deg":
        value = min(closed.margins.disk_phase_margin_deg,
                    worst.get("disk_phase_margin_deg", {}).get("worst", math.inf))
    elif key == "sensitivity_peak":
        value = max(closed.margins.sensitivity_peak, worst.get("sensitivity_peak", {}).get("worst", 0.0))
    elif key == "noise_gain":
        value = closed.noise_gain
    else:  # sampling_period
        check = (closed.sampling or {}).get(closed.sampling_method)
        value = check.max_period_for_phase_margin_s if check is not None else None
        if value is not None and sampled is not None and closed.sampling_method in sampled.methods:
            # stable over the operating envelope with the computation delay, too
            value = min(value, sampled.methods[closed.sampling_method]["envelope_with_delay"])
    return [(None, value, limit)]


def check_requirements(table: dict, measured: dict) -> tuple:
    """Every requirement of ``table`` against the values :func:`measure` gave, as :class:`RequirementCheck` results.

    ``measured`` is ``{"stable": bool, key: value, ...}`` with the per-scenario
    keys as ``{scenario: value}``; the linearised loop's stability comes first
    (an unstable loop's margins mean nothing).
    """
    out = []
    if measured.get("stable") is not None:       # None: the loop was not analysed (scenarios only)
        out.append(RequirementCheck("closed_loop_stable", None, "linearised closed loop stable", "", ">=", 1.0,
                                    float(bool(measured["stable"])), bool(measured["stable"]),
                                    math.inf if measured["stable"] else -1.0))
    for key, limit in table.items():
        if limit is None:
            continue
        quantity, unit, op = REQUIREMENTS[key]
        if key in SCENARIO_REQUIREMENTS:
            values = measured.get(key, {})
            items = [(s, values.get(s), _limit_for(limit, s)) for s in values if _limit_for(limit, s) is not None]
        else:
            items = [(None, measured.get(key), limit)]
        for scenario, value, bound in items:
            gap = slack(value, bound, op)
            out.append(RequirementCheck(key, scenario, quantity, unit, op, float(bound),
                                        None if value is None else float(value), gap >= 0.0, gap))
    return tuple(out)


def measure(design, controller=None, *, table=None, loop: bool = True, envelope: bool = True) -> dict:
    """What ``[requirements]`` asks of ``design``'s controller, measured by the ordinary analyses.

    The linearised loop (:func:`~ehss_design.analysis.closed_loop.analyze_closed_loop`,
    with the sampled check of the design's discretisation only when
    ``sampling_period`` is required) and, when a per-scenario requirement is
    given, every scenario of the design simulated (a diverged run measures
    ``None``).

    Returns
    -------
    dict
        ``{"stable": bool, "phase_margin_deg": ..., "disk_margin_deg": ...,
        "sensitivity_peak": ..., "noise_gain": ..., ["sampling_period": ...],
        ["max_tracking_error": {scenario: m}, "max_command": {scenario: V}]}``
        (JSON-safe numbers; ``None`` where not measured). With ``loop=False``
        only the scenarios are measured (``"stable"`` is then ``None``). With
        ``envelope`` (the default) the margins are their worst case over the
        operating envelope and ``sampling_period`` is bounded by the envelope's
        largest stable period with the computation delay, as in the report
        (:func:`~ehss_design.analysis.limits.envelope_margins`,
        :func:`~ehss_design.analysis.sampled.analyze_sampled`; the envelope covers
        the corners of ``[uncertainty]``, so a corner's own measurement can leave
        it out).
    """
    from ehss_design.analysis.closed_loop import analyze_closed_loop
    from ehss_design.simulation.engine import SimulationDiverged
    from ehss_design.simulation.runs import engine_options, simulate

    controller = controller or design.controller
    table = {k: v for k, v in (design.table("requirements") if table is None else table).items() if v is not None}
    method = design.table("simulation")["discretization"]
    sampling = (method,) if "sampling_period" in table else False
    out = {"stable": None}
    if loop:
        closed = analyze_closed_loop(design, controller, sampling=sampling)
        out["stable"] = bool(closed.stable)
        sampled_envelope, margins = None, None
        if envelope:
            from ehss_design.analysis.envelope import EnvelopeLoops
            from ehss_design.analysis.limits import envelope_margins
            from ehss_design.analysis.sampled import analyze_sampled
            from ehss_design.design.registry import NotLinear

            if sampling and closed.sampling:
                sampled_envelope = analyze_sampled(design, controller, methods=(method,))
            if any(k in table for k in ("phase_margin_deg", "disk_margin_deg", "sensitivity_peak")):
                try:
                    margins = envelope_margins(EnvelopeLoops(design, controller))
                except NotLinear:
                    margins = None
        for key in LOOP_REQUIREMENTS:
            if key == "sampling_period" and not sampling:
                continue
            [(_, value, _)] = requirement_values(key, 0.0, closed=closed, envelope_margins=margins,
                                                 sampled=sampled_envelope)
            out[key] = _number(value)
    if any(k in table for k in SCENARIO_REQUIREMENTS):
        options = engine_options(design)
        runs = {}
        for scenario in design.scenarios:
            try:
                runs[scenario.name] = simulate(design, controller, scenario, options=options)
            except SimulationDiverged:
                runs[scenario.name] = None
            except InputError as exc:     # a load beyond this plant's force capacity: it cannot be followed
                if not exc.field.endswith(": f_d"):
                    raise
                runs[scenario.name] = None
        for key in SCENARIO_REQUIREMENTS:
            out[key] = {s: _number(v) for s, v, _ in requirement_values(key, 0.0, runs=runs)}
    return out


def _number(value):
    if value is None:
        return None
    value = float(value)
    return None if math.isnan(value) else value
