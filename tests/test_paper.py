"""The paper's printed values as data (studies.printed)."""

import ast
import importlib
import json
import pathlib

import pytest
import sympy as sp

from ehss_design.studies import printed
from ehss_design.studies.printed import AUDIT, CHECKS, KINDS, NUMBERS, PARTS, PRINTED

RECONCILED = pathlib.Path("/work/audit/reconciled.json")
SOURCE = pathlib.Path(printed.__file__)


def test_printed_module_is_plain_data_and_imports_nothing():
    tree = ast.parse(SOURCE.read_text())
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.ClassDef, ast.Lambda))]


def test_the_old_compatibility_module_is_gone():
    with pytest.raises(ImportError):
        importlib.import_module("ehss_design.studies.paper")


def test_keys_other_modules_still_read_are_present():
    for key in ("Section 4: CFO gains", "Section 4: ESO gains", "Table 2: pid", "Table 2: eso", "Table 2: cfo",
                "Introduction: CFO system type", "Introduction: ESO system type",
                "Introduction: CFO zero steady-state error orders",
                "Theorem 1: zero steady-state error when this derivative of f_u vanishes",
                "Section 4: ESO/CFO maximum gain ratio",
                "Section 4: E_MAE improvement CFO-BSMC vs PID (%)",
                "Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)"):
        assert key in PRINTED
    cfo = PRINTED["Section 4: CFO gains"]
    assert (cfo["l1"], cfo["l2"], cfo["l3"], cfo["lambda"]) == (4.5e3, 5.0625e6, 1.8225e9, 360)
    assert set(PRINTED["Section 4: ESO gains"]["values"]) == {"le1", "le2", "le3", "le4"}
    assert set(PRINTED["Table 2: pid"]) == {"mae", "rmse_eq47", "itae_eq48"}


def test_audit_is_the_reconciled_audit():
    """Every reconciled item, field by field, in the reviewers' order; notes kept verbatim."""
    reconciled = json.loads(RECONCILED.read_text()) if RECONCILED.exists() else None
    assert len(AUDIT) == 132
    assert len({a["id"] for a in AUDIT}) == 132
    if reconciled is not None:
        for ours, theirs in zip(AUDIT, reconciled):
            for key in ("id", "item", "place", "location", "printed", "kind", "check", "note"):
                assert ours[key] == theirs[key], (ours["id"], key)
            assert list(ours["equations"]) == theirs["equations"]
            assert list(ours["found_by"]) == theirs["found_by"]


def test_audit_fields_by_kind_and_check():
    for a in AUDIT:
        assert a["kind"] in KINDS and a["check"] in CHECKS
        assert all(isinstance(n, int) and 1 <= n <= 48 for n in a["equations"])
        assert ("decides" in a) == (a["kind"] == "extraction"), a["id"]
        assert ("why" in a) == (a["kind"] == "unchecked"), a["id"]
        assert ("reading" in a) == (a["check"] == "reading"), a["id"]
        for key in ("decides", "why", "reading"):
            assert key not in a or (isinstance(a[key], str) and a[key])


def test_counts_by_kind_are_the_reconciled_ones():
    counts = {k: sum(a["kind"] == k for a in AUDIT) for k in KINDS}
    assert counts == {"agrees": 71, "error": 8, "slip": 16, "conservative": 6, "extraction": 3, "remark": 19,
                      "unchecked": 9}


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for v in value.values():
            yield from _strings(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _strings(v)


def test_printed_strings_parse():
    from ehss_design.studies.audit import parse

    skip = {"Table 1: units", "Table 2: units", "Section 4: perturbed parameters",
            "Section 2: R1 and R2 are certain constants", "Section 4: observer with less noise amplification",
            "Section 4.2: tracking error ordering", "Section 4.1: tracking error ordering",
            "Section 4.1: more accurate estimate", "Theorem 1: steady-state estimation error", "eq (19)"}
    for key, value in PRINTED.items():
        if key in skip:
            continue
        for text in _strings(value):
            assert isinstance(parse(text), (sp.Basic, sp.MatrixBase)), (key, text)


def test_numbers_and_parts_are_well_formed():
    ids = {a["id"] for a in AUDIT}
    for n in NUMBERS:
        assert isinstance(n["value"], (int, float)) and n["place"] in ("abstract", "section4", "table1", "table2",
                                                                       "conclusions")
        assert n["words"] and n["ids"] and set(n["ids"]) <= ids, n
    assert sum(n.get("part") == "Table 1" for n in NUMBERS) == 8
    assert sum(n.get("part") == "Table 2" for n in NUMBERS) == 9
    assert [p["part"] for p in PARTS] == ["Theorem 1", "Theorem 1 proof", "Theorem 2", "Theorem 2 proof",
                                          "Table 1", "Table 2"]
