"""Figures of an identification: each logged signal against the fitted model, and the residuals."""

from ehss_design.presentation.plots.base import axes_for, envelope, finish, plot_result, save_figure

__all__ = ["identification_plot", "experiment_plot", "save_identification_figures"]

_LABELS = {"x_p": ("position $x_p$", "m"), "v": ("velocity $v$", "m/s"), "P_L": ("load pressure $P_L$", "Pa")}


def identification_plot(result, ax=None):
    """Measured (grey) and simulated (the fitted model, red) signals, one row each, with residuals on the right.

    Parameters
    ----------
    result : IdentificationResult
        From :func:`ehss_design.studies.identify.identify`.
    ax : array of Axes, optional
        ``n_signals x 2`` axes to draw into.
    """
    names = [s.name for s in result.signals]
    fig, axes = axes_for(ax, len(names), 2, width=10.0, height=2.4 * len(names) + 0.6, sharex=True)
    t = result.log.t
    measured = {"x_p": result.log["x_p"]}
    for s in names:
        if s != "x_p":
            measured[s] = (result.log["P1"] - result.log["P2"]) if (s == "P_L" and "P_L" not in result.log.signals) \
                else result.log[s]
    lines = []
    for row, (name, fit) in enumerate(zip(names, result.signals)):
        label, unit = _LABELS[name]
        a, r = axes[row, 0], axes[row, 1]
        lines.append(a.plot(*envelope(t, measured[name]), color="0.55", linewidth=1.4, label="measured")[0])
        lines.append(a.plot(*envelope(t, result.simulated[name]), color="#d62728", linewidth=0.8,
                            label=f"model (fit {fit.fit_percent:.1f} %)")[0])
        finish(a, "time $t$ [s]" if row == len(names) - 1 else None, f"{label} [{unit}]")
        lines.append(r.plot(*envelope(t, measured[name] - result.simulated[name]), color="#1f77b4",
                            linewidth=0.6, label=f"RMS {fit.rmse:.3g} {unit}")[0])
        finish(r, "time $t$ [s]" if row == len(names) - 1 else None, f"residual [{unit}]")
    axes[0, 0].set_title("Measured and fitted model")
    axes[0, 1].set_title("Residuals (measured - model)")
    return plot_result(lines, axes, fig)


def experiment_plot(plan, ax=None):
    """The test's reference ``x_ref(t)`` [mm]."""
    fig, axes = axes_for(ax)
    a = axes[0, 0]
    lines = a.plot(*envelope(plan.t, plan.x_ref * 1e3), color="black", linewidth=0.8, label="reference $x_{ref}$")
    finish(a, "time $t$ [s]", "reference $x_{ref}$ [mm]",
           f"Identification test (P loop, $K_p$ = {plan.proportional_gain:.4g} V/m)")
    return plot_result(lines, axes, fig)


def save_identification_figures(result, directory) -> list:
    """Write ``identification.svg``/``.png`` of ``result`` into ``directory``; returns the paths."""
    return save_figure(identification_plot(result), directory, "identification")
