"""Report sections of the analyses: observer design, error tracking, closed loop, simulation.

Each function calls one computing module's public API (through
:func:`~ehss_design.report.sections.api`, so a module that is not there yet gives a
"not available" section) and turns its result objects into blocks, data and checks.
"""

import control

from ..plots import plot_observer_poles

from .sections import Section, Context, api, fmt, fmt_complex, sstr

__all__ = ["observers_section", "tracking_section", "analysis_options", "ANALYSIS_DEFAULTS"]

OBSERVER_NAMES = {"cfo": "CFO (eq 9)", "eso": "ESO (linear, fourth order)"}


def _poles_stable(gains):
    """Poles of the error system from python-control, when no stability API exists yet."""
    error_statespace = api("observers", "error_statespace")
    poles = control.poles(error_statespace(gains))
    return sorted(poles, key=lambda p: (p.real, p.imag)), bool(all(p.real < 0 for p in poles))


def observers_section(ctx: Context) -> Section:
    symbolic_mod = {name: api("symbolic", name) for name in
                    ("characteristic_polynomial", "pattern_polynomial", "place_cfo", "place_eso")}
    design_gains = api("observers", "design_gains")
    d = ctx.design
    sec = Section("observers", "Observer design")
    desired = symbolic_mod["pattern_polynomial"](d.pattern)
    sec.p(f"Both observers are placed on the `{d.pattern}` pattern at omega = {fmt(d.bandwidth)} rad/s: "
          f"desired characteristic polynomial `{sstr(desired)}`. The CFO's placement equations (eq 21) "
          "are nonlinear in lambda; every real solution with positive gains is listed.")
    try:
        check_stability = api("observers", "check_stability")
    except Exception:
        check_stability = None
    data = {"pattern": d.pattern, "bandwidth": d.bandwidth, "desired_polynomial": sstr(desired)}
    ctx.results["observer_gains"] = {}
    poles = {}
    for name in ("cfo", "eso"):
        place = symbolic_mod["place_cfo" if name == "cfo" else "place_eso"]
        placement = place(desired)
        gains = design_gains(name, d.bandwidth, d.pattern)
        ctx.results["observer_gains"][name] = gains
        poly = symbolic_mod["characteristic_polynomial"](name)
        entry = {"characteristic_polynomial": sstr(poly), "gains": gains.to_dict(),
                 "placement_solutions": [{str(k): sstr(v) for k, v in sol.items()}
                                         for sol in placement.solutions],
                 "placement_unique": placement.unique}
        sec.p(f"{OBSERVER_NAMES[name]}: characteristic polynomial of the estimation error "
              f"(derived from the observer equations):")
        sec.code(sstr(poly))
        sec.table(["solution"] + [str(k) for k in placement.solutions[0]] if placement.solutions else ["solution"],
                  [[str(i)] + [sstr(v) for v in sol.values()] for i, sol in enumerate(placement.solutions)],
                  f"{name.upper()} placement solutions in omega "
                  f"({'unique' if placement.unique else f'{len(placement.solutions)} admissible'})")
        sec.table(["gain", "value"], [[k, fmt(v, 6)] for k, v in gains.to_dict().items()],
                  f"{name.upper()} gains at omega = {fmt(d.bandwidth)} rad/s")
        if check_stability is not None:
            stab = check_stability(gains)
            ctx.results.setdefault("observer_stability", {})[name] = stab
            entry["stability"] = stab.to_dict()
            roots, stable = list(stab.roots), bool(stab.stable)
            conditions = list(stab.conditions)
            sec.table(["Routh condition", "value", "holds"],
                      [[c.expression, fmt(c.value, 6), fmt(c.satisfied)] for c in conditions],
                      f"{name.upper()} Routh conditions")
            sec.check(f"{name.upper()} Routh conditions", all(c.satisfied for c in conditions),
                      f"{sum(bool(c.satisfied) for c in conditions)} of {len(conditions)} hold")
        else:
            roots, stable = _poles_stable(gains)
            entry["roots"] = [complex(r) for r in roots]
            entry["stable"] = stable
        sec.table(["pole", "value [rad/s]"], [[str(i + 1), fmt_complex(r, 6)] for i, r in enumerate(roots)],
                  f"{name.upper()} error-system poles")
        sec.check(f"{name.upper()} observer stable", stable,
                  f"max real part of the poles {fmt(max(complex(r).real for r in roots))} rad/s")
        data[name] = entry
        poles[name] = roots
    sec.figure("observer_poles", plot_observer_poles(poles, d.bandwidth),
               "Estimation-error poles of the CFO and the ESO (both placed on the same pattern).")
    sec.data = data
    return sec


# ----------------------------------------------------------------------------- error tracking

#: Keys of the design file's ``[analysis]`` table that the report uses, with defaults.
ANALYSIS_DEFAULTS = {"frequency": 3.141592653589793, "load": 0.0, "bandwidth_sweep": True}


def analysis_options(design) -> dict:
    """The ``[analysis]`` table of ``design`` merged over :data:`ANALYSIS_DEFAULTS` (validated)."""
    from ..errors import InputError
    from ..params import parse_number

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
        else:
            out[key] = parse_number(f"analysis.{key}", value)
    return out


def _optional_plot(name):
    """A figure function of :mod:`ehss_design.plots`, or None when it does not exist (yet)."""
    from .. import plots

    return getattr(plots, name, None)


def _ss(values) -> str:
    return ", ".join(fmt(v, 4) for v in values)


def tracking_section(ctx: Context) -> Section:
    analyze_observers = api("tracking", "analyze_observers")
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
    for fname, caption, *args in (
            ("plot_tracking_bode", "Bode plots of E/F and Fhat/F for both observers.", result),
            ("plot_error_pole_zero", "Pole-zero maps of the estimation-error systems.", result),
            ("plot_steady_state_errors", "Steady-state estimation error against the order k of f_u = t^k/k!.", result),
            ("plot_noise_vs_bandwidth", "Noise gain of the estimate against the observer bandwidth.", result.sweep)):
        function = _optional_plot(fname)
        if function is not None and args[0] is not None:
            sec.figure(fname.removeprefix("plot_"), function(*args), caption)
    sec.data = result.to_dict()
    return sec
