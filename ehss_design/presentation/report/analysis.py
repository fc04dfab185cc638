"""Report sections of the analyses: observer design, error tracking, closed loop, simulation.

Each function calls one computing module's public API (through
:func:`~ehss_design.presentation.report.sections.api`, so a module that is not there yet gives a
"not available" section) and turns its result objects into blocks, data and checks.
"""

import math

from ehss_design.presentation import plots
from ehss_design.presentation.plots import plot_observer_poles
from ehss_design.presentation.report.sections import Section, Context, api, fmt, fmt_complex, sstr

__all__ = ["observers_section", "tracking_section", "closed_loop_section", "simulation_section",
           "simulation_options", "scenarios_of", "SIMULATION_KEYS", "complete_design", "analysis_options", "ANALYSIS_DEFAULTS"]

OBSERVER_NAMES = {"cfo": "CFO (eq 9)", "eso": "ESO (linear, fourth order)"}


def observers_section(ctx: Context) -> Section:
    """Observer design: polynomials, Routh arrays, gains from :func:`ehss_design.design.observers.design`, poles.

    Checks: Routh conditions and stability of both observers (stability gates the report).
    """
    design_observer = api("design.observers", "design")
    observer_routh = api("model.symbolic", "observer_routh")
    characteristic_polynomial = api("model.symbolic", "characteristic_polynomial")
    pattern_polynomial = api("model.symbolic", "pattern_polynomial")
    d = ctx.design
    sec = Section("observers", "Observer design")
    desired = pattern_polynomial(d.pattern)
    sec.p(f"Both observers are placed on the `{d.pattern}` pattern at omega = {fmt(d.bandwidth)} rad/s: "
          f"desired characteristic polynomial `{sstr(desired)}`. The CFO's placement equations (eq 21) "
          "are nonlinear in lambda; every real solution with positive gains is found, and the design "
          "uses the first.")
    data = {"pattern": d.pattern, "bandwidth": d.bandwidth, "desired_polynomial": sstr(desired)}
    ctx.results["observer_gains"] = {}
    stabilities = {}
    for name in ("cfo", "eso"):
        placed = design_observer(name, d.bandwidth, d.pattern)
        stab = placed.stability
        stabilities[name] = stab
        ctx.results["observer_gains"][name] = placed.gains
        routh = observer_routh(name)
        sec.p(f"{OBSERVER_NAMES[name]}: characteristic polynomial of the estimation error, derived "
              "from the observer equations, and its Routh array (symbolic in the gains):")
        sec.code(f"{sstr(characteristic_polynomial(name))}\n\n" + "\n".join(
            f"s^{len(routh.rows) - 1 - k}:  " + "   ".join(sstr(e) for e in row)
            for k, row in enumerate(routh.rows)))
        sec.table(["gain", "value"] + (["other admissible solutions"] if len(placed.solutions) > 1 else []),
                  [[k, fmt(v, 6)] + ([", ".join(fmt(g.to_dict()[k], 6) for g in placed.solutions[1:])]
                                     if len(placed.solutions) > 1 else [])
                   for k, v in placed.gains.to_dict().items()],
                  f"{name.upper()} gains at omega = {fmt(d.bandwidth)} rad/s "
                  f"({'the only' if placed.unique else f'one of {len(placed.solutions)}'} real positive "
                  "solution" + ("" if placed.unique else "s") + ")")
        sec.table(["Routh condition (> 0)", "value", "holds"],
                  [[c["expression"], fmt(c["value"], 6), fmt(c["satisfied"])] for c in stab.conditions],
                  f"{name.upper()} Routh conditions at these gains")
        sec.table(["pole", "designed [rad/s]", "from the placed gains [rad/s]"],
                  [[str(i + 1), fmt_complex(p, 6), fmt_complex(r, 6)]
                   for i, (p, r) in enumerate(zip(sorted(placed.poles, key=_key), sorted(stab.roots, key=_key)))],
                  f"{name.upper()} error-system poles")
        conditions = list(stab.conditions)
        sec.check(f"{name.upper()} Routh conditions", all(c["satisfied"] for c in conditions),
                  f"{sum(bool(c['satisfied']) for c in conditions)} of {len(conditions)} hold; "
                  f"Routh and root verdicts {'agree' if stab.agree else 'DISAGREE'}")
        sec.check(f"{name.upper()} observer stable", stab.stable and stab.roots_stable,
                  f"largest real part of the poles {fmt(max(complex(r).real for r in stab.roots))} rad/s",
                  gate=True)
        data[name] = {**placed.to_dict(), "stability": stab.to_dict(),
                      "characteristic_polynomial": sstr(characteristic_polynomial(name)),
                      "routh_rows": [[sstr(e) for e in row] for row in routh.rows],
                      "routh_conditions": [sstr(c) for c in routh.conditions]}
    sec.figure("observer_poles", plot_observer_poles(stabilities, d.bandwidth),
               "Estimation-error poles of the CFO and the ESO (both placed on the same pattern).")
    sec.data = data
    return sec


def _key(p):
    p = complex(p)
    return (round(p.real, 6), round(p.imag, 6))


# ----------------------------------------------------------------------------- error tracking

#: Keys of the design file's ``[analysis]`` table that the report uses, with defaults.
ANALYSIS_DEFAULTS = {
    "frequency": 3.141592653589793,   # [rad/s] error gain and phase lag of the estimate
    "load": 0.0,                      # [N] constant load force f_d0 of the linearisation
    "bandwidth_sweep": True,          # error-tracking figures over omega
    "sampling_period": 1e-4,          # [s] controller period the design must support
    "min_phase_margin_deg": 30.0,     # [deg] required phase margin (continuous and sampled)
    "max_sensitivity_peak": 2.0,      # required modulus margin 1/Ms >= 0.5
}


def analysis_options(design) -> dict:
    """The ``[analysis]`` table of ``design`` merged over :data:`ANALYSIS_DEFAULTS` (validated)."""
    from ehss_design.errors import InputError
    from ehss_design.model.parameters import parse_number

    table = dict(design.extra.get("analysis", {}))
    for key in table:
        if key not in ANALYSIS_DEFAULTS:
            raise InputError(f"analysis.{key}", table[key],
                             f"unknown key (known: {', '.join(ANALYSIS_DEFAULTS)})")
    out = dict(ANALYSIS_DEFAULTS)
    for key, value in table.items():
        if key == "bandwidth_sweep":
            if not isinstance(value, bool):
                raise InputError("analysis.bandwidth_sweep", value, "must be true or false")
            out[key] = value
            continue
        number = parse_number(f"analysis.{key}", value)
        if not math.isfinite(number) or (key != "load" and number <= 0):
            raise InputError(f"analysis.{key}", value, "must be finite" + ("" if key == "load" else " and > 0"))
        if key == "min_phase_margin_deg" and number >= 180:
            raise InputError(f"analysis.{key}", value, "must be < 180")
        out[key] = number
    return out


def _ss(values) -> str:
    return ", ".join(fmt(v, 4) for v in values)


def tracking_section(ctx: Context) -> Section:
    """Error tracking of both observers from :func:`ehss_design.analysis.tracking.analyze_observers`.

    Uses the ``[analysis]`` ``frequency`` [rad/s] and ``bandwidth_sweep`` options.
    """
    analyze_observers = api("analysis.tracking", "analyze_observers")
    d = ctx.design
    opts = analysis_options(d)
    result = analyze_observers(d.bandwidth, d.pattern, opts["frequency"], plant=d.plant,
                               sweep=True if opts["bandwidth_sweep"] else None)
    ctx.results["tracking"] = result
    ctx.results.setdefault("settings", {})["error tracking"] = result.settings
    sec = Section("tracking", "Error-tracking analysis: CFO against ESO")
    sec.p("E = f_u - fhat_u is the error in the estimate of the lumped disturbance f_u. Its transfer "
          "function E(s)/F(s) is derived from each observer's equations; the system type is the "
          "number of its zeros at s = 0, and the steady-state errors are those for f_u = t^k/k!.")
    rows = []
    for obs in (result.cfo, result.eso):
        rows.append([obs.observer.upper(), str(obs.system_type), _ss(obs.steady_state_error),
                     fmt(obs.error_gain_at_frequency, 4), fmt(obs.phase_lag_deg_at_frequency, 4)])
    sec.table(["observer", "type", "steady-state error, k = 0..4 [m/s^3]",
               f"|E/F| at {fmt(result.cfo.frequency, 4)} rad/s", "estimate phase lag [deg]"], rows,
              "System type, steady-state errors and the response at the disturbance frequency")
    sec.code("\n".join(f"{o.observer.upper()}  E/F = {o.error_tf_symbolic}" for o in (result.cfo, result.eso)))
    rows = []
    for obs in (result.cfo, result.eso):
        for sensor, ch in obs.noise.items():
            rows.append([obs.observer.upper(), sensor, fmt(ch.peak_gain, 4), fmt(ch.peak_frequency, 4),
                         fmt(ch.h2_norm, 4), fmt(ch.rms_band_limited, 4)])
    sec.table(["observer", "sensor", "peak gain", "at [rad/s]", "H2 norm",
               "RMS, band-limited noise"], rows,
              "Measurement noise to the disturbance estimate (unit-intensity white noise per sensor)")
    if result.cfo.time_domain or result.eso.time_domain:
        rows = [[o.observer.upper(), c.profile.name, fmt(c.analytic, 4), fmt(c.simulated, 4), fmt(c.agrees)]
                for o in (result.cfo, result.eso) for c in o.time_domain]
        sec.table(["observer", "disturbance", "analytic", "simulated", "agrees"], rows,
                  "Time-domain confirmation of the steady-state errors (python-control simulation)")
        sims = [c for o in (result.cfo, result.eso) for c in o.time_domain]
        sec.check("Error tracking: simulation confirms the analysis", all(c.agrees for c in sims),
                  f"{sum(c.agrees for c in sims)} of {len(sims)} disturbance profiles agree")
    sec.table(["the paper claims", "the analysis finds", "holds"],
              [[c.claim, c.finding, fmt(c.holds)] for c in result.claims], "The paper's claims, checked")
    sec.figure("tracking_bode", plots.plot_tracking_bode(result),
               "Bode plots of E/F (estimation error) and Fhat/F (estimate) for both observers.")
    sec.figure("error_pole_zero", plots.plot_error_pole_zero(result),
               "Pole-zero maps of E/F: the zeros at s = 0 give the system type.")
    sec.figure("steady_state_error", plots.plot_steady_state_error(result),
               "Steady-state estimation error against the order k of f_u = t^k/k!.")
    if result.sweep is not None:
        sec.figure("noise_vs_bandwidth", plots.plot_noise_vs_bandwidth(result.sweep),
                   "Accuracy against noise over the observer bandwidth omega.")
    sec.data = result.to_dict()
    return sec


# ----------------------------------------------------------------------------- closed loop

CONTROLLER_NAMES = {"cfo": "CFO-BSMC", "eso": "ESO-BSMC", "pid": "PID"}


def closed_loop_section(ctx: Context) -> Section:
    """Linearised closed loops of the three controllers from :func:`ehss_design.analysis.closed_loop.analyze_closed_loop`.

    Checks: Theorem 2, CFO-BSMC closed-loop stability (gates the report), the stability of the
    comparison loops, CFO-BSMC margins (``Ms <= max_sensitivity_peak``, disk phase margin
    ``>= min_phase_margin_deg``, Nyquist consistent) and the sampling-rate requirement (the
    longest ``Ts`` keeping the phase margin must be at least ``sampling_period`` [s]).
    """
    analyze_closed_loop = api("analysis.closed_loop", "analyze_closed_loop")
    d = ctx.design
    opts = analysis_options(d)
    results = {c: analyze_closed_loop(c, d.plant, d.bandwidth, d.pattern, d.bsmc, d.pid, opts["load"],
                                      min_phase_margin_deg=opts["min_phase_margin_deg"])
               for c in ("cfo", "eso", "pid")}
    ctx.results["closed_loop"] = results
    ctx.results.setdefault("settings", {})["closed loop"] = {
        k: v for k, v in results["cfo"].settings.items() if k not in ("plant", "bsmc", "pid", "observer_gains")}
    sec = Section("closed_loop", "Closed loop: linearised verification")
    sec.p(f"Each closed loop (physical plant of eqs (1)-(3), observer, control law) is linearised at rest "
          f"under a constant load force f_d0 = {fmt(opts['load'])} N and its eigenvalues are set against the "
          "designed ones (observer poles with the poles of the backstepping/sliding error dynamics; for PID, "
          "the loop around the nominal jerk model). The loop is then broken at the valve input u.")
    t2 = results["cfo"].theorem2
    sec.table(["Theorem 2 condition", "value", "bound", "holds"],
              [[c["condition"], fmt(c["lhs"]), fmt(c["rhs"]), fmt(c["satisfied"])] for c in t2["conditions"]],
              f"Theorem 2 gain conditions (alpha0 = {fmt(t2.get('alpha0'))} 1/s as printed in eq (44); "
              f"the proof gives {fmt(t2.get('alpha0_derived'))} 1/s)")
    sec.p(t2.get("explanation", ""))
    sec.check("Theorem 2 gain conditions", t2["satisfied"],
              "; ".join(f"{c['condition']}: {fmt(c['lhs'])} vs {fmt(c['rhs'])}" for c in t2["conditions"]))
    rows = []
    for c, r in results.items():
        m = r.margins
        rows.append([CONTROLLER_NAMES[c], fmt(r.stable), fmt(m.gain_margin, 4), fmt(m.gain_margin_db, 4),
                     fmt(m.phase_margin_deg, 4), fmt(m.delay_margin_s, 4), fmt(m.sensitivity_peak, 4),
                     fmt(m.disk_gain_margin, 4), fmt(m.disk_phase_margin_deg, 4),
                     f"{m.nyquist_encirclements} / {m.open_loop_rhp_poles}"])
    sec.table(["controller", "stable", "gain margin", "GM [dB]", "phase margin [deg]", "delay margin [s]",
               "Ms", "disk GM", "disk PM [deg]", "Nyquist encirclements / RHP poles"], rows,
              "Margins of the loop broken at the plant input u")
    rows = []
    for c, r in results.items():
        m = r.margins
        rows.append([CONTROLLER_NAMES[c], fmt(m.gain_crossover_frequency, 4), fmt(m.phase_crossover_frequency, 4),
                     fmt(m.sensitivity_peak_frequency, 4), fmt(r.max_sampling_period_s, 4),
                     fmt(r.sampling.max_period_for_phase_margin_s, 4)])
    sec.table(["controller", "gain crossover [rad/s]", "phase crossover [rad/s]", "Ms at [rad/s]",
               "longest stable Ts [s]", f"longest Ts with PM >= {fmt(opts['min_phase_margin_deg'])} deg [s]"],
              rows, "Crossover frequencies and the sampled-data check (ZOH controller and observer)")
    for c, r in results.items():
        sec.table(["designed", "linearised", "relative shift"],
                  [[fmt_complex(p["designed"], 5), fmt_complex(p["linearised"], 5), fmt(p["relative_shift"], 3)]
                   for p in r.eigenvalue_pairs],
                  f"{CONTROLLER_NAMES[c]}: designed against linearised closed-loop eigenvalues [1/s]")
        sec.p(f"{CONTROLLER_NAMES[c]}: {r.explanation}")
        sec.p(f"Which margins to trust ({CONTROLLER_NAMES[c]}): {r.margins.trust}")
        op = r.operating_point
        if not op.converged:
            ctx.warnings.append(f"{CONTROLLER_NAMES[c]}: the operating point did not converge "
                                f"(residual {fmt(op.residual)}); its linearisation is unreliable.")
    cfo = results["cfo"]
    sec.check("CFO-BSMC closed loop stable", cfo.stable,
              f"largest real part of the linearised eigenvalues {fmt(max(complex(z).real for z in cfo.eigenvalues))} 1/s",
              gate=True)
    for c in ("eso", "pid"):
        r = results[c]
        sec.check(f"{CONTROLLER_NAMES[c]} closed loop stable (comparison)", r.stable,
                  f"largest real part {fmt(max(complex(z).real for z in r.eigenvalues))} 1/s")
    m = cfo.margins
    sec.check("CFO-BSMC margins", m.nyquist_stable and m.sensitivity_peak <= opts["max_sensitivity_peak"]
              and m.disk_phase_margin_deg >= opts["min_phase_margin_deg"],
              f"Ms = {fmt(m.sensitivity_peak, 4)} (required <= {fmt(opts['max_sensitivity_peak'])}), disk phase "
              f"margin {fmt(m.disk_phase_margin_deg, 4)} deg (required >= {fmt(opts['min_phase_margin_deg'])}), "
              f"Nyquist {'consistent' if m.nyquist_stable else 'INCONSISTENT'} with the open-loop poles")
    needed = opts["sampling_period"]
    longest = cfo.sampling.max_period_for_phase_margin_s
    pm_text = (f"CFO-BSMC keeps PM >= {fmt(opts['min_phase_margin_deg'])} deg up to Ts = {fmt(longest, 4)} s "
               f"(sampling at >= {fmt(1 / longest, 4)} Hz)" if longest else
               f"even the continuous CFO-BSMC loop has PM < {fmt(opts['min_phase_margin_deg'])} deg")
    sec.check("Sampling-rate requirement", longest is not None and longest >= needed,
              f"{pm_text}; stable up to Ts = {fmt(cfo.max_sampling_period_s, 4)} s; required Ts = {fmt(needed)} s")
    sec.figure("closed_loop_eigenvalues", plots.plot_eigenvalues(results),
               "Designed against linearised closed-loop eigenvalues.")
    sec.figure("closed_loop_bode", plots.plot_closed_loop_bode(results),
               "Loop transfer function L(jw), broken at the valve input u, for the three controllers.")
    sec.figure("closed_loop_nyquist", plots.plot_closed_loop_nyquist(results), "Nyquist plots of L.")
    sec.figure("closed_loop_responses", plots.plot_closed_loop_responses(results),
               "Closed-loop responses from the reference to x1 and from the load force f_d to the tracking error.")
    sec.figure("sampling", plots.plot_sampling(results),
               "Sampled-data check: spectral radius and phase margin against the sampling period Ts.")
    sec.data = {"options": {k: opts[k] for k in ("load", "sampling_period", "min_phase_margin_deg",
                                                 "max_sensitivity_peak")},
                **{c: r.to_dict() for c, r in results.items()}}
    return sec


# ----------------------------------------------------------------------------- nonlinear simulation

#: Keys of the design file's ``[simulation]`` table (options of :func:`ehss_design.simulation.simulate`).
SIMULATION_KEYS = ("duration", "step", "output_period", "u_max", "noise_std", "seed", "sample_period")


def simulation_options(design) -> dict:
    """The ``[simulation]`` table of ``design``, validated by the engine's own option checks."""
    from ehss_design.errors import InputError

    table = dict(design.extra.get("simulation", {}))
    for key in table:
        if key not in SIMULATION_KEYS:
            raise InputError(f"simulation.{key}", table[key], f"unknown key (known: {', '.join(SIMULATION_KEYS)})")
    EngineOptions = api("simulation.engine", "EngineOptions")
    try:
        EngineOptions(**table)
    except InputError as exc:
        raise InputError(f"simulation.{exc.field}", exc.value, exc.reason) from None
    return table


def complete_design(design):
    """``design`` with its ``[analysis]`` and ``[simulation]`` tables filled in with every value used.

    Written as the report's ``design.toml``, so the report does not depend on
    defaults that a later toolkit version might change.
    """
    import dataclasses

    EngineOptions = api("simulation.engine", "EngineOptions")
    engine_options = EngineOptions(**simulation_options(design))
    simulation = {k: getattr(engine_options, k) for k in SIMULATION_KEYS}
    simulation["noise_std"] = list(simulation["noise_std"])
    return dataclasses.replace(design, extra={**design.extra, "analysis": analysis_options(design),
                                              "simulation": simulation})


def scenarios_of(design) -> list:
    """The paper's Cases 1 and 2, and the design's own ``[scenario]`` if it has one."""
    case = api("model.scenarios", "case")
    out = [case(1), case(2)]
    if "scenario" in design.extra:
        from_mapping = api("model.scenarios", "from_mapping")
        out.append(from_mapping(design.extra["scenario"], source="scenario"))
    return out


_FIGURES = (  # (plots function, kind in plots.SIMULATION_FIGURES, caption)
    ("plot_simulation_tracking", "tracking", "Position tracking"),
    ("plot_simulation_error", "error", "Tracking error e1 = x1 - x_d"),
    ("plot_simulation_estimation", "estimation", "True lumped disturbance f_u against the CFO and ESO estimates"),
    ("plot_simulation_control", "control", "Valve command u"),
)


def simulation_section(ctx: Context) -> Section:
    """Cases 1 and 2 (and the design's ``[scenario]``) from :func:`ehss_design.simulation.simulate_all`.

    Table 2 side by side with the paper, estimation and control effort, the Figures 3-10
    equivalents. Checks: every run bounded (gates the report) and physically valid.
    """
    simulate_all = api("simulation.simulate", "simulate_all")
    d = ctx.design
    options = simulation_options(d)
    sec = Section("simulation", "Nonlinear verification: Cases 1 and 2 and Table 2")
    sec.p("The three controllers run on the physical plant of eqs (1)-(3) with the Section 4 perturbations "
          "(compiled fixed-step integration of the whole closed loop). Case 1: x_d = 0.005 (1 - exp(-50 t)) m, "
          "f_d = 350 sin(pi t) N; Case 2: x_d = 0.05 sin(pi t) m, f_d = 1000 + 3500 sin(pi t) N.")
    sec.p("Eq (46) is the mean absolute error. Eq (47), called the root mean square error, is "
          "sqrt((1/N) sum (|e1| - E_MAE)^2): the standard deviation of |e1|, not an RMS (zero for a constant "
          "error of any size). Eq (48) is sum t_i |e1(i)| over the samples, without the sampling period of an "
          "integral: in m s, and proportional to the number of samples. Both are given exactly as printed "
          "(`rmse_eq47`, `itae_eq48`), next to the RMS error and the integral of t|e1| dt (`rmse`, `itae`).")
    data, validity_rows, all_valid = {}, [], True
    SimulationDiverged = api("simulation.engine", "SimulationDiverged")
    diverged = []
    for scenario in scenarios_of(d):
        try:
            result = simulate_all(scenario, plant=d.plant, bandwidth=d.bandwidth, pattern=d.pattern,
                                  bsmc=d.bsmc, pid=d.pid, **options)
        except SimulationDiverged as exc:
            diverged.append(f"{scenario.name}: {exc}")
            sec.p(f"Scenario {scenario.name}: the simulation diverged ({exc}); no results for it.", style="warning")
            data[scenario.name] = {"diverged": str(exc)}
            continue
        ctx.results.setdefault("simulation", {})[scenario.name] = result
        table = result.table
        label = {"case1": "Case 1", "case2": "Case 2"}.get(scenario.name, f"Scenario {scenario.name}")
        keys = ("mae", "rmse_eq47", "itae_eq48", "rmse", "itae", "max_abs_error")
        units = next(iter(result.results.values())).metrics.units()
        header = ["controller"] + [f"{k} [{units[k]}]" for k in keys]
        rows = []
        for row in table.rows:
            rows.append([CONTROLLER_NAMES[row.controller]] + [fmt(row.ours[k], 4) for k in keys])
            if row.printed:
                rows.append([f"{CONTROLLER_NAMES[row.controller]} (paper)"]
                            + [fmt(row.printed[k], 4) if k in row.printed else "-" for k in keys])
        sec.table(header, rows, f"{label}: performance indices" + (" (Table 2; paper's printed values below ours)"
                                                                     if any(r.printed for r in table.rows) else ""))
        rows = []
        for metric, by in table.improvements.items():
            printed = table.printed_improvements.get(metric, {})
            rows.append([metric, fmt(by["pid"], 5), fmt(printed.get("pid"), 5), fmt(by["eso"], 5),
                         fmt(printed.get("eso"), 5)])
        sec.table(["index", "CFO-BSMC vs PID [%]", "paper", "CFO-BSMC vs ESO-BSMC [%]", "paper"], rows,
                  f"{label}: improvement of CFO-BSMC, 100 (1 - CFO/baseline)")
        if table.comparisons:
            sec.table(["the paper prints", "printed", "we find", "agrees", "note"],
                      [[c.equation, c.printed, c.derived, fmt(c.agrees), c.note] for c in table.comparisons],
                      f"{label}: the paper's Table 2 and improvement claims against our runs")
        if table.note:
            sec.p(table.note)
        rows = []
        for c, run in result.results.items():
            est = run.estimation
            rows.append([CONTROLLER_NAMES[c], fmt(est.rms_error, 4) if est else "-",
                         fmt(est.relative_rms_error, 4) if est else "-", fmt(run.effort.rms_u, 4),
                         fmt(run.effort.max_abs_u, 4)])
            v = run.validity
            valid = not v["pressure_limit_reached"] and not v["saturated"]
            all_valid &= valid
            validity_rows.append([label, CONTROLLER_NAMES[c], fmt(v["max_abs_P_L_over_P_s"], 4),
                                  fmt(v["pressure_limit_reached"]), fmt(v["saturated"])])
        sec.table(["controller", "RMS estimation error [m/s^3]", "relative to RMS f_u", "RMS u [V]", "max |u| [V]"],
                  rows, f"{label}: disturbance estimation and control effort")
        for fname, kind, caption in _FIGURES:
            numbers = plots.SIMULATION_FIGURES.get(kind)
            paper_fig = {"case1": numbers[0], "case2": numbers[1]}.get(scenario.name) if numbers else None
            sec.figure(f"{scenario.name}_{kind}", getattr(plots, fname)(result),
                       f"{label}: {caption}" + (f" (the paper's Figure {paper_fig})." if paper_fig else "."))
        data[scenario.name] = result.to_dict()
    sec.check("Nonlinear simulations stay bounded", not diverged,
              "; ".join(diverged) if diverged else "every run of every scenario finished", gate=True)
    if not validity_rows:
        sec.data = {"options": options, **data}
        return sec
    sec.table(["scenario", "controller", "max |P_L| / P_s", "|P_L| reached P_s", "command saturated"],
              validity_rows, "Physical validity of the runs")
    sec.check("Physical validity", all_valid,
              "|P_L| < P_s (valve formula eq (3) holds) and no command saturation in every run"
              if all_valid else "some run left the valve formula's range or saturated; see the validity table")
    runs = next(iter(ctx.results["simulation"].values())).results
    first = runs.get("cfo") or next(iter(runs.values()))  # the design's own controller
    ctx.results.setdefault("settings", {})["simulation"] = {
        k: v for k, v in first.settings.items() if k not in ("plant", "nominal", "bsmc", "pid", "scenario")}
    sec.data = {"options": options, **data}
    return sec
