"""The report's figures: saved once each, in a second process while the report computes.

Drawing the figures is about a third of a report's time. The builder hands
each figure over as soon as its section is built: pickled (matplotlib figures
pickle) down a pipe to one helper process, started as ``python -m
ehss_design.presentation.report.figures`` (it imports the toolkit and
matplotlib only, never the caller's script), which saves it with
:func:`save_report_figure` while this process computes the next sections; the
figures it has not started when the computations end are saved here, in
parallel with it. A figure that does not pickle, or that the helper could not save, and every
figure when the helper cannot start or dies, is saved here instead by the same
function: the files are identical either way (``tests/test_report_figures.py``).
"""

import pickle
from pathlib import Path

from ehss_design.workers import HelperQueue, serve_and_exit

__all__ = ["FIGURE_RC", "RASTERIZE_POINTS", "LOG_MINOR_SUBS", "EMBED_SVG_LIMIT", "save_report_figure", "FigureWriter"]

#: SVG figures up to this size [bytes] are embedded as SVG in the HTML, larger ones as PNG.
EMBED_SVG_LIMIT = 600_000

#: Drawing options of every report figure: deterministic SVG ids, text as SVG text (with a CSS
#: font list ending in sans-serif: searchable, and a third less time to draw than glyph paths),
#: and a 1-px simplification threshold that keeps dense time histories fast to draw.
FIGURE_RC = {"svg.hashsalt": "ehss-design", "svg.fonttype": "none", "path.simplify": True,
             "path.simplify_threshold": 1.0}

#: Lines with more points than this are rasterised inside the SVG (a 10-s run has 1e5 samples).
RASTERIZE_POINTS = 5000

#: Minor ticks (and grid lines) of a log axis at these multiples of each decade: 2 and 5 read as
#: well as all eight, and a Bode plot's minor ticks were a quarter of its drawing time.
LOG_MINOR_SUBS = (2.0, 5.0)


def save_report_figure(figure, figures_directory, name: str) -> dict:
    """Save ``figure`` as ``name.svg`` (and ``name.png`` when the SVG is larger than :data:`EMBED_SVG_LIMIT`).

    Log-axis labels without mathtext (:func:`~ehss_design.presentation.plots.base.plain_power_labels`),
    log-axis minor ticks at :data:`LOG_MINOR_SUBS`, lines longer than :data:`RASTERIZE_POINTS`
    rasterised, :data:`FIGURE_RC`; the figure is closed.
    Returns ``{"svg": "figures/NAME.svg", "png": "figures/NAME.png" or None}``.
    """
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator

    from ehss_design.presentation.plots.base import plain_power_labels, save_figure

    fig = getattr(figure, "figure", None) or figure
    directory = Path(figures_directory)
    try:
        with matplotlib.rc_context(FIGURE_RC):
            plain_power_labels(fig)
            for ax in fig.axes:
                for axis in (ax.xaxis, ax.yaxis):
                    if axis.get_scale() == "log" and isinstance(axis.get_minor_locator(), LogLocator):
                        axis.set_minor_locator(LogLocator(base=10.0, subs=LOG_MINOR_SUBS))
                for line in ax.get_lines():
                    if len(line.get_xdata()) > RASTERIZE_POINTS:
                        line.set_rasterized(True)
            save_figure(fig, directory, name, formats=("svg",), close=False)
            png = None
            if (directory / f"{name}.svg").stat().st_size > EMBED_SVG_LIMIT:
                save_figure(fig, directory, name, formats=("png",), close=False)
                png = f"figures/{name}.png"
    finally:
        plt.close(fig)
    return {"svg": f"figures/{name}.svg", "png": png}


class FigureWriter:
    """Save figures in a helper process and, at the end, here as well (or only here).

    The helper takes one figure at a time (:class:`ehss_design.workers.HelperQueue`),
    so when the report's computations are done, :meth:`close` saves the figures
    the helper has not started here, in parallel with it: both cores draw the
    last figures.

    Parameters
    ----------
    figures_directory : path-like
        Where the files go (created).
    parallel : bool
        Use the helper process, started here so that it has imported
        matplotlib when the first figure comes; ``False`` saves every figure
        in this process.
    """

    def __init__(self, figures_directory, parallel: bool = True):
        self.directory = Path(figures_directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._figures = {}          # name -> figure, kept until its file is confirmed
        self._names = set()         # every name given out (figures.NAME.svg/png): each file belongs to one figure
        self._helper = None
        if parallel:
            self._helper = HelperQueue(["-m", "ehss_design.presentation.report.figures"],
                                       env={"MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1"})

    def unique_name(self, name: str) -> str:
        """``name``, or ``name-2``, ``name-3``, ... when another figure of the report has it already.

        Figure names come partly from the user (``{scenario}_{kind}``): a scenario
        named ``steady_state`` must not overwrite the tracking section's
        ``steady_state_error`` figure.
        """
        unique, number = name, 1
        while unique in self._names:
            number += 1
            unique = f"{name}-{number}"
        self._names.add(unique)
        return unique

    def submit(self, figure, name: str) -> None:
        """Save ``figure`` as ``name`` (in the helper when it gets to it, or in :meth:`close`)."""
        fig = getattr(figure, "figure", None) or figure
        self._figures[name] = fig
        if self._helper is None or not self._helper.alive:
            return
        try:
            data = pickle.dumps((str(self.directory), name, fig), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - an artist that does not pickle: saved here at close
            return
        self._helper.put(name, data)

    def close(self) -> dict:
        """Save, here and in the helper, what is left; ``{name: {"svg", "png"}}`` of every figure."""
        import matplotlib.pyplot as plt

        done = {}

        def here(name):
            done[name] = save_report_figure(self._figures[name], self.directory, name)

        if self._helper is not None:
            for name, reply in self._helper.finish(here).items():
                if reply.get("error") is None and name not in done:
                    done[name] = {"svg": reply["svg"], "png": reply["png"]}
                    plt.close(self._figures[name])
        for name, fig in self._figures.items():
            if name not in done:            # not pickled, or the helper failed or died
                done[name] = save_report_figure(fig, self.directory, name)
        self._figures = {}
        return done

    def abort(self) -> None:
        """Stop the helper without waiting (the report failed)."""
        if self._helper is not None:
            self._helper.abort()
        import matplotlib.pyplot as plt

        for fig in self._figures.values():
            plt.close(fig)
        self._figures = {}


def _save(data: bytes) -> dict:
    directory, name, fig = pickle.loads(data)
    return {"name": name, **save_report_figure(fig, directory, name)}


if __name__ == "__main__":
    import matplotlib.pyplot  # noqa: F401 - imported while the report computes, not with the first figure

    serve_and_exit(_save)
