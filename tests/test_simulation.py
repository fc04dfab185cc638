"""simulate / simulate_all: result objects, Table 2 for both cases, the paper's ranking, figures."""

import json

import numpy as np
import pytest

from ehss_design.simulation import engine
from ehss_design.presentation import plots
from ehss_design.simulation.metrics import tracking_metrics
from ehss_design.simulation.simulate import MODELLING_CHOICES, simulate, simulate_all


@pytest.fixture(scope="module")
def case2():
    engine.warm_up()
    return simulate_all(2)


def test_result_fields_and_serialisation(case2):
    cfo = case2.results["cfo"]
    assert cfo.time[0] == 0.0 and cfo.time[-1] == pytest.approx(10.0)
    assert np.allclose(np.diff(cfo.time), 1e-4)
    np.testing.assert_allclose(cfo.error, cfo.position - cfo.reference)
    assert cfo.metrics == tracking_metrics(cfo.time, cfo.error)
    assert cfo.metrics.samples == 100000
    data = json.loads(json.dumps(case2.to_dict(), allow_nan=False))
    one = data["controllers"]["cfo"]
    assert set(one) >= {"settings", "metrics", "estimation", "control", "validity"}
    assert set(one["metrics"]) == {"mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error",
                                   "samples", "sample_period"}
    s = one["settings"]
    assert s["step_s"] == engine.DEFAULT_STEP and s["duration_s"] == 10.0 and "Runge-Kutta" in s["solver"]
    assert s["modelling_choices"] == MODELLING_CHOICES
    assert s["observer_gains"]["l1"] == pytest.approx(4500.0)
    assert data["controllers"]["pid"]["estimation"] is None
    assert "arrays" not in one and "arrays" in cfo.to_dict(arrays=True)


def test_paper_ranking_and_claims_as_data(case2):
    """Section 4: CFO-BSMC has the smallest indices, PID the largest (Case 2)."""
    m = {c: r.metrics for c, r in case2.results.items()}
    for key in ("mae", "rmse_eq47", "rmse", "itae_eq48", "max_abs_error"):
        assert getattr(m["cfo"], key) < getattr(m["eso"], key) < getattr(m["pid"], key), key
    est = {c: case2.results[c].estimation for c in ("cfo", "eso")}
    assert est["cfo"].rms_error < est["eso"].rms_error   # "CFO obtains a higher estimation accuracy"
    table = case2.table
    assert [r.controller for r in table.rows] == ["pid", "eso", "cfo"]
    assert all(r.printed for r in table.rows)
    claims = [c for c in table.comparisons if c.equation.startswith("Section 4")]
    assert len(claims) == 4
    assert table.improvements["mae"]["pid"] == pytest.approx(
        100 * (1 - m["cfo"].mae / m["pid"].mae))
    for r in case2.results.values():
        assert not r.validity["pressure_limit_reached"] and not r.validity["saturated"]


def test_case1_table_and_shorter_run():
    s = simulate_all(1, duration=2.0)
    assert s.table.case == "case1" and not s.table.comparisons
    assert s.results["cfo"].metrics.mae < s.results["pid"].metrics.mae
    assert s.results["pid"].time[-1] == pytest.approx(2.0)


def test_user_scenario_and_options():
    r = simulate({"x_d": "0.01*sin(2*t)", "f_d": "200"}, "eso", duration=0.5, u_max=10.0, seed=1,
                 noise_std=(1e-7, 0, 0))
    assert r.scenario.name == "user" and r.settings["u_max_V"] == 10.0
    assert r.settings["noise_std"]["x1_m"] == 1e-7


def test_figures(case2, tmp_path):
    written = plots.save_simulation_figures(case2, tmp_path)
    names = sorted(p.name for p in written)
    assert names == sorted(f"case2_{k}.{ext}" for k in ("tracking", "error", "estimation", "control")
                           for ext in ("svg", "png"))
    assert all(p.stat().st_size > 1000 for p in written)
