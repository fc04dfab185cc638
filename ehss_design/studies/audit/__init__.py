"""The paper check: every item of the reconciled audit compared with what the toolkit derives or measures.

:data:`~ehss_design.studies.printed.AUDIT` lists the 132 reconciled items and
:data:`~ehss_design.studies.printed.PRINTED` what the paper prints. Each item whose
audited ``check`` is ``symbolic``, ``numeric`` or ``simulation`` has one comparison
function in :data:`CHECKS` (a plain dict built at import): it receives the printed
value(s) it compares, in the order of its keys, and returns what the toolkit
derives or measures and whether the two agree (sympy ``simplify`` of differences,
sign-case and principal-minor proofs of inequalities, relative tolerances for
numbers). Items checked by ``reading`` (cross-references, typos, proof gaps) are
data: their kind and note, ``agrees = None``.

Nothing is simulated here. :func:`audit` takes the simulations the caller made
once (the report's Case 2 :class:`~ehss_design.simulation.SimulationSet` of the
paper's design, optionally a Case 1 set and the observer comparison of
:mod:`ehss_design.analysis.tracking`); an item that needs a run it was not given is
returned as ``unchecked`` with the reason ("needs the report's Case 2 run").

The audited kind and the computed verdict are checked against each other
(:attr:`Audit.inconsistent`): an item of kind ``agrees`` must compare as agreeing,
and an ``error``, ``slip``, ``conservative`` or ``extraction`` item with a symbolic
or numeric check must compare as differing. Where a printed value could be read in
two ways (eq (34)'s four dots) both readings are in ``data``; ``agrees`` is the
literal one.

:func:`coverage` maps equations 1-48, the theorems, their proofs, each Table 1
parameter, each Table 2 value and every entry of
:data:`~ehss_design.studies.printed.NUMBERS` to the items that cover them;
:func:`summary` counts the items by kind.

The audit is split by what it audits: :mod:`.plant_model` (Section 2), :mod:`.observers`
(Section 3.2, Theorem 1), :mod:`.control_law` (Section 3.3, Theorem 2), :mod:`.parameters`
(Section 4's parameters, Table 1), :mod:`.indices` (Section 4's indices, Table 2 and claims), with
:mod:`.common` (types, parser, inequalities, runs), :mod:`.checks` (the registry and the audit)
and :mod:`.coverage_summary`.
"""

from ehss_design.studies.audit.common import (
    EQ15_COUNTEREXAMPLES, NAMES, NEEDS_RUN, PERCENT_TOL, TABLE2_RTOL, Audit, Comparison, Runs, parse,
)
from ehss_design.studies.audit.checks import CHECKS, Check, audit, compare, consistent
from ehss_design.studies.audit.coverage_summary import Coverage, Summary, coverage, summary

__all__ = ["Comparison", "Audit", "Runs", "Coverage", "Summary", "CHECKS", "Check", "audit", "compare",
           "coverage", "summary", "parse", "consistent", "TABLE2_RTOL", "PERCENT_TOL", "EQ15_COUNTEREXAMPLES",
           "NEEDS_RUN", "NAMES"]
