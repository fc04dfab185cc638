"""The sampled engine's computation delay against an independent sampled loop.

The loop (``tests.test_analysis_envelope._simulate_sampled``) steps the exported form of the
discrete CFO-BSMC (``DiscreteController.step``) and holds its commands in a queue of ``delay``
samples before the valve, with its own RK4 of the plant's eqs (1)-(3) between samples; the
engine's compiled kernel must apply the same commands.
"""

import numpy as np
import pytest

from ehss_design.design import Design
from ehss_design.errors import InputError
from ehss_design.simulation import engine
from ehss_design.simulation.runs import engine_options, simulate
from tests.test_analysis_envelope import _simulate_sampled

TS = 1e-4
SUBSTEPS = 4


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_engine_applies_each_command_delay_samples_late(delay):
    design = Design.paper()
    steps = 1500
    options = engine.EngineOptions(duration=steps * TS, step=TS / SUBSTEPS, output_period=TS, sample_period=TS,
                                   discretization="zoh", computation_delay=delay)
    run = simulate(design, "cfo", "case2", options=options)
    expected, finite = _simulate_sampled(design, TS, delay, duration=steps * TS, substeps=SUBSTEPS, applied=True)
    assert finite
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
