"""The valve's transport delay (issue 21, item 2): exact in the linearised margins, a Pade approximant in the
continuous state spaces (exact in the sampled-data analyses: tests/test_sampled_transport_delay.py), a command delay
in the sampled and the continuous simulations (against the method-of-steps DDE reference); each against a
derivation made here."""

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


def _servo(delay, controller="pid", **plant):
    tables = read_toml(SERVO)
    tables["valve"]["transport_delay"] = delay
    tables["plant"].update(plant)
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
    odd = _servo(1.5e-5)
    for sample_period in (1e-4, 0.0):                     # the sampled and the continuous controller
        with pytest.raises(InputError, match=r"valve.transport_delay.*whole number of simulation steps"):
            engine.run(case(2), "pid", odd.gains("pid"), odd.plant, actuator=odd.actuator,
                       options=engine.EngineOptions(sample_period=sample_period))


# ----------------------------------------------------------------------------- the continuous simulation

def _first_order_valve(delay):
    """The two-chamber model behind a 0.2-ms first-order valve (tests/test_actuator_engine.py's short stroke)."""
    return Design.from_dict({"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.02},
                             "valve": {"dynamics": "first_order", "time_constant": 2e-4, "transport_delay": delay}})


def test_the_continuous_simulation_delays_the_valve_command_by_whole_steps(command_probe):
    """An open loop (u = k x_d, no load, no perturbation) on the servo actuator without leakage, whose rest state
    is held by the centred valve: with tau_d = L h the valve gets k x_d(t - tau_d), 0 V before tau_d, and every
    state is the undelayed run's L steps earlier, step for step (to rounding)."""
    h, lag = 1e-5, 7
    scenario = from_args(x_d="0.001*sin(50*t) + 0.0005*t", f_d="0", perturbation="0", base=case(1))
    options = engine.EngineOptions(duration=0.02, step=h, output_period=h)
    runs = {}
    for delay in (0.0, lag * h):
        d = _servo(delay, "command_probe", C_t=0.0)
        runs[delay] = engine.run(scenario, "command_probe", d.gains("command_probe"), d.plant, options=options,
                                 actuator=d.actuator)
    plain, delayed = runs[0.0], runs[lag * h]
    t = delayed.column("t")
    expected = np.where(t >= lag * h - 1e-12, 100.0 * (0.001 * np.sin(50 * (t - lag * h)) + 0.0005 * (t - lag * h)),
                        0.0)
    np.testing.assert_allclose(delayed.column("u"), expected, rtol=0, atol=1e-12)
    # to the rest state's own rounding: its force balance leaves 5e-16 m/s^2, a 1e-20 m/s drift before tau_d
    np.testing.assert_allclose(delayed.states[lag:], plain.states[:-lag], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(delayed.states[:lag + 1], np.repeat(plain.states[:1], lag + 1, axis=0), rtol=1e-13,
                               atol=1e-18)
    assert np.ptp(plain.column("x1")) > 1e-5


def test_the_continuous_simulation_converges_to_the_dde_reference_at_fourth_order():
    """CFO-BSMC on the two-chamber model with a first-order valve and tau_d = 0.1 ms, Case 2's load and
    perturbation: the engine at h = 50 and 25 us against the method-of-steps reference (rtol 1e-10).

    With tau_d a whole number of steps the delayed RK4 is RK4 on the method-of-steps system, so its global
    error is C h^4: halving the step divides it by 16 (between 12 and 20 here; a second-order scheme gives 4).
    C is set by the valve's fast mode excited when the first command arrives at tau_d (h / time constant = 1/4
    at 50 us): measured 1.0e-10 m and 6.5e-12 m, held here to 2e-10 and 1.5e-11 m. The delay itself moves the
    position by far more than either (> 1e-7 m)."""
    from ehss_design.simulation import reference

    scenario = from_args(x_d="0.002*sin(pi*t)", base=case(2))
    d = _first_order_valve(1e-4)
    errors = []
    for h in (5e-5, 2.5e-5):
        options = engine.EngineOptions(duration=0.05, step=h, output_period=1e-4)
        run = engine.run(scenario, "cfo", d.gains("cfo"), d.plant, options=options, actuator=d.actuator)
        if not errors:
            solution = reference.reference_solution(scenario, "cfo", d.gains("cfo"), run.column("t"), d.plant,
                                                    actuator=d.actuator)
        errors.append(float(np.max(np.abs(solution.y[0] - run.column("x1")))))
    assert errors[0] <= 2e-10 and errors[1] <= 1.5e-11
    assert 12.0 < errors[0] / errors[1] < 20.0
    plain = _first_order_valve(0.0)
    undelayed = engine.run(scenario, "cfo", plain.gains("cfo"), plain.plant, actuator=plain.actuator,
                           options=engine.EngineOptions(duration=0.05, step=2.5e-5, output_period=1e-4))
    assert np.max(np.abs(undelayed.column("x1") - run.column("x1"))) > 1e-7
    assert np.max(np.abs(np.ptp(run.column("x1")))) > 1e-4


def test_every_envelope_loop_has_the_pade_delay_before_the_valve():
    """The envelope's plant at each point: the model's linearisation driven through the (3,3) Pade approximant,
    composed here: the same closed-loop spectral abscissa at every point where the undelayed envelope's loop is the
    model's (the reduction to the part the command reaches, CONTROLLABLE_RTOL, drops a mode at one scenario point
    of this design, with or without the delay), and at every point the envelope's plant without the delay
    (``undelayed``, what the sampled check discretises) composed with the approximant."""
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
    plain = Design.from_dict({**tables, "valve": {**tables["valve"], "transport_delay": 0.0}})
    plain_env = envelope_.operating_envelope(plain, samples=5)
    assert [p["state"] for p in plain_env.points] == [p["state"] for p in env.points]
    plain_abscissa = envelope_.EnvelopeLoops(plain, "pid", plain_env).spectral_abscissa()
    compared = 0

    def pade_loop(A, b, C):
        n = A.shape[0]
        Ap = np.block([[A, b @ Cd], [np.zeros((3, n)), Ad]])                 # u -> Pade -> valve
        bp, Cp = np.vstack([b @ Dd, Bd]), np.hstack([C, np.zeros((3, 3))])
        return np.linalg.eigvals(closed_loop_matrix(Ap, bp, Cp, blocks)).real.max()

    for i, point in enumerate(env.points):
        lin = actuators.linearize(d.actuator, np.array(list(point["state"].values())), point["u"], point["f_d"])
        A, b = np.asarray(lin.A, float), np.asarray(lin.B, float)[:, :1]
        C = np.asarray(lin.C, float)[[0, 1, 2]]
        model = np.linalg.eigvals(closed_loop_matrix(A, b, C, blocks)).real.max()
        A0, B0, C0 = (M[i] for M in env.undelayed)
        ours = pade_loop(A0, B0[:, None], C0)
        assert abscissa[i] == pytest.approx(ours, rel=1e-6, abs=1e-6 * max(1.0, abs(ours)))
        if plain_abscissa[i] == pytest.approx(model, rel=1e-6, abs=1e-6 * max(1.0, abs(model))):
            direct = pade_loop(A, b, C)
            assert abscissa[i] == pytest.approx(direct, rel=1e-6, abs=1e-6 * max(1.0, abs(direct)))
            compared += 1
    assert compared >= len(env.points) - 1 and {p["kind"] for p in env.points} == {"rest", "scenario"}


# ----------------------------------------------------------------------------- open-loop runs and identification

def _press(delay, **values):
    """The identification benchmark's press: a two-chamber cylinder behind a 5 ms first-order valve."""
    from ehss_design.studies.bench import IDENTIFY_ACTUATOR, IDENTIFY_PLANT

    tables = {"design": {"name": "press"}, "plant": dict(IDENTIFY_PLANT),
              **{k: dict(v) for k, v in IDENTIFY_ACTUATOR.items()}}
    tables["valve"]["transport_delay"] = delay
    return Design.from_dict(tables).with_values(values) if values else Design.from_dict(tables)


def _multisine(t):
    f = np.geomspace(0.4, 150.0, 20)
    return 2.0 * np.sum(np.sin(2 * np.pi * f[:, None] * t - np.pi * np.arange(20)[:, None] ** 2 / 20), axis=0) / 20


def test_a_driven_run_with_a_delay_is_the_undelayed_run_shifted():
    """Without leakage the press's rest state is held by the centred valve, so u(t - tau_d) (0 V before tau_d) gives
    the undelayed states tau_d later: at the samples for tau_d = 3 samples; for 2.5 samples against the undelayed
    run on a half-sample grid (the same held command, the same RK4 step), both to rounding."""
    from ehss_design.simulation.driven import driven_response

    T = 1e-3
    t = np.arange(1501) * T
    u = _multisine(t)
    plain = driven_response(_press(0.0, **{"plant.C_t": 0.0}).actuator, t, u)
    whole = driven_response(_press(3 * T, **{"plant.C_t": 0.0}).actuator, t, u)
    half = np.arange(2 * t.size - 1) * T / 2
    fine = driven_response(_press(0.0, **{"plant.C_t": 0.0}).actuator, half, np.repeat(u, 2)[:half.size],
                           substeps=plain.substeps // 2)
    fraction = driven_response(_press(2.5 * T, **{"plant.C_t": 0.0}).actuator, t, u)
    assert plain.substeps % 2 == 0 and fraction.substeps == plain.substeps
    for name, values in plain.states.items():
        scale = np.max(np.abs(values))
        np.testing.assert_allclose(whole[name][3:], values[:-3], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(whole[name][:4], values[0], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(fraction[name][3:], fine[name][1:-5:2], rtol=0, atol=1e-12 * scale)
    assert np.ptp(plain["x_p"]) > 1e-3


def test_an_open_loop_run_with_a_delay_is_the_undelayed_run_shifted(capsys, tmp_path):
    """``simulate --open-loop``: the valve receives u(t - tau_d), 0 V before; to the solver's accuracy (LSODA at
    rtol = 1e-9: a global error of about 1e-8 of each state's range, held to 1e-7)."""
    import json

    from ehss_design.cli import main
    from ehss_design.model.schema import write_toml
    from ehss_design.simulation.runs import simulate_open_loop

    command = "0.5*sin(2*pi*5*t) + 0.2"
    plain = simulate_open_loop(_press(0.0, **{"plant.C_t": 0.0}), command, duration=0.2, output_period=1e-3)
    delayed = simulate_open_loop(_press(5e-3, **{"plant.C_t": 0.0}), command, duration=0.2, output_period=1e-3)
    assert delayed.settings["transport_delay_s"] == 5e-3
    for name, values in plain.states.items():
        scale = np.max(np.abs(values))
        np.testing.assert_allclose(delayed.states[name][5:], values[:-5], rtol=0, atol=1e-7 * scale)
        np.testing.assert_allclose(delayed.states[name][:6], values[0], rtol=0, atol=1e-12 * scale)
    path = tmp_path / "press.toml"
    write_toml(path, _press(5e-3, **{"plant.C_t": 0.0}).tables)
    status = main(["simulate", "--design", str(path), "--open-loop", f"u={command}", "--duration", "0.2",
                   "--output-period", "1e-3", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["settings"]["transport_delay_s"] == 5e-3
    assert data["final_state"] == pytest.approx(delayed.final_state, rel=1e-12)
    assert data["final_state"]["x_p"] == pytest.approx(plain.states["x_p"][-6], rel=1e-6)


def test_identification_simulates_and_fits_the_valves_delay():
    """A log of the hidden press behind a 2.5-ms delay (2.5 samples), with sensor noise: the design with that delay
    recovers the hidden parameters within their intervals, and fitting the delay from 1.5 ms recovers it too."""
    from ehss_design.model.bench_log import BenchLog
    from ehss_design.simulation.driven import driven_response
    from ehss_design.studies.identify import default_fit, identify

    truth = {"plant.beta_e": 0.82e9, "plant.B": 6.5e3, "plant.C_t": 6e-12, "plant.k_t": 4.3e-8,
             "valve.time_constant": 3.5e-3, "valve.transport_delay": 2.5e-3}
    t = np.arange(3001) * 1e-3
    u = _multisine(t)
    response = driven_response(_press(0.0, **truth).actuator, t, u)
    rng = np.random.default_rng(0)
    log = BenchLog(t, {"u": u, "x_p": response["x_p"] + rng.normal(0, 2e-6, t.size),
                       "P1": response["P1"] + rng.normal(0, 2e4, t.size),
                       "P2": response["P2"] + rng.normal(0, 2e4, t.size)}, "delayed bench")
    for start, extra in ((2.5e-3, ()), (1.5e-3, ("valve.transport_delay",))):
        design = _press(start)
        result = identify(design, log, default_fit(design) + extra, bootstrap=0)
        assert result.settings["transport_delay_s"] == start
        for p in result.parameters:
            assert p.identifiable and p.interval[0] <= truth[p.key] <= p.interval[1], (p.name, p.interval)
    assert result.design.table("valve")["transport_delay"] == pytest.approx(2.5e-3, rel=3e-3)
