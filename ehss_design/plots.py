"""Every figure of the toolkit, drawn from result objects (no computation here).

Each ``plot_*`` function takes result objects from the computing modules
(:mod:`~ehss_design.tracking`, :mod:`~ehss_design.closed_loop`,
:mod:`~ehss_design.simulation`, ...) and returns a :class:`matplotlib.figure.Figure`.
:func:`save_figure` writes a figure as SVG and PNG, atomically.
"""

import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["save_figure", "new_figure", "CONTROLLER_STYLE", "OBSERVER_STYLE",
           "plot_sweep_metric", "plot_metric_histograms", "plot_observer_poles"]

#: One look per controller / observer, shared by every figure.
CONTROLLER_STYLE = {
    "pid": {"color": "tab:gray", "label": "PID", "linestyle": "-."},
    "eso": {"color": "tab:orange", "label": "ESO-BSMC", "linestyle": "--"},
    "cfo": {"color": "tab:blue", "label": "CFO-BSMC", "linestyle": "-"},
}
OBSERVER_STYLE = {
    "eso": {"color": "tab:orange", "label": "ESO", "linestyle": "--"},
    "cfo": {"color": "tab:blue", "label": "CFO", "linestyle": "-"},
}


def new_figure(nrows=1, ncols=1, *, width=7.0, height=4.0, **kwargs):
    """A figure and axes of a consistent size (inches), constrained layout."""
    fig, axes = plt.subplots(nrows, ncols, figsize=(width, height), layout="constrained", **kwargs)
    return fig, axes


def save_figure(fig, directory, name, formats=("svg", "png"), dpi=150) -> list:
    """Write ``fig`` as ``DIR/name.svg`` and ``DIR/name.png`` (atomically); close it.

    Returns the list of written paths.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    try:
        for fmt in formats:
            target = directory / f"{name}.{fmt}"
            fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=f".{fmt}")
            os.close(fd)
            try:
                fig.savefig(tmp, format=fmt, dpi=dpi, metadata={"Date": None} if fmt == "svg" else None)
                os.replace(tmp, target)
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
            written.append(target)
    finally:
        plt.close(fig)
    return written


# Sections below: observer analysis (tracking), closed loop, simulation, sweeps.
# Add each figure function under its section; keep computation out of this module.


# ----------------------------------------------------------------------------- sweeps
# Figures of :mod:`ehss_design.sweep`: they take a :class:`~ehss_design.sweep.SweepResult`.

def _sweep_lines(result, controller):
    """Summary groups of ``controller`` split into lines over the bandwidth (one per gain combination)."""
    lines = {}
    for group in result.summary:
        if group.controller != controller:
            continue
        gains = tuple(sorted((k, v) for k, v in group.grid.items() if k != "bandwidth"))
        lines.setdefault(gains, []).append(group)
    for groups in lines.values():
        groups.sort(key=lambda g: g.grid.get("bandwidth", 0.0))
    return lines


def plot_sweep_metric(result, metric="mae", tradeoff="noise_gain"):
    """A metric against the observer bandwidth ``omega``, with the noise trade-off.

    Each observer-based controller is a line of the Monte Carlo mean of
    ``metric`` with its 5-95 % band (one line per combination of swept gains);
    PID (no observer) is a horizontal line. On a second axis, ``tradeoff``
    (by default the noise gain of the estimate) against ``omega``.

    Parameters
    ----------
    result : ehss_design.sweep.SweepResult
    metric : str
        A key of :data:`ehss_design.sweep.METRICS` (default ``"mae"``, eq 46 [m]).
    tradeoff : str or None
        Per-point quantity for the right axis; skipped when absent.
    """
    fig, ax = new_figure()
    right = None
    drawn = set()  # controllers whose trade-off line is drawn (it does not depend on the gains)
    for controller in ("cfo", "eso", "pid"):
        style = CONTROLLER_STYLE[controller]
        for gains, groups in _sweep_lines(result, controller).items():
            groups = [g for g in groups if metric in g.statistics]
            if not groups:
                continue
            label = style["label"] + ("" if not gains else " (" + ", ".join(f"{k}={v:g}" for k, v in gains) + ")")
            mean = [g.statistics[metric]["mean"] for g in groups]
            lo = [g.statistics[metric]["p5"] for g in groups]
            hi = [g.statistics[metric]["p95"] for g in groups]
            if controller == "pid":
                ax.axhline(mean[0], color=style["color"], linestyle=style["linestyle"], label=label)
                continue
            omega = [g.grid["bandwidth"] for g in groups]
            ax.plot(omega, mean, color=style["color"], linestyle=style["linestyle"], marker="o",
                    markersize=3, label=label)
            if any(h > l for h, l in zip(hi, lo)):
                ax.fill_between(omega, lo, hi, color=style["color"], alpha=0.15, linewidth=0)
            if tradeoff and all(tradeoff in g.statistics for g in groups) and controller not in drawn:
                drawn.add(controller)
                if right is None:
                    right = ax.twinx()
                    right.set_ylabel(tradeoff.replace("_", " "))
                    right.set_yscale("log")
                right.plot(omega, [g.statistics[tradeoff]["mean"] for g in groups], color=style["color"],
                           linestyle=":", label=f"{style['label']} {tradeoff.replace('_', ' ')}")
    ax.set_xlabel("observer bandwidth omega [rad/s]")
    ax.set_ylabel(f"{metric} (Monte Carlo mean, 5-95 %)")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if right is not None:
        h2, l2 = right.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    if handles:
        ax.legend(handles, labels, fontsize="small", loc="best")
    runs = result.settings.get("uncertainty", {}).get("draws", 0)
    ax.set_title(f"{metric} against bandwidth" + (f" ({runs} plants per point)" if runs else ""))
    return fig


def plot_metric_histograms(result, metric="mae", bandwidth=None, bins=30):
    """Histograms of a per-run metric (default MAE, eq 46) per controller.

    Parameters
    ----------
    result : ehss_design.sweep.SweepResult
    metric : str
    bandwidth : float, optional
        Only the runs at this bandwidth (PID: all its runs). Default: all runs
        of each controller pooled over the grid.
    bins : int
    """
    controllers = [c for c in ("pid", "eso", "cfo") if c in result.settings.get("controllers", ())]
    fig, axes = new_figure(len(controllers) or 1, 1, height=2.2 * max(len(controllers), 1), squeeze=False)
    for ax, controller in zip(axes[:, 0], controllers):
        style = CONTROLLER_STYLE[controller]
        values = [r[metric] for r in result.rows
                  if r["controller"] == controller and r["status"] == "ok"
                  and isinstance(r.get(metric), float) and r[metric] == r[metric]
                  and (bandwidth is None or controller == "pid" or r["grid"].get("bandwidth") == bandwidth)]
        failed = sum(1 for r in result.rows if r["controller"] == controller and r["status"] != "ok")
        if values:
            ax.hist(values, bins=bins, color=style["color"], alpha=0.8)
        note = f"{len(values)} runs" + (f", {failed} failed" if failed else "")
        ax.set_title(f"{style['label']}: {metric} ({note})", fontsize="medium")
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(metric + (f" at omega = {bandwidth:g} rad/s" if bandwidth is not None else ""))
    return fig


# ----------------------------------------------------------------------------- design report
# Figures of :mod:`ehss_design.report` that no analysis module draws.

def plot_observer_poles(stability, bandwidth=None):
    """Poles of the observers' estimation-error systems in the complex plane.

    Parameters
    ----------
    stability : dict
        Observer name (``"cfo"``, ``"eso"``) -> stability result of
        :func:`ehss_design.observers.check_stability` (its ``roots``), or a
        sequence of complex poles [rad/s].
    bandwidth : float, optional
        Observer bandwidth ``omega`` [rad/s]; drawn as a circle of radius ``omega``.
    """
    import numpy as np

    fig, ax = new_figure(width=6.0, height=4.0)
    markers = {"cfo": ("x", 9), "eso": ("+", 13)}
    for name, result in stability.items():
        roots = np.asarray([complex(r) for r in getattr(result, "roots", result)])
        style = OBSERVER_STYLE.get(name, {"color": None, "label": name})
        marker, size = markers.get(name, ("o", 6))
        ax.plot(roots.real, roots.imag, linestyle="none", marker=marker, markersize=size,
                markeredgewidth=1.8, color=style["color"], label=f"{style['label']} error poles")
    if bandwidth:
        theta = np.linspace(np.pi / 2, 3 * np.pi / 2, 200)
        ax.plot(bandwidth * np.cos(theta), bandwidth * np.sin(theta), color="0.7", linewidth=0.8,
                label=f"|s| = omega = {bandwidth:g} rad/s")
    ax.axvline(0.0, color="0.3", linewidth=0.8)
    ax.axhline(0.0, color="0.3", linewidth=0.8)
    ax.set_xlabel("real part [rad/s]")
    ax.set_ylabel("imaginary part [rad/s]")
    ax.set_title("Observer estimation-error poles")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return fig
