"""Error-tracking transfer functions, type and steady-state errors against independent evaluations.

References used here, none taken from tracking's own output:
* closed forms derived by hand from eq (9) and the ESO equations (the CFO is the
  loop ``G = (l1 s^2 + l2 s + l3)(s + lam)/s^4`` around ``e4``);
* python-control evaluation of :func:`ehss_design.design.observers.error_statespace`;
* numpy evaluation of the observer equations of :mod:`ehss_design.design.observers`
  (linear maps read off by evaluating them at unit vectors);
* scipy ``solve_ivp`` of the observer equations driving a jerk-form plant.
"""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from ehss_design.analysis import estimation, tracking
from ehss_design.analysis.transfer import evaluate
from ehss_design.design import observers
from ehss_design.design.observers import (
    CFOGains,
    ESOGains,
    design_gains,
    error_statespace,
)
from ehss_design.errors import InputError
from ehss_design.model import symbolic
from ehss_design.model.symbolic import PATTERNS

s = symbolic.s


# ----------------------------------------------------------------------------- gain strategies

@st.composite
def designed_gains(draw, observer=None):
    """Gains placed by a pattern at a random bandwidth."""
    observer = observer or draw(st.sampled_from(["cfo", "eso"]))
    bandwidth = draw(st.floats(0.5, 5000.0))
    pattern = draw(st.sampled_from(PATTERNS))
    return design_gains(observer, bandwidth, pattern)


@st.composite
def eso_from_poles(draw):
    """ESO gains from four random stable poles (two real, one damped complex pair)."""
    scale = draw(st.floats(1.0, 1000.0))
    p1, p2 = (-scale * draw(st.floats(0.2, 3.0)) for _ in range(2))
    wn, zeta = scale * draw(st.floats(0.2, 3.0)), draw(st.floats(0.3, 1.0))
    pair = wn * (-zeta + 1j * math.sqrt(1 - zeta ** 2))
    coeffs = np.real(np.poly([p1, p2, pair, np.conj(pair)]))
    return ESOGains(*coeffs[1:])


@st.composite
def cfo_random(draw):
    """Random positive CFO gains that make the error system stable and not too lightly damped."""
    scale = draw(st.floats(1.0, 1000.0))
    l1 = scale * draw(st.floats(1.0, 20.0))
    l2 = scale ** 2 * draw(st.floats(1.0, 50.0))
    l3 = scale ** 3 * draw(st.floats(1.0, 50.0))
    lam = scale * draw(st.floats(0.1, 5.0))
    poles = np.roots([1, l1, l2 + lam * l1, l3 + lam * l2, lam * l3])
    assume(np.all(poles.real < -0.05 * np.abs(poles)))
    assume(np.max(np.abs(poles)) / np.min(np.abs(poles)) < 200)
    return CFOGains(l1, l2, l3, lam)


any_gains = st.one_of(designed_gains(), eso_from_poles(), cfo_random())


def _A_C(gains):
    sys = error_statespace(gains)
    return np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)


# ----------------------------------------------------------------------------- symbolic

def test_error_transfer_functions_match_hand_derived_closed_forms():
    l1, l2, l3, lam = observers.l1, observers.l2, observers.l3, observers.lam
    le1, le2, le3, le4 = observers.le1, observers.le2, observers.le3, observers.le4
    loop = (l1 * s ** 2 + l2 * s + l3) * (s + lam) / s ** 4  # fhat = G e4 around the CFO
    cfo = tracking.derive_tracking("cfo")
    assert sp.cancel(cfo.error - 1 / (1 + loop)) == 0
    assert sp.cancel(cfo.estimate - loop / (1 + loop)) == 0
    p = s ** 4 + le1 * s ** 3 + le2 * s ** 2 + le3 * s + le4
    eso = tracking.derive_tracking("eso")
    assert sp.cancel(eso.error - s * (s ** 3 + le1 * s ** 2 + le2 * s + le3) / p) == 0
    assert sp.cancel(eso.estimate - le4 / p) == 0


@pytest.mark.parametrize("observer", ["cfo", "eso"])
def test_two_derivations_of_the_estimate_agree_and_u_cancels(observer):
    d = tracking.derive_tracking(observer)
    assert sp.cancel(d.estimate - d.estimate_from_equations) == 0
    assert d.control_leak == 0
    # the sensors used: the ESO never reads x3
    assert set(d.noise) == ({"x1", "x2", "x3"} if observer == "cfo" else {"x1", "x2"})


@pytest.mark.parametrize("observer", ["cfo", "eso"])
def test_symbolic_steady_state_errors_equal_sympy_limits(observer):
    """Final value theorem by sympy.limit at exact rational gains, against the derived errors."""
    d = tracking.derive_tracking(observer)
    omega = sp.Rational(7, 3)
    gains = design_gains(observer, float(omega), "paper")
    exact = dict(zip(d.gains, [sp.nsimplify(v, rational=True) for v in
                               (gains.to_dict().values())]))
    for k in tracking.ORDERS:
        limit = sp.limit((d.error / s ** k).subs(exact), s, 0, dir="+")
        derived = d.steady_state_errors[k]
        if derived == sp.oo:
            assert limit == sp.oo
        else:
            assert sp.simplify(limit - derived.subs(exact)) == 0


def test_types_and_static_constants_are_consistent():
    for observer, kind in (("cfo", 4), ("eso", 1)):
        d = tracking.derive_tracking(observer)
        assert d.system_type == kind
        # K_k infinite below the type, finite at it, zero above; e_ss = 1/K_k (k >= 1)
        for k in range(1, 5):
            K, e = d.static_error_constants[k], d.steady_state_errors[k]
            if K == sp.oo:
                assert e == 0
            elif K == 0:
                assert e == sp.oo
            else:
                assert sp.simplify(K * e - 1) == 0


# ----------------------------------------------------------------------------- numeric, random gains

@settings(max_examples=40, deadline=None)
@given(gains=any_gains, x=st.floats(-3, 3), y=st.floats(0.01, 3))
def test_error_tf_equals_statespace_evaluation(gains, x, y):
    """E/F(s) = s * C (sI - A)^-1 B, evaluated by python-control from the error state space."""
    scale = float(np.max(np.abs(tracking.error_poles(gains))))
    point = complex(x, y) * scale
    sys = error_statespace(gains)
    reference = point * complex(np.squeeze(sys(point)))
    assert evaluate(tracking.error_tf(gains), point) == pytest.approx(reference, rel=1e-7, abs=1e-12)
    assert evaluate(tracking.estimate_tf(gains), point) == pytest.approx(1 - reference, rel=1e-7, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(gains=any_gains)
def test_type_is_the_low_frequency_slope(gains):
    """|E(jw)| ~ w^type as w -> 0, measured on the python-control state space."""
    sys = error_statespace(gains)
    w0 = float(np.min(np.abs(tracking.error_poles(gains))))
    w = np.array([1e-3, 1e-2]) * w0
    mag = np.abs([1j * wi * complex(np.squeeze(sys(1j * wi))) for wi in w])
    slope = np.diff(np.log10(mag))[0]
    assert slope == pytest.approx(tracking.system_type(gains), abs=0.02)


@settings(max_examples=30, deadline=None)
@given(gains=any_gains)
def test_steady_state_error_via_dcgain(gains):
    """The finite steady-state error for the type's order is lim E/F / s^type (state space).

    ``sys = E/dF``, so ``E/F / s^k = sys(s) / s^(k-1)``; the limit is taken by
    Richardson extrapolation of python-control evaluations at small ``s``.
    """
    kind = tracking.system_type(gains)
    ess = tracking.steady_state_errors(gains)
    sys = error_statespace(gains)
    eps = 1e-5 * float(np.min(np.abs(tracking.error_poles(gains))))

    def reduced(x):
        return complex(np.squeeze(sys(x))).real / x ** (kind - 1)

    limit = 2 * reduced(eps) - reduced(2 * eps)
    assert ess[kind] == pytest.approx(limit, rel=1e-6)
    assert all(e == 0 for e in ess[:kind]) and all(math.isinf(e) for e in ess[kind + 1:])
    K = tracking.static_error_constants(gains)
    assert K[kind] * ess[kind] == pytest.approx(1.0, rel=1e-9)


@settings(max_examples=10, deadline=None)
@given(gains=any_gains)
@example(gains=CFOGains(l1=49940.0, l2=623500900.0, l3=2491010795680.0, filter_gain=3995.2))  # 1.1e-6 off
def test_simulated_steady_state_errors_agree(gains):
    """forced_response of the error state space for t^k/k!, k = 0..4, and the Case profiles, at the default
    1e-6 relative plus the rounding floor the check measures (the example: error poles 1e4 times faster than
    the Case 2 disturbance, whose steady-state error forced_response resolves only to 1.1e-6)."""
    checks = tracking.time_domain_checks(gains)
    assert len(checks) == 7
    failed = [(c.profile.name, c.analytic, c.simulated, c.deviation) for c in checks if not c.agrees]
    assert not failed


def test_unstable_gains_are_rejected():
    with pytest.raises(InputError, match="gains"):
        tracking.steady_state_errors(ESOGains(1.0, 1.0, 10.0, 1.0))  # Routh: 1*1 - 10 < 0
    with pytest.raises(InputError, match="gains"):
        tracking.error_tf("not gains")


# ----------------------------------------------------------------------------- the observer equations

def _observer_rhs(gains, R1, R2):
    """dz/dt and fhat from dynamics for measured y = (x1, x2, x3) and input u."""
    if isinstance(gains, CFOGains):
        def rhs(z, y, u):
            return observers.cfo_derivatives(*z, *y, u, gains.l1, gains.l2, gains.l3, gains.filter_gain, R1, R2)

        def fhat(z, y):
            return observers.cfo_estimate(*z, *y, gains.l1, gains.l2, gains.l3)
    else:
        def rhs(z, y, u):
            return observers.eso_derivatives(*z, y[0], y[1], u, gains.le1, gains.le2, gains.le3, gains.le4, R1, R2)

        def fhat(z, y):
            return z[3]
    return rhs, fhat


@pytest.mark.parametrize("observer", ["cfo", "eso"])
def test_observer_equations_reproduce_the_sinusoidal_error(observer):
    """solve_ivp of dynamics' observer on a jerk-form plant (any R1, R2, u): e4 matches E/F at w."""
    gains = design_gains(observer, 20.0, "paper")
    R1, R2 = -150.0, 3.0
    c, a, b, w = 2.0, 5.0, -1.5, math.pi
    rhs, fhat = _observer_rhs(gains, R1, R2)

    def f_u(t):
        return c + a * math.sin(w * t) + b * math.cos(w * t)

    def u(t):
        return 0.4 * math.sin(2.3 * t)

    def deriv(t, state):
        x, z = state[:3], state[3:]
        dx = [x[1], x[2], R1 * x[1] + R2 * u(t) + f_u(t)]
        return [*dx, *rhs(z, x, u(t))]

    period = 2 * math.pi / w
    t_end = 60 / 20.0 + period
    t_eval = np.linspace(t_end - period, t_end, 400)
    sol = solve_ivp(deriv, (0, t_end), np.zeros(7), method="DOP853", rtol=1e-12, atol=1e-13, t_eval=t_eval)
    assert sol.success
    e = np.array([f_u(t) - fhat(sol.y[3:, i], sol.y[:3, i]) for i, t in enumerate(sol.t)])
    G = tracking.error_tf(gains)
    expected = (evaluate(G, 0.0).real * c + np.real(evaluate(G, 1j * w) * (b - 1j * a) * np.exp(1j * w * sol.t)))
    amplitude = abs(evaluate(G, 1j * w)) * math.hypot(a, b)
    np.testing.assert_allclose(e, expected, atol=1e-6 * amplitude + 1e-12 * abs(c))


def _linear_maps(gains, R1):
    """Observer matrices read off dynamics at unit vectors: dz = Mz z + My y, fhat = Cz z + Cy y."""
    rhs, fhat = _observer_rhs(gains, R1, 0.0)
    eye4, eye3 = np.eye(4), np.eye(3)
    Mz = np.array([rhs(eye4[i], np.zeros(3), 0.0) for i in range(4)]).T
    My = np.array([rhs(np.zeros(4), eye3[i], 0.0) for i in range(3)]).T
    Cz = np.array([fhat(eye4[i], np.zeros(3)) for i in range(4)])
    Cy = np.array([fhat(np.zeros(4), eye3[i]) for i in range(3)])
    return Mz, My, Cz, Cy


@settings(max_examples=30, deadline=None)
@given(gains=any_gains, x=st.floats(-2, 2), y=st.floats(0.01, 2))
def test_noise_tfs_equal_numeric_observer_response(gains, x, y):
    """Fhat/N_i(s) = Cz (sI - Mz)^-1 My_i + Cy_i with the maps of the observer equations."""
    from ehss_design.model.jerk_form import jerk_coefficients

    R1 = jerk_coefficients().R1
    Mz, My, Cz, Cy = _linear_maps(gains, R1)
    point = complex(x, y) * float(np.max(np.abs(tracking.error_poles(gains))))
    response = Cz @ np.linalg.solve(point * np.eye(4) - Mz, My) + Cy
    tfs = tracking.noise_tfs(gains)
    for i, sensor in enumerate(tracking.SENSORS):
        if sensor in tfs:
            assert evaluate(tfs[sensor], point) == pytest.approx(response[i], rel=1e-7, abs=1e-9 * abs(response).max())
        else:
            assert response[i] == 0


# ----------------------------------------------------------------------------- frequency response

@settings(max_examples=30, deadline=None)
@given(bandwidth=st.floats(1.0, 5000.0), ratio=st.floats(1e-3, 0.5))
def test_eso_phase_lag_closed_form(bandwidth, ratio):
    """Paper pattern: Fhat/F = (w^2 4w^2)^2/p, lag = 2 atan(w/omega) + 2 atan(w/(4 omega))."""
    gains = design_gains("eso", bandwidth, "paper")
    w = ratio * bandwidth
    lag = 2 * math.degrees(math.atan(w / bandwidth)) + 2 * math.degrees(math.atan(w / (4 * bandwidth)))
    assert tracking.phase_lag_deg(tracking.estimate_tf(gains), w) == pytest.approx(lag, rel=1e-8)
    # |E/F| = |jw| |(jw)^3 + le1 (jw)^2 + le2 jw + le3| / |p(jw)| with p = (s+omega)^2 (s+4 omega)^2
    jw = 1j * w
    p = (jw + bandwidth) ** 2 * (jw + 4 * bandwidth) ** 2
    err = jw * (jw ** 3 + gains.le1 * jw ** 2 + gains.le2 * jw + gains.le3) / p
    assert tracking.error_gain(tracking.error_tf(gains), w) == pytest.approx(abs(err), rel=1e-8)


@settings(max_examples=20, deadline=None)
@given(gains=any_gains)
def test_bode_data_against_statespace(gains):
    r = tracking.frequency_response(gains)
    sys = error_statespace(gains)
    ref = np.array([1j * w * complex(np.squeeze(sys(1j * w))) for w in r.omega[::37]])
    np.testing.assert_allclose(r.error[::37], ref, rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(r.estimate[::37], 1 - ref, rtol=1e-6, atol=1e-12)
    # phases are continuous (no 360-degree jumps) and those of the complex values
    assert np.all(np.abs(np.diff(r.estimate_phase_deg)) < 45)
    np.testing.assert_allclose(np.exp(1j * np.radians(r.estimate_phase_deg)),
                               r.estimate / np.abs(r.estimate), atol=1e-8)


def test_case_profiles_follow_eq5_at_rest():
    """f_u = F(P_L = f_d/A): B terms cancel, leaving -4 beta_e C_t f_d/(V_t m) - df_d/m."""
    from ehss_design.model.parameters import PlantParameters

    p = PlantParameters()
    prof = tracking.lumped_profile("case2", p)
    a = -4 * p.beta_e * p.C_t / (p.V_t * p.m)
    assert prof.constant == pytest.approx(a * 1000.0, rel=1e-12)
    assert prof.sine == pytest.approx(a * 3500.0, rel=1e-12)
    assert prof.cosine == pytest.approx(-3500.0 * math.pi / p.m, rel=1e-12)
    with pytest.raises(InputError, match="case"):
        tracking.lumped_profile("case3")


@pytest.mark.parametrize("module", [tracking, estimation])
def test_docstring_examples_run(module):
    import doctest

    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0


# ----------------------------------------------------------------------------- the comparison

def test_analyze_observers_reads_the_design():
    """Bandwidth and pattern from [observer], frequency from [analysis]; the paper's numbers unchanged."""
    from ehss_design.design import Design

    paper = tracking.analyze_observers(Design.paper(), sweep=False, simulate=False)
    assert paper.settings["bandwidth"] == 450.0 and paper.settings["pattern"] == "paper"
    assert paper.settings["frequency"] == pytest.approx(math.pi)
    assert (paper.cfo.system_type, paper.eso.system_type) == (4, 1)
    assert tuple(paper.cfo.steady_state_error[:4]) == (0.0, 0.0, 0.0, 0.0)
    assert paper.cfo.steady_state_error[4] == pytest.approx(1.5241579027587257e-12, rel=1e-9)
    assert paper.eso.steady_state_error[:2] == pytest.approx((0.0, 1 / 180.0))
    assert math.isinf(paper.eso.steady_state_error[2])
    assert paper.eso.phase_lag_deg_at_frequency == pytest.approx(0.9999868002922421, rel=1e-9)
    assert paper.eso.error_gain_at_frequency == pytest.approx(0.017452465566905228, rel=1e-9)
    assert paper.cfo.noise["x1"].peak_gain == pytest.approx(1822500000.0, rel=1e-9)
    assert paper.eso.noise["x1"].h2_norm == pytest.approx(7448653596.456213, rel=1e-9)
    assert paper.largest_gain_ratio == pytest.approx(360.0)
    assert paper.peak_gain_ratio["x1"] == pytest.approx(paper.eso.noise["x1"].peak_gain / paper.cfo.noise["x1"].peak_gain)
    assert paper.doubling["cfo"]["noise_peak_ratio"] == pytest.approx(8.0) and paper.doubling["eso"]["error_gain_ratio"] < 1
    assert paper.sweep is None
    d = paper.to_dict()
    assert "claims" not in d and set(d["cfo"]["error_tf"]) == {"num", "den"} and d["cfo"]["type"] == 4
    design = Design.paper().with_values({"observer.bandwidth": 300.0, "observer.pattern": "equal",
                                         "analysis.frequency": 2.0})
    other = tracking.analyze_observers(design, sweep=[100.0, 200.0], simulate=False)
    assert other.settings["bandwidth"] == 300.0 and other.settings["frequency"] == 2.0
    assert other.cfo.gains == design_gains("cfo", 300.0, "equal")
    assert list(other.sweep.bandwidth) == [100.0, 200.0] and other.sweep.pattern == "equal"
    assert tracking.analyze_observers(design, frequency=5.0, sweep=False, simulate=False).cfo.frequency == 5.0


def test_transfer_functions_are_python_control_objects():
    import control

    gains = design_gains("eso", 450.0)
    err, est = tracking.error_tf(gains), tracking.estimate_tf(gains)
    assert isinstance(err, control.TransferFunction) and err.input_labels == ["f_u"] and err.output_labels == ["e"]
    # Fhat/F = 1 - E/F, python-control arithmetic
    diff = control.minreal(est - (1 - err), verbose=False)
    assert np.max(np.abs(diff.num[0][0])) <= 1e-6 * np.max(np.abs(est.num[0][0]))
    r = tracking.frequency_response(gains)
    frd = r.data("estimate")
    assert isinstance(frd, control.FrequencyResponseData)
    np.testing.assert_allclose(np.squeeze(frd.complex), r.estimate)


def test_frequency_response_plot():
    import control
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cp = tracking.frequency_response(design_gains("cfo", 450.0)).plot("estimate")
    assert isinstance(cp, control.ControlPlot)
    plt.close("all")


def test_the_time_domain_check_fails_on_a_wrong_prediction(monkeypatch):
    """The rounding floor stays far below a real disagreement: a prediction 1e-4 off fails."""
    from ehss_design.analysis import time_domain

    gains = observers.cfo_gains(450.0)
    exact = time_domain._polynomial_steady_state
    monkeypatch.setattr(time_domain, "_polynomial_steady_state", lambda tf, k, t: exact(tf, k, t) * (1 + 1e-4))
    checks = time_domain.time_domain_checks(gains)
    assert not any(c.agrees for c in checks if c.profile.order >= 0 and c.expected_end != 0)
    assert all(c.agrees for c in checks if c.profile.order < 0)     # the sinusoids do not use it
