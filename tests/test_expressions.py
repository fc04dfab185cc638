"""User expressions of t: the explicit grammar, its limits, the smooth helpers, hostile input."""

import itertools
import math
import time

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sympy.parsing.sympy_parser import parse_expr, standard_transformations

from ehss_design.errors import InputError
from ehss_design.model import expressions, scenarios
from ehss_design.model.expressions import T, parse_expression, smooth_ramp, smooth_step

FIELD = "scenario.x_d"
#: Every call must end inside this wall-clock time [s]: TIME_LIMIT is the worker's CPU time, which on a
#: loaded machine takes longer in wall-clock time, up to the WALL_LIMIT backstop (plus overhead).
BOUND = expressions.WALL_LIMIT + 1.5


def legacy_parse(text):
    """The parser scenarios.parse_expression used before: sympy's parse_expr with a name filter."""
    local = {name: getattr(sp, name) for name in (
        "sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "atan", "asin", "acos",
        "pi", "E", "Integer", "Float", "Rational", "Symbol")}
    local["t"] = T
    return parse_expr(str(text).strip().replace("^", "**"), local_dict=local,
                      global_dict={"__builtins__": {}}, transformations=standard_transformations)


def rejected(text, derivatives=0, field=FIELD) -> InputError:
    """The InputError of ``text``, checked to name the field and to give a one-line reason."""
    start = time.perf_counter()
    with pytest.raises(InputError) as info:
        parse_expression(field, text, derivatives=derivatives)
    assert time.perf_counter() - start < BOUND
    error = info.value
    assert error.field == field and field in str(error)
    assert error.value is text or error.value == text
    assert "\n" not in error.reason and error.reason
    return error


# -- valid input: the same expression as sympify, bit for bit --------------------------------

VALID = ["0.05*sin(pi*t)", "1000 + 3500*sin(pi*t)", "0.005*(1 - exp(-50*t))", "0.1*sin(pi*t)",
         "350*sin(pi*t)", "0", "1e-3", "2^3*t", "2.5", "t", "-t", "+t", "t**2/2 - 3*t + 1",
         "0.02*sin(0.5*pi*t)", "0.01*sin(2*pi*t)", "1/(t - 0.5)", "E**(-50*t)", "2**t",
         "sqrt(2)*cos(t)/3", "atan(t) + asin(t/2) + acos(t/3)", "tanh(t)*sinh(t)*cosh(t)",
         "log(1 + t**2)", "exp(-t)*tan(t)", "10**-3*t", "2**10*t", "(1/3)**2*t", "1.5e2 - t",
         "t^0.5 + 1", "0.123456789012345678901234567890*t", "-(-(t))", "sin(1)", "t*0", "1.",
         ".5*t", "(((t)))", "0x1F*t", "2^-2", "pi", "E", "(t + 1)**20", "t**(1/3) + 1"]


@pytest.mark.parametrize("text", VALID)
def test_valid_input_equals_sympify(text):
    expr = parse_expression(FIELD, text)
    reference = sp.sympify(text.replace("^", "**"), locals={"t": T})
    assert expr == reference
    assert sp.srepr(expr) == sp.srepr(reference)
    assert sp.srepr(expr) == sp.srepr(legacy_parse(text))
    assert expr.free_symbols <= {T}


@pytest.mark.parametrize("value", [0, 2.5, 7, -3, 1e-3, 1e-20, 123456.789, 0.1 + 0.2])
def test_numbers_equal_sympify_of_their_text(value):
    expr = parse_expression("scenario.f_d", value)
    assert sp.srepr(expr) == sp.srepr(sp.sympify(str(value)))
    assert sp.srepr(expr) == sp.srepr(legacy_parse(value))


def test_paper_cases_unchanged():
    for number in (1, 2):
        sc = scenarios.case(number)
        for field in ("x_d", "f_d", "perturbation"):
            text = getattr(sc, field)
            assert sp.srepr(scenarios.parse_expression(f"scenario.{field}", text)) == \
                sp.srepr(legacy_parse(text))


def test_derivatives_of_valid_input():
    assert parse_expression(FIELD, "0.05*sin(pi*t)", derivatives=4) == sp.Float("0.05") * sp.sin(sp.pi * T)
    assert parse_expression(FIELD, "t**3.5", derivatives=3) == T ** sp.Float("3.5")
    assert parse_expression(FIELD, "t**4", derivatives=4) == T**4


# -- hostile and invalid input -----------------------------------------------------------------

@pytest.mark.parametrize("text, words", [
    ("t.subs(t, 1)", "method .subs"),
    ("pi.evalf()", "method .evalf"),
    ("t.is_real", "attribute"),
    ("t.__class__", "attribute"),
    ("t[0]", "subscripts"),
    ("[sin][0](t)", "subscripts"),
    ("lambda x: x", "lambda"),
    ("(lambda x: x)(t)", "lambda"),
    ("__import__('os')", "unknown name '__import__'"),
    ("__builtins__", "unknown name '__builtins__'"),
    ("_t", "unknown name '_t'"),
    ("x + t", "unknown name 'x'"),
    ("foo(t)", "unknown name 'foo'"),
    ("nan", "unknown name 'nan'"),
    ("I*t", "unknown name 'I'"),
    ("Symbol('x')", "unknown name 'Symbol'"),
    ("sin", "without calling it"),
    ("t(1)", "not a function"),
    ("pi(2)", "not a function"),
    ("sin(x=t)", "keyword"),
    ("sin(*[t])", "starred"),
    ("sin(t, 2)", "2 argument"),
    ("smooth_step(t, 1)", "smooth_step(t, t0, duration)"),
    ("t < 1", "comparisons"),
    ("t == 1", "comparisons"),
    ("t and 1", "and/or"),
    ("not t", "operator not"),
    ("~t", "operator ~"),
    ("t // 2", "floor division"),
    ("t % 2", "modulo"),
    ("t @ t", "@"),
    ("t << 2", "<<"),
    ("t | 2", "|"),
    ("t if t else 1", "conditional"),
    ("(t := 1)", ":="),
    ("(t, t)", "tuples"),
    ("[t]", "lists"),
    ("{t}", "sets"),
    ("{t: 1}", "dicts"),
    ("[t for t in (1, 2)]", "comprehensions"),
    ("sum(t for t in (1, 2))", "unknown name 'sum'"),
    ("'t'", "string"),
    ('"0.1*t"', "string"),
    ("f'{t}'", "strings"),
    ("b't'", "string"),
    ("1j*t", "complex"),
    ("True*t", "not a number"),
    ("None", "not a number"),
    ("...", "not a number"),
    ("sin(", "not a valid expression"),
    ("t;1", "not a valid expression"),
    ("", "empty"),
    ("   ", "empty"),
    ("t\n+1", "character"),
    ("t\x00", "character"),
    ("\N{MATHEMATICAL ITALIC SMALL T}", "only printable ASCII"),
    ("t**t", "both depend on t"),
    ("(-2)**t", "positive constant base"),
    ("1/0", "division by zero"),
    ("0**-1", "divides by zero"),
])
def test_rejected_constructs(text, words):
    assert words in rejected(text).reason


@pytest.mark.parametrize("name", ["Heaviside", "Abs", "abs", "sign", "Min", "Max", "Piecewise",
                                  "floor", "ceiling", "DiracDelta", "Mod", "re"])
def test_non_smooth_functions_point_to_the_smooth_helpers(name):
    args = "(t, 0)" if name in ("Min", "Max", "Mod") else "((t, t > 0), (0, True))" \
        if name == "Piecewise" else "(t - 1)"
    reason = rejected(f"0.01*{name}{args}").reason
    assert name in reason
    assert "differentiable four times" in reason and "f_d once" in reason
    assert "smooth_step" in reason and "smooth_ramp" in reason


def test_non_smooth_names_without_a_call():
    assert "differentiable" in rejected("Heaviside").reason


@pytest.mark.parametrize("text", ["9**9**9", "9^9^9", "10**400", "2**(2**40)", "(10**6)**(10**6)",
                                  "exp(exp(1e12))", "1e12*1e12", "10.0**13", "1e400", "10**13",
                                  "1" + "0" * 13, "t*10000000000000", "1" * 1999])
def test_huge_constants_fail_fast_naming_the_limit(text):
    start = time.perf_counter()
    reason = rejected(text).reason
    assert time.perf_counter() - start < 0.5
    assert "MAX_CONSTANT" in reason and "1e+12" in reason


@pytest.mark.parametrize("text, limit", [
    ("t**(10**9)", "MAX_EXPONENT"), ("t**21", "MAX_EXPONENT"), ("(1 + t)**-30", "MAX_EXPONENT"),
    ("(t**20)**20", "MAX_EXPONENT"), ("sqrt((10**12 - 1)/10**12)**(10**9)", "MAX_DIGITS"),
    ("((10**12 - 1)/10**12)**(10**11)", "MAX_DIGITS"), ("(1/3)**400", "MAX_DIGITS"),
    ("0.5**2000", "underflows"),
])
def test_exponent_limits(text, limit):
    start = time.perf_counter()
    assert limit in rejected(text).reason
    assert time.perf_counter() - start < 0.5


def test_size_limits():
    assert "MAX_LENGTH" in rejected("t+" * 1000 + "t").reason
    deep = expressions.MAX_DEPTH + 1
    assert "MAX_DEPTH" in rejected("sin(" * deep + "t" + ")" * deep).reason
    assert "MAX_DEPTH" in rejected("-" * 150 + "t").reason
    terms = "+".join(["(t*t*t*t*t)"] * 60)  # about 600 nodes, 65 deep
    assert "MAX_NODES" in rejected(terms).reason
    assert "MAX_LENGTH" in rejected("(" * 3000).reason


def test_not_real_or_not_finite_at_zero():
    for text in ("log(t)", "sqrt(-1)", "1/t", "sin(t)/t", "asin(2) + t", "(t - 1)**0.5", "log(t - 1)",
                 "tan(pi/2 + t)", "exp(exp(exp(exp(5))))*t", "exp(1000) + t", "t/0"):
        assert "not real and finite at t = 0" in rejected(text).reason, text


def test_derivatives_must_exist_at_zero():
    assert "first derivative" in rejected("sqrt(t)", derivatives=1).reason
    reason = rejected("t**3.5", derivatives=4).reason
    assert "fourth derivative" in reason and "differentiable four times" in reason
    assert parse_expression("scenario.f_d", "t**1.5", derivatives=1) == T ** sp.Float("1.5")
    for bad in (-1, 5, 1.0, True, "4"):
        with pytest.raises(InputError):
            parse_expression(FIELD, "t", derivatives=bad)


@pytest.mark.parametrize("value", [None, True, [1], {"t": 1}, b"t", 1 + 2j, float("nan"), float("inf"),
                                   sp.Symbol("t"), np.array([1.0])])
def test_wrong_types(value):
    with pytest.raises(InputError) as info:
        parse_expression(FIELD, value)
    assert info.value.field == FIELD


def test_too_complex_derivatives_are_input_errors():
    product = "*".join(f"sin({i}*t + 1)" for i in range(1, 61))
    start = time.perf_counter()
    assert "too complex" in rejected(product, derivatives=4).reason
    assert time.perf_counter() - start < BOUND
    assert parse_expression(FIELD, product) is not None  # fine without derivatives


def test_time_limit_counts_the_workers_cpu_not_the_machines_load(monkeypatch):
    """A parse that waits (as its thread does on a loaded machine) but computes little is not rejected;
    one that waits past WALL_LIMIT is."""
    real = expressions._process

    def waiting(seconds):
        def process(*args):
            time.sleep(seconds)            # wall time without CPU time
            return real(*args)
        return process

    monkeypatch.setattr(expressions, "TIME_LIMIT", 0.1)
    monkeypatch.setattr(expressions, "_process", waiting(0.4))
    assert parse_expression(FIELD, "0.0123*sin(pi*t)") == sp.Float("0.0123") * sp.sin(sp.pi * T)
    monkeypatch.setattr(expressions, "WALL_LIMIT", 0.3)
    monkeypatch.setattr(expressions, "_process", waiting(1.0))
    assert "too complex" in rejected("0.0124*sin(pi*t)").reason


def test_time_limit(monkeypatch):
    monkeypatch.setattr(expressions, "TIME_LIMIT", 1e-4)
    text = "0.1*sin(pi*t)*exp(-t/7)*cos(3*t)*tanh(t - 1)*atan(t + 2) + 0.000123*t"
    reason = rejected(text, derivatives=4).reason
    assert "too complex" in reason and "TIME_LIMIT" in reason


def test_nothing_but_input_errors_for_deep_sympy_work():
    # every one of these used to raise (or hang in) something other than a clean InputError
    for text in ("t" + "**t" * 30, "sin(" * 99 + "t" + ")" * 99, "exp(" * 60 + "t" + ")" * 60):
        try:
            expr = parse_expression(FIELD, text, derivatives=4)
        except InputError:
            continue
        assert isinstance(expr, sp.Expr)


# -- scenarios delegate -----------------------------------------------------------------------

def test_scenarios_use_the_grammar():
    with pytest.raises(InputError, match="differentiable"):
        scenarios.Scenario("user", "0.01*Heaviside(t - 1)", "0")
    with pytest.raises(InputError, match="method"):
        scenarios.Scenario("user", "t.subs(t, 1)", "0")
    with pytest.raises(InputError, match="derivative") as info:
        scenarios.Scenario("user", "t**2.5", "0")  # x_d needs four derivatives
    assert info.value.field == "scenario.x_d"
    assert scenarios.Scenario("user", "t**4.5", "t**1.5").f_d == "t**1.5"  # f_d needs one


def test_scenario_with_smooth_helpers_is_finite_for_a_long_run():
    sc = scenarios.Scenario("helpers", "0.01*smooth_step(t, 0.5, 0.05) + 0.02*smooth_ramp(t, 1, 0.01)",
                            "500*smooth_step(t, 0.2, 0.1)")
    times = np.linspace(0.0, 2000.0, 20001)
    with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        s = dict(zip(scenarios.SIGNALS, sc.signals(times)))
    expected = 0.01 * (1 + np.tanh(math.log(999) / 0.05 * (times - 0.525))) / 2 \
        + 0.02 * np.logaddexp(0.0, 2 * math.log(999) / 0.01 * (times - 1.005)) / (2 * math.log(999) / 0.01)
    np.testing.assert_allclose(s["x_d"], expected, rtol=1e-9, atol=1e-14)
    assert s["x_d"][-1] == pytest.approx(0.01 + 0.02 * (2000.0 - 1.005), rel=1e-12)
    assert s["dx_d"][-1] == pytest.approx(0.02, rel=1e-12)
    assert s["f_d"][-1] == pytest.approx(500.0, rel=1e-12)


# -- smooth helpers ---------------------------------------------------------------------------

HELPER_CASES = [(0.5, 0.05), (1.0, 0.1), (-2.0, 3.0), (0.0, 1e-3)]


def _derivative_functions(expr, order=4):
    derivatives = [expr]
    for _ in range(order):
        derivatives.append(sp.diff(derivatives[-1], T))
    return [sp.lambdify(T, d, modules="numpy") for d in derivatives]


@pytest.mark.parametrize("helper", [smooth_step, smooth_ramp])
@pytest.mark.parametrize("t0, duration", HELPER_CASES)
def test_helper_derivatives_match_finite_differences(helper, t0, duration):
    functions = _derivative_functions(helper(T, t0, duration))
    times = t0 + duration * np.linspace(-1.5, 2.5, 41)
    h = duration * 1e-5
    for lower, upper in itertools.pairwise(functions):
        exact = np.asarray(upper(times), dtype=float) * np.ones_like(times)
        central = (np.asarray(lower(times + h), float) - np.asarray(lower(times - h), float)) / (2 * h)
        scale = np.abs(exact).max()
        np.testing.assert_allclose(central, exact, atol=1e-6 * scale)


@pytest.mark.parametrize("t0, duration", HELPER_CASES)
def test_smooth_step_limits_and_residual(t0, duration):
    step = sp.lambdify(T, smooth_step(T, t0, duration), modules="numpy")
    r = expressions.STEP_RESIDUAL
    assert step(t0) == pytest.approx(r, rel=1e-9)
    assert 1 - step(t0 + duration) == pytest.approx(r, rel=1e-6)
    assert step(t0 + duration / 2) == pytest.approx(0.5, abs=1e-12)
    assert step(t0 - duration) == pytest.approx(r**3, rel=0.01)
    assert step(t0 - 20 * duration) < 1e-100 and step(t0 - 1e6) == 0.0
    assert step(t0 + 20 * duration) == 1.0 and step(t0 + 1e6) == 1.0
    values = step(t0 + duration * np.linspace(-3, 4, 701))
    assert np.all(np.diff(values) >= 0) and np.all((values >= 0) & (values <= 1))
    slope = sp.lambdify(T, sp.diff(smooth_step(T, t0, duration), T))
    assert slope(t0 + duration / 2) == pytest.approx(math.log(999) / (2 * duration), rel=1e-12)


@pytest.mark.parametrize("t0, duration", HELPER_CASES)
def test_smooth_ramp_is_the_integral_of_the_step(t0, duration):
    ramp, step = smooth_ramp(T, t0, duration), smooth_step(T, t0, duration)
    slope = sp.diff(ramp, T)
    assert slope.atoms(sp.Function) == step.atoms(sp.Function)  # the same tanh(k (t - t0 - d/2))
    tanh = step.atoms(sp.tanh).pop()
    difference = sp.expand(slope - step)  # a + b tanh(...) with a, b at Float round-off
    assert abs(difference.coeff(tanh)) < 1e-15 and abs(difference.subs(tanh, 0)) < 1e-15
    R = sp.lambdify(T, ramp, modules="numpy")
    dR = sp.lambdify(T, sp.diff(ramp, T), modules="numpy")
    middle = t0 + duration / 2
    assert abs(R(t0 - 50 * duration)) < 1e-12 * (1 + abs(t0) + duration)
    residual = math.log(1 / (1 - expressions.STEP_RESIDUAL)) * duration / (2 * math.log(999))
    assert R(t0) == pytest.approx(residual, rel=1e-6)
    far = middle + 100 * duration
    assert R(far) == pytest.approx(far - middle, rel=1e-12)
    assert dR(far) == pytest.approx(1.0, abs=1e-15)
    assert dR(middle - 100 * duration) == pytest.approx(0.0, abs=1e-15)
    # numeric integral of the step
    grid = t0 + duration * np.linspace(-20, 5, 200001)
    S = sp.lambdify(T, step, modules="numpy")(grid)
    integral = np.concatenate([[0.0], np.cumsum((S[1:] + S[:-1]) / 2 * np.diff(grid))])
    np.testing.assert_allclose(R(grid), integral + R(grid[0]), atol=1e-8 * duration)


@pytest.mark.parametrize("helper", [smooth_step, smooth_ramp])
def test_helpers_do_not_overflow_far_from_the_transition(helper):
    functions = _derivative_functions(helper(T, 1.0, 1e-3))
    times = np.array([-1e6, -1e3, 0.0, 1.0, 2.0, 1e3, 1e6])
    with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        for fn in functions:
            assert np.all(np.isfinite(np.asarray(fn(times), dtype=float) * np.ones_like(times)))
    scalar = [sp.lambdify(T, sp.diff(helper(T, 1.0, 1e-3), T, k), modules="math") for k in range(5)]
    for fn in scalar:
        for x in times:
            assert math.isfinite(fn(float(x)))


def test_helpers_inside_expressions():
    assert parse_expression(FIELD, "0.01*smooth_step(t, 0.5, 0.05)", derivatives=4) == \
        sp.Float("0.01") * smooth_step(T, 0.5, 0.05)
    assert parse_expression(FIELD, "0.02*smooth_ramp(t, 1, 0.1)", derivatives=4) == \
        sp.Float("0.02") * smooth_ramp(T, 1.0, 0.1)
    assert parse_expression(FIELD, "smooth_step(t, 1/2, pi/100)") == smooth_step(T, 0.5, math.pi / 100)
    assert parse_expression(FIELD, "smooth_step(2*t - 1, 0, 1)") == smooth_step(2 * T - 1, 0, 1)


@pytest.mark.parametrize("text, words", [
    ("smooth_step(t, 0.5, 0)", "duration"), ("smooth_step(t, 0.5, -1)", "duration"),
    ("smooth_ramp(t, 0, 1e7)", "duration"), ("smooth_ramp(t, 0, 1e-7)", "duration"),
    ("smooth_step(t, 1e7, 1)", "t0"), ("smooth_step(t, t, 1)", "must be a number"),
    ("smooth_ramp(t, 0, t)", "must be a number"), ("smooth_step(t, sqrt(-1), 1)", "not real"),
    ("smooth_step(t, 1/0, 1)", "not finite"), ("smooth_step(t, duration=1, t0=0)", "keyword"),
    ("smooth_step", "without calling"),
])
def test_helper_arguments_are_validated(text, words):
    assert words in rejected(text).reason


@pytest.mark.parametrize("t0, duration", [(0, 0), (0, -1), (math.nan, 1), (0, math.inf), (1e7, 1),
                                          (0, 1e7), ("a", 1), (None, 1), (True, 1)])
def test_python_helpers_validate(t0, duration):
    for helper in (smooth_step, smooth_ramp):
        with pytest.raises(InputError):
            helper(T, t0, duration)
    with pytest.raises(InputError):
        smooth_step("t", 0, 1)


def test_logcosh():
    x = sp.Symbol("x")
    assert sp.diff(expressions.logcosh(x), x) == sp.tanh(x)
    assert expressions.logcosh(-x) == expressions.logcosh(x) and expressions.logcosh(0) == 0
    assert expressions.logcosh(x).rewrite(sp.log) == sp.log(sp.cosh(x))
    assert float(expressions.logcosh(sp.Float(2000)).evalf()) == pytest.approx(2000 - math.log(2))
    f = sp.lambdify(x, expressions.logcosh(x), modules="numpy")
    np.testing.assert_allclose(f(np.array([-3.0, 0.0, 0.5, 800.0])),
                               [math.log(math.cosh(3.0)), 0.0, math.log(math.cosh(0.5)), 800 - math.log(2)])


# -- properties: only an Expr of t or an InputError, in bounded time ---------------------------

def check_outcome(text, derivatives):
    start = time.perf_counter()
    try:
        expr = parse_expression(FIELD, text, derivatives=derivatives)
    except InputError as error:
        assert error.field == FIELD and "\n" not in error.reason
        outcome = error
    else:
        assert isinstance(expr, sp.Expr) and expr.free_symbols <= {T}
        outcome = expr
    assert time.perf_counter() - start < BOUND
    return outcome


TOKENS = list("t0123456789.e+-*/^(),_ '[]:=<") + [
    "t", "t", "pi", "E", "sin(", "exp(", "log(", "sqrt(", "tanh(", "smooth_step(", "smooth_ramp(",
    "Heaviside(", "Abs(", "**", "9", "1e9", "1e-3", ".subs", "__", "lambda", " if ", "\\", "\n"]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=st.lists(st.sampled_from(TOKENS), max_size=40).map("".join) | st.text(max_size=80),
       derivatives=st.integers(0, 4))
def test_random_text_gives_expression_or_input_error(text, derivatives):
    check_outcome(text, derivatives)


@settings(max_examples=100, deadline=None)
@given(data=st.binary(max_size=120), derivatives=st.integers(0, 4))
def test_random_bytes_give_expression_or_input_error(data, derivatives):
    check_outcome(data.decode("latin-1"), derivatives)


NUMBERS = st.one_of(st.integers(0, 50).map(str), st.integers(0, 10**15).map(str),
                    st.floats(0, 1e14, allow_nan=False).map(repr),
                    st.sampled_from(["0.5", "1e-3", "2.5e2", "1e13"]))
ANY_LEAF = st.one_of(NUMBERS, st.sampled_from(["t", "t", "pi", "E", "x", "'s'", "None", "t.real", "t[0]"]))
SMOOTH_NAMES = ["sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "atan", "asin", "acos"]


def _any_nodes(children):
    return st.one_of(
        st.tuples(st.sampled_from(["-", "+", "not ", "~"]), children).map(lambda p: f"{p[0]}({p[1]})"),
        st.tuples(children, st.sampled_from(["+", "-", "*", "/", "**", "^", "//", "%", "<"]), children)
        .map(lambda p: f"({p[0]}){p[1]}({p[2]})"),
        st.tuples(st.sampled_from(SMOOTH_NAMES + ["Heaviside", "Abs", "Max", "foo", "t.subs", "lambda: 1"]),
                  children).map(lambda p: f"{p[0]}({p[1]})"),
        st.tuples(st.sampled_from(["smooth_step", "smooth_ramp"]), children, NUMBERS, NUMBERS)
        .map(lambda p: f"{p[0]}({p[1]}, {p[2]}, {p[3]})"),
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=st.recursive(ANY_LEAF, _any_nodes, max_leaves=12), derivatives=st.integers(0, 4))
def test_random_ast_gives_expression_or_input_error(text, derivatives):
    check_outcome(text, derivatives)


SMALL_NUMBERS = st.one_of(st.integers(0, 9).map(str), st.sampled_from(["0.5", "2.5", "1e-3", "3.25", "10"]))
SMOOTH_LEAF = st.one_of(SMALL_NUMBERS, st.just("t"), st.just("t"), st.just("pi"), st.just("E"))


def _smooth_nodes(children):
    return st.one_of(
        st.tuples(st.sampled_from(["-", "+"]), children).map(lambda p: f"{p[0]}({p[1]})"),
        st.tuples(children, st.sampled_from(["+", "-", "*", "/"]), children)
        .map(lambda p: f"({p[0]}){p[1]}({p[2]})"),
        st.tuples(children, st.sampled_from(["2", "3", "0.5", "-1"])).map(lambda p: f"({p[0]})**{p[1]}"),
        st.tuples(st.sampled_from(SMOOTH_NAMES), children).map(lambda p: f"{p[0]}({p[1]})"),
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=st.recursive(SMOOTH_LEAF, _smooth_nodes, max_leaves=8))
def test_random_grammar_expressions_equal_sympify(text):
    """Inside the grammar, the result is sympify's, or a rejection for a stated reason only."""
    outcome = check_outcome(text, 0)
    if isinstance(outcome, InputError):
        assert any(words in outcome.reason for words in (
            "not real and finite at t = 0", "not finite", "divides by zero", "not real", "MAX_EXPONENT",
            "MAX_CONSTANT", "MAX_DIGITS", "underflows")), outcome.reason
        return
    reference = sp.sympify(text, locals={"t": T})
    assert sp.srepr(outcome) == sp.srepr(reference)
