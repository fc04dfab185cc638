"""Export of user-registered controllers: a non-linear one (Euler of the traced rates) and a stateless one."""

import ctypes
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from export_helpers import dc_step_function, python_class

from ehss_design.design import Design, registry
from ehss_design.design.discrete import discretize
from ehss_design.design.registry import Controller
from ehss_design.errors import InputError
from ehss_design.export import export_controller, stability
from ehss_design.export.closed_loop import run_controller
from ehss_design.model.scenarios import case

TS = 1e-4
CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler `cc` on PATH: the generated C is not compiled")


def smooth_output(z, y, r, g, m):
    """A PI law with a smooth (arctan) proportional part, plus a term of a position filter state.

    (arctan rather than tanh: ``registry.linear_part`` proves non-linearity with
    ``sympy.simplify``, which takes half a minute on tanh and half a second here.)
    """
    s = (r.x_d - y.x1) + g.kv * (r.dx_d - y.x2) / g.kp
    return (g.kp * g.width * 2.0 / math.pi * math.atan(s / g.width) + g.ki * z[0] - g.kf * (z[1] - y.x1),
            z[1] - y.x1)


def smooth_rates(z, y, r, u, g, m):
    return (r.x_d - y.x1, g.wf * (y.x1 - z[1]))


def smooth_initial(y, r, g, m):
    return (0.0, y.x1)            # the filter starts at the first measured position


def smooth_gains(design):
    return ({"kp": 400.0, "ki": 1000.0, "kv": 20.0, "width": 0.01, "kf": 10.0, "wf": 200.0},
            {"law": {"method": "explicit", "bandwidth": 30.0}})


def p_output(z, y, r, g, m):
    return g.kp * (r.x_d - y.x1) + g.kv * (r.dx_d - y.x2), 0.0


def p_rates(z, y, r, u, g, m):
    return ()


@pytest.fixture
def user_controllers():
    smooth = Controller(name="smooth_pi", label="Smooth PI", description="arctan PI with a position filter",
                        states=("integral", "xf"), gain_names=("kp", "ki", "kv", "width", "kf", "wf"),
                        output=smooth_output, rates=smooth_rates, design_gains=smooth_gains,
                        initial_state=smooth_initial, integrators=("integral",), estimates_disturbance=False)
    stateless = Controller(name="pd_only", label="PD", description="stateless PD", states=(),
                           gain_names=("kp", "kv"), output=p_output, rates=p_rates,
                           design_gains=lambda design: ({"kp": 300.0, "kv": 2.0}, {}), estimates_disturbance=False)
    registry.register(smooth)
    registry.register(stateless)
    yield Design.paper()
    registry.unregister("smooth_pi")
    registry.unregister("pd_only")
    assert "smooth_pi" not in registry.names()


def test_non_linear_controller_needs_euler(user_controllers):
    for method in ("zoh", "tustin"):
        with pytest.raises(InputError, match="only euler"):
            export_controller(user_controllers, "smooth_pi", TS, method=method)


def test_non_linear_export_is_the_euler_update_of_the_traced_rates(user_controllers):
    result = export_controller(user_controllers, "smooth_pi", TS, method="euler", language="python", u_max=2.0)
    (source,) = result.sources.values()
    step_code = source[source.index("    def step("):]
    assert "math.atan(" in step_code and "0.0001*(" in step_code and "pi" not in step_code   # pi as a number
    assert "Initial state: computed from the first measurement and reference." in source
    assert result.discrete_poles.size == 0 and result.settings["linear"] is False
    assert result.operations["generated"]["output"]["functions"] == 1
    cls = python_class(result)
    dc = discretize(user_controllers, "smooth_pi", TS, "euler", u_max=2.0)
    a = run_controller(cls().step, user_controllers.plant, case(2), TS, 2.0)
    b = run_controller(dc_step_function(dc), user_controllers.plant, case(2), TS, 2.0)
    assert np.mean(np.abs(a.u) == 2.0) > 0.1                       # the limit and the anti-windup are exercised
    assert np.max(np.abs(a.x1 - b.x1)) < 1e-14
    assert np.max(np.abs(a.u - b.u)) < 1e-11 * np.max(np.abs(b.u))
    c = cls()
    c.step((0.003, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    assert c.z[1] == pytest.approx(0.003)                          # initialised from the first sample
    c.reset()
    assert c.z == [0.0, 0.0]


def test_stateless_controller(user_controllers):
    result = export_controller(user_controllers, "pd_only", TS, language="python")
    c = python_class(result)()
    assert c.z == [] if hasattr(c, "z") else True
    assert c.step((0.001, 0.01, 0.0), (0.002, 0.02, 0.0, 0.0)) == pytest.approx(300.0 * 0.001 + 2.0 * 0.01)
    assert result.continuous_poles.size == 0 and result.discrete_poles.size == 0


@needs_cc
@pytest.mark.parametrize("name,method", [("smooth_pi", "euler"), ("pd_only", "zoh")])
@pytest.mark.parametrize("precision", ["double", "float"])
def test_user_controllers_compile_and_run_as_python(user_controllers, tmp_path, name, method, precision):
    options = dict(method=method, u_max=2.0)
    result = export_controller(user_controllers, name, TS, precision=precision, directory=tmp_path,
                               allow_inaccurate=True, **options)
    source = next(p for p in result.paths if p.endswith(".c"))
    library = str(tmp_path / f"lib{name}.so")
    done = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-shared", "-fPIC",
                           "-o", library, source, "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    if precision == "float":
        return
    header = result.sources[f"{name}_controller.h"]
    n = int(re.search(rf"#define {name.upper()}_N_STATES (\d+)", header).group(1))
    fields = [("z", ctypes.c_double * max(n, 1)), ("u", ctypes.c_double), ("u_raw", ctypes.c_double),
              ("f_hat", ctypes.c_double)] + ([("started", ctypes.c_int)] if "int started;" in header else [])
    State = type("State", (ctypes.Structure,), {"_fields_": fields})
    lib = ctypes.CDLL(library)
    step = getattr(lib, f"{name}_step")
    step.restype = ctypes.c_double
    state = State()
    getattr(lib, f"{name}_init")(ctypes.byref(state))
    y, r = (ctypes.c_double * 3)(), (ctypes.c_double * 4)()

    def c_step(yy, rr):
        y[:] = yy
        r[:] = rr
        return step(ctypes.byref(state), y, r)

    py = run_controller(python_class(export_controller(user_controllers, name, TS, language="python", **options))
                        ().step, user_controllers.plant, case(2), TS, 1.0)
    c = run_controller(c_step, user_controllers.plant, case(2), TS, 1.0)
    assert np.max(np.abs(c.u - py.u)) <= 1e-12 * np.max(np.abs(py.u))
    assert np.max(np.abs(c.x1 - py.x1)) <= 1e-12 * np.max(np.abs(py.x1))


def test_clashing_names_are_refused(user_controllers):
    clash = Controller(name="clash", label="Clash", description="a state named like a measurement",
                       states=("x1",), gain_names=("k",), output=lambda z, y, r, g, m: (g.k * z[0], 0.0),
                       rates=lambda z, y, r, u, g, m: (r.x_d - y.x1,), design_gains=lambda d: ({"k": 1.0}, {}))
    registry.register(clash)
    try:
        with pytest.raises(InputError, match="both a state and a measurement"):
            export_controller(user_controllers, "clash", TS, method="euler")
    finally:
        registry.unregister("clash")


def test_a_nonlinear_controller_is_written_unchecked_and_says_so(user_controllers):
    verdict = stability.check_export(user_controllers, "smooth_pi", 1e-4, "euler")
    assert verdict.checked is False and not verdict.refused and "not linear" in verdict.reason
    result = export_controller(user_controllers, "smooth_pi", 1e-4, method="euler", language="python")
    assert "not checked" in next(iter(result.sources.values()))
