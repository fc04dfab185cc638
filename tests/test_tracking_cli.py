"""``ehss-design analyze observers``: JSON contents against closed forms, design files, figures, bad input."""

import contextlib
import io
import json
import math

import numpy as np
import pytest

from ehss_design import cli
from ehss_design.analysis import tracking
from ehss_design.design import Design


def _run(capsys, *argv):
    status = cli.main(["analyze", "observers", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.fixture(scope="module")
def paper_json():
    """The JSON of the default command (computed once for the module)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = cli.main(["analyze", "observers", "--json"])
    assert status == 0
    return json.loads(buf.getvalue())


def test_json_has_the_issue_keys(paper_json):
    for name in ("cfo", "eso"):
        o = paper_json[name]
        for key in ("error_tf", "type", "steady_state_error", "error_gain_at_frequency",
                    "phase_lag_deg_at_frequency", "noise", "time_domain"):
            assert key in o, (name, key)
        assert set(o["error_tf"]) == {"num", "den"}
        assert len(o["steady_state_error"]) == 5
        for channel in o["noise"].values():
            assert {"peak_gain", "h2"} <= set(channel)
        assert o["time_domain"] and all(c["agrees"] for c in o["time_domain"])
    assert set(paper_json["eso"]["noise"]) == {"x1", "x2"}
    assert set(paper_json["cfo"]["noise"]) == {"x1", "x2", "x3"}
    assert {"doubling", "peak_gain_ratio", "largest_gain_ratio", "settings"} <= set(paper_json)
    assert paper_json["settings"]["design"] == "paper"
    # the paper's design asks for the bandwidth dependence ([analysis] bandwidth_sweep = true)
    assert len(paper_json["sweep"]["bandwidth"]) == len(tracking.DEFAULT_SWEEP)


def test_json_values_against_the_paper_pattern_closed_forms(paper_json):
    """omega = 450, (s + w)^2 (s + 4w)^2 = s^4 + 10w s^3 + 33w^2 s^2 + 40w^3 s + 16w^4."""
    w, f = 450.0, math.pi
    p = np.poly([-w, -w, -4 * w, -4 * w])
    np.testing.assert_allclose(paper_json["eso"]["error_tf"]["den"], p, rtol=1e-12)
    np.testing.assert_allclose(paper_json["cfo"]["error_tf"]["den"], p, rtol=1e-12)
    np.testing.assert_allclose(paper_json["cfo"]["error_tf"]["num"], [1, 0, 0, 0, 0], atol=1e-12)
    assert paper_json["cfo"]["type"] == 4 and paper_json["eso"]["type"] == 1
    eso = paper_json["eso"]["steady_state_error"]
    assert eso[0] == 0 and eso[1] == pytest.approx(40 * w ** 3 / (16 * w ** 4)) and eso[2:] == [None] * 3
    reasons = paper_json["null_reasons"]       # strict JSON: the infinite errors are nulls with their reason
    assert [reasons[f"/eso/steady_state_error/{k}"] for k in (2, 3, 4)] == ["inf"] * 3
    cfo = paper_json["cfo"]["steady_state_error"]
    assert cfo[:4] == [0, 0, 0, 0] and cfo[4] == pytest.approx(1 / (16 * w ** 4))
    lag = 2 * math.degrees(math.atan(f / w) + math.atan(f / (4 * w)))
    assert paper_json["eso"]["phase_lag_deg_at_frequency"] == pytest.approx(lag, rel=1e-9)
    jw = 1j * f
    assert paper_json["cfo"]["error_gain_at_frequency"] == pytest.approx(abs(jw ** 4 / np.polyval(p, jw)), rel=1e-9)
    # the CFO feeds x1 straight into the estimate with gain l3 = 20 w^3: unbounded white-noise RMS
    assert paper_json["cfo"]["noise"]["x1"]["peak_gain"] == pytest.approx(20 * w ** 3)
    assert paper_json["cfo"]["noise"]["x1"]["h2"] is None and reasons["/cfo/noise/x1/h2"] == "inf"
    # Remark 1: doubling the bandwidth divides the error gain at w << omega by 2^type
    assert paper_json["doubling"]["cfo"]["error_gain_ratio"] == pytest.approx(1 / 16, rel=1e-4)
    assert paper_json["doubling"]["eso"]["error_gain_ratio"] == pytest.approx(1 / 2, rel=1e-3)


def test_text_and_frequency_option(capsys):
    status, out, _ = _run(capsys, "--bandwidth", "100", "--frequency", "10", "--no-simulate", "--no-sweep")
    assert status == 0
    assert "CFO: E/F = s**4/" in out and "type 4" in out and "type 1" in out and "omega = 100 rad/s" in out
    assert "time-domain" not in out and "bandwidth dependence" not in out
    status, out, _ = _run(capsys, "--bandwidth", "100", "--frequency", "10", "--no-simulate", "--no-sweep", "--json")
    data = json.loads(out)
    lag = 2 * math.degrees(math.atan(10 / 100) + math.atan(10 / 400))
    assert data["eso"]["phase_lag_deg_at_frequency"] == pytest.approx(lag, rel=1e-9)
    assert data["settings"]["bandwidth"] == 100.0 and data["eso"]["time_domain"] == [] and "sweep" not in data


def test_design_file_and_overrides(capsys, tmp_path):
    """The bandwidth, pattern and analysis frequency come from --design; --bandwidth and --pattern override them."""
    design = tmp_path / "obs.toml"
    design.write_text('[design]\nextends = "paper"\n[observer]\nbandwidth = 200\npattern = "butterworth"\n[analysis]\nfrequency = 5\n'
                      "bandwidth_sweep = false\n")
    status, out, _ = _run(capsys, "--design", str(design), "--no-simulate", "--json")
    data = json.loads(out)
    assert status == 0 and data["settings"]["design"] == "obs"
    assert data["settings"]["bandwidth"] == 200.0 and data["settings"]["pattern"] == "butterworth"
    assert data["settings"]["frequency"] == 5.0 and "sweep" not in data
    status, out, _ = _run(capsys, "--design", str(design), "--no-simulate", "--json", "--bandwidth", "300",
                          "--pattern", "equal", "--sweep", "100,300")
    data = json.loads(out)
    assert data["settings"]["bandwidth"] == 300.0 and data["settings"]["pattern"] == "equal"
    np.testing.assert_allclose(data["eso"]["error_tf"]["den"], np.poly([-300.0] * 4), rtol=1e-12)
    assert data["sweep"]["bandwidth"] == [100.0, 300.0]


def test_noise_intensity_option(capsys):
    _, out, _ = _run(capsys, "--no-simulate", "--no-sweep", "--json", "--noise", "x1=4")
    data = json.loads(out)
    assert data["eso"]["noise"]["x1"]["rms"] == pytest.approx(2 * data["eso"]["noise"]["x1"]["h2"])


@pytest.mark.parametrize("argv,field", [
    (["--bandwidth", "-1"], "--bandwidth"),
    (["--bandwidth", "abc"], "--bandwidth"),
    (["--frequency", "0"], "frequency"),
    (["--noise", "x9=1"], "x9"),
    (["--noise", "x1"], "--noise"),
    (["--sweep", "300,100"], "--sweep"),
    (["--pattern", "round"], "--pattern"),
    (["--design", "no-such-file.toml"], "no-such-file.toml"),
])
def test_bad_input_is_one_line_and_status_2(capsys, argv, field):
    status, out, err = _run(capsys, "--no-simulate", *argv)
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and field in err


def test_sweep_and_no_sweep_exclude_each_other(capsys):
    status, _, err = _run(capsys, "--sweep", "--no-sweep")
    assert status == 2 and "not allowed with" in err


def test_plot_is_checked_before_any_work(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    status, out, err = _run(capsys, "--plot", str(blocker / "figures"))
    assert status == 2 and out == "" and "--plot" in err


@pytest.mark.slow
def test_plot_writes_svg_and_png(tmp_path, capsys):
    from ehss_design.presentation.plots import TRACKING_PLOTS

    status, out, _ = _run(capsys, "--no-simulate", "--json", "--plot", str(tmp_path), "--sweep", "100,300,1000")
    assert status == 0
    written = json.loads(out)["figures"]
    for name in TRACKING_PLOTS:
        svg, png = tmp_path / f"{name}.svg", tmp_path / f"{name}.png"
        assert svg.read_text().lstrip().startswith("<?xml") and "<svg" in svg.read_text()
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert str(svg) in written and str(png) in written
    assert len(written) == 2 * len(TRACKING_PLOTS)
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_api_result_round_trips_through_json():
    design = Design.paper().with_values({"observer.bandwidth": 300.0, "observer.pattern": "butterworth"})
    result = tracking.analyze_observers(design, simulate=False, sweep=[100.0, 300.0])
    data = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert data["settings"]["pattern"] == "butterworth" and data["settings"]["bandwidth"] == 300.0
    assert len(data["sweep"]["bandwidth"]) == 2
    assert "response" not in data["cfo"]
