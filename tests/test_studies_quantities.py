"""Per-point quantities: the guarded calls into the analysis layer, switched on by stand-in modules."""

import json
import sys
import types

import pytest

from ehss_design.design import Design, registry
from ehss_design.studies import quantities, sweep as sw


def _refuse_constant(token):
    raise AssertionError(f"{token} in a JSON file (not strict JSON)")

CALLS = []


def cheap(tasks, spec):
    return [{"mae": 1e-3 * (1 + t.draw)} for t in tasks]


def analyze_closed_loop(design, controller, *, sampling=True):
    assert sampling is False
    CALLS.append(("margins", controller, design.observer_bandwidth))
    bw = design.observer_bandwidth
    return types.SimpleNamespace(stable=bw < 1000, noise_gain=3.0 * bw,
                                 margins=types.SimpleNamespace(disk_margin=100.0 / bw, phase_margin_deg=bw / 10.0,
                                                               sensitivity_peak=1.0 + bw / 1000.0))


def noise_analysis(gains, plant):
    CALLS.append(("noise", type(gains).__name__, gains.l1 if hasattr(gains, "l1") else gains.le1))
    first = getattr(gains, "l1", None) or gains.le1
    return {"x1": types.SimpleNamespace(peak_gain=float(first) ** 2),
            "x3": types.SimpleNamespace(peak_gain=float("inf"))}


@pytest.fixture
def analysis(monkeypatch):
    """Stand-ins for the analysis layer's modules (the real ones are being ported)."""
    closed_loop = types.ModuleType("ehss_design.analysis.closed_loop")
    closed_loop.analyze_closed_loop = analyze_closed_loop
    tracking = types.ModuleType("ehss_design.analysis.tracking")
    tracking.noise_analysis = noise_analysis
    monkeypatch.setitem(sys.modules, "ehss_design.analysis.closed_loop", closed_loop)
    monkeypatch.setitem(sys.modules, "ehss_design.analysis.tracking", tracking)
    CALLS.clear()


def spec(**kw):
    base = dict(controllers=["pid", "eso", "cfo"], bandwidth=[300.0, 1200.0], uncertainty={"m": "uniform:5%"},
                draws=3, margins=True)
    base.update(kw)
    return sw.SweepSpec.from_design(Design.paper(), **base)


def test_quantities_reach_every_row_of_their_point(analysis, tmp_path):
    result = sw.run_sweep(spec(), tmp_path / "s", evaluate=cheap, quiet=True)
    assert result.settings["unavailable_quantities"] == []
    # once per point: PID has one point (its gains ignore omega: the first grid point's design) and no observer
    assert sorted(c for c in CALLS if c[0] == "margins") == sorted(
        [("margins", "pid", 300.0)] + [("margins", c, bw) for c in ("eso", "cfo") for bw in (300.0, 1200.0)])
    assert sorted(c[1:] for c in CALLS if c[0] == "noise") == [("CFOGains", 3000.0), ("CFOGains", 12000.0),
                                                                ("ESOGains", 3000.0), ("ESOGains", 12000.0)]
    for row in result.rows:
        bw = row["grid"]["observer.bandwidth"] or 300.0
        assert row["stability_margin"] == 100.0 / bw and row["phase_margin_deg"] == bw / 10.0
        assert row["linear_stable"] is (bw < 1000)
        assert row["noise_gain"] == 3.0 * bw     # to the valve command, from the closed-loop analysis
        if registry.get(row["controller"]).observer is None:
            assert "estimate_noise_gain" not in row
        else:
            l1 = 10 * bw          # l1 of the CFO and le1 of the ESO on the paper's pattern
            assert row["estimate_noise_gain"] == row["estimate_noise_gain_x1"] == pytest.approx(l1 ** 2)
            assert row["estimate_noise_gain_x3"] == float("inf")
    cfo_fast = result.group("cfo", 1)
    assert cfo_fast.linear_stable is False
    assert cfo_fast.statistics["estimate_noise_gain"]["worst"] == pytest.approx(12000.0 ** 2)
    assert result.group("cfo", 0).statistics["phase_margin_deg"]["worst"] == 30.0
    assert sw.load_sweep(tmp_path / "s").rows == result.rows                  # inf survives the files
    stored = json.loads((tmp_path / "s" / "points.json").read_text(), parse_constant=_refuse_constant)
    assert stored["cfo:0"]["quantities"]["values"]["estimate_noise_gain_x3"] is None          # strict JSON
    assert stored["null_reasons"]["/cfo:0/quantities/values/estimate_noise_gain_x3"] == "inf"
    # resuming keeps the stored quantities instead of computing them again
    CALLS.clear()
    again = sw.run_sweep(spec(), tmp_path / "s", evaluate=cheap, quiet=True, resume=True)
    assert CALLS == [] and again.rows == result.rows


def test_margins_off_and_switches(analysis, monkeypatch):
    result = sw.run_sweep(spec(margins=False), evaluate=cheap, quiet=True)
    assert not any(c[0] == "margins" for c in CALLS) and "stability_margin" not in result.rows[0]
    monkeypatch.setitem(quantities.ENABLED, "estimate_noise", False)
    CALLS.clear()
    result = sw.run_sweep(spec(), evaluate=cheap, quiet=True)
    assert CALLS and all(c[0] == "margins" for c in CALLS)
    assert all("estimate_noise_gain" not in r and "stability_margin" in r for r in result.rows)


def test_an_analysis_that_cannot_be_imported_is_listed_not_fatal(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ehss_design.analysis.closed_loop", None)
    monkeypatch.setitem(sys.modules, "ehss_design.analysis.tracking", None)
    result = sw.run_sweep(spec(), tmp_path / "s", evaluate=cheap, quiet=True)
    assert result.complete and result.settings["unavailable_quantities"] == ["estimate_noise", "margins"]
    assert all("stability_margin" not in r and "point_errors" not in r for r in result.rows)
    stored = json.loads((tmp_path / "s" / "points.json").read_text())
    assert stored["eso:0"]["quantities"]["unavailable"] == ["estimate_noise", "margins"]
    assert stored["pid:0"]["quantities"]["unavailable"] == ["margins"]     # PID has no observer to analyse


def test_an_analysis_that_raises_is_recorded_for_its_point(analysis, monkeypatch):
    def broken(design, controller, *, sampling=True):
        raise ZeroDivisionError("no crossover")

    monkeypatch.setattr(sys.modules["ehss_design.analysis.closed_loop"], "analyze_closed_loop", broken)
    result = sw.run_sweep(spec(), evaluate=cheap, quiet=True)
    assert all(r["point_errors"] == ["margins"] for r in result.rows)
    assert all(("estimate_noise_gain" in r) == (r["controller"] != "pid") for r in result.rows)
    point = spec().points("cfo")[0]
    q = quantities.point_quantities(point, spec())
    assert q.errors == {"margins": {"type": "ZeroDivisionError", "message": "no crossover"}}
