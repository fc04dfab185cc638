"""Every figure of the toolkit, drawn from result objects (no computation here).

Each ``plot_*`` function takes result objects from the computing modules
(:mod:`~ehss_design.analysis.tracking`, :mod:`~ehss_design.analysis.closed_loop`,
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


def _label_axes(ax, xlabel, ylabel, title, legend_loc="best", legend_size=None) -> None:
    """Axis labels, title, legend and the light grid of a single plot."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc=legend_loc, fontsize=legend_size)
    ax.grid(True, alpha=0.3)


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


# ----------------------------------------------------------------------------- observer analysis
# Figures of :mod:`ehss_design.analysis.tracking`: they take an ObserverComparison or a BandwidthSweep.

__all__ += ["plot_tracking_bode", "plot_error_pole_zero", "plot_steady_state_error",
            "plot_noise_vs_bandwidth", "TRACKING_FIGURES"]

_SENSOR_MARKER = {"x1": "o", "x2": "s", "x3": "^"}


def plot_tracking_bode(comparison):
    """Bode magnitude and phase of ``E/F`` (left) and ``Fhat/F`` (right), CFO and ESO.

    Drawn with python-control's ``bode_plot`` from the stored responses; the
    analysis frequency is marked.
    """
    import control

    fig, axes = new_figure(2, 2, width=9.0, height=5.5, sharex=True)
    for observer in ("cfo", "eso"):
        result = getattr(comparison, observer)
        style = OBSERVER_STYLE[observer]
        for col, which in enumerate(("error", "estimate")):
            control.bode_plot(result.response.data(which), ax=axes[:, col:col + 1], dB=True, deg=True,
                              wrap_phase=False, initial_phase=0.0, color=style["color"],
                              linestyle=style["linestyle"],
                              label=style["label"], title="", legend_loc=False)
    w = comparison.cfo.frequency
    for col, name in enumerate(("E/F = (f_u - fhat_u)/f_u", "Fhat/F")):
        axes[0, col].set_title(name)
        for ax in axes[:, col]:
            ax.axvline(w, color="0.6", linewidth=0.8, linestyle=":")
        axes[1, col].set_xlabel("frequency [rad/s]")
    axes[0, 0].set_ylabel("magnitude [dB]")
    axes[1, 0].set_ylabel("phase [deg]")
    axes[0, 1].set_ylabel("")
    axes[1, 1].set_ylabel("")
    axes[0, 1].legend(loc="lower left")
    fig.suptitle(f"Estimation error and estimate, omega = {comparison.settings['bandwidth']:g} rad/s "
                 f"(dotted: {w:.4g} rad/s)")
    return fig


def _root_groups(roots, tol=1e-3):
    """Coincident roots (relative ``tol``) as ``[(root, multiplicity)]`` (for labels only)."""
    groups = []
    for r in roots:
        for g in groups:
            if abs(r - g[0]) <= tol * max(1.0, abs(g[0])):
                g[1] += 1
                break
        else:
            groups.append([complex(r), 1])
    return groups


def plot_error_pole_zero(comparison):
    """Pole-zero maps of ``E/F`` for the CFO and the ESO (multiplicities labelled)."""
    fig, axes = new_figure(1, 2, width=9.0, height=4.0)
    for ax, observer in zip(axes, ("cfo", "eso")):
        result = getattr(comparison, observer)
        style = OBSERVER_STYLE[observer]
        for roots, marker, kind in ((result.poles, "x", "pole"), (result.zeros, "o", "zero")):
            groups = _root_groups(roots)
            ax.scatter([g[0].real for g in groups], [g[0].imag for g in groups], marker=marker,
                       s=60, color=style["color"], facecolors="none" if marker == "o" else None,
                       label=f"{kind}s")
            for root, count in groups:
                if count > 1:
                    ax.annotate(f"x{count}", (root.real, root.imag), textcoords="offset points",
                                xytext=(6, 6))
        ax.axhline(0, color="0.7", linewidth=0.6)
        ax.axvline(0, color="0.7", linewidth=0.6)
        # repeated roots come out of the root finder with tiny imaginary parts:
        # keep the imaginary axis at least a third of the real extent
        every = list(result.poles) + list(result.zeros)
        span = max(max(abs(r.imag) for r in every), 0.3 * max(abs(r.real) for r in every), 1e-12)
        ax.set_ylim(-1.25 * span, 1.25 * span)
        ax.set_title(f"{style['label']}: E/F, type {result.system_type}")
        ax.set_xlabel("real [rad/s]")
        ax.legend(loc="upper left")
    axes[0].set_ylabel("imaginary [rad/s]")
    return fig


def plot_steady_state_error(comparison):
    """Steady-state estimation error against the order ``k`` of ``f_u = t^k/k!``.

    Finite nonzero errors on a log axis; exact zeros and unbounded errors are
    drawn on the bottom and top edges and labelled ``0`` and ``inf``.
    """
    import math

    fig, ax = new_figure(width=6.5, height=4.0)
    finite = [e for o in ("cfo", "eso") for e in getattr(comparison, o).steady_state_error
              if e != 0 and not math.isinf(e)]
    lo = min(finite) / 1e3 if finite else 1e-12
    hi = max(finite) * 1e3 if finite else 1.0
    for shift, observer in ((-0.1, "cfo"), (0.1, "eso")):
        result = getattr(comparison, observer)
        style = OBSERVER_STYLE[observer]
        ks = [k + shift for k in range(len(result.steady_state_error))]
        ys = [lo if e == 0 else hi if math.isinf(e) else e for e in result.steady_state_error]
        ax.plot(ks, ys, marker="o", color=style["color"], linestyle=style["linestyle"],
                label=f"{style['label']} (type {result.system_type})")
        for k, e, y in zip(ks, result.steady_state_error, ys):
            if e == 0 or math.isinf(e):
                ax.annotate("0" if e == 0 else "inf", (k, y), textcoords="offset points",
                            xytext=(0, 6 if e == 0 else -12), ha="center", color=style["color"])
    ax.set_yscale("log")
    ax.set_ylim(lo / 3, hi * 3)
    ax.set_xticks(range(len(comparison.cfo.steady_state_error)))
    ax.set_xlabel("order k of f_u = t^k / k!")
    ax.set_ylabel("steady-state |f_u - fhat_u| [m/s^3]")
    ax.set_title(f"Steady-state estimation error, omega = {comparison.settings['bandwidth']:g} rad/s")
    ax.legend()
    return fig


def plot_noise_vs_bandwidth(sweep):
    """Accuracy against noise over the bandwidth: noise peak gains and error gain.

    Left: H-infinity gain from each sensor's noise to the estimate; right:
    ``|E/F|`` at the analysis frequency.
    """
    fig, (left, right) = new_figure(1, 2, width=10.0, height=4.0)
    for observer, channels in sweep.noise_peak_gain.items():
        style = OBSERVER_STYLE[observer]
        for sensor, values in channels.items():
            left.loglog(sweep.bandwidth, values, color=style["color"], linestyle=style["linestyle"],
                        marker=_SENSOR_MARKER.get(sensor, "."), markersize=4, markevery=4,
                        label=f"{style['label']} {sensor}")
        right.loglog(sweep.bandwidth, sweep.error_gain[observer], color=style["color"],
                     linestyle=style["linestyle"], label=style["label"])
    left.set_xlabel("bandwidth omega [rad/s]")
    left.set_ylabel("peak |fhat_u / n| [(m/s^3) per sensor unit]")
    left.set_title("noise to estimate (H-infinity)")
    left.legend(fontsize="small")
    right.set_xlabel("bandwidth omega [rad/s]")
    right.set_ylabel(f"|E/F| at {sweep.frequency:.4g} rad/s")
    right.set_title("estimation error gain")
    right.legend()
    fig.suptitle(f"Accuracy against noise, pattern {sweep.pattern}")
    return fig


#: Figure name -> (function, which result it takes: "comparison" or "sweep").
TRACKING_FIGURES = {
    "tracking_bode": (plot_tracking_bode, "comparison"),
    "tracking_pole_zero": (plot_error_pole_zero, "comparison"),
    "tracking_steady_state_error": (plot_steady_state_error, "comparison"),
    "tracking_noise_vs_bandwidth": (plot_noise_vs_bandwidth, "sweep"),
}


# ----------------------------------------------------------------------------- closed loop
# Figures of :mod:`ehss_design.analysis.closed_loop`: they take {controller: ClosedLoopAnalysis}
# (or one ClosedLoopAnalysis) and draw the three controllers on shared axes.

__all__ += ["plot_closed_loop_bode", "plot_closed_loop_nyquist", "plot_closed_loop_responses",
            "plot_sampling", "plot_eigenvalues", "CLOSED_LOOP_FIGURES"]


def _analyses(results):
    """``{controller: ClosedLoopAnalysis}`` from a dict, a list or a single analysis."""
    if isinstance(results, dict):
        return results
    if isinstance(results, (list, tuple)):
        return {r.controller: r for r in results}
    return {results.controller: results}


def _db_of(values):
    import numpy as np

    return 20.0 * np.log10(np.abs(values))


def plot_closed_loop_bode(results):
    """Bode plot of the loop transfer function ``L(jw)`` broken at the plant input ``u``.

    Magnitude [dB] and unwrapped phase [deg]; the gain crossovers are marked.
    """
    import numpy as np

    fig, (ax_mag, ax_ph) = new_figure(2, 1, width=7.5, height=5.5, sharex=True)
    for controller, r in _analyses(results).items():
        style = CONTROLLER_STYLE[controller]
        c = r.curves
        ax_mag.semilogx(c.frequency, _db_of(c.loop), color=style["color"], linestyle=style["linestyle"],
                        label=style["label"])
        ax_ph.semilogx(c.frequency, np.degrees(np.unwrap(np.angle(c.loop))), color=style["color"],
                       linestyle=style["linestyle"])
        for wc in r.margins.gain_crossover_frequencies:
            ax_mag.axvline(wc, color=style["color"], linewidth=0.7, linestyle=":")
    ax_mag.axhline(0.0, color="0.5", linewidth=0.8)
    ax_mag.set_ylabel("|L| [dB]")
    ax_ph.set_ylabel("phase of L [deg]")
    ax_ph.set_xlabel("frequency [rad/s]")
    ax_mag.set_title("Loop transfer function at the plant input u")
    ax_mag.legend(loc="best", fontsize="small")
    for ax in (ax_mag, ax_ph):
        ax.grid(True, which="both", alpha=0.3)
    return fig


def plot_closed_loop_nyquist(results, limit=3.0):
    """Nyquist plot of ``L(jw)`` (and its mirror) near the critical point -1.

    The circle of radius ``min |1 + L|`` (the modulus margin ``1/Ms``) around -1
    is drawn per controller; the view is limited to ``|Re|, |Im| <= limit``.
    """
    import numpy as np

    fig, ax = new_figure(1, 1, width=6.0, height=5.5)
    theta = np.linspace(0.0, 2.0 * np.pi, 200)
    for controller, r in _analyses(results).items():
        style = CONTROLLER_STYLE[controller]
        L = r.curves.loop
        ax.plot(L.real, L.imag, color=style["color"], linestyle=style["linestyle"],
                label=f"{style['label']} (N = {r.margins.nyquist_encirclements}, P = {r.margins.open_loop_rhp_poles})")
        ax.plot(L.real, -L.imag, color=style["color"], linestyle=style["linestyle"], alpha=0.35)
        rm = r.margins.modulus_margin
        ax.plot(-1.0 + rm * np.cos(theta), rm * np.sin(theta), color=style["color"], linewidth=0.7, linestyle=":")
    ax.plot([-1.0], [0.0], marker="+", color="k", markersize=10)
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_aspect("equal")
    _label_axes(ax, "Re L(jw)", "Im L(jw)", "Nyquist plot of L (dotted: circle of radius 1/Ms around -1)",
                legend_loc="lower left", legend_size="small")
    return fig


def plot_closed_loop_responses(results):
    """Closed-loop frequency responses: reference to ``x1`` and load force ``f_d`` to ``e1``.

    ``x1/x_d`` includes the reference derivatives fed to the controllers; ``e1 = x1 - x_d``.
    """
    import numpy as np

    fig, (ax_ref, ax_load) = new_figure(1, 2, width=10.0, height=4.2, sharex=True)
    for controller, r in _analyses(results).items():
        style = CONTROLLER_STYLE[controller]
        c = r.curves
        kw = dict(color=style["color"], linestyle=style["linestyle"], label=style["label"])
        ax_ref.semilogx(c.frequency, _db_of(c.reference_to_position), **kw)
        ax_load.semilogx(c.frequency, _db_of(c.load_to_error), **kw)
    ax_ref.set_title("reference x_d -> position x1")
    ax_ref.set_ylabel("|x1 / x_d| [dB]")
    peaks = [float(np.max(_db_of(r.curves.load_to_error))) for r in _analyses(results).values()]
    # below ~1e-12 of the peak the computed response is round-off (the CFO's is ~ s^5 at low frequency)
    ax_load.set_ylim(bottom=max(peaks) - 240.0)
    ax_load.set_title("load force f_d -> tracking error e1")
    ax_load.set_ylabel("|e1 / f_d| [dB re 1 m/N]")
    for ax in (ax_ref, ax_load):
        ax.set_xlabel("frequency [rad/s]")
        ax.grid(True, which="both", alpha=0.3)
    ax_ref.legend(loc="best", fontsize="small")
    return fig


def plot_sampling(results):
    """Sampled-data check: spectral radius and phase margin of the sampled loop against ``Ts``."""
    fig, (ax_r, ax_pm) = new_figure(2, 1, width=7.5, height=5.5, sharex=True)
    required = None
    for controller, r in _analyses(results).items():
        style = CONTROLLER_STYLE[controller]
        s = r.sampling
        if s is None:          # analysed without the sampled-data check
            continue
        required = s.min_phase_margin_deg
        ax_r.semilogx(s.periods, s.spectral_radius, color=style["color"], linestyle=style["linestyle"],
                      marker=".", label=style["label"])
        ax_pm.semilogx(s.periods, s.phase_margin_deg, color=style["color"], linestyle=style["linestyle"],
                       marker=".")
        if s.max_stable_period_s:
            ax_r.axvline(s.max_stable_period_s, color=style["color"], linewidth=0.7, linestyle=":")
        if s.max_period_for_phase_margin_s:
            ax_pm.axvline(s.max_period_for_phase_margin_s, color=style["color"], linewidth=0.7, linestyle=":")
    ax_r.axhline(1.0, color="0.5", linewidth=0.8)
    ax_r.set_yscale("log")
    ax_r.set_ylabel("spectral radius")
    ax_r.set_title("Sampled controller and observer (ZOH): stability against Ts")
    if required is not None:
        ax_pm.axhline(required, color="0.5", linewidth=0.8)
    ax_pm.set_ylabel("phase margin [deg]")
    ax_pm.set_xlabel("sampling period Ts [s]")
    ax_r.legend(loc="best", fontsize="small")
    for ax in (ax_r, ax_pm):
        ax.grid(True, which="both", alpha=0.3)
    return fig


def plot_eigenvalues(results):
    """Designed (crosses) against linearised (circles) closed-loop eigenvalues."""
    fig, ax = new_figure(1, 1, width=7.0, height=5.0)
    for controller, r in _analyses(results).items():
        style = CONTROLLER_STYLE[controller]
        d = [complex(z) for z in r.designed_eigenvalues]
        e = [complex(z) for z in r.eigenvalues]
        ax.scatter([z.real for z in d], [z.imag for z in d], marker="x", color=style["color"],
                   label=f"{style['label']} designed")
        ax.scatter([z.real for z in e], [z.imag for z in e], marker="o", facecolors="none",
                   edgecolors=style["color"], label=f"{style['label']} linearised")
    ax.axvline(0.0, color="0.5", linewidth=0.8)
    _label_axes(ax, "real part [1/s]", "imaginary part [rad/s]", "Closed-loop eigenvalues: designed vs linearised",
                legend_size="small")
    return fig


#: Figure name -> function, for {controller: ClosedLoopAnalysis}.
CLOSED_LOOP_FIGURES = {
    "closed_loop_bode": plot_closed_loop_bode,
    "closed_loop_nyquist": plot_closed_loop_nyquist,
    "closed_loop_responses": plot_closed_loop_responses,
    "sampling": plot_sampling,
    "closed_loop_eigenvalues": plot_eigenvalues,
}


# ----------------------------------------------------------------------------- sweeps
# Figures of :mod:`ehss_design.studies.sweep`: they take a :class:`~ehss_design.studies.sweep.SweepResult`.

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


def plot_sweep_metric(result, metric="mae", tradeoff="noise_gain", log=True, ylabel=None):
    """A metric against the observer bandwidth ``omega``, with the noise trade-off.

    Each observer-based controller is a line of the Monte Carlo mean of
    ``metric`` with its 5-95 % band (one line per combination of swept gains);
    PID (no observer) is a horizontal line. On a second axis, ``tradeoff``
    (by default the noise gain of the estimate) against ``omega``.

    Parameters
    ----------
    result : ehss_design.studies.sweep.SweepResult
    metric : str
        A key of :data:`ehss_design.studies.sweep.METRICS` (default ``"mae"``, eq 46 [m]).
    tradeoff : str or None
        Per-point quantity for the right axis; skipped when absent.
    log : bool
        Logarithmic metric axis (default); ``False`` for margins.
    ylabel : str, optional
        Label of the metric axis (default: the metric, "Monte Carlo mean, 5-95 %").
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
                    right.set_ylabel("peak gain x1 noise -> estimate [(m/s^3)/m]" if tradeoff == "noise_gain"
                                     else tradeoff.replace("_", " "))
                    right.set_yscale("log")
                right.plot(omega, [g.statistics[tradeoff]["mean"] for g in groups], color=style["color"],
                           linestyle=":", label=f"{style['label']} {tradeoff.replace('_', ' ')}")
    ax.set_xlabel("observer bandwidth omega [rad/s]")
    ax.set_ylabel(ylabel or f"{metric} (Monte Carlo mean, 5-95 %)")
    if log:
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if right is not None:
        h2, l2 = right.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    if handles:  # below the axes: the curves span the whole plot
        fig.legend(handles, labels, fontsize="small", loc="outside lower center", ncols=3)
    runs = result.settings.get("uncertainty", {}).get("draws", 0)
    ax.set_title(f"{metric} against bandwidth" + (f" ({runs} plants per point)" if runs else ""))
    return fig


def plot_metric_histograms(result, metric="mae", bandwidth=None, bins=30):
    """Histograms of a per-run metric (default MAE, eq 46) per controller.

    Parameters
    ----------
    result : ehss_design.studies.sweep.SweepResult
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
        failed = sum(1 for r in result.rows if r["controller"] == controller and r["status"] != "ok"
                     and (bandwidth is None or controller == "pid" or r["grid"].get("bandwidth") == bandwidth))
        if values:
            ax.hist(values, bins=bins, color=style["color"], alpha=0.8)
        points = len({r["point"] for r in result.rows if r["controller"] == controller})
        pooled = bandwidth is None and points > 1
        note = f"{len(values)} runs" + (f", {failed} failed" if failed else "") + \
            (f", pooled over {points} grid points" if pooled else "")
        ax.set_title(f"{style['label']}: {metric} ({note})", fontsize="medium")
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(metric + (f" at omega = {bandwidth:g} rad/s" if bandwidth is not None else ""))
    return fig


# ----------------------------------------------------------------------------- design report
# Figures of :mod:`ehss_design.presentation.report` that no analysis module draws.

def plot_observer_poles(stability, bandwidth=None):
    """Poles of the observers' estimation-error systems in the complex plane.

    Parameters
    ----------
    stability : dict
        Observer name (``"cfo"``, ``"eso"``) -> stability result of
        :func:`ehss_design.design.observers.check_stability` (its ``roots``), or a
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
    _label_axes(ax, "real part [rad/s]", "imaginary part [rad/s]", "Observer estimation-error poles",
                legend_size="small")
    return fig


# ----------------------------------------------------------------------------- simulation
# Figures of :mod:`ehss_design.simulation` (the equivalents of the paper's Figures 3-10):
# they take a SimulationSet or a dict {controller: SimulationResult}.

__all__ += ["plot_simulation_tracking", "plot_simulation_error", "plot_simulation_estimation",
            "plot_simulation_control", "save_simulation_figures", "SIMULATION_FIGURES"]

#: Figure kind -> the paper's figure number for (Case 1, Case 2).
SIMULATION_FIGURES = {"tracking": (3, 7), "error": (4, 8), "estimation": (5, 9), "control": (6, 10)}


def _envelope(t, y, max_points=6000):
    """Display thinning: keep each bin's minimum and maximum so peaks survive (drawing only)."""
    import numpy as np

    n = len(t)
    if n <= max_points:
        return t, y
    k = int(-(-n // (max_points // 2)))
    m = n // k * k
    yb = y[:m].reshape(-1, k)
    rows = np.arange(yb.shape[0]) * k
    lo, hi = rows + yb.argmin(axis=1), rows + yb.argmax(axis=1)
    idx = np.sort(np.concatenate([lo, hi, np.arange(m, n)]))
    return t[idx], y[idx]


def _line(ax, t, y, **style):
    import numpy as np

    ax.plot(*_envelope(np.asarray(t), np.asarray(y)), **style)


def _simulation_runs(runs):
    results = getattr(runs, "results", runs)
    order = [c for c in ("pid", "eso", "cfo") if c in results]
    return [results[c] for c in order]


def _case_title(runs, what):
    first = _simulation_runs(runs)[0]
    return f"{what} ({first.scenario.name})"


def _controller_lines(ax, items, signal):
    """One line per controller run: ``signal(run)`` against time, in the controller's style."""
    for r in items:
        _line(ax, r.time, signal(r), **CONTROLLER_STYLE[r.controller], linewidth=1.0)


def _finish_time_axes(ax, runs, ylabel, what):
    """Labels, case title, legend and grid of a single-axes time plot of the simulation figures."""
    _label_axes(ax, "time $t$ [s]", ylabel, _case_title(runs, what))


def plot_simulation_tracking(runs):
    """Reference ``x_d`` and position ``x1`` of every controller (Figures 3 and 7)."""
    fig, ax = new_figure()
    items = _simulation_runs(runs)
    _line(ax, items[0].time, items[0].reference * 1e3, color="black", linewidth=2.5, alpha=0.35,
            label="reference $x_d$")
    _controller_lines(ax, items, lambda r: r.position * 1e3)
    _finish_time_axes(ax, runs, "position $x_1$ [mm]", "Tracking performance")
    return fig


def plot_simulation_error(runs):
    """Tracking error ``e1 = x1 - x_d`` of every controller (Figures 4 and 8), symlog scale."""
    fig, ax = new_figure()
    items = _simulation_runs(runs)
    smallest = min(max(r.metrics.mae, 1e-12) for r in items) / 10
    _controller_lines(ax, items, lambda r: r.error)
    ax.set_yscale("symlog", linthresh=smallest)
    _finish_time_axes(ax, runs, "tracking error $e_1$ [m] (symlog)", "Tracking errors")
    return fig


def plot_simulation_estimation(runs):
    """True lumped disturbance ``f_u`` against the CFO and ESO estimates (Figures 5 and 9)."""
    items = [r for r in _simulation_runs(runs) if r.controller in ("cfo", "eso")]
    fig, axes = new_figure(2, 1, height=5.5, sharex=True)
    for r in items:
        _line(axes[0], r.time, r.disturbance, color="black", linewidth=2.5, alpha=0.25,
                     label=f"true $f_u$ ({OBSERVER_STYLE[r.controller]['label']} loop)")
        _line(axes[0], r.time, r.estimate, **OBSERVER_STYLE[r.controller], linewidth=1.0)
        _line(axes[1], r.time, r.disturbance - r.estimate, **OBSERVER_STYLE[r.controller], linewidth=1.0)
    axes[0].set_ylabel(r"$f_u$, $\hat f_u$ [m/s$^3$]")
    axes[1].set_ylabel(r"$f_u - \hat f_u$ [m/s$^3$] (symlog)")
    if items:
        axes[1].set_yscale("symlog", linthresh=1.0)
    axes[1].set_xlabel("time $t$ [s]")
    axes[0].set_title(_case_title(runs, "Estimation of the lumped disturbance"))
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    return fig


def plot_simulation_control(runs):
    """Applied valve command ``u`` of every controller (Figures 6 and 10)."""
    fig, ax = new_figure()
    _controller_lines(ax, _simulation_runs(runs), lambda r: r.control)
    _finish_time_axes(ax, runs, "control input $u$ [V]", "Control input")
    return fig


def save_simulation_figures(runs, directory) -> list:
    """Draw and save the four simulation figures as ``DIR/<scenario>_<kind>.{svg,png}``."""
    draw = {"tracking": plot_simulation_tracking, "error": plot_simulation_error,
            "estimation": plot_simulation_estimation, "control": plot_simulation_control}
    name = _simulation_runs(runs)[0].scenario.name
    written = []
    for kind, fn in draw.items():
        if kind == "estimation" and not any(r.controller in ("cfo", "eso") for r in _simulation_runs(runs)):
            continue
        written += save_figure(fn(runs), directory, f"{name}_{kind}")
    return written
