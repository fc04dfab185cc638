"""The Design bundle: one checked schema, exact TOML round trips, defaults, gains, sized scenarios."""

import math

import numpy as np
import pytest

from ehss_design.design import Design, bsmc, registry, schema
from ehss_design.design.bsmc import PAPER_GAINS
from ehss_design.design.pid import PAPER_GAINS as PAPER_PID
from ehss_design.errors import InputError
from ehss_design.model import scenarios as scenario_model
from ehss_design.model.scenarios import SIGNALS, SIZING
from ehss_design.model.schema import FIXED_TABLES, read_toml
from ehss_design.simulation.runs import simulate

#: A design that uses most of the schema: every kind of key, a trajectory scenario, open keys.
RICH = {
    "design": {"name": "rich", "controller": "eso"},
    "plant": {"m": 42.5, "B": 0.0, "C_t": 0.0, "stroke": 0.3},
    "observer": {"bandwidth": 333.3, "pattern": "butterworth"},
    "bsmc": {"bandwidth": 37.5, "surface_ratio": 30.0},
    "pid": {"kp": 400.0, "ki": 0.0, "kd": 1.5},
    "ladrc": {"observer_bandwidth": 500.0, "bandwidth": 25.0},
    "scenario": {
        "sine": {"x_d": "0.01*sin(2*pi*t)", "f_d": "100 + 50*cos(t)", "perturbation": "0", "duration": 1.25},
        "move": {"trajectory": {"kind": "smooth_step", "amplitude": 0.02, "duration": 0.4, "t0": 0.05}},
        "paper2": {"case": 2, "f_d": "0"},
    },
    "simulation": {"duration": 2.0, "step": 5e-5, "u_max": 8.0, "noise_std": [1e-7, 0.0, 1e-3], "seed": 7,
                   "sample_period": 2e-4, "discretization": "tustin"},
    "analysis": {"frequency": 6.5, "load": -250.0},
    "requirements": {"phase_margin_deg": 45.0, "max_tracking_error": {"sine": 1e-3, "move": 2e-3}},
    "sweep": {"controllers": ["cfo", "eso"], "bandwidth": "100:500:5", "gains": {"k1": "30:70:5"}},
    "uncertainty": {"seed": 3, "draws": 20, "m": "uniform:20%", "beta_e": "normal:3.5e7"},
    "export": {"controller": "cfo", "language": "python", "u_max": math.inf},
}


# ----------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("tables", [None, RICH], ids=["paper", "rich"])
def test_round_trip_through_toml_is_exact(tables, tmp_path):
    design = Design.paper() if tables is None else Design.from_dict(RICH)
    design.save(tmp_path / "a.toml")
    loaded = Design.load(tmp_path / "a.toml")
    assert loaded == design and loaded.to_dict() == design.to_dict()
    assert loaded.name == design.name
    loaded.save(tmp_path / "b.toml")
    assert (tmp_path / "b.toml").read_bytes() == (tmp_path / "a.toml").read_bytes()
    for name in registry.names():
        assert loaded.gains(name).values == design.gains(name).values        # bit for bit
    assert loaded.scenarios == design.scenarios
    assert loaded.plant == design.plant and loaded.nominal_model == design.nominal_model


def test_the_paper_design_is_what_its_own_file_loads(tmp_path):
    paper = Design.paper()
    assert Design() == paper and paper.is_paper and paper.name == "paper"
    paper.save(tmp_path / "saved.toml")
    loaded = Design.load(tmp_path / "saved.toml")
    assert loaded == paper and loaded.is_paper and loaded.name == "paper"    # the file's [design] name
    assert loaded.scenario_names == ("case1", "case2")
    assert loaded.scenario("case2") == scenario_model.case(2)
    assert loaded.gains("cfo").values == paper.gains("cfo").values
    assert loaded.gains("pid").values == PAPER_PID.to_dict()
    assert not Design.from_dict({"observer": {"bandwidth": 451.0}}).is_paper


def test_rich_design_values(tmp_path):
    d = Design.from_dict(RICH)
    assert d.controller == "eso" and d.plant.B == 0.0 and d.pattern == "butterworth"
    assert d.table("simulation")["noise_std"] == (1e-7, 0.0, 1e-3)
    assert d.table("sweep")["bandwidth"] == (100.0, 200.0, 300.0, 400.0, 500.0)
    assert d.scenario_names == ("sine", "move", "paper2")
    assert d.scenario("move").trajectory is not None and d.scenario("sine").duration == 1.25
    assert d.scenario("paper2").x_d == scenario_model.case(2).x_d and d.scenario("paper2").f_d == "0"
    assert d.scenario("case1") == scenario_model.case(1)          # the paper's cases, for any design
    assert d.table("export")["u_max"] == math.inf


# ----------------------------------------------------------------------------- refusals

@pytest.mark.parametrize("text, field, reason", [
    ("[plnat]\nm = 30\n", "[plnat]", "unknown table"),
    ("[plant]\nmass = 30\n", "plant.mass", "unknown key"),
    ("[observer]\nbandwith = 300\n", "observer.bandwith", "unknown key"),
    ("[scenario.a]\nxd = \"t\"\n", "scenario.a.xd", "unknown key"),
    ("[simulation]\nstep = \"fast\"\n", "simulation.step", "number"),
    ("[observer]\npattern = \"bessel\"\n", "observer.pattern", "must be one of"),
    ("[plant]\nm = -1\n", "plant.m", ">="),
    ("[design]\ncontroller = \"lqr\"\n", "design.controller", "registered"),
    ("[scenario]\na = 3\n", "[scenario.a]", "must be a table"),
    ("[scenario.a]\nx_d = \"sin(\"\n", "scenario.a.x_d", ""),
])
def test_unknown_or_bad_entries_are_refused_with_the_field_named(text, field, reason, tmp_path):
    path = tmp_path / "d.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        Design.load(path)
    assert info.value.field.endswith(field) and str(path) in info.value.field, info.value.field
    assert reason in info.value.reason
    known = [t.name for t in schema()]
    if reason == "unknown table":
        assert all(name in info.value.reason for name in known)


def test_schema_is_the_fixed_tables_and_the_controllers():
    names = [t.name for t in schema()]
    assert names[:len(FIXED_TABLES)] == [t.name for t in FIXED_TABLES]
    assert {"bsmc", "pid", "ladrc"} <= set(names) and len(names) == len(set(names))


@pytest.mark.parametrize("content, word", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe\x80", "UTF-8"),
    (bytes(range(256)), "UTF-8"),
    ("[plant]\nm = 30\n".encode("utf-16"), "UTF-16"),
    ("[plant]\nm = 30\n".encode("utf-16-be"), "NUL"),
    (b"\xfe\xff" + "[plant]\nm = 30\n".encode("utf-16-be"), "UTF-16"),
    ("[plant]\nm = 30\n".encode("latin-1") + b"# caf\xe9\n", "UTF-8"),
])
def test_non_utf8_files_are_input_errors(content, word, tmp_path):
    path = tmp_path / "d.toml"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        Design.load(path)
    assert word in info.value.reason and info.value.value == str(path)
    with pytest.raises(InputError):
        read_toml(path)


def test_utf8_with_bom_and_non_ascii_comments_load(tmp_path):
    path = tmp_path / "d.toml"
    path.write_bytes(b"\xef\xbb\xbf" + "# Aktuator, Masse in kg (\u00e9t\u00e9)\n[plant]\nm = 31.0\n".encode())
    assert Design.load(path).plant.m == 31.0


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        Design.load(tmp_path / "none.toml")
    with pytest.raises(InputError, match="directory"):
        Design.load(tmp_path)


# ----------------------------------------------------------------------------- names

@pytest.mark.parametrize("filename, name", [
    ("actuator.toml", "actuator"),
    ("my-press_2.toml", "my-press_2"),
    ("my design.toml", "my_design"),
    ("v1.2.toml", "v1_2"),
])
def test_the_name_defaults_from_the_file_name(filename, name, tmp_path):
    path = tmp_path / filename
    path.write_text("[design]\nextends = 'paper'\n[observer]\nbandwidth = 300\n")
    design = Design.load(path)
    assert design.name == name and design.source == str(path)
    path.write_text('[design]\nname = "explicit"\nextends = "paper"\n')
    assert Design.load(path).name == "explicit"


def test_the_name_without_a_file():
    assert Design.from_dict({}).name == "design"
    assert Design.paper().name == "paper"


@pytest.mark.parametrize("name", ["../evil", "a b", "x" * 65, "reports/other", "..", "a.b"])
def test_a_name_that_is_not_a_directory_name_is_refused(name, tmp_path):
    """[design] name becomes reports/NAME: only 1-64 letters, digits, '-' and '_' (it was taken as it was,
    so name = "../evil" wrote the report outside reports/)."""
    with pytest.raises(InputError, match="1-64 letters") as info:
        Design.from_dict({"design": {"name": name}})
    assert info.value.field.endswith("design.name")
    path = tmp_path / "d.toml"
    path.write_text(f"[design]\nname = {name!r}\n".replace("'", '"'))
    with pytest.raises(InputError):
        Design.load(path)
    with pytest.raises(InputError, match="non-empty"):
        Design.from_dict({"design": {"name": " "}})


# ----------------------------------------------------------------------------- with_values

def test_with_values_returns_a_checked_copy():
    paper = Design.paper()
    other = paper.with_values({"observer.bandwidth": 300, "plant.m": 33.0})
    assert other.observer_bandwidth == 300.0 and other.plant.m == 33.0
    assert paper.observer_bandwidth == 450.0 and paper.plant.m == 30.0 and paper.is_paper
    assert other.gains("cfo").values["l1"] == pytest.approx(3000.0)
    assert paper.with_values({}) == paper
    for values, field in (({"observer": 3}, "design value"), ({"nope.x": 1}, "nope.x"),
                          ({"scenario.case1": {}}, "scenario.case1"), ({"observer.bandwidth": -1}, "bandwidth"),
                          ({"observer.bw": 3}, "observer.bw")):
        with pytest.raises(InputError) as info:
            paper.with_values(values)
        assert field in info.value.field


def test_with_values_a_bandwidth_replaces_explicit_gains_and_a_gain_replaces_the_bandwidth():
    paper = Design.paper()
    placed = paper.with_values({"bsmc.bandwidth": 30.0})
    assert all(placed.table("bsmc")[k] is None for k in ("k1", "k2", "k3", "c1", "c2"))
    assert placed.gains("cfo").provenance["law"]["method"] == "tracking poles placed"
    law = {k: placed.gains("cfo").values[k] for k in bsmc.LAW_GAINS}
    assert law == bsmc.gains_from_bandwidth(30.0).to_dict()
    pid = paper.with_values({"pid.bandwidth": 20.0})
    assert pid.table("pid")["kp"] is None and pid.gains("pid").provenance["law"]["method"] == "velocity-gain rule"
    # one gain on a bandwidth design: the bandwidth goes, and the other gains are then missing
    one = placed.with_values({"bsmc.k1": 50.0})
    assert one.table("bsmc")["bandwidth"] is None and one.table("bsmc")["k1"] == 50.0
    with pytest.raises(InputError, match="k2, k3, c1, c2"):
        one.gains("cfo")
    # all five again: explicit
    back = placed.with_values({f"bsmc.{k}": v for k, v in PAPER_GAINS.to_dict().items()})
    assert {k: back.gains("cfo").values[k] for k in bsmc.LAW_GAINS} == PAPER_GAINS.to_dict()


def test_with_values_ladrc_observer_bandwidth_keeps_the_tracking_bandwidth():
    """LADRC's two bandwidths are independent: changing omega_o keeps an explicit omega_c (it was cleared,
    so omega_c silently became omega_o / 10)."""
    design = Design.from_dict({"ladrc": {"observer_bandwidth": 300.0, "bandwidth": 20.0}})
    faster = design.with_values({"ladrc.observer_bandwidth": 500.0})
    assert faster.table("ladrc") == {"order": None, "observer_bandwidth": 500.0, "bandwidth": 20.0}
    provenance = faster.gains("ladrc").provenance
    assert provenance["observer"]["bandwidth"] == 500.0 and provenance["law"]["bandwidth"] == 20.0
    assert design.with_values({"ladrc.bandwidth": 30.0}).table("ladrc")["observer_bandwidth"] == 300.0


# ----------------------------------------------------------------------------- gains

def test_gains_explicit_or_from_a_bandwidth():
    paper = Design.paper()
    cfo = paper.gains("cfo")
    assert {k: cfo.values[k] for k in bsmc.LAW_GAINS} == PAPER_GAINS.to_dict()
    assert cfo.provenance["law"] == {"method": "explicit", "table": "bsmc"}
    assert cfo.provenance["observer"]["bandwidth"] == 450.0 and cfo.values["filter_gain"] == pytest.approx(360.0)
    assert paper.gains(registry.get("cfo")) == cfo
    placed = Design.from_dict({"bsmc": {"bandwidth": 50.0}}).gains("eso")
    assert {k: placed.values[k] for k in bsmc.LAW_GAINS} == bsmc.gains_from_bandwidth(50.0).to_dict()
    assert placed.provenance["law"]["bandwidth_from"] == "bsmc.bandwidth"
    default = Design.from_dict({"observer": {"bandwidth": 300.0}}).gains("cfo")
    assert default.provenance["law"]["bandwidth"] == pytest.approx(30.0)
    assert default.provenance["law"]["bandwidth_from"] == "observer bandwidth x 0.1"
    np.testing.assert_allclose(sorted(p.real for p in default.provenance["law"]["poles"]), [-1200, -120, -30],
                               rtol=1e-9)


@pytest.mark.parametrize("table, missing", [
    ({"bsmc": {"k1": 50.0}}, "k2, k3, c1, c2"),
    ({"bsmc": {"k1": 50.0, "k2": 100.0, "k3": 200.0, "c1": 20.0}}, "c2"),
    ({"pid": {"kp": 500.0}}, "ki, kd"),
])
def test_only_some_gains_is_an_error_naming_the_missing_ones(table, missing):
    design = Design.from_dict(table)
    controller = "pid" if "pid" in table else "cfo"
    with pytest.raises(InputError, match="missing") as info:
        design.gains(controller)
    assert info.value.value == missing


def test_gains_and_a_bandwidth_is_an_error():
    with pytest.raises(InputError, match="not both") as info:
        Design.from_dict({"bsmc": {**PAPER_GAINS.to_dict(), "bandwidth": 50.0}}).gains("cfo")
    assert info.value.field == "bsmc.bandwidth"
    with pytest.raises(InputError, match="not both"):
        Design.from_dict({"pid": {**PAPER_PID.to_dict(), "bandwidth": 20.0}}).gains("pid")
    with pytest.raises(InputError, match="below the observer bandwidth"):
        Design.from_dict({"ladrc": {"observer_bandwidth": 100.0, "bandwidth": 200.0}}).gains("ladrc")


# ----------------------------------------------------------------------------- sized default scenarios

def _signals(scenario, duration):
    t = np.linspace(0.0, duration, 20001)
    return t, dict(zip(SIGNALS, scenario.signals(t)))


@pytest.mark.parametrize("plant, law, bandwidth", [
    ({}, {}, 45.0),                                                      # Table 1, observer 450 / 10
    ({"m": 300.0, "A": 9.047e-3, "stroke": 0.5}, {"bandwidth": 20.0}, 20.0),   # ten times heavier
    ({"m": 300.0, "A": 9.047e-3, "stroke": 0.5}, {}, 45.0),
])
def test_sized_scenarios_scale_with_stroke_capacity_and_bandwidth(plant, law, bandwidth):
    """A design without scenarios gets a step and a sine: amplitudes from the stroke, loads from P_s A,
    the step's rise and the sine's frequency from the tracking bandwidth omega_c (SIZING)."""
    tables = {"plant": plant}
    if law:
        tables["bsmc"] = law
    design = Design.from_dict(tables)
    stroke, capacity = design.plant.stroke, design.plant.force_capacity
    assert design.tracking_bandwidth == pytest.approx(bandwidth, rel=1e-9)
    assert design.scenario_names == ("step", "sine")
    step, sine = design.scenarios
    rise = SIZING["step_rise_times_bandwidth"] / bandwidth
    assert step.duration == pytest.approx(0.1 + 6 * rise)
    t, s = _signals(step, step.duration)
    assert s["x_d"][t <= 0.1].max() == 0.0
    assert s["x_d"][-1] == pytest.approx(SIZING["step_amplitude_of_stroke"] * stroke, rel=1e-12)
    assert np.all(s["x_d"][t >= 0.1 + rise] == pytest.approx(0.1 * stroke, rel=1e-12))
    np.testing.assert_allclose(s["f_d"], SIZING["step_load_of_capacity"] * capacity, rtol=1e-12)
    w = SIZING["sine_frequency_of_bandwidth"] * bandwidth
    period = 2 * np.pi / w
    fade = SIZING["sine_fade_in_periods"] * period
    assert sine.duration == pytest.approx(fade + SIZING["sine_periods"] * period)
    t, s = _signals(sine, sine.duration)
    envelope = (1 + np.tanh(np.log(999.0) / fade * (t - fade / 2))) / 2     # smooth_step(t, 0, fade)
    np.testing.assert_allclose(s["x_d"], SIZING["sine_amplitude_of_stroke"] * stroke * envelope * np.sin(w * t),
                               atol=1e-15)
    # it starts (almost) at rest: dx_d(0) = S(0) a w with S(0) = 1e-3
    assert s["dx_d"][0] == pytest.approx(1e-3 * SIZING["sine_amplitude_of_stroke"] * stroke * w, rel=1e-9)
    np.testing.assert_allclose(s["f_d"], capacity * (SIZING["sine_mean_load_of_capacity"]
                                                     + SIZING["sine_load_amplitude_of_capacity"] * np.sin(w * t)),
                               rtol=1e-12, atol=1e-12 * capacity)
    np.testing.assert_allclose(s["delta"], 0.1 * np.sin(np.pi * t), atol=1e-15)
    assert np.abs(s["f_d"]).max() < capacity                  # never beyond what the actuator can hold


def test_sized_scenarios_of_the_paper_plant_are_case2_sized():
    """For Table 1's plant the sine has Case 2's 5-cm amplitude and a load of Case 2's size."""
    sine = Design.from_dict({}).scenario("sine")
    t, s = _signals(sine, sine.duration)
    _, c2 = _signals(scenario_model.case(2), 2.0)
    assert np.abs(s["x_d"]).max() == pytest.approx(np.abs(c2["x_d"]).max(), rel=1e-6)
    assert 0.5 < np.abs(s["f_d"]).max() / np.abs(c2["f_d"]).max() < 1.5


def test_a_ten_times_heavier_actuator_tracks_its_sized_scenarios():
    """The design's controller (CFO-BSMC) on the sized step and sine of a 300-kg actuator: valid runs,
    the step settles at its 5-cm target and the sine's error stays below 2 % of its amplitude."""
    design = Design.from_dict({"plant": {"m": 300.0, "A": 9.047e-3, "stroke": 0.5}, "bsmc": {"bandwidth": 20.0}})
    step = simulate(design, "cfo", "step")
    assert step.time[-1] == pytest.approx(3.1)
    assert step.position[-1] == pytest.approx(0.05, rel=1e-6)
    sine = simulate(design, "cfo", "sine")
    assert sine.metrics.max_abs_error < 0.02 * 0.125
    for run in (step, sine):
        v = run.validity
        assert not (v["pressure_limit_reached"] or v["saturated"] or v["stroke_exceeded"])
