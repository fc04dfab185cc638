"""Designed eigenvalues (the loop around the nominal jerk model, linearised) against independent computations.

References: the observer error system (:func:`ehss_design.design.observers.error_statespace`)
and the law's tracking poles (:func:`ehss_design.design.bsmc.tracking_poles`) for the
observer-based BSMC controllers; LADRC's loop around its own design model (a triple
integrator with ``b0 = R2``) for its ``omega_o``, ``omega_c`` poles; the PID loop
matrix written out by hand.
"""

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis import closed_loop
from ehss_design.design import Design, bsmc, loops, observers

PAPER = Design.paper()
DESIGNS = {
    "paper": PAPER,
    "butterworth_300": PAPER.with_values({"observer.bandwidth": 300.0, "observer.pattern": "butterworth"}),
    "equal_bsmc_bandwidth": PAPER.with_values({"observer.pattern": "equal", "bsmc.bandwidth": 30.0}),
}


def _observer_gains(design, controller):
    values = design.gains(controller).values
    if controller == "cfo":
        return observers.CFOGains(values["l1"], values["l2"], values["l3"], values["filter_gain"])
    return observers.ESOGains(values["le1"], values["le2"], values["le3"], values["le4"])


def _polynomial_close(actual, expected, rtol=1e-8):
    """Characteristic polynomials compared coefficient by coefficient, relative to the largest term of each
    power at the roots' scale (robust for the repeated poles of the paper's pattern)."""
    a, e = np.real(np.poly(actual)), np.real(np.poly(expected))
    scale = max(abs(z) for z in expected)
    weights = scale ** np.arange(len(e))
    assert_allclose(a / weights, e / weights, rtol=0, atol=rtol)


@pytest.mark.parametrize("design", list(DESIGNS))
@pytest.mark.parametrize("controller", ["cfo", "eso"])
def test_designed_eigenvalues_are_observer_and_tracking_poles(design, controller):
    d = DESIGNS[design]
    designed = closed_loop.designed_eigenvalues(d, controller)
    law = bsmc.BSMCGains(**{k: d.gains(controller).values[k] for k in bsmc.LAW_GAINS})
    expected = list(observers.error_statespace(_observer_gains(d, controller)).poles()) + bsmc.tracking_poles(law)
    assert len(designed) == len(expected) == 7
    _polynomial_close(designed, expected)
    # a 4-fold pole (pattern "equal") moves by ~eps^(1/4) under round-off: eigenvalues to 1e-3, the polynomial to 1e-8
    assert_allclose(np.sort_complex(np.array(designed)), np.sort_complex(np.array(expected)), rtol=1e-3)


def test_paper_designed_eigenvalues_are_unchanged():
    """The previous report's designed eigenvalues (observer poles + law poles) for CFO-BSMC and ESO-BSMC."""
    previous = [-2099.9897560463714, -1800.0, -1800.0, -450.0, -450.0, -200.0, -50.01024395362856]
    for controller in ("cfo", "eso"):
        d = closed_loop.designed_eigenvalues(PAPER, controller)
        assert_allclose(sorted(z.real for z in d), previous, rtol=1e-6)
        assert max(abs(z.imag) for z in d) < 1e-3


def _ladrc_design_model_loop(design):
    """LADRC around its own design model dddx1 = b0 u (total disturbance 0), b0 = R2."""
    R2 = design.nominal_model.R2
    plant = control.ss([[0, 1, 0], [0, 0, 1], [0, 0, 0]], [[0, 0], [0, 0], [R2, 0]], np.eye(3), np.zeros((3, 2)),
                       inputs=["u", "f_d"], outputs=["x1", "x2", "x3"], states=["x1", "x2", "x3"], name="model")
    block = loops.controller_system("ladrc", design.gains("ladrc"), design.nominal_model)
    return control.interconnect([plant, block], inplist=loops.CLOSED_LOOP_INPUTS, outlist=["x1", "u", "f_hat"],
                                inputs=loops.CLOSED_LOOP_INPUTS, outputs=["x1", "u", "f_hat"])


@pytest.mark.parametrize("bandwidths", [(450.0, 45.0), (200.0, 50.0), (1000.0, 80.0)])
def test_ladrc_poles_on_its_design_model_are_omega_o_and_omega_c(bandwidths):
    wo, wc = bandwidths
    d = PAPER.with_values({"ladrc.observer_bandwidth": wo, "ladrc.bandwidth": wc, "ladrc.order": 3})
    loop = _ladrc_design_model_loop(d)
    A = np.asarray(control.linearize(loop, np.zeros(loop.nstates), np.zeros(loop.ninputs)).A)
    _polynomial_close(np.linalg.eigvals(A), [-wo] * 4 + [-wc] * 3, rtol=1e-9)


def test_ladrc_designed_eigenvalues_on_the_nominal_jerk_model():
    """Around (7) LADRC's ESO must also absorb R1 x2, whose hydraulic mode sqrt(-R1) = 1780 rad/s lies far above
    omega_o: the loop is not the designed one, and (like PID) unstable on (7); the physical plant's damping
    (phi P_L) makes it stable. The reported designed eigenvalues say so. (With the observer at the paper's
    450 rad/s; the default puts it above the resonance.)"""
    below = PAPER.with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.bandwidth": 45.0, "ladrc.order": 3})
    r = closed_loop.analyze_closed_loop(below, "ladrc", sampling=False)
    R1 = PAPER.nominal_model.R1
    assert not r.designed_stable and r.stable
    fast = max(r.designed_eigenvalues, key=lambda z: abs(z.imag))
    assert fast.real > 0 and abs(fast.imag) == pytest.approx(math.sqrt(-R1), rel=0.01)
    lin = closed_loop.designed_eigenvalues(below, "ladrc")
    assert_allclose(np.sort_complex(np.array(lin)), np.sort_complex(np.array(r.designed_eigenvalues)))


def test_pid_designed_eigenvalues_by_hand():
    """[x1, x2, x3, integral]: dx3 = R1 x2 + R2 (kp (-x1) + ki int + kd (-x2)), d int = -x1."""
    g = PAPER.gains("pid").values
    R1, R2 = PAPER.nominal_model
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [-R2 * g["kp"], R1 - R2 * g["kd"], 0, R2 * g["ki"]],
                  [-1, 0, 0, 0]], dtype=float)
    _polynomial_close(closed_loop.designed_eigenvalues(PAPER, "pid"), np.linalg.eigvals(A), rtol=1e-9)
