"""LADRC of order 1, 2 and 3 against derivations written here, and against pyadrc's discrete ADRC.

Independent of the toolkit's code path:

* Gao's gains per order from the binomial expansion of ``(s + w)^m`` (written
  out here), and ``b0`` per order from the hand model of
  ``tests/test_ladrc_default.py`` (``R1``, ``R2`` derived there from eqs 1-3);
* the phase margin from a hand-built ``(n + 1)``-state ESO and the hand
  linearisation of the plant at rest (no unused slots, no registry);
* Case 2's mean error of order 1 from scipy's LSODA on the hand-written loop;
* pyadrc 0.6.1's ``StateSpace`` (Herbst's discrete ADRC: the integrator
  chain sampled by ZOH, a current observer with its poles at ``exp(-w_o
  Ts)``, ``Kp = w_c`` or ``w_c^2, 2 w_c``): a different discretisation of the
  same continuous controller, so in closed loop with the exact model its step
  response and the toolkit's sampled LADRC's converge to each other as ``Ts``
  shrinks, to first order.
"""

import math

import numpy as np
import pyadrc          # the test extra (pyproject.toml): the comparison runs, it is not skipped
import pytest
import scipy.integrate
import scipy.linalg

from ehss_design.analysis.closed_loop import analyze_closed_loop
from ehss_design.design import Design, ladrc, registry
from ehss_design.design.discrete import METHODS, discretize_with_gains
from ehss_design.errors import InputError
from ehss_design.simulation import simulate
from test_ladrc_default import P, hand_model  # noqa: E402  (tests/ is on sys.path, as for test_safety)

PAPER = Design.paper()
OMEGA_H = math.sqrt(-hand_model()[0])


def binomial_gains(order, wo, wc):
    """``(beta_1..beta_{n+1})`` of ``(s + w_o)^(n+1)`` and ``(k_0..k_{n-1})`` of ``(s + w_c)^n`` (low power first)."""
    beta = [math.comb(order + 1, i) * wo ** i for i in range(1, order + 2)]
    law = [math.comb(order, j) * wc ** (order - j) for j in range(order)]
    return beta, law


def hand_b0(order, wo):
    R1, R2 = hand_model()
    return {1: -R2 / R1, 2: R2 * wo / abs(R1 + wo ** 2), 3: R2}[order]


def hand_phase_margin(order, wo, wc) -> float:
    """PM [deg] of the loop broken at the valve input: hand plant at rest, hand ``(n + 1)``-state ESO and law."""
    k = 4.0 * P.beta_e / P.V_t
    Ap = np.array([[0, 1, 0], [0, -P.B / P.m, P.A / P.m], [0, -k * P.A, -k * P.C_t]])
    Bp = np.array([0, 0, k * P.k_t * math.sqrt(P.P_s)])
    Cp = np.array([1.0, 0, 0])
    b0 = hand_b0(order, wo)
    beta, law = binomial_gains(order, wo, wc)
    n = order + 1
    Ae = np.diag(np.ones(n - 1), 1)                         # z_i' = z_{i+1}; z_n' = f (+ b0 u); f' = 0
    Le = np.array(beta)
    Be = np.zeros(n)
    Be[order - 1] = b0
    K = np.array(law + [1.0]) / b0                           # u = -K z (reference zero)
    Ak = Ae - np.outer(Le, np.eye(n)[0]) - np.outer(Be, K)

    def loop(wi):
        s = 1j * wi
        plant = Cp @ np.linalg.solve(s * np.eye(3) - Ap, Bp)
        return K @ np.linalg.solve(s * np.eye(n) - Ak, Le) * plant

    w = np.logspace(0, 6, 30001)
    mag = np.abs([loop(wi) for wi in w])
    margins = []
    for i in np.nonzero(np.diff(np.sign(mag - 1.0)))[0]:
        lo, hi = w[i], w[i + 1]
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if (abs(loop(mid)) - 1.0) * (mag[i] - 1.0) > 0 else (lo, mid)
        margins.append(180.0 + math.degrees(np.angle(loop(lo))))
    return min(margins, key=abs)


def ladrc_design(order, wo, wc):
    return PAPER.with_values({"ladrc.order": order, "ladrc.observer_bandwidth": wo, "ladrc.bandwidth": wc})


@pytest.mark.parametrize("order", [1, 2, 3])
def test_gains_are_gaos_and_b0_the_models(order):
    wo, wc = 450.0, 45.0
    g = ladrc_design(order, wo, wc).gains("ladrc")
    beta, law = binomial_gains(order, wo, wc)
    slots = ladrc.SLOTS[order]
    expected = dict.fromkeys(("beta1", "beta2", "beta3", "beta4", "kp", "kv", "ka"), 0.0)
    expected.update({f"beta{slot + 1}": b for slot, b in zip(slots, beta)})
    expected.update(dict(zip(("kp", "kv", "ka"), law)))
    for name, value in expected.items():
        assert g.values[name] == pytest.approx(value, rel=1e-12, abs=0.0), name
    assert g.values["b0"] == pytest.approx(hand_b0(order, wo), rel=1e-9)
    assert [g.values[f"s{i}"] for i in (1, 2, 3)] == [float(i == order) for i in (1, 2, 3)]
    assert g.provenance["structure"]["order"] == order


def test_order_1s_b0_is_the_flow_gain_over_the_area_up_to_damping_and_leakage():
    flow_over_area = P.k_t * math.sqrt(P.P_s) / P.A
    assert ladrc_design(1, 450.0, 45.0).gains("ladrc").values["b0"] == pytest.approx(flow_over_area, rel=0.01)


@pytest.mark.parametrize("order,wo,wc,low,high", [
    (1, 450.0, 45.0, 60.0, 70.0),      # the "64 deg" on the integrator approximation
    (2, 450.0, 45.0, 60.0, 80.0),
    (3, 450.0, 45.0, 5.5, 6.5),        # the badly specified baseline
])
def test_phase_margin_against_the_hand_loop(order, wo, wc, low, high):
    pm = hand_phase_margin(order, wo, wc)
    assert low < pm < high
    toolkit = analyze_closed_loop(ladrc_design(order, wo, wc), "ladrc", sampling=())
    assert toolkit.stable
    assert toolkit.margins.phase_margin_deg == pytest.approx(pm, abs=0.05)


@pytest.mark.parametrize("order", [1, 2])
def test_unused_slots_decay_and_leave_the_designed_poles(order):
    """The controller's own poles: the ESO's ``-w_o`` (n + 1 times) and ``-beta1`` for each unused slot."""
    g = ladrc_design(order, 450.0, 45.0).gains("ladrc")
    lin = registry.linear_part("ladrc", g, PAPER.nominal_model)
    poly = np.poly(lin.A)
    expected = np.poly([-450.0] * (order + 1) + [-g.values["beta1"]] * (3 - order))
    np.testing.assert_allclose(poly, expected, rtol=1e-9)


def test_the_rule_picks_the_order_from_where_the_observer_is():
    assert PAPER.gains("ladrc").provenance["structure"]["order"] == 3          # 3 omega_h: above
    for wo, order in ((450.0, 1), (0.5 * OMEGA_H, 1), (0.51 * OMEGA_H, 3), (OMEGA_H, 3)):
        g = PAPER.with_values({"ladrc.observer_bandwidth": wo}).gains("ladrc")
        assert g.provenance["structure"]["order"] == order, wo
        assert g.provenance["structure"]["order_from"] != "ladrc.order"
    given = PAPER.with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.order": 3}).gains("ladrc")
    assert given.provenance["structure"] == {**given.provenance["structure"], "order": 3, "order_from": "ladrc.order"}


@pytest.mark.parametrize("value", [0, 4, 2.5, "three", True, -1])
def test_a_bad_order_is_one_line_naming_the_field(value):
    with pytest.raises(InputError) as info:
        PAPER.with_values({"ladrc.order": value}).gains("ladrc")
    message = str(info.value)
    assert "ladrc.order" in message and "\n" not in message


@pytest.mark.slow
def test_case2_mean_error_of_order_1_against_the_hand_simulation():
    """Order 1 at 450/45 rad/s: the issue's "about 9e-6 m", from LSODA on the hand-written loop."""
    wo, wc = 450.0, 45.0
    R1, R2 = hand_model()
    b0 = -R2 / R1
    (b1, b2), (kp,) = binomial_gains(1, wo, wc)
    k = 4.0 * P.beta_e / P.V_t
    pi = math.pi

    def rhs(t, x):
        xp, v, pl, z1, z2 = x
        xd, dxd = 0.05 * math.sin(pi * t), 0.05 * pi * math.cos(pi * t)
        fd, delta = 1000 + 3500 * math.sin(pi * t), 0.1 * math.sin(pi * t)
        u = (kp * (xd - z1) + dxd - z2) / b0
        flow = P.k_t * u * math.sqrt(max(P.P_s - math.copysign(1.0, u) * pl, 0.0))
        dpl = k * (flow - P.A * v - P.C_t * pl) + delta * ((P.m / P.A) * R1 * v + k * flow)
        e = xp - z1
        return [v, (P.A * pl - P.B * v - fd) / P.m, dpl, z2 + b0 * u + b1 * e, b2 * e]

    t = np.arange(100001) * 1e-4
    sol = scipy.integrate.solve_ivp(rhs, (0.0, 10.0), [0, 0, 1000 / P.A, 0, 0], method="LSODA", t_eval=t,
                                    rtol=1e-9, atol=[1e-12, 1e-10, 1e-2, 1e-12, 1e-8])
    assert sol.success
    hand = float(np.mean(np.abs(sol.y[0] - 0.05 * np.sin(pi * t))))
    assert 5e-6 < hand < 1.5e-5
    assert simulate(ladrc_design(1, wo, wc), "ladrc", "case2").metrics.mae == pytest.approx(hand, rel=2e-3)


# ----------------------------------------------------------------------------- pyadrc's discrete ADRC

def _chain_zoh(order, gain, period):
    """The exact sampled model ``x^(n) = gain u + d`` (``u``, ``d`` held): ``x+ = Phi x + Gamma [u, d]``."""
    A = np.diag(np.ones(order - 1), 1)
    B = np.zeros((order, 2))
    B[order - 1] = [gain, 1.0]
    block = np.zeros((order + 2, order + 2))
    block[:order, :order], block[:order, order:] = A * period, B * period
    phi = scipy.linalg.expm(block)
    return phi[:order, :order], phi[:order, order:]


def _step_responses(order, method, period, wo=450.0, wc=45.0, b0=2.0, gain=3.0, d=0.5):
    """Unit-step responses of pyadrc's and the toolkit's sampled LADRC on ``x^(n) = gain u + d`` (b0 wrong by 1.5)."""
    steps = int(round(12.0 / wc / period))
    Phi, Gamma = _chain_zoh(order, gain, period)
    theirs = pyadrc.StateSpace(order, period, b0, wc, wo / wc)
    x, u, y_theirs = np.zeros(order), 0.0, []
    for _ in range(steps):
        y_theirs.append(x[0])
        u = theirs(x[0], u, 1.0)
        x = Phi @ x + Gamma @ [u, d]
    gains = ladrc.gains(wo, wc, order, b0)
    ours = discretize_with_gains("ladrc", gains, (-1.0, 1.0), period, method)
    reference = (1.0, 0.0, 0.0, 0.0)
    x, y_ours = np.zeros(order), []
    z = ours.initial_state((0.0, 0.0, 0.0), reference)
    for _ in range(steps):
        y_ours.append(x[0])
        u, _, _, z = ours.step(z, (x[0], x[1] if order > 1 else 0.0, 0.0), reference)
        x = Phi @ x + Gamma @ [u, d]
    return np.array(y_theirs), np.array(y_ours), theirs, gains


@pytest.mark.parametrize("order", [1, 2])
def test_pyadrc_designs_the_same_law_and_observer_poles(order):
    _, _, theirs, gains = _step_responses(order, "zoh", 1e-3)
    if order == 1:
        assert theirs.Kp == pytest.approx(gains["kp"], rel=1e-12)
    else:
        assert (theirs.Kp, theirs.Kd) == (pytest.approx(gains["kp"], rel=1e-12), pytest.approx(gains["kv"], rel=1e-12))
    # pyadrc's observer poles are exp(-w_o Ts), (n + 1) times: where the toolkit's zoh puts its ESO's
    ours = discretize_with_gains("ladrc", gains, (-1.0, 1.0), 1e-3, "zoh")
    expected = np.poly([math.exp(-450.0 * 1e-3)] * (order + 1))
    np.testing.assert_allclose(np.poly(theirs.oA), expected, rtol=1e-9, atol=1e-12)
    used = [i for i in ladrc.SLOTS[order]]
    np.testing.assert_allclose(np.poly(ours.Ad[np.ix_(used, used)]), expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("order", [1, 2])
def test_closed_loop_step_converges_to_pyadrcs_at_first_order(order, method):
    """Both discretise one continuous controller: the step responses' largest difference falls about tenfold per
    decade of ``Ts`` (first order), and is below 0.5 % of the step at 1e-4 s (b0 wrong by 1.5, a load)."""
    coarse = np.max(np.abs(np.subtract(*_step_responses(order, method, 1e-3)[:2])))
    fine = np.max(np.abs(np.subtract(*_step_responses(order, method, 1e-4)[:2])))
    assert fine < 5e-3, (coarse, fine)
    assert fine < 0.2 * coarse, (coarse, fine)
    theirs, ours = _step_responses(order, method, 1e-4)[:2]
    assert abs(theirs[-1] - 1.0) < 1e-3 and abs(ours[-1] - 1.0) < 1e-3        # both reject the load and the b0 error
