"""The public linearised plant and loop at an operating point, against closed forms and the full analysis."""

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis.closed_loop import analyze_closed_loop, linearized_loop, linearized_plant
from ehss_design.design import Design
from ehss_design.errors import InputError

PAPER = Design.paper()


def _closed_form(p):
    """Eqs (1)-(3) linearised by hand at rest with P_L = 0 and u = 0 (the valve flow's P_L-slope vanishes at u = 0)."""
    k = 4 * p.beta_e / p.V_t
    A = np.array([[0.0, 1.0, 0.0], [0.0, -p.B / p.m, p.A / p.m], [0.0, -k * p.A, -k * p.C_t]])
    B = np.array([[0.0, 0.0], [0.0, -1.0 / p.m], [k * p.k_t * math.sqrt(p.P_s), 0.0]])
    C = np.vstack([np.eye(3)[:2], A[1], np.eye(3)[2]])
    D = np.vstack([np.zeros((2, 2)), B[1], np.zeros((1, 2))])
    return A, B, C, D


@pytest.mark.parametrize("design", [PAPER, PAPER.with_values({"plant.m": 3000.0, "plant.C_t": 0.0})],
                         ids=["paper", "heavy_no_leakage"])
def test_linearized_plant_at_rest_is_the_hand_linearisation(design):
    plant = linearized_plant(design, "cfo", load=0.0)
    assert list(plant.state_labels) == ["x_p", "v", "P_L"] and list(plant.input_labels) == ["u", "f_d"]
    assert list(plant.output_labels) == ["x1", "x2", "x3", "P_L"]
    for got, want in zip((plant.A, plant.B, plant.C, plant.D), _closed_form(design.plant)):
        scale = np.maximum(np.abs(want).max(axis=1, keepdims=True), 1.0)   # row by row: rows differ by 1e11
        assert_allclose(np.asarray(got) / scale, want / scale, rtol=0, atol=1e-9)


def test_linearized_plant_under_load_holds_the_force_balance():
    """At f_d0 = 1000 N the linearised force balance still reads m dv = A dP_L - B dv - df_d (eq 1 is linear)."""
    p = PAPER.plant
    plant = linearized_plant(PAPER, load=1000.0)
    assert_allclose(np.asarray(plant.A)[1], [0.0, -p.B / p.m, p.A / p.m], rtol=1e-9)
    assert_allclose(np.asarray(plant.B)[1], [0.0, -1.0 / p.m], rtol=1e-9)
    # the flow gain falls with the load pressure: k_t sqrt(P_s - |P_L0|) (the command holds the load)
    P_L0 = 1000.0 / p.A
    k = 4 * p.beta_e / p.V_t
    assert float(plant.B[2, 0]) == pytest.approx(k * p.k_t * math.sqrt(p.P_s - P_L0), rel=1e-3) or \
        float(plant.B[2, 0]) == pytest.approx(k * p.k_t * math.sqrt(p.P_s + P_L0), rel=1e-3)


@pytest.mark.parametrize("controller", ["cfo", "pid"])
def test_linearized_loop_is_the_analysis_loop(controller):
    loop = linearized_loop(PAPER, controller)
    analysis = analyze_closed_loop(PAPER, controller, sampling=False)
    assert isinstance(loop, control.TransferFunction)
    w = np.logspace(-2, 6, 17)
    assert_allclose(loop(1j * w), analysis.loop(1j * w), rtol=1e-10)
    # closing it (negative feedback) gives the closed loop's eigenvalues
    closed_poles = np.roots(np.polyadd(loop.den[0][0], loop.num[0][0]))
    assert_allclose(np.sort_complex(closed_poles), np.sort_complex(np.array(analysis.eigenvalues)), rtol=1e-5)


def test_linearized_functions_refuse_a_bad_load():
    with pytest.raises(InputError, match="load"):
        linearized_plant(PAPER, load=1e12)
    with pytest.raises(InputError, match="load"):
        linearized_loop(PAPER, "cfo", load=math.nan)
