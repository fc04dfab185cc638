"""The paper's printed items against the derivation, and the comparison registry."""

import numpy as np
import pytest
import sympy as sp

from ehss_design.studies import paper
from ehss_design.model import symbolic
from ehss_design.studies.paper import PRINTED, Comparison


#: The PRINTED entries of the plant, the CFO, placement and the Section 4 gains.
KEYS = ("eq (4)", "eq (5): R1", "eq (5): R2", "eq (5): F", "eq (5): phi", "Section 2: R1 and R2",
        "eq (8): dx4", "eq (13)", "eq (14): A_c", "eq (14): B", "eq (15)", "eq (16)",
        "Theorem 1 proof: Routh array", "eq (21)", "eq (22)", "Section 4: CFO gains",
        "Section 4: ESO gains", "Section 4: ESO/CFO maximum gain ratio")


@pytest.fixture(scope="module")
def fast_comparisons():
    """Comparisons of the KEYS items (eqs 4-22, Section 4 gains), by equation."""
    found = {}
    for keys, (fn, slow) in paper._COMPARISONS.items():
        if keys[0] in KEYS:
            for c in paper._run(keys, fn):
                found[c.equation] = c
    return found


#: equation -> whether the paper agrees with the derivation (established by hand:
#: see the comments in each test below for the independent reasoning)
EXPECTED = {
    "eq (4)": True,
    "eq (5): R1": True, "eq (5): R2": True, "eq (5): phi": True, "eq (5): F": False,
    "Section 2: R1 and R2": False,
    "eq (8): dx4": False, "eq (13)": False,
    "eq (14): A_c": True, "eq (14): B": True, "eq (16)": True,
    "eq (15), first inequality": True, "eq (15), second inequality": False,
    "Theorem 1 proof: Routh array, s^4 row": True, "Theorem 1 proof: Routh array, s^3 row": True,
    "Theorem 1 proof: Routh array, s^2 row": False, "Theorem 1 proof: Routh array, s^1 row": False,
    "Theorem 1 proof: Routh array, s^0 row": True,
    "eq (21)": True, "eq (22)": True,
    **{f"Section 4: CFO {k}": True for k in ("l1", "l2", "l3", "lambda")},
    **{f"Section 4: ESO {k}": True for k in ("le1", "le2", "le3", "le4")},
    **{f"Section 4: ESO {k} formula": True for k in ("le1", "le2", "le3", "le4")},
    "Section 4: ESO/CFO maximum gain ratio": False,
}


def test_every_item_has_the_expected_verdict(fast_comparisons):
    assert {k: c.agrees for k, c in fast_comparisons.items()} == EXPECTED


def test_printed_and_derived_expressions_parse(fast_comparisons):
    for c in fast_comparisons.values():
        assert isinstance(c, Comparison)
        if c.equation.startswith("Section 2"):
            continue  # a sentence, not an expression
        sp.sympify(c.printed)
        sp.sympify(c.derived)
        assert c.to_dict() == {"equation": c.equation, "printed": c.printed, "derived": c.derived,
                               "agrees": c.agrees, "note": c.note}


def test_eq5_F_load_force_terms(fast_comparisons):
    """By hand: m dddx = A dP_L - B ddx - df_d and ddx = (A P_L - B x2 - f_d)/m."""
    m, B, f_d = symbolic.m, symbolic.B, symbolic.f_d
    df_d, phi = sp.Symbol("df_d", real=True), sp.Symbol("phi", real=True)
    derived = paper.parse_printed(fast_comparisons["eq (5): F"].derived)
    assert sp.simplify(derived - (phi * symbolic.P_L + B * f_d / m ** 2 - df_d / m)) == 0
    assert "coefficient of f_d" in fast_comparisons["eq (5): F"].note


def test_eq15_second_inequality_differs_by_2_lam_l1sq_l3(fast_comparisons):
    """Hurwitz: Delta_3 = a1 a2 a3 - a3^2 - a1^2 a4; the paper has + a1^2 a4."""
    l1, l2, l3, lam = symbolic.l1, symbolic.l2, symbolic.l3, symbolic.lam
    a1, a2, a3, a4 = l1, l2 + lam * l1, l3 + lam * l2, lam * l3
    hurwitz = sp.expand(a1 * a2 * a3 - a3 ** 2 - a1 ** 2 * a4)
    c = fast_comparisons["eq (15), second inequality"]
    assert sp.expand(paper.parse_printed(c.derived) - hurwitz) == 0
    assert sp.expand(paper.parse_printed(c.printed) - hurwitz) == 2 * lam * l1 ** 2 * l3
    assert "unstable" in c.note and "0.2774" in c.note
    # the counterexample in the note satisfies the printed inequalities
    g = paper.EQ15_COUNTEREXAMPLE
    subs = {l1: g["l1"], l2: g["l2"], l3: g["l3"], lam: g["lambda"]}
    assert all(float(paper.parse_printed(p).subs(subs)) > 0 for p in PRINTED["eq (15)"])
    assert max(np.roots([float(x.subs(subs)) for x in (sp.S.One, a1, a2, a3, a4)]).real) > 0


def test_routh_s2_row_is_missing_the_division_by_l1(fast_comparisons):
    c = fast_comparisons["Theorem 1 proof: Routh array, s^2 row"]
    assert "printed = (l1) * derived" in c.note


def test_gain_ratio_is_360(fast_comparisons):
    """le4 / l3 = 16 omega^4 / (20 omega^3) = 0.8 * 450 = 360, not 240."""
    c = fast_comparisons["Section 4: ESO/CFO maximum gain ratio"]
    assert float(c.derived) == pytest.approx(0.8 * 450) and c.printed == "240"


def test_eq22_note_states_uniqueness(fast_comparisons):
    note = fast_comparisons["eq (22)"].note
    assert "discriminant -7*omega**2" in note and "only one" in note


def test_section4_printed_gains_are_entered_once():
    cfo = PRINTED["Section 4: CFO gains"]
    assert (cfo["l1"], cfo["l2"], cfo["l3"], cfo["lambda"]) == (4.5e3, 5.0625e6, 1.8225e9, 360)


def test_printed_symbolic_entries_parse():
    for key in ("eq (5): R1", "eq (5): R2", "eq (5): F", "eq (5): phi", "eq (13)", "eq (14): A_c",
                "eq (14): B", "eq (16)"):
        paper.parse_printed(PRINTED[key])


@pytest.fixture
def scratch_entry():
    key = "test: scratch item"
    PRINTED[key] = "2*omega"
    yield key
    PRINTED.pop(key, None)
    for keys in [k for k in paper._COMPARISONS if key in k]:
        del paper._COMPARISONS[keys]


def test_registry_adds_items_independently(scratch_entry):
    assert scratch_entry in paper.unchecked()

    @paper.comparison(scratch_entry)
    def _scratch(printed):
        return paper.same_expression(scratch_entry, printed, 3 * symbolic.omega)

    assert scratch_entry not in paper.unchecked()
    (c,) = paper.compare(scratch_entry)
    assert not c.agrees and c.note == "printed = (2/3) * derived"
    assert c in paper.errata(include_slow=False)
    with pytest.raises(ValueError):
        paper.comparison(scratch_entry)(_scratch)


def test_registry_slow_flag_and_missing_entries(scratch_entry):
    @paper.comparison(scratch_entry, slow=True)
    def _slow(printed):
        return [paper.same_number(scratch_entry, 1.0, 1.0)]

    assert all(c.equation != scratch_entry for c in paper.compare_all(include_slow=False))
    PRINTED.pop(scratch_entry)
    with pytest.raises(KeyError):
        paper.compare(scratch_entry)
