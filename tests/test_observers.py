"""Observer design and the stability check: Routh verdict against numpy roots."""

import functools

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st

from ehss_design import InputError
from ehss_design.design import observers
from ehss_design.design.observers import CFOGains, ESOGains, check_stability, design, make_gains

#: The gains Section 4 prints for omega = 450 rad/s (the paper's lambda is ``filter_gain``).
SECTION4_CFO = {"l1": 4.5e3, "l2": 5.0625e6, "l3": 1.8225e9, "filter_gain": 360.0}
SECTION4_ESO = {"le1": 4.5e3, "le2": 6.6825e6, "le3": 3.645e9, "le4": 6.561e11}


def test_paper_design_is_section_4():
    result = design("cfo", bandwidth=450, pattern="paper")
    for key in ("l1", "l2", "l3", "filter_gain"):
        assert result.gains.to_dict()[key] == pytest.approx(SECTION4_CFO[key], rel=1e-12)
    printed = SECTION4_ESO
    result = design("eso", bandwidth=450, pattern="paper")
    for key, value in printed.items():
        assert result.gains.to_dict()[key] == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize("observer", ["cfo", "eso"])
@pytest.mark.parametrize("pattern", ["paper", "equal", "butterworth"])
def test_designs_are_stable_and_serialise(observer, pattern):
    result = design(observer, bandwidth=100.0, pattern=pattern)
    assert result.stability.stable and result.stability.agree and result.unique
    data = result.to_dict()
    assert set(data) >= {"gains", "poles", "polynomial", "stable"}
    assert all(len(p) == 2 for p in data["poles"])
    assert np.all(np.array(data["poles"])[:, 0] < 0)


def test_counterexample_to_eq15_is_unstable():
    """l1=3, l2=1, l3=10, lambda=2: both printed inequalities of eq (15) hold, yet unstable."""
    g = CFOGains(3.0, 1.0, 10.0, 2.0)
    l1, l2, l3, lam = 3.0, 1.0, 10.0, 2.0
    assert l1 * (lam * l1 + l2) - lam * l2 - l3 > 0
    assert l1 * (lam * l1 + l2) * (lam * l2 + l3) - (l3 + lam * l2) ** 2 + lam * l1 ** 2 * l3 > 0
    check = check_stability(g)
    assert not check.stable and not check.roots_stable and check.agree
    assert max(np.roots([1, 3, 7, 12, 20]).real) > 0.27  # independent of the package
    assert [c["satisfied"] for c in check.conditions] == [True, True, False, True]
    d = check.to_dict()
    assert set(d) >= {"stable", "routh_first_column", "conditions", "roots"}
    assert d["routh_first_column"] == [1.0, 3.0, 3.0, -8.0, 20.0]


def test_conditions_carry_expression_value_and_verdict():
    check = check_stability(design("eso", bandwidth=450, pattern="paper").gains)
    for c in check.conditions:
        assert set(c) == {"expression", "value", "satisfied"}
        value = float(sp.sympify(c["expression"]).subs({"le1": 4500, "le2": 6.6825e6,
                                                        "le3": 3.645e9, "le4": 6.561e11}))
        assert value == pytest.approx(c["value"], rel=1e-9)
        assert c["satisfied"]


def test_design_input_errors():
    with pytest.raises(InputError, match="either"):
        design("cfo", bandwidth=450, poles=[-1, -1, -1, -1])
    with pytest.raises(InputError, match="conjugate"):
        design("cfo", poles=[-1 + 1j, -1, -2, -3])
    with pytest.raises(InputError, match="four"):
        design("cfo", poles=[-1, -2])
    with pytest.raises(InputError, match="finite"):
        design("cfo", poles=[-1, -2, float("nan"), -3])
    with pytest.raises(InputError, match="positive"):
        design("eso", poles=[1, 2, 3, 4])
    with pytest.raises(InputError, match="bandwidth"):
        design("cfo", bandwidth=-1.0)
    with pytest.raises(InputError, match="observer"):
        design("pid", bandwidth=1.0)


# ----------------------------------------------------------------------------- property tests

def gain_sets(observer):
    """Gains scaled like the bandwidth design (l_k ~ omega^k) with random factors 10^[-2, 2]."""
    powers = (1, 2, 3, 1) if observer == "cfo" else (1, 2, 3, 4)
    return st.builds(
        lambda w, f: make_gains(observer, [w ** p * 10.0 ** e for p, e in zip(powers, f)]),
        st.floats(0.1, 1e4), st.lists(st.floats(-2, 2), min_size=4, max_size=4))


def _assert_consistent(check):
    assert check.agree, (check.gains, check.roots, check.routh_first_column)
    assert all(c["satisfied"] for c in check.conditions) == check.stable


@pytest.mark.parametrize("observer", ["cfo", "eso"])
@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_routh_verdict_agrees_with_roots(observer, data):
    _assert_consistent(check_stability(data.draw(gain_sets(observer))))


@functools.cache
def _float_conditions(observer):
    """The Routh conditions as float functions (to steer the bisection only)."""
    system = observers.derive_cfo() if observer == "cfo" else observers.derive_eso()
    return [sp.lambdify(list(system.gains), c) for c in observers.stability_conditions(observer)]


@pytest.mark.parametrize("observer", ["cfo", "eso"])
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_routh_verdict_agrees_with_roots_at_the_stability_boundary(observer, data):
    """Bisect on a geometric path from a stable design to an unstable gain set.

    The two ends of the final bracket differ by ~1e-9 relative in each gain and
    straddle the boundary: one stable, one unstable, and numpy's roots must
    agree with the exact Routh verdict at both.
    """
    stable = design(observer, bandwidth=data.draw(st.floats(1.0, 1e3)),
                    pattern=data.draw(st.sampled_from(["paper", "equal", "butterworth"]))).gains
    other = data.draw(gain_sets(observer))
    a = np.array(list(stable.to_dict().values()))
    b = np.array(list(other.to_dict().values()))
    # make the far end unstable: raise the third gain until the s^2 condition fails
    while check_stability(make_gains(observer, b)).stable:
        b[2] *= 10.0
    conditions = _float_conditions(observer)

    def point(t):
        return np.exp((1 - t) * np.log(a) + t * np.log(b))

    def quick_stable(t):
        return all(f(*point(t)) > 0 for f in conditions)

    lo, hi = 0.0, 1.0
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if quick_stable(mid) else (lo, mid)
    inside, outside = check_stability(make_gains(observer, point(lo))), \
        check_stability(make_gains(observer, point(hi)))
    for check in (inside, outside):
        _assert_consistent(check)
    assert inside.stable and not outside.stable
    # really near the boundary: the largest real part is tiny compared with the root sizes
    scale = max(abs(inside.roots))
    assert max(inside.roots.real) > -1e-6 * scale


def test_eso_gains_type_is_kept():
    g = make_gains("eso", [1, 2, 3, 4])
    assert isinstance(g, ESOGains) and check_stability(g).observer == "eso"
