"""Routh arrays against textbook arrays, Hurwitz determinants and numpy roots."""

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

from ehss_design.design import observers
from ehss_design.model.symbolic import epsilon, routh_array, s


def hurwitz_minors(coeffs):
    """Leading principal minors of the Hurwitz matrix (an independent stability test)."""
    a = list(coeffs)
    n = len(a) - 1
    H = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            k = 2 * (j + 1) - (i + 1)
            if 0 <= k <= n:
                H[i, j] = a[k]
    return [sp.expand(H[:k, :k].det()) for k in range(1, n + 1)]


def test_textbook_array_numeric():
    """s^4 + 2 s^3 + 3 s^2 + 4 s + 5: rows 1 3 5 / 2 4 / 1 5 / -6 / 5, two RHP roots."""
    r = routh_array(s**4 + 2 * s**3 + 3 * s**2 + 4 * s + 5)
    assert [row[:2] for row in r.rows] == [[1, 3], [2, 4], [1, 5], [-6, 0], [5, 0]]
    assert r.stable is False and r.rhp_roots == 2
    assert sum(np.roots([1, 2, 3, 4, 5]).real > 0) == 2


def test_zero_first_element_uses_epsilon():
    """Nise's s^5 + 2s^4 + 2s^3 + 4s^2 + 11s + 10: zero at s^3, two RHP roots."""
    r = routh_array([1, 2, 2, 4, 11, 10])
    assert r.epsilon_rows == (2,)
    assert r.rows[2][0] == epsilon
    assert r.first_column_limit()[3] == -sp.oo
    assert r.rhp_roots == 2 == sum(np.roots([1, 2, 2, 4, 11, 10]).real > 0)
    assert r.stable is False


def test_all_zero_row_uses_auxiliary_polynomial():
    """s^5 + 7s^4 + 6s^3 + 42s^2 + 8s + 56: the s^3 row vanishes, aux 7s^4 + 42s^2 + 56."""
    r = routh_array([1, 7, 6, 42, 8, 56])
    assert r.auxiliary == (7 * s**4 + 42 * s**2 + 56,)
    assert r.rows[2][:2] == [28, 84]  # derivative 28 s^3 + 84 s
    assert r.rhp_roots == 0 and r.stable is False  # four roots on the imaginary axis
    roots = np.roots([1, 7, 6, 42, 8, 56])
    assert sum(abs(roots.real) < 1e-9) == 4


def test_even_polynomial_and_root_at_zero():
    assert routh_array(s**2 + 1).auxiliary == (s**2 + 1,)
    assert routh_array(s**2 + 1).stable is False
    r = routh_array(s**3 + 2 * s**2 + s)  # root at 0
    assert r.stable is False and r.rhp_roots == 0


def test_symbolic_epsilon_case():
    """s^4 + s^3 + 2 s^2 + 2 s + k: zero first element at s^2 for every k."""
    k = sp.Symbol("k", positive=True)
    r = routh_array(s**4 + s**3 + 2 * s**2 + 2 * s + k)
    assert r.epsilon_rows == (2,)
    assert r.conditions == [1, 1, 1, -k, k]  # never all positive: never stable
    assert r.stable is None
    numeric = routh_array(s**4 + s**3 + 2 * s**2 + 2 * s + 1)
    assert numeric.rhp_roots == 2 == sum(np.roots([1, 1, 2, 2, 1]).real > 0)


def test_negative_leading_coefficient_is_normalised():
    r = routh_array(-(s**3 + 2 * s**2 + 3 * s + 1))
    assert r.stable is True and r.first_column[0] == 1


def test_floats_are_exact():
    r = routh_array([1.0, 0.1, 0.2, 0.3])
    assert r.first_column[1] == sp.Rational(0.1)  # the binary value of 0.1, not 1/10
    with pytest.raises(ValueError):
        routh_array([3.0])


def test_degree_one():
    assert routh_array(2 * s + 3).stable is True
    assert routh_array(s - 3).rhp_roots == 1


@pytest.mark.parametrize("degree", [3, 4, 5])
def test_first_column_is_ratio_of_hurwitz_minors(degree):
    """Generic polynomial: Routh entry k is Delta_k / Delta_(k-1) (Hurwitz minors, Delta_0 = 1)."""
    a = sp.symbols(f"a1:{degree + 1}", positive=True)
    poly = s**degree + sum(c * s**(degree - 1 - i) for i, c in enumerate(a))
    first = routh_array(poly).first_column
    minors = [sp.S.One] + hurwitz_minors([1, *a])
    for k in range(1, degree + 1):
        assert sp.cancel(first[k] - minors[k] / minors[k - 1]) == 0, k


def test_cfo_and_eso_conditions_are_hurwitz():
    """Both observers: the s^1 condition equals Delta_3 = a1 a2 a3 - a3^2 - a1^2 a4."""
    for observer in ("cfo", "eso"):
        coeffs = observers.derive_cfo().coefficients() if observer == "cfo" else observers.derive_eso().coefficients()
        minors = hurwitz_minors(coeffs)
        conditions = observers.stability_conditions(observer)
        assert len(conditions) == 4
        assert sp.expand(conditions[0] - minors[0]) == 0
        assert sp.expand(conditions[1] - minors[1]) == 0
        assert sp.expand(conditions[2] - minors[2]) == 0
        assert sp.expand(conditions[3] - coeffs[-1]) == 0


root_parts = st.integers(-6, 6).filter(lambda v: v != 0)


@settings(max_examples=60, deadline=None)
@given(real=st.lists(root_parts, min_size=0, max_size=4),
       pairs=st.lists(st.tuples(root_parts, st.integers(1, 5)), min_size=0, max_size=2))
def test_sign_changes_count_right_half_plane_roots(real, pairs):
    """For integer roots off the imaginary axis, sign changes = number of RHP roots."""
    roots = [complex(r) for r in real] + [complex(a, b) for a, b in pairs] + [complex(a, -b) for a, b in pairs]
    if not roots:
        return
    coeffs = [int(round(c)) for c in np.real(np.poly(roots))]
    r = routh_array(coeffs)
    rhp = sum(1 for z in roots if z.real > 0)
    assert r.rhp_roots == rhp
    assert r.stable == (rhp == 0 and not r.epsilon_rows and not r.auxiliary)
    if all(z.real < 0 for z in roots):
        assert r.stable
