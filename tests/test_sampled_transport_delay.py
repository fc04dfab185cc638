"""The valve's transport delay in the sampled-data analyses (issue 21): the exact zero-order-hold discretisation of
a plant with an input delay (Astrom and Wittenmark, Computer-Controlled Systems, sec. 2.3) instead of a Pade
approximant, at rest and over the envelope; each against a derivation made here."""

import math

import control
import numpy as np
import pytest

from ehss_design.analysis import sampled
from ehss_design.analysis.envelope import EnvelopeLoops, operating_envelope
from ehss_design.design import Design, registry
from ehss_design.model import actuators


def _transfer(A, B, C, z):
    """``C (z I - A)^-1 B`` (first output) at each ``z``."""
    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    n = A.shape[0]
    return np.array([(C[:1] @ np.linalg.solve(zk * np.eye(n) - A, B))[0, 0] for zk in z])


POINTS = np.array([0.3 + 0.2j, -0.5 + 0.1j, 1.3 * np.exp(0.7j), np.exp(0.05j), np.exp(2.0j), -1.0 + 0.0j, 2.0])


def _stiff_plant():
    """A third-order plant with a fast, lightly damped pair and an integrator (like a valve-driven cylinder)."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -4.0e6, -800.0]])
    return control.ss(A, [[0.0], [0.0], [3.0e6]], np.eye(3), np.zeros((3, 1)))


def test_without_a_delay_the_sampled_plant_is_the_zoh_one():
    """tau_d = 0: the delayed discretisation is control.sample_system's (to its rounding), and the at-rest loop takes
    exactly today's path (control.sample_system of its balanced plant, bit for bit)."""
    P, Ts = _stiff_plant(), 2e-4
    plain = control.sample_system(P, Ts, method="zoh")
    delayed = sampled.sample_with_input_delay(P, Ts, 0.0)
    np.testing.assert_allclose(delayed.A, plain.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(delayed.B, plain.B, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(delayed.C, plain.C)
    loop = sampled.SampledLoop(P, "pid", Design.paper().gains("pid"), Design.paper().nominal_model)
    (Ap, Bp, Cp), _ = loop.matrices(Ts)
    today = control.sample_system(loop.plant, Ts, method="zoh")
    np.testing.assert_array_equal(Ap, today.A)
    np.testing.assert_array_equal(Bp, today.B)
    assert loop.transport_delay == 0.0


@pytest.mark.parametrize("samples", [1, 3])
def test_a_delay_of_whole_samples_is_the_zoh_plant_followed_by_unit_delays(samples):
    """tau_d = d T: the undelayed ZOH plant in series with z^-d (composed by python-control here), at points in and
    outside the unit circle, and the same poles (the plant's and d at z = 0)."""
    P, Ts = _stiff_plant(), 2e-4
    delayed = sampled.sample_with_input_delay(P, Ts, samples * Ts)
    shift = control.ss(control.tf([1.0], [1.0] + [0.0] * samples, Ts))
    composed = control.series(shift, control.sample_system(P, Ts, method="zoh"))
    assert delayed.nstates == P.nstates + samples
    for row in range(3):
        ours = _transfer(delayed.A, delayed.B, delayed.C[row:row + 1], POINTS)
        theirs = _transfer(composed.A, composed.B, composed.C[row:row + 1], POINTS)
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12 * np.max(np.abs(theirs)))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(delayed.A)),
                               np.sort_complex(np.linalg.eigvals(composed.A)), atol=1e-9)


@pytest.mark.parametrize("delay_samples", [0.3, 0.75, 2.4, 5.999])
def test_first_order_plant_with_a_fractional_delay_is_the_modified_z_transform(delay_samples):
    """e^{-s tau} a / (s + a) with ZOH: H(z) = (1 - z^-1) z^-d Z_m{a / (s (s + a))} with m = 1 - tau'/T,
    Z_m{1/s - 1/(s + a)} = 1/(z - 1) - e^{-a m T} / (z - e^{-a T}) (Astrom and Wittenmark sec. 2.3)."""
    a, T = 300.0, 1e-3
    tau = delay_samples * T
    d = math.floor(delay_samples)
    m = 1.0 - (tau - d * T) / T
    plant = control.ss([[-a]], [[a]], [[1.0]], [[0.0]])
    H = sampled.sample_with_input_delay(plant, T, tau)
    z = POINTS
    expected = (1 - 1 / z) * z ** (-d) * (1 / (z - 1) - math.exp(-a * m * T) / (z - math.exp(-a * T)))
    np.testing.assert_allclose(_transfer(H.A, H.B, H.C, z), expected, rtol=1e-12)
    assert H.nstates == 1 + d + 1


# ----------------------------------------------------------------------------- the stability limit of a delayed loop

def _p_output(z, y, r, g, m):
    """u = -kp x1 (a proportional controller)."""
    return -g.kp * y.x1, 0.0


def _p_rates(z, y, r, u, g, m):
    return (-g.c * z[0],)                   # a decoupled, decaying state: the registry wants one


@pytest.fixture
def proportional():
    controller = registry.register(registry.Controller(
        name="p_probe", label="P probe", description="u = -kp x1", states=("z0",), gain_names=("kp", "c"),
        output=_p_output, rates=_p_rates, design_gains=lambda d: ({"kp": 1.0, "c": 1.0}, {}),
        estimates_disturbance=False), replace=True)
    yield controller
    registry.unregister("p_probe")


K_PLANT, K_P = 2.0, 500.0          # x' = k u(t - tau), u = -K x: loop gain g = k K = 1000 1/s


def _integrator():
    return control.ss([[0.0]], [[K_PLANT]], [[1.0], [0.0], [0.0]], np.zeros((3, 1)))


def _integrator_loop(delay, plant=None):
    return sampled.SampledLoop(_integrator() if plant is None else plant, "p_probe",
                               registry.ControllerGains.build(registry.get("p_probe"), {"kp": K_P, "c": 1.0}),
                               (0.0, 1.0), "zoh", transport_delay=0.0 if plant is not None else delay)


def _characteristic_radius(T, tau, g=K_PLANT * K_P):
    """Largest |z| of the closed loop derived by hand: with tau = d T + tau', x[k+1] = x[k] - g (T - tau') x[k-d]
    - g tau' x[k-d-1], so z^(d+1) (z - 1) + g ((T - tau') z + tau') = 0."""
    d = math.floor(tau / T)
    frac = tau - d * T
    coefficients = np.zeros(d + 3)
    coefficients[0], coefficients[1] = 1.0, -1.0
    coefficients[-2] += g * (T - frac)          # (with d = 0 the z^1 term holds both)
    coefficients[-1] += g * frac
    return float(np.max(np.abs(np.roots(coefficients))))


def _derived_limit(tau):
    """The first period at which the hand-derived loop turns unstable: a fine scan, then brentq."""
    from scipy.optimize import brentq

    periods = np.geomspace(tau / 150, 10 * tau + 1e-2, 600)
    radii = [_characteristic_radius(T, tau) for T in periods]
    first = next(i for i, r in enumerate(radii) if r >= 1.0)
    return brentq(lambda T: _characteristic_radius(T, tau) - 1.0, periods[first - 1], periods[first], xtol=1e-15)


def test_short_delay_limit_is_the_jury_bound(proportional):
    """tau < T at the limit (d = 0): z^2 + (g (T - tau) - 1) z + g tau; Jury: g tau < 1 and T < 2/g + 2 tau. With g tau
    = 0.5: T* = 3 ms, which the toolkit's scan and bisection find (to BISECTION_RTOL)."""
    tau, g = 0.5e-3, K_PLANT * K_P
    limit = 2.0 / g + 2.0 * tau
    assert _derived_limit(tau) == pytest.approx(limit, rel=1e-9)
    check = sampled.sampling_check(_integrator_loop(tau))
    assert check.max_stable_period_s <= limit <= check.max_stable_period_s * (1 + sampled.BISECTION_RTOL)


def test_long_delay_limit_is_the_characteristic_polynomials_and_not_the_pades(proportional):
    """g tau = 1.56 (the continuous loop holds up to pi/2): the sampled loop turns unstable at T* = 21.62 us, the
    delay 72 samples (past MAX_SHIFT_STATES: decided by the argument principle, as on the scan's shorter periods,
    down to 1560 samples at 1 us). The toolkit finds the derived T* to BISECTION_RTOL; the (3,3) Pade approximant in
    its place (today's state space) gives 21.98 us, 1.7 % long: its phase error (w tau)^7 / 100800 at the crossover
    w tau = 1.56 is 2.2e-4 rad, against the margin pi/2 - 1.56 = 0.011 rad the sample's half-period spends."""
    tau = 1.56e-3
    derived = _derived_limit(tau)
    check = sampled.sampling_check(_integrator_loop(tau))
    assert check.max_stable_period_s <= derived <= check.max_stable_period_s * (1 + sampled.BISECTION_RTOL)
    assert 21e-6 < derived < 22e-6 and sampled.MAX_SHIFT_STATES < tau / derived < 80
    Ad, Bd, Cd, Dd = actuators.pade_state_space(tau)
    pade = control.ss(np.block([[np.zeros((1, 1)), K_PLANT * Cd], [np.zeros((3, 1)), Ad]]),
                      np.vstack([K_PLANT * Dd, Bd]), np.hstack([np.eye(3)[:, :1], np.zeros((3, 3))]), np.zeros((3, 1)))
    approximated = sampled.sampling_check(_integrator_loop(0.0, plant=pade)).max_stable_period_s
    assert abs(approximated / derived - 1) > 10 * sampled.BISECTION_RTOL


@pytest.mark.parametrize("gain", [300.0, 500.0, 560.0])
def test_the_argument_principle_counts_the_eigenvalues_outside(proportional, gain, monkeypatch):
    """A delay of 80 samples (past MAX_SHIFT_STATES): the unstable poles counted by the argument principle are those
    of the whole state space's eigenvalues, and the stable loop's radius bounds its spectral radius within 1 % of
    1 - r; also on a circle inside the unit circle."""
    tau, T = 1.55e-3, 1.55e-3 / 80.25
    loop = sampled.SampledLoop(_integrator(), "p_probe",
                               registry.ControllerGains.build(registry.get("p_probe"), {"kp": gain, "c": 1.0}),
                               (0.0, 1.0), "zoh", transport_delay=tau)
    assert loop._long_delay(T) is not None
    A0, G0, G1, F, d = loop._long_loop(T, loop._long_delay(T))
    eig = np.abs(np.linalg.eigvals(loop.closed(T)))
    for radius in (1.0, 0.999, 0.99):
        count = sampled.unstable_pole_count(A0[None], G0[None], G1[None], F[None], d, radius)[0]
        assert count == np.sum(eig >= radius)
    r = loop.radius(T)
    if eig.max() < 1.0:
        assert eig.max() <= r <= 1 - 0.99 * (1 - eig.max())
    else:
        assert r == 1.0 + np.sum(eig >= 1.0)
    assert (gain < 540) == (eig.max() < 1.0)


# ----------------------------------------------------------------------------- an actuator's loops: at rest and the envelope

def _valve_design(delay):
    """The two-chamber model behind a 0.2-ms first-order valve (tests/test_transport_delay.py's)."""
    return Design.from_dict({"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.02},
                             "valve": {"dynamics": "first_order", "time_constant": 2e-4, "transport_delay": delay}})


def test_the_envelope_has_the_plant_without_the_pade_states():
    env = operating_envelope(_valve_design(2.5e-4))
    plain = operating_envelope(_valve_design(0.0))
    assert env.transport_delay == 2.5e-4 and env.A.shape[1] == plain.A.shape[1] + actuators.PADE_ORDER
    A0, B0, C0 = env.undelayed
    assert A0.shape == (len(env.points),) + plain.A.shape[1:] and B0.shape[1] == C0.shape[2] == A0.shape[1]
    assert plain.undelayed is None and plain.transport_delay == 0.0


@pytest.mark.parametrize("delay", [2.5e-4, 1e-3])
def test_the_envelope_at_rest_is_the_at_rest_loop(delay):
    """PID on the valve design: the envelope's spectral radius at its rest points is the at-rest loop's (in the
    eigenvalue range; past it both say stable or unstable alike), and both give the same largest stable period."""
    from ehss_design.analysis.closed_loop import analyze_closed_loop

    d = _valve_design(delay)
    op = analyze_closed_loop(d, "pid", sampling=False).operating_point
    at_rest = sampled.sampled_loop(d, "pid", op, "zoh")
    env = operating_envelope(d)
    stacked = sampled.EnvelopeSampled(EnvelopeLoops(d, "pid", env), "zoh")
    unstable = 0
    for Ts in (1e-5, 7e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.08, 0.2, 0.5):
        ours, theirs = at_rest.radius(Ts), stacked.radii(Ts, 0, env.rest)
        assert np.all((theirs < 1.0) == (ours < 1.0))
        if ours > 1.0 + 1e-6 and at_rest._long_delay(Ts) is None:     # (a stable one: the envelope keeps a
            np.testing.assert_allclose(theirs, ours, rtol=1e-6)          # slow pressure mode at 1 - 1e-12)
            unstable += 1
    assert unstable >= 2
    limit = sampled.sampling_check(at_rest).max_stable_period_s
    assert sampled.analyze_sampled(d, "pid", methods=("zoh",)).methods["zoh"]["at_rest"] == pytest.approx(
        limit, rel=sampled.BISECTION_RTOL)


def test_the_transport_delay_composes_with_the_computation_delay():
    """Over the envelope at Ts: a transport delay of 2 Ts is the old code's computation delay of 2 samples, and a
    transport delay tau with one sample of computation delay is tau + Ts without."""
    Ts = 1e-4
    plain = operating_envelope(_valve_design(0.0))
    old = sampled.EnvelopeSampled(EnvelopeLoops(_valve_design(0.0), "pid", plain), "zoh")
    whole = sampled.EnvelopeSampled(EnvelopeLoops(_valve_design(2 * Ts), "pid"), "zoh")
    np.testing.assert_allclose(whole.radii(Ts, 0), old.radii(Ts, 2), rtol=1e-9)
    np.testing.assert_allclose(whole.radii(Ts, 1), old.radii(Ts, 3), rtol=1e-9)
    fraction = sampled.EnvelopeSampled(EnvelopeLoops(_valve_design(1.4 * Ts), "pid"), "zoh")
    later = sampled.EnvelopeSampled(EnvelopeLoops(_valve_design(2.4 * Ts), "pid"), "zoh")
    np.testing.assert_allclose(fraction.radii(Ts, 1), later.radii(Ts, 0), rtol=1e-12)
    assert np.max(np.abs(fraction.radii(Ts, 0) - whole.radii(Ts, 0))) > 1e-6


def test_closed_loop_settings_say_the_sampling_is_exact():
    from ehss_design.analysis.closed_loop import analyze_closed_loop

    settings = analyze_closed_loop(_valve_design(2.5e-4), "pid", sampling=("zoh",)).settings["transport_delay"]
    assert "sampling" in settings["exact"] and "sampling" not in settings["pade"]
