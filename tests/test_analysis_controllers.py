"""analyze_closed_loop for any registered controller: LADRC, and controllers registered here.

The test controllers (a PD with a first-order filtered derivative, and the same with a
tanh-limited proportional term) are registered by a fixture and unregistered after.
References: central differences of the closed loop, the PD loop matrix written out by
hand around the nominal jerk model.
"""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis import closed_loop
from ehss_design.design import Design, loops, registry
from ehss_design.design.registry import Controller

#: The paper's design with LADRC at its earlier 450/45 rad/s (the numbers below are of it).
PAPER = Design.paper().with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.bandwidth": 45.0, "ladrc.order": 3})
PD_GAINS = {"kp": 550.0, "kd": 0.2, "wf": 2000.0}


def pd_output(z, y, r, g, m):
    """``u = kp (x_d - x1) + kd (dx_d - wf (x1 - xf))``: the derivative from the first-order filter state ``xf``."""
    return g.kp * (r.x_d - y.x1) + g.kd * (r.dx_d - g.wf * (y.x1 - z[0])), 0.0


def pd_rates(z, y, r, u, g, m):
    return (g.wf * (y.x1 - z[0]),)


def pd_tanh_output(z, y, r, g, m):
    u, _ = pd_output(z, y, r, g, m)
    p = g.kp * (r.x_d - y.x1)
    return g.limit * math.tanh(p / g.limit) + (u - p), 0.0


@pytest.fixture(scope="module")
def pd():
    registry.register(Controller(
        name="pd_test", label="PD (test)", description="PD with a filtered derivative, registered by a test",
        states=("xf",), gain_names=tuple(PD_GAINS), output=pd_output, rates=pd_rates,
        design_gains=lambda design: (dict(PD_GAINS), {"law": {"method": "explicit"}}),
        estimates_disturbance=False, order=200))
    try:
        yield closed_loop.analyze_closed_loop(PAPER, "pd_test")
    finally:
        registry.unregister("pd_test")
    assert "pd_test" not in registry.names()


@pytest.fixture(scope="module")
def pd_tanh():
    registry.register(Controller(
        name="pd_tanh_test", label="PD-tanh (test)", description="PD with a tanh-limited P term, by a test",
        states=("xf",), gain_names=tuple(PD_GAINS) + ("limit",), output=pd_tanh_output, rates=pd_rates,
        design_gains=lambda design: ({**PD_GAINS, "limit": 5.0}, {}), estimates_disturbance=False, order=201))
    try:
        yield closed_loop.analyze_closed_loop(PAPER, "pd_tanh_test")
    finally:
        registry.unregister("pd_tanh_test")


def _jacobian_eigenvalues(controller, op):
    cl = loops.closed_loop(PAPER, controller)
    x0, w0 = op.xeq, op.ueq
    scale = np.array([1e-3, 1e-2, 1e5] + [1e-3] * (cl.nstates - 3))
    cols = []
    for j in range(x0.size):
        e = np.zeros_like(x0)
        e[j] = 1e-5 * scale[j]
        cols.append((cl.dynamics(0.0, x0 + e, w0) - cl.dynamics(0.0, x0 - e, w0)) / (2 * e[j]))
    return np.sort_complex(np.linalg.eigvals(np.array(cols).T))


@pytest.mark.slow
def test_registered_pd_controller(pd):
    assert pd.controller == "pd_test" and pd.settings["label"] == "PD (test)"
    assert_allclose(np.sort_complex(np.array(pd.eigenvalues)), _jacobian_eigenvalues("pd_test", pd.operating_point),
                    rtol=1e-5)
    assert pd.stable and pd.margins.nyquist_stable
    assert pd.checks == {} and pd.settings["gains"] == PD_GAINS
    assert set(pd.sampling) == {"euler", "foh", "tustin", "zoh"} and pd.max_sampling_period_s > 0
    json.dumps(pd.to_dict(), allow_nan=False)


@pytest.mark.slow
def test_registered_pd_designed_eigenvalues_by_hand(pd):
    """[x1, x2, x3, xf] around (7): dx3 = R1 x2 + R2 (-kp x1 - kd wf (x1 - xf)), dxf = wf (x1 - xf)."""
    R1, R2 = PAPER.nominal_model
    kp, kd, wf = PD_GAINS.values()
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [-R2 * (kp + kd * wf), R1, 0, R2 * kd * wf], [wf, 0, 0, -wf]])
    assert_allclose(np.sort_complex(np.array(pd.designed_eigenvalues)), np.sort_complex(np.linalg.eigvals(A)),
                    rtol=1e-7)


@pytest.mark.slow
def test_registered_nonlinear_controller_is_linearised_without_sampled_check(pd_tanh, pd):
    """tanh is linearised at the point (slope 1 at 0): the same eigenvalues as the PD; no discrete controller."""
    assert pd_tanh.settings["controller_linear"] is False and pd_tanh.settings["sampling_methods"] == []
    assert pd_tanh.sampling is None and pd_tanh.max_sampling_period_s is None
    assert_allclose(np.sort_complex(np.array(pd_tanh.eigenvalues)), np.sort_complex(np.array(pd.eigenvalues)),
                    rtol=1e-6)


@pytest.mark.slow
def test_ladrc_analysis():
    r = closed_loop.analyze_closed_loop(PAPER, "ladrc")
    assert r.settings["gains"]["beta4"] == pytest.approx(450.0 ** 4) and r.settings["gains"]["kp"] == pytest.approx(45.0 ** 3)
    assert_allclose(np.sort_complex(np.array(r.eigenvalues)), _jacobian_eigenvalues("ladrc", r.operating_point),
                    rtol=1e-5)
    assert r.stable and r.margins.nyquist_stable and r.checks == {}
    assert set(r.sampling) == {"euler", "foh", "tustin", "zoh"}
    # its dominant pair is lightly damped: PM 6.1 deg, Ms 9.4 near 1.46 rad/s
    dominant = r.eigenvalues[-1]
    assert -0.1 < dominant.real < 0 and abs(dominant.imag) == pytest.approx(1.46, rel=0.01)
    assert r.margins.phase_margin_deg == pytest.approx(6.1, abs=0.05)
    assert r.margins.sensitivity_peak_frequency == pytest.approx(abs(dominant.imag), rel=0.01)


def test_analyze_all_defaults_to_every_registered_controller(monkeypatch):
    calls = []
    monkeypatch.setattr(closed_loop, "analyze_closed_loop", lambda design, c, **kw: calls.append((c, kw)) or c)
    out = closed_loop.analyze_all(PAPER, sampling=False, load=10.0)
    assert list(out) == list(registry.names()) == [c for c, _ in calls]
    assert all(kw == {"load": 10.0, "min_phase_margin_deg": None, "sampling": False} for _, kw in calls)
    assert list(closed_loop.analyze_all(PAPER, ["pid", registry.get("cfo")])) == ["pid", "cfo"]
