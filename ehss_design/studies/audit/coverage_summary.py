"""What the paper audit covers (:func:`coverage`) and its counts by kind (:func:`summary`).
"""

import collections
import dataclasses
import math
import re

import sympy as sp

from ehss_design.errors import InputError
from ehss_design.results import Result
from ehss_design.studies.printed import KINDS, NUMBERS, PARTS, PRINTED
from ehss_design.studies.audit.common import Audit, Comparison, parse
from ehss_design.studies.audit.checks import CHECKS, _BY_ID


# ============================================================================ coverage and summary

@dataclasses.dataclass(frozen=True)
class Coverage(Result):
    """What covers each equation, theorem part, table entry and printed number.

    Each reference is ``{"id", "kind"}`` (plus ``"reason"`` for an unchecked item).

    Attributes
    ----------
    equations : dict
        Equation number 1..48 -> tuple of references (empty: not covered).
    parts : dict
        ``"Theorem 1"``, ``"Theorem 1 proof"``, ``"Theorem 2"``, ``"Theorem 2 proof"``,
        ``"Table 1"``, ``"Table 2"`` -> references (items located on its lines).
    table1, table2 : dict
        Parameter (``"m"``...) or value (``"pid/mae"``...) -> references.
    numbers : tuple of dict
        Each entry of :data:`NUMBERS` with ``covered_by`` (references) and ``found``
        (the ids whose printed data contain the number).
    uncovered : dict
        The equations, parts, table entries and numbers (indices) not covered.
    complete : bool
    """

    equations: dict
    parts: dict
    table1: dict
    table2: dict
    numbers: tuple
    uncovered: dict
    complete: bool


_WORDS = {"zero": 0.0, "one": 1.0, "two": 2.0, "three": 3.0, "four": 4.0, "fourth": 4.0}


def _numbers_in(value) -> list:
    """Every number in a printed value (sympy atoms of parsable strings, numerals and number words of text)."""
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, dict):
        return [x for v in value.values() for x in _numbers_in(v)]
    if isinstance(value, (list, tuple)):
        return [x for v in value for x in _numbers_in(v)]
    found = [float(m) for m in re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?:e[-+]?\d+)?", value)]
    found += [float(a) * 10.0 ** float(b) for a, b in re.findall(r"(\d+(?:\.\d+)?)\s*x\s*10\^\{?([-+]?\d+)", value)]
    found += [w for word, w in _WORDS.items() if re.search(rf"\b{word}\b", value)]
    if re.search(r"\bpi\b", value):
        found.append(math.pi)
    try:
        expr = parse(value)
        atoms = expr.atoms(sp.Number) | ({sp.pi} if expr.has(sp.pi) else set())
        found += [float(a) for a in atoms]
    except (sp.SympifyError, SyntaxError, TypeError, AttributeError, ValueError, InputError):
        pass
    return found


def _lines(location: str) -> set:
    out = set()
    for a, b in re.findall(r"(\d+)(?:-(\d+))?", location):
        out.update(range(int(a), int(b or a) + 1))
    return out


def _ref(c: Comparison) -> dict:
    ref = {"id": c.id, "kind": c.kind}
    if c.kind == "unchecked":
        ref["reason"] = c.note if c.agrees is None and "audited_kind" in c.data else _BY_ID[c.id].get("why", c.note)
    return ref


def coverage(result: Audit, numbers: tuple = NUMBERS) -> Coverage:
    """Map equations 1..48, the theorems and proofs, both tables and ``numbers`` to the items covering them.

    A number is covered when every id it names is an item of ``result`` and the
    printed data of at least one of them (its :data:`PRINTED` entries, or the
    reviewers' rendering) contains the number.
    """
    comparisons = result.comparisons
    by_id = {c.id: c for c in comparisons}
    equations = {n: tuple(_ref(c) for c in comparisons if n in c.equations) for n in range(1, 49)}
    parts = {}
    for part in PARTS:
        lines = _lines(part["lines"])
        parts[part["part"]] = tuple(_ref(c) for c in comparisons if _lines(_BY_ID[c.id]["location"]) & lines)
    entries = []
    for index, number in enumerate(numbers):
        refs = tuple(_ref(by_id[i]) for i in number["ids"] if i in by_id)
        found = []
        for i in number["ids"]:
            if i not in by_id:
                continue
            check = CHECKS.get(i)
            sources = [PRINTED[k] for k in check.keys] if check else []
            sources += [_BY_ID[i]["printed"], _BY_ID[i]["item"]]
            if any(math.isclose(x, number["value"], rel_tol=1e-9, abs_tol=1e-12) for x in _numbers_in(sources)):
                found.append(i)
        entries.append({**number, "index": index, "covered_by": refs, "found": tuple(found),
                        "covered": bool(refs) and bool(found) and len(refs) == len(number["ids"])})
    table1 = {n["name"]: n["covered_by"] for n in entries if n.get("part") == "Table 1"}
    table2 = {n["name"]: n["covered_by"] for n in entries if n.get("part") == "Table 2"}
    uncovered = {"equations": [n for n, refs in equations.items() if not refs],
                 "parts": [p for p, refs in parts.items() if not refs],
                 "table1": [n for n, refs in table1.items() if not refs],
                 "table2": [n for n, refs in table2.items() if not refs],
                 "numbers": [n["index"] for n in entries if not n["covered"]]}
    return Coverage(equations, parts, table1, table2, tuple(entries), uncovered,
                    not any(uncovered.values()))


@dataclasses.dataclass(frozen=True)
class Summary(Result):
    """Counts of an :class:`Audit` (numbers only).

    Attributes
    ----------
    total : int
        Items.
    errors : int
        Items of kind ``error`` (the printed result is false).
    others : dict
        Kind -> count for every other kind (agrees, slip, conservative, extraction, remark, unchecked).
    automatic : int
        Items with a computed verdict (``agrees`` not None).
    agree, differ : int
        Of those, computed as agreeing / differing.
    needs_run : int
        Items listed as unchecked because a run was not given.
    inconsistent : int
        Items whose verdict contradicts the audited kind.
    """

    total: int
    errors: int
    others: dict
    automatic: int
    agree: int
    differ: int
    needs_run: int
    inconsistent: int


def summary(result: Audit) -> Summary:
    """Counts by kind, with the errors counted separately."""
    cs = result.comparisons
    counts = collections.Counter(c.kind for c in cs)
    return Summary(
        total=len(cs), errors=counts.get("error", 0),
        others={k: counts.get(k, 0) for k in KINDS if k != "error"},
        automatic=sum(c.agrees is not None for c in cs), agree=sum(c.agrees is True for c in cs),
        differ=sum(c.agrees is False for c in cs), needs_run=sum("needs" in c.data for c in cs),
        inconsistent=len(result.inconsistent))
