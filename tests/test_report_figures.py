"""The report's figures are the same files whether the helper process or this one saves them."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ehss_design.presentation.report import figures


def _figure(seed):
    rng = np.random.default_rng(seed)
    fig, (a, b) = plt.subplots(2, layout="constrained")
    t = np.linspace(0.0, 10.0, 8001)                    # long enough to be rasterised
    a.plot(t, np.sin(t) + 1e-3 * rng.standard_normal(t.size))
    b.semilogy(t[1:], np.exp(-t[1:]))                   # log labels: plain, without mathtext
    b.set_xlabel("time $t$ [s]")
    return fig


def _files(directory):
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def test_helper_and_in_process_files_are_identical(tmp_path):
    before = set(plt.get_fignums())                # (another test in this worker may have left one open)
    parallel = figures.FigureWriter(tmp_path / "a", parallel=True)
    serial = figures.FigureWriter(tmp_path / "b", parallel=False)
    for i in range(3):
        parallel.submit(_figure(i), f"f{i}")
        serial.submit(_figure(i), f"f{i}")
    assert parallel._helper.alive                  # the helper really runs
    done_a, done_b = parallel.close(), serial.close()
    assert done_a == done_b == {f"f{i}": {"svg": f"figures/f{i}.svg", "png": None} for i in range(3)}
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert a == b and set(a) == {"f0.svg", "f1.svg", "f2.svg"}
    assert b"<image" in a["f0.svg"]               # the 8001-point line is rasterised inside the SVG
    assert set(plt.get_fignums()) == before        # every figure submitted was closed


def test_a_figure_that_does_not_pickle_is_saved_here(tmp_path):
    writer = figures.FigureWriter(tmp_path / "c", parallel=True)
    fig = _figure(0)
    fig.unpicklable = lambda: None                 # a lambda attribute: pickle fails
    writer.submit(fig, "odd")
    writer.submit(_figure(1), "plain")
    done = writer.close()
    assert set(done) == {"odd", "plain"} and (tmp_path / "c" / "odd.svg").stat().st_size > 0


def test_a_dead_helper_is_replaced_by_this_process(tmp_path):
    writer = figures.FigureWriter(tmp_path / "d", parallel=True)
    writer.submit(_figure(0), "first")
    writer._helper._process.kill()
    writer._helper._process.wait()
    writer.submit(_figure(1), "second")
    done = writer.close()
    assert set(done) == {"first", "second"}
    assert {p.name for p in (tmp_path / "d").iterdir()} == {"first.svg", "second.svg"}


@pytest.mark.parametrize("limit, expect_png", [(10, True), (10_000_000, False)])
def test_png_only_for_an_svg_too_big_to_embed(tmp_path, monkeypatch, limit, expect_png):
    monkeypatch.setattr(figures, "EMBED_SVG_LIMIT", limit)
    out = figures.save_report_figure(_figure(0), tmp_path, "x")
    assert (out["png"] == "figures/x.png") == expect_png == (tmp_path / "x.png").exists()


def test_close_saves_here_what_the_helper_has_not_started(tmp_path, monkeypatch):
    """The helper takes one figure at a time, so at close this process draws the rest alongside it."""
    here = []
    save = figures.save_report_figure
    monkeypatch.setattr(figures, "save_report_figure", lambda fig, d, name: here.append(name) or save(fig, d, name))
    before = set(plt.get_fignums())
    writer = figures.FigureWriter(tmp_path / "e", parallel=True)
    for i in range(6):
        writer.submit(_figure(i), f"f{i}")
    done = writer.close()
    # the helper takes them from the front, one at a time; at close this process draws from the back
    assert set(done) == {f"f{i}" for i in range(6)} and here and "f5" in here
    assert {p.name for p in (tmp_path / "e").iterdir()} == {f"f{i}.svg" for i in range(6)}
    assert writer._helper._process is None and set(plt.get_fignums()) == before


def test_log_axes_get_minor_ticks_at_2_and_5_of_each_decade(tmp_path, monkeypatch):
    """A log axis keeps a minor tick (and grid line) at 2 and 5 times each power of ten, a linear one is untouched."""
    seen = {}

    def look(fig, directory, name, formats, close):
        ax_log, ax_lin = fig.axes
        lo, hi = ax_log.get_xlim()
        ticks = ax_log.xaxis.get_minor_locator().tick_values(lo, hi)
        seen["log"] = sorted({round(t / 10 ** np.floor(np.log10(t)), 6) for t in ticks if lo <= t <= hi})
        seen["linear"] = type(ax_lin.yaxis.get_minor_locator()).__name__
        (directory / f"{name}.svg").write_text("<svg/>")
        return []

    monkeypatch.setattr("ehss_design.presentation.plots.base.save_figure", look)
    fig, (ax_log, ax_lin) = plt.subplots(1, 2, figsize=(12, 4))
    ax_log.semilogx(np.logspace(0, 3, 50), np.arange(50.0))
    ax_log.grid(True, which="both")
    ax_lin.plot([0, 1], [0, 1])
    figures.save_report_figure(fig, tmp_path, "log")
    assert seen["log"] == [2.0, 5.0]
    assert seen["linear"] == "NullLocator"
