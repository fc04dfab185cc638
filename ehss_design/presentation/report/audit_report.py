"""The paper audit: the paper's printed equations and numbers against what the toolkit derives or measures.

Written for the paper's design (``reports/paper/audit.html``), or for any
design with ``ehss-design report --audit``. The comparisons come from
:mod:`ehss_design.studies.audit`, fed with the runs the report made once (for
another design, the paper's own Case 1 and 2 are simulated once for it). The
sections group the comparisons by kind, count the errors apart from the rest,
show the coverage of every numbered equation, theorem, table and number, and
set Table 2 beside the report's run.
"""

from ehss_design.presentation.report.blocks import Section, Verdict, fmt

__all__ = ["AUDIT_STAGES", "audit_runs", "audit_summary_section", "audit_kinds_section", "coverage_section",
           "table2_section", "KIND_TITLES"]

#: Kind -> heading and what it means.
KIND_TITLES = {
    "error": ("Errors", "the printed result is false"),
    "slip": ("Slips", "a typo or inconsistent notation; the stated result stands"),
    "conservative": ("Conservative", "true, but weaker than what the derivation gives"),
    "extraction": ("Possible extraction artefacts", "may come from the text extraction; the typeset PDF decides"),
    "remark": ("Remarks", "a rigour gap or hidden assumption worth knowing"),
    "unchecked": ("Unchecked", "cannot be checked from the text or the runs available"),
    "agrees": ("Agrees", "the printed item is what the toolkit derives or measures"),
}


def audit_runs(ctx):
    """The runs the audit compares with: the report's own, or (another design) the paper's, made once here."""
    from ehss_design.analysis.tracking import analyze_observers
    from ehss_design.design import Design
    from ehss_design.simulation import simulate_all
    from ehss_design.studies import audit

    d = ctx.design
    sims = ctx.results.get("simulation", {})
    if d.is_paper and "case2" in sims:
        return audit.Runs(case2=sims.get("case2"), case1=sims.get("case1"), observers=ctx.results.get("tracking"))
    paper = Design.paper()
    names = ["pid", "eso", "cfo"]
    return audit.Runs(case2=simulate_all(paper, "case2", names), case1=simulate_all(paper, "case1", names),
                      observers=analyze_observers(paper))


def _audit(ctx):
    if "audit" not in ctx.results:
        from ehss_design.studies import audit

        result = audit.audit(audit_runs(ctx))
        ctx.results["audit"] = result
        ctx.results["audit_summary"] = audit.summary(result)
        ctx.results["audit_coverage"] = audit.coverage(result)
    return ctx.results["audit"]


def audit_summary_section(ctx) -> Section:
    """Counts by kind, errors apart; the consistency of the computed checks with the audited kinds."""
    result = _audit(ctx)
    summary = ctx.results["audit_summary"]
    sec = Section("audit_summary", "Summary of the audit")
    sec.p(f"{summary.total} items of the paper (every numbered equation, both theorems and their proofs, "
          f"Tables 1 and 2, and the numbers of the abstract, Section 4 and the conclusions) were audited line by "
          f"line twice, independently, and reconciled. {summary.errors} are errors: the printed result is false.",
          style="warning" if summary.errors else "note")
    sec.table(["kind", "meaning", "items"],
              [[KIND_TITLES["error"][0], KIND_TITLES["error"][1], str(summary.errors)]]
              + [[KIND_TITLES[k][0], KIND_TITLES[k][1], str(v)] for k, v in summary.others.items()],
              "Items by kind (errors counted apart from the rest)")
    sec.p(f"{summary.automatic} items are checked by the code (sympy on the derivation, arithmetic on the printed "
          f"numbers, or the report's own runs): {summary.agree} compare as agreeing and {summary.differ} as "
          f"differing; {summary.needs_run} needed a run that was not available. The others are textual findings "
          "(cross-references, proof steps, wording). " + (
              "Every computed check is consistent with its item's kind." if not result.inconsistent else
              f"INCONSISTENT with their kind: {', '.join(result.inconsistent)}."),
          style=None if not result.inconsistent else "warning")
    sec.check("Audit: computed checks consistent with the audited kinds", not result.inconsistent,
              f"{len(result.inconsistent)} inconsistent of {summary.automatic}")
    sec.data = {"summary": summary.to_dict(), "runs": result.runs.to_dict(),
                "inconsistent": list(result.inconsistent)}
    return sec


def audit_kinds_section(ctx) -> Section:
    """Every comparison, grouped by kind, errors first."""
    result = _audit(ctx)
    sec = Section("audit_items", "The items, by kind")
    for kind in ("error", "slip", "conservative", "extraction", "remark", "unchecked", "agrees"):
        items = [c for c in result.comparisons if c.kind == kind]
        if not items:
            continue
        title, meaning = KIND_TITLES[kind]
        rows = [[c.item, _short(c.printed), _short(c.derived),
                 "-" if c.agrees is None else Verdict(bool(c.agrees)), c.note] for c in items]
        sec.table(["item", "printed", "derived or measured", "compares equal", "note"], rows,
                  f"{title} ({len(items)}): {meaning}")
    sec.data = {"comparisons": [c.to_dict() for c in result.comparisons]}
    return sec


def _short(text, limit=400) -> str:
    text = str(text)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def coverage_section(ctx) -> Section:
    """Which items cover every equation 1..48, the theorems and proofs, the tables and the printed numbers."""
    _audit(ctx)
    cov = ctx.results["audit_coverage"]
    sec = Section("audit_coverage", "Coverage")
    rows = [[f"({n})", ", ".join(f"{r['id']} ({r['kind']})" for r in refs) or "NOT COVERED"]
            for n, refs in cov.equations.items()]
    sec.table(["equation", "items (kind)"], rows, "Every numbered equation")
    sec.table(["part", "items (kind)"], [[p, ", ".join(f"{r['id']} ({r['kind']})" for r in refs) or "NOT COVERED"]
                                          for p, refs in cov.parts.items()], "Theorems, proofs and tables")
    sec.table(["number", "where", "items"], [[str(n.get("value")) + (f" {n.get('unit')}" if n.get("unit") else ""),
                                              n.get("location", ""), ", ".join(n.get("ids", ()))]
                                             for n in cov.numbers], "Every number of the abstract, Section 4 and the conclusions")
    sec.check("Audit coverage complete", cov.complete,
              "every equation, theorem part, table entry and number is covered" if cov.complete
              else f"not covered: {cov.uncovered}")
    sec.data = cov.to_dict()
    return sec


def table2_section(ctx) -> Section:
    """Table 2 as printed beside the report's Case 2 run of the paper's design."""
    from ehss_design.studies.printed import PRINTED

    result = _audit(ctx)
    run = result.runs.case2
    sec = Section("audit_table2", "Table 2 beside the toolkit's Case 2")
    if run is None:
        sec.p("No Case 2 run of the paper's design was available.", style="warning")
        return sec
    keys = ("mae", "rmse_eq47", "itae_eq48")
    rows = []
    for controller in ("pid", "eso", "cfo"):
        printed = PRINTED.get(f"Table 2: {controller}", {})
        ours = run.table.rows.get(controller, {})
        rows.append([controller.upper() if controller != "cfo" else "CFO-BSMC"]
                    + [f"{fmt(printed.get(k), 4)} / {fmt(ours.get(k), 4)}" for k in keys])
    sec.table(["controller", "E_MAE (46) [m], printed / ours", "eq (47) [m], printed / ours",
               "eq (48) [m s], printed / ours"], rows,
              "Table 2 (Case 2): the paper's printed value / the toolkit's run of the paper's design")
    sec.p("Eq (47) is the standard deviation of |e1|, not an RMS, and eq (48) is a sum over the samples, so it "
          "scales with the sampling rate; both are computed exactly as printed. The paper does not state its "
          "solver, step, duration, initial state or ESO structure, so Table 2 cannot be reproduced exactly; the "
          "items about it are in the tables above.")
    from ehss_design.simulation.metrics import improvement

    printed = {c: PRINTED.get(f"Table 2: {c}", {}) for c in ("pid", "eso", "cfo")}
    printed_improvements = {k: {b: improvement(printed["cfo"][k], printed[b][k]) for b in ("pid", "eso")
                                if k in printed["cfo"] and k in printed[b]} for k in keys}
    sec.table(["index", "CFO-BSMC vs PID [%], from the printed Table 2 / ours",
               "CFO-BSMC vs ESO-BSMC [%], from the printed Table 2 / ours"],
              [[k] + [f"{fmt(printed_improvements[k].get(b), 5)} / {fmt(run.table.improvements[k].get(b), 5)}"
                      for b in ("pid", "eso")] for k in keys],
              "Improvements 100 (1 - CFO-BSMC/other), from the printed Table 2 and from the toolkit's run")
    sec.data = {"printed": printed, "ours": {c: run.table.rows.get(c) for c in ("pid", "eso", "cfo")},
                "improvements": run.table.improvements, "printed_improvements": printed_improvements}
    return sec


#: The audit's stages.
AUDIT_STAGES = [
    ("audit_summary", "Summary of the audit", audit_summary_section),
    ("audit_items", "The items, by kind", audit_kinds_section),
    ("audit_coverage", "Coverage", coverage_section),
    ("audit_table2", "Table 2", table2_section),
]
