"""The controller registry: one definition per controller, and everything generated from it agrees.

For every registered controller, the compiled engine kernel, the scipy reference and the python-control
loop are three independent readings of the one definition (``output`` and ``rates``); they must give
the same closed loop. A user's controller, defined here, goes through the same machinery.
"""

import functools
import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

from ehss_design.design import Design, loops, registry
from ehss_design.design.registry import Controller, Measurement, NominalModel, Reference
from ehss_design.errors import InputError
from ehss_design.model.schema import Key, Table
from ehss_design.model.scenarios import case
from ehss_design.simulation import engine, reference
from ehss_design.simulation.engine import EngineOptions
from ehss_design.simulation.runs import simulate

DESIGN = Design.paper()
BUILT_IN = registry.names()


def _engine_vs_reference(design, controller, duration):
    result = engine.run(case(2), controller, design.gains(controller), design.plant,
                        options=EngineOptions(duration=duration))
    ref = reference.reference_solution(case(2), controller, design.gains(controller), result.column("t"),
                                       design.plant)
    return result, float(np.max(np.abs(result.column("x1") - ref.y[0])))


def _python_control_vs_engine(design, controller, duration):
    result = engine.run(case(2), controller, design.gains(controller), design.plant,
                        options=EngineOptions(duration=duration))
    loop, response = loops.scenario_response(design, controller, case(2), result.column("t"))
    x1 = np.asarray(response.outputs)[list(loop.output_labels).index("x1")]
    return float(np.max(np.abs(x1 - result.column("x1"))))


# ----------------------------------------------------------------------------- the three readings agree

@pytest.mark.parametrize("controller", BUILT_IN)
def test_engine_kernel_agrees_with_the_scipy_reference(controller):
    """2-s Case 2: the numba kernel within 1e-9 m of the pure-Python definition under LSODA (rtol 1e-10)."""
    _, difference = _engine_vs_reference(DESIGN, controller, 2.0)
    assert difference <= 1e-9


@pytest.mark.parametrize("controller", BUILT_IN)
def test_python_control_loop_agrees_with_the_engine(controller):
    """0.2-s Case 2: loops.scenario_response (python-control, LSODA rtol 1e-8) within 1e-6 m of the engine."""
    assert _python_control_vs_engine(DESIGN, controller, 0.2) <= 1e-6


# ----------------------------------------------------------------------------- registration

def _dummy(name, order=100, **changes):
    fields = dict(name=name, label=name.upper(), description="a test controller", states=(),
                  gain_names=("k",), output=lambda z, y, r, g, m: (g.k * (r.x_d - y.x1), 0.0),
                  rates=lambda z, y, r, u, g, m: (), design_gains=lambda design: ({"k": 1.0}, {}), order=order)
    fields.update(changes)
    return Controller(**fields)


def test_registering_a_taken_name_is_an_input_error():
    with pytest.raises(InputError, match="already registered") as info:
        registry.register(_dummy("cfo"))
    assert info.value.field == "controller" and info.value.value == "cfo"
    assert registry.get("cfo").label == "CFO-BSMC"           # the built-in one is untouched


@pytest.mark.parametrize("changes, field", [
    ({"name": "My-Law"}, "controller.name"),
    ({"name": "Upper"}, "controller.name"),
    ({"gain_names": ("k", "k")}, "controller.gain_names"),
    ({"states": ("z",), "integrators": ("w",)}, "controller.integrators"),
    ({"output": 3.0}, "controller.output"),
])
def test_bad_definitions_are_refused(changes, field):
    with pytest.raises(InputError) as info:
        _dummy(changes.pop("name", "zz_bad"), **changes)
    assert info.value.field == field


def test_equations_of_the_wrong_shape_are_refused_at_registration():
    wrong = _dummy("zz_wrong", states=("z",), rates=lambda z, y, r, u, g, m: (1.0, 2.0))
    with pytest.raises(InputError, match="one per state"):
        registry.register(wrong)
    failing = _dummy("zz_failing", output=lambda z, y, r, g, m: (g.missing, 0.0))
    with pytest.raises(InputError, match="fail on zero states"):
        registry.register(failing)
    assert "zz_wrong" not in registry.names() and "zz_failing" not in registry.names()
    with pytest.raises(InputError, match="must be one of"):
        registry.get("zz_wrong")


def test_names_do_not_depend_on_the_order_of_registration():
    orders = []
    for first, second in (("zz_a", "zz_b"), ("zz_b", "zz_a")):
        try:
            registry.register(_dummy(first))
            registry.register(_dummy(second))
            orders.append(registry.names())
        finally:
            registry.unregister(first)
            registry.unregister(second)
    assert orders[0] == orders[1]
    assert orders[0][:len(BUILT_IN)] == BUILT_IN and orders[0][len(BUILT_IN):] == ("zz_a", "zz_b")
    # `order` comes before the name
    try:
        registry.register(_dummy("zz_late", order=100))
        registry.register(_dummy("zz_early", order=0))
        assert registry.names()[0] == "zz_early" and registry.names()[-1] == "zz_late"
    finally:
        registry.unregister("zz_late")
        registry.unregister("zz_early")
    assert registry.names() == BUILT_IN


# ----------------------------------------------------------------------------- a user's controller

def pdf_output(z, y, r, g, m):
    """PD law on the position error with the velocity through a first-order filter ``v_f``."""
    return g.kp * (r.x_d - y.x1) + g.kd * (r.dx_d - z[0]), 0.0


def pdf_rates(z, y, r, u, g, m):
    """``dv_f/dt = (x2 - v_f) / tau``."""
    return ((y.x2 - z[0]) / g.tau,)


PDF_TABLE = Table("pdf_test", "PD law with a filtered velocity (a test controller).", (
    Key("kp", "number", "proportional gain", "V/m", 300.0, 0.0, 1e9),
    Key("kd", "number", "derivative gain on the filtered velocity", "V s/m", 1.0, 0.0, 1e6, True),
    Key("tau", "number", "velocity filter time constant", "s", 1e-3, 0.0, 1.0),
), owner="tests")


def pdf_design_gains(design):
    table = design.table("pdf_test")
    return {k: table[k] for k in ("kp", "kd", "tau")}, {"law": {"method": "explicit", "table": "pdf_test"}}


PDF = Controller(name="pdf_test", label="PD-F", description="PD with a filtered velocity (test)",
                 states=("v_f",), gain_names=("kp", "kd", "tau"), output=pdf_output, rates=pdf_rates,
                 design_gains=pdf_design_gains, tables=(PDF_TABLE,), estimates_disturbance=False, order=35)


@pytest.fixture
def user_controller(tmp_path, monkeypatch):
    """PDF registered for one test, its generated kernel in a temporary cache; unregistered afterwards."""
    monkeypatch.setenv("EHSS_DESIGN_CACHE", str(tmp_path / "cache"))
    registry.register(PDF)
    try:
        yield PDF
    finally:
        registry.unregister(PDF.name)


@pytest.mark.slow
def test_a_users_controller_registers_simulates_and_is_unregistered(user_controller, tmp_path):
    # order 35: after CFO-BSMC (30), before LADRC (40)
    assert registry.names() == (*BUILT_IN[:-1], "pdf_test", BUILT_IN[-1])
    design = Design.from_dict({"pdf_test": {"kp": 250.0}, "scenario": {"case2": {"case": 2}}})
    gains = design.gains("pdf_test")
    assert gains.values == {"kp": 250.0, "kd": 1.0, "tau": 1e-3}
    result = simulate(design, "pdf_test", "case2", options=EngineOptions(duration=2.0))
    assert result.estimation is None and result.settings["gains"]["kp"] == 250.0
    # it follows the 5-cm sine (standing still would leave |e| = 5 cm), better with a higher kp
    assert result.metrics.max_abs_error < 0.025
    stiffer = simulate(design.with_values({"pdf_test.kp": 500.0}), "pdf_test", "case2",
                       options=EngineOptions(duration=2.0))
    assert stiffer.metrics.mae < 0.75 * result.metrics.mae
    # the same three readings of the definition agree for it too
    _, difference = _engine_vs_reference(design, "pdf_test", 2.0)
    assert difference <= 1e-9
    assert _python_control_vs_engine(design, "pdf_test", 0.2) <= 1e-6
    # its table is part of the schema while it is registered, and round-trips
    design.save(tmp_path / "pdf.toml")
    assert Design.load(tmp_path / "pdf.toml") == design
    registry.unregister("pdf_test")
    assert "pdf_test" not in registry.names() and registry.names() == BUILT_IN
    with pytest.raises(InputError, match="unknown table"):
        Design.from_dict({"pdf_test": {"kp": 250.0}})
    with pytest.raises(InputError, match="controller"):
        engine.run(case(2), "pdf_test", gains, design.plant, options=EngineOptions(duration=0.01))


def test_a_users_controller_has_a_linear_part(user_controller):
    lin = registry.linear_part("pdf_test", {"kp": 250.0, "kd": 2.0, "tau": 0.01}, (-3e6, 1e5))
    assert_allclose(lin.A, [[-100.0]])
    assert_allclose(lin.B, [[0.0, 100.0, 0, 0, 0, 0, 0, 0]])
    assert_allclose(lin.C, [[-2.0], [0.0]])
    assert_allclose(lin.D, [[-250.0, 0, 0, 250.0, 2.0, 0, 0], [0] * 7])


def test_nonlinear_equations_have_no_linear_part():
    nonlinear = _dummy("zz_tanh", output=lambda z, y, r, g, m: (g.k * math.tanh(r.x_d - y.x1), 0.0))
    try:
        registry.register(nonlinear)
        assert registry.symbolic_equations("zz_tanh").output.has(sp.tanh)
        with pytest.raises(registry.NotLinear):
            registry.linear_part("zz_tanh", {"k": 1.0}, (-1.0, 1.0))
    finally:
        registry.unregister("zz_tanh")


# ----------------------------------------------------------------------------- linear part and tracing

def _call(controller, gains, model, point):
    """``[rates..., u, f_hat]`` of the definition at ``point = [z..., x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, u]``."""
    nz = len(controller.states)
    z, w = tuple(point[:nz]), point[nz:]
    y, r, u = Measurement(*w[:3]), Reference(*w[3:7]), w[7]
    g = controller.gains_type(*(gains[n] for n in controller.gain_names))
    m = NominalModel(*model)
    out, f_hat = controller.output(z, y, r, g, m)
    return np.array([*controller.rates(z, y, r, u, g, m), out, f_hat], dtype=float)


@pytest.mark.parametrize("controller", BUILT_IN)
def test_linear_part_matches_finite_differences_of_the_definition(controller):
    c = registry.get(controller)
    gains, model = DESIGN.gains(controller).values, tuple(DESIGN.nominal_model)
    lin = registry.linear_part(controller, gains, model)
    nz = len(c.states)
    # d[rates, u, f_hat] / d[z, w]: rates from A, B; outputs from C, D (no dependence on the applied u)
    J = np.zeros((nz + 2, nz + 8))
    J[:nz, :nz], J[:nz, nz:] = lin.A, lin.B
    J[nz:, :nz], J[nz:, nz:nz + 7] = lin.C, lin.D
    rng = np.random.default_rng(3)
    state_scales = [1e-3, 1e-2, 1.0, 1e4] if nz == 4 else [1e-4] * nz
    scales = np.array(state_scales + [1e-3, 1e-2, 1.0, 1e-3, 1e-2, 1.0, 10.0, 1.0])
    for _ in range(3):
        x = rng.normal(size=nz + 8) * scales
        f0 = _call(c, gains, model, x)
        assert_allclose(f0, J @ x, rtol=1e-9, atol=1e-9 * np.abs(J).max() * np.abs(x).max())   # no affine part
        for j in range(nz + 8):
            h = scales[j]
            plus, minus = x.copy(), x.copy()
            plus[j] += h
            minus[j] -= h
            fp, fm = _call(c, gains, model, plus), _call(c, gains, model, minus)
            column = (fp - fm) / (2 * h)
            rounding = 1e-13 * np.maximum(np.abs(fp), np.abs(fm)) / h
            assert np.all(np.abs(column - J[:, j]) <= 1e-9 * np.abs(J[:, j]) + rounding + 1e-300), (j, column, J[:, j])


_finite = st.floats(-10.0, 10.0, allow_nan=False)
_gain = st.floats(0.1, 1e3, allow_nan=False)


@functools.lru_cache(maxsize=None)
def _traced(name):
    """The traced equations of ``name`` as math functions, and each one's terms (for a rounding scale)."""
    eq = registry.symbolic_equations(name)
    args = [*eq.states, *eq.measurements, *eq.references, eq.command, *eq.gains, *eq.model]
    exprs = [*eq.rates, eq.output, eq.estimate]
    terms = [list(sp.Add.make_args(sp.expand(e))) for e in exprs]
    return eq, sp.lambdify(args, exprs, modules="math"), [sp.lambdify(args, t, modules="math") for t in terms]


@pytest.mark.parametrize("controller", BUILT_IN)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_traced_equations_evaluate_to_the_definition(controller, data):
    """registry.symbolic_equations (sympy tracing of output and rates) gives the numbers the Python
    functions give, at random states, measurements, references, commands, gains and models."""
    c = registry.get(controller)
    nz = len(c.states)
    z = data.draw(st.lists(_finite, min_size=nz, max_size=nz), label="z")
    w = data.draw(st.lists(_finite, min_size=8, max_size=8), label="y, r, u")
    g = data.draw(st.lists(_gain, min_size=len(c.gain_names), max_size=len(c.gain_names)), label="gains")
    model = (data.draw(st.floats(-1e7, -1.0), label="R1"), data.draw(st.floats(1.0, 1e6), label="R2"))
    eq, value, term_functions = _traced(controller)
    assert [str(x) for x in eq.gains] == list(c.gain_names) and [str(x) for x in eq.states] == list(c.states)
    args = [*z, *w, *g, *model]
    got = np.array(value(*args), dtype=float)
    want = _call(c, dict(zip(c.gain_names, g)), model, np.array(z + w))
    scale = np.array([sum(abs(float(t)) for t in fn(*args)) for fn in term_functions])
    assert np.all(np.abs(got - want) <= 1e-12 * scale + 1e-300), (got, want)


@pytest.mark.parametrize("controller", ["cfo", "eso", "ladrc"])
def test_observers_see_the_applied_command(controller):
    """The observer states are driven by the applied (saturated) command ``u``, not by the law's output."""
    eq = registry.symbolic_equations(controller)
    assert any(rate.has(eq.command) for rate in eq.rates) and not eq.output.has(eq.command)


def test_another_controllers_gains_are_refused_everywhere():
    """ESO-BSMC's gains given to CFO-BSMC: an InputError naming both, in the engine, the reference and
    the python-control block (it was a KeyError: an "internal error" on the command line)."""
    eso = DESIGN.gains("eso")
    options = engine.EngineOptions(duration=0.01)
    calls = [lambda: engine.run(case(2), "cfo", eso, DESIGN.plant, options=options),
             lambda: reference.reference_rhs(case(2), "cfo", eso, DESIGN.plant),
             lambda: loops.controller_system("cfo", eso, DESIGN.nominal_model)]
    for call in calls:
        with pytest.raises(InputError, match="gains") as info:
            call()
        assert "'eso'" in info.value.reason and "'cfo'" in info.value.reason
    again = registry.ControllerGains.build(registry.get("eso"), eso)
    assert again == eso and again.provenance == eso.provenance
