"""Actuator models: the registry, the two-chamber model against the paper's and against closed forms,
exact linearisations against central differences, and a valve lag's closed-loop poles derived by hand."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis.closed_loop import analyze_closed_loop
from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.model import actuators
from ehss_design.model import plant as plant_equations
from ehss_design.model.scenarios import case, from_args
from ehss_design.simulation import reference

SHORT = {"plant": {"stroke": 0.02}}   # the paper's V_t holds a 2-cm stroke in two chambers (not 20 cm)
TWO_CHAMBER = {**SHORT, "actuator": {"model": "two_chamber"}}
SINGLE_ROD = {"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.2},
              "cylinder": {"type": "single_rod", "area_ratio": 0.6, "dead_volume_1": 2e-5, "dead_volume_2": 2e-5,
                           "internal_leakage": 0.0}}
FULL = {"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.2},
        "valve": {"dynamics": "second_order", "natural_frequency": 800.0, "damping": 0.6, "spool_limit": 10.0},
        "cylinder": {"type": "single_rod", "area_ratio": 0.81, "dead_volume_1": 3e-5, "dead_volume_2": 2e-5,
                     "tank_pressure": 2e5, "external_leakage": 1e-13},
        "friction": {"coulomb": 40.0, "stribeck": 20.0, "stribeck_velocity": 0.005, "smoothing_velocity": 2e-3},
        "load": {"stiffness": 2e5, "inclination_deg": 30.0}, "sensors": {"acceleration": "pressures"}}


def design(tables):
    return Design.from_dict(tables)


def test_the_paper_design_is_verified_on_the_papers_lumped_model():
    paper = Design.paper()
    actuator = paper.actuator
    assert actuator.is_paper and actuator.model is actuators.get("paper")
    assert "actuator" not in paper.to_dict()            # nothing added to the paper's design file
    p = paper.plant
    x, u, f_d, delta = (0.01, 0.02, 3e5), 0.7, 250.0, 0.05
    expected = plant_equations.plant_derivatives(*x, u, f_d, delta, p.m, p.A, p.B, p.beta_e, p.V_t, p.C_t, p.k_t,
                                                 p.P_s, actuator.parameters.R1)
    assert actuator.derivatives(x, u, f_d, delta) == expected


def test_every_built_in_model_is_registered_with_states_and_units():
    assert set(actuators.names()) >= {"paper", "two_chamber", "two_chamber_first_order_valve",
                                      "two_chamber_second_order_valve"}
    model = actuators.get("two_chamber_second_order_valve")
    assert model.state_names == ("x_p", "v", "P1", "P2", "x_v", "w_v")
    assert all(s.unit for s in model.states) and all(q.unit is not None for q in model.parameters)


def test_a_chamber_that_cannot_hold_the_stroke_is_refused_naming_volume_and_stroke():
    with pytest.raises(InputError) as info:
        design({"actuator": {"model": "two_chamber"}})          # V_t/2 < A stroke/2 at the paper's 0.2 m
    message = str(info.value)
    assert "plant.V_t" in message and "chamber 1 volume" in message and "stroke 0.2 m" in message
    with pytest.raises(InputError, match="cylinder.dead_volume_2.*stroke 0.2 m"):
        design({**SINGLE_ROD, "cylinder": {**SINGLE_ROD["cylinder"], "dead_volume_2": -1e-6}})


@pytest.mark.parametrize("tables, field", [
    ({"valve": {"dynamics": "first_order", "time_constant": 0.01}}, "[valve]"),
    ({**TWO_CHAMBER, "valve": {"dynamics": "first_order"}}, "valve.time_constant"),
    ({**TWO_CHAMBER, "valve": {"dynamics": "second_order"}}, "valve.natural_frequency"),
    ({**TWO_CHAMBER, "valve": {"time_constant": 0.01}}, "valve.time_constant"),
    ({**TWO_CHAMBER, "cylinder": {"area_ratio": 0.5}}, "cylinder.area_ratio"),
    ({**TWO_CHAMBER, "actuator": {"model": "nope"}}, "actuator.model"),
    ({**TWO_CHAMBER, "sensors": {"acceleration": "guessed"}}, "sensors.acceleration"),
])
def test_bad_actuator_tables_are_one_line_errors_naming_the_field(tables, field):
    with pytest.raises(InputError) as info:
        design(tables)
    assert field in str(info.value) and "\n" not in str(info.value)


def test_the_orifice_coefficient_reduces_to_eq_3_at_mid_stroke():
    d = design(TWO_CHAMBER)
    a, p = d.actuator, d.actuator.parameters
    assert p.k_o == pytest.approx(math.sqrt(2.0) * d.plant.k_t)
    for P_L, u in ((2e6, 0.8), (-3e6, 1.3), (4e6, -0.6)):
        x = (0.0, 0.0, (d.plant.P_s + P_L) / 2, (d.plant.P_s - P_L) / 2)      # P1 + P2 = P_s
        dx = a.derivatives(x, u)
        Q1 = p.V1_0 / p.beta_e * dx[2] + p.C_i * P_L
        assert Q1 == pytest.approx(plant_equations.valve_flow(u, P_L, d.plant.k_t, d.plant.P_s), rel=1e-12)


def _short(scenario_number):
    """Case 1 or 2 (load, perturbation) with the reference scaled to a short stroke (0.1 mm)."""
    c = case(scenario_number)
    amplitude = {1: "0.0001*(1 - exp(-50*t))", 2: "0.0001*sin(pi*t)"}[scenario_number]
    return from_args(x_d=amplitude, base=c)


@pytest.mark.slow
@pytest.mark.parametrize("number", [1, 2])
def test_two_chamber_symmetric_mid_stroke_static_valve_reproduces_the_papers_model(number):
    """Symmetric, matched orifices, static valve: eq (2)-(3) exactly at x_p = 0; off centre the chamber
    volumes V0 +- A x_p change dP_L only at second order, ``(A x_p / V0)^2`` (the first-order terms of
    the two chambers cancel), here (9.0e-4 * 1e-4 / 1.2e-5)^2 = 5.7e-5 at the 0.1-mm stroke."""
    paper, two = design(SHORT), design(TWO_CHAMBER)
    scenario = _short(number)
    times = np.linspace(0.0, 2.0, 2001)
    gains = paper.gains("cfo")
    lumped = reference.reference_solution(scenario, "cfo", gains, times, paper.plant)
    chambers = reference.reference_solution(scenario, "cfo", gains, times, paper.plant, actuator=two.actuator)
    p = two.actuator.parameters
    x_lumped, x_two = lumped.y[0], chambers.y[0]
    load_pressure = chambers.y[2] - chambers.y[3]
    bound = (p.A1 * np.max(np.abs(x_two)) / p.V1_0) ** 2
    assert bound < 1e-4
    scale = np.max(np.abs(x_lumped))
    assert np.max(np.abs(x_two - x_lumped)) <= 10 * bound * scale
    assert np.max(np.abs(load_pressure - lumped.y[2])) <= 10 * bound * np.max(np.abs(lumped.y[2]))
    e_lumped, e_two = x_lumped - scenario.signals(times)[0], x_two - scenario.signals(times)[0]
    assert np.mean(np.abs(e_two)) == pytest.approx(np.mean(np.abs(e_lumped)), rel=20 * bound)
    assert np.max(np.abs(e_two)) == pytest.approx(np.max(np.abs(e_lumped)), rel=20 * bound)
    # and the two pressures keep P1 + P2 = P_s to the same order
    assert np.max(np.abs(chambers.y[2] + chambers.y[3] - p.P_s)) <= 10 * math.sqrt(bound) * p.P_s


def _steady_velocity(p, u):
    """Closed form of steady motion under a constant opening ``u``: both orifice equations and the force balance.

    Extension (u > 0): ``A1 v = k u sqrt(P_s - P1)``, ``A2 v = k u sqrt(P2 - P_t)``; retraction (u < 0):
    ``A1 v = k u sqrt(P1 - P_t)``, ``A2 v = k u sqrt(P_s - P2)``; and ``A1 P1 - A2 P2 = B v`` (no leakage,
    no other load). Eliminating P1 and P2 leaves ``c v^2 + B v - F = 0`` (extension) or
    ``c v^2 - B v + F' = 0`` (retraction), ``c = (A1^3 + A2^3)/(k u)^2``.
    """
    c = (p.A1 ** 3 + p.A2 ** 3) / (p.k_o * u) ** 2
    if u > 0:
        F = p.A1 * p.P_s - p.A2 * p.P_t
        v = (-p.B + math.sqrt(p.B ** 2 + 4 * c * F)) / (2 * c)
        P1 = p.P_s - (p.A1 * v / (p.k_o * u)) ** 2
        P2 = p.P_t + (p.A2 * v / (p.k_o * u)) ** 2
    else:
        F = p.A2 * p.P_s - p.A1 * p.P_t          # c v^2 - B v - F = 0 with v < 0
        v = (p.B - math.sqrt(p.B ** 2 + 4 * c * F)) / (2 * c)
        P1 = p.P_t + (p.A1 * v / (p.k_o * u)) ** 2
        P2 = p.P_s - (p.A2 * v / (p.k_o * u)) ** 2
    return v, P1, P2


@pytest.mark.parametrize("u", [1.5, -1.5, 0.4, -0.4])
def test_single_rod_steady_velocity_and_pressures_match_the_closed_form(u):
    from scipy.integrate import solve_ivp

    d = design({**SINGLE_ROD, "cylinder": {**SINGLE_ROD["cylinder"], "tank_pressure": 3e5}})
    a, p = d.actuator, d.actuator.parameters
    v, P1, P2 = _steady_velocity(p, u)
    assert (v > 0) == (u > 0)
    rhs, x0 = reference.open_loop_rhs(a, lambda t: u)
    # the transient decays with the orifices' pressure gain, slower at small openings: 0.6 s / |u| V
    solution = solve_ivp(rhs, (0.0, 0.6 / abs(u)), x0, method="LSODA", rtol=1e-10, atol=[1e-12, 1e-12, 1e-3, 1e-3])
    x_end = solution.y[:, -1]
    assert abs(x_end[0]) < 0.1                     # still inside the stroke
    assert x_end[1] == pytest.approx(v, rel=1e-6)
    assert x_end[2] == pytest.approx(P1, rel=1e-6, abs=1.0)
    assert x_end[3] == pytest.approx(P2, rel=1e-6, abs=1.0)


def _central_jacobian(f, x0, steps):
    columns = []
    for j, h in enumerate(steps):
        e = np.zeros_like(x0)
        e[j] = h
        columns.append((np.asarray(f(x0 + e)) - np.asarray(f(x0 - e))) / (2 * h))
    return np.array(columns).T


@pytest.mark.parametrize("tables", [{}, TWO_CHAMBER, SINGLE_ROD, FULL,
                                    {**TWO_CHAMBER, "valve": {"dynamics": "first_order", "time_constant": 0.005}}],
                         ids=["paper", "two_chamber", "single_rod", "second_order_valve_friction_loads",
                              "first_order_valve"])
def test_linearisation_agrees_with_central_differences_of_the_reference(tables):
    a = design(tables).actuator
    n = len(a.model.states)
    typical = {"x_p": 1e-3, "v": 1e-2, "P_L": 1e5, "P1": 1e5, "P2": 1e5, "x_v": 1e-2, "w_v": 1.0}
    scale = np.array([typical[s] for s in a.model.state_names])
    x0 = np.array(a.initial_state(300.0), dtype=float)
    x0 = x0 + scale * np.linspace(0.5, 1.5, n) * np.array([3, 2, 1, -1, 1, -2][:n])   # a generic point, v != 0
    u0, f0 = 0.3, 300.0
    exact = actuators.linearize(a, x0, u0, f0)
    A = _central_jacobian(lambda x: a.derivatives(x, u0, f0), x0, 1e-5 * scale)
    B = _central_jacobian(lambda w: a.derivatives(x0, w[0], w[1]), np.array([u0, f0]), [1e-6, 1e-3])
    C = _central_jacobian(lambda x: a.outputs(x, f0), x0, 1e-5 * scale)
    # compare in scaled coordinates (states span 1e-3 m to 1e5 Pa)
    for exact_m, numeric, cols in ((exact.A, A, scale), (exact.C, C, scale)):
        rows = scale if exact_m is exact.A else np.array([1e-3, 1e-2, 1.0, 1e5, 1.0])
        e = exact_m * cols[None, :] / rows[:, None]
        m = numeric * cols[None, :] / rows[:, None]
        assert_allclose(e, m, rtol=1e-6, atol=1e-7 * np.abs(e).max())
    assert_allclose(exact.B, B, rtol=1e-6, atol=1e-8 * np.abs(exact.B).max())


def test_the_acceleration_rate_is_the_derivative_of_the_acceleration():
    a = design(FULL).actuator
    x = np.array(a.initial_state(100.0)) + np.array([2e-3, 0.03, 1e5, -2e5, 0.4, 3.0])
    u, f_d, df_d, h = 0.5, 100.0, 40.0, 1e-7
    dx = np.array(a.derivatives(x, u, f_d))
    numeric = (a.outputs(x + h * dx, f_d + h * df_d)[2] - a.outputs(x - h * dx, f_d - h * df_d)[2]) / (2 * h)
    exact = a.model.acceleration_rate(tuple(x), tuple(dx), f_d, df_d, a.parameters)
    assert exact == pytest.approx(numeric, rel=1e-6)


def test_pressure_sensors_reconstruct_the_acceleration_without_the_unknown_load():
    a = design(FULL).actuator
    x = a.initial_state(500.0)
    out = a.outputs(x, 500.0)
    assert out[4] - out[2] == pytest.approx(500.0 / a.parameters.m, rel=1e-12)   # m x3 = ... - f_d
    assert a.measured_acceleration(x, 500.0) == out[4]


def _lumped_loop_with_valve_lag(d, tau):
    """The closed loop's state matrix derived by hand: the paper's plant (eqs 1-3) linearised at rest,
    a first-order valve ``tau dx_v/dt = u - x_v`` before it, and the CFO-BSMC's exact linear part."""
    p = d.plant
    Kq = p.k_t * math.sqrt(p.P_s)                      # dQ_L/du at P_L = 0 (eq 3)
    c = 4 * p.beta_e / p.V_t
    # plant states x_p, v, P_L, x_v
    Ap = np.array([[0, 1, 0, 0], [0, -p.B / p.m, p.A / p.m, 0], [0, -c * p.A, -c * p.C_t, c * Kq],
                   [0, 0, 0, -1 / tau]])
    Bp = np.array([0, 0, 0, 1 / tau])
    Cy = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, -p.B / p.m, p.A / p.m, 0]])   # x1, x2, x3 (eq 1)
    lin = registry.linear_part("cfo", d.gains("cfo"), d.nominal_model)
    Cu, Du = lin.C[0], lin.D[0, :3]                  # u = Cu z + Du y (references zero)
    Bzy, Bzu = lin.B[:, :3], lin.B[:, -1]
    top = np.hstack([Ap + np.outer(Bp, Du @ Cy), np.outer(Bp, Cu)])
    bottom = np.hstack([Bzy @ Cy + np.outer(Bzu, Du @ Cy), lin.A + np.outer(Bzu, Cu)])
    return np.vstack([top, bottom])


def test_a_first_order_valve_lag_moves_the_cfo_bsmc_poles_as_derived_by_hand():
    tau = 0.005   # the 1.9-t test actuator's 5-ms valve of the issue
    d = design({**TWO_CHAMBER, "valve": {"dynamics": "first_order", "time_constant": tau}})
    analysis = analyze_closed_loop(d, "cfo", sampling=False)
    linearised = np.array(analysis.eigenvalues)
    # the two-chamber loop has one more state: the pressure level P1 + P2, neutral at rest (eigenvalue ~0)
    level = np.argmin(np.abs(linearised))
    assert abs(linearised[level]) < 1e-2
    linearised = np.delete(linearised, level)
    derived = np.linalg.eigvals(_lumped_loop_with_valve_lag(d, tau))
    for z in derived:
        assert np.min(np.abs(linearised - z)) <= 1e-6 * max(abs(z), 1.0)
    assert len(linearised) == len(derived)
    # and the lag matters: without it the same derivation (tau -> 0) gives the designed, stable loop
    fast = np.linalg.eigvals(_lumped_loop_with_valve_lag(d, 1e-7))
    assert max(z.real for z in fast if abs(z) < 1e6) < 0
    assert max(z.real for z in derived) > 0 and not analysis.stable


def test_a_user_registered_plant_model_is_verified_like_a_built_in_one():
    def derivatives(x, u, f_d, delta, p):
        return x[1], (p.gain * u - p.damping * x[1] - f_d) / p.m

    def outputs(x, f_d, p):
        return x[0], x[1], 0.0, 0.0, 0.0

    model = actuators.PlantModel(
        name="test_velocity_source", label="test", description="a force source on a mass",
        states=(actuators.State("x_p", "m", "position"), actuators.State("v", "m/s", "velocity")),
        parameters=(actuators.Parameter("m", "kg", "mass", 1e-6, 1e6),
                    actuators.Parameter("gain", "N/V", "force per volt", 0.0, 1e9),
                    actuators.Parameter("damping", "N s/m", "damping", 0.0, 1e9)),
        derivatives=derivatives, outputs=outputs, acceleration_rate=lambda x, dx, f, df, p: dx[1],
        initial_state=lambda f_d, p: (0.0, 0.0))
    actuators.register(model)
    try:
        d = design({"actuator": {"model": "test_velocity_source", "parameters": {"m": 2.0, "gain": 10.0,
                                                                                 "damping": 4.0}}})
        assert d.actuator.derivatives((0.0, 1.0), 2.0) == (1.0, 8.0)
        lin = actuators.linearize(d.actuator, (0.0, 1.0), 2.0)
        assert_allclose(lin.A, [[0, 1], [0, -2.0]])
        with pytest.raises(InputError, match="actuator.parameters.gain"):
            design({"actuator": {"model": "test_velocity_source", "parameters": {"m": 2.0, "damping": 4.0}}})
        with pytest.raises(InputError, match="already registered"):
            actuators.register(model)
    finally:
        actuators.unregister("test_velocity_source")


def test_the_committed_models_reference_is_the_generated_one():
    from pathlib import Path

    assert set(actuators.names()) == {"paper", "two_chamber", "two_chamber_first_order_valve",
                                      "two_chamber_second_order_valve"}   # no test model registered now
    committed = (Path(__file__).resolve().parents[1] / "docs" / "actuator-models.md").read_text(encoding="utf-8")
    assert committed == actuators.models_reference(), (
        "docs/actuator-models.md is stale: regenerate it with `ehss-design schema --models -o docs/actuator-models.md`")
