"""The paper audit's registry of comparisons (:data:`CHECKS`) and the audit itself (:func:`audit`, :func:`compare`).
"""

import collections

from ehss_design.design import observers
from ehss_design.errors import InputError
from ehss_design.model.cache import disk_cached
from ehss_design.studies.printed import AUDIT, PRINTED
from ehss_design.studies.audit.common import (
    Audit, Comparison, NEEDS_RUN, Runs, _DIFFERING_KINDS, _out, _runs, _same, parse,
)
from ehss_design.studies.audit.plant_model import (
    _eq1, _eq2, _eq3_QL, _eq4, _eq5, _eq5_F, _eq6, _eq7, _sec2_constants,
)
from ehss_design.studies.audit.observers import (
    _eq10, _eq11, _eq12, _eq13, _eq14, _eq15_first, _eq15_second, _eq20, _eq21, _eq22, _eq8, _eq9, _noise,
    _remark1, _routh_rows, _system_type, _theorem1,
)
from ehss_design.studies.audit.control_law import (
    _eq23, _eq25, _eq27, _eq33, _eq34, _eq36, _eq37, _eq38, _eq40_abs, _eq41, _eq42, _eq43, _eq44, _eq45,
    _lyapunov_level, _rate_of_v2, _theorem2, _virtual,
)
from ehss_design.studies.audit.parameters import (
    _case1, _case2, _gain_ratio, _perturbation_attribution, _sec4_bsmc, _sec4_cfo, _sec4_eso, _table1,
)
from ehss_design.studies.audit.indices import (
    _CLAIMS, _accuracy, _all_smallest, _case1_claims, _cfo_ratio, _closing, _concl_estimate, _eq46, _eq47,
    _eq48, _fig10, _fig9, _increased, _itae_ratios, _ordering, _percent, _phase_lag, _rms_below_mae,
    _table2_row, _table2_whole,
)


# ============================================================================ the registry

Check = collections.namedtuple("Check", "function keys needs optional")


def _c(function, *keys, needs=(), optional=()):
    return Check(function, tuple(keys), tuple(needs), tuple(optional))


_T2 = ("Table 2: pid", "Table 2: eso", "Table 2: cfo")
_L = ("eq (24)", "eq (28)", "eq (35)")
_PCT = "Abstract: tracking accuracy improved by (%)", "Introduction: tracking accuracy increased by (%)", \
    "Conclusions: tracking accuracy improved by (%)"

#: Audit item id -> its comparison (every item whose check is symbolic, numeric or simulation).
CHECKS = {
    "eq1_force_balance": _c(_eq1, "eq (1)"),
    "eq2_pressure_dynamics": _c(_eq2, "eq (2)"),
    "eq3_QL": _c(_eq3_QL, "eq (3): Q_L"),
    "eq4_state_space": _c(_eq4, "eq (4)"),
    "eq5_R1": _c(_eq5("R1"), "eq (5): R1"),
    "eq5_R2": _c(_eq5("R2"), "eq (5): R2"),
    "eq5_phi": _c(_eq5("phi"), "eq (5): phi"),
    "eq5_F": _c(_eq5_F, "eq (5): F"),
    "sec2_R1_R2_constants": _c(_sec2_constants, "Section 2: R1 and R2 are certain constants"),
    "eq6_lumped_disturbance": _c(_eq6, "eq (6)"),
    "eq7_nominal_model": _c(_eq7, "eq (7)", "eq (6)"),
    "eq8_dx4": _c(_eq8, "eq (8): dx4"),
    "eq9_cfo": _c(_eq9, "eq (9)"),
    "eq10_estimates": _c(_eq10, "eq (10)", "eq (9)"),
    "eq11_error_dynamics": _c(_eq11, "eq (11)"),
    "eq12_xhat4_rate": _c(_eq12, "eq (12)"),
    "eq13_error_system": _c(_eq13, "eq (13)"),
    "eq14_Ac": _c(_eq14("A"), "eq (14): A_c"),
    "eq14_B": _c(_eq14("B"), "eq (14): B"),
    "eq15_first_inequality": _c(_eq15_first, "eq (15)"),
    "eq15_second_inequality": _c(_eq15_second, "eq (15)"),
    "theorem1_conclusion": _c(_theorem1, "Theorem 1: steady-state estimation error",
                              "Theorem 1: zero steady-state error when this derivative of f_u vanishes"),
    "eq16_char_poly": _c(lambda printed: _out(observers.derive_cfo().polynomial,
                                              _same(parse(printed), observers.derive_cfo().polynomial),
                                              "against det(sI - A) of observers.derive_cfo"), "eq (16)"),
    "routh_rows_s4_s3_s0": _c(_routh_rows((0, 1, 4), "s^4, s^3, s^0"), "Theorem 1 proof: Routh array"),
    "routh_row_s2": _c(_routh_rows((2,), "s^2"), "Theorem 1 proof: Routh array"),
    "routh_row_s1": _c(_routh_rows((3,), "s^1"), "Theorem 1 proof: Routh array"),
    "eq19": _c(_theorem1, "eq (19)", "Theorem 1: zero steady-state error when this derivative of f_u vanishes"),
    "intro_cfo_type_iii": _c(_system_type("cfo"), "Introduction: CFO system type",
                             "Introduction: CFO zero steady-state error orders"),
    "intro_eso_type_i": _c(_system_type("eso"), "Introduction: ESO system type",
                           "Introduction: ESO zero steady-state error orders"),
    "intro_noise_claim": _c(_noise, "Section 4: observer with less noise amplification", "Section 4: CFO gains",
                            optional=("observers",)),
    "remark1_placement": _c(_remark1, "Remark 1: pole placement ensures stability", "eq (22)"),
    "eq20_placement": _c(_eq20, "eq (20)", "Remark 1: poles"),
    "eq21_coefficients": _c(_eq21, "eq (21)", "eq (20)"),
    "eq22_solution": _c(_eq22, "eq (22)", "eq (20)"),
    "eq23": _c(_eq23, "eq (23)"),
    "eq24": _c(_lyapunov_level(0), *_L),
    "eq25": _c(_eq25, "eq (25)", "eq (24)"),
    "eq26": _c(_virtual("x2d"), "eq (26)"),
    "eq27": _c(_eq27, "eq (27)", "eq (24)"),
    "eq28": _c(_lyapunov_level(1), *_L),
    "eq29": _c(_rate_of_v2, "eq (29)", "eq (28)", "eq (24)"),
    "eq30": _c(_virtual("x3d"), "eq (30)"),
    "eq31": _c(_rate_of_v2, "eq (31)", "eq (28)", "eq (24)"),
    "eq32": _c(_virtual("surface"), "eq (32)"),
    "eq33_dS": _c(_eq33, "eq (33): dS, second line", "eq (33): dS", "eq (33): X_d"),
    "eq34_dx3d": _c(_eq34, "eq (34): dx3d"),
    "eq35_V3": _c(_lyapunov_level(2), *_L),
    "eq36_dV3": _c(_eq36, "eq (36): dV3", "eq (33): X_d"),
    "eq37_control_law": _c(_eq37, "eq (37): u", "eq (33): X_d"),
    "theorem2_gain_conditions": _c(_theorem2, "Theorem 2: conditions", "Section 4: BSMC gains"),
    "eq38_dV3_after_u": _c(_eq38, "eq (38): dV3"),
    "eq40_abs_bound": _c(_eq40_abs, "eq (40)", "eq (38): dV3"),
    "eq41_young": _c(_eq41, "eq (41)"),
    "eq42_bound": _c(_eq42, "eq (42)", "eq (40)", "eq (41)"),
    "eq43_decay": _c(_eq43, "eq (43)", "eq (42)", "eq (44): alpha0", *_L),
    "eq44_alpha0": _c(_eq44, "eq (44): alpha0", "Section 4: BSMC gains", "eq (41)", "Theorem 2: conditions"),
    "eq45_solution": _c(_eq45, "eq (45)", "eq (43)"),
    "sec4_perturbation_attribution": _c(_perturbation_attribution, "Section 4: perturbed parameters", "Table 1",
                                        "Table 1: units"),
    **{f"table1_{n.replace('_', '') if n in ('V_t', 'k_t', 'P_s', 'C_t') else n}":
       _c(_table1(n), "Table 1", "Table 1: units", *(("Section 4.2: Case 2",) if n in ("A", "P_s") else ()))
       for n in ("m", "V_t", "beta_e", "A", "k_t", "P_s", "C_t", "B")},
    "sec4_bsmc_gains": _c(_sec4_bsmc, "Section 4: BSMC gains", "Theorem 2: conditions"),
    "sec4_cfo_gains": _c(_sec4_cfo, "Section 4: CFO gains"),
    "sec4_eso_gains": _c(_sec4_eso, "Section 4: ESO gains"),
    "sec4_gain_ratio_240": _c(_gain_ratio, "Section 4: ESO/CFO maximum gain ratio", "Section 4: CFO gains"),
    "sec4_case1_definition": _c(_case1, "Section 4.1: Case 1", "Section 4.2: Case 2"),
    "sec4_case1_figure_claims": _c(_case1_claims, "Section 4.1: tracking error ordering",
                                   "Section 4.1: more accurate estimate", needs=("case1",)),
    "sec4_case2_definition": _c(_case2, "Section 4.2: Case 2", "Table 1", "Table 1: units"),
    "sec4_case2_tracking_ordering": _c(_ordering, "Section 4.2: tracking error ordering", *_T2),
    "sec4_case2_fig9_estimation": _c(_fig9, "Section 4.2: the ESO estimate lags, the CFO estimate is accurate",
                                     "Section 4: CFO gains", needs=("case2",), optional=("observers",)),
    "sec4_case2_fig10_controls": _c(_fig10, "Section 4.2: control signals smooth, continuous and bounded",
                                    needs=("case2",)),
    "sec4_case2_closing_statement": _c(_closing, "Section 4.2: CFO-BSMC tracks the sinusoid with high precision",
                                       "Table 2: cfo", "Section 4.2: Case 2"),
    "eq46_mae": _c(_eq46, "eq (46)"),
    "eq47_rmse": _c(_eq47, "eq (47)", "eq (46)", optional=("case2",)),
    "eq48_itae": _c(_eq48, "eq (48)", optional=("case2",)),
    "table2_rmse_below_mae": _c(_rms_below_mae, *_T2, optional=("case2",)),
    "table2_itae_mae_ratios": _c(_itae_ratios, *_T2, needs=("case2",)),
    "table2_cfo_std_mae_ratio": _c(_cfo_ratio, "Table 2: cfo", "Section 4.2: Case 2", optional=("case2",)),
    "table2_pid_row": _c(_table2_row("pid"), "Table 2: pid", needs=("case2",)),
    "table2_eso_row": _c(_table2_row("eso"), "Table 2: eso", needs=("case2",)),
    "table2_cfo_row": _c(_table2_row("cfo"), "Table 2: cfo", needs=("case2",)),
    "table2_whole": _c(_table2_whole, *_T2, *(c[2] for c in _CLAIMS), needs=("case2",)),
    "sec4_all_indices_smallest": _c(_all_smallest, "Section 4.2: CFO-BSMC has the smallest of every index", *_T2),
    "sec4_mae_pct_vs_pid": _c(_percent("mae", "pid"), _CLAIMS[0][2], "Table 2: cfo", "Table 2: pid"),
    "sec4_mae_pct_vs_eso": _c(_percent("mae", "eso"), _CLAIMS[1][2], "Table 2: cfo", "Table 2: eso"),
    "sec4_rmse_pct_vs_pid": _c(_percent("rmse_eq47", "pid"), _CLAIMS[2][2], "Table 2: cfo", "Table 2: pid"),
    "sec4_rmse_pct_vs_eso": _c(_percent("rmse_eq47", "eso"), _CLAIMS[3][2], "Table 2: cfo", "Table 2: eso"),
    "sec4_mae_increased_wording": _c(_increased, "Section 4.2: E_MAE of CFO-BSMC increased by (%)", "Table 2: cfo",
                                     "Table 2: pid", "Table 2: eso"),
    "abstract_pct_99_93": _c(_percent("mae", "pid", "pid"), _PCT[0], "Table 2: cfo", "Table 2: pid"),
    "abstract_pct_99_76": _c(_percent("mae", "eso", "eso"), _PCT[0], "Table 2: cfo", "Table 2: eso"),
    "abstract_accuracy_wording": _c(_accuracy, _PCT[0], "Table 2: cfo", "Table 2: pid", "Table 2: eso"),
    "intro_pct_99_93": _c(_percent("mae", "pid", "pid"), _PCT[1], "Table 2: cfo", "Table 2: pid"),
    "intro_pct_99_76": _c(_percent("mae", "eso", "eso"), _PCT[1], "Table 2: cfo", "Table 2: eso"),
    "intro_accuracy_increased_wording": _c(_accuracy, _PCT[1], "Table 2: cfo", "Table 2: pid", "Table 2: eso"),
    "intro_no_phase_lag": _c(_phase_lag, "Introduction: phase lag of CFO-BSMC", "Table 2: cfo", "Section 4.2: Case 2"),
    "concl_pct_99_93": _c(_percent("mae", "pid", "pid"), _PCT[2], "Table 2: cfo", "Table 2: pid"),
    "concl_pct_99_76": _c(_percent("mae", "eso", "eso"), _PCT[2], "Table 2: cfo", "Table 2: eso"),
    "concl_accuracy_wording": _c(_accuracy, _PCT[2], "Table 2: cfo", "Table 2: pid", "Table 2: eso"),
    "concl_cfo_accurate_estimate": _c(_concl_estimate, "Conclusions: the CFO estimates the lumped disturbance "
                                      "accurately", needs=("case2",)),
}


# ============================================================================ the audit

def consistent(c: Comparison) -> bool:
    """The audited kind and the computed verdict agree.

    An ``agrees`` item must compare as agreeing; an ``error``, ``slip``,
    ``conservative`` or ``extraction`` item with a symbolic or numeric check must
    compare as differing. Items without a computed verdict, remarks and unchecked
    items are consistent by definition.
    """
    if c.agrees is None:
        return True
    if c.kind == "agrees":
        return c.agrees is True
    if c.kind in _DIFFERING_KINDS and c.check in ("symbolic", "numeric"):
        return c.agrees is False
    return True


def _printed_text(keys, values) -> str:
    if len(keys) == 1:
        return values[0] if isinstance(values[0], str) else repr(values[0])
    return "; ".join(f"{k}: {v if isinstance(v, str) else repr(v)}" for k, v in zip(keys, values))


def _hashable(value):
    """A printed value (numbers, strings, and lists, tuples and dicts of them) as a hashable, repr-stable key."""
    if isinstance(value, dict):
        return ("dict",) + tuple((k, _hashable(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return (type(value).__name__,) + tuple(_hashable(v) for v in value)
    return value


def _unhashable(value):
    """The inverse of :func:`_hashable`."""
    if isinstance(value, tuple):
        kind, items = value[0], value[1:]
        if kind == "dict":
            return {k: _unhashable(v) for k, v in items}
        return (list if kind == "list" else tuple)(_unhashable(v) for v in items)
    return value


@disk_cached
def _static_check(item_id: str, values: tuple):
    """A check that needs no simulation: a function of the printed values and the code only (cached on disk)."""
    return CHECKS[item_id].function(*_unhashable(values))


def _compare(entry: dict, printed: dict, runs: Runs) -> Comparison:
    base = {"id": entry["id"], "item": entry["item"], "equations": tuple(entry["equations"]),
            "place": entry["place"], "check": entry["check"]}
    check = CHECKS.get(entry["id"])
    if check is None:
        return Comparison(**base, kind=entry["kind"], printed=entry["printed"], derived="", agrees=None,
                          note=entry["note"], data={})
    values = [printed[k] for k in check.keys]
    text = _printed_text(check.keys, values)
    missing = [n for n in check.needs if getattr(runs, n) is None]
    if missing:
        return Comparison(**base, kind="unchecked", printed=text, derived="", agrees=None,
                          note=NEEDS_RUN[missing[0]], data={"audited_kind": entry["kind"], "needs": missing})
    if check.needs or check.optional:
        out = check.function(*values, runs=runs)
    else:
        out = _static_check(entry["id"], _hashable(tuple(values)))
    return Comparison(**base, kind=entry["kind"], printed=text, derived=out.derived, agrees=out.agrees,
                      note=out.note, data=out.data)


def _printed(printed) -> dict:
    if printed is None:
        return PRINTED
    unknown = sorted(set(printed) - set(PRINTED))
    if unknown:
        raise InputError("printed", ", ".join(unknown), "not an entry of studies.printed.PRINTED")
    return {**PRINTED, **printed}


_BY_ID = {entry["id"]: entry for entry in AUDIT}


def compare(item_id: str, results=None, printed=None) -> Comparison:
    """The comparison of one audit item.

    Parameters
    ----------
    item_id : str
        An id of :data:`~ehss_design.studies.printed.AUDIT`.
    results : Runs, dict, SimulationSet or None
        As for :func:`audit`.
    printed : dict, optional
        Entries of :data:`PRINTED` to replace (e.g. to see how a comparison reacts).
    """
    if item_id not in _BY_ID:
        raise InputError("item", item_id, "not an audit item id")
    return _compare(_BY_ID[item_id], _printed(printed), _runs(results))


def audit(results=None, printed=None) -> Audit:
    """Every audit item compared with what the toolkit derives or measures.

    Parameters
    ----------
    results : Runs, dict, SimulationSet or None
        Simulations made once by the caller: a :class:`Runs` (or a dict with keys
        ``case2``, ``case1``, ``observers``), or the Case 2
        :class:`~ehss_design.simulation.SimulationSet` of the paper's design alone.
        Items that need a run that is not given are ``unchecked`` with the reason;
        nothing is simulated here.
    printed : dict, optional
        Entries of :data:`PRINTED` to replace.

    Returns
    -------
    Audit
    """
    runs = _runs(results)
    table = _printed(printed)
    comparisons = tuple(_compare(entry, table, runs) for entry in AUDIT)
    return Audit(comparisons, runs, tuple(c.id for c in comparisons if not consistent(c)))
