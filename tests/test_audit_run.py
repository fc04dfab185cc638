"""The paper check with the report's own Case 2 run (simulated once here, never inside the audit)."""

import json

import pytest

from ehss_design.design import Design
from ehss_design.errors import InputError
from ehss_design.simulation import simulate_all
from ehss_design.studies import audit as A
from ehss_design.studies.audit import indices
from ehss_design.studies.printed import PRINTED

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def case2():
    return simulate_all(Design.paper(), "case2")


@pytest.fixture(scope="module")
def run_audit(case2):
    """The audit of the run, with every simulation entry point disabled while it runs."""
    import importlib

    def refuse(*args, **kwargs):
        raise AssertionError("the audit must not simulate")

    with pytest.MonkeyPatch.context() as mp:
        for name in ("ehss_design.simulation", "ehss_design.simulation.runs"):
            module = importlib.import_module(name)
            mp.setattr(module, "simulate_all", refuse)
            mp.setattr(module, "simulate", refuse)
        return A.audit(case2)


def test_consistent_with_the_run_and_only_case1_left_unchecked(run_audit):
    assert run_audit.inconsistent == ()
    s = A.summary(run_audit)
    assert s.needs_run == 1 and s.automatic == 103
    (left,) = [c for c in run_audit.comparisons if "needs" in c.data]
    assert left.id == "sec4_case1_figure_claims" and left.note == "needs the report's Case 1 run"
    json.dumps(run_audit.to_dict())
    assert run_audit.runs.to_dict() == {"case2": "case2", "case1": None, "observers": False}


def test_table2_rows_compare_each_printed_value_with_the_run(run_audit, case2):
    for controller in ("pid", "eso", "cfo"):
        c = run_audit.comparison(f"table2_{controller}_row")
        assert c.kind == "unchecked" and isinstance(c.agrees, bool)
        for metric, printed in PRINTED[f"Table 2: {controller}"].items():
            assert c.data["ratio"][metric] == pytest.approx(case2.table.rows[controller][metric] / printed)
        assert c.agrees is all(abs(r - 1) <= A.TABLE2_RTOL for r in c.data["ratio"].values())


def test_percentages_agree_from_the_printed_table_and_differ_from_the_run(run_audit, case2):
    whole = run_audit.comparison("table2_whole")
    assert whole.agrees is False
    by_claim = {p["claim"]: p for p in whole.data["percentages"]}
    for metric, base, key in indices._CLAIMS:
        p = by_claim[key]
        rows = case2.table.rows
        assert p["run"] == pytest.approx(100 * (1 - rows["cfo"][metric] / rows[base][metric]))
        t = {c: PRINTED[f"Table 2: {c}"] for c in ("cfo", base)}
        assert p["from_printed_table"] == pytest.approx(100 * (1 - t["cfo"][metric] / t[base][metric]))
    # the ESO-BSMC row is where the reproduction fails: its percentages move by more than a point
    assert abs(by_claim[indices._CLAIMS[1][2]]["run"] - 99.76) > 1.0
    for item_id in ("sec4_mae_pct_vs_eso", "sec4_rmse_pct_vs_pid", "sec4_rmse_pct_vs_eso"):
        assert run_audit.comparison(item_id).agrees is True


def test_eq47_eq48_items_use_the_runs_numbers(run_audit, case2):
    eq47 = run_audit.comparison("eq47_rmse")
    pid = eq47.data["run"]["pid"]
    assert pid["eq47_below_mae"] and pid["rmse_eq47"] == case2.table.rows["pid"]["rmse_eq47"]
    assert all(r["eq47_below_rms"] for r in eq47.data["run"].values())
    eq48 = run_audit.comparison("eq48_itae")
    assert all(v == pytest.approx(1.0, abs=1e-3) for v in eq48.data["run"].values())
    below = run_audit.comparison("table2_rmse_below_mae")
    assert below.data["run_eq47_below_mae"]["pid"] is True


def test_figure_claims_are_supported_by_the_run_but_stay_unchecked(run_audit):
    fig9 = run_audit.comparison("sec4_case2_fig9_estimation")
    assert fig9.kind == "unchecked" and fig9.agrees is True
    est = fig9.data["estimation"]
    assert est["eso"]["lag_s"] > est["cfo"]["lag_s"]
    assert est["cfo"]["relative_rms_error"] < est["eso"]["relative_rms_error"]
    assert fig9.data["linear_lag_deg_at_pi"]["eso"] == pytest.approx(1.0, abs=0.01)
    assert run_audit.comparison("sec4_case2_fig10_controls").kind == "unchecked"
    assert run_audit.comparison("concl_cfo_accurate_estimate").kind == "unchecked"


def test_run_items_use_their_printed_arguments(case2):
    from test_audit import Poison, PoisonUsed

    runs = A.Runs(case2=case2)
    for check in A.CHECKS.values():
        if not check.needs or "case1" in check.needs:
            continue
        for k in range(len(check.keys)):
            values = [PRINTED[key] for key in check.keys]
            values[k] = Poison()
            with pytest.raises(PoisonUsed):
                check.function(*values, runs=runs)


def test_a_run_of_the_wrong_scenario_or_design_is_refused(case2):
    with pytest.raises(InputError):
        A.audit({"case1": case2})
    other = simulate_all(Design.paper().with_values({"observer.bandwidth": 300.0}), "case2")
    with pytest.raises(InputError, match="paper's design"):
        A.audit(other)
