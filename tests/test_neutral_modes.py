"""Modes the valve command does not reach: found by a controllability decomposition, set aside by the verdict.

A symmetric two-chamber cylinder at rest behind a centred valve (u = 0, P1 = P2) has a line of
equilibria: moving both pressures together changes no flow and no force, so the closed loop has an
eigenvalue at exactly zero that no controller moves. The verdict is on the other eigenvalues.
"""
import control
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ehss_design.analysis.closed_loop import NEUTRAL_MATCH_RATIO, analyze_closed_loop
from ehss_design.analysis.linearize import conserved_directions
from ehss_design.design import loops
from ehss_design.design.designs import Design

SYMMETRIC = {"plant": {"stroke": 0.02}, "actuator": {"model": "two_chamber"}}
SINGLE_ROD = {"plant": {"stroke": 0.2}, "actuator": {"model": "two_chamber"},
              "cylinder": {"type": "single_rod", "area_ratio": 0.6, "dead_volume_1": 4e-5, "dead_volume_2": 4e-5}}


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 7), k=st.integers(1, 2), decades=st.floats(0.0, 8.0))
def test_conserved_directions_are_the_left_null_space_of_A_B_in_any_units(seed, n, k, decades):
    # build [A, B] with a known left null space W (W A = 0, W B = 0), then give the states
    # units of wildly different sizes (x' = D x), as a two-chamber plant's metres and pascals
    k = min(k, n - 1)
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(k, n))
    P = np.eye(n) - W.T @ np.linalg.solve(W @ W.T, W)
    A, B = P @ rng.normal(size=(n, n)), P @ rng.normal(size=(n, 1))
    D = np.diag(10.0 ** rng.uniform(-decades / 2, decades / 2, size=n))
    Di = np.linalg.inv(D)
    found = conserved_directions(control.ss(D @ A @ Di, D @ B, np.ones((1, n)), 0.0))
    expected = W @ Di
    assert found.shape == (k, n)
    # the same row space: each expected row is a combination of the found rows, and they annihilate [A, B]
    Q = np.linalg.qr(found.T)[0]
    for w in expected:
        w = w / np.linalg.norm(w)
        assert np.linalg.norm(w - Q @ (Q.T @ w)) < 1e-6
    for w in found:
        assert np.linalg.norm(w @ D @ A @ Di) <= 1e-6 * np.linalg.norm(np.abs(w) @ np.abs(D @ A @ Di))


def test_a_controllable_system_conserves_nothing():
    sys = control.ss([[0.0, 1.0], [0.0, -3.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0.0)   # a pole at 0, reached
    assert conserved_directions(sys).shape == (0, 2)


@pytest.mark.parametrize("controller", ["cfo", "eso", "pid"])
def test_a_symmetric_cylinder_at_rest_has_one_neutral_mode_along_its_line_of_equilibria(controller):
    d = Design.from_dict(SYMMETRIC)
    r = analyze_closed_loop(d, controller, sampling=False)
    assert len(r.neutral_modes) == 1
    assert abs(r.neutral_modes[0]) <= NEUTRAL_MATCH_RATIO * max(abs(z) for z in r.eigenvalues)
    assert r.stable and r.slowest_eigenvalue.real < 0.0
    # the conserved quantity is the pressure level: P1 + P2 at mid-stroke (equal chamber volumes)
    loop = r.loop_state_space
    (w,) = conserved_directions(loop)
    labels = list(loop.state_labels)
    level = np.zeros(len(labels))
    level[[labels.index("plant_P1"), labels.index("plant_P2")]] = 1.0 / np.sqrt(2.0)
    assert abs(abs(w @ level) - 1.0) < 1e-7          # (w is known to the rank tolerance only)
    # independently: raising both chamber pressures together keeps the nonlinear closed loop at rest
    cl = loops.closed_loop(d, controller)
    op = r.operating_point
    x = np.array([op.states[name] for name in cl.state_labels])
    shifted = x.copy()
    for name in ("plant_P1", "plant_P2"):
        shifted[cl.state_labels.index(name)] += 1e6
    rate = np.asarray(cl.dynamics(0.0, shifted, op.ueq))
    at_rest = np.asarray(cl.dynamics(0.0, x, op.ueq))
    i = [cl.state_labels.index(n) for n in ("plant_P1", "plant_P2")]
    assert np.max(np.abs(rate[i])) <= 1e-6 * d.plant.beta_e and np.max(np.abs(at_rest[i])) <= 1e-6 * d.plant.beta_e
    assert np.max(np.abs(np.delete(rate, i))) < 1e-6


def test_a_single_rod_cylinder_holding_its_leakage_has_no_neutral_mode():
    # the valve stays open to feed the cross-piston leakage: the equilibrium is isolated
    r = analyze_closed_loop(Design.from_dict(SINGLE_ROD), "pid", sampling=False)
    assert r.neutral_modes == [] and len(conserved_directions(r.loop_state_space)) == 0


def test_a_neutral_mode_does_not_hide_an_unstable_loop():
    # the paper's CFO-BSMC crosses over near 1.4 krad/s: a 5 ms valve lag in series destabilises it
    d = Design.from_dict({**SYMMETRIC, "valve": {"dynamics": "first_order", "time_constant": 5e-3}})
    r = analyze_closed_loop(d, "cfo", sampling=False)
    assert len(r.neutral_modes) == 1
    assert not r.stable and r.slowest_eigenvalue.real > 0.0
    assert r.margins.phase_margin_deg < 0.0 or r.margins.gain_margin < 1.0
    assert len(r.to_dict()["neutral_modes"]) == 1
