"""The operating envelope and its sampled-data limits, against independent derivations and simulations."""

import json
import math

import control
import numpy as np
import pytest

from ehss_design.analysis import linearize, sampled
from ehss_design.analysis.closed_loop import analyze_closed_loop
from ehss_design.analysis.envelope import EnvelopeLoops, grid_margins, grid_margins_many, operating_envelope
from ehss_design.analysis.margins import frequency_grid
from ehss_design.cli import main
from ehss_design.design import Design, discrete, loops
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.scenarios import case


@pytest.fixture(scope="module")
def paper():
    return Design.paper()


@pytest.fixture(scope="module")
def cfo_limits(paper):
    return sampled.analyze_sampled(paper, "cfo", methods=("zoh",))


def test_case2_raises_the_valve_gain_by_a_third(paper):
    """At Case 2's reversal under the peak load the valve gain sqrt(P_s + P_L) (1 + delta) is ~1.34 times the rest's."""
    env = operating_envelope(paper)
    p = paper.plant
    rest = env.B[env.rest[0], 2]
    top = int(np.argmax(env.B[:, 2]))
    point = env.points[top]
    expected = math.sqrt(p.P_s - point["valve_direction"] * point["P_L"]) / math.sqrt(p.P_s) * (1 + point["delta"])
    assert env.B[top, 2] / rest == pytest.approx(expected, rel=1e-6)
    assert expected > 1.3 and point["scenario"] == "case2" and point["u"] == 0.0


def test_rest_limit_agrees_with_the_at_rest_sampling_check(paper, cfo_limits):
    """Without load both valve directions are one loop: the envelope code's limit at rest is sampling_check's."""
    op = linearize.operating_point(loops.closed_loop(paper, "cfo"), paper.plant, 0.0)
    check = sampled.sampling_check(sampled.sampled_loop(paper, "cfo", op, "zoh"))
    assert cfo_limits.methods["zoh"]["at_rest"] == pytest.approx(check.max_stable_period_s, rel=3e-3)
    m = cfo_limits.methods["zoh"]
    assert m["envelope_with_delay"] < m["at_rest_with_delay"] < m["at_rest"]
    assert m["envelope_with_delay"] < m["envelope"] < m["at_rest"]


def _delayed_radius(loop_d, delay):
    """Largest |pole| of 1 / (1 + z^-d L(z)), from python-control's interconnection of the at-rest loop."""
    z_inv = control.tf([1], [1] + [0] * delay, loop_d.dt)
    closed = control.feedback(control.ss(z_inv) * loop_d, 1)
    return float(np.max(np.abs(closed.poles())))


def test_delayed_limit_against_a_discrete_derivation_with_the_delay_state(paper, cfo_limits):
    """The one-sample-delay limit at rest: the loop L(z) of SampledLoop (python-control's sampling of the
    python-control linearisation) times z^-1, closed by control.feedback, is stable just below it and not just above."""
    op = linearize.operating_point(loops.closed_loop(paper, "cfo"), paper.plant, 0.0)
    loop = sampled.sampled_loop(paper, "cfo", op, "zoh")
    limit = cfo_limits.methods["zoh"]["at_rest_with_delay"]
    assert 1.2e-4 < limit < 1.6e-4                 # the "about 1.4e-4 s"
    assert _delayed_radius(loop.loop(limit * 0.995), 1) < 1.0
    assert _delayed_radius(loop.loop(limit * 1.005), 1) > 1.0
    assert _delayed_radius(loop.loop(limit * 1.005), 0) < 1.0      # without the delay it is still stable


def test_grid_margins_at_rest_agree_with_loop_margins(paper):
    """The envelope's vectorised margins at the rest point equal loop_margins of the python-control loop."""
    env = operating_envelope(paper)
    w = frequency_grid()
    for name in ("cfo", "pid"):
        m = analyze_closed_loop(paper, name, sampling=False).margins
        g = grid_margins(EnvelopeLoops(paper, name, env).loop_response(w, env.rest)[0], w)
        assert g["phase_margin_deg"] == pytest.approx(m.phase_margin_deg, rel=1e-5)
        assert g["gain_crossover_frequency"] == pytest.approx(m.gain_crossover_frequency, rel=1e-5)
        assert g["sensitivity_peak"] == pytest.approx(m.sensitivity_peak, rel=1e-4)
        assert g["disk_margin"] == pytest.approx(m.disk_margin, rel=1e-4)
        assert g["delay_margin_s"] == pytest.approx(m.delay_margin_s, rel=1e-5)


def test_loop_response_at_every_kind_of_point_is_python_controls_series_connection(paper):
    """L(jw) from the modal sum equals -K(jw) P(jw), each block's response evaluated by python-control, at
    rest, along Case 2 in both valve directions and at the uncertainty corners of the press. (The series
    system's own evaluation loses digits at low frequency: the blocks' scales differ by 1e10.)"""
    press = Design.load("examples/press_tune.toml")
    w = frequency_grid(1e-2, 1e6, 200)
    for design in (paper, press):
        env = operating_envelope(design)
        loops_ = EnvelopeLoops(design, "cfo", env)
        rng = np.random.default_rng(3)
        picks = np.unique(np.concatenate([env.rest, rng.choice(len(env.points), 12, replace=False)]))
        got = loops_.loop_response(w, picks)
        controller = control.ss(loops_.Ak, loops_.Bk, loops_.Ck, loops_.Dk)
        for row, i in enumerate(picks):
            plant = control.ss(env.A[i], env.B[i][:, None], env.C[i], np.zeros((3, 1)))
            expected = -np.einsum("iw,iw->w", controller(1j * w)[0], plant(1j * w)[:, 0])
            assert np.max(np.abs(got[row] - expected) / np.abs(expected)) < 1e-9


def test_grid_margins_of_many_loops_at_once_are_python_controls_margins_of_each():
    """A batch of loops k / (s (s + 1) (s + 2)) (two crossings or none, closed forms known) and a
    loop with three gain crossovers: each row's margins equal control.stability_margins of that loop."""
    w = frequency_grid(1e-3, 1e3, 20000)
    s = control.tf("s")
    systems = [k / (s * (s + 1) * (s + 2)) for k in (0.5, 1.0, 3.0, 5.9)]
    systems.append(0.05 / (s + 1) ** 2)                                        # |L| < 1: no crossover
    systems.append(300 * (s + 1) ** 2 / (s ** 2 * (s + 10) * (s ** 2 + 0.4 * s + 100)))   # several crossovers
    L = np.array([sys(1j * w) for sys in systems])
    batch = grid_margins_many(L, w)
    for row, sys in enumerate(systems):
        gm, pm, _, wpc, wgc, _ = control.stability_margins(sys)
        crossovers = control.stability_margins(sys, returnall=True)
        one = grid_margins(L[row], w)
        assert {k: float(v[row]) for k, v in batch.items()} == pytest.approx(one, nan_ok=True)
        if np.isinf(pm) or np.isnan(wgc):
            assert batch["phase_margin_deg"][row] == math.inf and batch["delay_margin_s"][row] == math.inf
        else:
            assert batch["phase_margin_deg"][row] == pytest.approx(pm, abs=2e-3)
            assert batch["gain_crossover_frequency"][row] == pytest.approx(wgc, rel=1e-4)
            delays = [math.radians(p % 360) / wc for p, wc in zip(crossovers[1], crossovers[4])]
            assert batch["delay_margin_s"][row] == pytest.approx(min(delays), rel=1e-3)
        if np.isfinite(gm):
            assert batch["gain_margin"][row] == pytest.approx(gm, rel=1e-3)   # linear interpolation by a sharp resonance
        assert batch["sensitivity_peak"][row] == pytest.approx(1.0 / np.min(np.abs(1 + L[row])))
    assert batch["gain_margin"][0] == pytest.approx(6 / 0.5, rel=1e-4)                  # 6 / k: closed form
    assert batch["gain_crossover_frequency"][1] == pytest.approx(0.4457, abs=1e-4)      # |L| = 1 at k = 1


def _simulate_sampled(design, Ts, delay, duration=2.0, substeps=8, applied=False):
    """Case 2 on the nonlinear plant (eqs 1-3, delta(t), RK4 between samples) with the discrete CFO-BSMC
    sampled at Ts (zoh), its command applied ``delay`` samples after the measurement. Returns the commands
    (with ``applied``: those the valve got, sample by sample) and whether the run stayed finite."""
    p = design.plant
    R1 = jerk_coefficients(p).R1
    scenario = case(2)
    dc = discrete.discretize(design, "cfo", Ts, "zoh")
    steps = int(round(duration / Ts))
    sig = scenario.signals(np.arange(steps + 1) * Ts)
    f = scenario.scalar_functions()

    def rhs(t, x, u):
        return np.array(plant_equations.plant_derivatives(x[0], x[1], x[2], u, f[5](t), f[7](t), p.m, p.A, p.B,
                                                          p.beta_e, p.V_t, p.C_t, p.k_t, p.P_s, R1))

    x = np.array([0.0, 0.0, plant_equations.load_pressure_at_rest(sig[5, 0], p.A)])
    z = None
    queue = [0.0] * delay
    commands, valve = [], []
    h = Ts / substeps
    for k in range(steps):
        t = k * Ts
        y = (x[0], x[1], plant_equations.plant_acceleration(x[1], x[2], sig[5, k], p.m, p.A, p.B))
        r = tuple(sig[:4, k])
        if z is None:
            z = dc.initial_state(y, r)
        u, _, _, z = dc.step(z, y, r)
        commands.append(u)
        queue.append(u)
        applied = queue.pop(0)
        valve.append(applied)
        for j in range(substeps):
            s = t + j * h
            k1 = rhs(s, x, applied)
            k2 = rhs(s + h / 2, x + h / 2 * k1, applied)
            k3 = rhs(s + h / 2, x + h / 2 * k2, applied)
            k4 = rhs(s + h, x + h * k3, applied)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)) or abs(x[2]) > 10 * p.P_s:
            return np.array(valve if applied else commands), False
    return np.array(valve if applied else commands), True


def _chatter(commands, Ts):
    """Largest command jump from one sample to the next after the first 0.2 s [V]."""
    start = int(0.2 / Ts)
    return float(np.max(np.abs(np.diff(commands[start:])))) if commands.size > start + 1 else math.inf


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0, 1])
def test_envelope_limit_against_a_nonlinear_sampled_simulation_of_case2(paper, cfo_limits, delay):
    """Stable just below the envelope's limit, chattering or diverging just above it (Case 2, zoh)."""
    m = cfo_limits.methods["zoh"]
    limit = m["envelope_with_delay"] if delay else m["envelope"]
    at_rest = m["at_rest_with_delay"] if delay else m["at_rest"]
    below, ok_below = _simulate_sampled(paper, 0.93 * limit, delay)
    above, ok_above = _simulate_sampled(paper, 1.07 * limit, delay)
    # measured: jumps of 0.005 V (0.002 V with the delay) below, 4.0 V (1.7 V) above
    assert ok_below and _chatter(below, 0.93 * limit) < 0.05
    assert not ok_above or _chatter(above, 1.07 * limit) > 1.0
    assert 1.07 * limit < at_rest            # the at-rest limit would have called this period stable


def test_analyze_sampled_json(capsys):
    status = main(["analyze", "sampled", "--controller", "cfo", "--method", "zoh", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["exit_status"] == 0 and data["delay_samples"] == 1
    assert set(data["zoh"]) >= {"at_rest", "envelope", "envelope_with_delay", "worst_point"}
    assert data["zoh"]["envelope_with_delay"] < data["zoh"]["envelope"] < data["zoh"]["at_rest"]
    assert data["zoh"]["worst_point"]["scenario"] == "case2"


def test_analyze_sampled_refuses_an_unknown_scenario(capsys):
    status = main(["analyze", "sampled", "--scenario", "nope", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 2 and data["error"]["field"] == "--scenario"


def test_export_refuses_a_period_stable_only_at_rest(tmp_path, capsys):
    """3e-4 s is inside the at-rest limit (3.39e-4 s) and outside the envelope's: refused, nothing written."""
    target = tmp_path / "out"
    status = main(["export", "--controller", "cfo", "--sample-period", "3e-4", "-o", str(target)])
    err = capsys.readouterr().err
    assert status == 1 and "stable only at rest" in err and not target.exists()
