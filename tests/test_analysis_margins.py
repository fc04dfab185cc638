"""Why the margins are computed on the loop's transfer function, and where python-control is not used.

References: a 40-digit mpmath evaluation of the loop's state space (independent of
python-control and of double-precision conditioning), closed forms, the Nyquist
criterion with the closed-loop eigenvalues.
"""

import math
import warnings

import control
import mpmath
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis import closed_loop, margins
from ehss_design.analysis.transfer import evaluate, numerator
from ehss_design.design import Design

PAPER = Design.paper()
CASES = {
    "cfo": (PAPER, "cfo", 0.0), "eso": (PAPER, "eso", 0.0), "pid": (PAPER, "pid", 0.0),
    "ladrc": (PAPER, "ladrc", 0.0), "cfo_loaded": (PAPER, "cfo", 1000.0),
    "cfo_heavy": (PAPER.with_values({"plant.m": 3000.0}), "cfo", 0.0),
}


@pytest.fixture(scope="module")
def results():
    return {k: closed_loop.analyze_closed_loop(d, c, load=load, sampling=False) for k, (d, c, load) in CASES.items()}


def _reference(loop, w, digits=40):
    """C (jw I - A)^-1 B + D in mpmath with ``digits`` significant digits."""
    with mpmath.workdps(digits):
        A = mpmath.matrix(np.asarray(loop.A).tolist())
        B = mpmath.matrix(np.asarray(loop.B).tolist())
        C = mpmath.matrix(np.asarray(loop.C).tolist())
        out = []
        for wi in w:
            x = mpmath.lu_solve(mpmath.eye(A.rows) * mpmath.mpc(0, wi) - A, B)
            out.append(complex((C * x)[0]) + float(loop.D[0, 0]))
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_transfer_function_evaluation_matches_40_digit_state_space(results, case):
    r = results[case]
    w = np.logspace(-2, 6, 33)
    reference = _reference(r.loop_state_space, w)
    assert_allclose(evaluate(r.margins.loop, 1j * w), reference, rtol=1e-8)
    assert_allclose(np.sort_complex(np.asarray(r.margins.loop.poles())), np.sort_complex(np.linalg.eigvals(r.loop_state_space.A)),
                    rtol=1e-6, atol=1e-9)


@pytest.mark.slow
def test_loop_transfer_function_is_exact_below_one_rad_s(results):
    """At 0.01 and 0.1 rad/s (five poles at the origin, where a double-precision ``(jw I - A)^-1 B``
    loses digits) the loop's transfer function matches the 40-digit reference, the sign of Im L
    included, for the paper's plant and for m = 3000 kg.

    Whether python-control's own state-space evaluation happens to get these values right depends on
    the BLAS kernel, so nothing here asserts what it returns."""
    w = np.array([1e-2, 1e-1])
    for case in ("cfo", "cfo_heavy"):
        r = results[case]
        reference = _reference(r.loop_state_space, w)
        value = evaluate(r.margins.loop, 1j * w)
        assert_allclose(value, reference, rtol=1e-8)
        assert np.all(np.sign(value.imag) == np.sign(reference.imag)), case


@pytest.mark.slow
def test_the_loop_users_get_is_the_exact_one(results):
    """``ClosedLoopAnalysis.loop`` is the transfer function: python-control's own frequency response
    of it matches the 40-digit reference at 0.01 rad/s, and its Nyquist count is 0 for these stable loops."""
    w = np.array([1e-2, 1e-1, 1e3])
    for case in ("cfo", "cfo_heavy", "eso"):
        r = results[case]
        assert isinstance(r.loop, control.TransferFunction) and r.loop is r.margins.loop
        response = np.squeeze(control.frequency_response(r.loop, w).complex)
        assert_allclose(response, _reference(r.loop_state_space, w), rtol=1e-8)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            count = control.nyquist_response(r.loop, warn_encirclements=False, warn_nyquist=False).count
        assert count == 0, case


@pytest.mark.slow
def test_nyquist_count_on_the_transfer_function(results):
    """Nyquist: N + P = Z = 0 for every stable loop here, counted on the loop's transfer function."""
    for case, r in results.items():
        assert r.stable and r.margins.open_loop_rhp_poles == 0
        assert r.margins.nyquist_encirclements == 0, case


@pytest.mark.slow
def test_stability_margins_misses_the_infimum_at_high_frequency(results):
    """CFO: |1 + L| falls towards 1 as w -> inf; python-control's sm is its stationary minimum (5.11 at 982 rad/s)."""
    m = results["cfo"].margins
    assert m.stationary_modulus_margin == pytest.approx(5.1115, rel=1e-4)
    assert m.modulus_margin == 1.0 and math.isinf(m.sensitivity_peak_frequency)
    w = np.logspace(-2, 7, 20001)
    rd = np.abs(1 + evaluate(m.loop, 1j * w))
    assert rd.min() >= 1.0 and rd[-1] == pytest.approx(1.0, abs=1e-3)
    for case in ("eso", "pid", "ladrc", "cfo_loaded"):
        m = results[case].margins
        if math.isfinite(m.sensitivity_peak_frequency):
            assert m.modulus_margin == pytest.approx(m.stationary_modulus_margin, rel=1e-6), case


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_stability_margins_crossovers_are_crossings(results, case):
    """Every crossover python-control returns is one: |L(j wgc)| = 1, L(j wpc) real and negative."""
    m = results[case].margins
    for w, pm in zip(m.gain_crossover_frequencies, m.phase_margins_deg):
        L = complex(evaluate(m.loop, 1j * w))
        assert abs(L) == pytest.approx(1.0, rel=1e-8)
        assert (math.degrees(np.angle(L)) + 360.0) % 360.0 - 180.0 == pytest.approx(pm, abs=1e-6)
    for w, gm in zip(m.phase_crossover_frequencies, m.gain_margins):
        L = complex(evaluate(m.loop, 1j * w))
        assert L.real < 0 and abs(L.imag) <= 1e-8 * abs(L)
        assert 1 / abs(L) == pytest.approx(gm, rel=1e-8)


@pytest.mark.slow
def test_heavy_plant_has_no_spurious_low_frequency_crossings(results):
    """The former own sweep found 18 phase crossovers near 0.012 rad/s for m = 3000 kg (round-off)."""
    m = results["cfo_heavy"].margins
    assert all(w > 1.0 for w in m.phase_crossover_frequencies)
    assert len(m.phase_crossover_frequencies) == 1


def test_transfer_function_of_a_state_space_drops_round_off_leading_terms():
    L = control.ss(control.tf([4.0], [1.0, 3.0, 3.0, 1.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tf = margins.as_transfer_function(L)
        poles = tf.poles()
    assert_allclose(numerator(tf), [4.0])
    assert_allclose(np.sort_complex(poles), [-1, -1, -1], atol=1e-4)


def test_loop_margins_input_checks():
    from ehss_design.errors import InputError

    with pytest.raises(InputError, match="SISO"):
        margins.loop_margins(control.ss(np.zeros((1, 1)), np.ones((1, 2)), np.ones((1, 1)), np.zeros((1, 2))))
    with pytest.raises(InputError, match="continuous"):
        margins.loop_margins(control.tf([1.0], [1.0, -0.5], 0.1))
    with pytest.raises(InputError, match="StateSpace"):
        margins.loop_margins([1.0, 2.0])


@pytest.mark.parametrize("load", [0.0, 500.0, -2000.0])
def test_nyquist_verdict_agrees_with_the_eigenvalues_under_load(load):
    # Under load the ESO-BSMC loop's pole at the origin came out of ss2tf at +9e-15, which
    # nyquist_response took for an unstable pole (-2 encirclements for a stable loop). The
    # Nyquist verdict must agree with the closed loop's eigenvalues, computed independently.
    design = Design.paper()
    for name in ("eso", "cfo"):
        result = closed_loop.analyze_closed_loop(design, name, load=load, sampling=False)
        assert result.margins.nyquist_stable == result.stable
        assert result.margins.open_loop_rhp_poles == 0
        origin = [p for p in result.margins.loop.poles() if abs(p) < 1e-6]
        assert all(p == 0 for p in origin) and origin  # exactly at the origin, none beside it


# ----------------------------------------------------------------------------- disk margins, vectorised

from hypothesis import given, settings, strategies as st   # noqa: E402


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), order=st.integers(1, 5), integrators=st.integers(0, 2))
def test_disk_margin_curves_equal_python_controls_disk_margins(seed, order, integrators):
    # random loops with real and complex poles, some integrators: the same alpha, gain and phase margins
    rng = np.random.default_rng(seed)
    poles = -np.abs(rng.lognormal(0.0, 1.5, size=order)) + 0j
    if order >= 2:
        poles[:2] = -abs(rng.lognormal()) * (rng.uniform(0.05, 1.0) + np.array([1j, -1j]) * rng.uniform(0.2, 3.0))
    den = np.real(np.poly(np.concatenate([poles, np.zeros(integrators)])))
    num = np.real(np.poly(-np.abs(rng.lognormal(0.0, 1.0, size=max(order - 2, 0))))) * rng.lognormal(0.0, 2.0)
    loop = control.tf(num, den)
    w = np.geomspace(1e-3, 1e3, 400)
    reference = [np.asarray(v, dtype=float) for v in control.disk_margins(loop, w, returnall=True)]
    ours = margins.disk_margin_curves(evaluate(loop, 1j * w))
    assert_allclose(ours[0], reference[0], rtol=1e-9)
    # the margins where they are well conditioned: 1 - alpha/2 cancels as alpha -> 2 (gain margin -> inf)
    fair = np.abs(1.0 - reference[0] / 2.0) > 1e-5
    for got, expected in zip(ours[1:], reference[1:]):
        finite = fair & np.isfinite(expected)
        assert np.array_equal(finite, fair & np.isfinite(got))
        assert_allclose(got[finite], expected[finite], rtol=1e-7, atol=1e-9)


def test_disk_margin_of_an_integrator_in_closed_form():
    # L = k/s: S - 1/2 = (s - k) / (2 (s + k)) has modulus 1/2 everywhere, so alpha = 2 at every frequency:
    # gamma_min = 0 and gamma_max = inf, an infinite gain margin and a 90 deg phase margin
    response = evaluate(control.tf([3.0], [1.0, 0.0]), 1j * np.geomspace(0.1, 10, 7))
    alpha, gain_db, phase = margins.disk_margin_curves(response)
    assert_allclose(alpha, 2.0, rtol=1e-12)
    assert np.all(np.isinf(gain_db))
    assert_allclose(phase, 90.0)
