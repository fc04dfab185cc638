"""The paper audit of Section 4's indices and claims: eqs (46)-(48), Table 2, the percentages, the figures'
claims and the conclusions (from the report's runs).
"""

import math

import numpy as np
import sympy as sp

from ehss_design.design import observers
from ehss_design.model import symbolic
from ehss_design.model.cache import disk_cached
from ehss_design.simulation import metrics
from ehss_design.studies.audit.common import (
    ACCURATE_ESTIMATE, HIGH_PRECISION, PERCENT_TOL, PHASE_TOL, TABLE2_RTOL, _INDEX, _N, _close, _lag, _out,
    _rows, _shown, _zero, parse,
)
from ehss_design.studies.audit.observers import _transfer


# ============================================================================ Section 4: indices and Table 2

def _sum_value(expr, errors, ts):
    """Evaluate a printed index (Sums over e[i], i = 1..N) on samples ``errors`` (e[1..N])."""
    i, e, N = _INDEX["i"], _INDEX["e"], _INDEX["N"]
    n = len(errors)
    a = sp.Symbol("_a", real=True)

    def total(s):
        f = s.function.subs(e[i], a)
        fn = sp.lambdify((i, a), f.subs({N: n, _N["T_s"]: ts}), modules="numpy")
        index = np.arange(1, n + 1)
        return float(np.sum(fn(index, np.asarray(errors)) * np.ones(n)))

    expr = expr.subs({N: n, _N["T_s"]: ts})
    for s in sorted(expr.atoms(sp.Sum), key=lambda x: len(str(x))):
        expr = expr.subs(s, total(s))
    return float(expr)


def _test_signal(ts, duration=2.0):
    times = np.arange(0, int(round(duration / ts)) + 1) * ts
    return times, 1e-3 * np.sin(np.pi * times) + 2e-4 * np.cos(7 * times) + 1e-4


def _eq46(printed):
    times, error = _test_signal(1e-3)
    value = _sum_value(parse(printed), error[1:], 1e-3)
    standard = float(np.mean(np.abs(error[1:])))
    toolkit = metrics.tracking_metrics(times, error).mae
    return _out(f"{standard:.10g}", _close(value, standard),
                "printed (46) evaluated on a test signal against mean(|e1(i)|), i = 1..N", printed_value=value,
                toolkit_mae=toolkit)


def _eq47(printed, mae, runs):
    times, error = _test_signal(1e-3)
    a = np.abs(error[1:])
    m = float(_sum_value(parse(mae), error[1:], 1e-3))
    value = _sum_value(parse(printed).subs(_N["E_MAE"], m), error[1:], 1e-3)
    rms = float(np.sqrt(np.mean(error[1:] ** 2)))
    # identity (47)^2 = RMS^2 - MAE^2, symbolically for five samples
    e = sp.symbols("q1:6", real=True)
    n = len(e)
    mean_abs = sum(sp.Abs(x) for x in e) / n
    printed_sq = sum((sp.Abs(x) - mean_abs) ** 2 for x in e) / n
    rms_sq = sum(x ** 2 for x in e) / n
    identity = _zero(sp.expand(printed_sq - (rms_sq - mean_abs ** 2)).subs({sp.Abs(x) ** 2: x ** 2 for x in e}))
    constant = _sum_value(parse(printed).subs(_N["E_MAE"], 2.0), [2.0] * 5, 1.0)
    data = {"printed_value": value, "rms": rms, "std_of_abs": float(np.std(a)), "identity_eq47_sq_rms_sq_minus_mae_sq":
            identity, "eq47_of_constant_error_2": constant,
            "toolkit_rmse_eq47": metrics.tracking_metrics(times, error).rmse_eq47}
    if runs.case2 is not None:
        rows = _rows(runs.case2)
        data["run"] = {c: {"rmse_eq47": r["rmse_eq47"], "rmse": r["rmse"], "mae": r["mae"],
                           "eq47_below_mae": r["rmse_eq47"] < r["mae"], "eq47_below_rms": r["rmse_eq47"] < r["rmse"]}
                       for c, r in rows.items()}
    return _out(f"RMS = sqrt(mean(e1(i)^2)) = {rms:.6g}; printed (47) = std(|e1|) = {value:.6g}", _close(value, rms),
                "printed (47) against the RMS on a test signal; the identity (47)^2 = RMS^2 - MAE^2 by sympy", **data)


def _eq48(printed, runs):
    rows = []
    for ts in (1e-3, 1e-4):
        times, error = _test_signal(ts)
        value = _sum_value(parse(printed), error[1:], ts)
        integral = metrics.tracking_metrics(times, error).itae
        rows.append({"T_s": ts, "printed": value, "integral": integral, "printed_times_T_s_over_integral":
                     value * ts / integral})
    data = {"test_signal": rows}
    if runs.case2 is not None:
        data["run"] = {c: r["itae_eq48"] * runs.case2.results[c].metrics.sample_period / r["itae"]
                       for c, r in _rows(runs.case2).items()}
    agrees = all(_close(r["printed"], r["integral"], 1e-3) for r in rows)
    return _out("int t |e1| dt ~ sum i T_s |e1(i)| T_s", agrees,
                "printed (48) against the integral ITAE (trapezoidal, metrics.tracking_metrics) on a test signal at "
                "two steps; relative tolerance 1e-3", **data)


_METRICS = ("mae", "rmse_eq47", "itae_eq48")


def _improvement(rows, metric, base):
    return metrics.improvement(rows["cfo"][metric], rows[base][metric])


def _decimals(value) -> int:
    text = repr(float(value))
    return len(text.split(".")[1]) if "." in text and "e" not in text else 0


def _percent(metric, base, entry=None):
    def check(printed, cfo, baseline):
        claimed = float(printed[entry] if entry else printed)
        ours = metrics.improvement(float(cfo[metric]), float(baseline[metric]))
        half = 0.5 * 10.0 ** -_decimals(claimed)
        return _out(f"{ours:.4f} %", abs(ours - claimed) <= half + 1e-12,
                    f"100 (1 - CFO-BSMC/{base}) of the printed Table 2 {metric}; agrees when it rounds to the printed "
                    f"digits (half a unit of the last digit, {half:g})", percent=ours,
                    rounded=round(ours, _decimals(claimed)))
    check.__name__ = f"_percent_{metric}_{base}"
    return check


def _increased(printed, cfo, pid_row, eso_row):
    rows = {"pid": pid_row, "eso": eso_row}
    change = {b: 100.0 * (float(cfo["mae"]) / float(rows[b]["mae"]) - 1.0) for b in printed}
    agree = {b: abs(change[b] - float(printed[b])) <= 0.005 + 1e-12 for b in printed}
    return _out("; ".join(f"vs {b}: {change[b]:+.4f} %" for b in printed), all(agree.values()),
                "signed change of CFO-BSMC's MAE, 100 (CFO/base - 1), of the printed Table 2 against the printed "
                "increase", change=change)


def _accuracy(printed, cfo, pid_row, eso_row):
    rows = {"pid": pid_row, "eso": eso_row}
    factor = {b: float(rows[b]["mae"]) / float(cfo["mae"]) for b in printed}
    claimed = {b: 1.0 + float(printed[b]) / 100.0 for b in printed}
    return _out("; ".join(f"vs {b}: accuracy (1/MAE) x {factor[b]:.4g}" for b in printed),
                all(_close(claimed[b], factor[b], 1e-3) for b in printed),
                "accuracy read as 1/MAE: the factor of the printed Table 2 against 1 + printed %/100",
                accuracy_factor=factor, printed_factor=claimed,
                mae_reduction={b: _improvement({"cfo": cfo, b: rows[b]}, "mae", b) for b in printed})


def _phase_lag(printed, cfo, case2):
    t = symbolic.t
    xd = parse(case2["x_d"])
    amplitude = float(sp.maximum(xd, t, sp.Interval(0, 2)))
    bound = math.pi * float(cfo["mae"]) / (2.0 * amplitude)
    return _out(f"any lag <= {bound:.4g} rad ({math.degrees(bound):.3g} deg)", bound - float(printed) <= PHASE_TOL,
                "if all of CFO-BSMC's error were a lag d of the sinusoid, MAE = A (2/pi) d: the bound from the "
                f"printed Table 2 against the printed lag, tolerance {PHASE_TOL:g} rad", bound_rad=bound,
                amplitude=amplitude)


def _all_smallest(printed, pid_row, eso_row, cfo):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    smallest = {m: min(rows, key=lambda c: rows[c][m]) for m in _METRICS}
    holds = all(v == "cfo" for v in smallest.values())
    return _out(smallest, holds == bool(printed), "smallest of each printed Table 2 column", smallest=smallest)


def _ordering(printed, pid_row, eso_row, cfo):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    orders = {m: sorted(rows, key=lambda c: rows[c][m]) for m in ("mae", "itae_eq48")}
    return _out(orders, all(o == list(printed) for o in orders.values()),
                "controllers sorted by the printed Table 2 MAE and ITAE", orders=orders)


def _closing(printed, cfo, case2):
    xd = parse(case2["x_d"])
    amplitude = float(sp.maximum(xd, symbolic.t, sp.Interval(0, 2)))
    relative = float(cfo["mae"]) / amplitude
    return _out(f"MAE / amplitude = {relative:.3g}", (relative <= HIGH_PRECISION) == bool(printed),
                f"CFO-BSMC's printed MAE over the printed amplitude; high precision below {HIGH_PRECISION:g}",
                relative_mae=relative)


def _rms_below_mae(pid_row, eso_row, cfo, runs):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    implied = {c: math.hypot(float(r["mae"]), float(r["rmse_eq47"])) for c, r in rows.items()}
    below = {c: float(r["rmse_eq47"]) < float(r["mae"]) for c, r in rows.items()}
    data = {"printed_below_mae": below, "implied_rms": implied,
            "eq47_over_mae": {c: float(r["rmse_eq47"]) / float(r["mae"]) for c, r in rows.items()},
            "true_rms_reduction": {b: metrics.improvement(implied["cfo"], implied[b]) for b in ("pid", "eso")}}
    if runs.case2 is not None:
        data["run_eq47_below_mae"] = {c: r["rmse_eq47"] < r["mae"] for c, r in _rows(runs.case2).items()}
    return _out("a true RMS is >= MAE; printed E_RMSE < E_MAE for " + ", ".join(c for c, v in below.items() if v),
                not any(below.values()), "each printed E_RMSE against RMS >= MAE (Cauchy-Schwarz)", **data)


def _cfo_ratio(cfo, case2, runs):
    mae, std = float(cfo["mae"]), float(cfo["rmse_eq47"])
    need = (mae ** 2 + std ** 2) / mae  # E[e^2] <= max|e| E|e|
    amplitude = float(sp.maximum(parse(case2["x_d"]), symbolic.t, sp.Interval(0, 2)))
    data = {"eq47_over_mae": std / mae, "max_error_needed": need, "amplitude": amplitude}
    if runs.case2 is not None:
        r = _rows(runs.case2)["cfo"]
        data["run"] = {"max_abs_error": r["max_abs_error"], "eq47_over_mae": r["rmse_eq47"] / r["mae"]}
    return _out(f"needs max |e1| >= {need:.4g} m", need <= amplitude,
                "E[e^2] = MAE^2 + (47)^2 <= max|e| MAE: the printed ratio needs an error peak below the amplitude",
                **data)


def _itae_ratios(pid_row, eso_row, cfo, runs):
    rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    ratio = {c: float(r["itae_eq48"]) / float(r["mae"]) for c, r in rows.items()}
    run = _rows(runs.case2)
    ours = {c: r["itae_eq48"] / r["mae"] for c, r in run.items()}
    printed_eso_pid, ours_eso_pid = ratio["eso"] / ratio["pid"], ours["eso"] / ours["pid"]
    return _out(f"ITAE/MAE ESO/PID: run {ours_eso_pid:.3g}", _close(printed_eso_pid, ours_eso_pid, TABLE2_RTOL),
                f"ratio of the ESO-BSMC and PID ITAE/MAE ratios (N cancels), printed against the run; relative "
                f"tolerance {TABLE2_RTOL:g}", printed_ratio_s=ratio, run_ratio_s=ours,
                printed_eso_over_pid=printed_eso_pid, run_eso_over_pid=ours_eso_pid,
                samples=runs.case2.results["pid"].metrics.samples)


def _table2_row(controller):
    def check(printed, runs):
        ours = _rows(runs.case2)[controller]
        ratio = {k: ours[k] / float(v) for k, v in printed.items()}
        return _out({k: ours[k] for k in printed}, all(abs(r - 1) <= TABLE2_RTOL for r in ratio.values()),
                    f"the report's Case 2 run against each printed value; relative tolerance {TABLE2_RTOL:g} "
                    "(eq 48 scales with the number of samples)", ratio=ratio,
                    sample_period=runs.case2.results[controller].metrics.sample_period,
                    samples=runs.case2.results[controller].metrics.samples)
    check.__name__ = f"_table2_{controller}"
    return check


_CLAIMS = (("mae", "pid", "Section 4: E_MAE improvement CFO-BSMC vs PID (%)"),
           ("mae", "eso", "Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)"),
           ("rmse_eq47", "pid", "Section 4: E_RMSE improvement CFO-BSMC vs PID (%)"),
           ("rmse_eq47", "eso", "Section 4: E_RMSE improvement CFO-BSMC vs ESO-BSMC (%)"))


def _table2_whole(pid_row, eso_row, cfo, mae_pid, mae_eso, rmse_pid, rmse_eso, runs):
    printed_rows = {"pid": pid_row, "eso": eso_row, "cfo": cfo}
    claimed = dict(zip((c[2] for c in _CLAIMS), (mae_pid, mae_eso, rmse_pid, rmse_eso)))
    run = _rows(runs.case2)
    values = {f"{c}/{k}": run[c][k] / float(v) for c, r in printed_rows.items() for k, v in r.items()}
    percentages = []
    for metric, base, key in _CLAIMS:
        ours = metrics.improvement(run["cfo"][metric], run[base][metric])
        percentages.append({"claim": key, "printed": float(claimed[key]), "run": ours,
                            "from_printed_table": _improvement(printed_rows, metric, base),
                            "agrees": abs(ours - float(claimed[key])) <= PERCENT_TOL})
    reproduced = sum(abs(r - 1) <= TABLE2_RTOL for r in values.values())
    agrees = reproduced == len(values) and all(p["agrees"] for p in percentages)
    return _out(f"{reproduced} of {len(values)} values within {TABLE2_RTOL:g}; percentages "
                + ", ".join(f"{p['run']:.2f}" for p in percentages), agrees,
                f"the report's Case 2 run against the printed table (relative tolerance {TABLE2_RTOL:g}) and the "
                f"printed percentages recomputed from the run (within {PERCENT_TOL:g} percentage points)",
                ratio=values, percentages=percentages)


# ============================================================================ Section 4: figure claims (runs)

def _estimation(run):
    out = {}
    for c in ("eso", "cfo"):
        r = run.results[c]
        out[c] = {"relative_rms_error": r.estimation.relative_rms_error,
                  "lag_s": _lag(r.time, r.disturbance, r.estimate)}
    return out


def _fig9(printed, cfo_printed, runs):
    est = _estimation(runs.case2)
    holds = est["eso"]["lag_s"] > est["cfo"]["lag_s"] and est["cfo"]["relative_rms_error"] <= ACCURATE_ESTIMATE
    data = {"estimation": est, "linear_lag_deg_at_pi": _linear_lag(float(cfo_printed["omega"]))}
    if runs.observers is not None:
        data["observer_comparison_lag_deg"] = {o: getattr(getattr(runs.observers, o), "phase_lag_deg_at_frequency",
                                                          None) for o in ("cfo", "eso")}
    return _out(f"lag ESO {1e3 * est['eso']['lag_s']:.3g} ms, CFO {1e3 * est['cfo']['lag_s']:.3g} ms; relative RMS "
                f"error ESO {est['eso']['relative_rms_error']:.3g}, CFO {est['cfo']['relative_rms_error']:.3g}",
                holds == bool(printed),
                "the run's estimate against its true lumped disturbance: the delay that best aligns them (after 1 s) "
                f"and the relative RMS error (accurate below {ACCURATE_ESTIMATE:g})", **data)


@disk_cached
def _linear_lag(bandwidth: float) -> dict:
    """Phase lag [deg] of each observer's linear estimate at 1/2 Hz (pi rad/s), symbolic (cached on disk)."""
    out = {}
    for o in observers.OBSERVERS:
        gains = observers.cfo_gains(bandwidth) if o == "cfo" else observers.eso_gains(bandwidth)
        tf = 1 - _transfer(o)[3].subs(observers.gain_values(gains))
        out[o] = -math.degrees(float(sp.arg(sp.N(tf.subs(symbolic.s, sp.I * sp.pi)))))
    return out


def _jumps(u, fraction=0.01, isolation=5.0) -> int:
    """Steps between samples above ``fraction`` of the peak and ``isolation`` times both neighbouring steps."""
    d = np.abs(np.diff(np.asarray(u, dtype=float)))
    if d.size < 3:
        return 0
    peak = max(float(np.max(np.abs(u))), 1e-300)
    neighbours = np.maximum(np.r_[0.0, d[:-1]], np.r_[d[1:], 0.0])
    return int(np.sum((d > fraction * peak) & (d > isolation * neighbours)))


def _fig10(printed, runs):
    out = {}
    for c in ("pid", "eso", "cfo"):
        r = runs.case2.results[c]
        u = np.asarray(r.control)
        out[c] = {"peak_V": float(np.max(np.abs(u))), "largest_step_over_peak":
                  float(np.max(np.abs(np.diff(u)))) / max(float(np.max(np.abs(u))), 1e-300), "jumps": _jumps(u),
                  "saturated": bool(r.validity.get("saturated", False)), "finite": bool(np.all(np.isfinite(u)))}
    holds = all(v["finite"] and not v["saturated"] and v["jumps"] == 0 for v in out.values())
    return _out("; ".join(f"{c}: peak {v['peak_V']:.3g} V, {v['jumps']} jumps" for c, v in out.items()),
                holds == bool(printed),
                "the run's commands: finite, unsaturated, and no isolated jump (a step above 1 % of the peak and 5 "
                "times both neighbouring steps)", controls=out)


def _concl_estimate(printed, runs):
    est = _estimation(runs.case2)
    accurate = est["cfo"]["relative_rms_error"] <= ACCURATE_ESTIMATE
    return _out(f"relative RMS estimation error {est['cfo']['relative_rms_error']:.3g}", accurate == bool(printed),
                f"the run's CFO estimate against its true lumped disturbance (accurate below {ACCURATE_ESTIMATE:g})",
                estimation=est)


def _case1_claims(ordering, better, runs):
    run = _rows(runs.case1)
    order = sorted(run, key=lambda c: run[c]["mae"])
    est = {c: runs.case1.results[c].estimation.relative_rms_error for c in ("eso", "cfo")}
    bounded = all(np.all(np.isfinite(runs.case1.results[c].control)) for c in ("pid", "eso", "cfo"))
    holds = order == list(ordering) and min(est, key=est.get) == better and bounded
    return _out(f"MAE order {order}; relative RMS estimation error {_shown(est)}", holds,
                "the report's Case 1 run: controllers by MAE, observers by estimation error, finite commands",
                mae={c: run[c]["mae"] for c in run}, estimation=est)
