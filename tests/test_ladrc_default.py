"""LADRC's default on the paper's design, against a derivation written here from the physics (not the toolkit's).

The plant is eqs (1)-(3) written out by hand (rigid body, load-pressure
dynamics, the valve's sqrt flow law, Section 4's perturbation of the jerk
form), ``R1`` and ``R2`` are derived here from them, and LADRC is Gao's:
``beta = 4 w_o, 6 w_o^2, 4 w_o^3, w_o^4`` and ``kp, kv, ka = w_c^3, 3 w_c^2,
3 w_c``. From these:

* the phase margin of the loop broken at the valve input, from the hand
  linearisation at rest and the controller's transfer function on a dense
  frequency grid (crossovers refined by bisection);
* Case 2's mean tracking error, from scipy's LSODA on the hand-written
  nonlinear loop (rtol 1e-9).

The toolkit's default rule must put the observer above the resonance and give
the same numbers; and the badly specified LADRC (third order with the observer
at 450 rad/s, below the resonance) keeps its 6.1 deg. (Orders 1 and 2:
``tests/test_ladrc_orders.py``.)
"""

import math

import numpy as np
import pytest
import scipy.integrate

from ehss_design.analysis.closed_loop import analyze_closed_loop
from ehss_design.design import Design
from ehss_design.simulation import simulate

PAPER = Design.paper()
P = PAPER.plant


def hand_model():
    """``R1``, ``R2`` of the jerk form in ``(x2, P_L)`` at ``P_L = 0`` (eq 1 differentiated, eqs 1-3 substituted).

    ``dddx = (A dP_L - B ddx - df_d) / m`` with ``ddx = (A P_L - B v - f_d) / m`` and ``dP_L = k (Q - A v -
    C_t P_L)``: the velocity's coefficient is ``-k A^2 / m + B^2 / m^2``, the command's ``k A dQ/du / m``.
    """
    k = 4.0 * P.beta_e / P.V_t
    R1 = -k * P.A ** 2 / P.m + (P.B / P.m) ** 2
    R2 = k * P.A * P.k_t * math.sqrt(P.P_s) / P.m             # dQ/du at P_L = 0, through A/m
    return R1, R2


def gao(wo, wc):
    return (4 * wo, 6 * wo ** 2, 4 * wo ** 3, wo ** 4), (wc ** 3, 3 * wc ** 2, 3 * wc)


def hand_phase_margin(wo, wc) -> float:
    """PM [deg] of L = -C(s) P(s), P from u to x1 (linearised at rest, f_d = 0), C from x1 to u (r = 0)."""
    k = 4.0 * P.beta_e / P.V_t
    Ap = np.array([[0, 1, 0], [0, -P.B / P.m, P.A / P.m], [0, -k * P.A, -k * P.C_t]])
    Bp = np.array([0, 0, k * P.k_t * math.sqrt(P.P_s)])
    Cp = np.array([1.0, 0, 0])
    _, b0 = hand_model()
    beta, (kp, kv, ka) = gao(wo, wc)
    Ae = np.diag([1.0, 1.0, 1.0], 1)                        # z1' = z2, z2' = z3, z3' = z4 (+ b0 u), z4' = 0
    Le = np.array(beta)
    Be = np.array([0, 0, b0, 0])
    K = np.array([kp, kv, ka, 1.0]) / b0                    # u = -K z (reference zero)
    Ak = Ae - np.outer(Le, [1, 0, 0, 0]) - np.outer(Be, K)  # z' = (Ae - L C - Be K) z + L x1
    w = np.logspace(0, 6, 60001)

    def loop(wi):
        s = 1j * wi
        plant = Cp @ np.linalg.solve(s * np.eye(3) - Ap, Bp)
        controller = -K @ np.linalg.solve(s * np.eye(4) - Ak, Le)
        return -controller * plant

    values = np.array([loop(wi) for wi in w])
    mag = np.abs(values)
    margins = []
    for i in np.nonzero(np.diff(np.sign(mag - 1.0)))[0]:
        lo, hi = w[i], w[i + 1]
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if (abs(loop(mid)) - 1.0) * (mag[i] - 1.0) > 0:
                lo = mid
            else:
                hi = mid
        margins.append(180.0 + math.degrees(np.angle(loop(lo))))
    return min(margins, key=abs)


def hand_case2_mae(wo, wc, duration=10.0) -> float:
    """E_MAE of the hand-written nonlinear loop on Case 2 (x_d = 0.05 sin(pi t), f_d = 1000 + 3500 sin(pi t),
    delta = 0.1 sin(pi t)), sampled every 1e-4 s as the toolkit's metrics are."""
    R1, R2 = hand_model()
    (b1, b2, b3, b4), (kp, kv, ka) = gao(wo, wc)
    k = 4.0 * P.beta_e / P.V_t
    pi = math.pi

    def rhs(t, x):
        xp, v, pl, z1, z2, z3, z4 = x
        x_d, dx_d, ddx_d, dddx_d = 0.05 * math.sin(pi * t), 0.05 * pi * math.cos(pi * t), \
            -0.05 * pi ** 2 * math.sin(pi * t), -0.05 * pi ** 3 * math.cos(pi * t)
        fd, delta = 1000 + 3500 * math.sin(pi * t), 0.1 * math.sin(pi * t)
        u = (kp * (x_d - z1) + kv * (dx_d - z2) + ka * (ddx_d - z3) + dddx_d - z4) / R2
        flow = P.k_t * u * math.sqrt(max(P.P_s - math.copysign(1.0, u) * pl, 0.0))
        dpl = k * (flow - P.A * v - P.C_t * pl) + delta * ((P.m / P.A) * R1 * v + k * flow)
        e = xp - z1
        return [v, (P.A * pl - P.B * v - fd) / P.m, dpl,
                z2 + b1 * e, z3 + b2 * e, z4 + R2 * u + b3 * e, b4 * e]

    t = np.arange(int(round(duration / 1e-4)) + 1) * 1e-4
    sol = scipy.integrate.solve_ivp(rhs, (0.0, duration), [0, 0, 1000 / P.A, 0, 0, 0, 0], method="LSODA",
                                    t_eval=t, rtol=1e-9, atol=[1e-12, 1e-10, 1e-2, 1e-12, 1e-10, 1e-7, 1e-3])
    assert sol.success
    return float(np.mean(np.abs(sol.y[0] - 0.05 * np.sin(pi * t))))


def test_the_hand_model_is_the_toolkits_nominal_model():
    R1, R2 = hand_model()
    model = PAPER.nominal_model
    assert model.R1 == pytest.approx(R1, rel=1e-9) and model.R2 == pytest.approx(R2, rel=1e-9)


def test_the_default_puts_the_observer_above_the_resonance():
    prov = PAPER.gains("ladrc").provenance
    omega_h = math.sqrt(-hand_model()[0])
    assert prov["observer"]["bandwidth"] == pytest.approx(3 * omega_h, rel=1e-12)
    assert prov["law"]["bandwidth"] == pytest.approx(0.3 * omega_h, rel=1e-12)


def test_phase_margin_of_the_default_against_the_hand_derivation():
    prov = PAPER.gains("ladrc").provenance
    wo, wc = prov["observer"]["bandwidth"], prov["law"]["bandwidth"]
    pm = hand_phase_margin(wo, wc)
    assert 40.0 < pm < 50.0                      # an engineer would accept it (the issue: 6 deg before)
    toolkit = analyze_closed_loop(PAPER, "ladrc", sampling=()).margins.phase_margin_deg
    assert toolkit == pytest.approx(pm, abs=0.05)


def test_the_observer_below_the_resonance_keeps_its_six_degrees():
    pm = hand_phase_margin(450.0, 45.0)
    assert pm == pytest.approx(6.1, abs=0.05)
    slow = PAPER.with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.bandwidth": 45.0, "ladrc.order": 3})
    assert analyze_closed_loop(slow, "ladrc", sampling=()).margins.phase_margin_deg == pytest.approx(pm, abs=0.05)


@pytest.mark.slow
def test_case2_mean_error_of_the_default_against_the_hand_simulation():
    prov = PAPER.gains("ladrc").provenance
    wo, wc = prov["observer"]["bandwidth"], prov["law"]["bandwidth"]
    hand = hand_case2_mae(wo, wc)
    toolkit = simulate(PAPER, "ladrc", "case2").metrics.mae
    assert toolkit == pytest.approx(hand, rel=2e-3)
    assert hand < 2e-5                               # 4.2 cm before: within an order of CFO-BSMC's 1.76e-6 m
