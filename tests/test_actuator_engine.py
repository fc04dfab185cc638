"""The engine on actuator models: the compiled kernel against the tight-tolerance scipy reference of the
same definition, sensors, and the simulations of a design run on its actuator."""

import math

import numpy as np
import pytest

from ehss_design.design import Design
from ehss_design.errors import InputError
from ehss_design.model.scenarios import case, from_args
from ehss_design.simulation import engine, reference
from ehss_design.simulation.runs import simulate

SCENARIO = from_args(x_d="0.002*sin(pi*t)", base=case(2))   # Case 2's load and perturbation, a 2-mm sine
SHORT = {"plant": {"stroke": 0.02}}
MODELS = {
    "two_chamber": {"actuator": {"model": "two_chamber"}, **SHORT},
    "first_order_valve_single_rod": {
        "actuator": {"model": "two_chamber"}, **SHORT, "valve": {"dynamics": "first_order", "time_constant": 2e-4},
        "cylinder": {"type": "single_rod", "area_ratio": 0.7}},
    "second_order_valve_friction_spring_pressure_sensors": {
        "actuator": {"model": "two_chamber"}, **SHORT,
        "valve": {"dynamics": "second_order", "natural_frequency": 2e4, "damping": 0.7, "spool_limit": 8.0},
        "cylinder": {"type": "single_rod", "area_ratio": 0.81, "tank_pressure": 2e5},
        "friction": {"coulomb": 30.0, "stribeck": 10.0, "smoothing_velocity": 2e-3},
        "load": {"stiffness": 1e5, "inclination_deg": 20.0}, "sensors": {"acceleration": "pressures"}},
}


#: The pressures give the acceleration without the unknown f_d: the controller then sees f_d / m as an
#: acceleration error (Case 2's 1000 + 3500 sin(pi t) N on 30 kg is 150 m/s^2, and the loop diverges), so
#: that model runs under a small load.
LIGHT = from_args(x_d="0.002*sin(pi*t)", f_d="20*sin(pi*t)", base=case(2))


def _kernel_against_reference(tables, duration):
    d = Design.from_dict(tables)
    scenario = LIGHT if d.actuator.acceleration_from_pressures else SCENARIO
    options = engine.EngineOptions(duration=duration)
    run = engine.run(scenario, "cfo", d.gains("cfo"), d.plant, options=options, actuator=d.actuator)
    times = run.column("t")[::50]
    solution = reference.reference_solution(scenario, "cfo", d.gains("cfo"), times, d.plant, actuator=d.actuator)
    n = len(d.actuator.model.states)
    assert run.states.shape == (run.outputs.shape[0], n) and run.state_names == d.actuator.model.state_names
    assert np.array_equal(run.states[:, 0], run.column("x1"))
    return np.max(np.abs(solution.y[0] - run.column("x1")[::50])), np.max(np.abs(run.column("x1")))


def test_kernel_agrees_with_the_reference_on_the_two_chamber_model():
    difference, travel = _kernel_against_reference(MODELS["two_chamber"], 0.2)
    assert travel > 1e-4 and difference <= 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", list(MODELS))
def test_kernel_agrees_with_the_reference_on_every_model(name):
    difference, travel = _kernel_against_reference(MODELS[name], 1.0)
    assert travel > 1e-3 and difference <= 1e-9


def test_a_design_simulates_on_its_actuator_model():
    d = Design.from_dict({**MODELS["second_order_valve_friction_spring_pressure_sensors"],
                          "scenario": {"sine": {"x_d": "0.002*sin(pi*t)", "f_d": "500*sin(pi*t)", "duration": 0.2}}})
    result = simulate(d, "cfo", "sine")
    assert result.settings["actuator"] == "two_chamber_second_order_valve"
    paper = simulate(Design.from_dict({**SHORT, "scenario": d.to_dict()["scenario"]}), "cfo", "sine")
    assert "actuator" not in paper.settings
    assert not np.allclose(result.position, paper.position, rtol=0, atol=1e-7)   # a different plant


def test_position_quantisation_reaches_the_controller():
    tables = dict(MODELS["two_chamber"])
    exact = Design.from_dict(tables)
    coarse = Design.from_dict({**tables, "sensors": {"position_resolution": 1e-4}})
    options = engine.EngineOptions(duration=0.2)
    runs = [engine.run(SCENARIO, "cfo", d.gains("cfo"), d.plant, options=options, actuator=d.actuator)
            for d in (exact, coarse)]
    difference = np.max(np.abs(runs[0].column("x1") - runs[1].column("x1")))
    assert 1e-7 < difference < 1e-3     # the loop sees 0.1-mm steps, and still tracks


def test_a_friction_too_stiff_for_the_step_is_refused_naming_the_key():
    d = Design.from_dict({**MODELS["two_chamber"], "friction": {"coulomb": 500.0, "smoothing_velocity": 1e-4}})
    with pytest.raises(InputError, match="friction.smoothing_velocity"):
        engine.run(SCENARIO, "cfo", d.gains("cfo"), d.plant, options=engine.EngineOptions(duration=0.01),
                   actuator=d.actuator)


def test_pressure_noise_becomes_acceleration_noise_of_the_derived_size():
    d = Design.from_dict({**MODELS["second_order_valve_friction_spring_pressure_sensors"],
                          "sensors": {"acceleration": "pressures", "pressure_noise": 1e4}})
    p = d.actuator.parameters
    opts = engine._actuator_options((0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0), d.actuator)
    assert opts[3] == pytest.approx(1e4 * math.sqrt(p.A1 ** 2 + p.A2 ** 2) / p.m)


@pytest.mark.parametrize("method, delay", [("zoh", 1), ("euler", 0)])
def test_sampled_controller_on_the_symmetric_two_chamber_model_matches_the_papers_model(method, delay):
    """The sampled kernel on the actuator model against the paper's sampled kernel, where the models agree
    (symmetric cylinder, matched orifices, static valve, short stroke: ``(A x_p / V0)^2`` apart)."""
    from tests.test_actuators import SHORT, TWO_CHAMBER, _short

    paper, two = Design.from_dict(SHORT), Design.from_dict(TWO_CHAMBER)
    scenario = _short(2)
    options = engine.EngineOptions(duration=1.0, step=2.5e-5, output_period=2.5e-5, sample_period=1e-4,
                                   discretization=method, computation_delay=delay)
    lumped = simulate(paper, "cfo", scenario, options=options)
    chambers = simulate(two, "cfo", scenario, options=options)
    assert chambers.settings["actuator"] == "two_chamber"
    p = two.actuator.parameters
    bound = (p.A1 * np.max(np.abs(chambers.position)) / p.V1_0) ** 2
    assert bound < 1e-4
    scale = np.max(np.abs(lumped.position))
    assert np.max(np.abs(chambers.position - lumped.position)) <= 10 * bound * scale
    assert np.max(np.abs(chambers.control - lumped.control)) <= 10 * bound * np.max(np.abs(lumped.control))
    # and it is the sampled loop: the command is held over each sample of four steps (and moves between them)
    held = chambers.control[:-1].reshape(-1, 4)
    assert np.all(held == held[:, :1]) and np.ptp(held[:, 0]) > 0
    assert np.all(chambers.control[:4 * delay] == 0.0)          # the valve is centred until the first command
