"""Pole placement from patterns and from pole lists, against closed forms and numpy."""

import numpy as np
import pytest
import sympy as sp

from ehss_design.design import observers
from ehss_design.design.observers import design, error_statespace, lam, place
from ehss_design.model import symbolic
from ehss_design.model.symbolic import omega, s


def test_pattern_polynomials_match_their_closed_forms():
    w = omega
    assert sp.expand(symbolic.pattern_polynomial("paper") - (s + w) ** 2 * (s + 4 * w) ** 2) == 0
    assert sp.expand(symbolic.pattern_polynomial("equal") - (s + w) ** 4) == 0
    # Butterworth: pairs s^2 + 2 cos(theta) w s + w^2, theta = pi/8, 3pi/8
    closed = sp.prod([s ** 2 + 2 * sp.cos(th) * w * s + w ** 2 for th in (sp.pi / 8, 3 * sp.pi / 8)])
    assert sp.simplify(symbolic.pattern_polynomial("butterworth") - sp.expand(closed)) == 0
    with pytest.raises(ValueError):
        symbolic.pattern_poles("nope")


def test_butterworth_poles_have_unit_modulus_and_right_angles():
    poles = np.array([complex(p) for p in symbolic.pattern_poles("butterworth", 1)])
    np.testing.assert_allclose(abs(poles), 1.0, rtol=1e-14)
    angles = np.sort(np.mod(np.angle(poles), 2 * np.pi))
    np.testing.assert_allclose(angles, np.pi * np.array([5, 7, 9, 11]) / 8, rtol=1e-14)


def test_desired_polynomial_rejects_unpaired_complex_poles():
    with pytest.raises(ValueError, match="conjugate"):
        symbolic.desired_polynomial([-1 + sp.I, -1, -2, -3])


def test_paper_pattern_has_exactly_one_real_solution():
    """The cubic in lambda is omega (5 lam - 4 omega)(2 lam^2 - 5 omega lam + 4 omega^2)."""
    placed = place("cfo", pattern="paper")
    assert placed.unique and len(placed.real_solutions()) == 1
    cubic = sp.expand(omega * (5 * lam - 4 * omega) * (2 * lam ** 2 - 5 * omega * lam + 4 * omega ** 2))
    assert sp.expand(placed.eliminant - cubic) == 0
    assert sp.discriminant(2 * lam ** 2 - 5 * omega * lam + 4 * omega ** 2, lam) == -7 * omega ** 2
    sol = placed.solutions[0]
    assert sol == {observers.l1: 10 * omega, observers.l2: 25 * omega ** 2,
                   observers.l3: 20 * omega ** 3, lam: sp.Rational(4, 5) * omega}


@pytest.mark.parametrize("poles", [
    [-450, -450, -1800, -1800],
    [-1, -2, -3, -5],          # cubic in lambda irreducible: CRootOf, evaluated to floats
    [-300 + 400j, -300 - 400j, -900, -1200],
    [-2 + 1j, -2 - 1j, -3 + 0.5j, -3 - 0.5j],
])
def test_eliminant_is_p_of_minus_lambda_equals_lambda_to_the_fourth(poles):
    """Closed form: the CFO polynomial at s = -lambda is lambda^4, so p(-lambda) = lambda^4."""
    exact = [sp.nsimplify(complex(p).real) + sp.I * sp.nsimplify(complex(p).imag) for p in poles]
    desired = symbolic.desired_polynomial(exact)
    placed = place("cfo", poles=exact)
    closed = sp.expand(lam ** 4 - desired.subs(s, -lam))
    assert sp.cancel(placed.eliminant / closed).is_number
    # every real positive root of the closed-form cubic gives one solution, and only those
    a = [float(c) for c in sp.Poly(desired, s).all_coeffs()]
    cubic_roots = np.roots([a[1], -a[2], a[3], -a[4]])
    expected = 0
    for r in cubic_roots:
        if abs(r.imag) > 1e-9 * abs(r):
            continue
        lam_v = r.real
        gains = [a[1], a[2] - lam_v * a[1], a[3] - lam_v * a[2] + lam_v ** 2 * a[1], lam_v]
        expected += all(g > 0 for g in gains)
    assert len(placed.solutions) == expected
    for sol in placed.solutions:
        assert all(v.is_number and not v.has(sp.CRootOf) for v in sol.values())


@pytest.mark.parametrize("observer", ["cfo", "eso"])
@pytest.mark.parametrize("poles", [
    [-450, -450, -1800, -1800],
    [-100, -200, -300, -500],
    [-300 + 400j, -300 - 400j, -900, -1200],
])
def test_gains_from_poles_put_the_error_poles_there(observer, poles):
    """numpy's characteristic polynomial of the error system against np.poly(poles)."""
    result = design(observer, poles=poles)
    got = np.poly(error_statespace(result.gains).A).real
    want = np.poly(np.array(poles, dtype=complex)).real
    scale = max(abs(np.array(poles))) ** np.arange(5)
    np.testing.assert_allclose(got / scale, want / scale, rtol=1e-9, atol=1e-9)
    assert result.stability.stable


def test_pole_list_and_pattern_give_the_same_gains():
    a = design("cfo", poles=[-450, -450, -1800, -1800]).gains
    b = design("cfo", bandwidth=450, pattern="paper").gains
    np.testing.assert_allclose(list(a.to_dict().values()), list(b.to_dict().values()), rtol=1e-12)


def test_eso_placement_is_linear():
    placed = place("eso", pattern="equal")
    assert placed.eliminant is None and placed.unique
    assert placed.solutions[0] == {observers.le1: 4 * omega, observers.le2: 6 * omega ** 2,
                                   observers.le3: 4 * omega ** 3, observers.le4: omega ** 4}


def test_negative_coefficients_give_no_admissible_gains():
    """Right-half-plane poles: coefficient matching works, no gain set is positive."""
    placed = place("eso", poles=[1, 2, 3, 4])
    assert placed.solutions == [] and len(placed.all_solutions) == 1
    assert place("cfo", poles=[1, 2, 3, 4]).solutions == []


def test_place_needs_exactly_one_target():
    with pytest.raises(ValueError):
        place("cfo")
    with pytest.raises(ValueError):
        place("cfo", poles=[-1, -1, -1, -1], pattern="paper")
