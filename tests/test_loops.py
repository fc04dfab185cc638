"""The python-control I/O systems: wiring against a hand-wired right-hand side, signal names,
separation on the nominal model, and the loop broken at the plant input."""

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.model import dynamics
from ehss_design.design import iosys
from ehss_design.design.bsmc import error_dynamics_matrix
from ehss_design.errors import InputError
from ehss_design.design.observers import design_gains, error_statespace
from ehss_design.model.parameters import BSMCGains, PIDGains, PlantParameters
from ehss_design.model.plant import jerk_coefficients

PLANT = PlantParameters()
JC = jerk_coefficients(PLANT)
BSMC = BSMCGains()
PID = PIDGains()


def plant_args(plant=PLANT):
    return (plant.m, plant.A, plant.B, plant.beta_e, plant.V_t, plant.C_t, plant.k_t, plant.P_s,
            jerk_coefficients(plant).R1)


def hand_rhs(controller, x, w, t=0.0, amplitude=0.0, frequency=math.pi, plant=PLANT):
    """Closed-loop right-hand side wired by hand from the dynamics functions (no python-control).

    ``x`` = [x_p, v, P_L, z1..z4] (or [x_p, v, P_L, integral]); ``w`` = [xd, dxd, ddxd, dddxd, f_d].
    """
    jc = jerk_coefficients(plant)
    x_p, v, P_L = x[:3]
    xd, dxd, ddxd, dddxd, f_d = w
    x3 = dynamics.plant_acceleration(v, P_L, f_d, plant.m, plant.A, plant.B)
    if controller == "pid":
        u = dynamics.pid_control(x_p, v, xd, dxd, x[3], PID.kp, PID.ki, PID.kd)
        ctrl_rates = [xd - x_p]
    else:
        gains = design_gains(controller, 450.0, "paper")
        z = x[3:7]
        if controller == "cfo":
            f_hat = dynamics.cfo_estimate(*z, x_p, v, x3, gains.l1, gains.l2, gains.l3)
        else:
            f_hat = z[3]
        u = dynamics.bsmc_control(x_p, v, x3, xd, dxd, ddxd, dddxd, f_hat, BSMC.k1, BSMC.k2, BSMC.k3,
                                  BSMC.c1, BSMC.c2, jc.R1, jc.R2)
        if controller == "cfo":
            ctrl_rates = dynamics.cfo_derivatives(*z, x_p, v, x3, u, gains.l1, gains.l2, gains.l3,
                                                  gains.filter_gain, jc.R1, jc.R2)
        else:
            ctrl_rates = dynamics.eso_derivatives(*z, x_p, v, u, gains.le1, gains.le2, gains.le3, gains.le4,
                                                  jc.R1, jc.R2)
    delta = amplitude * math.sin(frequency * t)
    plant_rates = dynamics.plant_derivatives(x_p, v, P_L, u, f_d, delta, *plant_args(plant))
    return np.array([*plant_rates, *ctrl_rates]), u


def random_state(rng, controller):
    n = 4 if controller == "pid" else 7
    scale = np.array([1e-3, 1e-2, 1e5] + ([1e-3, 1e-2, 1.0, 1e4] if controller != "pid" else [1e-4]))
    return rng.normal(size=n) * scale[:n]


@pytest.fixture(scope="module", params=["cfo", "eso", "pid"])
def loop(request):
    return request.param, iosys.closed_loop(request.param)


def test_signal_names(loop):
    controller, cl = loop
    assert list(cl.input_labels) == ["xd", "dxd", "ddxd", "dddxd", "f_d"]
    assert list(cl.output_labels) == ["x1", "x2", "x3", "u", "f_hat", "P_L"]
    assert list(cl.state_labels)[:3] == ["plant_x_p", "plant_v", "plant_P_L"]
    assert cl.nstates == (4 if controller == "pid" else 7)


def test_closed_loop_rhs_matches_hand_wiring(loop):
    controller, cl = loop
    rng = np.random.default_rng(11)
    for _ in range(5):
        x = random_state(rng, controller)
        w = rng.normal(size=5) * np.array([1e-3, 1e-2, 1.0, 10.0, 500.0])
        expected, u = hand_rhs(controller, x, w)
        assert_allclose(cl.dynamics(0.0, x, w), expected, rtol=1e-12, atol=0)
        out = dict(zip(cl.output_labels, cl.output(0.0, x, w)))
        assert out["u"] == pytest.approx(u, rel=1e-12)
        assert out["P_L"] == x[2]
        if controller == "pid":
            assert out["f_hat"] == 0.0


def test_perturbed_plant_rhs():
    sys = iosys.plant_system(PLANT, perturbation_amplitude=0.1, perturbation_frequency=math.pi)
    rng = np.random.default_rng(2)
    for t in (0.0, 0.3, 1.7):
        x = rng.normal(size=3) * [1e-3, 1e-2, 1e5]
        w = rng.normal(size=2) * [1.0, 300.0]
        expected = dynamics.plant_derivatives(*x, *w, 0.1 * math.sin(math.pi * t), *plant_args())
        assert_allclose(sys.dynamics(t, x, w), expected, rtol=1e-13)
        y = sys.output(t, x, w)
        assert y[2] == pytest.approx((PLANT.A * x[2] - PLANT.B * x[1] - w[1]) / PLANT.m, rel=1e-12)


@pytest.mark.parametrize("controller", ["cfo", "eso"])
def test_separation_on_nominal_model(controller):
    """On the nominal jerk model (f_u = 0) the closed-loop eigenvalues are exactly the observer poles
    together with the poles of the derived BSMC error dynamics M (separation principle)."""
    cl = iosys.closed_loop(controller, plant_model="nominal")
    lin = control.linearize(cl, np.zeros(cl.nstates), np.zeros(cl.ninputs))
    gains = design_gains(controller, 450.0, "paper")
    designed = np.concatenate([error_statespace(gains).poles(), np.linalg.eigvals(error_dynamics_matrix(BSMC))])
    # compare characteristic polynomials (the repeated observer poles are ill-conditioned as roots)
    got = np.poly(np.linalg.eigvals(lin.A))
    want = np.poly(designed)
    assert_allclose(got.real, want.real, rtol=1e-6)


def test_open_loop_at_input_closes_to_closed_loop():
    rng = np.random.default_rng(4)
    for controller in ("cfo", "pid"):
        cl = iosys.closed_loop(controller)
        ol = iosys.open_loop_at_input(controller)
        assert list(ol.input_labels)[0] == "u_p"
        x = random_state(rng, controller) * 0.0
        w = np.zeros(5)
        A_cl = control.linearize(cl, x, w).A
        lin = control.linearize(ol, x, np.zeros(6))
        iu = list(ol.output_labels).index("u")
        A_from_ol = lin.A + lin.B[:, :1] @ lin.C[iu:iu + 1]
        assert_allclose(A_from_ol, A_cl, rtol=1e-6, atol=1e-6 * np.abs(A_cl).max())


def test_saturation_limits_u():
    cl = iosys.closed_loop("pid", u_max=0.5)
    x = np.array([0.0, 0.0, 0.0, 0.0])
    w = np.array([1.0, 0.0, 0.0, 0.0, 0.0])      # 1 m step: kp e = 550 V, clipped
    out = dict(zip(cl.output_labels, cl.output(0.0, x, w)))
    assert out["u"] == 0.5


def test_bad_input():
    with pytest.raises(InputError, match="controller"):
        iosys.closed_loop("lqr")
    with pytest.raises(InputError, match="pattern"):
        iosys.closed_loop("cfo", pattern="bessel")
    with pytest.raises(InputError, match="u_max"):
        iosys.bsmc_system(u_max=-1.0)
    with pytest.raises(InputError, match="gains"):
        iosys.cfo_system(design_gains("eso", 450.0))


def test_sinusoidal_perturbation_read_from_the_scenario():
    """Section 4's delta = 0.1 sin(pi t) for both cases; other forms are refused."""
    from ehss_design.model.scenarios import Scenario, case
    for number in (1, 2):
        amplitude, frequency = iosys.sinusoidal_perturbation(case(number))
        assert amplitude == pytest.approx(0.1) and frequency == pytest.approx(math.pi)
    assert iosys.sinusoidal_perturbation(Scenario("z", "0", "0", "0")) == (0.0, math.pi)
    assert iosys.sinusoidal_perturbation(Scenario("s", "0", "0", "0.3*sin(2*t)")) == pytest.approx((0.3, 2.0))
    with pytest.raises(InputError, match="perturbation"):
        iosys.sinusoidal_perturbation(Scenario("c", "0", "0", "0.1*cos(t)"))
