"""simulate / simulate_all: result objects, the comparison table for both cases, the paper's ranking."""

import json

import numpy as np
import pytest

from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.simulation import engine
from ehss_design.simulation.metrics import tracking_metrics
from ehss_design.simulation.runs import engine_options, simulate, simulate_all

DESIGN = Design.paper()


@pytest.fixture(scope="module")
def case2():
    engine.warm_up()
    return simulate_all(DESIGN, "case2")


@pytest.mark.slow
def test_result_fields_and_serialisation(case2):
    cfo = case2.results["cfo"]
    assert cfo.time[0] == 0.0 and cfo.time[-1] == pytest.approx(10.0)
    assert np.allclose(np.diff(cfo.time), 1e-4)
    np.testing.assert_allclose(cfo.error, cfo.position - cfo.reference)
    assert cfo.metrics == tracking_metrics(cfo.time, cfo.error)
    assert cfo.metrics.samples == 100000
    data = json.loads(json.dumps(case2.to_dict(), allow_nan=False))
    one = data["controllers"]["cfo"]
    assert set(one) >= {"settings", "metrics", "estimation", "effort", "validity"}
    assert set(one["metrics"]) == {"mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error",
                                   "samples", "sample_period"}
    assert set(one["effort"]) == {"control_rms", "control_peak", "energy", "total_variation"}
    s = one["settings"]
    assert s["step_s"] == engine.DEFAULT_STEP and s["duration_s"] == 10.0 and "Runge-Kutta" in s["solver"]
    assert s["gains"]["l1"] == pytest.approx(4500.0) and s["gains"]["filter_gain"] == pytest.approx(360.0)
    assert s["gains_provenance"]["observer"]["bandwidth"] == 450.0
    assert s["gains_provenance"]["law"]["method"] == "explicit"
    assert data["controllers"]["pid"]["estimation"] is None
    assert "arrays" not in one and "arrays" in cfo.to_dict(arrays=True)
    response = cfo.to_timeresponse()
    np.testing.assert_array_equal(response.outputs[list(response.output_labels).index("e1")], cfo.error)


@pytest.mark.slow
def test_paper_ranking(case2):
    """Section 4: CFO-BSMC has the smallest indices, PID the largest (Case 2)."""
    m = {c: r.metrics for c, r in case2.results.items()}
    for key in ("mae", "rmse_eq47", "rmse", "itae_eq48", "max_abs_error"):
        assert getattr(m["cfo"], key) < getattr(m["eso"], key) < getattr(m["pid"], key), key
    est = {c: case2.results[c].estimation for c in ("cfo", "eso")}
    assert est["cfo"].rms_error < est["eso"].rms_error   # "CFO obtains a higher estimation accuracy"
    table = case2.table
    assert table.controllers == registry.names() and table.reference == "cfo"
    assert table.improvements["mae"]["pid"] == pytest.approx(100 * (1 - m["cfo"].mae / m["pid"].mae))
    assert set(table.improvements["mae"]) == set(registry.names()) - {"cfo"}
    for r in case2.results.values():
        assert not r.validity["pressure_limit_reached"] and not r.validity["saturated"]


def test_case1_table_and_shorter_run():
    s = simulate_all(DESIGN, "case1", options=engine_options(DESIGN, duration=2.0))
    assert s.table.scenario == "case1"
    assert s.results["cfo"].metrics.mae < s.results["pid"].metrics.mae
    assert s.results["pid"].time[-1] == pytest.approx(2.0)


def test_user_scenario_and_options():
    options = engine.EngineOptions(duration=0.5, u_max=10.0, seed=1, noise_std=(1e-7, 0, 0))
    r = simulate(DESIGN, "eso", {"x_d": "0.01*sin(2*t)", "f_d": "200"}, options=options)
    assert r.scenario.name == "user" and r.settings["u_max_V"] == 10.0
    assert r.settings["noise_std"]["x1_m"] == 1e-7
    assert engine_options(DESIGN.with_values({"simulation.u_max": 3.0}), duration=0.5).u_max == 3.0


def test_other_true_plant_keeps_the_designs_model():
    heavier = DESIGN.plant.replace(m=33.0)
    r = simulate(DESIGN, "cfo", "case2", options=engine_options(DESIGN, duration=0.2), plant=heavier)
    assert r.settings["plant"]["m"] == 33.0 and r.settings["nominal_plant"]["m"] == 30.0


def test_a_load_beyond_the_force_capacity_is_refused():
    """|f_d| >= P_s A (9047 N) cannot be held by any valve command: an InputError before any run."""
    with pytest.raises(InputError, match="force capacity") as info:
        simulate(DESIGN, "cfo", {"x_d": "0", "f_d": "9500*sin(pi*t)"}, options=engine_options(DESIGN, duration=1.0))
    assert info.value.field.endswith("f_d")
