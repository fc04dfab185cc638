"""Figures of the sweeps (:mod:`ehss_design.studies.sweep`): a metric against the bandwidth, and its spread.

Both functions take a :class:`~ehss_design.studies.sweep.SweepResult` and are
hand-drawn: they show Monte Carlo statistics against a design parameter,
which no python-control plot does.
"""

import math


from ehss_design.presentation.plots.base import axes_for, controller_style, finish, plot_result, save_figure

__all__ = ["sweep_metric_plot", "metric_histogram_plot", "save_sweep_figures"]

#: The design key of the bandwidth axis (``ehss_design.studies.spec.BANDWIDTH_AXIS``; not imported here so
#: that importing the plots loads no computing layer).
_BANDWIDTH = "observer.bandwidth"


def _controllers(result) -> list:
    names = list(result.settings.get("controllers") or ())
    for g in result.summary:
        if g.controller not in names:
            names.append(g.controller)
    return names


def _lines(result, controller) -> dict:
    """The controller's summary groups as lines over the bandwidth: ``{other grid values: [groups]}``."""
    lines = {}
    for group in result.summary:
        if group.controller != controller:
            continue
        others = tuple(sorted((k, v) for k, v in group.grid.items() if k != _BANDWIDTH and v is not None))
        lines.setdefault(others, []).append(group)
    for groups in lines.values():
        groups.sort(key=lambda g: -math.inf if g.grid.get(_BANDWIDTH) is None else g.grid[_BANDWIDTH])
    return lines


#: Axis labels of the per-point quantities drawn as the trade-off.
_TRADEOFF_LABELS = {"estimate_noise_gain": "peak gain x1 noise -> estimate [(m/s$^3$)/m]",
                    "noise_gain": "peak gain x1 noise -> u [V/m]"}


def _short(key: str) -> str:
    return key.split(".", 1)[-1]


def sweep_metric_plot(result, metric="mae", tradeoff="estimate_noise_gain", log=True, ax=None, *, ylabel=None):
    """A metric against the observer bandwidth ``omega``, with the noise trade-off on a second axis.

    Each controller whose gains follow the bandwidth is a line of the Monte
    Carlo mean of ``metric`` with its 5-95 % band (one line per combination of
    the other swept keys); a controller whose gains do not (PID) is a
    horizontal line. On a twin axis (part of the figure, not of the returned
    ``axes``), ``tradeoff`` -- by default the peak gain from position-sensor
    noise to the estimate -- against ``omega``, dotted.

    Parameters
    ----------
    result : SweepResult
    metric : str
        A summarised value (:data:`~ehss_design.studies.sweep.METRICS` or a per-point quantity).
    tradeoff : str or None
        Per-point value of the twin axis; skipped where absent.
    log : bool
        Logarithmic metric axis (``False`` for margins).
    ax : matplotlib Axes, optional
    ylabel : str, optional
        Label of the metric axis (default: the metric, "Monte Carlo mean, 5-95 %").
    """
    fig, axes = axes_for(ax)
    a = axes[0, 0]
    right = None
    lines = []
    for controller in _controllers(result):
        style = controller_style(controller)
        traded = False
        for others, groups in _lines(result, controller).items():
            groups = [g for g in groups if metric in g.statistics]
            if not groups:
                continue
            label = style["label"] + ("" if not others else " (" + ", ".join(f"{_short(k)}={v:g}"
                                                                             for k, v in others) + ")")
            mean = [g.statistics[metric]["mean"] for g in groups]
            omega = [g.grid.get(_BANDWIDTH) for g in groups]
            if all(w is None for w in omega):
                lines.append(a.axhline(mean[0], color=style["color"], linestyle=style["linestyle"], label=label))
                continue
            lo = [g.statistics[metric]["p5"] for g in groups]
            hi = [g.statistics[metric]["p95"] for g in groups]
            lines += a.plot(omega, mean, color=style["color"], linestyle=style["linestyle"], marker="o",
                            markersize=3, label=label)
            if any(h > low for h, low in zip(hi, lo)):
                a.fill_between(omega, lo, hi, color=style["color"], alpha=0.15, linewidth=0)
            if tradeoff and not traded and all(tradeoff in g.statistics for g in groups):
                traded = True
                if right is None:
                    right = a.twinx()
                    right.set_ylabel(_TRADEOFF_LABELS.get(tradeoff, tradeoff.replace("_", " ")))
                    right.set_yscale("log")
                lines += right.plot(omega, [g.statistics[tradeoff]["mean"] for g in groups], color=style["color"],
                                    linestyle=":", label=f"{style['label']} {tradeoff.replace('_', ' ')}")
    if log and lines:
        a.set_yscale("log")
    draws = result.settings.get("draws_per_point") or 0
    finish(a, "observer bandwidth omega [rad/s]", ylabel or f"{metric} (Monte Carlo mean, 5-95 %)",
           f"{metric} against bandwidth" + (f" ({draws} plants per point)" if draws > 1 else ""), legend=False)
    a.grid(True, which="both", alpha=0.3)
    handles, labels = a.get_legend_handles_labels()
    if right is not None:
        more, names = right.get_legend_handles_labels()
        handles, labels = handles + more, labels + names
    if handles:
        if ax is None:   # below the axes of a figure of its own: the curves span the whole plot
            fig.legend(handles, labels, fontsize="small", loc="outside lower center", ncols=3)
        else:
            a.legend(handles, labels, fontsize="small", loc="best")
    return plot_result(lines, axes, fig)


def _at(row, point) -> bool:
    """Whether a run belongs to ``point`` (None: every run; a number: that bandwidth; a dict: those grid values)."""
    if point is None:
        return True
    wanted = {_BANDWIDTH: point} if not isinstance(point, dict) else point
    grid = row.get("grid") or {}
    for key, value in wanted.items():
        have = grid.get(_BANDWIDTH if key == "bandwidth" else key)
        if have is not None and float(have) != float(value):
            return False
    return True


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def metric_histogram_plot(result, metric="mae", point=None, bins=30, ax=None):
    """Histograms of a per-run metric, one row per controller.

    Parameters
    ----------
    result : SweepResult
    metric : str
    point : float or dict, optional
        Which runs: ``None`` -- every finished run of each controller, pooled
        over its grid points; a number -- the runs at that observer bandwidth;
        a dict ``{axis key: value}`` -- the runs at those grid values. A
        controller whose gains do not depend on an axis (grid value ``None``)
        keeps all its runs along it.
    bins : int
    ax : array of Axes, optional
        One per controller of the sweep.
    """
    controllers = _controllers(result)
    fig, axes = axes_for(ax, max(len(controllers), 1), 1, height=2.2 * max(len(controllers), 1))
    lines = []
    for a, controller in zip(axes[:, 0], controllers):
        style = controller_style(controller)
        rows = [r for r in result.rows if r["controller"] == controller and _at(r, point)]
        values = [r[metric] for r in rows if r["status"] == "ok" and _finite(r.get(metric))]
        failed = sum(1 for r in rows if r["status"] != "ok")
        if values:
            _, _, patches = a.hist(values, bins=bins, color=style["color"], alpha=0.8, label=style["label"])
            lines += list(patches)
        points = len({r["point"] for r in rows})
        note = f"{len(values)} runs" + (f", {failed} failed" if failed else "") + \
            (f", pooled over {points} grid points" if points > 1 else "")
        finish(a, None, "runs", legend=False)
        a.set_title(f"{style['label']}: {metric} ({note})", fontsize="medium")
    if isinstance(point, dict):
        where = ", ".join(f"{_short(k)} = {v:g}" for k, v in point.items())
    else:
        where = "" if point is None else f"omega = {point:g} rad/s"
    axes[-1, 0].set_xlabel(metric + (f" at {where}" if where else ""))
    return plot_result(lines, axes, fig)


def save_sweep_figures(result, directory, bandwidth=None, metric="mae") -> list:
    """Draw and save the sweep figures: ``sweep_<metric>``, ``sweep_stability_margin`` (when the margins
    were computed) and ``sweep_<metric>_histograms`` at ``bandwidth`` (default: every run); returns the paths."""
    written = save_figure(sweep_metric_plot(result, metric), directory, f"sweep_{metric}")
    if any("stability_margin" in g.statistics for g in result.summary):
        written += save_figure(sweep_metric_plot(result, "stability_margin", tradeoff=None, log=False,
                                                 ylabel="disk margin alpha (linearised loop at u, nominal plant)"),
                               directory, "sweep_stability_margin")
    written += save_figure(metric_histogram_plot(result, metric, point=bandwidth), directory,
                           f"sweep_{metric}_histograms")
    return written
