"""Coverage of the paper check: every equation 1-48, the theorems and proofs, both tables, every number."""

import pytest

from ehss_design.studies import audit as A
from ehss_design.studies.printed import AUDIT, NUMBERS

pytestmark = pytest.mark.slow  # one full audit (about 3-5 s)


@pytest.fixture(scope="module")
def paper_audit():
    return A.audit()


@pytest.fixture(scope="module")
def paper_coverage(paper_audit):
    return A.coverage(paper_audit)


def test_full_coverage(paper_coverage):
    cv = paper_coverage
    assert cv.complete, cv.uncovered
    assert sorted(cv.equations) == list(range(1, 49))
    assert all(cv.equations[n] for n in range(1, 49))
    assert set(cv.parts) == {"Theorem 1", "Theorem 1 proof", "Theorem 2", "Theorem 2 proof", "Table 1", "Table 2"}
    assert all(cv.parts.values())
    assert set(cv.table1) == {"m", "V_t", "beta_e", "A", "k_t", "P_s", "C_t", "B"}
    assert set(cv.table2) == {f"{c}/{m}" for c in ("pid", "eso", "cfo") for m in ("mae", "rmse_eq47", "itae_eq48")}
    assert all(cv.table1.values()) and all(cv.table2.values())


def test_every_number_is_covered_and_found_in_its_items(paper_coverage):
    assert len(paper_coverage.numbers) == len(NUMBERS)
    for n in paper_coverage.numbers:
        assert n["covered"] and n["found"], n
        assert {r["id"] for r in n["covered_by"]} == set(n["ids"])


def test_a_number_no_item_prints_is_not_covered(paper_audit):
    bogus = ({**NUMBERS[0], "value": 12345.0},
             {**NUMBERS[1], "ids": ("no_such_item",)})
    cv = A.coverage(paper_audit, numbers=bogus)
    assert not cv.complete and cv.uncovered["numbers"] == [0, 1]


def test_theorem_parts_are_covered_by_items_on_their_lines(paper_coverage):
    ids = {p: {r["id"] for r in refs} for p, refs in paper_coverage.parts.items()}
    assert {"eq15_first_inequality", "eq15_second_inequality", "theorem1_hypothesis"} <= ids["Theorem 1"]
    assert {"eq16_char_poly", "routh_row_s1", "eq17", "eq18", "eq19"} <= ids["Theorem 1 proof"]
    assert {"theorem2_gain_conditions", "theorem2_exponential_stability"} <= ids["Theorem 2"]
    assert {"eq38_dV3_after_u", "eq44_alpha0", "eq45_solution", "thm2_proof_conclusion"} <= ids["Theorem 2 proof"]


def test_unchecked_references_carry_the_reason(paper_coverage):
    refs = [r for rs in paper_coverage.equations.values() for r in rs if r["kind"] == "unchecked"]
    assert refs and all(r["reason"] for r in refs)
    table2 = paper_coverage.table2["pid/mae"]
    assert table2[0]["reason"] == "needs the report's Case 2 run"


def test_audit_summary_counts(paper_audit):
    s = A.summary(paper_audit)
    assert s.total == len(AUDIT) == 132
    assert s.errors == 8
    assert s.others == {"agrees": 71, "slip": 16, "conservative": 6, "extraction": 3, "remark": 19, "unchecked": 9}
    assert s.automatic == 95 and s.needs_run == 9 and s.inconsistent == 0
    assert s.agree + s.differ == s.automatic
    assert set(s.to_dict()) == {"total", "errors", "others", "automatic", "agree", "differ", "needs_run",
                                "inconsistent"}


def test_whole_audit_is_consistent_and_json_safe(paper_audit, paper_coverage):
    import json

    assert paper_audit.inconsistent == ()
    assert [c.id for c in paper_audit.comparisons] == [a["id"] for a in AUDIT]
    text = json.dumps({"audit": paper_audit.to_dict(), "coverage": paper_coverage.to_dict(),
                       "summary": A.summary(paper_audit).to_dict()})
    assert '"runs": {"case2": null' in text
