"""Figures of the error-tracking analysis (:mod:`ehss_design.analysis.tracking`): the CFO against the ESO.

Each function takes an :class:`~ehss_design.analysis.tracking.ObserverComparison`
(or, for :func:`noise_vs_bandwidth_plot`, its
:class:`~ehss_design.analysis.tracking.BandwidthSweep`), draws into ``ax`` (or
a new figure) and returns a :class:`control.ControlPlot`.
"""

import math

import numpy as np

from ehss_design.presentation.plots.base import axes_for, finish, observer_style, plot_result, save_figure

__all__ = ["tracking_bode_plot", "error_pole_zero_plot", "steady_state_error_plot", "noise_vs_bandwidth_plot",
           "TRACKING_PLOTS", "save_tracking_figures"]

_OBSERVERS = ("cfo", "eso")
_SENSOR_MARKER = {"x1": "o", "x2": "s", "x3": "^"}


def tracking_bode_plot(comparison, ax=None):
    """Bode magnitude and phase of ``E/F`` (left column) and ``Fhat/F`` (right column), CFO and ESO.

    Drawn with :func:`control.bode_plot` from the stored responses
    (:meth:`FrequencyResponse.data`); the analysis frequency is dotted.
    ``ax``: a 2 x 2 array (rows magnitude, phase; columns ``E/F``, ``Fhat/F``).
    """
    import control

    fig, axes = axes_for(ax, 2, 2, width=9.0, height=5.5)
    lines = []
    for observer in _OBSERVERS:
        result = getattr(comparison, observer)
        style = observer_style(observer)
        for col, which in enumerate(("error", "estimate")):
            cp = control.bode_plot(result.response.data(which), ax=axes[:, col:col + 1], dB=True, deg=True,
                                   wrap_phase=False, initial_phase=0.0, color=style["color"],
                                   linestyle=style["linestyle"], label=style["label"], title="",
                                   show_legend=False)
            lines += [line for cell in cp.lines.flat for line in cell]
    w = comparison.cfo.frequency
    for col, name in enumerate((r"$E/F = (f_u - \hat f_u)/f_u$", r"$\hat F/F$")):
        axes[0, col].set_title(name)
        for a in axes[:, col]:
            a.axvline(w, color="0.6", linewidth=0.8, linestyle=":")
            a.grid(True, which="both", alpha=0.3)
    axes[0, 1].set_ylabel("")
    axes[1, 1].set_ylabel("")
    axes[0, 1].legend(loc="lower left", fontsize="small")
    fig.suptitle(f"Estimation error and estimate, omega = {comparison.settings['bandwidth']:g} rad/s "
                 f"(dotted: {w:.4g} rad/s)")
    return plot_result(lines, axes, fig)


def _root_groups(roots, tol=1e-3):
    """Coincident roots (relative ``tol``) as ``[[root, multiplicity]]`` (for the labels only)."""
    groups = []
    for r in roots:
        for g in groups:
            if abs(r - g[0]) <= tol * max(1.0, abs(g[0])):
                g[1] += 1
                break
        else:
            groups.append([complex(r), 1])
    return groups


def error_pole_zero_plot(comparison, ax=None):
    """Pole-zero maps of ``E/F`` for the CFO (left) and the ESO (right), multiplicities labelled.

    Drawn with :func:`control.pole_zero_plot` from the analysis's poles and
    zeros; the multiplicity labels and the vertical extent (repeated roots come
    out of the root finder with tiny imaginary parts) are added here.
    ``ax``: two axes.
    """
    import control

    fig, axes = axes_for(ax, 1, 2, width=9.0, height=4.0)
    lines = []
    for a, observer in zip(axes[0], _OBSERVERS):
        result = getattr(comparison, observer)
        style = observer_style(observer)
        data = control.PoleZeroData(np.asarray(result.poles), np.asarray(result.zeros), sysname=style["label"])
        cp = control.pole_zero_plot(data, ax=a, color=style["color"], label=["poles"], title="", show_legend=False)
        lines += [line for cell in cp.lines.flat for line in (cell or [])]
        for roots in (result.poles, result.zeros):
            for root, count in _root_groups(roots):
                if count > 1:
                    a.annotate(f"x{count}", (root.real, root.imag), textcoords="offset points", xytext=(6, 6))
        a.axhline(0, color="0.7", linewidth=0.6)
        a.axvline(0, color="0.7", linewidth=0.6)
        every = list(result.poles) + list(result.zeros)
        span = max(max(abs(r.imag) for r in every), 0.3 * max(abs(r.real) for r in every), 1e-12)
        a.set_ylim(-1.25 * span, 1.25 * span)
        a.plot([], [], "o", color=style["color"], markerfacecolor="none", label="zeros")   # legend entry only
        finish(a, "real [rad/s]", "imaginary [rad/s]" if observer == "cfo" else None,
               f"{style['label']}: E/F, type {result.system_type}", legend_loc="upper left")
    return plot_result(lines, axes, fig)


def steady_state_error_plot(comparison, ax=None):
    """Steady-state estimation error against the order ``k`` of ``f_u = t^k/k!``.

    Hand-drawn (no python-control plot shows this): finite nonzero errors on a
    log axis; exact zeros and unbounded errors sit on the bottom and top edges,
    labelled ``0`` and ``inf``.
    """
    fig, axes = axes_for(ax, width=6.5, height=4.0)
    a = axes[0, 0]
    finite = [e for o in _OBSERVERS for e in getattr(comparison, o).steady_state_error if e != 0 and not math.isinf(e)]
    lo = min(finite) / 1e3 if finite else 1e-12
    hi = max(finite) * 1e3 if finite else 1.0
    lines = []
    for shift, observer in ((-0.1, "cfo"), (0.1, "eso")):
        result = getattr(comparison, observer)
        style = observer_style(observer)
        ks = [k + shift for k in range(len(result.steady_state_error))]
        ys = [lo if e == 0 else hi if math.isinf(e) else e for e in result.steady_state_error]
        lines += a.plot(ks, ys, marker="o", color=style["color"], linestyle=style["linestyle"],
                        label=f"{style['label']} (type {result.system_type})")
        for k, e, y in zip(ks, result.steady_state_error, ys):
            if e == 0 or math.isinf(e):
                a.annotate("0" if e == 0 else "inf", (k, y), textcoords="offset points",
                           xytext=(0, 6 if e == 0 else -12), ha="center", color=style["color"])
    a.set_yscale("log")
    a.set_ylim(lo / 3, hi * 3)
    a.set_xticks(range(len(comparison.cfo.steady_state_error)))
    finish(a, "order k of $f_u = t^k / k!$", r"steady-state $|f_u - \hat f_u|$ [m/s$^3$]",
           f"Steady-state estimation error, omega = {comparison.settings['bandwidth']:g} rad/s")
    return plot_result(lines, axes, fig)


def noise_vs_bandwidth_plot(sweep, ax=None):
    """Accuracy against noise over the observer bandwidth (a :class:`BandwidthSweep`).

    Hand-drawn (quantities against a design parameter, not a frequency
    response). Left: peak (H-infinity) gain from each sensor's noise to the
    estimate; right: ``|E/F|`` at the analysis frequency. ``ax``: two axes.
    """
    fig, axes = axes_for(ax, 1, 2, width=10.0, height=4.0)
    left, right = axes[0]
    lines = []
    for observer, channels in sweep.noise_peak_gain.items():
        style = observer_style(observer)
        for sensor, values in channels.items():
            lines += left.loglog(sweep.bandwidth, values, color=style["color"], linestyle=style["linestyle"],
                                 marker=_SENSOR_MARKER.get(sensor, "."), markersize=4, markevery=4,
                                 label=f"{style['label']} {sensor}")
        lines += right.loglog(sweep.bandwidth, sweep.error_gain[observer], color=style["color"],
                              linestyle=style["linestyle"], label=style["label"])
    finish(left, "bandwidth omega [rad/s]", r"peak $|\hat f_u / n|$ [(m/s$^3$) per sensor unit]",
           "noise to estimate (H-infinity)")
    finish(right, "bandwidth omega [rad/s]", f"|E/F| at {sweep.frequency:.4g} rad/s", "estimation error gain")
    for a in (left, right):
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"Accuracy against noise, pattern {sweep.pattern}")
    return plot_result(lines, axes, fig)


#: Figure name -> (plot function, what it takes: ``"comparison"`` or ``"sweep"``), in the report's order.
TRACKING_PLOTS = {
    "tracking_bode": (tracking_bode_plot, "comparison"),
    "tracking_pole_zero": (error_pole_zero_plot, "comparison"),
    "tracking_steady_state_error": (steady_state_error_plot, "comparison"),
    "tracking_noise_vs_bandwidth": (noise_vs_bandwidth_plot, "sweep"),
}


def save_tracking_figures(comparison, directory) -> list:
    """Draw and save the error-tracking figures as ``DIR/<name>.{svg,png}`` (the sweep's only when the
    comparison has one); returns the paths."""
    written = []
    for name, (draw, kind) in TRACKING_PLOTS.items():
        source = comparison if kind == "comparison" else comparison.sweep
        if source is not None:
            written += save_figure(draw(source), directory, name)
    return written
