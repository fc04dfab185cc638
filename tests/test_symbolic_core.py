"""The derived plant and observer equations against independent numeric evaluation."""

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

from ehss_design import PlantParameters
from ehss_design.model import plant as plant_equations, symbolic
from ehss_design.design.observers import design_gains, error_statespace
from ehss_design.model.jerk_form import jerk_coefficients

positive = st.floats(0.5, 2.0)


@settings(max_examples=30, deadline=None)
@given(scale=st.lists(positive, min_size=8, max_size=8),
       v=st.floats(-0.5, 0.5), P_L=st.floats(-5e6, 5e6), u=st.floats(-5, 5), f_d=st.floats(-2e3, 2e3))
def test_jerk_form_matches_finite_difference_of_physical_model(scale, v, P_L, u, f_d):
    """dddx_p from the derived R1, R2, phi, F equals d/dt of eq (1) along eqs (1)-(3)."""
    base = PlantParameters()
    p = PlantParameters(**{k: val * s for (k, val), s in zip(base.to_dict().items(), scale)})
    form = symbolic.derive_plant()
    subs = {symbolic.SYMBOLS[k]: val for k, val in p.to_dict().items() if k in symbolic.SYMBOLS}
    # the physical model: x3 = (A P_L - B v - f_d)/m, differentiate with the chain rule
    dxp, dv, dP = plant_equations.plant_derivatives(0.0, v, P_L, u, f_d, 0.0, m=p.m, A=p.A, B=p.B, beta_e=p.beta_e,
                                               V_t=p.V_t, C_t=p.C_t, k_t=p.k_t, P_s=p.P_s, R1=0.0)
    df_d = 123.0
    jerk_physical = (p.A * dP - p.B * dv - df_d) / p.m
    x2, df_sym = sp.Symbol("x2", real=True), sp.Symbol("df_d", real=True)
    jerk_derived = form.R1 * x2 + form.R2 * symbolic.u + form.F
    value = float(jerk_derived.subs(subs).subs({x2: v, symbolic.P_L: P_L, symbolic.u: u,
                                                 symbolic.f_d: f_d, df_sym: df_d}))
    if abs(P_L) >= p.P_s:
        return
    assert value == pytest.approx(jerk_physical, rel=1e-9, abs=1e-6)


def test_numeric_coefficients_agree_with_sympy():
    c = jerk_coefficients()
    assert c.R1 == pytest.approx(float(symbolic.derive_plant().numeric(PlantParameters())["R1"]))
    p = PlantParameters()
    # the hydraulic natural frequency is the magnitude of the linearised actuator poles
    A = np.array([[-p.B / p.m, p.A / p.m], [-4 * p.beta_e * p.A / p.V_t, -4 * p.beta_e * p.C_t / p.V_t]])
    poles = np.linalg.eigvals(A)
    assert c.natural_frequency == pytest.approx(abs(poles[0]), rel=1e-9)
    assert c.damping_ratio == pytest.approx(-poles[0].real / abs(poles[0]), rel=1e-9)


@pytest.mark.parametrize("observer", ["cfo", "eso"])
@pytest.mark.parametrize("pattern,poles", [
    ("paper", [-1, -1, -4, -4]),
    ("equal", [-1, -1, -1, -1]),
    ("butterworth", list(np.exp(1j * np.pi * np.array([5, 7, 9, 11]) / 8))),
])
@pytest.mark.parametrize("bandwidth", [10.0, 450.0, 2000.0])
def test_placed_gains_put_the_error_poles_where_asked(observer, pattern, poles, bandwidth):
    """Coefficients of det(sI - A) (numpy) against the polynomial of the target poles.

    Coefficients, not roots: a fourfold root moves by eps**(1/4) under rounding.
    """
    A = error_statespace(design_gains(observer, bandwidth, pattern)).A
    got = np.poly(A).real
    want = np.poly(np.array(poles) * bandwidth).real
    scale = bandwidth ** np.arange(5)
    np.testing.assert_allclose(got / scale, want / scale, rtol=1e-9, atol=1e-9)
