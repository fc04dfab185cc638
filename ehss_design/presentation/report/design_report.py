"""The design report's sections: a user's actuator and controllers, from the computing layers' results.

Each section function takes the shared :class:`~ehss_design.presentation.report.blocks.Context`,
calls the computing layers once (storing their results in ``ctx.results`` for
the later sections and the audit), and writes the sentences, tables, math and
figures about the design. Nothing here refers to the paper's printed values:
that is the audit's (:mod:`ehss_design.presentation.report.audit_report`).
"""

import math

from ehss_design.design.discrete import METHODS

from ehss_design.presentation.report.blocks import PLANT_UNITS, Section, Verdict, fmt, fmt_complex, fmt_sum, math_of

__all__ = ["STAGES", "kernel_compilation", "inputs_section", "plant_section", "observers_section", "gains_section", "tracking_section",
           "closed_loop_section", "simulation_section", "implementation_section", "settings_section",
           "MODELLING_CHOICES", "modelling_choices"]

#: The modelling choices every result states (printed in the settings section).
MODELLING_CHOICES = (
    "The controllers know only the nominal f_k = R1 x2 and the constant nominal R2 at P_L = 0 of the design's "
    "plant (from the derived jerk form); the rest of the jerk is the lumped disturbance f_u.",
    "x1 (position), x2 (velocity) and x3 (acceleration, eq 1) are measured, exactly unless [simulation] "
    "noise_std is set.",
    "The true plant is eqs (1)-(3) with the valve flow k_t u sqrt(P_s - P_L sign u) (no flow where the radicand "
    "is negative, recorded as a validity violation) and each scenario's perturbation delta(t) of R1 and R2.",
    "Every run starts at rest: x_p = v = 0, P_L = f_d(0)/A; controller states from each controller's initial "
    "state (zero for the built-in ones).",
    "The linearisations are at rest under the [analysis] load, without perturbation and without a valve limit; "
    "the loop is broken at the valve input u (each controller keeps its own u). The sampled-data limits and the "
    "valve-lag tolerance are also taken over the operating envelope (the scenarios' points with the plant on the "
    "reference, both valve directions, the corners of [uncertainty]); the sampled controller's command reaches "
    "the valve [analysis] computation_delay samples after its measurement.",
)


def modelling_choices(design) -> tuple:
    """:data:`MODELLING_CHOICES` for the paper's model; for another actuator model, what it changes."""
    actuator = design.actuator
    if actuator.is_paper:
        return MODELLING_CHOICES
    model = actuator.model
    from ehss_design.model.sensors import describe_source

    resolution = actuator.sensors.get("position_resolution", 0.0)
    filtered = actuator.sensor_filter
    x1, x2, x3 = (describe_source(y, filtered, resolution) for y in ("x1", "x2", "x3"))
    return (MODELLING_CHOICES[0],
            f"x1 (position: {x1}), x2 (velocity: {x2}) and x3 (acceleration: {x3}) reach the controllers, each "
            "reading the ones it declares; noise as [simulation] noise_std, on the raw signals before the filters.",
            f"The true plant is the actuator model `{model.name}` ({model.label}): {model.equations}; with each "
            "scenario's perturbation delta(t) on the jerk.",
            "Every run starts at rest at x_p = 0: v = 0, the chamber pressures that hold f_d(0) with the valve "
            "passing the leakage; controller states from each controller's initial state.",
            MODELLING_CHOICES[4])


def _actuator_rows(d):
    """Design model and actuator model side by side: the table of :func:`plant_section`."""
    actuator = d.actuator
    model, p = actuator.model, actuator.parameters
    sensors = actuator.sensors
    valve = {"two_chamber": "static (the spool follows u)"}.get(model.name)
    if valve is None and hasattr(p, "tau_v"):
        valve = f"first order, tau_v = {fmt(p.tau_v)} s"
    if valve is None and hasattr(p, "omega_v"):
        valve = f"second order, omega_v = {fmt(p.omega_v)} rad/s, zeta_v = {fmt(p.zeta_v)}"
    rows = [["model", "jerk form (eqs 4-5) of [plant]", f"{model.name}: {model.label}"]]
    if hasattr(p, "A1"):
        spool = "none" if p.spool_limit >= 1e29 else f"+-{fmt(p.spool_limit)} V"
        if actuator.transport_delay > 0.0:
            valve += (f"; transport delay {fmt(actuator.transport_delay)} s (exact in the margins and the "
                      "sampled-data limits, a (3,3) Pade approximant in the continuous state spaces)")
        rows += [
            ["valve", "static, Q_L = k_t u sqrt(P_s - P_L sign u)", f"{valve}; spool stops {spool}; per-orifice "
             f"coefficient sqrt(2) k_t = {fmt(p.k_o)}"],
            ["areas", f"A = {fmt(d.plant.A)} m^2 (symmetric)", f"A1 = {fmt(p.A1)} m^2, A2 = {fmt(p.A2)} m^2"],
            ["volumes", f"V_t = {fmt(d.plant.V_t)} m^3, constant",
             f"V1 = {fmt(p.V1_0)} + A1 x_p, V2 = {fmt(p.V2_0)} - A2 x_p m^3"],
            ["pressures", f"P_s = {fmt(d.plant.P_s)} Pa, tank 0", f"P_s = {fmt(p.P_s)} Pa, P_t = {fmt(p.P_t)} Pa"],
            ["leakage", f"C_t = {fmt(d.plant.C_t)} m^3/(s Pa)",
             f"internal C_i = {fmt(p.C_i)}, external C_e = {fmt(p.C_e)} m^3/(s Pa)"],
            ["friction", f"viscous B = {fmt(d.plant.B)} N s/m",
             f"B = {fmt(p.B)} N s/m, Coulomb {fmt(p.F_c)} N, Stribeck {fmt(p.F_s)} N (v_s = {fmt(p.v_s)} m/s), "
             f"tanh(v / {fmt(p.v_eps)} m/s)"],
            ["loads", "f_d(t)", f"f_d(t) + spring {fmt(p.k_s)} N/m + gravity {fmt(p.F_g)} N"],
        ]
    filtered = actuator.sensor_filter
    rows.append(["velocity x2", "measured", filtered.sources["x2"]])
    rows.append(["acceleration x3", "measured", {"pressures": "from the pressures"}.get(filtered.sources["x3"],
                                                                                       filtered.sources["x3"])])
    if filtered.derivative_filter_bandwidth is not None:
        rows.append(["filtered differentiator", "none", f"w_f^2/(s + w_f)^2 of the position, w_f = "
                     f"{fmt(filtered.derivative_filter_bandwidth)} rad/s"])
    rows.append(["anti-aliasing filter", "none", "none" if filtered.anti_aliasing_bandwidth is None else
                 f"w_a/(s + w_a) on each measured channel, w_a = {fmt(filtered.anti_aliasing_bandwidth)} rad/s"])
    rows.append(["position sensor", "exact", f"resolution {fmt(sensors.get('position_resolution', 0.0))} m"])
    return rows


def _source_rows(d):
    """Per controller, where each measurement it reads comes from (``not read`` for the others)."""
    from ehss_design.design import registry
    from ehss_design.model.sensors import describe_source

    sensors, resolution = d.actuator.sensor_filter, d.actuator.sensors.get("position_resolution", 0.0)
    rows, data = [], {}
    for c in registry.controllers():
        sources = {y: describe_source(y, sensors, resolution) if y in c.measurements else "not read"
                   for y in registry.MEASUREMENTS}
        rows.append([c.label] + [sources[y] for y in registry.MEASUREMENTS])
        data[c.name] = sources
    return rows, data


def _label(name):
    from ehss_design.design import registry

    return registry.get(name).label


def _controllers(ctx):
    """The controllers the report analyses: every registered one the design's sensors serve (see :func:`left_out`)."""
    from ehss_design.design import registry

    omitted = left_out(ctx.design)
    return [name for name in registry.names() if name not in omitted]


def left_out(design) -> dict:
    """``{controller: reason}`` of the registered controllers reading a signal the design's ``[sensors]`` do not give."""
    from ehss_design.design import registry
    from ehss_design.model.sensors import MEASUREMENT_FIELDS

    sources = design.actuator.sensor_filter.sources
    out = {}
    for c in registry.controllers():
        missing = [y for y in c.measurements if sources[y] == "none"]
        if missing:
            out[c.name] = "reads " + ", ".join(f"{y} ([sensors] {MEASUREMENT_FIELDS[y]} = \"none\")" for y in missing)
    return out


def _laplace(expr):
    """The Laplace variable ``s`` of a derived polynomial (the free symbol named ``s``)."""
    return next(x for x in expr.free_symbols if x.name == "s")


# ----------------------------------------------------------------------------- inputs and plant

def inputs_section(ctx) -> Section:
    """The complete inputs: every table of the design (the file ``design.toml`` beside the report)."""
    d = ctx.design
    sec = Section("inputs", "The design")
    sec.p(f"Design `{d.name}`, controller `{d.controller}` ({_label(d.controller)}). Every input, defaults "
          "included, is in `design.toml` next to this report; `ehss-design report --design design.toml` "
          "reproduces it.")
    rows = [[PLANT_UNITS.get(k, (k, "", ""))[0], PLANT_UNITS.get(k, (k, "", k))[2], fmt(v, 6),
             PLANT_UNITS.get(k, (k, "", ""))[1]] for k, v in d.plant.to_dict().items()]
    sec.table(["symbol", "quantity", "value", "unit"], rows, "Plant parameters")
    for name, table in d.to_dict().items():
        given = {k: v for k, v in (table or {}).items() if v is not None}   # unset optional keys are left out
        if name in ("plant", "scenario", "design") or not given:
            continue
        sec.table(["key", "value"], [[k, fmt(v, 6) if isinstance(v, (int, float)) else str(v)]
                                     for k, v in given.items()], f"[{name}]")
    sec.p("Optional keys that are not set are left out here; the design-file reference (docs/design-file.md) "
          "lists every key with its default.")
    sec.data = d.to_dict()
    return sec


def plant_section(ctx) -> Section:
    """The derived jerk form (4)-(5) and its numbers for this plant."""
    import sympy as sp

    from ehss_design.model.jerk_form import jerk_coefficients
    from ehss_design.model.symbolic import derive_plant

    d = ctx.design
    form = derive_plant()
    coeffs = jerk_coefficients(d.plant)
    ctx.results["jerk"] = coeffs
    sec = Section("plant", "Plant model and its derived jerk form")
    sec.p("The third-order (jerk) form is derived by sympy from the force balance, the pressure dynamics and the "
          "valve flow of the plant model: the force balance is differentiated once, the pressure rate and the "
          "valve flow substituted, and the acceleration eliminated again. The controllers use its R1 and R2 at "
          "P_L = 0 as their nominal model; everything else is the lumped disturbance f_u.")
    x2, u = sp.symbols("x_2 u")
    sec.math(sp.Symbol("R_1") * x2 + sp.Symbol("R_2") * u + sp.Symbol("F"), lhs="xdot_3")
    sec.table(["term", "derived expression"], [
        ["R1", math_of(form.R1)], ["R2", math_of(form.R2)], ["phi", math_of(form.phi)], ["F", math_of(form.F)],
        ["omega_h", math_of(form.natural_frequency)], ["zeta_h", math_of(form.damping_ratio)]],
        "The jerk form's coefficients (symbols of the plant model)")
    p = d.plant
    sec.table(["quantity", "value", "unit"], [
        ["R1", fmt(coeffs.R1, 6), "1/s^2"],
        ["R2 at P_L = 0 (the controllers' nominal)", fmt(coeffs.R2, 6), "m/(s^3 V)"],
        ["phi", fmt(coeffs.phi, 6), "m/(s^3 Pa)"],
        ["hydraulic natural frequency omega_h", fmt(coeffs.natural_frequency, 6), "rad/s"],
        ["hydraulic damping ratio zeta_h", fmt(coeffs.damping_ratio, 6), "-"],
        ["force capacity P_s A", fmt(p.force_capacity, 6), "N"],
        ["usable stroke", fmt(p.stroke, 6), "m"],
    ], f"Numbers for design {d.name}")
    sec.data = {"symbolic": {k: sp.sstr(getattr(form, k)) for k in
                             ("R1", "R2", "phi", "F", "natural_frequency", "damping_ratio")},
                "numeric": coeffs.to_dict(), "force_capacity_N": p.force_capacity, "stroke_m": p.stroke}
    if not d.actuator.is_paper:
        sec.p(f"The controllers are designed on this jerk form; every analysis and simulation below is computed "
              f"on the actuator model `{d.actuator.name}` instead ([actuator]). Side by side:")
        sec.table(["", "design model", "actuator model (verification)"], _actuator_rows(d),
                  "Design model and actuator model")
        sec.p(f"Actuator equations: {d.actuator.model.equations}.")
        rows, sources = _source_rows(d)
        sec.table(["controller", "x1 (position)", "x2 (velocity)", "x3 (acceleration)"], rows,
                  "What each controller reads, and from which source ([sensors]; a controller reading a signal "
                  "given as none cannot run on this actuator)")
        sec.data["actuator"] = d.actuator.to_dict()
        sec.data["measurement_sources"] = sources
    return sec


# ----------------------------------------------------------------------------- observers and gains

def observers_section(ctx) -> Section:
    """The CFO and the ESO on the design's [observer] pattern: polynomials, Routh conditions, gains, poles."""
    import sympy as sp

    from ehss_design.design import observers
    from ehss_design.model.symbolic import pattern_polynomial
    from ehss_design.presentation.plots.observers import observer_poles_plot

    d = ctx.design
    table = d.table("observer")
    sec = Section("observers", "Observers")
    desired = pattern_polynomial(table["pattern"], bandwidth=sp.Symbol("omega_o", positive=True))
    sec.p(f"The CFO (eq 9) and the linear ESO are placed on the `{table['pattern']}` pattern at "
          f"omega_o = {fmt(table['bandwidth'])} rad/s. Desired characteristic polynomial:")
    sec.math(desired, variable=_laplace(desired))
    data = {"pattern": table["pattern"], "bandwidth": table["bandwidth"], "desired_polynomial": str(desired)}
    stabilities = {}
    for name in observers.OBSERVERS:
        placed = observers.design(name, bandwidth=table["bandwidth"], pattern=table["pattern"])
        stab = placed.stability
        stabilities[name] = stab
        routh = observers.observer_routh(name)
        sec.p(f"{name.upper()}: the characteristic polynomial of the estimation error, derived from the "
              "observer's equations, and its Routh conditions (each must be positive):")
        polynomial = observers.characteristic_polynomial(name)
        sec.math(polynomial, variable=_laplace(polynomial))
        sec.table(["Routh condition (> 0)", "value", "holds"],
                  [[math_of(sp_expr(c["expression"])), fmt(c["value"], 6), fmt(c["satisfied"])]
                   for c in stab.conditions], f"{name.upper()} Routh conditions at the placed gains")
        sec.table(["gain", "value"], [[k, fmt(v, 6)] for k, v in placed.gains.to_dict().items()],
                  f"{name.upper()} gains ({'the only' if placed.unique else f'one of {len(placed.solutions)}'} "
                  "real positive solution" + ("" if placed.unique else "s") + ")")
        sec.check(f"{name.upper()} observer stable", stab.stable and stab.roots_stable,
                  f"largest real part of its poles {fmt(max(complex(r).real for r in stab.roots))} rad/s; Routh "
                  f"and roots {'agree' if stab.agree else 'DISAGREE'}",
                  gate=_observer_of(d.controller) == name)
        data[name] = {**placed.to_dict(), "stability": stab.to_dict(),
                      "characteristic_polynomial": str(observers.characteristic_polynomial(name)),
                      "routh_rows": [[str(e) for e in row] for row in routh.rows]}
    sec.figure("observer_poles", observer_poles_plot(stabilities, table["bandwidth"]),
               "Estimation-error poles of the CFO and the ESO, both placed on the same pattern.")
    ctx.results["observer_stability"] = stabilities
    sec.data = data
    return sec


def sp_expr(text):
    import sympy as sp

    from ehss_design.design.observers import SYMBOLS

    return sp.sympify(text, locals=SYMBOLS)


def _observer_of(controller):
    from ehss_design.design import registry

    return registry.get(controller).observer


def gains_section(ctx) -> Section:
    """Every registered controller's gains, where they came from, and its design conditions."""
    from ehss_design.design import registry

    d = ctx.design
    sec = Section("gains", "Controller gains and where they came from")
    sec.p("Each controller's gains come from its design-file table: explicit values, or placed from a bandwidth "
          "by the rule its table documents (see the design-file reference).")
    data = {}
    for controller in registry.controllers():
        gains = d.gains(controller)
        origins = "; ".join(_origin(part, p) for part, p in gains.provenance.items()) or "explicit"
        sec.table(["gain", "value"], [[k, fmt(v, 6)] for k, v in gains.values.items()],
                  f"{controller.label} (`{controller.name}`): {origins}")
        checks = controller.checks(gains) if controller.checks is not None else {}
        for check_name, result in checks.items():
            rows = [[c.condition, fmt(c.lhs), fmt(c.rhs), fmt(c.satisfied)] for c in result.conditions]
            sec.table(["condition", "value", "bound", "holds"], rows,
                      f"{controller.label}: {check_name.replace('theorem2', 'Theorem 2')} gain conditions")
            sec.check(f"{controller.label}: {check_name.replace('theorem2', 'Theorem 2')} conditions",
                      result.satisfied, "; ".join(f"{c.condition}: {fmt(c.lhs)} vs {fmt(c.rhs)}"
                                                  for c in result.conditions))
        data[controller.name] = {"gains": gains.values, "provenance": gains.provenance,
                                 "checks": {k: v.to_dict() for k, v in checks.items()}}
    sec.data = data
    return sec


def _origin(part, p) -> str:
    method = p.get("method", "")
    if method == "explicit":
        return f"{part}: explicit in [{p.get('table', '')}]"
    bits = [f"{part}: {method}"]
    if "bandwidth" in p:
        bits.append(f"at {fmt(p['bandwidth'])} rad/s" + (f" ({p['bandwidth_from']})" if p.get("bandwidth_from") else ""))
    if "pattern" in p:
        bits.append(f"pattern {p['pattern']}")
    return " ".join(bits)


# ----------------------------------------------------------------------------- error tracking

def tracking_section(ctx) -> Section:
    """Error tracking of the CFO against the ESO: system type, steady-state errors, frequency and noise."""
    import sympy as sp

    from ehss_design.analysis.tracking import analyze_observers
    from ehss_design.presentation.plots import tracking as tplots

    d = ctx.design
    options = d.table("analysis")
    result = analyze_observers(d, sweep=True if options["bandwidth_sweep"] else None)
    ctx.results["tracking"] = result
    sec = Section("tracking", "Error tracking: CFO against ESO")
    sec.p("E = f_u - fhat_u is the error of the estimate of the lumped disturbance. Its transfer function E/F is "
          "derived from each observer's equations; the system type is the number of its zeros at s = 0 and the "
          "steady-state errors are those for f_u = t^k/k!.")
    s = sp.Symbol("s")
    rows = []
    for obs in (result.cfo, result.eso):
        rows.append([obs.observer.upper(), math_of(sp.sympify(obs.error_tf_symbolic, locals={"s": s}), variable=s),
                     str(obs.system_type), ", ".join(fmt(v, 4) for v in obs.steady_state_error),
                     fmt(obs.error_gain_at_frequency, 4), fmt(obs.phase_lag_deg_at_frequency, 4)])
    sec.table(["observer", "E/F", "type", "steady-state error, k = 0..4 [m/s^3]",
               f"|E/F| at {fmt(result.cfo.frequency, 4)} rad/s", "phase lag of the estimate [deg]"], rows,
              "System type, steady-state errors and the response at the analysis frequency")
    rows = [[o.observer.upper(), sensor, fmt(ch.peak_gain, 4), fmt(ch.peak_frequency, 4), fmt(ch.h2_norm, 4),
             fmt(ch.rms_band_limited, 4)] for o in (result.cfo, result.eso) for sensor, ch in o.noise.items()]
    sec.table(["observer", "sensor", "peak gain", "at [rad/s]", "H2 norm", "RMS, band-limited noise"], rows,
              "Measurement noise to the disturbance estimate (unit-intensity white noise per sensor)")
    sims = [c for o in (result.cfo, result.eso) for c in o.time_domain]
    if sims:
        # the simulation ends at a finite t = T: it is compared with the error expected at T, which for an
        # unbounded steady state (analytic inf, the ESO for k >= 2) is finite and growing, never with inf itself
        sec.table(["observer", "disturbance", "steady state (t -> inf)", "expected", "simulated",
                   "simulated = expected"],
                  [[c.observer.upper(), c.profile.name,
                    "inf (grows without bound)" if math.isinf(c.analytic) else fmt(c.analytic, 4),
                    fmt(c.expected_end if c.profile.order >= 0 else c.analytic, 4), fmt(c.simulated, 4),
                    fmt(c.agrees)] for c in sims],
                  "Time-domain confirmation of the steady-state errors: for f_u = t^k/k! the error at the end "
                  "of the run t = T, for the cases the amplitude over its last period")
        sec.check("Error tracking: simulation confirms the analysis", all(c.agrees for c in sims),
                  f"{sum(c.agrees for c in sims)} of {len(sims)} disturbance profiles agree")
    sec.figure("tracking_bode", tplots.tracking_bode_plot(result),
               "Bode plots of E/F (estimation error) and Fhat/F (estimate) for both observers.")
    sec.figure("error_pole_zero", tplots.error_pole_zero_plot(result),
               "Pole-zero maps of E/F: the zeros at s = 0 give the system type.")
    sec.figure("steady_state_error", tplots.steady_state_error_plot(result),
               "Steady-state estimation error against the order k of f_u = t^k/k!.")
    if result.sweep is not None:
        sec.figure("noise_vs_bandwidth", tplots.noise_vs_bandwidth_plot(result.sweep),
                   "Accuracy against noise over the observer bandwidth.")
    sec.data = result.to_dict()
    return sec


# ----------------------------------------------------------------------------- closed loop

def closed_loop_section(ctx) -> Section:
    """Linearised closed loops of every controller: stability, designed vs linearised poles, margins, sampling."""
    from ehss_design.analysis.closed_loop import analyze_all
    from ehss_design.presentation.plots import closed_loop as cplots

    from ehss_design.analysis import sampled as sampled_
    from ehss_design.analysis.envelope import operating_envelope
    from ehss_design.analysis.limits import design_limits, design_warnings, direction_warning

    d = ctx.design
    options = d.table("analysis")
    results = analyze_all(d, _controllers(ctx))
    ctx.results["closed_loop"] = results
    envelope = operating_envelope(d)
    primary = d.table("simulation")["discretization"]     # the export's check asks for the same (cached)
    envelopes = {c: sampled_.analyze_sampled(d, c, methods=(primary,)) for c, r in results.items() if r.sampling}
    ctx.results["sampled_envelope"] = envelopes
    limits = design_limits(d, results, envelope)
    ctx.results["limits"] = limits
    ctx.results["design_warnings"] = design_warnings(d, limits, envelope) + direction_warning(d)
    sec = Section("closed_loop", "Closed loop: linearised verification")
    plant = "the physical plant" if d.actuator.is_paper else f"the actuator model `{d.actuator.name}`"
    sec.p(f"Each closed loop ({plant}, the controller with its own command) is linearised at rest "
          f"under a constant load f_d0 = {fmt(options['load'])} N; its eigenvalues are set against the designed "
          "ones (the loop around the nominal jerk model), and the loop is broken at the valve input u.")
    rows = []
    for c, r in results.items():
        m = r.margins
        rows.append([_label(c), fmt(r.stable), fmt_complex(r.slowest_eigenvalue, 4),
                     fmt(m.gain_margin, 4), fmt(m.phase_margin_deg, 4), fmt(m.delay_margin_s, 4),
                     fmt(m.sensitivity_peak, 4), fmt(m.disk_phase_margin_deg, 4), fmt(r.noise_gain, 4)])
    sec.table(["controller", "stable", "slowest eigenvalue [1/s]", "gain margin", "phase margin [deg]",
               "delay margin [s]", "Ms", "disk PM [deg]", "noise to u [V/m]"], rows,
              "Stability and margins of the loop broken at the valve input u")
    for c, r in results.items():
        worst = r.worst_shift
        ld = r.lumped_disturbance
        sec.p(f"{_label(c)}: linearised loop {'stable' if r.stable else 'UNSTABLE'}; the designed eigenvalues move "
              f"by up to {fmt(100 * worst.get('relative_shift', 0.0), 3)} % (designed "
              f"{fmt_complex(worst.get('designed', 0j), 5)}, linearised {fmt_complex(worst.get('linearised', 0j), 5)}"
              f" 1/s) because f_u depends on the state: {fmt_sum([(ld.dfu_dx3, 'x3'), (ld.dfu_dx2, 'x2')])} at this "
              "operating point.")
        if r.neutral_modes:
            sec.p(f"{_label(c)}: {len(r.neutral_modes)} eigenvalue(s) at the origin belong to modes the valve command "
                  "does not reach (a line of equilibria of the actuator, such as the chamber pressure level behind a "
                  "centred valve): no controller moves them, and the stability verdict is on the other eigenvalues.")
        is_own = c == d.controller
        sec.check(f"{_label(c)} closed loop stable (linearised)", r.stable,
                  f"slowest eigenvalue {fmt_complex(r.slowest_eigenvalue, 4)} 1/s"
                  + (f", {len(r.neutral_modes)} neutral at the origin" if r.neutral_modes else ""), gate=is_own)
    own = results[d.controller]
    m = own.margins
    sec.check(f"{_label(d.controller)} phase margin >= {fmt(options['min_phase_margin_deg'])} deg",
              m.phase_margin_deg >= options["min_phase_margin_deg"], f"{fmt(m.phase_margin_deg, 4)} deg")
    sec.check(f"{_label(d.controller)} sensitivity peak Ms <= {fmt(options['max_sensitivity_peak'])}",
              m.sensitivity_peak <= options["max_sensitivity_peak"], f"Ms = {fmt(m.sensitivity_peak, 4)}")
    sec.figure("closed_loop_eigenvalues", cplots.eigenvalue_plot(results),
               "Designed against linearised closed-loop eigenvalues.")
    sec.figure("closed_loop_bode", cplots.loop_bode_plot(results),
               "Loop transfer functions L(jw) broken at the valve input u, margins marked.")
    sec.figure("closed_loop_nyquist", cplots.loop_nyquist_plot(results), "Nyquist plots of L.")
    sec.figure("closed_loop_responses", cplots.closed_loop_response_plot(results),
               "Closed-loop responses: reference to x1, and load force f_d to the tracking error.")
    # sampled data
    sampling = Section("sampled", "Sampled data")
    needed = options["sampling_period"]
    rows = []
    for c, r in results.items():
        if not r.sampling:
            rows.append([_label(c)] + ["-"] * (len(METHODS) + 1))
            continue
        rows.append([_label(c)] + [fmt(r.sampling[k].max_stable_period_s, 4) if k in r.sampling else "-"
                                   for k in METHODS]
                    + [fmt(r.sampling[r.sampling_method].max_period_for_phase_margin_s, 4)])
    sampling.table(["controller", f"longest stable Ts, {METHODS[0]} [s]"] + [f"{k} [s]" for k in METHODS[1:]] + [
                    f"longest Ts with PM >= {fmt(options['min_phase_margin_deg'])} deg ({d.table('simulation')['discretization']}) [s]"],
                   rows, "The discrete controller (the command held; the state advanced by each method) with the "
                   "plant sampled exactly")
    delay = next(iter(envelopes.values())).delay_samples if envelopes else options["computation_delay"]
    sampling.p(f"The same limits over the operating envelope ({next(iter(envelopes.values())).points if envelopes else 0} "
               "operating points: at rest under the [analysis] load with the valve opening either way and at the "
               "stroke ends, along every scenario with the plant on the reference, and at the corners of "
               f"[uncertainty]), and with a computation delay of {delay} sample(s) ([analysis] computation_delay: "
               "the command computed from a measurement reaches the valve that many samples later).")
    rows = []
    for c, e in envelopes.items():
        m = e.methods[primary]
        p = m["worst_point"]
        where = ("at rest" if p.get("kind") == "rest" else f"{p.get('scenario')}, t = {fmt(p.get('time'), 4)} s") if p \
            else "-"
        rows.append([_label(c), fmt(m["at_rest"], 4), fmt(m["envelope"], 4), fmt(m["at_rest_with_delay"], 4),
                     fmt(m["envelope_with_delay"], 4),
                     f"{where}" + (f", P_L = {fmt(p['P_L'], 4)} Pa, valve {'u > 0' if p['valve_direction'] > 0 else 'u < 0'}"
                                   if p else "")])
    sampling.table(["controller", f"at rest [s] ({primary})", "envelope [s]", f"at rest, delay {delay} [s]",
                    f"envelope, delay {delay} [s]", "worst operating point"], rows,
                   "Largest stable sampling period at rest, over the operating envelope and with the computation delay")
    if own.sampling:
        longest = own.sampling[own.sampling_method].max_period_for_phase_margin_s
        sampling.check("Sampling-rate requirement", longest is not None and longest >= needed,
                       f"{_label(d.controller)} keeps PM >= {fmt(options['min_phase_margin_deg'])} deg up to Ts = "
                       f"{fmt(longest, 4)} s; required Ts = {fmt(needed)} s")
    if d.controller in envelopes:
        limit = envelopes[d.controller].methods[primary]["envelope_with_delay"]
        sampling.check(f"{_label(d.controller)} stable over the operating envelope at Ts = {fmt(needed)} s, "
                       f"delay {delay} sample(s)", needed <= limit,
                       f"stable up to Ts = {fmt(limit, 4)} s ({primary})")
    sampling.figure("sampling", cplots.sampling_plot(results),
                    "Sampled-data check: spectral radius and phase margin against the sampling period Ts.")
    sec.data = {"options": options, **{c: r.to_dict() for c, r in results.items()}}
    sampling.data = {c: {k: {**v.to_dict(), **(envelopes[c].methods.get(k, {}) if c in envelopes else {})}
                         for k, v in (r.sampling or {}).items()} for c, r in results.items()}
    ctx.results["sampled_section"] = sampling
    return sec


def sampled_section(ctx) -> Section:
    """The sampled-data part of the closed-loop stage (built with it)."""
    return ctx.results.pop("sampled_section")


# ----------------------------------------------------------------------------- simulation

def kernel_compilation(ctx):
    """Compile the kernels :func:`simulation_section` needs while the stages before it run.

    A context manager (:func:`ehss_design.simulation.kernels.compiling`): a
    helper process compiles the missing kernels one at a time from entry; the
    exit compiles here the ones it has not started and waits for it.
    """
    from ehss_design.simulation import kernels
    from ehss_design.simulation.runs import engine_options

    options = engine_options(ctx.design)
    return kernels.compiling(_controllers(ctx), **options.kernel_variant)


def simulation_section(ctx) -> Section:
    """Every scenario of the design with every controller: tracking indices, estimation, effort, validity."""
    from ehss_design.presentation.plots.simulation import SIMULATION_PLOTS
    from ehss_design.simulation.engine import SimulationDiverged
    from ehss_design.simulation.runs import engine_options, simulate_all

    d = ctx.design
    options = engine_options(d)
    names = _controllers(ctx)
    sec = Section("simulation", "Nonlinear simulations of the design's scenarios")
    plant = "the physical plant" if d.actuator.is_paper else f"the actuator model `{d.actuator.name}`"
    sec.p(f"Every controller runs on {plant} in each scenario of design `{d.name}` (compiled "
          f"fixed-step RK4, step {fmt(options.step)} s, metrics sampled every {fmt(options.output_period)} s). "
          "E_MAE is the mean absolute error; 'std |e1|' is the index called RMSE in the paper's eq (47), the "
          "standard deviation of |e1|; RMS is the root mean square error; 'sum t|e1|' is eq (48)'s sum over the "
          "samples [m s], and ITAE the integral of t|e1| [m s^2].")
    if "ladrc" in names:
        sec.p(_ladrc_compared(d))
    data, validity_rows, diverged, own_diverged, all_valid = {}, [], [], [], True
    results = {}
    for scenario in d.scenarios:
        label = scenario.name
        result = simulate_all(d, scenario, names, options=options, on_divergence="record")
        for c, t in result.diverged.items():
            message = str(SimulationDiverged(c, t, label))
            (own_diverged if c == d.controller else diverged).append(f"{label}: {message}")
            sec.p(f"Scenario {label}: the run of {_label(c)} diverged ({message}).", style="warning")
        if not result.results:
            data[label] = result.to_dict()
            continue
        results[label] = result
        sec.p(f"Scenario `{label}`: x_d = `{scenario.x_d if scenario.trajectory is None else scenario.trajectory.kind}`"
              f", f_d = `{scenario.f_d}` N, delta = `{scenario.perturbation}`"
              + (f", {fmt(scenario.duration)} s" if scenario.duration else "") + ".")
        keys = ("mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error")
        header = ["controller", "E_MAE [m]", "std |e1| [m]", "RMS [m]", "sum t|e1| [m s]", "ITAE [m s^2]",
                  "max |e1| [m]", "max |u| [V]"]
        rows = [[_label(c)] + [fmt(r.metrics.to_dict()[k], 4) for k in keys] + [fmt(r.effort.control_peak, 4)]
                for c, r in result.results.items()]
        sec.table(header, rows, f"Scenario {label}: tracking indices")
        ref = result.table.reference
        sec.table(["index"] + [f"{_label(ref)} vs {_label(b)} [%]" for b in result.table.improvements["mae"]],
                  [[k] + [fmt(v, 5) for v in result.table.improvements[k].values()] for k in ("mae", "rmse_eq47", "rmse")],
                  f"Scenario {label}: improvement of {_label(ref)}, 100 (1 - {_label(ref)}/other)")
        est = [[_label(c), fmt(r.estimation.rms_error, 4), fmt(r.estimation.relative_rms_error, 4)]
               for c, r in result.results.items() if r.estimation is not None]
        if est:
            sec.table(["controller", "RMS estimation error [m/s^3]", "relative to RMS f_u"], est,
                      f"Scenario {label}: estimation of the lumped disturbance")
        for c, r in result.results.items():
            v = r.validity
            valid = not v["pressure_limit_reached"] and not v["saturated"] and not v["stroke_exceeded"]
            all_valid &= valid
            validity_rows.append([label, _label(c), fmt(v["max_abs_P_L_over_P_s"], 4),
                                  fmt(v["max_abs_x_p_over_half_stroke"], 4),
                                  *(Verdict(bool(v[k]), good=not v[k])       # for these, "no" is the good answer
                                    for k in ("pressure_limit_reached", "saturated", "stroke_exceeded"))])
        for kind, draw in SIMULATION_PLOTS.items():
            if kind == "estimation" and not est:
                continue
            sec.figure(f"{label}_{kind}", draw(result), f"Scenario {label}: {kind}.")
        data[label] = result.to_dict()
    ctx.results["simulation"] = results
    sec.check(f"{_label(d.controller)}: nonlinear simulations stay bounded", not own_diverged,
              "; ".join(own_diverged) if own_diverged else "every scenario's run finished", gate=bool(own_diverged))
    sec.check("The compared controllers' simulations stay bounded", not diverged,
              "; ".join(diverged) if diverged else "every run of every scenario finished")
    validity = Section("validity", "Physical validity")
    validity.p("The valve formula holds while |P_L| < P_s; the piston must stay within half the stroke of the "
               "centre; a saturated command means the valve limit was reached.")
    if validity_rows:
        validity.table(["scenario", "controller", "max |P_L|/P_s", "max |x_p|/(stroke/2)", "|P_L| reached P_s",
                        "saturated", "beyond the stroke"], validity_rows, "Physical validity of every run")
    own_rows = [r for r in validity_rows if r[1] == _label(d.controller)]
    own_valid = all(r[4] == "no" and r[6] == "no" for r in own_rows)
    validity.check(f"{_label(d.controller)}: physically valid in every scenario", own_valid,
                   "|P_L| < P_s and within the stroke in every run" if own_valid else "see the validity table")
    validity.data = {"rows": validity_rows, "all_valid": all_valid}
    ctx.results["validity_section"] = validity
    sec.data = {"options": options.to_dict(), **data}
    return sec


def _ladrc_compared(design) -> str:
    """Which LADRC the comparisons use: its order, ``b0``, bandwidths and where they come from."""
    from ehss_design.design import ladrc

    prov = design.gains("ladrc").provenance
    structure = prov["structure"]
    wo, wc = prov["observer"]["bandwidth"], prov["law"]["bandwidth"]
    rule = prov["observer"]["bandwidth_from"] != "ladrc.observer_bandwidth"
    order_rule = structure["order_from"] != "ladrc.order"
    omega_h = ladrc.hydraulic_resonance(design.nominal_model)
    order_name = {1: "first", 2: "second", 3: "third"}[structure["order"]]
    b0 = structure["b0_from"].split(" (")[0]
    return (f"The LADRC compared is {order_name} order (b0 = {b0} = {fmt(structure['b0'], 5)}"
            + (f", the order by the toolkit's rule: {structure['order_from']}" if order_rule else
               ", the design's [ladrc] order")
            + f"), with its observer at {fmt(wo, 4)} rad/s and its tracking poles at {fmt(wc, 4)} rad/s"
            + (f": the toolkit's rule, the observer at {fmt(ladrc.OBSERVER_OVER_RESONANCE)} times the hydraulic "
               f"resonance sqrt(-R1) = {fmt(omega_h, 4)} rad/s (an ESO below the resonance cannot follow it), "
               f"the tracking bandwidth a tenth of it" if rule else " (the design's [ladrc] bandwidths)") + ".")


def validity_section(ctx) -> Section:
    """The physical-validity part of the simulation stage (built with it)."""
    return ctx.results.pop("validity_section")


# ----------------------------------------------------------------------------- implementation

def implementation_section(ctx, directory=None) -> Section:
    """The design's controller exported (C and Python) at the required sampling period, and its sampled check."""
    from ehss_design.export import export_controller

    d = ctx.design
    sec = Section("implementation", "Implementation")
    table = d.table("export")
    controller = table["controller"] or d.controller
    period = d.table("analysis")["sampling_period"]
    method = table["method"]
    results = ctx.results.get("closed_loop", {})
    analysis = results.get(controller)
    outputs = {}
    for language in ("c", "python"):
        outputs[language] = export_controller(d, controller, period, method=method, language=language,
                                              precision=table["precision"], allow_unstable=True,
                                              allow_inaccurate=True)
    ctx.results["export"] = outputs
    sec.p(f"{_label(controller)} as a discrete-time controller at Ts = {fmt(period)} s ({method}): the generated C99 "
          "(header and source, only <math.h>, no dynamic memory) and a dependency-free Python class are in "
          "`implementation/` next to this report; they run exactly the discrete controller of the sampled-data "
          "check below and of the engine's sampled option.")
    c = outputs["c"]
    lines = {f"implementation/{name}": text.count("\n") for r in outputs.values() for name, text in r.sources.items()}
    sec.table(["file", "lines"], [[name, str(n)] for name, n in lines.items()], "Generated files")
    ops = c.operations
    sec.table(["per sample", "value"], [[k, str(v)] for k, v in _flat(ops)], "Operations per step")
    sec.table(["continuous pole [1/s]", "discrete pole", "exp(p Ts)"],
              [[fmt_complex(a, 6), fmt_complex(b, 6), fmt_complex(e, 6)]
               for a, b, e in zip(c.continuous_poles, c.discrete_poles, c.exact_poles)],
              f"The controller's own poles, continuous and discretised ({method})")
    if analysis is not None and analysis.sampling:
        check = analysis.sampling.get(method)
        sec.table(["method", "longest stable Ts [s]", f"longest Ts with PM >= {fmt(check.min_phase_margin_deg)} deg [s]"],
                  [[m, fmt(s.max_stable_period_s, 4), fmt(s.max_period_for_phase_margin_s, 4)]
                   for m, s in analysis.sampling.items()], "Largest sampling period per discretisation")
    tracking = _sampled_tracking(d, controller, period)
    if tracking is not None:
        sec.p(f"Does the sampled controller keep the design's tracking? Scenario `{tracking.scenario}` "
              f"({fmt(tracking.duration_s)} s), mean absolute error E_MAE with the continuous controller and with "
              f"the controller sampled at Ts = {fmt(period)} s by each discretisation (the command held over the "
              f"sample); the longest Ts is the longest multiple k h of the engine's step h = {fmt(tracking.step_s)} s "
              f"up to which the sampled E_MAE stays within {fmt(tracking.ratio_limit)} times the continuous one. "
              f"The exported method is {method}.")
        rows = [["continuous", fmt(tracking.continuous_mae, 4), "1", "-", "-"]]
        for m in tracking.sampled_mae:
            rows.append([m, fmt(tracking.sampled_mae[m], 4), fmt(tracking.ratio[m], 4), fmt(tracking.within_limit[m]),
                         fmt(tracking.max_period_s[m], 4) + (" (at least)" if tracking.limited_by_scan[m] else "")])
        sec.table(["method", f"E_MAE at Ts = {fmt(period)} s [m]", "sampled / continuous",
                   f"within {fmt(tracking.ratio_limit)}x", f"longest Ts within {fmt(tracking.ratio_limit)}x [s]"],
                  rows, f"{_label(controller)}, scenario {tracking.scenario}: sampled against continuous tracking")
        sec.check(f"Exported {_label(controller)} ({method}) keeps the continuous tracking within "
                  f"{fmt(tracking.ratio_limit)}x at Ts = {fmt(period)} s", tracking.within_limit.get(method, False),
                  f"E_MAE {fmt(tracking.sampled_mae.get(method), 4)} m against {fmt(tracking.continuous_mae, 4)} m "
                  f"continuous (scenario {tracking.scenario})"
                  + ("" if tracking.within_limit.get(method, False) else "; the files are written marked INACCURATE "
                     "in their header (`ehss-design export` refuses this method at this period)"), gate=False)
    verdict = c.stability
    if verdict.checked:
        sec.check(f"Exported {_label(controller)} stable at Ts = {fmt(period)} s ({method})", verdict.stable,
                  f"spectral radius {fmt(verdict.spectral_radius, 4)}; longest stable Ts "
                  f"{fmt(verdict.max_stable_period_s, 4)} s at rest, "
                  f"{fmt(verdict.envelope_with_delay_max_stable_period_s, 4)} s over the operating envelope with a "
                  f"computation delay of {verdict.delay_samples} sample(s)"
                  + ("" if verdict.stable else "; the files are written marked UNSTABLE in their header "
                     "(`ehss-design export` refuses this period)"), gate=False)
    if directory is not None:
        for result in outputs.values():
            for name, text in result.sources.items():
                (directory / "implementation").mkdir(parents=True, exist_ok=True)
                (directory / "implementation" / name).write_text(text, encoding="utf-8")
    sec.data = {lang: {k: v for k, v in r.to_dict().items() if k != "sources"} for lang, r in outputs.items()}
    sec.data["file_lines"] = lines
    sec.data["sampled_tracking"] = None if tracking is None else tracking.to_dict()
    return sec


def _sampled_tracking(design, controller, period):
    """:func:`~ehss_design.simulation.sampled_tracking.sampled_tracking` on case2 (else the first scenario).

    None when the period is not a multiple of the engine's step (the engine cannot sample at it).
    """
    from ehss_design.errors import InputError
    from ehss_design.simulation.sampled_tracking import sampled_tracking, tracking_scenario

    scenario = tracking_scenario(design)
    try:
        return sampled_tracking(design, controller, scenario, period)
    except InputError:
        return None


def _flat(values, prefix=""):
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flat(value, name + ".")
        else:
            yield name, value


# ----------------------------------------------------------------------------- settings

def settings_section(ctx) -> Section:
    """Modelling choices, the numerical settings of every stage, and software versions."""
    import platform

    import control
    import matplotlib
    import numba
    import numpy as np
    import scipy
    import sympy

    from ehss_design import __version__
    from ehss_design.results import jsonable

    sec = Section("settings", "Settings, modelling choices and versions")
    sec.p("Modelling choices (the same in every analysis and simulation):")
    choices = modelling_choices(ctx.design)
    sec.items(choices)
    settings = {}
    sim = ctx.results.get("simulation", {})
    if sim:
        runs = next(iter(sim.values())).results
        first = next(iter(runs.values()))
        # what every run shares (the first run's, without what is its controller's own), and which ran
        settings["simulation"] = {"controllers": ", ".join(runs),
                                  **{k: v for k, v in first.settings.items()
                                     if k not in ("plant", "nominal_plant", "scenario", "gains", "gains_provenance",
                                                  "controller")}}
    closed = ctx.results.get("closed_loop", {})
    if closed:
        first = next(iter(closed.values()))
        settings["closed loop"] = {k: v for k, v in first.settings.items()
                                   if k not in ("plant", "gains", "provenance", "controller", "label")}
    for name, values in settings.items():
        sec.table(["setting", "value"], [[k, _setting(v)] for k, v in _flat(jsonable(values))], f"Settings: {name}")
    versions = {"ehss-design": __version__, "python-control": control.__version__, "numpy": np.__version__,
                "scipy": scipy.__version__, "sympy": sympy.__version__, "matplotlib": matplotlib.__version__,
                "numba": numba.__version__, "python": platform.python_version()}
    sec.table(["package", "version"], [[k, v] for k, v in versions.items()], "Software versions")
    sec.data = {"modelling_choices": list(choices), "settings": jsonable(settings)}
    ctx.results["versions"] = versions
    return sec


def _setting(value) -> str:
    if isinstance(value, bool) or isinstance(value, (int, float)):
        return fmt(value, 6)
    if isinstance(value, list):
        return ", ".join(_setting(v) for v in value)
    return "-" if value is None else str(value)


#: The stages in the order they run: (key, title, function); the gating stages first.
STAGES = [
    ("inputs", "The design", inputs_section),
    ("plant", "Plant model", plant_section),
    ("observers", "Observers", observers_section),
    ("gains", "Controller gains", gains_section),
    ("closed_loop", "Closed loop (linearised)", closed_loop_section),
    ("sampled", "Sampled data", sampled_section),
    ("tracking", "Error tracking", tracking_section),
    ("simulation", "Nonlinear simulations", simulation_section),
    ("validity", "Physical validity", validity_section),
    ("implementation", "Implementation", implementation_section),
    ("settings", "Settings", settings_section),
]
