"""The stacked matrix exponential of the sampled-data analysis, against closed forms and scipy.linalg.expm."""

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ehss_design.numerics import stacked_expm


def test_closed_forms_of_a_rotation_a_jordan_block_and_a_zoh_block():
    """exp([[0, w], [-w, 0]] t) is a rotation; exp([[a, 1], [0, a]]) = e^a [[1, 1], [0, 1]]; the ZOH block of
    dx/dt = -x/tau + u/tau over T gives (e^(-T/tau), 1 - e^(-T/tau))."""
    w, t, a, tau, T = 3.0, 0.7, -2.5, 0.2, 0.05
    M = np.array([[[0.0, w * t, 0.0], [-w * t, 0.0, 0.0], [0.0, 0.0, 0.0]],
                  [[a, 1.0, 0.0], [0.0, a, 0.0], [0.0, 0.0, 0.0]],
                  [[-T / tau, T / tau, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    E = stacked_expm(M)
    assert E[0, :2, :2] == pytest.approx(np.array([[math.cos(w * t), math.sin(w * t)],
                                                   [-math.sin(w * t), math.cos(w * t)]]), abs=1e-15)
    assert E[1, :2, :2] == pytest.approx(math.exp(a) * np.array([[1.0, 1.0], [0.0, 1.0]]), rel=1e-14)
    assert E[2, 0, :2] == pytest.approx([math.exp(-T / tau), 1.0 - math.exp(-T / tau)], rel=1e-14)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (4, 5, 5), elements=st.floats(-1.0, 1.0)), st.floats(-3.0, 1.5))
def test_agrees_with_a_30_digit_expm_matrix_by_matrix(M, log_scale):
    """Random stacks with 1-norms up to about 150 (several squarings, each matrix its own): mpmath's expm at
    30 digits, to 1e-12 of each exponential's largest entry (1e-10 where it exceeds 1e6). scipy's expm is
    not the reference: on c J (below) it is 1.5e-12 off the closed form, this one 6e-15."""
    import mpmath

    M = M * 10.0 ** log_scale
    got = stacked_expm(M)
    with mpmath.workdps(30):
        for k in range(M.shape[0]):
            ref = np.array(mpmath.expm(mpmath.matrix(M[k].tolist())).tolist(), dtype=float)
            size = np.abs(ref).max()
            tolerance = 1e-12 if size < 1e6 else 1e-10
            assert np.max(np.abs(got[k] - ref)) <= tolerance * max(size, 1.0)


def test_agrees_with_scipy_on_the_press_envelopes_zoh_blocks():
    """The sampled envelope's own blocks [[A Ts, B Ts], [0, 0]] of the press (3519 points, Ts 1e-4 s):
    scipy's expm of each, to 1e-13 of its largest entry."""
    from ehss_design.analysis.envelope import EnvelopeLoops
    from ehss_design.analysis.sampled import EnvelopeSampled
    from ehss_design.design import Design

    s = EnvelopeSampled(EnvelopeLoops(Design.load("examples/press_tune.toml"), "cfo"), "zoh")
    A, B = s._A[::50], s._B[::50]
    N, n = A.shape[:2]
    block = np.zeros((N, n + 1, n + 1))
    block[:, :n, :n], block[:, :n, n] = A * 1e-4, B * 1e-4
    got = stacked_expm(block)
    for k in range(N):
        ref = scipy.linalg.expm(block[k])
        assert np.max(np.abs(got[k] - ref)) <= 1e-13 * np.abs(ref).max()


@pytest.mark.parametrize("c", [0.01, 0.53125 * 10 ** 0.5, 4.0])
def test_a_rank_one_matrix_in_closed_form(c):
    """exp(c J) = I + (e^(n c) - 1)/n J for the n x n all-ones J (J^2 = n J), to 1e-13 of its largest entry."""
    n = 5
    J = np.ones((n, n))
    exact = np.eye(n) + (math.exp(n * c) - 1.0) / n * J
    got = stacked_expm((c * J)[None])[0]
    assert np.max(np.abs(got - exact)) <= 1e-13 * np.abs(exact).max()


def test_zero_and_a_bad_shape():
    assert stacked_expm(np.zeros((2, 3, 3))) == pytest.approx(np.broadcast_to(np.eye(3), (2, 3, 3)), abs=2e-16)
    with pytest.raises(ValueError, match="stack"):
        stacked_expm(np.zeros((3, 3)))
