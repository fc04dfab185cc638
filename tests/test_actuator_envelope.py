"""The operating envelope, its limits and its warnings on an actuator model (not the paper's lumped model).

Each check is against a derivation made here: the quasi-static operating point of a symmetric
cylinder in closed form, the hydraulic natural frequency of two chambers from their volumes, the
closed loops at every point composed directly from the model's own linearisation, and the
paper's envelope for the two-chamber model that reduces to it.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from ehss_design.analysis import envelope as envelope_
from ehss_design.analysis.limits import design_limits, scenario_warnings
from ehss_design.analysis.sampled import analyze_sampled
from ehss_design.design import Design, registry
from ehss_design.model import actuators

SHORT = {"plant": {"stroke": 0.02}}       # the paper's V_t holds a 2-cm stroke in two chambers
SYMMETRIC = {**SHORT, "actuator": {"model": "two_chamber"}}
SINGLE_ROD = {"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.2},
              "valve": {"dynamics": "first_order", "time_constant": 2e-3},
              "cylinder": {"type": "single_rod", "area_ratio": 0.6, "dead_volume_1": 2e-5, "dead_volume_2": 3e-5},
              "load": {"stiffness": 5e4}, "sensors": {"acceleration": "pressures"}}


@pytest.fixture(scope="module")
def single_rod():
    return Design.from_dict(SINGLE_ROD)


def test_quasi_static_point_of_a_symmetric_cylinder_matches_the_orifice_equation_in_closed_form():
    d = Design.from_dict(SYMMETRIC)
    act, p = d.actuator, d.plant
    scales = envelope_._actuator_scales(act, p)
    x_p, v, a, f_d = 0.003, 0.02, 0.5, 800.0
    x, u = envelope_.quasi_static_state(act, x_p, v, a, f_d, 0.0, act.initial_state(0.0), scales)
    q = act.parameters
    # force balance: A (P1 - P2) = m a + B v + f_d; steady flows with P1 + P2 = P_s (matched edges):
    P_L = (p.m * a + p.B * v + f_d) / p.A
    assert x[2] - x[3] == pytest.approx(P_L, rel=1e-9)
    assert x[2] + x[3] == pytest.approx(q.P_s + q.P_t, rel=1e-9)
    # chamber 1 takes A v plus what leaks across the piston: k_o u sqrt(P_s - P1) = A v + C_i (P1 - P2)
    expected_u = (p.A * v + q.C_i * P_L) / (actuators.orifice_coefficient(p.k_t) * math.sqrt(q.P_s - x[2]))
    assert u == pytest.approx(expected_u, rel=1e-9)
    # ... which is eq (3)'s valve with its own leakage term: k_t u sqrt(P_s - P_L) = A v + C_t P_L
    assert u == pytest.approx((p.A * v + p.C_t * P_L) / (p.k_t * math.sqrt(p.P_s - P_L)), rel=1e-6)


def test_natural_frequency_of_two_chambers_from_their_volumes(single_rod):
    # without leakage and spring the pair is exactly m s^2 + B s + beta (A1^2/V1 + A2^2/V2) = 0
    tight = Design.from_dict({**SINGLE_ROD, "cylinder": {**SINGLE_ROD["cylinder"], "internal_leakage": 0.0},
                              "load": {"stiffness": 0.0}})
    limits = design_limits(tight)
    q = tight.actuator.parameters
    points = [(0.0, limits.natural_frequency_rad_s, limits.damping_ratio)]
    points += list(zip(limits.stroke_ends["x_p"], limits.stroke_ends["natural_frequency_rad_s"],
                       limits.stroke_ends["damping_ratio"]))
    for x_p, omega, zeta in points:
        V1 = q.V1_0 + q.A1 * x_p                  # V_i0: the chambers' volumes at mid-stroke
        V2 = q.V2_0 - q.A2 * x_p
        stiffness = q.beta_e * (q.A1 ** 2 / V1 + q.A2 ** 2 / V2)
        assert omega == pytest.approx(math.sqrt(stiffness / q.m), rel=1e-9)
        assert zeta == pytest.approx(q.B / (2 * math.sqrt(stiffness * q.m)), rel=1e-9)
    assert limits.stroke_ends["natural_frequency_rad_s"][0] > limits.natural_frequency_rad_s  # a short column
    assert design_limits(single_rod).valve_bandwidth_rad_s == pytest.approx(1.0 / 2e-3)
    assert design_limits(Design.paper()).valve_bandwidth_rad_s is None        # eq (3)'s ideal valve


def _direct_closed_loop(design, controller, point):
    """The loop at one envelope point composed here from the model's linearisation (no reduction)."""
    act = design.actuator
    x = np.array(list(point["state"].values()))
    lin = actuators.linearize(act, x, point["u"], point["f_d"])
    A, b = np.asarray(lin.A, float), np.asarray(lin.B, float)[:, 0]
    C = np.asarray(lin.C, float)[[0, 1, 4 if act.acceleration_from_pressures else 2]]
    return closed_loop_matrix(A, b[:, None], C, controller_blocks(design, controller))


def controller_blocks(design, controller):
    """``(Ak, Bk, Ck, Dk)``: the controller's linear part with its own command fed back, from y to u."""
    k = registry.linear_part(controller, design.gains(controller), design.nominal_model)
    ny = len(registry.MEASUREMENTS)
    return (k.A + k.B[:, -1:] @ k.C[:1], k.B[:, :ny] + k.B[:, -1:] @ k.D[:1, :ny], k.C[:1], k.D[:1, :ny])


def closed_loop_matrix(A, b, C, blocks):
    """The state matrix of plant ``(A, b, C)`` (command in, measurements out) closed by the controller ``blocks``."""
    Ak, Bk, Ck, Dk = blocks
    return np.block([[A + b @ Dk @ C, b @ Ck], [Bk @ C, Ak]])


@pytest.mark.parametrize("controller", ["cfo", "pid"])
def test_every_envelope_loop_has_the_eigenvalues_of_the_loop_composed_directly(single_rod, controller):
    env = envelope_.operating_envelope(single_rod)
    assert env.actuator == single_rod.actuator.name and env.A.shape[1] == 5      # x_p, v, P1, P2, spool
    kinds = {p["kind"] for p in env.points}
    assert kinds == {"rest", "scenario"} and {p["valve_direction"] for p in env.points} == {1, -1}
    loops = envelope_.EnvelopeLoops(single_rod, controller, env)
    abscissa = loops.spectral_abscissa()
    for i, point in enumerate(env.points):
        direct = np.linalg.eigvals(_direct_closed_loop(single_rod, controller, point)).real.max()
        assert abscissa[i] == pytest.approx(direct, rel=1e-6, abs=1e-6 * max(1.0, abs(direct)))


def test_symmetric_two_chamber_envelope_at_rest_is_the_papers():
    paper = Design.from_dict(SHORT)
    chambers = Design.from_dict(SYMMETRIC)
    lumped = analyze_sampled(paper, "cfo", methods=("zoh",)).methods["zoh"]
    two = analyze_sampled(chambers, "cfo", methods=("zoh",)).methods["zoh"]
    # at rest at mid-stroke the two-chamber loop is the lumped one (the pressure level is out of the loop)
    assert two["at_rest"] == pytest.approx(lumped["at_rest"], rel=1e-2)
    assert two["at_rest_with_delay"] == pytest.approx(lumped["at_rest_with_delay"], rel=1e-2)
    assert two["envelope"] <= two["at_rest"] * (1 + 1e-9)


def test_force_capacity_of_a_single_rod_cylinder_is_per_direction(single_rod):
    q = single_rod.actuator.parameters

    def capacity_warnings(f_d):
        d = Design.from_dict({**SINGLE_ROD, "scenario": {"hold": {"x_d": "0", "f_d": repr(f_d)}}})
        return [w for w in scenario_warnings(d) if w.code == "scenario_beyond_force_capacity"]

    # f_d opposes extension: a positive load is held by chamber 1 (P_s A1), a negative one by the rod side
    # (P_s A2 = 0.6 P_s A1); half the piston side's capacity pulling is 83 % of the rod side's
    assert not capacity_warnings(0.5 * q.P_s * q.A1)
    [pull] = capacity_warnings(-0.5 * q.P_s * q.A1)
    assert pull.details["force_capacity_N"] == pytest.approx(q.P_s * q.A2)
    assert pull.details["fraction"] == pytest.approx(0.5 * q.A1 / q.A2)


def test_paper_design_envelope_is_unchanged_by_the_actuator_path():
    from ehss_design.analysis.limits import hydraulic_resonance

    paper = Design.paper()
    env = envelope_.operating_envelope(paper)
    assert env.actuator == "paper" and env.A.shape[1:] == (3, 3)
    # the lumped model's constant volume V_t, eqs (1)-(2) at rest: omega_h^2 = 4 beta_e (A^2 + C_t B)/(V_t m)
    # at mid-stroke and at both ends alike
    p = paper.plant
    omega = math.sqrt(4 * p.beta_e * (p.A ** 2 + p.C_t * p.B) / (p.V_t * p.m))
    for A in [env.resonance["mid"], *env.resonance["ends"]]:
        assert hydraulic_resonance(A)[0] == pytest.approx(omega, rel=1e-7)


@pytest.mark.slow
def test_the_actuator_example_report_is_computed_on_its_actuator(tmp_path):
    import json

    from ehss_design.cli import main

    path = "examples/servo_actuator.toml"
    design = Design.load(path)
    assert not design.actuator.is_paper and design.actuator.parameters.A2 < design.actuator.parameters.A1
    assert main(["report", "--design", path, "-o", str(tmp_path / "r"), "--quiet"]) == 0   # requirements met
    sections = json.loads((tmp_path / "r" / "results.json").read_text(encoding="utf-8"))["sections"]
    limits = design_limits(design)
    summary = sections["summary"]["limits"]
    assert summary["natural_frequency_rad_s"] == pytest.approx(limits.natural_frequency_rad_s, rel=1e-9)
    assert summary["valve_bandwidth_rad_s"] == pytest.approx(2 * math.pi * 200.0)
    own = sections["closed_loop"][design.controller]
    assert own["settings"]["actuator"]["model"] == "two_chamber_second_order_valve"
    sampled = analyze_sampled(design, design.controller, methods=(design.table("simulation")["discretization"],))
    method = design.table("simulation")["discretization"]
    assert sections["sampled"][design.controller][method]["envelope_with_delay"] == pytest.approx(
        sampled.methods[method]["envelope_with_delay"], rel=1e-9)
    # the CFO-BSMC the example's header describes: stable at rest at mid-stroke, not at the stroke ends
    loops = envelope_.EnvelopeLoops(design, "cfo")
    abscissa = loops.spectral_abscissa()
    env = loops.envelope
    assert abscissa[env.rest].max() < 0
    ends = [i for i, p in enumerate(env.points) if p["kind"] == "rest" and p["x_p"] != 0 and not p["uncertainty"]]
    assert max(abscissa[ends]) > 0


@pytest.mark.parametrize("time_constant, warned", [(5e-3, True), (1e-5, False)])
def test_a_real_valve_below_the_crossover_is_warned_about(time_constant, warned):
    from ehss_design.analysis.limits import design_warnings

    d = Design.from_dict({**SINGLE_ROD, "valve": {"dynamics": "first_order", "time_constant": time_constant}})
    limits = design_limits(d)
    assert limits.valve_bandwidth_rad_s == pytest.approx(1.0 / time_constant)
    crossovers = {c: v["crossover_rad_s"] for c, v in limits.controllers.items()}
    above = {c for c, w in crossovers.items() if w is not None and math.isfinite(w) and w > 1.0 / time_constant}
    assert bool(above) == warned          # the case is what it claims: a valve slower than some loop, or not
    found = [w for w in design_warnings(d, limits) if w.code == "crossover_above_valve_bandwidth"]
    assert bool(found) == warned
    if warned:
        assert set(found[0].details["crossover_rad_s"]) == above


def test_sized_scenarios_keep_a_single_rod_cylinder_with_a_spring_inside_each_directions_capacity():
    from ehss_design.analysis.limits import THRESHOLDS

    d = Design.load("examples/servo_actuator.toml")
    q = d.actuator.parameters
    fraction = THRESHOLDS["scenario_beyond_force_capacity"]["ratio"]
    for scenario in d.scenarios:
        t = np.linspace(0.0, scenario.duration, 4001)
        x, v, a, _, _, f_d, _, _ = scenario.signals(t)
        force = q.m * a + q.B * v + f_d + q.k_s * x            # what the cylinder must push (+) or pull (-)
        assert force.max() <= fraction * q.P_s * q.A1 * (1 + 1e-9)
        assert -force.min() <= fraction * q.P_s * q.A2 * (1 + 1e-9)
    assert not [w for w in scenario_warnings(d) if w.code == "scenario_beyond_force_capacity"]


#: A single-rod cylinder without leakage, friction or tank pressure: the orifice equations in closed form.
TIGHT_SINGLE_ROD = {"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.2},
                    "cylinder": {"type": "single_rod", "area_ratio": 0.5, "dead_volume_1": 2e-5, "dead_volume_2": 3e-5,
                                 "internal_leakage": 0.0, "tank_pressure": 0.0}}


@pytest.mark.parametrize("side", [0.99, 1.01])
def test_extending_pull_beyond_alpha_squared_P_s_A2_cavitates_the_piston_chamber(side):
    """Extending with a symmetric valve: (P_s - P1)/P2 = (A1/A2)^2 from the two orifices, and A1 P1 - A2 P2 = F,
    so P1 >= 0 only for F >= -alpha^2 P_s A2: a quasi-static state just inside that pull, none just beyond."""
    d = Design.from_dict(TIGHT_SINGLE_ROD)
    act = d.actuator
    q = act.parameters
    alpha = q.A2 / q.A1
    pull = side * alpha ** 2 * q.P_s * q.A2
    v = 0.05
    f_d = -pull - q.B * v                    # the load that leaves -pull for the cylinder to give at constant v
    scales = envelope_._actuator_scales(act, d.plant)
    found = envelope_.quasi_static_state(act, 0.0, v, 0.0, f_d, 0.0, act.initial_state(0.0), scales)
    if side < 1:
        x, _ = found
        P2 = (q.A1 * q.P_s + pull) / (q.A1 / alpha ** 2 + q.A2)
        assert x[3] == pytest.approx(P2, rel=1e-6) and x[2] == pytest.approx(q.P_s - P2 / alpha ** 2, rel=1e-4)
    else:
        assert found is None
        found, cause = envelope_._quasi_static_retry(act, (0.0, v, 0.0, f_d, 0.0), act.initial_state(0.0), scales)
        assert found is None and cause == "capacity"


@pytest.mark.parametrize("leakage, warned", [(None, True), (0.0, False)])
def test_leakage_reverses_valve(leakage, warned):
    """The servo example's sine: at a sample where its cross-piston leakage takes more than one chamber's
    displacement flow no steady opening exists (warned; scipy finds none either, but one without leakage);
    without leakage, no such sample."""
    import tomllib

    tables = tomllib.loads(Path("examples/servo_actuator.toml").read_text())
    if leakage is not None:
        tables.setdefault("cylinder", {})["internal_leakage"] = leakage
    d = Design.from_dict(tables)
    env = envelope_.operating_envelope(d)
    leaking = [b for b in env.infeasible if b["cause"] == "leakage"]
    found = [w for w in scenario_warnings(d) if w.code == "leakage_reverses_valve"]
    assert bool(leaking) == warned and bool(found) == warned
    if warned:
        assert found[0].details["samples"] == len([b for b in leaking if not b["uncertainty"]])
        act = d.actuator
        tight = actuators.Actuator(act.model, act.parameters._replace(C_i=0.0, C_e=0.0), act.sensors)
        for b in [b for b in leaking if not b["uncertainty"]][:2]:
            [sine] = [s for s in d.scenarios if s.name == b["scenario"]]
            motion = [float(z[0]) for z in sine.signals(np.array([b["time"]]))]
            assert _steady_residual(act, motion) > 1e-6           # no steady state from any start ...
            assert _steady_residual(tight, motion) < 1e-12        # ... but one without leakage


def _steady_residual(act, motion):
    """Smallest residual of the steady two-chamber equations (P1, P2 and the opening u, a second-order valve at
    rest at u) for the motion ``x, v, a, ..., f_d, ..., delta``: scipy least squares from a grid of starts,
    flows scaled by the piston's displacement flow."""
    import scipy.optimize

    x, v, a, _, _, f_d, _, delta = motion
    q = act.parameters

    def residual(z):
        P1, P2, u = z
        state = (x, v, P1, P2, u, 0.0)
        rates = act.derivatives(state, u, f_d, delta)
        V1, V2 = q.V1_0 + q.A1 * x, q.V2_0 - q.A2 * x
        flow = q.A1 * abs(v)
        return [rates[2] * V1 / q.beta_e / flow, rates[3] * V2 / q.beta_e / flow,
                (act.outputs(state, f_d)[2] - a) / (abs(a) + 1.0)]

    best = math.inf
    for P1 in np.linspace(0.1, 0.9, 5) * q.P_s:
        for P2 in np.linspace(0.1, 0.9, 5) * q.P_s:
            for u in (-0.1, -0.01, 0.01, 0.1):
                sol = scipy.optimize.least_squares(residual, [P1, P2, u], x_scale=[1e6, 1e6, 0.01],
                                                   bounds=([q.P_t, q.P_t, -q.spool_limit], [q.P_s, q.P_s, q.spool_limit]))
                best = min(best, 2 * sol.cost)
    return best
