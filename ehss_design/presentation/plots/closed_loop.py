"""Figures of the linearised closed-loop verification (:mod:`ehss_design.analysis.closed_loop`).

Each function takes ``{controller: ClosedLoopAnalysis}`` (or a list of
analyses, or one), draws every controller in its registered style and returns
a :class:`control.ControlPlot`. The loop and the closed-loop responses are
drawn by python-control (:func:`control.bode_plot`, :func:`control.nyquist_plot`,
:func:`control.pole_zero_plot`) from the analyses' own data; what it cannot
draw is added by hand, as each docstring says.
"""

import math

import numpy as np

from ehss_design.presentation.plots.base import axes_for, controller_style, finish, plot_result, save_figure

__all__ = ["eigenvalue_plot", "loop_bode_plot", "loop_nyquist_plot", "closed_loop_response_plot", "sampling_plot",
           "CLOSED_LOOP_PLOTS", "save_closed_loop_figures"]


def _analyses(results) -> dict:
    """``{controller: ClosedLoopAnalysis}`` from a dict, a list or a single analysis."""
    if isinstance(results, dict):
        return results
    if isinstance(results, (list, tuple)):
        return {r.controller: r for r in results}
    return {results.controller: results}


def _flat(cp) -> list:
    return [line for cell in np.asarray(cp.lines, dtype=object).flat for line in (cell or [])]


def _db(x: float) -> float:
    return 20.0 * math.log10(x) if x > 0 else -math.inf


def _fmt(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.3g}"


def eigenvalue_plot(results, ax=None):
    """Closed-loop eigenvalues: linearised (crosses) against designed (circles), every controller.

    The linearised ones are drawn by :func:`control.pole_zero_plot` as the
    poles of the linearised closed loop; the designed ones (of the loop around
    the nominal jerk model) are added as open circles by hand, because
    pole_zero_plot draws every pole with the same cross and would show them as
    poles of the same system.
    """
    import control

    fig, axes = axes_for(ax, width=7.0, height=5.0)
    a = axes[0, 0]
    lines = []
    for controller, r in _analyses(results).items():
        style = controller_style(controller)
        data = control.PoleZeroData(np.asarray(r.eigenvalues, dtype=complex), np.zeros(0),
                                    sysname=f"{style['label']} linearised")
        lines += _flat(control.pole_zero_plot(data, ax=a, color=style["color"], title="", show_legend=False))
        d = np.asarray(r.designed_eigenvalues, dtype=complex)
        lines += a.plot(d.real, d.imag, linestyle="none", marker="o", markerfacecolor="none", markersize=8,
                        color=style["color"], label=f"{style['label']} designed")
    a.axvline(0.0, color="0.5", linewidth=0.8)
    a.axhline(0.0, color="0.7", linewidth=0.6)
    finish(a, "real part [1/s]", "imaginary part [rad/s]", "Closed-loop eigenvalues: designed vs linearised")
    return plot_result(lines, axes, fig)


def _phase_at(line, w: float) -> float:
    """The drawn (unwrapped) phase of ``line`` at ``w``, interpolated on log frequency."""
    x, y = np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)
    return float(np.interp(math.log(w), np.log(x), y))


def loop_bode_plot(results, ax=None):
    """Bode plot of the loop ``L(jw)`` broken at the plant input ``u``, with the margins marked.

    The curves are :func:`control.bode_plot` of :meth:`ClosedLoopAnalysis.frequency_data`
    (``L`` evaluated on its transfer function). The margins are marked by hand
    from :class:`~ehss_design.analysis.margins.LoopMargins` -- the numbers the
    command line and the report print -- instead of ``display_margins=True``,
    which recomputes them from the sampled curve and writes one title line per
    controller: a dotted line at the gain crossover of the reported phase
    margin with a solid segment of length PM from the critical phase, and a
    solid segment of length GM below 0 dB at the phase crossover.
    ``ax``: a 2 x 1 array (magnitude, phase).
    """
    import control

    fig, axes = axes_for(ax, 2, 1, width=7.5, height=5.5)
    mag, phase = axes[0, 0], axes[1, 0]
    lines = []
    for controller, r in _analyses(results).items():
        style = controller_style(controller)
        m = r.margins
        label = f"{style['label']}: GM {_fmt(m.gain_margin_db)} dB, PM {_fmt(m.phase_margin_deg)} deg"
        cp = control.bode_plot(r.frequency_data("loop"), ax=axes, dB=True, deg=True, color=style["color"],
                               linestyle=style["linestyle"], label=label, title="", show_legend=False)
        drawn = _flat(cp)
        lines += drawn
        phase_line = cp.lines[1, 0][0]
        wc, pm = m.gain_crossover_frequency, m.phase_margin_deg
        if math.isfinite(wc) and math.isfinite(pm) and wc > 0:
            at = _phase_at(phase_line, wc)
            for a in (mag, phase):
                a.axvline(wc, color=style["color"], linewidth=0.7, linestyle=":")
            lines += phase.plot([wc, wc], [at - pm, at], color=style["color"], linewidth=2.0)
        wp, gm = m.phase_crossover_frequency, m.gain_margin
        if math.isfinite(wp) and math.isfinite(gm) and wp > 0 and gm > 0:
            lines += mag.plot([wp, wp], [0.0, -_db(gm)], color=style["color"], linewidth=2.0)
    mag.axhline(0.0, color="0.5", linewidth=0.8, zorder=-20)
    mag.set_title("Loop transfer function at the plant input u (segments: the margins)")
    for a in (mag, phase):
        a.grid(True, which="both", alpha=0.3)
    mag.legend(loc="best", fontsize="small")
    return plot_result(lines, axes, fig)


def loop_nyquist_plot(results, ax=None, *, limit=6.0, window=((-3.0, 1.5), (-2.25, 2.25))):
    """Nyquist plot of ``L`` for every controller, with the modulus-margin circle around -1.

    :func:`control.nyquist_plot` of each loop's transfer function
    (``margins.loop``; indented around its poles at the origin) for positive
    frequencies only (the mirror image of negative frequencies left out), one
    direction arrow per curve, the curve scaled beyond ``|L| = limit`` and the
    view cropped to ``window`` (``(xmin, xmax), (ymin, ymax)``) around -1, so
    what decides stability reads clearly. The circle of radius
    ``min |1 + L| = 1/Ms`` around -1 is added by hand (dotted); the legend,
    beside the axes, gives the encirclements ``N`` (counted on the whole
    contour) and the open-loop right-half-plane poles ``P``.
    """
    import control

    fig, axes = axes_for(ax, width=6.0, height=5.5)
    a = axes[0, 0]
    lines = []
    theta = np.linspace(0.0, 2.0 * np.pi, 200)
    for controller, r in _analyses(results).items():
        style = controller_style(controller)
        m = r.margins
        label = f"{style['label']} (N = {m.nyquist_encirclements}, P = {m.open_loop_rhp_poles})"
        cp = control.nyquist_plot(m.loop, ax=a, color=style["color"], label=label, title="",
                                  max_curve_magnitude=limit, max_curve_offset=0.02 * limit, show_legend=False,
                                  mirror_style=False, arrows=1, warn_encirclements=False, warn_nyquist=False)
        lines += _flat(cp)
        rm = m.modulus_margin
        if math.isfinite(rm):
            lines += a.plot(-1.0 + rm * np.cos(theta), rm * np.sin(theta), color=style["color"], linewidth=0.8,
                            linestyle=":")
    a.set_xlim(*window[0])
    a.set_ylim(*window[1])
    a.set_aspect("equal", adjustable="box")
    finish(a, "Re L(jw)", "Im L(jw)", "Nyquist plot of L, w > 0 (dotted: |1 + L| = 1/Ms)",
           legend_loc="upper left")
    return plot_result(lines, axes, fig)


def closed_loop_response_plot(results, ax=None):
    """Closed-loop magnitudes: reference ``x_d`` to position ``x1`` (left), load ``f_d`` to error ``e1`` (right).

    :func:`control.bode_plot` (magnitude only) of :meth:`ClosedLoopAnalysis.frequency_data`
    ``("reference_to_position")`` -- with the reference derivatives the
    controllers are fed -- and ``("load_to_error")``. The load axis stops 240
    dB below the highest peak: lower values are round-off (CFO-BSMC's rejection
    is ~ s^5 at low frequency). ``ax``: two axes.
    """
    import control

    fig, axes = axes_for(ax, 1, 2, width=10.0, height=4.2)
    left, right = axes[0, 0], axes[0, 1]
    lines = []
    peaks = []
    for controller, r in _analyses(results).items():
        style = controller_style(controller)
        kw = dict(dB=True, plot_phase=False, color=style["color"], linestyle=style["linestyle"],
                  label=style["label"], title="", show_legend=False)
        for which, axis in (("reference_to_position", left), ("load_to_error", right)):
            data = r.frequency_data(which)
            response = np.asarray(data.frdata)
            if np.any(response == 0):       # underflow far above the loop's band: drawn at the floor, not log(0)
                data = control.frd(np.where(response == 0, np.finfo(float).tiny, response), data.omega)
            lines += _flat(control.bode_plot(data, ax=np.array([[axis]]), **kw))
        with np.errstate(divide="ignore"):
            peaks.append(float(np.max(20.0 * np.log10(np.abs(r.curves.load_to_error)))))
    finish(left, "frequency [rad/s]", "|x1 / x_d| [dB]", "reference x_d -> position x1")
    finish(right, "frequency [rad/s]", "|e1 / f_d| [dB re 1 m/N]", "load force f_d -> tracking error e1",
           legend=False)
    if peaks and math.isfinite(max(peaks)):
        right.set_ylim(bottom=max(peaks) - 240.0)
    for a in (left, right):
        a.grid(True, which="both", alpha=0.3)
    return plot_result(lines, axes, fig)


def sampling_plot(results, ax=None):
    """Sampled-data check against the sampling period ``Ts``: spectral radius (top) and phase margin (bottom).

    For each controller, the check of the design's discretisation method
    (``ClosedLoopAnalysis.sampling_method``); the longest stable period and the
    longest period keeping the required phase margin are dotted. Hand-drawn:
    these are quantities against ``Ts``, which no python-control plot shows.
    Controllers analysed without that check are left out. ``ax``: a 2 x 1 array.
    """
    fig, axes = axes_for(ax, 2, 1, width=7.5, height=5.5)
    top, bottom = axes[0, 0], axes[1, 0]
    lines = []
    required, methods = None, set()
    for controller, r in _analyses(results).items():
        check = (r.sampling or {}).get(r.sampling_method)
        if check is None:
            continue
        style = controller_style(controller)
        methods.add(check.method)
        required = check.min_phase_margin_deg
        lines += top.semilogx(check.periods, check.spectral_radius, color=style["color"],
                              linestyle=style["linestyle"], marker=".", label=style["label"])
        lines += bottom.semilogx(check.periods, check.phase_margin_deg, color=style["color"],
                                 linestyle=style["linestyle"], marker=".")
        if check.max_stable_period_s:
            top.axvline(check.max_stable_period_s, color=style["color"], linewidth=0.7, linestyle=":")
        if check.max_period_for_phase_margin_s:
            bottom.axvline(check.max_period_for_phase_margin_s, color=style["color"], linewidth=0.7, linestyle=":")
    top.axhline(1.0, color="0.5", linewidth=0.8)
    if lines:
        top.set_yscale("log")
        top.set_xscale("log")
        bottom.set_xscale("log")
    if required is not None:
        bottom.axhline(required, color="0.5", linewidth=0.8)
    method = ", ".join(sorted(methods)) or "not run"
    finish(top, None, "spectral radius", f"Sampled controller ({method}): stability against Ts")
    finish(bottom, "sampling period Ts [s]", "phase margin [deg]", legend=False)
    for a in (top, bottom):
        a.grid(True, which="both", alpha=0.3)
    return plot_result(lines, axes, fig)


#: Figure name -> plot function of ``{controller: ClosedLoopAnalysis}``, in the report's order.
CLOSED_LOOP_PLOTS = {
    "closed_loop_eigenvalues": eigenvalue_plot,
    "closed_loop_bode": loop_bode_plot,
    "closed_loop_nyquist": loop_nyquist_plot,
    "closed_loop_responses": closed_loop_response_plot,
    "sampling": sampling_plot,
}


def save_closed_loop_figures(results, directory) -> list:
    """Draw and save the closed-loop figures as ``DIR/<name>.{svg,png}``; returns the paths."""
    written = []
    for name, draw in CLOSED_LOOP_PLOTS.items():
        written += save_figure(draw(results), directory, name)
    return written
