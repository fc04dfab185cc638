"""Identification from bench logs: recovering a hidden actuator, its intervals, and refusing bad logs.

The "bench" is ``examples/bench_simulator.py``: the plant of eqs (1)-(3) written
again and integrated with scipy's LSODA at tight tolerances inside a sampled P
loop -- independent of the toolkit's compiled engine that ``identify`` fits with.
"""

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ehss_design.design import Design
from ehss_design.errors import InputError
from ehss_design.model.bench_log import BenchLog, read_log, write_log
from ehss_design.studies.experiment import experiment
from ehss_design.studies.identify import identify

ROOT = Path(__file__).resolve().parents[1]
PRESS = ROOT / "examples" / "press.toml"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_simulator", ROOT / "examples" / "bench_simulator.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench = _bench()


@pytest.fixture(scope="module")
def design():
    return Design.load(PRESS)


@pytest.fixture(scope="module")
def plan(design):
    return experiment(design, duration=3.0)


@pytest.fixture(scope="module")
def hidden_run(plan):
    """The hidden actuator's noise-free states and commands under the planned test."""
    states, commands = bench.run_test(plan.t, plan.x_ref, plan.proportional_gain, bench.HIDDEN)
    return states, commands


def _log(plan, hidden_run, seed, signals=("x_p", "P_L")):
    states, commands = hidden_run
    x_p, P_L = bench.noisy(states, seed)
    values = {"u": commands, "x_p": x_p, "P_L": P_L}
    return BenchLog(plan.t, {k: values[k] for k in ("u", *signals)}, f"bench seed {seed}")


# ----------------------------------------------------------------------------- the test plan


def test_the_planned_test_stays_inside_the_actuators_limits_on_the_hidden_actuator(design, plan, hidden_run):
    states, commands = hidden_run
    p = design.plant
    assert np.max(np.abs(states[:, 0])) <= plan.settings["fractions"]["stroke"] * p.stroke / 2 * 1.05
    assert np.max(np.abs(commands)) <= plan.settings["fractions"]["command"] * plan.limits["command_V"] * 1.05
    v_max = p.k_t * plan.limits["command_V"] * math.sqrt(p.P_s) / p.A
    assert np.max(np.abs(states[:, 1])) <= plan.settings["fractions"]["velocity"] * v_max * 1.3
    assert np.max(np.abs(p.A * states[:, 2])) <= plan.settings["fractions"]["force"] * p.P_s * p.A * 1.3
    # and it moves the actuator by far more than a position sensor's noise
    assert np.ptp(states[:, 0]) > 1000 * bench.NOISE["x_p"]


def test_the_planned_p_loop_has_its_gain_margin_on_an_independent_linear_model(design, plan):
    import control

    p = design.plant
    c = 4 * p.beta_e / p.V_t
    plant = control.ss([[0, 1, 0], [0, -p.B / p.m, p.A / p.m], [0, -c * p.A, -c * p.C_t]],
                       [[0], [0], [c * p.k_t * math.sqrt(p.P_s)]], [[1, 0, 0]], [[0]])
    gm, pm, wcg, wcp = control.margin(plan.proportional_gain * plant)
    assert gm == pytest.approx(plan.gain_margin, rel=0.02)
    assert gm >= 2.0 * 0.98
    assert wcp == pytest.approx(plan.crossover_rad_s, rel=0.1)
    # the multisine reaches past the resonance that fixes beta_e
    assert plan.frequencies_hz[-1] * 2 * math.pi > plan.natural_frequency_rad_s


def test_a_plan_too_slow_for_the_resonance_is_refused(design):
    with pytest.raises(InputError, match="--sample-period"):
        experiment(design, sample_period=2e-2)


# ----------------------------------------------------------------------------- recovering the hidden actuator


def test_every_fitted_parameter_is_within_its_interval_of_the_hidden_value(design, plan, hidden_run):
    # 99.9 % intervals: all four cover their hidden value but for a chance of 0.4 %
    result = identify(design, _log(plan, hidden_run, seed=1), confidence=0.999, bootstrap=12, workers=2)
    assert not result.warnings
    for p in result.parameters:
        hidden = bench.HIDDEN[p.name]
        assert p.identifiable
        assert p.interval[0] <= hidden <= p.interval[1], (p.name, hidden, p.interval)
        assert p.relative_error < 0.05
        lo, hi = p.bootstrap_interval
        assert lo < hi and abs(hi - lo) < 10 * (p.interval[1] - p.interval[0])
    fits = {s.name: s for s in result.signals}
    # the model fits down to the sensor noise
    assert fits["x_p"].rmse == pytest.approx(bench.NOISE["x_p"], rel=0.1)
    assert fits["P_L"].rmse == pytest.approx(bench.NOISE["P_L"], rel=0.1)
    # the identified design carries the estimates and their standard errors
    identified = result.design
    assert identified.plant.beta_e == result.parameter("beta_e").estimate
    table = identified.table("uncertainty")
    assert table["beta_e"]["sd"] == pytest.approx(result.parameter("beta_e").std_error)


@pytest.mark.slow
def test_the_intervals_cover_the_hidden_values_over_noise_seeds(design, plan, hidden_run):
    seeds = range(10, 20)
    covered = total = 0
    for seed in seeds:
        result = identify(design, _log(plan, hidden_run, seed), bootstrap=0)
        for p in result.parameters:
            total += 1
            covered += p.interval[0] <= bench.HIDDEN[p.name] <= p.interval[1]
    # 95 % intervals: 40 trials, P(at most 33 covered) < 0.01 for a true coverage of 0.95
    assert covered >= 34, f"{covered} of {total} intervals cover the hidden value"


def test_a_ratio_the_data_cannot_split_is_flagged_and_the_rest_still_fitted(design, plan):
    # beta_e and V_t enter the model only as beta_e / V_t: fitting both is a flat direction
    truth = {n: getattr(design.plant, n) for n in bench.PRESS}
    truth["beta_e"] = 0.9e9
    states, commands = bench.run_test(plan.t, plan.x_ref, plan.proportional_gain, truth)
    x_p, P_L = bench.noisy(states, 3)
    log = BenchLog(plan.t, {"u": commands, "x_p": x_p, "P_L": P_L}, "bench")
    result = identify(design, log, fit=("beta_e", "V_t", "k_t"), bootstrap=0)
    flagged = {w["parameter"] for w in result.warnings if w["code"] == "parameter_not_identifiable"}
    assert flagged == {"V_t"}
    assert not result.parameter("V_t").identifiable
    assert result.parameter("V_t").estimate == design.plant.V_t     # kept at the design's value
    beta = result.parameter("beta_e")
    assert beta.interval[0] <= 0.9e9 <= beta.interval[1]             # the ratio is right with V_t fixed
    assert "V_t" not in result.design.table("uncertainty")


# ----------------------------------------------------------------------------- bad logs


def _write(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _rows(n=60, dt=1e-3):
    t = np.arange(n) * dt
    return t, np.sin(50 * t), 1e-3 * np.sin(50 * t)


def test_units_in_the_header_are_converted_to_si(tmp_path):
    t, u, x = _rows()
    lines = ["t [ms],u [V],x_p [mm],P1 [bar],P2 [MPa]"]
    lines += [f"{a * 1e3},{b},{c * 1e3},50,2.5" for a, b, c in zip(t, u, x)]
    log = read_log(_write(tmp_path, "\n".join(lines)))
    np.testing.assert_allclose(log.t, t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(log["x_p"], x, rtol=1e-12)
    assert log["P1"][0] == 5e6 and log["P2"][0] == 2.5e6


@pytest.mark.parametrize("header, rows, match", [
    ("t,x_p", None, "missing column 'u'"),
    ("t,u,x_p,speed", None, "unknown column"),
    ("t [s],u [V],x_p [bar]", None, "unit must be one of m, mm, um"),
    ("t,u,x_p", "gap", "not a finite number at sample 10"),
    ("t,u,x_p", "backwards", "time must increase: sample 20"),
    ("t,u,x_p", "text", "not a number"),
    ("t,u,x_p", "short", "at least 50 samples"),
])
def test_bad_logs_are_refused_naming_the_column(tmp_path, header, rows, match):
    t, u, x = _rows()
    n = len(header.split(","))
    data = [[a, b, c, 0.0][:n] for a, b, c in zip(t, u, x)]
    if rows == "gap":
        data[10][2] = ""
    if rows == "backwards":
        data[20][0] = data[18][0]
    if rows == "text":
        data[5][1] = "1.0V"
    if rows == "short":
        data = data[:10]
    text = header + "\n" + "\n".join(",".join(str(c) for c in row) for row in data)
    with pytest.raises(InputError, match=match):
        read_log(_write(tmp_path, text))


def test_a_log_that_is_not_a_regular_file_is_refused(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(InputError, match="regular file"):
        read_log(tmp_path / "fifo")                                  # never blocks reading a FIFO
    with pytest.raises(InputError, match="regular file"):
        read_log(tmp_path)


def test_a_command_that_never_moves_the_actuator_is_refused(design):
    t = np.arange(200) * 1e-3
    rng = np.random.default_rng(0)
    log = BenchLog(t, {"u": 1e-3 * np.sin(40 * t), "x_p": rng.normal(0, 1e-6, t.size)}, "still")
    with pytest.raises(InputError, match="never moves the actuator"):
        identify(design, log)
    log = BenchLog(t, {"u": np.zeros(t.size), "x_p": np.sin(40 * t)}, "flat")
    with pytest.raises(InputError, match="never changes"):
        identify(design, log)


def test_a_log_outside_the_models_validity_is_refused(design):
    t = np.arange(200) * 1e-3
    log = BenchLog(t, {"u": np.sin(40 * t), "x_p": 0.3 * np.sin(40 * t)}, "long")   # stroke 0.5 m: +-0.25
    with pytest.raises(InputError, match="beyond the stroke"):
        identify(design, log)
    log = BenchLog(t, {"u": np.sin(40 * t), "x_p": 0.01 * np.sin(40 * t), "P_L": np.full(t.size, 3e7)}, "p")
    with pytest.raises(InputError, match="beyond the supply pressure"):
        identify(design, log)


def test_fit_names_are_checked(design, plan, hidden_run):
    log = _log(plan, hidden_run, 1)
    with pytest.raises(InputError, match="cannot be fitted"):
        identify(design, log, fit=("beta_e", "stroke"))
    with pytest.raises(InputError, match="named twice"):
        identify(design, log, fit=("B", "B"))


# ----------------------------------------------------------------------------- the command line


def _cli(*args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "ehss_design", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_experiment_then_bench_then_identify_writes_a_design_ready_for_the_report(tmp_path):
    done = _cli("experiment", "--design", PRESS, "-o", "plan.csv", "--duration", "2", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    t, x_ref, kp = bench.read_plan(tmp_path / "plan.csv")
    assert t.size == 2001 and kp == pytest.approx(experiment(Design.load(PRESS)).proportional_gain, rel=1e-5)
    bench.main(tmp_path / "plan.csv", tmp_path / "log.csv")
    done = _cli("identify", "--data", "log.csv", "--design", PRESS, "-o", "identified.toml", "--plot", "fig",
                "--json", "--bootstrap", "4", "--confidence", "0.999", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    identified = Design.load(tmp_path / "identified.toml")
    for p in data["parameters"]:
        assert getattr(identified.plant, p["name"]) == pytest.approx(p["estimate"], rel=1e-12)
        assert p["interval"][0] <= bench.HIDDEN[p["name"]] <= p["interval"][1]
    assert set(identified.table("uncertainty")) >= {"beta_e", "B", "C_t", "k_t"}
    assert (tmp_path / "fig" / "identification.svg").is_file()
    assert "# identified by `ehss-design identify" in (tmp_path / "identified.toml").read_text()


def test_a_bad_log_is_one_line_and_exit_2_and_nothing_written(tmp_path):
    _write(tmp_path, "t,u\n0,1\n", "bad.csv")
    done = _cli("identify", "--data", "bad.csv", "-o", "out.toml", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "missing column 'x_p'" in done.stderr
    assert not (tmp_path / "out.toml").exists()
    done = _cli("identify", "--data", "bad.csv", "--json", cwd=tmp_path)
    assert done.returncode == 2 and json.loads(done.stdout)["error"]["exit_status"] == 2


def test_write_log_round_trips(tmp_path):
    t, u, x = _rows()
    write_log(tmp_path / "a.csv", t, {"u": u, "x_p": x}, header="two\nlines")
    log = read_log(tmp_path / "a.csv")
    np.testing.assert_array_equal(log.t, t)
    np.testing.assert_array_equal(log["u"], u)


def test_identification_plot_draws_each_signal_and_its_residual(design, plan, hidden_run):
    import matplotlib.pyplot as plt

    from ehss_design.presentation.plots import identification_plot

    result = identify(design, _log(plan, hidden_run, 2), bootstrap=0)
    cp = identification_plot(result)
    assert cp.axes.shape == (2, 2)
    assert "fit" in cp.axes[0, 0].get_legend_handles_labels()[1][1]
    plt.close(cp.figure)


# ----------------------------------------------------------------------------- a two-chamber actuator with a valve


@pytest.fixture(scope="module")
def valve_design(design):
    """The press as a two-chamber cylinder behind a 5 ms first-order valve, with 200 N of Coulomb friction.

    Over a 4 cm stroke, so that the lumped model's V_t (both chambers at mid-stroke) holds it.
    """
    return design.with_values({"plant.stroke": 0.04, "actuator.model": "two_chamber",
                               "valve.dynamics": "first_order", "valve.time_constant": 5e-3,
                               "friction.coulomb": 200.0})


@pytest.mark.slow
def test_a_valve_time_constant_and_coulomb_friction_are_recovered_from_chamber_pressures(valve_design):
    hidden = bench.HIDDEN_TWO_CHAMBER
    plan = experiment(valve_design, duration=3.0)
    states, commands = bench.run_test(plan.t, plan.x_ref, plan.proportional_gain, hidden, two_chamber=True)
    rng = np.random.default_rng(5)
    noise_p = 2e4
    log = BenchLog(plan.t, {"u": commands, "x_p": states[:, 0] + rng.normal(0, bench.NOISE["x_p"], plan.t.size),
                            "P1": states[:, 2] + rng.normal(0, noise_p, plan.t.size),
                            "P2": states[:, 3] + rng.normal(0, noise_p, plan.t.size)}, "two-chamber bench")
    fit = ("beta_e", "B", "C_t", "k_t", "valve.time_constant", "friction.coulomb")
    result = identify(valve_design, log, fit, confidence=0.999, bootstrap=0)
    truth = {"beta_e": hidden["beta_e"], "B": hidden["B"], "C_t": hidden["C_t"], "k_t": hidden["k_t"],
             "valve.time_constant": hidden["tau_v"], "friction.coulomb": hidden["F_c"]}
    assert result.settings["model"] == "two_chamber_first_order_valve"
    assert {s.name for s in result.signals} == {"x_p", "P1", "P2"}
    for p in result.parameters:
        assert p.identifiable, p.name
        assert p.interval[0] <= truth[p.name] <= p.interval[1], (p.name, truth[p.name], p.interval)
    assert result.parameter("valve.time_constant").key == "valve.time_constant"
    identified = result.design
    assert identified.table("valve")["time_constant"] == result.parameter("valve.time_constant").estimate
    assert identified.table("friction")["coulomb"] == result.parameter("friction.coulomb").estimate
    # the default fit of a design with a valve adds its time constant
    from ehss_design.studies.identify import default_fit

    assert default_fit(valve_design)[-1] == "valve.time_constant"
