"""Noise gains (H-infinity, H2) and bandwidth dependence against independent references.

References: python-control's Hamiltonian-bisection ``norm(..., "inf", method="scipy")``
and Lyapunov ``norm(..., 2, method="scipy")``, scipy quadrature of ``|G(jw)|^2``,
closed forms for the paper's pattern, and the exact scaling of pattern-placed gains.
"""

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from ehss_design.analysis import noise, tracking
from ehss_design.analysis.transfer import denominator, evaluate, feedthrough, numerator
from ehss_design.design import Design
from ehss_design.design.observers import design_gains
from ehss_design.errors import InputError
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters
from ehss_design.model.symbolic import PATTERNS

small_bandwidth = st.floats(0.5, 5.0)  # well-scaled systems for python-control's norms


def _quad_h2(tf):
    """sqrt(1/pi int_0^inf |G(jw)|^2 dw) by quadrature in log frequency around the poles."""
    w0 = float(np.exp(np.mean(np.log(np.abs(np.roots(denominator(tf)))))))
    g = max(abs(evaluate(tf, 1j * w0 * 10.0 ** u)) for u in np.linspace(-3, 3, 61))

    def integrand(u):  # w = w0 10^u, dw = w ln10 du
        w = w0 * 10.0 ** u
        return (abs(evaluate(tf, 1j * w)) / g) ** 2 * w * math.log(10)

    edges = np.linspace(-12, 12, 49)
    total = sum(quad(integrand, a, b, epsabs=0, epsrel=1e-12, limit=200)[0]
                for a, b in zip(edges[:-1], edges[1:]))
    return g * math.sqrt(total / math.pi)


#: a plant with R1 of order 1 (-3.5 1/s^2), so python-control's bisection sees well-scaled numbers
SMALL_R1 = PlantParameters(beta_e=1e3, B=30.0)


@settings(max_examples=10, deadline=None)
@given(observer=st.sampled_from(["cfo", "eso"]), bandwidth=small_bandwidth, pattern=st.sampled_from(PATTERNS))
def test_peak_gain_equals_hamiltonian_bisection(observer, bandwidth, pattern):
    gains = design_gains(observer, bandwidth, pattern)
    assert abs(jerk_coefficients(SMALL_R1).R1) < 10
    for sensor, tf in tracking.noise_tfs(gains, SMALL_R1).items():
        peak, where = tracking.peak_gain(tf)
        reference = control.norm(tf, "inf", tol=1e-9, method="scipy", print_warning=False)
        # python-control's bisection stops short of the supremum by up to ~2e-6 relative
        # (seen: cfo, butterworth, omega = 3), so the reference is compared at 1e-5; the
        # sharper check is that the peak is attained and is a local maximum.
        assert peak == pytest.approx(reference, rel=1e-5), sensor
        if math.isfinite(where):
            assert abs(evaluate(tf, 1j * where)) == pytest.approx(peak, rel=1e-9)
            for factor in (1 - 1e-3, 1 + 1e-3):
                assert abs(evaluate(tf, 1j * where * factor)) <= peak * (1 + 1e-12)
        else:
            assert abs(feedthrough(tf)) == pytest.approx(peak, rel=1e-12)


@settings(max_examples=12, deadline=None)
@given(observer=st.sampled_from(["cfo", "eso"]), bandwidth=st.floats(0.5, 5000.0),
       pattern=st.sampled_from(PATTERNS))
def test_h2_norm_equals_quadrature(observer, bandwidth, pattern):
    gains = design_gains(observer, bandwidth, pattern)
    for sensor, tf in tracking.noise_tfs(gains).items():
        if feedthrough(tf) != 0:
            assert tracking.h2_norm(tf) == math.inf
            tf = noise.band_limited(tf, 7.0 * bandwidth)
        assert tracking.h2_norm(tf) == pytest.approx(_quad_h2(tf), rel=1e-7), sensor


@settings(max_examples=15, deadline=None)
@given(bandwidth=small_bandwidth)
def test_h2_norm_equals_python_control_lyapunov(bandwidth):
    gains = design_gains("eso", bandwidth, "paper")
    tf = tracking.noise_tfs(gains, SMALL_R1)["x1"]
    reference = control.norm(tf, 2, method="scipy", print_warning=False)
    assert tracking.h2_norm(tf) == pytest.approx(reference, rel=1e-8)


def test_paper_pattern_noise_closed_forms():
    """x1 noise: CFO = ESO x (1 + s/lam) for equal polynomials; ESO x2 noise = -R1 Fhat/F."""
    w = 450.0
    cfo, eso = design_gains("cfo", w), design_gains("eso", w)
    ncfo, neso = tracking.noise_tfs(cfo), tracking.noise_tfs(eso)
    R1 = jerk_coefficients().R1
    for x in (0.1, 10.0, 450.0, 1e4, 1e6):
        s = 1j * x
        assert evaluate(ncfo["x1"], s) == pytest.approx(evaluate(neso["x1"], s) * (1 + s / cfo.lam), rel=1e-9)
        assert evaluate(neso["x2"], s) == pytest.approx(-R1 * evaluate(tracking.estimate_tf(eso), s), rel=1e-9)
        # CFO direct feedthrough of each sensor: l3, l2, l1
    assert feedthrough(ncfo["x1"]) == pytest.approx(cfo.l3)
    assert feedthrough(ncfo["x2"]) == pytest.approx(cfo.l2)
    assert feedthrough(ncfo["x3"]) == pytest.approx(cfo.l1)
    # so the CFO's peak x1 gain is at least the ESO's everywhere
    assert tracking.peak_gain(ncfo["x1"])[0] >= tracking.peak_gain(neso["x1"])[0]


@pytest.mark.parametrize("observer", ["cfo", "eso"])
@pytest.mark.parametrize("pattern", PATTERNS)
def test_pattern_gains_scale_exactly_with_bandwidth(observer, pattern):
    """G_omega(s) = omega^3 G_1(s/omega) for x1 noise, E/F(jw) scales as w/omega."""
    design = Design.paper().with_values({"observer.pattern": pattern})
    sweep = tracking.bandwidth_dependence(design, [100.0, 200.0, 400.0], frequency=1.0)
    assert sweep.pattern == pattern
    peaks = sweep.noise_peak_gain[observer]["x1"]
    np.testing.assert_allclose(peaks[1:] / peaks[:-1], 8.0, rtol=1e-6)
    if observer == "eso":
        h2 = sweep.noise_h2["eso"]["x1"]
        np.testing.assert_allclose(h2[1:] / h2[:-1], 8.0 * math.sqrt(2.0), rtol=1e-6)
    # error gain at w << omega: ~ (w/omega)^type
    kind = 4 if observer == "cfo" else 1
    gain = sweep.error_gain[observer]
    np.testing.assert_allclose(gain[1:] / gain[:-1], 0.5 ** kind, rtol=1e-3)


def test_intensity_scales_rms_and_validates():
    gains = design_gains("eso", 450.0)
    one = tracking.noise_analysis(gains)
    four = tracking.noise_analysis(gains, intensity={"x1": 4.0})
    assert four["x1"].rms == pytest.approx(2 * one["x1"].rms, rel=1e-12)
    assert four["x2"].rms == pytest.approx(one["x2"].rms, rel=1e-12)
    with pytest.raises(InputError, match="x4"):
        tracking.noise_analysis(gains, intensity={"x4": 1.0})
    with pytest.raises(InputError, match="sensor_bandwidth"):
        tracking.noise_analysis(gains, sensor_bandwidth=-1.0)


def _old_h2_norm(num, den):
    """The previous hand-written H2 norm: controllability Gramian of the frequency-scaled companion form."""
    import scipy.linalg

    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    n = len(den) - 1
    w0 = abs(den[-1]) ** (1.0 / n)
    den_n = den * w0 ** np.arange(n, -1, -1)
    num_n = num * w0 ** np.arange(len(num) - 1, -1, -1)
    num_n, den_n = num_n / den_n[0], den_n / den_n[0]
    g = np.max(np.abs(num_n))
    sys = control.tf2ss(control.tf(num_n / g, den_n))
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(g * math.sqrt(w0) * math.sqrt(max(float((C @ P @ C.T)[0, 0]), 0.0)))


@pytest.mark.parametrize("observer", ["cfo", "eso"])
@pytest.mark.parametrize("bandwidth", [0.5, 45.0, 450.0, 5000.0])
def test_h2_norm_equals_the_previous_closed_form(observer, bandwidth):
    """control.norm(sys, 2) (in scaled frequency) against the former Gramian code, every finite channel."""
    gains = design_gains(observer, bandwidth, "paper")
    for sensor, tf in tracking.noise_tfs(gains).items():
        if feedthrough(tf) != 0:
            tf = noise.band_limited(tf, 7.0 * bandwidth)
        reference = _old_h2_norm(numerator(tf), denominator(tf))
        assert tracking.h2_norm(tf) == pytest.approx(reference, rel=1e-9), sensor


def test_h2_norm_of_the_paper_observers_unscaled():
    """At 450 rad/s python-control's norm of the unscaled polynomials agrees to 1e-9 as well."""
    gains = design_gains("eso", 450.0, "paper")
    tf = tracking.noise_tfs(gains)["x1"]
    assert control.norm(tf, 2, print_warning=False) == pytest.approx(tracking.h2_norm(tf), rel=1e-9)
