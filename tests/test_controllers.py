"""BSMC derivation (eqs 33-38) against the numeric law and numerical derivatives; the tracking
polynomial; gains from a tracking bandwidth; Theorem 2 for satisfying and violating gains.

(The comparisons of the derivation with the forms the paper prints are in studies/audit.)"""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

from ehss_design.design import bsmc as controllers
from ehss_design.design.bsmc import BSMC_SYMBOLS as SYM
from ehss_design.design.bsmc import PAPER_GAINS, BSMCGains
from ehss_design.errors import InputError

finite = st.floats(-10.0, 10.0, allow_nan=False)
positive = st.floats(0.1, 500.0, allow_nan=False)


@pytest.fixture(scope="module")
def derivation():
    return controllers.derive_bsmc()


@pytest.fixture(scope="module")
def derived_law(derivation):
    names = ["x1", "x2", "x3", "x_d", "dx_d", "ddx_d", "dddx_d", "xhat_4", "k1", "k2", "k3", "c1", "c2",
             "f_k", "R_2"]
    return sp.lambdify([SYM[n] for n in names], derivation.control, modules="math")


@settings(max_examples=60, deadline=None)
@given(state=st.tuples(*[finite] * 8), gains=st.tuples(*[positive] * 5),
       R1=st.floats(-1e7, -1.0), R2=st.floats(1.0, 1e6))
def test_derived_law_matches_dynamics(derived_law, state, gains, R1, R2):
    """eq (37) with (34) as derived by sympy equals the numeric law every BSMC controller calls."""
    x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, f_hat = state
    numeric = controllers.bsmc_control(x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, f_hat, *gains, R1, R2)
    symbolic = derived_law(x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, f_hat, *gains, R1 * x2, R2)
    k1, k2, k3, c1, c2 = gains
    # size of the largest term in the bracket of eq (37), for a relative tolerance
    scale = max(1.0, abs(f_hat), abs(R1 * x2), k1 * k2 * k3 * max(map(abs, state)), c2 * k1 * k3 * 10) / R2
    assert abs(numeric - symbolic) <= 1e-10 * scale


@settings(max_examples=40, deadline=None)
@given(state=st.tuples(*[finite] * 7), z=st.tuples(*[finite] * 4), gains=st.tuples(*[positive] * 5),
       R1=st.floats(-1e7, -1.0), R2=st.floats(1.0, 1e6))
def test_registered_bsmc_controllers_output_the_derived_law(derived_law, state, z, gains, R1, R2):
    """CFO-BSMC and ESO-BSMC as registered (what the engine compiles) give eq (37) with their estimate."""
    from ehss_design.design import observers, registry

    x1, x2, x3, x_d, dx_d, ddx_d, dddx_d = state
    y, r, m = registry.Measurement(x1, x2, x3), registry.Reference(x_d, dx_d, ddx_d, dddx_d), registry.NominalModel(R1, R2)
    law = dict(zip(("k1", "k2", "k3", "c1", "c2"), gains))
    observer = {"cfo": dict(l1=3.0, l2=5.0, l3=7.0, filter_gain=2.0), "eso": dict(le1=1.0, le2=2.0, le3=3.0, le4=4.0)}
    for name, obs in observer.items():
        c = registry.get(name)
        g = c.gains_type(**obs, **law)
        u, f_hat = c.output(z, y, r, g, m)
        expected_hat = observers.cfo_estimate(*z, x1, x2, x3, obs["l1"], obs["l2"], obs["l3"]) if name == "cfo" \
            else z[3]
        assert f_hat == expected_hat
        symbolic = derived_law(x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, f_hat, *gains, R1 * x2, R2)
        k1, k2, k3, c1, c2 = gains
        scale = max(1.0, abs(f_hat), abs(R1 * x2), k1 * k2 * k3 * max(map(abs, state)), c2 * k1 * k3 * 10) / R2
        assert abs(u - symbolic) <= 1e-10 * scale


def _poly(coeffs):
    """A polynomial p(t) and its derivatives as callables."""
    p = np.polynomial.Polynomial(coeffs)
    return [p.deriv(k) if k else p for k in range(5)]


def test_dx3d_matches_numerical_time_derivative(derivation):
    """eq (34): d/dt of x3d (30) along a trajectory, by central differences, equals the derived dx3d."""
    rng = np.random.default_rng(3)
    gains = dict(k1=50.0, k2=100.0, c1=20.0, c2=2000.0, k3=200.0)
    x = _poly(rng.normal(size=6))
    r = _poly(rng.normal(size=6))
    x3d = sp.lambdify([SYM[n] for n in ("x1", "x2", "x3", "x_d", "dx_d", "ddx_d", "k1", "k2")], derivation.x3d)
    dx3d = sp.lambdify([SYM[n] for n in ("x2", "x3", "dx_d", "ddx_d", "dddx_d", "k1", "k2")], derivation.dx3d)

    def x3d_at(t):
        return x3d(x[0](t), x[1](t), x[2](t), r[0](t), r[1](t), r[2](t), gains["k1"], gains["k2"])

    for t in (0.1, 0.7, 1.3):
        h = 1e-5
        numeric = (x3d_at(t + h) - x3d_at(t - h)) / (2 * h)
        derived = dx3d(x[1](t), x[2](t), r[1](t), r[2](t), r[3](t), gains["k1"], gains["k2"])
        assert_allclose(derived, numeric, rtol=1e-6)


def test_error_dynamics_matrix_from_numeric_law(derivation):
    """M (derived) against d[e1, e2, S]/dt of the jerk model under controllers.bsmc_control, by differences."""
    rng = np.random.default_rng(5)
    g = BSMCGains(k1=7.0, k2=3.0, k3=11.0, c1=2.0, c2=5.0)
    M = controllers.error_dynamics_matrix(g)
    R1, R2 = -3.0e6, 4.0e4
    for _ in range(5):
        x = rng.normal(size=3)
        ref = rng.normal(size=4)               # x_d, dx_d, ddx_d, dddx_d
        x4, e_c4 = rng.normal(size=2)
        u = controllers.bsmc_control(*x, *ref, x4 - e_c4, g.k1, g.k2, g.k3, g.c1, g.c2, R1, R2)
        xdot = np.array([x[1], x[2], R1 * x[1] + R2 * u + x4])
        refdot = np.array([ref[1], ref[2], ref[3]])

        def errors(h):
            e1, e2, _, S = controllers.bsmc_surface(*(x + h * xdot), *(ref[:3] + h * refdot),
                                                 g.k1, g.k2, g.c1, g.c2)
            return np.array([e1, e2, S])

        h = 1e-6
        rate = (errors(h) - errors(-h)) / (2 * h)
        expected = M @ errors(0.0) + np.array([0.0, 0.0, e_c4])
        assert_allclose(rate, expected, rtol=1e-6, atol=1e-6 * np.abs(rate).max())


def test_error_matrix_and_polynomial_consistent(derivation):
    s = sp.Symbol("s")
    g = PAPER_GAINS
    poly = derivation.error_polynomial.subs({SYM["k1"]: g.k1, SYM["k2"]: g.k2, SYM["k3"]: g.k3,
                                             SYM["c1"]: g.c1, SYM["c2"]: g.c2})
    roots = np.sort_complex([complex(r) for r in sp.Poly(sp.expand(poly), s).nroots()])
    eig = np.sort_complex(np.linalg.eigvals(controllers.error_dynamics_matrix(g)))
    assert_allclose(eig, roots, rtol=1e-9)


def test_tracking_polynomial_is_the_documented_product():
    """det(sI - M) = (s + k3)(s^2 + (k1 + k2 + c2) s + k1 k2 + c2 k1 + c1 + 1)."""
    s = sp.Symbol("s")
    k1, k2, k3, c1, c2 = (SYM[n] for n in ("k1", "k2", "k3", "c1", "c2"))
    product = (s + k3) * (s ** 2 + (k1 + k2 + c2) * s + k1 * k2 + c2 * k1 + c1 + 1)
    assert sp.expand(controllers.tracking_polynomial() - product) == 0


@pytest.mark.parametrize("bandwidth", [5.0, 50.0, 450.0])
@pytest.mark.parametrize("ratios", [{}, {"surface_ratio": 10.0, "reaching_ratio": 2.0, "c1_ratio": 1.0,
                                         "c2_ratio": 5.0}])
def test_gains_from_bandwidth_place_the_tracking_poles(bandwidth, ratios):
    """Poles at -omega_c, -reaching_ratio omega_c, -surface_ratio omega_c; c1 and c2/k2 as chosen."""
    r = {**controllers.PLACEMENT_DEFAULTS, **ratios}
    g = controllers.gains_from_bandwidth(bandwidth, **ratios)
    want = sorted([-bandwidth, -r["reaching_ratio"] * bandwidth, -r["surface_ratio"] * bandwidth])
    got = sorted(p.real for p in controllers.tracking_poles(g))
    assert_allclose(got, want, rtol=1e-9)
    assert all(abs(p.imag) <= 1e-9 * abs(p) for p in controllers.tracking_poles(g))
    assert g.c1 == pytest.approx(r["c1_ratio"] * bandwidth, rel=1e-15)
    assert g.c2 == pytest.approx(r["c2_ratio"] * g.k2, rel=1e-15)
    assert g.k1 == pytest.approx(bandwidth, rel=0.05)     # k1 sets the tracking pole
    assert controllers.theorem2(g).error_dynamics_stable


def test_gains_from_bandwidth_refuses_what_cannot_be_placed():
    with pytest.raises(InputError, match="must exceed"):
        controllers.gains_from_bandwidth(0.01)
    with pytest.raises(InputError, match="bsmc.bandwidth"):
        controllers.gains_from_bandwidth(-1.0)
    with pytest.raises(InputError, match="surface_ratio"):
        controllers.gains_from_bandwidth(50.0, surface_ratio=0.5)


# ----------------------------------------------------------------------------- Theorem 2

def test_theorem2_paper_gains_hold():
    t = controllers.theorem2(PAPER_GAINS)
    assert t.satisfied and all(c.satisfied for c in t.conditions)
    # eq (44) by hand: min(50 - 20/2, 100 - 21/2, 200 - 1/2)
    assert t.alpha0 == pytest.approx(min(50 - 10, 100 - 10.5, 199.5))
    assert t.alpha0_derived == pytest.approx(2 * min(50 - 10, 100 + 2000 - 10.5, 199.5))
    assert t.error_dynamics_stable


@pytest.mark.parametrize("changes, violated", [
    ({"k1": 5.0}, "k1 > c1/2"),
    ({"k2": 5.0}, "k2 > (c1 + 1)/2"),
    ({"k3": 0.4}, "k3 > 1/2"),
])
def test_theorem2_violated(changes, violated):
    g = PAPER_GAINS.replace(**changes)
    t = controllers.theorem2(g)
    assert not t.satisfied
    bad = [c.condition for c in t.conditions if not c.satisfied]
    assert bad == [violated]
    assert t.alpha0 <= 0
    # the conditions are only sufficient: the nominal error dynamics stay Hurwitz for positive gains
    assert t.error_dynamics_stable
    assert all(z.real < 0 for z in np.linalg.eigvals(controllers.error_dynamics_matrix(g)))


def test_theorem2_serialises():
    d = controllers.theorem2(PAPER_GAINS).to_dict()
    assert {"conditions", "alpha0", "satisfied"} <= set(d) and "explanation" not in d
    assert d["conditions"][0]["condition"] == "k1 > c1/2"


@settings(max_examples=40, deadline=None)
@given(gains=st.tuples(*[st.floats(0.5, 300.0)] * 5))
def test_lyapunov_rate_bounds(gains):
    """dV3 <= -rate V3 for V3 = |xi|^2 / 2 along the derived error dynamics (e_c4 = 0), the rate is
    sharp, and Theorem 2's alpha0 never exceeds it when the conditions hold."""
    g = BSMCGains(*gains)
    t = controllers.theorem2(g)
    M = controllers.error_dynamics_matrix(g)
    sym = -(M + M.T) / 2                     # -dV3 = xi' sym xi
    lam, vec = np.linalg.eigh(sym)
    assert t.lyapunov_rate == pytest.approx(2 * lam[0], rel=1e-9, abs=1e-9)
    xi = vec[:, 0]
    assert -(xi @ M @ xi) == pytest.approx(t.lyapunov_rate * 0.5 * (xi @ xi), rel=1e-9, abs=1e-9)
    if t.satisfied:
        assert t.lyapunov_rate >= t.alpha0 * (1 - 1e-12)
        assert t.lyapunov_rate >= t.alpha0_derived * (1 - 1e-12)
    # nominal error dynamics are Hurwitz for any positive gains
    assert t.error_dynamics_stable and math.isfinite(t.lyapunov_rate)
