"""The python-control discrete plant and the plain sampled loop reproduce the engine's sampled option."""

import types

import control
import numpy as np
import pytest

from ehss_design.design import Design
from ehss_design.design.discrete import discretize
from ehss_design.errors import InputError
from ehss_design.export import export_controller
from ehss_design.export.closed_loop import discrete_plant, run_controller, sampled_loop, sampled_response
from ehss_design.model.scenarios import case
from ehss_design.simulation.engine import EngineOptions, run

TS = 1e-4
# Tests that run the engine are marked slow: on a cold numba cache the sampled kernel compiles first (> 3 s).


@pytest.fixture(scope="module")
def design():
    return Design.paper()


def engine_run(design, name, duration, step, u_max=np.inf):
    options = EngineOptions(duration=duration, step=step, output_period=TS, sample_period=TS, u_max=u_max,
                            discretization="zoh")
    return run(case(2), name, design.gains(name), design.plant, options=options)


def test_discrete_plant_is_a_discrete_nonlinear_iosystem(design):
    plant = discrete_plant(design.plant, case(2), TS, 5e-5)
    assert isinstance(plant, control.NonlinearIOSystem)
    assert plant.dt == TS and plant.isdtime(strict=True)
    assert plant.input_labels == ["u"] and plant.output_labels == ["x1", "x2", "x3", "P_L"]
    assert plant.state_labels == ["x_p", "v", "P_L"]
    with pytest.raises(InputError, match="integer multiple"):
        discrete_plant(design.plant, case(2), TS, 3e-5)


@pytest.mark.slow
@pytest.mark.parametrize("name,step,u_max", [("cfo", 1e-4, np.inf), ("cfo", 5e-5, np.inf), ("pid", 1e-4, 1.0)])
def test_python_control_loop_reproduces_engine(design, name, step, u_max, record_property):
    """interconnect([discrete plant, DiscreteController.iosystem()]) vs the engine's sampled run, 0.2 s."""
    duration = 0.2
    dc = discretize(design, name, TS, "zoh", u_max=u_max)
    loop, response = sampled_response(dc, design.plant, case(2), duration, step)
    assert isinstance(loop, control.InterconnectedSystem) and loop.dt == TS
    engine = engine_run(design, name, duration, step, u_max)
    x1 = response.outputs[loop.output_labels.index("x1")]
    u = response.outputs[loop.output_labels.index("u")]
    assert len(x1) == len(engine.column("x1")) == 2001
    dx = np.max(np.abs(x1 - engine.column("x1")))
    record_property("python_control_vs_engine_x1_m", float(dx))
    print(f"\npython-control vs engine ({name}, h = {step:g}): max |dx1| = {dx:.3g} m")
    assert dx < 1e-9
    assert np.max(np.abs(u - engine.column("u"))) < 1e-9 * np.max(np.abs(engine.column("u")))
    if np.isfinite(u_max):
        assert np.mean(np.abs(u) == u_max) > 0.5


def test_sampled_loop_signals(design):
    dc = discretize(design, "cfo", TS)
    loop = sampled_loop(dc, design.plant, case(2))
    assert loop.input_labels == ["x_d", "dx_d", "ddx_d", "dddx_d"]
    assert loop.output_labels == ["x1", "x2", "x3", "P_L", "u", "f_hat"]
    assert loop.nstates == 3 + 4


@pytest.mark.slow
@pytest.mark.parametrize("step", [1e-4, 5e-5])
def test_generated_class_in_plain_loop_reproduces_engine(design, step):
    """The exported Python module in run_controller gives the engine's sampled CFO-BSMC run (2 s of Case 2)."""
    (source,) = export_controller(design, "cfo", TS, "zoh", language="python", allow_inaccurate=True).sources.values()
    module = types.ModuleType("cfo_controller")
    exec(compile(source, "cfo_controller.py", "exec"), module.__dict__)
    result = run_controller(module.CFOController().step, design.plant, case(2), TS, 2.0, step)
    engine = engine_run(design, "cfo", 2.0, step)
    assert np.max(np.abs(result.x1 - engine.column("x1"))) < 1e-9
    assert np.max(np.abs(result.u - engine.column("u"))) < 1e-9 * np.max(np.abs(engine.column("u")))
    assert np.allclose(result.t, engine.column("t"), rtol=0, atol=1e-12)
