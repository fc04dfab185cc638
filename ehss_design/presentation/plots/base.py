"""What every figure shares: axes given or made, controller styles from the registry, saving.

Plot functions follow python-control's conventions: they draw into the axes
given with ``ax=`` (one, or an array) or make a new figure, and return a
:class:`control.ControlPlot` (``.lines``, ``.axes``, ``.figure``). Nothing here
changes the matplotlib backend.
"""

import os
import re
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["axes_for", "controller_style", "observer_style", "finish", "save_figure", "envelope", "plot_result",
           "plain_power_labels"]

#: The looks of the two observers of the error-tracking analysis.
OBSERVER_STYLES = {
    "cfo": {"color": "#d62728", "linestyle": "-", "label": "CFO"},
    "eso": {"color": "#1f77b4", "linestyle": "--", "label": "ESO"},
}


def axes_for(ax, nrows=1, ncols=1, *, width=7.0, height=4.0, **kwargs):
    """``(figure, axes array of shape (nrows, ncols))``: the given ``ax`` or a new constrained-layout figure.

    ``ax`` may be one Axes (when ``nrows = ncols = 1``) or an array/list of
    them with ``nrows * ncols`` entries.
    """
    if ax is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height), layout="constrained", squeeze=False,
                                 **kwargs)
        return fig, axes
    axes = np.asarray(ax, dtype=object).reshape(-1)
    if axes.size != nrows * ncols:
        from ehss_design.errors import InputError

        raise InputError("ax", f"{axes.size} axes", f"this plot needs {nrows * ncols} axes ({nrows} x {ncols})")
    return axes[0].figure, axes.reshape(nrows, ncols)


def controller_style(name: str) -> dict:
    """Line properties and label of a registered controller (its definition's ``style`` and ``label``)."""
    from ehss_design.design import registry

    controller = registry.get(name)
    return {"linestyle": "-", **controller.style, "label": controller.label}


def observer_style(name: str) -> dict:
    """Line properties and label of the CFO or the ESO."""
    return dict(OBSERVER_STYLES[name])


def finish(ax, xlabel=None, ylabel=None, title=None, legend=True, legend_loc="best") -> None:
    """Labels, title, legend and the light grid of one axes."""
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(loc=legend_loc, fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_result(lines, axes, figure):
    """The :class:`control.ControlPlot` every plot function returns."""
    import control

    return control.ControlPlot(np.asarray(lines, dtype=object), axes=np.asarray(axes), figure=figure)


def envelope(t, y, max_points=6000):
    """Display thinning that keeps each bin's minimum and maximum, so peaks survive (drawing only)."""
    t, y = np.asarray(t), np.asarray(y)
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


_SUPERSCRIPT = str.maketrans("0123456789-+.", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺·")
_POWER = re.compile(r"(-?)(\d+(?:\.\d+)?)\^\{([^}]*)\}")


def _plain(label: str) -> str:
    """``$\\mathdefault{-2\\times10^{-4}}$`` -> ``−2×10⁻⁴``: the same label without mathtext."""
    if not (label.startswith("$") and label.endswith("$")):
        return label
    body = label[1:-1].replace(r"\mathdefault{", "", 1)
    body = body[:-1] if body.endswith("}") else body
    body = _POWER.sub(lambda m: f"{m.group(1)}{m.group(2)}{m.group(3).translate(_SUPERSCRIPT)}", body)
    return body.replace(r"\times", "×").replace("-", "−").replace("{", "").replace("}", "")


def plain_power_labels(figure) -> None:
    """Label the log and symlog axes of ``figure`` without mathtext (``10⁻⁴`` in Unicode, same ticks).

    Parsing mathtext tick labels is most of the time a log-scaled figure takes to
    draw; the report applies this before saving. Other formatters are left alone.
    """
    from matplotlib.ticker import FuncFormatter, LogFormatterSciNotation

    fig = getattr(figure, "figure", figure)
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for which in ("major", "minor"):
                formatter = getattr(axis, f"get_{which}_formatter")()
                if isinstance(formatter, LogFormatterSciNotation):
                    plain = FuncFormatter(lambda x, pos=None, f=formatter: _plain(f(x, pos)))
                    plain.set_locs = formatter.set_locs     # keeps the log formatter's label selection
                    plain.axis = axis
                    getattr(axis, f"set_{which}_formatter")(plain)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def save_figure(figure, directory, name, formats=("svg", "png"), dpi=150, close=True) -> list:
    """Write ``figure`` (a Figure or a ControlPlot) as ``DIR/name.svg`` and ``DIR/name.png``, atomically.

    SVGs carry no date, so a redrawn figure is byte-identical. Returns the written paths.
    """
    fig = getattr(figure, "figure", figure)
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
                os.chmod(tmp, 0o666 & ~_umask())      # mkstemp's 0600 is for the temporary name only
                os.replace(tmp, target)
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
            written.append(target)
    finally:
        if close:
            import matplotlib.pyplot as plt

            plt.close(fig)
    return written
