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

__all__ = ["save_figure", "new_figure", "CONTROLLER_STYLE", "OBSERVER_STYLE"]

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
