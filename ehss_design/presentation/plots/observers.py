"""Figures of the observers' design (:mod:`ehss_design.design.observers`): the estimation-error poles."""

import numpy as np

from ehss_design.presentation.plots.base import OBSERVER_STYLES, axes_for, finish, plot_result

__all__ = ["observer_poles_plot"]

#: Marker size and width per observer: the CFO's large and thin, the ESO's small and bold, so that
#: both stay visible where they coincide (the same pattern and bandwidth place the same poles).
_MARKERS = {"cfo": (13, 1.2), "eso": (7, 2.4)}


def observer_poles_plot(stabilities, bandwidth=None, ax=None):
    """Poles of the observers' estimation-error systems in the complex plane.

    Drawn with :func:`control.pole_zero_plot`; the circle ``|s| = bandwidth``
    is added by hand.

    Parameters
    ----------
    stabilities : dict
        Observer name (``"cfo"``, ``"eso"``, ...) -> :class:`~ehss_design.design.observers.StabilityCheck`
        (its ``roots``), or a sequence of complex poles [rad/s].
    bandwidth : float, optional
        Observer bandwidth ``omega`` [rad/s]; drawn as the left half of the circle of radius ``omega``.
    ax : matplotlib Axes, optional
    """
    import control

    fig, axes = axes_for(ax, width=6.0, height=4.0)
    a = axes[0, 0]
    lines = []
    for name, result in stabilities.items():
        roots = np.asarray([complex(r) for r in getattr(result, "roots", result)], dtype=complex)
        style = OBSERVER_STYLES.get(name, {"color": None, "label": name})
        size, width = _MARKERS.get(name, (9, 1.5))
        data = control.PoleZeroData(roots, np.zeros(0), sysname=f"{style['label']} error poles")
        cp = control.pole_zero_plot(data, ax=a, color=style["color"], marker_size=size, marker_width=width,
                                    title="", show_legend=False)
        lines += [line for cell in np.asarray(cp.lines, dtype=object).flat for line in (cell or [])]
    if bandwidth:
        theta = np.linspace(np.pi / 2, 3 * np.pi / 2, 200)
        lines += a.plot(bandwidth * np.cos(theta), bandwidth * np.sin(theta), color="0.7", linewidth=0.8,
                        label=f"|s| = omega = {bandwidth:g} rad/s")
    a.axvline(0.0, color="0.3", linewidth=0.8)
    a.axhline(0.0, color="0.3", linewidth=0.8)
    finish(a, "real part [rad/s]", "imaginary part [rad/s]", "Observer estimation-error poles")
    return plot_result(lines, axes, fig)
