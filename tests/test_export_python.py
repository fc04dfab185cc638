"""The generated Python module: dependency-free, reproducible, and the discrete controller to round-off."""

import ast
import math
import re

import numpy as np
import pytest
from export_helpers import controller_class, dc_step_function, load

import ehss_design
from ehss_design.design import Design
from ehss_design.design.discrete import DEFAULT_METHOD, METHODS, discretize
from ehss_design.export import export_controller
from ehss_design.export.closed_loop import run_controller
from ehss_design.model.scenarios import case

TS = 1e-4
BUILT_IN = ("pid", "eso", "cfo", "ladrc")


@pytest.fixture(scope="module")
def design():
    """The paper's design with LADRC at its earlier 450/45 rad/s, whose zoh is stable at 1e-4 s."""
    return Design.paper().with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.bandwidth": 45.0, "ladrc.order": 3})   # LADRC at 450/45 rad/s


def discrete(design, name, method=DEFAULT_METHOD, u_max=math.inf):
    return discretize(design, name, TS, method, u_max=u_max)


def test_module_imports_only_math(design):
    for name in BUILT_IN:
        tree = ast.parse(next(iter(export_controller(design, name, TS, language="python").sources.values())))
        imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        assert imported == {"math"}, (name, imported)


def test_module_is_reproducible_and_records_the_design(design):
    a = export_controller(design, "cfo", TS, language="python").sources
    b = export_controller(design, "cfo", TS, language="python").sources
    assert a == b
    (source,) = a.values()
    assert not re.search(r"\b(19|20)\d\d-\d\d-\d\d\b", source), "the output must not carry a date"
    header = ast.get_docstring(ast.parse(source))
    assert f"ehss-design {ehss_design.__version__}" in header
    assert "Ts = 0.0001 s" in header and "discretisation: euler" in header
    for field in ("m = 30.0 kg", "beta_e = 700000000.0 Pa", "A = 0.0009047 m^2", "P_s = 10000000.0 Pa"):
        assert field in header
    for gain, value in design.gains("cfo").values.items():
        assert f"  {gain} = {value!r}" in header
    assert "Bandwidths: observer 450.0 rad/s" in header
    assert "Measurements used: x1, x2, x3" in header


def test_docstring_lists_the_measurements_each_controller_uses(design):
    used = {}
    for name in BUILT_IN:
        module = load(export_controller(design, name, TS, language="python"))
        used[name] = re.search(r"\(used: ([^)]*)\)", controller_class(module).__doc__).group(1)
    assert used == {"pid": "x1", "eso": "x1, x2, x3", "cfo": "x1, x2, x3", "ladrc": "x1"}


def test_class_interface_reset_and_estimate(design):
    cls = controller_class(load(export_controller(design, "cfo", TS, language="python")))
    c = cls()
    assert c.z == [0.0, 0.0, 0.0, 0.0] and c.estimate == 0.0
    u = c.step((0.001, 0.0, 0.0), (0.002, 0.0, 0.0, 0.0))
    assert u == c.u and c.z != [0.0] * 4 and c.estimate != 0.0
    c.reset()
    assert c.z == [0.0] * 4 and c.u == 0.0 and c.estimate == 0.0


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", BUILT_IN)
def test_one_step_equals_discrete_controller_step(design, name, method):
    """From the same state, u, f_hat and the next state agree with DiscreteController.step to round-off."""
    u_max = 2.0 if name == "pid" else None
    cls = controller_class(load(export_controller(design, name, TS, method=method, language="python",
                                                  u_max=u_max, allow_inaccurate=True)))
    dc = discrete(design, name, method, u_max or math.inf)
    samples = []
    c = cls()

    def record(y, r):
        samples.append((y, r, list(c.z)))
        return c.step(y, r)

    run_controller(record, design.plant, case(2), TS, 0.3)
    generated = cls()
    worst_u = worst_z = worst_f = 0.0
    for y, r, z in samples[::7]:
        generated.z = list(z)
        if hasattr(generated, "_started"):
            generated._started = True  # foh, tustin: the initial state is computed from the first sample
        u1 = generated.step(y, r)
        u2, u_raw, f_hat, z_next = dc.step(np.array(z), y, r)
        v = np.array([*y, *r])
        w = np.array([*y, *r, u2])
        # the size of the terms summed: round-off is relative to it
        u_scale = np.abs(dc.C[0]) @ np.abs(z) + np.abs(dc.D[0]) @ np.abs(v)
        f_scale = np.abs(dc.C[1]) @ np.abs(z) + np.abs(dc.D[1]) @ np.abs(v)
        z_scale = np.abs(dc.Ad) @ np.abs(z) + np.abs(dc.Bd) @ np.abs(w)
        worst_u = max(worst_u, abs(u1 - u2) / max(u_scale, 1e-300))
        worst_f = max(worst_f, abs(generated.estimate - f_hat) / max(f_scale, 1e-300))
        worst_z = max(worst_z, float(np.max(np.abs(np.array(generated.z) - z_next) / np.maximum(z_scale, 1e-300))))
    assert worst_u < 1e-14 and worst_f < 1e-14 and worst_z < 1e-14, (worst_u, worst_f, worst_z)


@pytest.mark.parametrize("name", BUILT_IN)
def test_closed_loop_equals_discrete_controller(design, name):
    """Case 2 for 2 s in closed loop: the generated class and DiscreteController.step give the same run."""
    u_max = 2.0 if name == "pid" else None
    cls = controller_class(load(export_controller(design, name, TS, language="python", u_max=u_max)))
    a = run_controller(cls().step, design.plant, case(2), TS, 2.0)
    b = run_controller(dc_step_function(discrete(design, name, u_max=u_max or math.inf)), design.plant,
                       case(2), TS, 2.0)
    assert np.max(np.abs(a.x1 - b.x1)) < 1e-14
    assert np.max(np.abs(a.u - b.u)) < 1e-11 * np.max(np.abs(b.u))


def test_pid_saturation_is_conditional_integration(design):
    """With a small valve limit the integral stops exactly while the command is saturated in its direction."""
    u_max = 0.5
    cls = controller_class(load(export_controller(design, "pid", TS, language="python", u_max=u_max)))
    c = cls()
    log = []

    def step(y, r):
        z = c.z[0]
        u = c.step(y, r)
        log.append((z, c.z[0], c.u_raw, u, r[0] - y[0]))
        return u

    run = run_controller(step, design.plant, case(2), TS, 2.0)
    z, z_next, u_raw, u, e = map(np.array, zip(*log))
    assert np.all(np.abs(run.u) <= u_max)
    saturated = u != u_raw
    assert np.all(np.abs(u[saturated]) == u_max)
    pushing = saturated & ((u_raw - u) * e > 0)     # integrating would drive u further into the limit
    assert pushing.sum() > 1000 and (~saturated).sum() > 100
    assert np.all(z_next[pushing] == z[pushing])                     # frozen
    free = ~pushing
    assert np.allclose(z_next[free] - z[free], TS * e[free], rtol=1e-9, atol=1e-18)   # integrates
    # without anti-windup the integral would have wound up
    unlimited = z[0] + np.cumsum(TS * e)
    assert np.max(np.abs(unlimited)) > 2 * np.max(np.abs(z_next))
    # saturated by a wound-up integral while the error has turned: the integral unwinds (not frozen),
    # and the limit in the other direction freezes it; both as DiscreteController.step does
    dc = discrete(design, "pid", u_max=u_max)
    for z0, x1, x_d in ((0.01, 0.002, 0.001), (-0.01, 0.001, 0.002), (0.01, 0.001, 0.002), (-0.01, 0.002, 0.001)):
        c.z = [z0]
        u = c.step((x1, 0.0, 0.0), (x_d, 0.0, 0.0, 0.0))
        assert c.u_raw != u and abs(u) == u_max
        expected = dc.step(np.array([z0]), (x1, 0.0, 0.0), (x_d, 0.0, 0.0, 0.0))[3][0]
        assert c.z[0] == pytest.approx(expected, rel=1e-14)
        turned = (c.u_raw - u) * (x_d - x1) < 0
        assert (c.z[0] == z0) != turned
        if turned:
            assert c.z[0] == pytest.approx(z0 + TS * (x_d - x1), rel=1e-12)
