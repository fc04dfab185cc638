"""The paper audit of Section 4's parameters, gains and cases: Table 1, the gains, the perturbation.
"""

import math

import numpy as np
import sympy as sp

from ehss_design.design import bsmc, observers
from ehss_design.model import symbolic
from ehss_design.model.parameters import PlantParameters
from ehss_design.studies.audit.common import (
    REL_TOL, _PLANT_FIELDS, _close, _out, _same, _scale, _table1_si, parse,
)
from ehss_design.studies.audit.control_law import _gains_of


# ============================================================================ Section 4: parameters, gains, cases

def _perturbation_attribution(printed, table, units):
    form = symbolic.derive_plant()
    coefficient = {"R1": form.R1, "R2": form.R2}
    depends = {c: sorted(p for p in printed["parameters"] if coefficient[c].has(symbolic.SYMBOLS[p]))
               for c in printed["coefficients"]}
    si = _table1_si(table, units)
    subs = {symbolic.SYMBOLS[k]: v for k, v in si.items()}
    R1 = float(form.R1.subs(subs))
    b_share = float((symbolic.B ** 2 / symbolic.m ** 2).subs(subs)) / abs(R1)
    hydraulic = float((form.R1 - symbolic.B ** 2 / symbolic.m ** 2).subs(subs))
    b_for_plus = float(si["m"] * math.sqrt(R1 + 0.1 * abs(R1) - hydraulic))
    return _out("; ".join(f"{c} depends on {', '.join(v) if v else 'neither'}" for c, v in depends.items()),
                all(depends.values()),
                "derived R1, R2 (derive_plant) tested for the printed parameters",
                depends=depends, B_share_of_R1=b_share, B_for_plus_10_percent_R1=b_for_plus,
                B2_over_m2_needed_for_minus_10_percent=R1 - 0.1 * abs(R1) - hydraulic)


def _reference_pressure(case2, si):
    """max |P_L| / P_s along the Case 2 reference, P_L = (m x_d'' + B x_d' + f_d)/A from eq (1)."""
    t = symbolic.t
    xd, fd = parse(case2["x_d"]), parse(case2["f_d"])
    fn = sp.lambdify(t, (si["m"] * xd.diff(t, 2) + si["B"] * xd.diff(t) + fd) / si["A"], modules="numpy")
    times = np.linspace(0.0, 2.0, 20001)
    return float(np.max(np.abs(fn(times)))) / si["P_s"]


def _table1(name):
    def core(table, units, case2):
        meta = _PLANT_FIELDS[name].metadata
        scale = _scale(units[name], meta["unit"])
        data = {"unit_scale_to_SI": scale, "toolkit_unit": meta["unit"], "range": [meta["low"], meta["high"]]}
        if scale is None:
            return _out(f"unit {units[name]} is not {meta['unit']}", False, "dimension of the printed unit", **data)
        value = float(table[name]) * scale
        low_ok = value >= meta["low"] if meta["low_inclusive"] else value > meta["low"]
        plausible = bool(low_ok and (meta["high"] is None or value <= meta["high"]))
        data.update(si_value=value, in_range=plausible, toolkit_value=getattr(PlantParameters(), name))
        if not plausible:
            return _out(f"{value:.6g} {meta['unit']}", False, "printed value in the toolkit's SI unit outside the "
                        "toolkit's admissible range (model.parameters.PlantParameters)", **data)
        si = _table1_si(table, units)
        if case2 is not None:
            peak = float(np.max(np.abs(sp.lambdify(symbolic.t, parse(case2["f_d"]), "numpy")(
                np.linspace(0, 2, 2001)))))
            if name == "A":
                data["force_capacity_over_peak_load"] = si["A"] * si["P_s"] / peak
                plausible = plausible and data["force_capacity_over_peak_load"] > 1
            if name == "P_s":
                data["max_P_L_over_P_s_along_reference"] = _reference_pressure(case2, si)
                plausible = plausible and data["max_P_L_over_P_s_along_reference"] < 1
        form = symbolic.derive_plant()
        subs = {symbolic.SYMBOLS[k]: v for k, v in si.items()}
        if name in ("V_t", "beta_e", "m"):
            data["hydraulic_natural_frequency"] = float(form.natural_frequency.subs(subs))
        if name == "B":
            data["B2_over_m2_share_of_R1"] = float(((symbolic.B / symbolic.m) ** 2).subs(subs)) / abs(
                float(form.R1.subs(subs)))
        if name == "k_t":
            data["R2_at_P_L_0"] = float(form.R2.subs(symbolic.P_L, 0).subs(subs))
        return _out(f"{value:.6g} {meta['unit']}", plausible,
                    "printed value in the toolkit's SI unit (dimension checked with sympy.physics.units) within the "
                    "toolkit's admissible range (model.parameters.PlantParameters)", **data)

    if name in ("A", "P_s"):  # these two are also checked against the Case 2 load
        def check(table, units, case2):
            return core(table, units, case2)
    else:
        def check(table, units):
            return core(table, units, None)
    check.__name__ = f"_table1_{name}"
    return check


def _sec4_bsmc(printed, conditions):
    gains = _gains_of(printed)
    subs = {bsmc.BSMC_SYMBOLS[k]: float(v) for k, v in printed.items()}
    satisfied = [bool(parse(c).subs(subs)) for c in conditions]
    poles = bsmc.tracking_poles(gains)
    return _out(f"Theorem 2 conditions {satisfied}; tracking poles {[round(p.real, 4) for p in poles]}",
                all(satisfied) and all(p.real < 0 for p in poles),
                "the printed conditions at the printed gains and the poles of the derived nominal error dynamics "
                "(bsmc.tracking_poles)", conditions=satisfied, poles=[p.real for p in poles],
                toolkit_paper_gains_equal=gains == bsmc.PAPER_GAINS)


def _sec4_cfo(printed):
    w = float(printed["omega"])
    ours = observers.cfo_gains(w, "paper")
    values = {"l1": ours.l1, "l2": ours.l2, "l3": ours.l3, "lambda": ours.filter_gain}
    agree = {k: _close(printed[k], v) for k, v in values.items()}
    return _out(values, all(agree.values()),
                f"observers.cfo_gains(omega = {w:g}): the derived placement (21)-(22); relative tolerance "
                f"{REL_TOL:g}", values=values, agree=agree)


def _sec4_eso(printed):
    w = float(printed["omega"])
    placed = observers.place_eso(sp.expand(parse(printed["pattern"])))
    gains = observers.derive_eso().gains
    formulas = {g.name: _same(parse(printed["formulas"][g.name]), placed.solutions[0][g]) for g in gains}
    values = observers.eso_gains(w, "paper").to_dict()
    numbers = {k: _close(printed["values"][k], v) for k, v in values.items()}
    return _out(values, all(formulas.values()) and all(numbers.values()),
                "formulas against observers.place_eso of the printed pattern; values against eso_gains(omega)",
                formulas_agree=formulas, values_agree=numbers, values=values)


def _gain_ratio(printed, cfo_printed):
    w = float(cfo_printed["omega"])
    cfo = {str(k): v for k, v in observers.gain_values(observers.cfo_gains(w, "paper")).items()}
    eso = {str(k): v for k, v in observers.gain_values(observers.eso_gains(w, "paper")).items()}
    kc, ke = max(cfo, key=cfo.get), max(eso, key=eso.get)
    ratio = eso[ke] / cfo[kc]
    return _out(f"{ratio:.6g} ({ke}/{kc})", _close(printed, ratio, 1e-6),
                "largest ESO gain over largest CFO gain at the printed bandwidth; relative tolerance 1e-6",
                ratio=ratio, largest=[ke, kc])


def _case1(printed, case2):
    t = symbolic.t
    xd = parse(printed["x_d"])
    start = sp.limit(xd, t, 0)
    end = sp.limit(xd, t, sp.oo)
    agree = _same(start, parse(printed["x_d(0)"])) and _same(end, parse(printed["x_d(inf)"]))
    amplitude = {k: float(sp.Abs(parse(c["f_d"]).subs(t, sp.Rational(1, 2)))) for k, c in
                 (("case1", printed), ("case2", case2))}
    return _out(f"x_d(0) = {start}, x_d(inf) = {end}", agree,
                "limits of the printed x_d", derivatives_at_0=[float(xd.diff(t, k).subs(t, 0)) for k in (1, 2, 3)],
                peak_load=amplitude)


def _case2(printed, table, units):
    si = _table1_si(table, units)
    t = symbolic.t
    peak = float(np.max(np.abs(sp.lambdify(t, parse(printed["f_d"]), "numpy")(np.linspace(0, 2, 2001)))))
    ratio = _reference_pressure(printed, si)
    return _out(f"max |P_L|/P_s along x_d = {ratio:.3f}; peak f_d/A = {peak / si['A'] / 1e6:.3f} MPa", ratio < 1,
                "eq (1) along the printed reference with the printed load and Table 1: the valve law (3) needs "
                "|P_L| < P_s", max_P_L_over_P_s=ratio, peak_load_pressure_over_P_s=peak / si["A"] / si["P_s"])
