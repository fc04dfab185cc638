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

__all__ = ["save_figure", "new_figure", "CONTROLLER_STYLE", "OBSERVER_STYLE", "plot_observer_poles"]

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
