"""Scenarios: the paper's cases, symbolic derivatives against independent checks, bad input."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ehss_design.model import scenarios
from ehss_design.errors import InputError
from ehss_design.model.scenarios import SIGNALS, Scenario, case, from_mapping, parse_expression


def test_case2_closed_form_derivatives():
    t = np.linspace(0.0, 3.0, 301)
    s = dict(zip(SIGNALS, case(2).signals(t)))
    w = math.pi
    np.testing.assert_allclose(s["x_d"], 0.05 * np.sin(w * t), atol=1e-15)
    np.testing.assert_allclose(s["dx_d"], 0.05 * w * np.cos(w * t), atol=1e-14)
    np.testing.assert_allclose(s["ddx_d"], -0.05 * w**2 * np.sin(w * t), atol=1e-13)
    np.testing.assert_allclose(s["dddx_d"], -0.05 * w**3 * np.cos(w * t), atol=1e-12)
    np.testing.assert_allclose(s["ddddx_d"], 0.05 * w**4 * np.sin(w * t), atol=1e-12)
    np.testing.assert_allclose(s["f_d"], 1000 + 3500 * np.sin(w * t), atol=1e-9)
    np.testing.assert_allclose(s["df_d"], 3500 * w * np.cos(w * t), atol=1e-9)
    np.testing.assert_allclose(s["delta"], 0.1 * np.sin(w * t), atol=1e-15)


def test_case1_closed_form_derivatives():
    t = np.linspace(0.0, 0.2, 201)
    s = dict(zip(SIGNALS, case("case1").signals(t)))
    np.testing.assert_allclose(s["x_d"], 0.005 * (1 - np.exp(-50 * t)), atol=1e-16)
    for k, name in enumerate(("dx_d", "ddx_d", "dddx_d", "ddddx_d"), start=1):
        np.testing.assert_allclose(s[name], -0.005 * (-50.0) ** k * np.exp(-50 * t), rtol=1e-12)
    np.testing.assert_allclose(s["f_d"], 350 * np.sin(math.pi * t), atol=1e-10)


@settings(max_examples=25, deadline=None)
@given(a=st.floats(-2, 2), w=st.floats(0.1, 5), b=st.floats(-1, 1), c=st.floats(-3, 3))
def test_user_derivatives_match_finite_differences(a, w, b, c):
    """Symbolic derivatives of a user expression against central differences of the signal."""
    sc = Scenario("user", f"{a}*sin({w}*t) + {b}*t**3", f"{c}*cos({w}*t) + 10", "0")
    h = 1e-4
    t = np.linspace(0.3, 1.7, 15)
    rows = {name: i for i, name in enumerate(SIGNALS)}
    for lower, upper in (("x_d", "dx_d"), ("dx_d", "ddx_d"), ("ddx_d", "dddx_d"), ("dddx_d", "ddddx_d"), ("f_d", "df_d")):
        plus = sc.signals(t + h)[rows[lower]]
        minus = sc.signals(t - h)[rows[lower]]
        fd = (plus - minus) / (2 * h)
        exact = sc.signals(t)[rows[upper]]
        scale = 1.0 + np.abs(exact).max()
        np.testing.assert_allclose(fd, exact, atol=1e-5 * scale * (1 + w**3))


@pytest.mark.parametrize("text", ["sin(", "x + t", "__import__('os')", "", "1/t", "foo(t)", "t;1", "log(t)"])
def test_malformed_expressions_are_input_errors(text):
    with pytest.raises(InputError) as info:
        parse_expression("scenario.x_d", text)
    assert info.value.field == "scenario.x_d"


def test_signal_not_finite_on_the_grid():
    sc = Scenario("pole", "1/(t - 0.5)", "0")
    with pytest.raises(InputError, match="not finite"):
        sc.signals(np.array([0.0, 0.25, 0.5]))


def test_from_mapping():
    sc = from_mapping({"x_d": "0.01*sin(2*t)", "f_d": 100})
    assert sc.name == "user" and sc.perturbation == scenarios.PAPER_PERTURBATION
    based = from_mapping({"case": 2, "f_d": "0"})
    assert based.x_d == case(2).x_d and based.f_d == "0"
    assert from_mapping({"case": 1}) == case(1)
    with pytest.raises(InputError, match="unknown key"):
        from_mapping({"x_d": "t", "f_d": "0", "xd": "t"})
    assert from_mapping({"x_d": "t"}).f_d == "0"          # f_d defaults to 0 (the schema's default)
    with pytest.raises(InputError, match="missing"):
        from_mapping({"f_d": "0"})
    with pytest.raises(InputError):
        case(3)


def test_from_args_overrides_a_case():
    sc = scenarios.from_args(f_d="500", base=2)
    assert sc.x_d == case(2).x_d and sc.f_d == "500" and sc.name == "user"


def test_trajectory_and_duration_in_a_table():
    """A [scenario.NAME] with a trajectory table: x_d is the generator's, the scenario its own duration."""
    table = {"trajectory": {"kind": "smooth_step", "amplitude": 0.02, "duration": 0.5, "t0": 0.1},
             "f_d": "100", "duration": 1.5}
    sc = from_mapping(table)
    assert sc.x_d == "0" and sc.duration == 1.5 and sc.trajectory is not None
    t = np.array([0.0, 0.1, 0.35, 0.6, 1.0])
    s = dict(zip(SIGNALS, sc.signals(t)))
    np.testing.assert_allclose(s["x_d"][[0, 1, 3, 4]], [0.0, 0.0, 0.02, 0.02], atol=1e-15)
    assert s["x_d"][2] == pytest.approx(0.01, rel=1e-12)            # the midpoint of a symmetric step
    np.testing.assert_allclose(s["f_d"], 100.0)
    scalar = sc.scalar_functions()
    for k, name in enumerate(SIGNALS[:5]):
        np.testing.assert_allclose([scalar[k](x) for x in t], s[name], rtol=1e-12, atol=1e-12)
    with pytest.raises(InputError, match="not both"):
        from_mapping({"x_d": "t", **table})
    with pytest.raises(InputError, match="duration"):
        from_mapping({"x_d": "t", "duration": -1.0})
