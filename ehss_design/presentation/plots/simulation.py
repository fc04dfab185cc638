"""Figures of the nonlinear simulations: tracking, error, disturbance estimate, valve command.

Each function takes a :class:`~ehss_design.simulation.SimulationSet`, a dict of
:class:`~ehss_design.simulation.SimulationResult`, or one result, draws every
controller in its registered style, and returns a :class:`control.ControlPlot`.
"""


from ehss_design.presentation.plots.base import axes_for, controller_style, envelope, finish, plot_result, save_figure

__all__ = ["tracking_plot", "error_plot", "estimation_plot", "control_plot", "SIMULATION_PLOTS",
           "save_simulation_figures"]


def _runs(runs) -> list:
    if hasattr(runs, "results"):
        runs = runs.results
    if isinstance(runs, dict):
        return list(runs.values())
    if hasattr(runs, "controller"):
        return [runs]
    return list(runs)


def _line(ax, t, y, **style):
    return ax.plot(*envelope(t, y), **style)[0]


def _title(items, what):
    return f"{what} ({items[0].scenario.name})" if items else what


def tracking_plot(runs, ax=None, *, scale=1e3):
    """Reference ``x_d`` and position ``x1`` of every run [mm by default]."""
    items = _runs(runs)
    fig, axes = axes_for(ax)
    a = axes[0, 0]
    lines = [_line(a, items[0].time, items[0].reference * scale, color="black", linewidth=2.5, alpha=0.35,
                   label="reference $x_d$")]
    lines += [_line(a, r.time, r.position * scale, linewidth=1.0, **controller_style(r.controller)) for r in items]
    finish(a, "time $t$ [s]", f"position $x_1$ [{'mm' if scale == 1e3 else 'm'}]", _title(items, "Tracking"))
    return plot_result(lines, axes, fig)


def error_plot(runs, ax=None):
    """Tracking error ``e1 = x1 - x_d`` of every run [m], symmetric-log scale."""
    items = _runs(runs)
    fig, axes = axes_for(ax)
    a = axes[0, 0]
    lines = [_line(a, r.time, r.error, linewidth=1.0, **controller_style(r.controller)) for r in items]
    smallest = min((max(r.metrics.mae, 1e-12) for r in items), default=1e-9) / 10
    a.set_yscale("symlog", linthresh=smallest)
    finish(a, "time $t$ [s]", "tracking error $e_1$ [m] (symlog)", _title(items, "Tracking error"))
    return plot_result(lines, axes, fig)


def estimation_plot(runs, ax=None):
    """True lumped disturbance ``f_u`` against each controller's estimate (top) and the difference (bottom)."""
    items = [r for r in _runs(runs) if r.estimation is not None]
    fig, axes = axes_for(ax, 2, 1, height=5.5, sharex=True)
    lines = []
    for r in items:
        style = controller_style(r.controller)
        lines.append(_line(axes[0, 0], r.time, r.disturbance, color="black", linewidth=2.5, alpha=0.25,
                           label=f"true $f_u$ ({style['label']} loop)"))
        lines.append(_line(axes[0, 0], r.time, r.estimate, linewidth=1.0, **style))
        lines.append(_line(axes[1, 0], r.time, r.disturbance - r.estimate, linewidth=1.0, **style))
    if items:
        axes[1, 0].set_yscale("symlog", linthresh=1.0)
    finish(axes[0, 0], None, r"$f_u$, $\hat f_u$ [m/s$^3$]", _title(items, "Lumped disturbance and its estimates"))
    finish(axes[1, 0], "time $t$ [s]", r"$f_u - \hat f_u$ [m/s$^3$] (symlog)", legend=False)
    return plot_result(lines, axes, fig)


def control_plot(runs, ax=None):
    """Applied valve command ``u`` of every run [V]."""
    items = _runs(runs)
    fig, axes = axes_for(ax)
    a = axes[0, 0]
    lines = [_line(a, r.time, r.control, linewidth=1.0, **controller_style(r.controller)) for r in items]
    finish(a, "time $t$ [s]", "valve command $u$ [V]", _title(items, "Valve command"))
    return plot_result(lines, axes, fig)


#: Figure kind -> plot function (the report draws them in this order).
SIMULATION_PLOTS = {"tracking": tracking_plot, "error": error_plot, "estimation": estimation_plot,
                    "control": control_plot}


def save_simulation_figures(runs, directory) -> list:
    """Draw and save the simulation figures as ``DIR/<scenario>_<kind>.{svg,png}``; returns the paths."""
    items = _runs(runs)
    written = []
    for kind, draw in SIMULATION_PLOTS.items():
        if kind == "estimation" and not any(r.estimation is not None for r in items):
            continue
        written += save_figure(draw(items), directory, f"{items[0].scenario.name}_{kind}")
    return written
