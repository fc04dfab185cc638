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

import collections
import json
import os
import pickle
import struct
import subprocess
import sys
import threading
from pathlib import Path

__all__ = ["FIGURE_RC", "RASTERIZE_POINTS", "EMBED_SVG_LIMIT", "save_report_figure", "FigureWriter"]

#: SVG figures up to this size [bytes] are embedded as SVG in the HTML, larger ones as PNG.
EMBED_SVG_LIMIT = 600_000

#: Drawing options of every report figure: deterministic SVG ids, text as paths, and a 1-px
#: simplification threshold that keeps dense time histories fast to draw.
FIGURE_RC = {"svg.hashsalt": "ehss-design", "svg.fonttype": "path", "path.simplify": True,
             "path.simplify_threshold": 1.0}

#: Lines with more points than this are rasterised inside the SVG (a 10-s run has 1e5 samples).
RASTERIZE_POINTS = 5000

_HEADER = struct.Struct("<Q")


def save_report_figure(figure, figures_directory, name: str) -> dict:
    """Save ``figure`` as ``name.svg`` (and ``name.png`` when the SVG is larger than :data:`EMBED_SVG_LIMIT`).

    Log-axis labels without mathtext (:func:`~ehss_design.presentation.plots.base.plain_power_labels`),
    lines longer than :data:`RASTERIZE_POINTS` rasterised, :data:`FIGURE_RC`; the figure is closed.
    Returns ``{"svg": "figures/NAME.svg", "png": "figures/NAME.png" or None}``.
    """
    import matplotlib
    import matplotlib.pyplot as plt

    from ehss_design.presentation.plots.base import plain_power_labels, save_figure

    fig = getattr(figure, "figure", None) or figure
    directory = Path(figures_directory)
    try:
        with matplotlib.rc_context(FIGURE_RC):
            plain_power_labels(fig)
            for ax in fig.axes:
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

    The helper takes one figure at a time (it replies before it gets the next),
    so when the report's computations are done, :meth:`close` saves the figures
    the helper has not started here, in parallel with it: both cores draw the
    last figures.

    Parameters
    ----------
    figures_directory : path-like
        Where the files go (created).
    parallel : bool
        Use the helper process (started with the first figure); ``False``
        saves every figure in this process.
    """

    def __init__(self, figures_directory, parallel: bool = True):
        self.directory = Path(figures_directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._figures = {}          # name -> figure, kept until its file is confirmed
        self._done = {}             # name -> {"svg", "png"}
        self._pending = collections.deque()   # (name, pickled figure) not yet taken
        self._condition = threading.Condition()
        self._closing = False
        self._process = None
        self._feeder = None
        self._parallel = parallel   # the helper starts with the first figure

    def _start(self):
        package_root = str(Path(__file__).resolve().parents[3])
        env = dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1",
                   PYTHONPATH=os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH")) if p))
        try:
            self._process = subprocess.Popen([sys.executable, "-m", "ehss_design.presentation.report.figures"],
                                             stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                             stderr=subprocess.DEVNULL, env=env)
        except OSError:
            self._process = None
            return
        self._feeder = threading.Thread(target=self._feed, name="ehss-figure-feeder", daemon=True)
        self._feeder.start()

    def _take(self, wait: bool):
        """The next pending ``(name, data)``, or None (when closing, or at once without ``wait``)."""
        with self._condition:
            while wait and not self._pending and not self._closing:
                self._condition.wait()
            if not self._pending:
                return None
            return self._pending.popleft() if wait else self._pending.pop()

    def _feed(self):
        """Hand the helper one figure at a time and collect its replies (a thread: only pipe I/O)."""
        pipe_in, pipe_out = self._process.stdin, self._process.stdout
        try:
            while (item := self._take(wait=True)) is not None:
                pipe_in.write(_HEADER.pack(len(item[1])) + item[1])
                pipe_in.flush()
                line = pipe_out.readline()
                if not line:
                    return                      # the helper died: close() saves the rest here
                try:
                    reply = json.loads(line)
                except ValueError:
                    return
                if reply.get("error") is None and reply.get("name") in self._figures:
                    with self._condition:
                        self._done[reply["name"]] = {"svg": reply["svg"], "png": reply["png"]}
        except (OSError, ValueError):
            return
        finally:
            try:
                pipe_in.close()
            except OSError:
                pass

    def submit(self, figure, name: str) -> None:
        """Save ``figure`` as ``name`` (in the helper when it gets to it, or in :meth:`close`)."""
        fig = getattr(figure, "figure", None) or figure
        self._figures[name] = fig
        if self._parallel and self._process is None:
            self._parallel = False
            self._start()
        if self._process is None or self._process.poll() is not None:
            return
        try:
            data = pickle.dumps((str(self.directory), name, fig), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - an artist that does not pickle: saved here at close
            return
        with self._condition:
            self._pending.append((name, data))
            self._condition.notify()

    def close(self) -> dict:
        """Save, here and in the helper, what is left; ``{name: {"svg", "png"}}`` of every figure."""
        import matplotlib.pyplot as plt

        with self._condition:
            self._closing = True
            self._condition.notify_all()
        while (item := self._take(wait=False)) is not None:      # from the back; the helper takes the front
            self._done[item[0]] = save_report_figure(self._figures[item[0]], self.directory, item[0])
        if self._process is not None:
            self._feeder.join(timeout=600)
            try:
                self._process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._release()
        for name, fig in self._figures.items():
            if name in self._done:
                plt.close(fig)
            else:                       # not pickled, or the helper failed or died
                self._done[name] = save_report_figure(fig, self.directory, name)
        self._figures = {}
        return dict(self._done)

    def _release(self):
        for pipe in (self._process.stdin, self._process.stdout):
            try:
                pipe.close()
            except OSError:
                pass
        self._process = None

    def abort(self) -> None:
        """Stop the helper without waiting (the report failed)."""
        with self._condition:
            self._closing = True
            self._pending.clear()
            self._condition.notify_all()
        if self._process is not None:
            self._process.kill()
            self._process.wait()
            self._release()
        import matplotlib.pyplot as plt

        for fig in self._figures.values():
            plt.close(fig)
        self._figures = {}


def _serve(stdin, stdout) -> None:
    """The helper: read pickled figures, save each, reply one JSON line per figure."""
    import matplotlib.pyplot  # noqa: F401 - imported while the report computes, not with the first figure

    while True:
        header = stdin.read(_HEADER.size)
        if len(header) < _HEADER.size:
            return
        data = stdin.read(_HEADER.unpack(header)[0])
        name = None
        try:
            directory, name, fig = pickle.loads(data)
            reply = {"name": name, **save_report_figure(fig, directory, name), "error": None}
        except Exception as exc:  # noqa: BLE001 - reported; the builder saves the figure itself
            reply = {"name": name, "error": f"{type(exc).__name__}: {exc}"}
        stdout.write((json.dumps(reply) + "\n").encode("utf-8"))
        stdout.flush()


if __name__ == "__main__":
    _serve(sys.stdin.buffer, sys.stdout.buffer)
