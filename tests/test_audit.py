"""The paper check (studies.audit), item by item, without simulations.

The verdict of every item is computed by the toolkit and must agree with the
audited kind; the comparison functions must use the printed values they are given.
"""

import inspect
import json
import math

import numpy as np
import pytest
import sympy as sp

from ehss_design.design import bsmc
from ehss_design.errors import InputError
from ehss_design.studies import audit as A
from ehss_design.studies.audit import common, coverage_summary, indices
from ehss_design.studies.printed import AUDIT, PRINTED

BY_ID = {a["id"]: a for a in AUDIT}
CHECKED = [a["id"] for a in AUDIT if a["check"] != "reading"]
NEEDS_RUN = {i for i, c in A.CHECKS.items() if c.needs}


# ----------------------------------------------------------------------------- the registry

def test_every_non_reading_item_has_one_comparison_and_reading_items_none():
    assert set(A.CHECKS) == set(CHECKED)
    assert len(A.CHECKS) == 104
    assert not {a["id"] for a in AUDIT if a["check"] == "reading"} & set(A.CHECKS)


def test_comparison_functions_take_exactly_their_printed_values():
    for item_id, check in A.CHECKS.items():
        assert check.keys and all(k in PRINTED for k in check.keys), item_id
        params = inspect.signature(check.function).parameters
        positional = [p for p in params.values() if p.name != "runs"]
        assert len(positional) == len(check.keys), (item_id, list(params))
        assert ("runs" in params) == bool(check.needs or check.optional), item_id


def test_items_that_need_a_run_are_unchecked_with_the_reason():
    for item_id in NEEDS_RUN:
        c = A.compare(item_id)
        assert (c.kind, c.agrees, c.derived) == ("unchecked", None, "")
        assert c.note in ("needs the report's Case 2 run", "needs the report's Case 1 run")
        assert c.data["audited_kind"] == BY_ID[item_id]["kind"]


# ----------------------------------------------------------------------------- the consistency rule

@pytest.mark.parametrize("item_id", [a["id"] for a in AUDIT])
def test_verdict_is_consistent_with_the_audited_kind(item_id):
    """An `agrees` item compares as agreeing; error/slip/conservative/extraction with a symbolic or
    numeric check compare as differing; reading items carry no verdict."""
    entry = BY_ID[item_id]
    c = A.compare(item_id)
    assert (c.id, c.item, c.place, c.check) == (entry["id"], entry["item"], entry["place"], entry["check"])
    assert c.equations == tuple(entry["equations"])
    if entry["check"] == "reading":
        assert c.agrees is None and c.kind == entry["kind"] and c.note == entry["note"]
        return
    if item_id in NEEDS_RUN:
        assert c.agrees is None
        return
    assert isinstance(c.agrees, bool) and c.kind == entry["kind"]
    if entry["kind"] == "agrees":
        assert c.agrees is True, (item_id, c.derived, c.data)
    if entry["kind"] in ("error", "slip", "conservative", "extraction") and entry["check"] in ("symbolic",
                                                                                                "numeric"):
        assert c.agrees is False, (item_id, c.derived, c.data)
    assert A.consistent(c)
    json.dumps(c.to_dict())


def _comparison(kind, check, agrees):
    return A.Comparison("x", "x", (), "equation", kind, check, "", "", agrees, "", {})


def test_consistent_rule_itself():
    assert A.consistent(_comparison("agrees", "symbolic", True))
    assert not A.consistent(_comparison("agrees", "numeric", False))
    assert not A.consistent(_comparison("error", "symbolic", True))
    assert not A.consistent(_comparison("extraction", "numeric", True))
    assert A.consistent(_comparison("error", "symbolic", False))
    assert A.consistent(_comparison("remark", "numeric", True))
    assert A.consistent(_comparison("unchecked", "simulation", False))
    assert A.consistent(_comparison("slip", "reading", None))


# ----------------------------------------------------------------------------- the printed values are used

class PoisonUsed(Exception):
    pass


class Poison:
    """A printed value that raises as soon as the comparison touches it."""

    def _raise(self, *args, **kwargs):
        raise PoisonUsed()

    __getattr__ = __getitem__ = __iter__ = __len__ = __contains__ = _raise
    __str__ = __repr__ = __float__ = __int__ = __index__ = __bool__ = __hash__ = _raise
    __eq__ = __ne__ = __lt__ = __le__ = __gt__ = __ge__ = _raise
    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = __truediv__ = __rtruediv__ = _raise
    __neg__ = __pow__ = __rpow__ = __format__ = _raise


@pytest.mark.parametrize("item_id", sorted(set(A.CHECKS) - NEEDS_RUN))
def test_every_printed_argument_is_used(item_id):
    check = A.CHECKS[item_id]
    kwargs = {"runs": A.Runs()} if (check.needs or check.optional) else {}
    for k in range(len(check.keys)):
        values = [PRINTED[key] for key in check.keys]
        values[k] = Poison()
        with pytest.raises(PoisonUsed):
            check.function(*values, **kwargs)


#: (item, replaced printed entries, verdict after the change): the comparison follows the printed value.
FLIPS = [
    ("eq15_second_inequality",
     {"eq (15)": ["l1*(lam*l1 + l2) - lam*l2 - l3",
                  "l1*(lam*l1 + l2)*(lam*l2 + l3) - (l3 + lam*l2)**2 - lam*l1**2*l3"]}, True),
    ("eq15_first_inequality", {"eq (15)": ["l1*(lam*l1 + l2) + lam*l2 - l3", PRINTED["eq (15)"][1]]}, False),
    ("sec4_gain_ratio_240", {"Section 4: ESO/CFO maximum gain ratio": 360}, True),
    ("sec4_mae_pct_vs_pid", {"Section 4: E_MAE improvement CFO-BSMC vs PID (%)": 99.94}, True),
    ("sec4_mae_pct_vs_eso", {"Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)": 99.77}, False),
    ("abstract_pct_99_93", {"Abstract: tracking accuracy improved by (%)": {"pid": 99.94, "eso": 99.76}}, True),
    ("sec4_mae_increased_wording", {"Section 4.2: E_MAE of CFO-BSMC increased by (%)":
                                    {"pid": -99.94, "eso": -99.76}}, True),
    ("eq5_F", {"eq (5): F": "phi*P_L + B/m**2*f_d - df_d/m"}, True),
    ("eq5_R1", {"eq (5): R1": "-4*A**2*beta_e/(m*V_t) - B**2/m**2"}, False),
    ("sec2_R1_R2_constants", {"Section 2: R1 and R2 are certain constants": ["R1"]}, True),
    ("eq8_dx4", {"eq (8): dx4": "df_u"}, True),
    ("eq13_error_system", {"eq (13)": "A_c*E_c + B*df_u"}, True),
    ("routh_row_s2", {"Theorem 1 proof: Routh array": [PRINTED["Theorem 1 proof: Routh array"][0],
                                                        PRINTED["Theorem 1 proof: Routh array"][1],
                                                        ["(l1*(lam*l1 + l2) - lam*l2 - l3)/l1", "lam*l3"],
                                                        *PRINTED["Theorem 1 proof: Routh array"][3:]]}, True),
    ("intro_cfo_type_iii", {"Introduction: CFO system type": 4}, True),
    ("intro_eso_type_i", {"Introduction: ESO system type": 2}, False),
    ("eq34_dx3d", {"eq (34): dx3d": PRINTED["eq (34): dx3d"].replace("ddddx_d", "dddx_d")}, True),
    ("eq38_dV3_after_u", {"eq (38): dV3": "-k1*e1**2 - (k2 + c2)*e2**2 - k3*S**2 + e_c4*S + e2*S - c1*e1*e2"}, True),
    ("eq42_bound", {"eq (42)": "-(k1 - c1/2)*e1**2 - (k2 + c2 - (c1 + 1)/2)*e2**2 - (k3 - 1/2)*S**2"}, True),
    ("eq43_decay", {"eq (43)": "-2*alpha0*V3"}, True),
    ("eq44_alpha0", {"eq (44): alpha0": "2*Min(k1 - c1/2, k2 + c2 - (c1 + 1)/2, k3 - 1/2)"}, True),
    ("eq41_young", {"eq (41)": [["Abs(e2*S)", "e2**2/4 + S**2/4"], PRINTED["eq (41)"][1]]}, False),
    ("eq40_abs_bound", {"eq (40)": [PRINTED["eq (40)"][0],
                                    "-k1*e1**2 - k2*e2**2 - k3*S**2 + e2*S - Abs(c1*e1*e2)"]}, False),
    ("theorem2_gain_conditions", {"Theorem 2: conditions": ["k1 > 0", "k2 > 0", "k3 > 0"]}, True),
    ("eq1_force_balance", {"eq (1)": "Eq(P_L*A, m*ddx_p - B*dx_p + f_d)"}, False),
    ("eq2_pressure_dynamics", {"eq (2)": "Eq(dP_L, 4*beta_e/V_t*(Q_L - A*dx_p + C_t*P_L))"}, False),
    ("eq6_lumped_disturbance", {"eq (6)": "Delta_R1*x2 + Delta_R2*u - F"}, False),
    ("eq22_solution", {"eq (22)": {**PRINTED["eq (22)"], "lam": "5*omega/4"}}, False),
    ("eq45_solution", {"eq (45)": "V3_0*exp(-2*alpha0*t)"}, False),
    ("table1_m", {"Table 1": {**PRINTED["Table 1"], "m": -30}}, False),
    ("table1_Ps", {"Table 1: units": {**PRINTED["Table 1: units"], "P_s": "kg"}}, False),
    ("sec4_case2_definition", {"Section 4.2: Case 2": {"x_d": "0.05*sin(pi*t)", "f_d": "10000 + 3500*sin(pi*t)"}},
     False),
    ("sec4_bsmc_gains", {"Section 4: BSMC gains": {**PRINTED["Section 4: BSMC gains"], "k1": 5.0}}, False),
    ("sec4_cfo_gains", {"Section 4: CFO gains": {**PRINTED["Section 4: CFO gains"], "l2": 5.1e6}}, False),
    ("sec4_perturbation_attribution", {"Section 4: perturbed parameters":
                                       {"parameters": ["B", "C_t", "beta_e"], "coefficients": ["R1", "R2"]}}, True),
    ("intro_noise_claim", {"Section 4: observer with less noise amplification": "eso"}, True),
    ("eq47_rmse", {"eq (47)": "sqrt(Sum(e[i]**2, (i, 1, N))/N)"}, True),
    ("eq48_itae", {"eq (48)": "Sum(i*T_s**2*Abs(e[i]), (i, 1, N))"}, True),
    ("eq46_mae", {"eq (46)": "Sum(Abs(e[i]), (i, 1, N))/(N - 1)"}, False),
    ("table2_rmse_below_mae", {"Table 2: pid": {**PRINTED["Table 2: pid"], "rmse_eq47": 6.011e-3},
                               "Table 2: eso": {**PRINTED["Table 2: eso"], "rmse_eq47": 1.757e-3}}, True),
    ("sec4_case2_tracking_ordering", {"Section 4.2: tracking error ordering": ["eso", "cfo", "pid"]}, False),
]


@pytest.mark.parametrize("item_id, replaced, expected", FLIPS, ids=[f[0] for f in FLIPS])
def test_changing_the_printed_value_flips_the_comparison(item_id, replaced, expected):
    before = A.compare(item_id)
    after = A.compare(item_id, printed=replaced)
    assert before.agrees is (not expected)
    assert after.agrees is expected
    assert after.printed != before.printed


def test_a_flipped_item_is_reported_inconsistent():
    c = A.compare("sec4_gain_ratio_240", printed={"Section 4: ESO/CFO maximum gain ratio": 360})
    assert c.kind == "error" and c.agrees is True and not A.consistent(c)


def test_unknown_printed_entry_and_item_are_input_errors():
    with pytest.raises(InputError):
        A.compare("eq1_force_balance", printed={"eq (99)": "x"})
    with pytest.raises(InputError):
        A.compare("no such item")
    with pytest.raises(InputError):
        A.audit(results={"case3": None})
    with pytest.raises(InputError):
        A.audit(results=42)


# ----------------------------------------------------------------------------- items the brief names

def test_eq15_counterexamples_satisfy_both_printed_inequalities_and_are_unstable():
    """Independent of the derivation: the characteristic polynomial (16) typed here, roots by numpy."""
    l1, l2, l3, lam = sp.symbols("l1 l2 l3 lam", positive=True)
    names = {"l1": l1, "l2": l2, "l3": l3, "lam": lam}
    printed = [sp.sympify(p, locals=names) for p in PRINTED["eq (15)"]]
    for g1, g2, g3, gl in A.EQ15_COUNTEREXAMPLES:
        subs = {l1: g1, l2: g2, l3: g3, lam: gl}
        assert all(float(p.subs(subs)) > 0 for p in printed)
        roots = np.roots([1.0, g1, g2 + gl * g1, g3 + gl * g2, gl * g3])
        assert max(roots.real) > 0
    c = A.compare("eq15_second_inequality")
    assert c.data["printed_minus_derived"] == "2*l1**2*l3*lam"
    assert all(e["derived"] < 0 < min(e["printed"]) and e["max_real_root"] > 0 for e in c.data["counterexamples"])
    assert c.data["counterexamples"][0]["max_real_root"] == pytest.approx(0.2774, abs=1e-4)


def test_alpha0_is_conservative_valid_and_twice_as_sharp_is_available():
    c = A.compare("eq44_alpha0")
    assert c.kind == "conservative" and c.agrees is False
    at = c.data["section4"]
    assert at["printed_alpha0"] == pytest.approx(40.0)
    assert at["derived_rate"] == pytest.approx(80.0)
    assert at["printed_alpha0"] < at["derived_rate"] <= at["best_rate"]
    assert at["best_rate"] == pytest.approx(99.9, abs=0.05)
    assert c.data["valid_at_section4"] and c.data["sharper_at_section4"]
    assert c.data["samples"] == c.data["valid_samples"] == c.data["sharper_samples"] == 300
    k1, k2, k3, c1, c2 = (A.NAMES[n] for n in ("k1", "k2", "k3", "c1", "c2"))
    assert common._same(A.parse(c.derived), 2 * sp.Min(k1 - c1 / 2, k2 + c2 - (c1 + 1) / 2, k3 - sp.Rational(1, 2)))
    decay = A.compare("eq43_decay")
    assert decay.kind == "conservative" and decay.agrees is False
    assert decay.data["derived_over_printed_rate"] == "2"
    assert decay.data["printed_is_valid_for_alpha0_positive"] is True


def test_eq34_four_dots_differ_literally_and_agree_as_a_third_derivative():
    c = A.compare("eq34_dx3d")
    assert c.kind == "extraction" and c.agrees is False
    assert c.data["literal_agrees"] is False and c.data["agrees_read_as_third_derivative"] is True
    assert c.data["literal_difference"] == "ddddx_d - dddx_d"


def test_eq38_printed_form_is_an_upper_bound_missing_c2_e2_squared():
    c = A.compare("eq38_dV3_after_u")
    assert c.agrees is False and c.data["derived_minus_printed"] == "-c2*e2**2"
    assert c.data["printed_is_upper_bound"] is True


def test_table2_percentages_from_the_printed_table():
    """100 (1 - CFO/base) from the printed Table 2: all four printed percentages follow, except 99.93 (99.94)."""
    t = {c: PRINTED[f"Table 2: {c}"] for c in ("pid", "eso", "cfo")}
    expected = {("mae", "pid"): 99.93934, ("mae", "eso"): 99.76360, ("rmse_eq47", "pid"): 98.75241,
                ("rmse_eq47", "eso"): 97.02234}
    for (metric, base), value in expected.items():
        assert 100 * (1 - t["cfo"][metric] / t[base][metric]) == pytest.approx(value, abs=1e-5)
    verdicts = {i: A.compare(i) for i in ("sec4_mae_pct_vs_pid", "sec4_mae_pct_vs_eso", "sec4_rmse_pct_vs_pid",
                                          "sec4_rmse_pct_vs_eso", "abstract_pct_99_93", "abstract_pct_99_76",
                                          "intro_pct_99_93", "intro_pct_99_76", "concl_pct_99_93",
                                          "concl_pct_99_76")}
    for item_id, c in verdicts.items():
        assert c.agrees is item_id.endswith(("_eso", "99_76", "rmse_pct_vs_pid")), item_id
        assert c.kind == ("slip" if not c.agrees else "agrees")
    assert verdicts["sec4_mae_pct_vs_pid"].data["rounded"] == 99.94
    assert verdicts["sec4_mae_pct_vs_pid"].data["percent"] == pytest.approx(expected[("mae", "pid")], abs=1e-5)


def test_mae_increase_wording_is_the_opposite_sign():
    c = A.compare("sec4_mae_increased_wording")
    assert c.kind == "error" and c.agrees is False
    assert c.data["change"]["pid"] == pytest.approx(-99.9393, abs=1e-4)


def test_gain_ratio_is_360_not_240():
    c = A.compare("sec4_gain_ratio_240")
    assert c.data["ratio"] == pytest.approx(0.8 * 450) and c.data["largest"] == ["le4", "l3"]


def test_type_iii_claim_is_conservative_the_cfo_is_type_four():
    c = A.compare("intro_cfo_type_iii")
    assert c.data["system_type"] == 4 and c.data["zero_error_orders"] == [0, 1, 2, 3]
    assert c.data["printed_orders_hold"] is True
    assert A.compare("intro_eso_type_i").data["system_type"] == 1


def test_eq47_is_the_standard_deviation_of_the_absolute_error():
    c = A.compare("eq47_rmse")
    assert c.data["identity_eq47_sq_rms_sq_minus_mae_sq"] is True
    assert c.data["eq47_of_constant_error_2"] == 0.0
    assert c.data["printed_value"] == pytest.approx(c.data["std_of_abs"], rel=1e-12)
    assert c.data["printed_value"] == pytest.approx(c.data["toolkit_rmse_eq47"], rel=1e-12)


def test_eq48_is_the_integral_divided_by_the_step():
    c = A.compare("eq48_itae")
    for row in c.data["test_signal"]:
        assert row["printed_times_T_s_over_integral"] == pytest.approx(1.0, abs=1e-3)
    a, b = c.data["test_signal"]
    assert b["printed"] / a["printed"] == pytest.approx(10.0, rel=1e-3)


def test_table2_rmse_below_mae_and_implied_true_rms():
    c = A.compare("table2_rmse_below_mae")
    assert c.data["printed_below_mae"] == {"pid": True, "eso": True, "cfo": False}
    assert c.data["implied_rms"]["pid"] == pytest.approx(6.011e-3, rel=1e-3)
    assert c.data["true_rms_reduction"]["pid"] == pytest.approx(99.47, abs=0.01)


def test_theorem2_conditions_are_sufficient_not_necessary():
    c = A.compare("theorem2_gain_conditions")
    assert c.data["derived_region_all_positive"] is True
    assert len(c.data["witnesses"]) == 3 and all(w["max_real_pole"] < 0 for w in c.data["witnesses"])


def test_perturbation_attribution_r2_depends_on_neither_parameter():
    c = A.compare("sec4_perturbation_attribution")
    assert c.data["depends"] == {"R1": ["B"], "R2": []}
    assert c.data["B_share_of_R1"] == pytest.approx(0.00561, abs=1e-5)
    assert c.data["B_for_plus_10_percent_R1"] == pytest.approx(1.735e4, rel=1e-3)
    assert c.data["B2_over_m2_needed_for_minus_10_percent"] < 0


def test_noise_claim_cfo_amplifies_x1_noise_more():
    c = A.compare("intro_noise_claim")
    assert c.data["peak_gain"]["cfo"] == pytest.approx(1.8225e9, rel=1e-3)
    assert c.data["peak_gain"]["eso"] == pytest.approx(1.73e8, rel=1e-2)


def test_uniqueness_of_eq22():
    c = A.compare("eq22_solution")
    assert c.data["unique"] and c.data["real_solutions"] == 1


# ----------------------------------------------------------------------------- the helpers

def test_nonnegative_prover():
    e1, e2, S = bsmc.e1, bsmc.e2, bsmc.S
    c1 = bsmc.c1
    assert common._nonnegative(e2 ** 2 / 2 + S ** 2 / 2 - sp.Abs(e2 * S), (e2, S))
    assert common._nonnegative(sp.Abs(e1 * e2) - e1 * e2, (e1, e2))
    assert common._nonnegative(c1 * (e1 - e2) ** 2, (e1, e2))
    assert not common._nonnegative(e2 ** 2 / 4 + S ** 2 / 4 - sp.Abs(e2 * S), (e2, S))
    assert not common._nonnegative(e1 * e2, (e1, e2))


def test_zero_test_is_exact_for_non_rational_expressions():
    x = sp.Symbol("x", positive=True)
    assert common._zero(sp.sqrt(x) ** 2 - x)
    assert not common._zero(sp.sqrt(x) - x)
    assert not common._zero(sp.Min(x, 1) - x)


def test_jump_detector():
    t = np.linspace(0, 1, 1001)
    smooth = np.sin(2 * np.pi * t)
    assert indices._jumps(smooth) == 0
    stepped = smooth.copy()
    stepped[500:] += 0.5
    assert indices._jumps(stepped) == 1


def test_lag_estimator():
    t = np.arange(0, 3, 1e-4)
    truth = np.sin(np.pi * t)
    assert indices._lag(t, truth, np.sin(np.pi * (t - 0.0055))) == pytest.approx(0.0055, abs=1e-4)
    assert indices._lag(t, truth, truth) == 0.0


def test_numbers_in_printed_values():
    assert 0.005 in coverage_summary._numbers_in("0.005*(1 - exp(-50*t))")
    assert math.pi in coverage_summary._numbers_in("350*sin(pi*t)")
    assert 4.0 in coverage_summary._numbers_in("a fourth-order observer")
    assert 1e-8 in coverage_summary._numbers_in({"k_t": 1e-8})
