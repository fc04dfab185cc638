"""The report's "How the gains were chosen" section, for a design written by ``ehss-design tune``.

The tuned design file names the JSON result of the run that chose it
(``[tune] record``, relative to the file); the section restates it: the
objective, the searched bounds, the chosen values, every requirement's worst
case over the corners of ``[uncertainty]`` and the worst-case search inside
the box (with where it occurs), the Monte Carlo confirmation, and the
trade-off the search explored.
"""

import json
from pathlib import Path

from ehss_design.errors import InputError
from ehss_design.results import from_json_document
from ehss_design.presentation.report.blocks import Section, fmt

__all__ = ["tune_record", "tuning_section"]


def tune_record(design):
    """The JSON result ``[tune] record`` names (None without one); an unreadable one is an InputError."""
    name = design.table("tune").get("record")
    if not name:
        return None
    path = Path(name)
    if not path.is_absolute() and design.source:
        path = Path(design.source).resolve().parent / path
    try:
        data = from_json_document(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError) as exc:
        raise InputError("tune.record", name, f"cannot be read as the JSON result of ehss-design tune ({exc})") from None
    if not isinstance(data, dict) or "values" not in data or "requirements" not in data:
        raise InputError("tune.record", name, "is not the JSON result of ehss-design tune")
    return data


def _where(plant) -> str:
    return ", ".join(f"{k} = {fmt(v, 5)}" for k, v in (plant or {}).items()) or "nominal plant"


def tuning_section(ctx) -> Section:
    """How the tunables were chosen: objective, bounds, corners, worst cases, Monte Carlo, the trade-off."""
    from ehss_design.presentation.plots.tune import tune_tradeoff_plot

    record = tune_record(ctx.design)
    sec = Section("tuning", "How the gains were chosen")
    objective = record["objective"]
    bounds = ", ".join(f"`{p['key']}` in [{fmt(p['lower'])}, {fmt(p['upper'])}] {p['unit']}".rstrip()
                       for p in record["parameters"])
    sec.p(f"`ehss-design tune` chose {', '.join(f'`{k}` = {fmt(v, 6)}' for k, v in record['values'].items())} "
          f"for {record['controller']}: the {'largest' if objective['direction'] == 'max' else 'smallest'} "
          f"{objective['quantity']} among the designs that meet every "
          f"requirement on the nominal plant and at the {len(record['corners'])} corners of [uncertainty] "
          f"({fmt(objective['value'], 6)} {objective['unit']}). Searched: {bounds}, on a grid of relative step "
          f"{fmt(record['settings']['tolerance'])}; {record['rounds']} round(s) of search and corner check, "
          f"{record['evaluations']['computed']} measurements ({record['evaluations']['cached']} more from the cache).")
    rows = [[r["name"], f"{r['op']} {fmt(r['limit'])} {r['unit']}".strip(), fmt(r["nominal"], 4), fmt(r["worst"], 4),
             _where(r["worst_plant"]), "PASS" if r["passed"] else "FAIL"]
            for r in record["requirements"] if r["key"] != "closed_loop_stable"]
    sec.table(["requirement", "required", "nominal", "worst", "where", "result"], rows,
              "Each requirement at the nominal plant and its worst case over the plants checked")
    for which, w in record.get("worst_case", {}).items():
        sec.p(f"Worst case inside the uncertainty box ({'margins at rest' if which == 'loop' else 'scenarios'}, "
              f"{w['evaluations']} evaluations of bounded L-BFGS-B from the worst corner): {w['requirement']} = "
              f"{fmt(w['measured'], 4)} at {_where(w['plant'])}.")
    mc = record.get("monte_carlo") or {}
    if mc:
        sec.p(f"Monte Carlo confirmation: {mc['met']} of {mc['draws']} plants drawn from [uncertainty] (seed "
              f"{mc['seed']}) meet every requirement; the worst draw's closest requirement is "
              f"{mc['worst']['requirement']} = {fmt(mc['worst']['measured'], 4)}.")
    sec.p(f"Binding: {record['binding']['name']} (slack {fmt(record['binding']['slack'], 3)}).")
    sec.figure("tune_tradeoff", tune_tradeoff_plot(record), "What the tuning explored: phase margin and noise gain "
                                                           "of every candidate on the nominal plant, the chosen "
                                                           "design marked.")
    sec.data = {"record": ctx.design.table("tune")["record"], "values": record["values"],
                "objective": objective, "requirements": record["requirements"]}
    return sec
