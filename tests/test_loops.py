"""The python-control I/O systems (design.loops): wiring against a hand-wired right-hand side, signal
names, separation on the nominal model, and the loop broken at the plant input."""

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.design import Design, bsmc, ladrc, loops, observers, pid, registry
from ehss_design.design.bsmc import PAPER_GAINS as BSMC, error_dynamics_matrix
from ehss_design.design.observers import CFOGains, ESOGains, error_statespace
from ehss_design.design.pid import PAPER_GAINS as PID
from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.scenarios import SIGNALS, Scenario, case

DESIGN = Design.paper()
PLANT = DESIGN.plant
JC = jerk_coefficients(PLANT)


def plant_args(plant=PLANT):
    return (plant.m, plant.A, plant.B, plant.beta_e, plant.V_t, plant.C_t, plant.k_t, plant.P_s,
            jerk_coefficients(plant).R1)


def observer_gains(controller):
    """The observer part of the paper design's gains, as CFOGains / ESOGains."""
    values = DESIGN.gains(controller).values
    cls = CFOGains if controller == "cfo" else ESOGains
    return cls(**{k: values[k] for k in cls.__dataclass_fields__})


def hand_rhs(controller, x, w, t=0.0, delta=None, plant=PLANT):
    """Closed-loop right-hand side wired by hand from the equation functions (no python-control, no registry).

    ``x`` = [x_p, v, P_L, z...]; ``w`` = [x_d, dx_d, ddx_d, dddx_d, f_d].
    """
    jc = jerk_coefficients(plant)
    x_p, v, P_L = x[:3]
    x_d, dx_d, ddx_d, dddx_d, f_d = w
    x3 = plant_equations.plant_acceleration(v, P_L, f_d, plant.m, plant.A, plant.B)
    if controller == "pid":
        u = pid.pid_control(x_p, v, x_d, dx_d, x[3], PID.kp, PID.ki, PID.kd)
        ctrl_rates = [x_d - x_p]
    elif controller == "ladrc":
        g = DESIGN.gains("ladrc").values
        z = x[3:7]
        u = ladrc.control_law(*z, x_d, dx_d, ddx_d, dddx_d, g["kp"], g["kv"], g["ka"], jc.R2, 0.0, 0.0, 1.0)
        ctrl_rates = ladrc.eso_derivatives(*z, x_p, u, g["beta1"], g["beta2"], g["beta3"], g["beta4"], jc.R2,
                                           0.0, 0.0, 1.0)
    else:
        gains = observer_gains(controller)
        z = x[3:7]
        if controller == "cfo":
            f_hat = observers.cfo_estimate(*z, x_p, v, x3, gains.l1, gains.l2, gains.l3)
        else:
            f_hat = z[3]
        u = bsmc.bsmc_control(x_p, v, x3, x_d, dx_d, ddx_d, dddx_d, f_hat, BSMC.k1, BSMC.k2, BSMC.k3,
                              BSMC.c1, BSMC.c2, jc.R1, jc.R2)
        if controller == "cfo":
            ctrl_rates = observers.cfo_derivatives(*z, x_p, v, x3, u, gains.l1, gains.l2, gains.l3,
                                                   gains.filter_gain, jc.R1, jc.R2)
        else:
            ctrl_rates = observers.eso_derivatives(*z, x_p, v, u, gains.le1, gains.le2, gains.le3, gains.le4,
                                                   jc.R1, jc.R2)
    plant_rates = plant_equations.plant_derivatives(x_p, v, P_L, u, f_d, 0.0 if delta is None else delta(t),
                                                    *plant_args(plant))
    return np.array([*plant_rates, *ctrl_rates]), u


def random_state(rng, controller):
    n = 4 if controller == "pid" else 7
    scale = np.array([1e-3, 1e-2, 1e5] + ([1e-3, 1e-2, 1.0, 1e4] if controller != "pid" else [1e-4]))
    return rng.normal(size=n) * scale[:n]


@pytest.fixture(scope="module", params=["cfo", "eso", "pid", "ladrc"])
def loop(request):
    return request.param, loops.closed_loop(DESIGN, request.param)


def test_every_registered_controller_is_covered():
    assert set(registry.names()) == {"cfo", "eso", "pid", "ladrc"}


def test_signal_names(loop):
    controller, cl = loop
    assert list(cl.input_labels) == ["x_d", "dx_d", "ddx_d", "dddx_d", "f_d"]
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
        if controller == "ladrc":
            assert out["f_hat"] == pytest.approx(x[6] - JC.R1 * x[4], rel=1e-12)


def test_perturbed_plant_rhs():
    delta = lambda t: 0.1 * math.sin(math.pi * t)  # noqa: E731
    sys = loops.plant_system(PLANT, perturbation=delta)
    rng = np.random.default_rng(2)
    for t in (0.0, 0.3, 1.7):
        x = rng.normal(size=3) * [1e-3, 1e-2, 1e5]
        w = rng.normal(size=2) * [1.0, 300.0]
        expected = plant_equations.plant_derivatives(*x, *w, 0.1 * math.sin(math.pi * t), *plant_args())
        assert_allclose(sys.dynamics(t, x, w), expected, rtol=1e-13)
        y = sys.output(t, x, w)
        assert y[2] == pytest.approx((PLANT.A * x[2] - PLANT.B * x[1] - w[1]) / PLANT.m, rel=1e-12)
    with pytest.raises(InputError, match="perturbation"):
        loops.plant_system(PLANT, perturbation=0.1)


@pytest.mark.parametrize("controller", ["cfo", "eso"])
def test_separation_on_nominal_model(controller):
    """On the nominal jerk model (f_u = 0) the closed-loop eigenvalues are exactly the observer poles
    together with the poles of the derived BSMC error dynamics M (separation principle)."""
    cl = loops.closed_loop(DESIGN, controller, plant_model="nominal")
    lin = control.linearize(cl, np.zeros(cl.nstates), np.zeros(cl.ninputs))
    designed = np.concatenate([error_statespace(observer_gains(controller)).poles(),
                               np.linalg.eigvals(error_dynamics_matrix(BSMC))])
    # compare characteristic polynomials (the repeated observer poles are ill-conditioned as roots)
    got = np.poly(np.linalg.eigvals(lin.A))
    want = np.poly(designed)
    assert_allclose(got.real, want.real, rtol=1e-6)


@pytest.mark.parametrize("controller", ["pid", "eso", "cfo", "ladrc"])
def test_linearised_physical_loop_at_rest_is_stable(controller):
    """Every registered controller of the paper's design: the loop on eqs (1)-(3), linearised at rest, is Hurwitz."""
    cl = loops.closed_loop(DESIGN, controller)
    lin = control.linearize(cl, np.zeros(cl.nstates), np.zeros(cl.ninputs))
    assert np.linalg.eigvals(lin.A).real.max() < 0


def test_open_loop_at_input_closes_to_closed_loop():
    rng = np.random.default_rng(4)
    for controller in registry.names():
        cl = loops.closed_loop(DESIGN, controller)
        ol = loops.open_loop_at_input(DESIGN, controller)
        assert list(ol.input_labels)[0] == "u_p"
        x = random_state(rng, controller) * 0.0
        w = np.zeros(5)
        A_cl = control.linearize(cl, x, w).A
        lin = control.linearize(ol, x, np.zeros(6))
        iu = list(ol.output_labels).index("u")
        A_from_ol = lin.A + lin.B[:, :1] @ lin.C[iu:iu + 1]
        assert_allclose(A_from_ol, A_cl, rtol=1e-6, atol=1e-6 * np.abs(A_cl).max())


def test_saturation_limits_u():
    cl = loops.closed_loop(DESIGN, "pid", u_max=0.5)
    x = np.array([0.0, 0.0, 0.0, 0.0])
    w = np.array([1.0, 0.0, 0.0, 0.0, 0.0])      # 1 m step: kp e = 550 V, clipped
    out = dict(zip(cl.output_labels, cl.output(0.0, x, w)))
    assert out["u"] == 0.5


def test_bad_input():
    with pytest.raises(InputError, match="controller"):
        loops.closed_loop(DESIGN, "lqr")
    with pytest.raises(InputError, match="pattern"):
        Design.from_dict({"observer": {"pattern": "bessel"}})
    with pytest.raises(InputError, match="u_max"):
        loops.controller_system("cfo", DESIGN.gains("cfo"), DESIGN.nominal_model, u_max=-1.0)
    with pytest.raises(InputError, match="gains"):
        loops.controller_system("cfo", DESIGN.gains("eso"), DESIGN.nominal_model)
    with pytest.raises(InputError, match="plant_model"):
        loops.closed_loop(DESIGN, "cfo", plant_model="linear")


@pytest.mark.parametrize("scenario", [case(1), case(2), Scenario("c", "0", "0", "0.1*cos(t)"),
                                      Scenario("s", "0", "0", "0.3*sin(2*t)")])
def test_perturbation_read_from_the_scenario(scenario):
    """scenario_response gives the loop the scenario's own delta(t) (Section 4's 0.1 sin(pi t) for both
    cases); any smooth delta(t) is accepted, not only a sine."""
    loop, response = loops.scenario_response(DESIGN, "cfo", scenario, [0.0, 1e-3])
    delta = scenario.scalar_functions()[SIGNALS.index("delta")]
    rng = np.random.default_rng(7)
    for t in (0.0, 0.4, 1.3):
        x = random_state(rng, "cfo")
        w = rng.normal(size=5) * np.array([1e-3, 1e-2, 1.0, 10.0, 500.0])
        expected, _ = hand_rhs("cfo", x, w, t=t, delta=delta)
        assert_allclose(loop.dynamics(t, x, w), expected, rtol=1e-12, atol=0)
    if scenario in (case(1), case(2)):
        assert delta(0.5) == pytest.approx(0.1)
