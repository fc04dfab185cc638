"""The sampled-data check runs the design's discrete controller: checked against python-control's sampling.

References: :func:`control.sample_system` of the controller's exact linear part
(:func:`ehss_design.design.registry.linear_part`) and of the linearised plant, wired
by hand; the continuous loop as ``Ts -> 0``; the previous report's numbers.
"""

import math
import warnings

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis import closed_loop, margins, sampled
from ehss_design.analysis.linearize import linearize_scaled, operating_point
from ehss_design.design import Design, loops, registry

#: The paper's design with LADRC at its earlier 450/45 rad/s (the numbers below are of it).
PAPER = Design.paper().with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.bandwidth": 45.0, "ladrc.order": 3})
CONTROLLERS = ("cfo", "eso", "pid", "ladrc")


@pytest.fixture(scope="module")
def points():
    out = {}
    for c in CONTROLLERS:
        cl = loops.closed_loop(PAPER, c)
        out[c] = operating_point(cl, PAPER.plant, 0.0)
    return out


def _continuous_controller(c):
    lin = registry.linear_part(c, PAPER.gains(c), PAPER.nominal_model)
    return lin, control.ss(lin.A, lin.B, np.eye(lin.A.shape[0]), np.zeros((lin.A.shape[0], lin.B.shape[1])))


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("Ts", [1e-5, 1e-4, 1e-3])
def test_discrete_controller_agrees_with_sample_system(points, controller, Ts):
    """The check's controller (design.discrete.discretize) = control.sample_system(..., "zoh") of the linear part."""
    loop = sampled.sampled_loop(PAPER, controller, points[controller], "zoh")
    dc = loop.discrete_controller(Ts)
    lin, ss = _continuous_controller(controller)
    ref = control.sample_system(ss, Ts, method="zoh")
    assert_allclose(np.sort_complex(np.linalg.eigvals(dc.Ad)), np.sort_complex(np.linalg.eigvals(ref.A)),
                    rtol=1e-9, atol=1e-12)
    assert_allclose(dc.Ad, ref.A, rtol=1e-8, atol=1e-10 * np.abs(ref.A).max())
    assert_allclose(dc.Bd, ref.B, rtol=1e-8, atol=1e-10 * np.abs(ref.B).max())
    assert_allclose(dc.C, lin.C) and assert_allclose(dc.D, lin.D)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_tustin_and_euler_poles(points, controller):
    Ts = 1e-4
    _, ss = _continuous_controller(controller)
    tustin = sampled.sampled_loop(PAPER, controller, points[controller], "tustin").discrete_controller(Ts)
    ref = control.sample_system(ss, Ts, method="tustin")
    assert_allclose(np.sort_complex(np.linalg.eigvals(tustin.Ad)), np.sort_complex(np.linalg.eigvals(ref.A)),
                    rtol=1e-9, atol=1e-12)
    euler = sampled.sampled_loop(PAPER, controller, points[controller], "euler").discrete_controller(Ts)
    assert_allclose(euler.Ad, np.eye(ss.nstates) + np.asarray(ss.A) * Ts)


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("Ts", [1e-5, 2e-4])
def test_sampled_closed_loop_wired_by_hand(points, controller, Ts):
    """Plant and controller sampled by control.sample_system and wired explicitly: same closed-loop eigenvalues."""
    op = points[controller]
    psys = loops.plant_system(PAPER.plant)
    xp = [op.states["plant_x_p"], op.states["plant_v"], op.states["plant_P_L"]]
    plin = linearize_scaled(psys, xp, [op.control, op.load_force])
    plant = control.sample_system(control.ss(plin.A, plin.B[:, :1], plin.C[:3], np.zeros((3, 1))), Ts, "zoh")
    lin, ss = _continuous_controller(controller)
    K = control.sample_system(ss, Ts, method="zoh")
    Ap, Bp, Cp = (np.asarray(m) for m in (plant.A, plant.B, plant.C))
    Ak, Bk = np.asarray(K.A), np.asarray(K.B)
    n, m = Ap.shape[0], Ak.shape[0]
    # u_k = C_u z_k + D_u y_k;  z_{k+1} = Ak z_k + Bk [y_k, 0, u_k];  x_{k+1} = Ap x_k + Bp u_k
    Cu, Du = lin.C[0], lin.D[0, :3]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Ap + np.outer(Bp[:, 0], Du @ Cp)
    M[:n, n:] = np.outer(Bp[:, 0], Cu)
    M[n:, :n] = Bk[:, :3] @ Cp + np.outer(Bk[:, 7], Du @ Cp)
    M[n:, n:] = Ak + np.outer(Bk[:, 7], Cu)
    loop = sampled.sampled_loop(PAPER, controller, op, "zoh")
    assert_allclose(np.sort_complex(np.linalg.eigvals(loop.closed(Ts))), np.sort_complex(np.linalg.eigvals(M)),
                    rtol=1e-7, atol=1e-9)


def test_sampled_phase_margin_tends_to_the_continuous_one(points):
    """Own unit-circle sweep -> the continuous 76.79 deg as Ts -> 0; control.stability_margins on the same
    discrete loop (polynomials in z, poles crowding at z = 1) gives 44.9 deg at Ts = 1e-5 s: not used."""
    loop = sampled.sampled_loop(PAPER, "cfo", points["cfo"], "zoh")
    continuous = closed_loop.analyze_closed_loop(PAPER, "cfo", sampling=False).margins.phase_margin_deg
    pm = [margins.sampled_phase_margin(loop.loop(Ts)) for Ts in (1e-7, 1e-6, 1e-5)]
    assert pm[0] == pytest.approx(continuous, abs=0.05)
    assert abs(pm[0] - continuous) < abs(pm[1] - continuous) < abs(pm[2] - continuous) < 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pc = control.stability_margins(loop.loop(1e-5))[1]
    assert abs(pc - pm[2]) > 10.0


def test_sampled_phase_margin_closed_form():
    """L(z) = K Ts/(z - 1) (a sampled integrator): |L| = 1 where 2 sin(w Ts/2) = K Ts, PM = 90 - w Ts/2 [deg]."""
    K, Ts = 50.0, 1e-3
    L = control.ss([[1.0]], [[Ts]], [[K]], [[0.0]], Ts)
    w = 2 / Ts * math.asin(K * Ts / 2)
    assert margins.sampled_phase_margin(L) == pytest.approx(90.0 - math.degrees(w * Ts / 2), abs=1e-8)


@pytest.mark.slow
def test_paper_sampling_numbers_are_unchanged():
    """The previous report's longest stable periods (zoh) and periods keeping 30 deg, at the paper's design."""
    previous = {"cfo": (3.390575640377731e-4, 2.6625205518193424e-4), "eso": (7.507377963740642e-4, None),
                "pid": (0.1306071031239167, 0.09733773809039202)}
    for c, (tmax, tpm) in previous.items():
        r = closed_loop.analyze_closed_loop(PAPER.with_values({"simulation.discretization": "zoh"}), c,
                                            sampling=("zoh",))
        check = r.sampling["zoh"]
        assert check.method == "zoh" and r.sampling_method == "zoh"
        assert r.max_sampling_period_s == pytest.approx(tmax, rel=1e-9)
        if tpm is None:
            assert check.max_period_for_phase_margin_s is None
        else:
            assert check.max_period_for_phase_margin_s == pytest.approx(tpm, rel=1e-9)


@pytest.mark.slow
def test_design_discretization_selects_the_reported_method(points):
    design = PAPER.with_values({"simulation.discretization": "tustin"})
    r = closed_loop.analyze_closed_loop(design, "pid", sampling=("zoh", "tustin"))
    assert r.sampling_method == "tustin" and r.max_sampling_period_s == r.sampling["tustin"].max_stable_period_s
    r = closed_loop.analyze_closed_loop(design, "pid", sampling=("zoh",))
    assert r.max_sampling_period_s is None and set(r.sampling) == {"zoh"}


def test_balancing_a_plant_whose_scalings_pass_2_to_the_63_is_silent_and_keeps_its_eigenvalues():
    """scipy's matrix_balance casts scalings above 2^63 to int for its permutation (a harmless RuntimeWarning
    that reached tune's output); _balanced keeps it out and the eigenvalues are the plant's."""
    A = np.array([[0.0, 1e30, 0.0], [1e-30, 0.0, 1.0], [0.0, 0.0, -1.0]])
    plant = control.ss(A, np.ones((3, 1)), np.ones((1, 3)), 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        balanced = sampled._balanced(plant)
    assert np.sort_complex(np.linalg.eigvals(balanced.A)) == pytest.approx(np.sort_complex(np.linalg.eigvals(A)))
    assert np.abs(balanced.A).max() < 1e3
