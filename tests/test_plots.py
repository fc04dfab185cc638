"""The figures: every plot function draws into the axes given with ``ax=`` and returns a ControlPlot on them;
importing the plots changes no matplotlib backend."""

import subprocess
import sys
import textwrap
from pathlib import Path

import control
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from ehss_design.analysis.closed_loop import analyze_all
from ehss_design.analysis.tracking import analyze_observers
from ehss_design.design import Design
from ehss_design.design.observers import check_stability, design_observer_gains
from ehss_design.errors import InputError
from ehss_design.presentation import plots
from ehss_design.studies.summary import SweepResult, summarize

ROOT = Path(__file__).resolve().parent.parent
PAPER = Design.paper()


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def comparison():
    return analyze_observers(PAPER, simulate=False, sweep=[100.0, 300.0, 1000.0])


@pytest.fixture(scope="module")
def analyses():
    """Two controllers (one observer-based, one without; ~1 s) with the design's (euler) sampled-data check."""
    return analyze_all(PAPER, ("pid", "cfo"), sampling=["euler"])


@pytest.fixture(scope="module")
def stabilities():
    return {o: check_stability(design_observer_gains(PAPER, o)[0]) for o in ("cfo", "eso")}


def _row(index, controller, point, draw, bandwidth, mae, status="ok"):
    row = {"index": index, "key": f"{controller}:{point}:{draw}", "controller": controller, "point": point,
           "draw": draw, "grid": {"observer.bandwidth": bandwidth}, "plant": {"m": 30.0 + draw}, "status": status,
           "valid": True if status == "ok" else None}
    if status == "ok":
        row.update(mae=mae, estimate_noise_gain=None if bandwidth is None else 1e6 * bandwidth, stability_margin=0.5 + mae,
                   linear_stable=True)
    return row


@pytest.fixture(scope="module")
def sweep_result():
    """A small synthetic sweep: CFO at two bandwidths, PID (not following the bandwidth), one diverged run."""
    rows = [_row(0, "cfo", 0, 0, 300.0, 3e-4), _row(1, "cfo", 0, 1, 300.0, 3.2e-4),
            _row(2, "cfo", 1, 0, 600.0, 2e-4), _row(3, "cfo", 1, 1, 600.0, 0.0, status="diverged"),
            _row(4, "pid", 0, 0, None, 3e-3), _row(5, "pid", 0, 1, None, 3.1e-3)]
    settings = {"controllers": ["cfo", "pid"], "axes": {"observer.bandwidth": [300.0, 600.0]}, "draws_per_point": 2}
    return SweepResult(settings, rows, summarize(rows), True, len(rows))


def _given(nrows, ncols, **kwargs):
    fig, axes = plt.subplots(nrows, ncols, squeeze=False, **kwargs)
    return fig, axes


def _check(cp, fig, axes):
    assert isinstance(cp, control.ControlPlot)
    assert cp.figure is fig
    assert list(np.asarray(cp.axes).flat) == list(np.asarray(axes).flat)
    assert len(np.asarray(cp.lines).reshape(-1)) > 0


# the cases: (plot function, which fixture it takes, extra arguments, axes shape)
CASES = [
    (plots.tracking_bode_plot, "comparison", {}, (2, 2)),
    (plots.error_pole_zero_plot, "comparison", {}, (1, 2)),
    (plots.steady_state_error_plot, "comparison", {}, (1, 1)),
    (plots.noise_vs_bandwidth_plot, "sweep_of_comparison", {}, (1, 2)),
    (plots.eigenvalue_plot, "analyses", {}, (1, 1)),
    (plots.loop_bode_plot, "analyses", {}, (2, 1)),
    (plots.loop_nyquist_plot, "analyses", {}, (1, 1)),
    (plots.closed_loop_response_plot, "analyses", {}, (1, 2)),
    (plots.sampling_plot, "analyses", {}, (2, 1)),
    (plots.observer_poles_plot, "stabilities", {"bandwidth": 450.0}, (1, 1)),
    (plots.sweep_metric_plot, "sweep_result", {}, (1, 1)),
    (plots.sweep_metric_plot, "sweep_result", {"metric": "stability_margin", "tradeoff": None, "log": False}, (1, 1)),
    (plots.metric_histogram_plot, "sweep_result", {}, (2, 1)),
    (plots.metric_histogram_plot, "sweep_result", {"point": 600.0, "bins": 5}, (2, 1)),
]


def _data(request, which):
    if which == "sweep_of_comparison":
        return request.getfixturevalue("comparison").sweep
    return request.getfixturevalue(which)


@pytest.mark.parametrize("function, which, kwargs, shape", CASES,
                         ids=[f"{c[0].__name__}-{i}" for i, c in enumerate(CASES)])
def test_draws_into_the_given_axes(request, function, which, kwargs, shape):
    data = _data(request, which)
    fig, axes = _given(*shape)
    given = axes[0, 0] if shape == (1, 1) else axes
    cp = function(data, ax=given, **kwargs)
    _check(cp, fig, axes)


@pytest.mark.parametrize("function, which, kwargs, shape", CASES[:1] + CASES[4:5] + CASES[10:11],
                         ids=["tracking_bode", "eigenvalues", "sweep_metric"])
def test_makes_a_figure_without_axes(request, function, which, kwargs, shape):
    cp = function(_data(request, which), **kwargs)
    assert isinstance(cp, control.ControlPlot) and np.asarray(cp.axes).shape == shape
    assert all(a.figure is cp.figure for a in np.asarray(cp.axes).flat)


def test_wrong_number_of_axes_is_an_input_error(analyses):
    fig, axes = _given(1, 1)
    with pytest.raises(InputError, match="needs 2 axes"):
        plots.loop_bode_plot(analyses, ax=axes[0, 0])


def test_nyquist_shows_positive_frequencies_around_minus_one(analyses):
    """Decluttered: no negative-frequency mirror (python-control's dashed curves), one arrow per curve, the view
    cropped around -1 and the scaled arcs beyond |L| = limit outside it; every controller in the legend."""
    cp = plots.loop_nyquist_plot(analyses)
    a = np.asarray(cp.axes).flat[0]
    assert a.get_xlim() == (-3.0, 1.5) and a.get_ylim() == (-2.25, 2.25)
    assert not [line for line in a.get_lines() if line.get_linestyle() == "--"]          # no mirror image
    arrows = [p for p in a.patches if type(p).__name__ == "FancyArrowPatch"]
    assert len(arrows) == len(analyses)                                                  # one per curve
    labels = a.get_legend_handles_labels()[1]
    assert len(labels) == len(analyses) and all("N = " in label for label in labels)
    corner = max(np.hypot(x, y) for x in a.get_xlim() for y in a.get_ylim())
    scaled = [line for line in a.get_lines() if line.get_linestyle() == "-."]          # the arcs beyond |L| = limit
    assert corner < 6.0
    for line in scaled:
        assert np.min(np.hypot(line.get_xdata(), line.get_ydata())) > corner


def test_loop_bode_marks_the_reported_margins(analyses):
    """The phase-margin segment ends on the drawn phase at the gain crossover and is PM long."""
    fig, axes = _given(2, 1)
    plots.loop_bode_plot({"pid": analyses["pid"]}, ax=axes)
    m = analyses["pid"].margins
    segments = [line for line in axes[1, 0].get_lines() if len(line.get_xdata()) == 2 and line.get_linestyle() == "-"
                and line.get_xdata()[0] == line.get_xdata()[1] == m.gain_crossover_frequency]
    assert len(segments) == 1
    low, high = sorted(segments[0].get_ydata())
    assert high - low == pytest.approx(m.phase_margin_deg)
    legend = [t.get_text() for t in axes[0, 0].get_legend().get_texts()]
    assert legend == [f"PID: GM {m.gain_margin_db:.3g} dB, PM {m.phase_margin_deg:.3g} deg"]


def test_histogram_selects_the_point(sweep_result):
    fig, axes = _given(2, 1)
    plots.metric_histogram_plot(sweep_result, point=600.0, ax=axes)
    cfo_title, pid_title = axes[0, 0].get_title(), axes[1, 0].get_title()
    assert "1 runs, 1 failed" in cfo_title and "pooled" not in cfo_title
    assert "2 runs" in pid_title                      # PID's runs do not depend on the bandwidth


def test_save_figure_accepts_a_control_plot(sweep_result, tmp_path):
    written = plots.save_figure(plots.sweep_metric_plot(sweep_result), tmp_path, "m", formats=("png",), dpi=50)
    assert [p.name for p in written] == ["m.png"] and written[0].stat().st_size > 1000


_BACKEND = textwrap.dedent("""
    import sys
    import matplotlib
    matplotlib.use("svg")
    import ehss_design.presentation.plots as plots
    assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
    assert "matplotlib.pyplot" not in sys.modules
    cp = plots.observer_poles_plot({"cfo": [-450, -450, -1800, -1800]}, bandwidth=450)
    assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
    print(type(cp).__name__)
""")


def test_importing_and_drawing_keep_the_backend():
    env = {k: v for k, v in __import__("os").environ.items() if k != "MPLBACKEND"}
    env["PYTHONPATH"] = str(ROOT)
    done = subprocess.run([sys.executable, "-c", _BACKEND], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ControlPlot"


def test_no_plot_module_selects_a_backend():
    for path in (ROOT / "ehss_design" / "presentation" / "plots").glob("*.py"):
        assert "matplotlib.use(" not in path.read_text(), path.name
    assert matplotlib.get_backend()   # (the test session's own backend is untouched)


def test_plain_power_labels_keep_the_ticks_and_drop_mathtext():
    import matplotlib.pyplot as plt

    from ehss_design.presentation.plots.base import plain_power_labels

    fig, (a, b) = plt.subplots(2)
    a.semilogy([1, 2, 3], [1e-5, 1.0, 1e3])
    b.plot([0, 1], [-1e3, 1e3])
    b.set_yscale("symlog", linthresh=1e-2)
    fig.canvas.draw()
    before = [[t.get_position() for t in ax.yaxis.get_ticklabels()] for ax in (a, b)]
    texts = [[t.get_text() for t in ax.yaxis.get_ticklabels()] for ax in (a, b)]
    plain_power_labels(fig)
    fig.canvas.draw()
    after = [[t.get_position() for t in ax.yaxis.get_ticklabels()] for ax in (a, b)]
    plain = [[t.get_text() for t in ax.yaxis.get_ticklabels()] for ax in (a, b)]
    assert after == before                                   # same ticks
    assert any("$" in t for row in texts for t in row)       # matplotlib's labels are mathtext
    assert not any("$" in t for row in plain for t in row)   # ours are not
    def number(label, power, minus):
        # "-10^{3}" (mathtext) or "−10³" (plain) -> -1000.0
        label = label.replace(minus, "-")
        sign, label = (-1.0, label[1:]) if label.startswith("-") else (1.0, label)
        return sign * 10.0 ** float(power(label[2:])) if label.startswith("10") and len(label) > 2 else sign * float(label)

    for math_label, label in zip(texts[0] + texts[1], plain[0] + plain[1]):
        if label:
            body = math_label.strip("$").replace(r"\mathdefault{", "")[:-1]
            expected = number(body, lambda p: p.strip("^{}"), "-")
            assert number(label, lambda p: p.translate(str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")), "−") == expected
    plt.close(fig)
