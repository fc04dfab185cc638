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
def test_agrees_with_scipy_expm_matrix_by_matrix(M, log_scale):
    """Random stacks with 1-norms up to about 150 (several squarings, each matrix its own): scipy's expm
    of each matrix, to 1e-12 of its largest entry (1e-9 where that entry exceeds 1e6)."""
    M = M * 10.0 ** log_scale
    got = stacked_expm(M)
    for k in range(M.shape[0]):
        ref = scipy.linalg.expm(M[k])
        size = np.abs(ref).max()
        tolerance = 1e-12 if size < 1e6 else 1e-9
        assert np.max(np.abs(got[k] - ref)) <= tolerance * max(size, 1.0)


def test_zero_and_a_bad_shape():
    assert stacked_expm(np.zeros((2, 3, 3))) == pytest.approx(np.broadcast_to(np.eye(3), (2, 3, 3)), abs=2e-16)
    with pytest.raises(ValueError, match="stack"):
        stacked_expm(np.zeros((3, 3)))
