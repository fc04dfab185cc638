"""The valve's transport delay (issue 21, item 2): exact in the linearised margins, a Pade approximant in the
state spaces, a command delay in the sampled simulations; each against a derivation made here."""

import cmath
import math

import control
import numpy as np
import pytest

from ehss_design.analysis import margins as margins_
from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.model import actuators
from ehss_design.model.scenarios import case, from_args
from ehss_design.model.schema import read_toml
from ehss_design.simulation import engine
from tests.test_actuator_envelope import closed_loop_matrix, controller_blocks

SERVO = "examples/servo_actuator.toml"


def _servo(delay, controller="pid"):
    tables = read_toml(SERVO)
    tables["valve"]["transport_delay"] = delay
    tables["design"]["controller"] = controller
    return Design.from_dict(tables)


def test_the_pade_approximant_is_the_stated_rational_function():
    """(3,3) Pade of e^{-s T}: (1 - sT/2 + (sT)^2/10 - (sT)^3/120) / (1 + sT/2 + (sT)^2/10 + (sT)^3/120), all-pass."""
    T = 2e-3
    P = control.ss(*actuators.pade_state_space(T))
    for w in (1.0, 100.0, 1000.0, 1e4):
        x = 1j * w * T
        expected = (1 - x / 2 + x ** 2 / 10 - x ** 3 / 120) / (1 + x / 2 + x ** 2 / 10 + x ** 3 / 120)
        assert complex(P(1j * w)) == pytest.approx(expected, rel=1e-12)
        assert abs(P(1j * w)) == pytest.approx(1.0, rel=1e-12)
    # its phase error leads with (n!)^2 / ((2n)! (2n+1)!) (w T)^(2n+1) = (w T)^7 / 100800 (n = 3; w T = 1 here)
    error = cmath.phase(complex(P(1j * 500.0))) + 500.0 * T
    assert error == pytest.approx(1.0 / 100800.0, rel=0.1)


def test_exact_delay_margins_of_a_closed_form_loop():
    """L = k / (s (s + 1)) e^{-s T}: the gain crossover w_c^2 sqrt(1 + w_c^2) = k does not move, PM = 90 - atan(w_c) -
    w_c T [deg], the delay margin is PM0 / w_c - T, and the phase crossover solves atan(w) + w T = 90 deg."""
    k, T = 2.0, 0.1
    L = control.tf([k], [1, 1, 0])
    exact = margins_.with_exact_delay(margins_.loop_margins(L), T)
    w_c = math.sqrt((-1 + math.sqrt(1 + 4 * k * k)) / 2)
    pm0 = 90 - math.degrees(math.atan(w_c))
    assert exact.gain_crossover_frequency == pytest.approx(w_c, rel=1e-9)
    assert exact.phase_margin_deg == pytest.approx(pm0 - math.degrees(w_c * T), rel=1e-9)
    assert exact.delay_margin_s == pytest.approx(math.radians(pm0) / w_c - T, rel=1e-9)
    from scipy.optimize import brentq

    w_p = brentq(lambda w: math.atan(w) + w * T - math.pi / 2, 1e-3, 100.0, xtol=1e-15)
    assert exact.phase_crossover_frequency == pytest.approx(w_p, rel=1e-9)
    assert exact.gain_margin == pytest.approx(w_p * math.sqrt(1 + w_p ** 2) / k, rel=1e-9)
    # the modulus margin: min over w of |1 + L(jw) e^{-jwT}| on a fine grid of its own
    w = np.logspace(-2, 2, 200001)
    direct = np.min(np.abs(1 + k / (1j * w * (1j * w + 1)) * np.exp(-1j * w * T)))
    assert exact.modulus_margin == pytest.approx(direct, rel=1e-6)


def test_the_design_loop_margins_have_the_exact_delay():
    """On the servo actuator: the delayed loop's phase margin is the undelayed one minus w_c tau (its crossover does
    not move), its delay margin the undelayed one minus tau; the closed-loop poles come from the Pade state space."""
    from ehss_design.analysis.closed_loop import analyze_closed_loop

    tau = 1e-3
    plain = analyze_closed_loop(_servo(0.0), "pid", sampling=False)
    delayed = analyze_closed_loop(_servo(tau), "pid", sampling=False)
    w_c = plain.margins.gain_crossover_frequency
    assert delayed.margins.gain_crossover_frequency == pytest.approx(w_c, rel=1e-6)
    assert delayed.margins.phase_margin_deg == pytest.approx(plain.margins.phase_margin_deg - math.degrees(w_c * tau),
                                                             rel=1e-6)
    assert delayed.margins.delay_margin_s == pytest.approx(plain.margins.delay_margin_s - tau, rel=1e-6)
    assert delayed.settings["transport_delay"]["pade_order"] == actuators.PADE_ORDER
    assert len(delayed.eigenvalues) == len(plain.eigenvalues) + actuators.PADE_ORDER


# ----------------------------------------------------------------------------- the sampled simulation

def _command_output(z, y, r, g, m):
    """An open-loop command of the reference only: u = k x_d (recorded as applied at the valve)."""
    return g.k * r.x_d, 0.0


def _command_rates(z, y, r, u, g, m):
    return (0.0,)


@pytest.fixture
def command_probe():
    controller = registry.register(registry.Controller(
        name="command_probe", label="command probe", description="u = k x_d", states=("z0",), gain_names=("k",),
        output=_command_output, rates=_command_rates, design_gains=lambda d: ({"k": 100.0}, {}),
        estimates_disturbance=False), replace=True)
    yield controller
    registry.unregister("command_probe")


@pytest.mark.parametrize("delay_samples", [0.0, 2.0, 2.5, 0.3])
def test_the_sampled_simulation_delays_the_valve_command(command_probe, delay_samples):
    """u(t) at the valve = k x_d(T floor((t - tau) / T)) for t >= tau, 0 before (the valve centred): the command
    computed at the last sample before t - tau, held -- whole samples and fractions of one."""
    T, h = 1e-4, 1e-5
    tau = delay_samples * T
    d = _servo(tau)
    options = engine.EngineOptions(duration=0.02, step=h, output_period=h, sample_period=T, computation_delay=0)
    scenario = from_args(x_d="0.001*sin(50*t) + 0.0005*t", f_d="0", base=case(1))
    run = engine.run(scenario, "command_probe", d.gains("command_probe"), d.plant, options=options,
                     actuator=d.actuator)
    t = run.column("t")
    sample = T * np.floor((t - tau) / T + 1e-9)
    expected = np.where(t >= tau - 1e-12, 100.0 * (0.001 * np.sin(50 * sample) + 0.0005 * sample), 0.0)
    np.testing.assert_allclose(run.column("u"), expected, rtol=0, atol=1e-12)


def test_a_whole_sample_transport_delay_is_a_computation_delay():
    """ESO-BSMC on the servo actuator: a transport delay of two samples with one sample of computation delay is the
    run with three samples of computation delay, step for step."""
    T, h = 2.5e-4, 2.5e-5
    scenario = from_args(x_d="0.01*sin(pi*t)", f_d="100*sin(pi*t)", base=case(2))
    options = engine.EngineOptions(duration=0.3, step=h, sample_period=T, computation_delay=1)
    delayed = _servo(2 * T)
    a = engine.run(scenario, "pid", delayed.gains("pid"), delayed.plant, options=options, actuator=delayed.actuator)
    plain = _servo(0.0)
    b = engine.run(scenario, "pid", plain.gains("pid"), plain.plant, options=options.replace(computation_delay=3),
                   actuator=plain.actuator)
    np.testing.assert_allclose(a.column("x1"), b.column("x1"), rtol=0, atol=1e-15)
    assert np.max(np.abs(a.column("x1") - engine.run(scenario, "pid", plain.gains("pid"), plain.plant,
                                                      options=options, actuator=plain.actuator).column("x1"))) > 1e-9


def test_a_transport_delay_the_simulation_cannot_hold_is_refused():
    d = _servo(1e-3)
    with pytest.raises(InputError, match=r"valve.transport_delay.*sampled controller"):
        engine.run(case(2), "pid", d.gains("pid"), d.plant, actuator=d.actuator)
    odd = _servo(1.5e-5)
    with pytest.raises(InputError, match=r"valve.transport_delay.*whole number of simulation steps"):
        engine.run(case(2), "pid", odd.gains("pid"), odd.plant, actuator=odd.actuator,
                   options=engine.EngineOptions(sample_period=1e-4))


def test_every_envelope_loop_has_the_pade_delay_before_the_valve():
    """The envelope's plant at each point: the model's linearisation driven through the (3,3) Pade approximant,
    composed here: the same closed-loop spectral abscissa at every point."""
    from ehss_design.analysis import envelope as envelope_

    tables = {"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.2},
              "valve": {"dynamics": "first_order", "time_constant": 2e-3, "transport_delay": 1e-3},
              "cylinder": {"type": "single_rod", "area_ratio": 0.6, "dead_volume_1": 2e-5, "dead_volume_2": 3e-5},
              "scenario": {"slow": {"x_d": "0.02*sin(t)", "f_d": "0", "duration": 2.0}}}
    d = Design.from_dict(tables)
    env = envelope_.operating_envelope(d, samples=5)
    assert env.A.shape[1] == 5 + actuators.PADE_ORDER
    Ad, Bd, Cd, Dd = actuators.pade_state_space(1e-3)
    blocks = controller_blocks(d, "pid")
    abscissa = envelope_.EnvelopeLoops(d, "pid", env).spectral_abscissa()
    for i, point in enumerate(env.points):
        lin = actuators.linearize(d.actuator, np.array(list(point["state"].values())), point["u"], point["f_d"])
        A, b = np.asarray(lin.A, float), np.asarray(lin.B, float)[:, :1]
        C = np.asarray(lin.C, float)[[0, 1, 2]]
        Ap = np.block([[A, b @ Cd], [np.zeros((3, 5)), Ad]])                 # u -> Pade -> valve
        bp, Cp = np.vstack([b @ Dd, Bd]), np.hstack([C, np.zeros((3, 3))])
        direct = np.linalg.eigvals(closed_loop_matrix(Ap, bp, Cp, blocks)).real.max()
        assert abscissa[i] == pytest.approx(direct, rel=1e-6, abs=1e-6 * max(1.0, abs(direct)))
