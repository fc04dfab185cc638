"""Report sections of the analyses: observer design, error tracking, closed loop, simulation.

Each function calls one computing module's public API (through
:func:`~ehss_design.report.sections.api`, so a module that is not there yet gives a
"not available" section) and turns its result objects into blocks, data and checks.
"""

import control

from ..plots import plot_observer_poles

from .sections import Section, Context, api, fmt, fmt_complex, sstr

__all__ = ["observers_section"]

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
