"""The sampled engine's computation delay against an independent sampled loop written here.

The loop below steps the exported form of the discrete CFO-BSMC (``DiscreteController.step``) and
holds its commands in a queue of ``delay`` samples before the valve, with its own RK4 of the
plant's eqs (1)-(3) between samples; the engine's compiled kernel must apply the same commands.
"""

import numpy as np
import pytest

from ehss_design.design import Design, discrete
from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.scenarios import case
from ehss_design.simulation import engine
from ehss_design.simulation.runs import engine_options, simulate

TS = 1e-4
SUBSTEPS = 4


def _independent_commands(design, delay, steps):
    p = design.plant
    R1 = jerk_coefficients(p).R1
    scenario = case(2)
    dc = discrete.discretize(design, "cfo", TS, "zoh")
    f = scenario.scalar_functions()
    sig = scenario.signals(np.arange(steps + 1) * TS)

    def rhs(t, x, u):
        return np.array(plant_equations.plant_derivatives(x[0], x[1], x[2], u, f[5](t), f[7](t), p.m, p.A, p.B,
                                                          p.beta_e, p.V_t, p.C_t, p.k_t, p.P_s, R1))

    x = np.array([0.0, 0.0, plant_equations.load_pressure_at_rest(sig[5, 0], p.A)])
    z, queue, applied_series = None, [0.0] * delay, []
    h = TS / SUBSTEPS
    for k in range(steps):
        t = k * TS
        y = (x[0], x[1], plant_equations.plant_acceleration(x[1], x[2], sig[5, k], p.m, p.A, p.B))
        r = tuple(sig[:4, k])
        if z is None:
            z = dc.initial_state(y, r)
        u, _, _, z = dc.step(z, y, r)
        queue.append(u)
        applied = queue.pop(0)
        applied_series.append(applied)
        for j in range(SUBSTEPS):
            s = t + j * h
            k1 = rhs(s, x, applied)
            k2 = rhs(s + h / 2, x + h / 2 * k1, applied)
            k3 = rhs(s + h / 2, x + h / 2 * k2, applied)
            k4 = rhs(s + h, x + h * k3, applied)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(applied_series)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_engine_applies_each_command_delay_samples_late(delay):
    design = Design.paper()
    steps = 1500
    options = engine.EngineOptions(duration=steps * TS, step=TS / SUBSTEPS, output_period=TS, sample_period=TS,
                                   discretization="zoh", computation_delay=delay)
    run = simulate(design, "cfo", "case2", options=options)
    expected = _independent_commands(design, delay, steps)
    got = np.asarray(run.control)[:steps]
    assert np.all(got[:delay] == 0.0)                    # the valve is centred until the first command arrives
    assert np.max(np.abs(got - expected)) <= 1e-6 * np.max(np.abs(expected))
    assert run.settings["computation_delay_samples"] == delay          # results carry what produced them


def test_a_delay_is_a_whole_number_of_samples_and_the_design_sets_it():
    with pytest.raises(InputError, match="computation_delay"):
        engine.EngineOptions(sample_period=TS, computation_delay=1.5)
    with pytest.raises(InputError, match="computation_delay"):
        engine.EngineOptions(sample_period=TS, computation_delay=11)
    paper = Design.paper()
    assert engine_options(paper).computation_delay == paper.table("analysis")["computation_delay"] == 1
    assert engine_options(paper.with_values({"analysis.computation_delay": 0})).computation_delay == 0
    assert engine_options(paper, computation_delay=3).computation_delay == 3
