"""Limits of a design and its warnings: closed forms, independent derivations, and each code raised and not raised."""

import json
import math

import control
import numpy as np
import pytest

from ehss_design.analysis.closed_loop import analyze_closed_loop
from ehss_design.analysis.envelope import EnvelopeLoops, operating_envelope
from ehss_design.analysis.limits import (THRESHOLDS, DesignLimits, design_limits, design_warnings,
                                         direction_warning, hydraulic_resonance, max_valve_time_constant,
                                         plant_warnings, scenario_warnings)
from ehss_design.cli import main
from ehss_design.design import Design
from ehss_design.errors import InputError


@pytest.fixture(scope="module")
def paper():
    return Design.paper()


@pytest.fixture(scope="module")
def paper_limits(paper):
    return design_limits(paper)


def test_natural_frequency_and_damping_against_the_closed_form(paper_limits):
    """omega_h^2 = 4 beta_e (A^2 + C_t B)/(V_t m), 2 zeta_h omega_h = B/m + 4 beta_e C_t/V_t (eqs 1-2 at rest)."""
    p = Design.paper().plant
    omega = math.sqrt(4 * p.beta_e * (p.A ** 2 + p.C_t * p.B) / (p.V_t * p.m))
    zeta = (p.B / p.m + 4 * p.beta_e * p.C_t / p.V_t) / (2 * omega)
    assert paper_limits.natural_frequency_rad_s == pytest.approx(omega, rel=1e-7)
    assert paper_limits.damping_ratio == pytest.approx(zeta, rel=1e-6)
    assert paper_limits.force_capacity_N == pytest.approx(p.P_s * p.A)
    assert paper_limits.max_velocity_m_s == math.inf          # the paper's valve has no command limit
    assert paper_limits.nyquist_frequency_rad_s == pytest.approx(math.pi / 1e-4)


def test_an_overdamped_pair_gives_its_geometric_mean():
    A = np.array([[0, 1, 0], [0, -3.0, 1], [0, -2.0, 0]])    # s (s^2 + 3 s + 2): poles -1, -2
    omega, zeta = hydraulic_resonance(A)
    assert omega == pytest.approx(math.sqrt(2)) and zeta == pytest.approx(3 / (2 * math.sqrt(2)))


def _lag_loop_stable(loop_tf, tau):
    """Stability of 1/(1 + L(s)/(tau s + 1)) from python-control's feedback of the at-rest loop."""
    closed = control.feedback(loop_tf * control.tf([1], [tau, 1]), 1)
    return bool(np.all(closed.poles().real < 0))


@pytest.mark.parametrize("controller", ["cfo", "pid"])
def test_max_valve_time_constant_against_the_loop_with_the_lag(paper, paper_limits, controller):
    """The at-rest limit: L(s) of analyze_closed_loop (python-control's linearisation) times 1/(tau s + 1)."""
    tau = paper_limits.controllers[controller]["max_valve_time_constant_s"]["at_rest"]
    L = analyze_closed_loop(paper, controller, sampling=False).margins.loop
    assert _lag_loop_stable(L, 0.99 * tau)
    assert not _lag_loop_stable(L, 1.01 * tau)
    envelope = paper_limits.controllers[controller]["max_valve_time_constant_s"]["envelope"]
    assert envelope <= tau * (1 + 1e-3)


def test_max_valve_time_constant_over_the_envelope_holds_at_every_point(paper):
    loops = EnvelopeLoops(paper, "eso", operating_envelope(paper))
    tau, point = max_valve_time_constant(loops)
    assert loops.spectral_abscissa(0.995 * tau).max() < 0 <= loops.spectral_abscissa(1.005 * tau).max()
    assert point["scenario"] == "case2"


# ----------------------------------------------------------------------------- the warning codes

def _codes(warnings):
    return {w.code for w in warnings}


def _limits(paper_limits, **changes):
    values = dict(paper_limits.__dict__, **changes)
    return DesignLimits(**values)


def test_bandwidth_above_natural_frequency(paper, paper_limits):
    assert "bandwidth_above_natural_frequency" not in _codes(design_warnings(paper, paper_limits))
    fast = paper.with_values({"observer.bandwidth": 2500.0})
    assert "bandwidth_above_natural_frequency" in _codes(design_warnings(fast, paper_limits))


def test_crossover_above_valve_bandwidth(paper, paper_limits):
    assert "crossover_above_valve_bandwidth" not in _codes(design_warnings(paper, paper_limits))
    slow_valve = _limits(paper_limits, valve_bandwidth_rad_s=200.0)      # a 32 Hz valve under CFO-BSMC's 7 krad/s
    warning = [w for w in design_warnings(paper, slow_valve) if w.code == "crossover_above_valve_bandwidth"]
    assert warning and "cfo" in warning[0].details["crossover_rad_s"]
    assert "crossover_above_valve_bandwidth" not in _codes(design_warnings(paper, _limits(
        paper_limits, valve_bandwidth_rad_s=1e5)))


def test_sampling_too_slow_for_bandwidth(paper, paper_limits):
    """CFO-BSMC crosses over at 7167 rad/s: omega_c Ts = 0.72 at the paper's 1e-4 s, 0.36 at 5e-5 s."""
    assert "sampling_too_slow_for_bandwidth" in _codes(design_warnings(paper, paper_limits))
    faster = _limits(paper_limits, sampling_period_s=5e-5)
    assert "sampling_too_slow_for_bandwidth" not in _codes(design_warnings(paper, faster))


def test_scenario_beyond_flow_capacity(paper):
    assert scenario_warnings(paper) == []
    limited = paper.with_values({"simulation.u_max": 2.0})          # Case 2 needs 5.4 V, Case 1 7.5 V
    warnings = [w for w in scenario_warnings(limited) if w.code == "scenario_beyond_flow_capacity"]
    assert {w.details["scenario"] for w in warnings} == {"case1", "case2"}
    assert warnings[0].details["peak_command_V"] > 2.0


def test_scenario_beyond_force_capacity(paper):
    assert "scenario_beyond_force_capacity" not in _codes(scenario_warnings(paper))
    heavy = Design.from_dict({"plant": {"m": 30.0}, "scenario": {"lift": {"x_d": "0.05*sin(pi*t)",
                                                                          "f_d": "7000"}}})
    w = [w for w in scenario_warnings(heavy) if w.code == "scenario_beyond_force_capacity"]
    assert w and w[0].details["fraction"] > 2 / 3


def test_plant_default_used_names_each_key(tmp_path):
    path = tmp_path / "partial.toml"
    path.write_text("[plant]\nm = 500.0\nA = 2.5e-3\nP_s = 21e6\nV_t = 1.2e-4\nbeta_e = 1e9\nk_t = 4e-8\n"
                    "stroke = 0.5\n", encoding="utf-8")
    design = Design.load(path)
    (w,) = plant_warnings(design)
    assert w.code == "plant_default_used" and w.details["keys"] == ["C_t", "B"]
    assert plant_warnings(Design.paper()) == [] and plant_warnings(Design.load("examples/press.toml")) == []


def test_one_valve_direction(paper):
    assert direction_warning(paper) == []
    (w,) = direction_warning(paper, 3000.0)
    p = paper.plant
    assert w.code == "one_valve_direction"
    assert w.details["gain_ratio"] == pytest.approx(math.sqrt((p.P_s + 3000 / p.A) / (p.P_s - 3000 / p.A)))


def test_every_code_has_a_threshold_with_a_source():
    assert set(THRESHOLDS) == {"bandwidth_above_natural_frequency", "crossover_above_valve_bandwidth",
                               "sampling_too_slow_for_bandwidth", "scenario_beyond_flow_capacity",
                               "scenario_beyond_force_capacity", "plant_default_used", "one_valve_direction",
                               "leakage_reverses_valve"}
    assert all(t["source"] and t["rule"] for t in THRESHOLDS.values())


# ----------------------------------------------------------------------------- no silent defaults, in the CLI

def test_a_design_file_without_plant_is_refused_unless_it_extends_the_paper(tmp_path, capsys):
    path = tmp_path / "empty.toml"
    path.write_text("[observer]\nbandwidth = 300.0\n", encoding="utf-8")
    with pytest.raises(InputError, match="extends") as info:
        Design.load(path)
    assert info.value.field.endswith("[plant]")
    status = main(["report", "--design", str(path), "-o", str(tmp_path / "out"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 2 and data["error"]["field"].endswith("[plant]") and not (tmp_path / "out").exists()
    (w,) = plant_warnings(Design.from_dict({"observer": {"bandwidth": 300.0}}))   # from Python: warned about
    assert w.details["keys"] == list(Design.paper().plant.to_dict())
    path.write_text("[design]\nextends = \"paper\"\n[observer]\nbandwidth = 300.0\n", encoding="utf-8")
    assert Design.load(path).defaulted_plant_keys == () and plant_warnings(Design.load(path)) == []
    path.write_text("[design]\nextends = \"press\"\n", encoding="utf-8")
    with pytest.raises(InputError, match="extends"):
        Design.load(path)


def test_cli_json_carries_warnings(tmp_path, capsys):
    status = main(["analyze", "closed-loop", "--controller", "pid", "--sampling", "none", "--load", "2000",
                   "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and [w["code"] for w in data["warnings"]] == ["one_valve_direction"]
    status = main(["analyze", "closed-loop", "--controller", "pid", "--sampling", "none", "--json"])
    assert json.loads(capsys.readouterr().out)["warnings"] == []
    path = tmp_path / "partial.toml"
    path.write_text("[plant]\nm = 40.0\n", encoding="utf-8")
    main(["gains", "--design", str(path), "--observer", "cfo", "--bandwidth", "450"])
    out = capsys.readouterr().out
    assert "warning [plant_default_used]" in out and "B = 4000" in out


# ----------------------------------------------------------------------------- diagnosis of a failed requirement

def test_diagnosis_names_the_cause_and_the_value_that_would_meet_it(paper):
    from ehss_design.analysis.sampled import analyze_sampled
    from ehss_design.presentation.report.blocks import Context
    from ehss_design.presentation.report.requirements import diagnose

    # the diagnosis reads the envelope of the design's own discretisation
    limited = paper.with_values({"simulation.u_max": 2.0, "simulation.discretization": "zoh"})
    ctx = Context(design=limited)
    ctx.results["closed_loop"] = {"cfo": analyze_closed_loop(limited, "cfo", sampling=("zoh",))}
    ctx.results["sampled_envelope"] = {"cfo": analyze_sampled(limited, "cfo", methods=("zoh",))}
    ctx.results["design_warnings"] = scenario_warnings(limited)
    sampling = diagnose(ctx, "sampling_period")
    assert sampling["value"] == ctx.results["sampled_envelope"]["cfo"].methods["zoh"]["envelope_with_delay"]
    assert sampling["cause"].startswith("sampling") and "case2" in sampling["cause"]
    flow = diagnose(ctx, "max_tracking_error", "case2")
    assert flow["cause"].startswith("flow limit") and flow["value"] == pytest.approx(5.4189, rel=1e-3)
    assert diagnose(ctx, "phase_margin_deg")["cause"].startswith("margins")


def test_envelope_margins_at_rest_match_the_closed_loop_and_the_worst_is_no_better(paper, paper_limits):
    for name in ("cfo", "eso"):
        em = paper_limits.controllers[name]["envelope_margins"]
        m = analyze_closed_loop(paper, name, sampling=False).margins
        assert em["phase_margin_deg"]["at_rest"] == pytest.approx(m.phase_margin_deg, rel=1e-3)
        assert em["sensitivity_peak"]["at_rest"] == pytest.approx(m.sensitivity_peak, rel=1e-3)
        assert em["phase_margin_deg"]["worst"] <= em["phase_margin_deg"]["at_rest"] + 1e-9
        assert em["sensitivity_peak"]["worst"] >= em["sensitivity_peak"]["at_rest"] - 1e-9
    eso = paper_limits.controllers["eso"]["envelope_margins"]
    assert eso["phase_margin_deg"]["worst"] < 0.6 * eso["phase_margin_deg"]["at_rest"]     # 21.8 -> ~10 deg
    assert eso["phase_margin_deg"]["worst_point"]["scenario"] == "case2"
