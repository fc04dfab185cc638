"""Per-point quantities of a sweep: what does not depend on the draw, computed once per point.

For one controller at one grid point, on the design's (nominal) plant:

* ``estimate_noise_gain_x1``, ``estimate_noise_gain_x2``, ``estimate_noise_gain_x3``:
  the peak (H-infinity) gains from each sensor's noise to the disturbance
  estimate of the controller's observer [(m/s^3) per sensor unit]
  (:func:`ehss_design.analysis.tracking.noise_analysis`), and
  ``estimate_noise_gain``, the position sensor's. Only for a controller with a
  named ``observer`` (CFO-BSMC, ESO-BSMC).
* with ``margins``: the linearised loop broken at the valve input
  (:func:`ehss_design.analysis.closed_loop.analyze_closed_loop` with
  ``sampling=False``): ``stability_margin`` (the balanced disk margin
  ``alpha``), ``phase_margin_deg``, ``sensitivity_peak``, ``noise_gain`` (the
  peak gain from position-sensor noise to the valve command [V/m], the
  quantity of ``[requirements] noise_gain``) and ``linear_stable`` (every
  closed-loop eigenvalue in the open left half-plane).

Each analysis is called only when it is switched on in :data:`ENABLED` and its
module imports; one that does not import is listed as unavailable (the
analysis layer may be absent or being ported), one that raises is recorded
with its exception's type and text. Neither stops the sweep.
"""

import dataclasses

from ehss_design.design import registry
from ehss_design.results import Result
from ehss_design.threads import on_one_blas_thread

__all__ = ["ENABLED", "QUANTITIES", "PointQuantities", "point_quantities", "noise_gains", "loop_margins",
           "Unavailable"]

#: The per-point analyses, each switched on or off (a switched-off one is neither computed nor listed).
ENABLED = {"estimate_noise": True, "margins": True}

#: Names of the per-point values, in the column order of the run table.
QUANTITIES = ("estimate_noise_gain", "estimate_noise_gain_x1", "estimate_noise_gain_x2", "estimate_noise_gain_x3",
              "stability_margin", "phase_margin_deg", "sensitivity_peak", "noise_gain", "linear_stable")


class Unavailable(Exception):
    """The analysis a quantity needs cannot be imported."""


def noise_gains(design, controller) -> dict:
    """Peak gains from each sensor's noise to the estimate of ``controller``'s observer (empty without one).

    Raises
    ------
    Unavailable
        When :mod:`ehss_design.analysis.tracking` cannot be imported.
    """
    controller = registry.get(controller)
    if controller.observer is None:
        return {}
    try:
        from ehss_design.analysis.tracking import noise_analysis
    except ImportError as exc:
        raise Unavailable(str(exc)) from None
    from ehss_design.design.observers import design_observer_gains

    gains, _ = design_observer_gains(design, controller.observer)
    channels = noise_analysis(gains, design.plant)
    out = {f"estimate_noise_gain_{sensor}": float(channel.peak_gain) for sensor, channel in channels.items()}
    if "estimate_noise_gain_x1" in out:
        out["estimate_noise_gain"] = out["estimate_noise_gain_x1"]
    return out


def loop_margins(design, controller) -> dict:
    """Disk, phase margin, sensitivity peak and eigenvalue verdict of the linearised loop.

    Raises
    ------
    Unavailable
        When :mod:`ehss_design.analysis.closed_loop` cannot be imported.
    """
    try:
        from ehss_design.analysis.closed_loop import analyze_closed_loop
    except ImportError as exc:
        raise Unavailable(str(exc)) from None
    analysis = analyze_closed_loop(design, registry.get(controller).name, sampling=False)
    margins = analysis.margins
    return {"stability_margin": float(margins.disk_margin), "phase_margin_deg": float(margins.phase_margin_deg),
            "sensitivity_peak": float(margins.sensitivity_peak), "noise_gain": float(analysis.noise_gain),
            "linear_stable": bool(analysis.stable)}


@dataclasses.dataclass(frozen=True)
class PointQuantities(Result):
    """The per-point values of one controller at one point.

    Attributes
    ----------
    values : dict
        Quantity name -> number (or bool for ``linear_stable``).
    errors : dict
        Analysis name -> ``{"type": exception type, "message": its text}`` for analyses that raised.
    unavailable : tuple of str
        Analyses whose module could not be imported.
    """

    values: dict
    errors: dict = dataclasses.field(default_factory=dict)
    unavailable: tuple = ()

    @classmethod
    def from_dict(cls, data: dict) -> "PointQuantities":
        return cls(dict(data.get("values", {})), dict(data.get("errors", {})), tuple(data.get("unavailable", ())))


def _analyses(margins: bool):
    out = []
    if ENABLED.get("estimate_noise"):
        out.append(("estimate_noise", noise_gains))
    if margins and ENABLED.get("margins"):
        out.append(("margins", loop_margins))
    return out


@on_one_blas_thread
def point_quantities(point, spec) -> PointQuantities:
    """The per-point quantities of ``point`` (a :class:`~ehss_design.studies.spec.Point`) of ``spec``."""
    values, errors, unavailable = {}, {}, []
    for name, analysis in _analyses(spec.margins):
        try:
            values.update(analysis(point.design, point.controller))
        except Unavailable:
            unavailable.append(name)
        except Exception as exc:  # recorded for the point, never stops the sweep
            errors[name] = {"type": type(exc).__name__, "message": str(exc)}
    return PointQuantities(values, errors, tuple(unavailable))
