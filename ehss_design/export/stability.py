"""The one stability check of an exported controller, shared by ``export``, :func:`export_controller` and the report.

:func:`check_export` decides whether the designed controller, discretised at
``Ts`` by a method, may be written: the sampled-data check of
:mod:`ehss_design.analysis.sampled` (the exported controller, the plant
linearised at rest under the design's ``[analysis] load`` and sampled exactly
for the held command), and the same loop over the design's operating envelope
with its computation delay (:func:`ehss_design.analysis.sampled.analyze_sampled`:
the scenarios' operating points, both valve directions, the corners of
``[uncertainty]``, the command reaching the valve ``[analysis]
computation_delay`` samples after its measurement): a period stable only at
rest is refused. A controller whose equations are not linear has no
linear check (``checked`` is False; the code is written, and the caller says
that the loop was not checked).

The CLI's ``export`` refuses an unstable period unless ``--allow-unstable``;
:func:`ehss_design.export.export_controller` refuses it unless
``allow_unstable=True``; the report writes its ``implementation/`` files with
``allow_unstable=True`` and marks them. All three call this function, so they
refuse exactly the same periods, and a file written at a refused period says
so in its header.
"""

import dataclasses
import math

from ehss_design.errors import ComputationError
from ehss_design.results import Result

__all__ = ["ExportStability", "check_export", "UnstableExport"]


@dataclasses.dataclass(frozen=True)
class ExportStability(Result):
    """The verdict of :func:`check_export`.

    Attributes
    ----------
    checked : bool
        A linear sampled-data check exists and was run (False for a controller
        whose equations are not linear; then ``reason`` says why and every
        number is None).
    stable : bool or None
        The spectral radius at ``Ts`` is below 1, ``Ts`` is within the
        longest stable period of the scan from short periods up, and within
        the envelope's longest stable period with the computation delay.
    method : str
    sample_period_s : float
    spectral_radius : float or None
        Of the sampled closed loop at ``Ts``.
    phase_margin_deg : float or None
        Of the sampled loop at ``Ts`` (None when unstable).
    max_stable_period_s : float or None
        Longest stable ``Ts`` of the scan (a lower bound when ``limited_by_grid``).
    limited_by_grid : bool or None
    max_period_for_phase_margin_s : float or None
    min_phase_margin_deg : float or None
    load : float or None
        ``f_d0`` [N] of the linearisation.
    reason : str or None
        Why the check was not run.
    envelope_max_stable_period_s : float or None
        Longest stable ``Ts`` over the operating envelope, without delay.
    envelope_with_delay_max_stable_period_s : float or None
        The same with the computation delay: the limit the period must meet.
    delay_samples : int or None
        ``[analysis] computation_delay``.
    worst_point : dict or None
        The operating point where the envelope's limit with the delay is decided.
    """

    checked: bool
    stable: object
    method: str
    sample_period_s: float
    spectral_radius: object = None
    phase_margin_deg: object = None
    max_stable_period_s: object = None
    limited_by_grid: object = None
    max_period_for_phase_margin_s: object = None
    min_phase_margin_deg: object = None
    load: object = None
    reason: object = None
    envelope_max_stable_period_s: object = None
    envelope_with_delay_max_stable_period_s: object = None
    delay_samples: object = None
    worst_point: object = None

    @property
    def refused(self) -> bool:
        """The check ran and found the sampled loop unstable at ``Ts``."""
        return bool(self.checked and not self.stable)

    def refusal(self, label: str) -> str:
        """One sentence: what is unstable, at which period, and up to which period it is stable."""
        radius = self.spectral_radius
        if radius < 1 and self.sample_period_s <= self.max_stable_period_s:
            p = self.worst_point or {}
            where = "at rest" if p.get("kind") == "rest" else f"{p.get('scenario')} at t = {p.get('time', 0):.4g} s"
            return (f"{label} sampled at Ts = {self.sample_period_s:g} s ({self.method}) is stable only at rest, "
                    f"unstable over the operating envelope with a computation delay of {self.delay_samples} "
                    f"sample(s): stable there for Ts up to {self.envelope_with_delay_max_stable_period_s:.4g} s (worst point "
                    f"{where}, P_L = {p.get('P_L', 0):.4g} Pa; ehss-design analyze sampled)")
        return (f"{label} sampled at Ts = {self.sample_period_s:g} s ({self.method}) is unstable in closed loop "
                f"with the linearised plant (spectral radius {radius:.4g}" + (" >= 1" if radius >= 1 else "")
                + f"; stable for Ts up to {self.max_stable_period_s:.4g} s)")


class UnstableExport(ComputationError):
    """:func:`~ehss_design.export.export_controller` refused a period at which the sampled loop is unstable."""

    def __init__(self, message, stability):
        super().__init__(message)
        self.stability = stability


def check_export(design, controller, sample_period: float, method: str) -> ExportStability:
    """The sampled-data stability check of ``controller`` of ``design`` at ``sample_period`` by ``method``.

    Parameters
    ----------
    design : Design
    controller : str or Controller
    sample_period : float
        ``Ts`` [s].
    method : str
        A method of :data:`ehss_design.design.discrete.METHODS`.

    Returns
    -------
    ExportStability
    """
    from ehss_design.analysis import linearize, sampled
    from ehss_design.design import loops, registry

    c = registry.get(controller)
    period = float(sample_period)
    try:
        registry.linear_part(c.name, design.gains(c), design.nominal_model)
    except registry.NotLinear:
        return ExportStability(checked=False, stable=None, method=method, sample_period_s=period,
                               reason="the controller's equations are not linear")
    options = design.table("analysis")
    load = linearize.check_load(options["load"], design.plant)
    op = linearize.operating_point(loops.closed_loop(design, c), design.plant, load)
    loop = sampled.sampled_loop(design, c, op, method)
    scan = sampled.sampling_check(loop, options["min_phase_margin_deg"])
    radius = loop.radius(period)
    envelope = sampled.analyze_sampled(design, c, methods=(method,)).methods[method]
    limit = envelope["envelope_with_delay"]
    stable = radius < 1.0 and period <= scan.max_stable_period_s and period <= limit
    pm = loop.phase_margin(period) if radius < 1.0 else None
    return ExportStability(
        checked=True, stable=bool(stable), method=method, sample_period_s=period, spectral_radius=float(radius),
        phase_margin_deg=None if pm is None or not math.isfinite(pm) else float(pm),
        max_stable_period_s=float(scan.max_stable_period_s), limited_by_grid=bool(scan.limited_by_grid),
        max_period_for_phase_margin_s=scan.max_period_for_phase_margin_s,
        min_phase_margin_deg=float(scan.min_phase_margin_deg), load=float(load),
        envelope_max_stable_period_s=float(envelope["envelope"]), envelope_with_delay_max_stable_period_s=float(limit),
        delay_samples=sampled._computation_delay(design), worst_point=envelope["worst_point"])
