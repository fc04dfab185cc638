"""``ehss-design tune``: the best design meeting the requirements, checked against what is known independently.

* **A known optimum.** A proportional position law ``u = kp (x_d - x1)`` with
  ``kp = omega_c / K_v`` (registered here, its tracking bandwidth its one
  tunable) around the actuator linearised at rest gives the loop
  ``L(s) = omega_c (B C_t + A^2) / (s [(m s + B)(s + 4 beta_e C_t / V_t) + 4 beta_e A^2 / V_t])
  * 4 beta_e / V_t`` (eqs 1-3 at ``P_L = 0``, derived here by hand), whose phase
  margin falls monotonically with ``omega_c``. The largest ``omega_c`` with a
  required phase margin is found here with :func:`scipy.optimize.brentq` on
  that closed form; ``tune`` must land within its grid step of it.
* **Infeasible requirements** give exit status 1 and name the binding requirement.
* **Robust over the corners**: the tuned CFO-BSMC design, written to one design
  file per corner of ``[uncertainty]`` (``[true_plant]``) and analysed by the
  ordinary ``analyze closed-loop`` and ``simulate`` commands, meets every
  requirement at each.
"""

import contextlib
import io
import json
import math

import numpy as np
import pytest
import scipy.optimize

from ehss_design.cli import main
from ehss_design.design import Design, registry
from ehss_design.design.registry import Controller, Tunable
from ehss_design.model.parameters import PlantParameters
from ehss_design.model.schema import Key, Table
from ehss_design.model.uncertainty import Uncertainty

#: The press of examples/press.toml with ten times its leakage: a well-damped resonance (zeta ~ 0.5), so that
#: the phase margin falls steadily with the loop gain (lightly damped, the gain margin binds first).
PLANT = {"m": 500.0, "A": 2.5e-3, "P_s": 21e6, "V_t": 1.2e-4, "beta_e": 1.0e9, "k_t": 4.0e-8, "C_t": 2.0e-11,
         "B": 5.0e3, "stroke": 0.5}
TOLERANCE = 0.01            # [tune] tolerance: the grid step of the tuned bandwidth


def _cli(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main([str(a) for a in argv])
    return status, out.getvalue()


def _velocity_gain(p) -> float:
    """``K_v = lim s x1/u`` of eqs (1)-(3) at rest: ``k_t sqrt(P_s) A / (B C_t + A^2)`` [m/(s V)]."""
    return p["k_t"] * math.sqrt(p["P_s"]) * p["A"] / (p["B"] * p["C_t"] + p["A"] ** 2)


def _loop(w, omega_c, p):
    """``L(jw)`` of the proportional law ``kp = omega_c / K_v`` around eqs (1)-(3) linearised at rest."""
    s = 1j * np.asarray(w, dtype=float)
    c = 4 * p["beta_e"] / p["V_t"]
    plant = p["k_t"] * math.sqrt(p["P_s"]) * c * p["A"] / (s * ((p["m"] * s + p["B"]) * (s + c * p["C_t"])
                                                                 + c * p["A"] ** 2))
    return omega_c / _velocity_gain(p) * plant


def _phase_margin(omega_c, p) -> float:
    crossover = scipy.optimize.brentq(lambda lw: abs(_loop(math.exp(lw), omega_c, p)) - 1.0,
                                      math.log(1e-3), math.log(1e4), xtol=1e-14)
    return 180.0 + math.degrees(np.angle(_loop(math.exp(crossover), omega_c, p)))


# ----------------------------------------------------------------------------- a controller with a known optimum

P_TABLE = Table("p_law", "a proportional position law (tests/test_tune.py)", (
    Key("bandwidth", "number", "loop gain kp K_v", "rad/s", 10.0, 0.0, 1e6),))


def _p_output(z, y, r, g, m):
    return g.kp * (r.x_d - y.x1), 0.0


def _p_rates(z, y, r, u, g, m):
    return (1.0e3 * (r.x_d - y.x1 - z[0]),)    # a filtered error that u does not read (loops need one state)


def _p_gains(design):
    p = design.plant
    kv = p.k_t * math.sqrt(p.P_s) * p.A / (p.B * p.C_t + p.A ** 2)
    return {"kp": design.table("p_law")["bandwidth"] / kv}, {"law": {"bandwidth": design.table("p_law")["bandwidth"]}}


@pytest.fixture(scope="module")
def p_law():
    controller = registry.register(Controller(
        name="p_law", label="P", description="proportional position law (test)", states=("unused",), gain_names=("kp",),
        output=_p_output, rates=_p_rates, design_gains=_p_gains, tables=(P_TABLE,), estimates_disturbance=False,
        tunables=(Tunable("p_law.bandwidth", "loop gain", "rad/s", 1.0, 1000.0, provenance=("law", "bandwidth"),
                          role="tracking_bandwidth"),)))
    try:
        yield controller
    finally:
        registry.unregister("p_law")


def _p_design(tmp_path, phase_margin, bounds=(5.0, 800.0)):
    plant = "\n".join(f"{k} = {v!r}" for k, v in PLANT.items())
    path = tmp_path / "p.toml"
    path.write_text(f"""[design]
name = "p"
controller = "p_law"

[plant]
{plant}

[analysis]
bandwidth_sweep = false

# held at rest without a load or perturbation: the operating envelope is the point at rest (both
# valve directions alike at P_L = 0), so the margin tune measures over it is the hand-derived loop's
[scenario.hold]
x_d = "0"
f_d = "0"
perturbation = "0"

[requirements]
phase_margin_deg = {phase_margin}

[tune]
tolerance = {TOLERANCE}
bounds = {{ "p_law.bandwidth" = [{bounds[0]}, {bounds[1]}] }}
""", encoding="utf-8")
    return path


def test_the_loop_closed_form_is_the_toolkits_linearisation(p_law):
    """The hand-derived L(jw) agrees with the toolkit's phase margin (so the optimum below is of the same loop)."""
    from ehss_design.analysis.closed_loop import analyze_closed_loop

    design = Design.from_dict({"design": {"controller": "p_law"}, "plant": PLANT, "p_law": {"bandwidth": 200.0}})
    margin = analyze_closed_loop(design, "p_law", sampling=False).margins.phase_margin_deg
    assert margin == pytest.approx(_phase_margin(200.0, PLANT), abs=0.05)


def test_tune_finds_the_largest_bandwidth_meeting_a_phase_margin(p_law, tmp_path):
    required = 65.0
    margins = [_phase_margin(w, PLANT) for w in (5.0, 50.0, 150.0, 250.0, 400.0)]
    assert all(a > b for a, b in zip(margins, margins[1:]))            # monotonic in omega_c
    optimum = scipy.optimize.brentq(lambda w: _phase_margin(w, PLANT) - required, 5.0, 400.0, xtol=1e-10)
    status, out = _cli("tune", "--design", _p_design(tmp_path, required), "--json", "--quiet",
                       "-o", tmp_path / "tuned.toml")
    data = json.loads(out)
    assert status == 0 and data["feasible"]
    tuned = data["values"]["p_law.bandwidth"]
    # the largest grid value at or below the optimum: within one step (+ the margin's numerics, 0.05 deg)
    assert optimum / (1 + TOLERANCE) ** 1.5 <= tuned <= optimum * 1.002, (tuned, optimum)
    assert data["objective"]["value"] == tuned
    # the tuned file loads and carries the value; analysed again it meets the requirement
    design = Design.load(tmp_path / "tuned.toml")
    assert design.table("p_law")["bandwidth"] == tuned
    assert design.table("tune")["record"] == "tuned.json"
    status, out = _cli("analyze", "closed-loop", "--design", tmp_path / "tuned.toml", "--controller", "p_law",
                       "--json")
    assert json.loads(out)["controllers"]["p_law"]["margins"]["phase_margin_deg"] >= required


def test_infeasible_requirements_exit_1_naming_the_binding_one(p_law, tmp_path):
    best = _phase_margin(5.0, PLANT)          # the lower bound's margin: the most any design in the bounds has
    status, out = _cli("tune", "--design", _p_design(tmp_path, round(best + 0.5, 2), bounds=(5.0, 100.0)), "--json",
                       "--quiet", "-o", tmp_path / "never.toml", "--workers", "2")     # on a pool of two processes
    data = json.loads(out)
    assert status == 1 and not data["feasible"]
    assert data["binding"]["name"] == "phase_margin_deg"
    assert data["binding"]["measured"] == pytest.approx(best, abs=0.05)      # how close the best design came
    assert data["limits"]["natural_frequency_rad_s"] > 0
    assert not (tmp_path / "never.toml").exists()                           # nothing written
    status, text = _cli("tune", "--design", _p_design(tmp_path, round(best + 0.5, 2), bounds=(5.0, 100.0)),
                        "--quiet")
    assert status == 1 and "binding requirement: phase_margin_deg" in text and "natural frequency" in text


def test_bad_tune_tables_are_input_errors(p_law, tmp_path):
    path = _p_design(tmp_path, 60.0, bounds=(0.5, 100.0))      # below the declared range
    status, out = _cli("tune", "--design", path, "--json", "--quiet")
    assert status == 2 and json.loads(out)["error"]["field"] == "tune.bounds.p_law.bandwidth"
    path.write_text(path.read_text().replace("[tune]", "[tune]\nparameters = [\"observer.bandwidth\"]"))
    status, out = _cli("tune", "--design", path, "--json", "--quiet")
    assert status == 2 and json.loads(out)["error"]["field"] == "tune.parameters"


# ----------------------------------------------------------------------------- robust over the corners

ROBUST = """[design]
name = "robust"
controller = "cfo"

[plant]
{plant}

[observer]
bandwidth = 300.0

[bsmc]
bandwidth = 30.0

[analysis]
bandwidth_sweep = false

[scenario.step]
trajectory = {{ kind = "smooth_step", amplitude = 0.02, duration = 0.2, t0 = 0.02 }}
duration = 0.4

[requirements]
phase_margin_deg = 60.0
noise_gain = 3.0e4
max_tracking_error = 5.0e-5

[uncertainty]
m = "uniform:20%"
beta_e = "uniform:20%"

[tune]
parameters = ["bsmc.bandwidth"]
bounds = {{ "bsmc.bandwidth" = [10.0, 150.0] }}
tolerance = 0.03
monte_carlo_draws = 2
"""


@pytest.mark.slow
def test_the_tuned_design_meets_every_requirement_at_every_corner(tmp_path):
    plant = "\n".join(f"{k} = {v!r}" for k, v in PLANT.items())
    source = tmp_path / "robust.toml"
    source.write_text(ROBUST.format(plant=plant), encoding="utf-8")
    status, out = _cli("tune", "--design", source, "--json", "--quiet", "-o", tmp_path / "tuned.toml",
                       "--plot", tmp_path / "figures")
    data = json.loads(out)
    assert status == 0 and data["feasible"], data.get("binding")
    assert (tmp_path / "figures" / "tune_tradeoff.svg").exists()
    tuned = Design.load(tmp_path / "tuned.toml")
    corners = Uncertainty.from_table({"m": "uniform:20%", "beta_e": "uniform:20%"}).corners(PlantParameters(**PLANT))
    assert len(corners) == 4 and len(data["corners"]) == 4
    text = (tmp_path / "tuned.toml").read_text()
    for i, corner in enumerate(corners):
        path = tmp_path / f"corner{i}.toml"
        path.write_text(text + "\n[true_plant]\n" + "\n".join(f"{k} = {v!r}" for k, v in corner.items()) + "\n")
        design = Design.load(path)
        assert design.true_plant.m == corner["m"] and design.plant.m == PLANT["m"]
        status, out = _cli("analyze", "closed-loop", "--design", path, "--controller", "cfo", "--json")
        loop = json.loads(out)["controllers"]["cfo"]
        assert status == 0 and loop["stable"]
        assert loop["margins"]["phase_margin_deg"] >= 60.0 and loop["noise_gain"] <= 3.0e4
        status, out = _cli("simulate", "--design", path, "--controller", "cfo", "--scenario", "step", "--json")
        run = json.loads(out)
        assert status == 0
        assert run["table"]["rows"]["cfo"]["max_abs_error"] <= 5.0e-5
    assert tuned.table("bsmc")["bandwidth"] == data["values"]["bsmc.bandwidth"]


# ----------------------------------------------------------------------------- the tuned example and its report section

def test_the_tuned_example_loads_and_its_report_section_restates_the_record(tmp_path):
    import shutil
    import types

    from ehss_design.errors import InputError
    from ehss_design.presentation.report.tuning import tune_record, tuning_section
    from ehss_design.studies.requirements import check_requirements

    design = Design.load("examples/press_tuned.toml")
    from pathlib import Path

    record = json.loads(Path("examples/press_tuned.json").read_text(encoding="utf-8"))
    assert record["feasible"] and len(record["corners"]) == 16
    for key, value in record["values"].items():
        table, name = key.split(".")
        assert design.table(table)[name] == value
    assert design.scenarios == Design.load("examples/press_tune.toml").scenarios      # the base design's motion
    # every requirement the record states as met is met by its worst measured value
    for r in record["requirements"][1:]:            # after closed_loop_stable
        assert r["passed"] and (r["worst"] >= r["limit"] if r["op"] == ">=" else r["worst"] <= r["limit"])
    assert check_requirements({"noise_gain": 1.0}, {"stable": True, "noise_gain": 2.0})[1].passed is False
    section = tuning_section(types.SimpleNamespace(design=design, results={}))
    assert section.title == "How the gains were chosen"
    assert any("16 corners" in b.get("text", "") for b in section.blocks)
    # a record that cannot be read stops the report before any work, naming the key
    copy = tmp_path / "press_tuned.toml"
    shutil.copy("examples/press_tuned.toml", copy)
    with pytest.raises(InputError) as info:
        tune_record(Design.load(copy))
    assert info.value.field == "tune.record"


def test_measurements_go_to_a_dask_like_client_and_to_the_cache(p_law, tmp_path, monkeypatch):
    """The Evaluator hands uncached designs to ``client.map`` as plain tables and reads repeats from the cache."""
    from ehss_design.studies import tune as tuning

    monkeypatch.setenv("EHSS_DESIGN_CACHE", str(tmp_path / "cache"))

    class Client:
        calls = 0

        def map(self, fn, tasks, pure=False):
            Client.calls += len(tasks)
            assert all(isinstance(t[0], dict) for t in tasks)       # what a worker can rebuild the design from
            return [fn(t) for t in tasks]

        def gather(self, futures):
            return futures

    base = Design.load(_p_design(tmp_path, 60.0))
    evaluator = tuning.Evaluator(base, "p_law", client=Client())
    items = [({"p_law.bandwidth": 50.0}, {}), ({"p_law.bandwidth": 100.0}, {"m": 600.0})]
    first = evaluator.measure(items)
    assert Client.calls == 2 and evaluator.computed == 2
    again = tuning.Evaluator(base.with_values({"requirements.phase_margin_deg": 70.0}), "p_law", client=Client())
    assert again.measure(items) == first and Client.calls == 2 and again.cached == 2      # from the disk cache
    assert first[1]["phase_margin_deg"] != first[0]["phase_margin_deg"]


@pytest.mark.slow
def test_the_tuned_valve_press_meets_its_step_requirement_at_every_corner_analysed_on_its_own(tmp_path):
    """examples/press_valve_tuned.toml (the press on two chambers behind a 0.5-ms valve): each of the record's
    16 corners, as a separate design file with its [true_plant] and the ordinary `simulate`, meets the step's
    tracking requirement, and the worst of them is the record's worst, at the record's corner; the loop at rest
    (`analyze closed-loop`) is stable with at least the envelope's worst phase margin the record states."""
    from pathlib import Path

    record = json.loads(Path("examples/press_valve_tuned.json").read_text(encoding="utf-8"))
    limit = Design.load("examples/press_valve_tune.toml").table("requirements")["max_tracking_error"]["step"]
    stated = {r["name"]: r for r in record["requirements"]}
    text = Path("examples/press_valve_tuned.toml").read_text(encoding="utf-8")
    text = text.replace('record = "press_valve_tuned.json"', f'record = "{Path("examples/press_valve_tuned.json").resolve()}"')
    errors = []
    assert len(record["corners"]) == 16
    for i, corner in enumerate(c["plant"] for c in record["corners"]):
        path = tmp_path / f"corner{i}.toml"
        path.write_text(text + "\n[true_plant]\n" + "\n".join(f"{k} = {v!r}" for k, v in corner.items()) + "\n")
        status, out = _cli("simulate", "--design", path, "--controller", "cfo", "--scenario", "step", "--json")
        assert status == 0
        errors.append((json.loads(out)["table"]["rows"]["cfo"]["max_abs_error"], corner))
    worst, where = max(errors, key=lambda e: e[0])
    assert all(e <= limit for e, _ in errors)
    assert worst == pytest.approx(stated["max_tracking_error[step]"]["worst"], rel=1e-9)
    assert where == stated["max_tracking_error[step]"]["worst_plant"]
    path = tmp_path / "nominal.toml"
    path.write_text(text)
    status, out = _cli("analyze", "closed-loop", "--design", path, "--controller", "cfo", "--json")
    loop = json.loads(out)["controllers"]["cfo"]
    assert status == 0 and loop["stable"] and len(loop["neutral_modes"]) == 1     # the symmetric cylinder's level
    assert loop["margins"]["phase_margin_deg"] >= stated["phase_margin_deg"]["worst"] >= 30.0
