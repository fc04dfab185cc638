"""The design page's computing side (no browser): parameters, errors, stages, the latest-only worker, the command.

The page must show what the command line computes: every stage is compared
with the command-line functions called directly (exact equality: the same
calls on the same design), a refused value must carry the message the command
line prints for it, and a newer change must stop an older computation. The
page in a real browser is ``tests/test_app_browser.py``.
"""

import json
import math
import socket
import threading
import time
from pathlib import Path

import control
import numpy as np
import pytest

from ehss_design import cli
from ehss_design.analysis.closed_loop import analyze_closed_loop, with_sampling_check
from ehss_design.analysis.transfer import statespace_response
from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.presentation.app import session as app_session
from ehss_design.presentation.app.session import (DesignSession, LatestOnly, Parameter, Stage, compute_stages,
                                                  decimate, parameters, plant_parameters, step_scenario)

ROOT = Path(__file__).resolve().parents[1]
PRESS = ROOT / "examples" / "press.toml"


@pytest.fixture(scope="module")
def press():
    return Design.load(PRESS)


# ----------------------------------------------------------------------------- parameters

@pytest.mark.parametrize("controller", registry.names())
def test_every_parameter_is_a_design_file_key_the_design_accepts(controller):
    """Each slider names a key ``Design.with_values`` takes, inside its range, and moves the gains."""
    design = Design.paper().with_values({"design.controller": controller})
    listed = parameters(controller)
    assert [(p.key, p.lower, p.upper, p.scale, p.kind) for p in listed] == \
        [(t.key, t.lower, t.upper, t.scale, t.kind) for t in registry.tunables(controller)]
    for p in listed:
        assert p.lower < p.upper
        middle = p.from_position(sum(p.positions[:2]) / 2)
        changed = design.with_values({p.key: middle})
        assert changed.table(p.key.split(".")[0])[p.key.split(".")[1]] == middle


def test_the_bsmc_controllers_offer_the_observer_and_tracking_bandwidths():
    for controller in ("cfo", "eso"):
        keys = [p.key for p in parameters(controller)]
        assert "observer.bandwidth" in keys and "bsmc.bandwidth" in keys


def test_plant_fields_are_the_plant_table_of_the_schema():
    from ehss_design.model.schema import PLANT

    assert [p.key for p in plant_parameters()] == [f"plant.{k}" for k in PLANT.key_names()]
    assert not any(p.slider for p in plant_parameters())


def test_settings_are_schema_keys_the_design_accepts():
    """Each settings field is a number or choice key of the schema, and its default is accepted back."""
    from ehss_design.design import schema
    from ehss_design.presentation.app.session import SETTINGS, setting_parameters

    tables = {t.name: t for t in schema()}
    listed = setting_parameters()
    keys = [p.key for p in listed]
    assert "observer.pattern" in keys and "simulation.sample_period" in keys
    for spec in SETTINGS:
        table, name = spec.split(".")
        if table in tables and name != "*":
            assert spec in keys
    design = Design.paper()
    for p in listed:
        table, name = p.key.split(".")
        key = tables[table].key(name)
        assert p.choices == (tuple(key.choices) if key.kind == "choice" else ())
        value = design.table(table).get(name)
        if value is not None:
            assert design.with_values({p.key: value}).table(table)[name] == value
    pattern = next(p for p in listed if p.key == "observer.pattern")
    assert DesignSession(design).propose("observer.pattern", "equal").pattern == "equal"
    assert pattern.text("paper") == "paper"


@pytest.mark.parametrize("scale,lower,upper", [("log", 10.0, 3.0e4), ("linear", 0.5, 4.0)])
def test_slider_positions_round_trip_to_three_figures(scale, lower, upper):
    p = Parameter("observer.bandwidth", "w", "rad/s", lower, upper, scale)
    start, end, step = p.positions
    for position in np.linspace(start, end, 37):
        value = p.from_position(position)
        assert value == float(f"{value:.3g}")
        assert abs(p.position(value) - position) <= (0.0025 if scale == "log" else 0.006 * (upper - lower))
    assert p.position(10 * upper) == end and p.position(lower / 10) == start


def test_parameter_text_of_an_unused_key_is_empty():
    p = Parameter("bsmc.bandwidth", "w", "rad/s", 1.0, 10.0)
    assert p.text(None) == "" and p.text(450.0) == "450"


# ----------------------------------------------------------------------------- errors: the CLI's lines

@pytest.mark.parametrize("key,text", [("observer.bandwidth", "-5"), ("observer.bandwidth", "fast"),
                                      ("plant.m", "0"), ("plant.A", "1e9"), ("bsmc.bandwidth", "1e9")])
def test_a_refused_value_has_the_message_the_command_line_prints(tmp_path, capsys, key, text):
    """The page's error line is the one ``ehss-design analyze closed-loop`` prints for the same value in a design file."""
    start = tmp_path / "start.toml"
    Design.load(PRESS).save(start)
    session = DesignSession(Design.load(start))
    with pytest.raises(InputError) as caught:
        session.propose(key, text)
    table, name = key.split(".")
    data = Design.load(start).to_dict()
    value = text
    try:
        value = float(text)
        value = int(value) if value.is_integer() and "." not in text and "e" not in text else value
    except ValueError:
        pass
    data[table][name] = value
    from ehss_design.model.schema import write_toml

    write_toml(start, data)                              # the same value, in the same file
    capsys.readouterr()
    assert cli.main(["analyze", "closed-loop", "--design", str(start), "--sampling", "none"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"ehss-design: error: {caught.value}"
    assert "\n" not in err


def test_a_refused_value_leaves_the_session_as_it_was(press):
    session = DesignSession(press)
    with pytest.raises(InputError):
        session.propose("observer.bandwidth", "-1")
    assert session.design is press


def test_typed_numbers_are_read_as_the_design_file_reads_them(press):
    session = DesignSession(press)
    assert session.propose("observer.bandwidth", " 600 ").observer_bandwidth == 600.0
    assert session.propose("observer.bandwidth", "6e2").observer_bandwidth == 600.0
    assert session.propose("plant.m", "750.5").plant.m == 750.5


# ----------------------------------------------------------------------------- stages: the CLI's numbers

@pytest.fixture(scope="module")
def press_stages(press):
    faster = press.with_values({"observer.bandwidth": 410.0})
    return faster, {s.name: s for s in compute_stages(faster)}


def test_stages_come_in_order_and_every_scenario_has_one(press_stages):
    design, stages = press_stages
    assert list(stages) == ["linear", "sampled", "step"] + [f"scenario:{n}" for n in design.scenario_names] \
        + ["limits", "sampled_envelope", "requirements"]
    assert all(not isinstance(s.result, Exception) for s in stages.values())
    assert all(s.seconds >= s.cpu_seconds * 0 and s.seconds >= 0 for s in stages.values())


def test_linear_stage_is_analyze_closed_loop(press_stages):
    design, stages = press_stages
    closed, observer_poles = stages["linear"].result
    cli_result = analyze_closed_loop(design, design.controller, sampling=False)
    assert json.dumps(closed.to_dict(curves=True), sort_keys=True) == \
        json.dumps(cli_result.to_dict(curves=True), sort_keys=True)
    # the observer's own poles: the paper's pattern (s + w)^2 (s + 4 w)^2 at the design's bandwidth
    np.testing.assert_allclose(sorted(p.real for p in observer_poles), [-1640.0, -1640.0, -410.0, -410.0],
                               rtol=1e-6)
    np.testing.assert_allclose([p.imag for p in observer_poles], 0.0, atol=1e-3)


def test_sampled_stage_is_analyze_closed_loop_with_the_designs_method(press_stages):
    design, stages = press_stages
    method = design.table("simulation")["discretization"]
    full = analyze_closed_loop(design, design.controller, sampling=[method])
    assert json.dumps(stages["sampled"].result.to_dict(), sort_keys=True) == json.dumps(full.to_dict(), sort_keys=True)


def test_with_sampling_check_gives_what_analyze_closed_loop_gives():
    design = Design.paper()
    for controller, sampling in (("cfo", True), ("pid", ["tustin"]), ("ladrc", ["zoh", "euler"])):
        full = analyze_closed_loop(design, controller, sampling=sampling)
        two_steps = with_sampling_check(design, analyze_closed_loop(design, controller, sampling=False), sampling)
        assert json.dumps(full.to_dict(), sort_keys=True) == json.dumps(two_steps.to_dict(), sort_keys=True)
    bare = analyze_closed_loop(design, "cfo", sampling=False)
    assert with_sampling_check(design, bare, False) is bare and bare.sampling is None


def test_run_stages_are_the_simulations_of_the_report(press_stages):
    from ehss_design.simulation.runs import engine_options, simulate

    design, stages = press_stages
    for name in design.scenario_names:
        run = stages[f"scenario:{name}"].result.results[design.controller]
        direct = simulate(design, design.controller, name, options=engine_options(design))
        np.testing.assert_array_equal(run.position, direct.position)
        assert run.metrics == direct.metrics
    assert stages["step"].result.scenario == step_scenario(design)


def test_requirements_stage_is_the_reports_evaluation(press_stages):
    """Every [requirements] key of the press is checked, with the measured values of the stages."""
    design, stages = press_stages
    checks = stages["requirements"].result.checks
    table = {k: v for k, v in design.table("requirements").items() if v is not None}
    per_scenario = sum(len(v) if isinstance(v, dict) else len(design.scenario_names) for k, v in table.items()
                       if k in ("max_tracking_error", "max_command"))
    assert len(checks) == len(table) - 2 + per_scenario
    closed = stages["sampled"].result
    by_name = {c.name: c for c in checks}
    # as in the report: the margin at its worst over the operating envelope (the limits stage's), or at rest
    worst = stages["limits"].result[0].controllers[design.controller]["envelope_margins"]["phase_margin_deg"]["worst"]
    phase_margin = min(closed.margins.phase_margin_deg, worst)
    assert by_name["phase margin"].measured == phase_margin
    assert by_name["phase margin"].passed == (phase_margin >= table["phase_margin_deg"])
    step_run = stages["scenario:step"].result.results[design.controller]
    assert by_name["largest |x1 - x_d|, scenario step"].measured == step_run.metrics.max_abs_error
    # the sampling period: the phase margin's limit at rest and stability over the envelope with the delay
    method = closed.sampling_method
    at_rest = closed.sampling[method].max_period_for_phase_margin_s
    envelope = stages["sampled_envelope"].result.methods[method]["envelope_with_delay"]
    [sampling] = [c for c in checks if c.name.startswith("longest sampling period")]
    assert envelope < at_rest and sampling.measured == envelope      # the envelope binds for the press


def test_sampled_envelope_stage_is_analyze_sampled(press_stages):
    """The report's (and ``analyze sampled``'s) envelope of the design's controller with its discretisation."""
    from ehss_design.analysis.sampled import analyze_sampled

    design, stages = press_stages
    method = design.table("simulation")["discretization"]
    direct = analyze_sampled(design, design.controller, methods=(method,))
    assert json.dumps(stages["sampled_envelope"].result.to_dict(), sort_keys=True) == \
        json.dumps(direct.to_dict(), sort_keys=True)


def _omega_h(plant) -> float:
    """The lumped model's hydraulic natural frequency, sqrt(4 beta_e (A^2 + C_t B) / (V_t m)) (eqs 1-3)."""
    return math.sqrt(4 * plant["beta_e"] * (plant["A"] ** 2 + plant["C_t"] * plant["B"]) / (plant["V_t"] * plant["m"]))


def test_limits_stage_is_the_reports_design_limits(press_stages):
    """The report's call (every controller's loop, the design's envelope) gives the stage's numbers, bit for bit;
    the actuator's limits are the closed forms of the file's [plant]."""
    import tomllib

    from ehss_design.analysis.closed_loop import analyze_all
    from ehss_design.analysis.envelope import operating_envelope
    from ehss_design.analysis.limits import design_limits

    design, stages = press_stages
    limits, warnings = stages["limits"].result
    report = design_limits(design, analyze_all(design, sampling=False), operating_envelope(design))
    ours, theirs = limits.to_dict(), report.to_dict()
    assert list(ours["controllers"]) == [design.controller] and len(theirs["controllers"]) == len(registry.names())
    assert json.dumps(ours.pop("controllers"), sort_keys=True) == \
        json.dumps({design.controller: theirs.pop("controllers")[design.controller]}, sort_keys=True)
    assert json.dumps(ours, sort_keys=True) == json.dumps(theirs, sort_keys=True)
    raw = tomllib.loads(PRESS.read_text())
    plant, u_max = raw["plant"], raw["simulation"]["u_max"]
    assert limits.natural_frequency_rad_s == pytest.approx(_omega_h(plant), rel=1e-9)
    assert limits.max_velocity_m_s == pytest.approx(plant["k_t"] * u_max * math.sqrt(plant["P_s"]) / plant["A"],
                                                    rel=1e-12)
    assert limits.force_capacity_N == pytest.approx(plant["P_s"] * plant["A"], rel=1e-12)
    assert limits.nyquist_frequency_rad_s == pytest.approx(math.pi / design.table("analysis")["sampling_period"])
    closed = stages["linear"].result[0]
    assert limits.controllers["cfo"]["crossover_rad_s"] == closed.margins.gain_crossover_frequency
    # at 410 rad/s the loop crosses over above 0.5 / Ts (Astrom and Wittenmark's rule): the report's warning
    wc, Ts = closed.margins.gain_crossover_frequency, design.table("analysis")["sampling_period"]
    assert wc * Ts > 0.5
    assert [(w.code, w.details["frequencies_rad_s"]) for w in warnings] == \
        [("sampling_too_slow_for_bandwidth", {"cfo loop crossover": wc})]


def test_limits_are_the_committed_reports_for_the_paper():
    """The paper's limits and its CFO-BSMC's crossover and closed-loop bandwidth: examples/paper-report/results.json's."""
    from ehss_design.presentation.app.session import design_limits_and_warnings

    design = Design.paper()
    limits, _ = design_limits_and_warnings(design, "cfo", analyze_closed_loop(design, "cfo", sampling=False))
    committed = json.loads((ROOT / "examples" / "paper-report" / "results.json").read_text())
    summary = committed["sections"]["summary"]["limits"]

    def same(value, stored):                      # results.json holds no limit (inf) as null
        return (stored is None and value in (None, math.inf)) or value == pytest.approx(stored, rel=1e-6)

    for key in ("natural_frequency_rad_s", "damping_ratio", "nyquist_frequency_rad_s", "force_capacity_N",
                "max_velocity_m_s", "valve_bandwidth_rad_s"):
        assert same(getattr(limits, key), summary[key]), key
    for key in ("crossover_rad_s", "closed_loop_bandwidth_rad_s", "delay_margin_s"):
        assert same(limits.controllers["cfo"][key], summary["controllers"]["cfo"][key]), key
    assert summary["controllers"]["cfo"]["crossover_rad_s"] > 0
    table1 = {"beta_e": design.plant.beta_e, "A": design.plant.A, "C_t": design.plant.C_t, "B": design.plant.B,
              "V_t": design.plant.V_t, "m": design.plant.m}
    assert limits.natural_frequency_rad_s == pytest.approx(_omega_h(table1), rel=1e-9)


def test_limits_warnings_are_the_reports_for_the_scenarios():
    """A servo actuator whose sine needs more flow than the valve gives: the report's scenario warning, on the page."""
    from ehss_design.analysis.closed_loop import analyze_all
    from ehss_design.analysis.envelope import operating_envelope
    from ehss_design.analysis.limits import design_limits, design_warnings, direction_warning
    from ehss_design.presentation.app.session import design_limits_and_warnings

    design = Design.load(ROOT / "examples" / "servo_actuator.toml")
    closed = analyze_closed_loop(design, design.controller, sampling=False)
    limits, warnings = design_limits_and_warnings(design, design.controller, closed)
    envelope = operating_envelope(design)
    report = design_warnings(design, design_limits(design, analyze_all(design, sampling=False), envelope),
                             envelope) + direction_warning(design)
    scenario_codes = ("scenario_beyond_flow_capacity", "scenario_beyond_force_capacity", "plant_default_used",
                      "one_valve_direction")       # the warnings that do not depend on the controllers compared
    assert "scenario_beyond_flow_capacity" in [w.code for w in warnings]
    assert [w.to_dict() for w in warnings if w.code in scenario_codes] == \
        [w.to_dict() for w in report if w.code in scenario_codes]


def test_a_failing_stage_is_yielded_as_its_error_and_stops_the_rest(monkeypatch):
    from ehss_design.analysis import closed_loop
    from ehss_design.errors import ComputationError

    def refuse(*args, **kwargs):
        raise ComputationError("no operating point")

    monkeypatch.setattr(closed_loop, "analyze_closed_loop", refuse)
    stages = list(compute_stages(Design.paper()))
    assert [s.name for s in stages] == ["linear"] and isinstance(stages[0].result, ComputationError)


def test_step_scenario_is_the_designs_own_step_or_the_sized_one(press):
    from ehss_design.model.scenarios import sized_scenarios

    assert step_scenario(press) == press.scenario("step")
    paper = Design.paper()
    assert "step" not in paper.scenario_names
    assert step_scenario(paper) == sized_scenarios(paper.plant, paper.tracking_bandwidth)[0]


def test_compute_stages_stops_when_no_longer_current():
    calls = iter([True, False])
    names = [s.name for s in compute_stages(Design.paper(), current=lambda: next(calls, False))]
    assert names == ["linear"]


def test_the_page_computes_a_value_it_already_computes_once(press):
    """A slider sends its last value twice: the second is no new change (no new computation); a new value is."""
    pytest.importorskip("bokeh")
    from bokeh.document import Document

    from ehss_design.presentation.app.page import DesignPage

    page = DesignPage(Document(), press)
    try:
        first = page.worker.generation                  # the first views
        page.change("observer.bandwidth", 410.0)
        page.change("observer.bandwidth", "410")        # the same design, as typed
        assert page.worker.generation == first + 1
        page.change("observer.bandwidth", 420.0)
        assert page.worker.generation == first + 2
        page.change("observer.bandwidth", "-1")         # refused: nothing computed, the error beside the field
        assert page.worker.generation == first + 2 and "observer.bandwidth" in page.errors["observer.bandwidth"].text
        deadline = time.monotonic() + 120
        while page.good != page.session.design:        # until the views show 420 rad/s (its linear stage)
            assert time.monotonic() < deadline
            for callback in list(page.doc.session_callbacks):    # what the server's loop would run
                page.doc.remove_next_tick_callback(callback)
                callback.callback()
            time.sleep(0.05)
        page.change("observer.bandwidth", "420")        # back to the shown value: the error goes, nothing computed
        assert page.worker.generation == first + 2 and page.errors["observer.bandwidth"].text == ""
    finally:
        page.worker.close()


# ----------------------------------------------------------------------------- the frequency response

def test_statespace_response_is_python_controls_to_the_last_bit():
    rng = np.random.default_rng(4)
    for n, inputs, outputs in ((2, 1, 1), (5, 3, 2), (9, 5, 1)):
        sys = control.ss(rng.normal(size=(n, n)) - 3 * np.eye(n), rng.normal(size=(n, inputs)),
                         rng.normal(size=(outputs, n)), rng.normal(size=(outputs, inputs)))
        s = 1j * np.logspace(-2, 4, 301)
        np.testing.assert_array_equal(statespace_response(sys, s), sys.horner(s))


def test_statespace_response_at_a_pole_is_python_controls():
    sys = control.ss([[0.0, 1.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])   # 1 / (s (s + 1))
    s = np.array([0.0, 1j])
    with pytest.warns(RuntimeWarning):
        expected = sys.horner(s)
    with pytest.warns(RuntimeWarning):
        np.testing.assert_array_equal(statespace_response(sys, s), expected)


# ----------------------------------------------------------------------------- drawing helpers

def test_decimate_keeps_the_extremes_and_the_ends():
    t = np.linspace(0.0, 10.0, 100_001)
    x = np.sin(7 * t) * np.exp(-t / 5) + (np.abs(t - 3.14159) < 1e-4) * 2.0     # one narrow spike
    u = np.cos(t)
    td, x_d, ud = decimate(t, x, u, points=1000)
    assert td.size <= 1100 and td[0] == t[0] and td[-1] == t[-1]
    assert x_d.max() == x.max() and x_d.min() == x.min()
    assert np.all(np.diff(td) > 0)
    np.testing.assert_array_equal(ud, np.cos(td))
    short = decimate(t[:10], x[:10])
    np.testing.assert_array_equal(short[1], x[:10])


# ----------------------------------------------------------------------------- the latest-only worker

def test_a_newer_request_stops_the_older_one_at_its_next_stage():
    """Request 1 blocks in its first stage; 2 and 3 arrive: 2 is dropped unstarted, 1 stops, 3 runs to its end."""
    started, release = threading.Event(), threading.Event()
    delivered, done = [], threading.Event()
    ran = []

    def work(request, current):
        ran.append(request)
        for stage in range(3):
            if request == 1 and stage == 0:
                started.set()
                release.wait(10)
            if not current():
                return
            yield (request, stage)

    def deliver(generation, item):
        delivered.append((generation, item))
        if item is None and generation == 3:
            done.set()

    worker = LatestOnly(work, deliver)
    try:
        assert worker.submit(1) == 1
        assert started.wait(10)
        worker.submit(2)
        worker.submit(3)
        release.set()
        assert done.wait(10)
    finally:
        worker.close()
    assert ran == [1, 3]
    assert delivered == [(3, (3, 0)), (3, (3, 1)), (3, (3, 2)), (3, None)]


def test_the_worker_reports_an_unexpected_error_as_a_stage():
    got, done = [], threading.Event()

    def work(request, current):
        yield "first"
        raise RuntimeError("boom")

    def deliver(generation, item):
        got.append(item)
        if item is None:
            done.set()

    worker = LatestOnly(work, deliver)
    worker.submit("x")
    assert done.wait(10)
    worker.close()
    assert got[0] == "first" and isinstance(got[1], Stage) and str(got[1].result) == "boom" and got[2] is None


# ----------------------------------------------------------------------------- the command

@pytest.mark.parametrize("argv,field", [(["--port", "0"], "--port"), (["--port", "70000"], "--port"),
                                        (["--port", "http"], "--port"), (["--port", "80.5"], "--port"),
                                        (["--host", " "], "--host")])
def test_bad_options_are_one_line_exit_2(capsys, argv, field):
    assert cli.main(["app", "--no-browser", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ehss-design: error: {field} = ") and err.count("\n") == 1


def test_a_port_in_use_is_refused_before_anything_starts(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert cli.main(["app", "--no-browser", "--port", str(port), "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out["error"]["field"] == "--port" and "in use" in out["error"]["message"]


def test_a_bad_design_file_is_refused_before_the_server_starts(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[observer]\nbandwidth = -3.0\n")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    assert cli.main(["app", "--no-browser", "--port", str(port), "--design", str(bad)]) == 2
    assert "observer.bandwidth = -3.0" in capsys.readouterr().err


def test_help_says_it_binds_to_localhost(capsys):
    assert cli.main(["app", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "default 127.0.0.1: this machine only" in out and "--no-browser" in out


def test_page_address():
    from ehss_design.presentation.app.server import page_address

    assert page_address("127.0.0.1", 5006) == "http://127.0.0.1:5006/"
    assert page_address("::1", 80) == "http://[::1]:80/"


def test_the_session_module_does_not_need_bokeh():
    """The computing side imports no Bokeh (the page and the server do)."""
    import subprocess
    import sys

    code = ("import sys, ehss_design.presentation.app.session, ehss_design.presentation.app; "
            "print('bokeh' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.stdout.strip() == "False", done.stderr
    assert app_session.STAGES[0] == "linear"


def test_the_latency_measure_times_the_stages(monkeypatch):
    """``bench --only app`` reads these keys; each time is positive and the linear views come first."""
    from ehss_design.presentation.app import latency
    from ehss_design.studies import bench

    found = latency.measure(Design.load(PRESS), bandwidths=(350.0, 420.0))
    assert found["changes"] == 2 and found["warm_up_s"] > 0
    assert 0 < found["app_linear_ms"] <= found["app_runs_ms"] <= found["app_all_views_ms"]
    assert 0 < found["app_linear_cpu_ms"] <= found["app_runs_cpu_ms"] <= found["app_all_views_cpu_ms"]
    assert bench.TARGETS["app_linear_ms"] == ("<=", 300.0, "ms")
    assert bench.TARGETS["app_runs_ms"] == ("<=", 1000.0, "ms")
    assert bench.TARGETS["app_all_views_ms"] == ("<=", 1000.0, "ms")
    assert "app" in bench.GROUPS
