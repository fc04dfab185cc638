"""The trade-off a tuning explored (:func:`ehss_design.studies.tune.tune`): tracking bandwidth against margin and noise.

Takes a :class:`~ehss_design.studies.tune.TuneResult` (or its ``to_dict()``)
and draws every candidate measured on the nominal plant, feasible ones filled,
with the chosen design marked.
"""

import math

from ehss_design.presentation.plots.base import axes_for, finish, plot_result

__all__ = ["tune_tradeoff_plot"]


def _data(result):
    return result.to_dict() if hasattr(result, "to_dict") else dict(result)


def tune_tradeoff_plot(result, x=None, ax=None):
    """Phase margin (top) and noise gain to ``u`` (bottom) of every explored candidate against a tuned parameter.

    Parameters
    ----------
    result : TuneResult or dict
    x : str, optional
        The tuned key on the horizontal axis (default: the tracking bandwidth,
        else the first tuned parameter).
    ax : sequence of two Axes, optional

    Returns
    -------
    control.ControlPlot
    """
    data = _data(result)
    keys = [p["key"] for p in data["parameters"]]
    x = x or data["settings"].get("tracking") or keys[0]
    fig, axes = axes_for(ax, 2, 1, height=5.5, sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    others = [k for k in keys if k != x]
    lines = []
    for feasible, marker, label in ((True, "o", "meets every requirement"), (False, "x", "misses one")):
        pts = [p for p in data["explored"] if bool(p["feasible"]) == feasible and p["values"].get(x) is not None]
        xs = [p["values"][x] for p in pts]
        colour = [math.log(p["values"][others[0]]) for p in pts] if others else None
        for axis, field in ((top, "phase_margin_deg"), (bottom, "noise_gain")):
            ys = [p[field] if isinstance(p[field], (int, float)) else math.nan for p in pts]
            style = dict(marker=marker, linestyle="none", color="C0" if feasible else "C3", alpha=0.7, label=label)
            if colour is not None and feasible:
                lines.append(axis.scatter(xs, ys, c=colour, cmap="viridis", marker=marker, label=label))
            else:
                lines.extend(axis.plot(xs, ys, **style))
    chosen = data["values"]
    nominal = {r["key"]: r["nominal"] for r in data["requirements"] if r["scenario"] is None}
    for axis, field in ((top, "phase_margin_deg"), (bottom, "noise_gain")):
        value = next((p[field] for p in data["explored"]
                      if all(p["values"].get(k) == chosen.get(k) for k in keys)), nominal.get(field))
        if chosen.get(x) is not None and isinstance(value, (int, float)):
            lines.extend(axis.plot([chosen[x]], [value], marker="*", markersize=16, color="k", linestyle="none",
                                   label="chosen" if data["feasible"] else "closest miss"))
        limit = data["settings"]["requirements"].get(field)
        if limit is not None:
            lines.append(axis.axhline(limit, color="C3", linestyle="--", linewidth=1, label="requirement"))
    top.set_xscale("log")
    bottom.set_yscale("log")
    extra = f" (colour: log {others[0]})" if others else ""
    finish(top, None, "phase margin [deg]", f"What the tuning explored (nominal plant){extra}")
    finish(bottom, f"{x}", "noise gain to u [V/m]", legend=False)
    return plot_result(lines, axes, fig)
