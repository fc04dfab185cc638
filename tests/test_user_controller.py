"""A user's controller end to end (issue 10): ``examples/my_controller.py`` through every command.

The example file is used as a user would: copied next to a design file that
names it in ``[design] plugins`` and makes it the design's controller. Each
stage is held to something derived independently of the toolkit's code:

* the gains: the closed forms of its docstring ((s + w)^3 for the law, eq (22)
  for the CFO);
* ``simulate``: the engine (CLI and API) against the tight scipy reference of
  the same definition, within 1e-9 m;
* ``analyze closed-loop``: the eigenvalues against numpy's of a linearisation
  built here from eqs (1)-(3) at rest and the example's own functions;
* ``sweep``: two grid points, each run equal to a direct simulation of the drawn
  plant;
* ``export``: the generated Python and C against a zero-order-hold
  discretisation of the example's equations computed here with scipy;
* ``report``: the design's controller in the summary, the tables and the files.

The registration is removed when the module's tests are done (and the plugin is
run again by the next design that names it), so nothing leaks into other tests.
"""

import contextlib
import dataclasses
import importlib.util
import io
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from ehss_design.cli import main
from ehss_design.design import Design, registry, schema
from ehss_design.errors import InputError
from ehss_design.model.parameters import PlantParameters
from ehss_design.simulation import reference
from ehss_design.simulation.runs import simulate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "my_controller.py"
NAME = "cfo_lsf"
LAW_BANDWIDTH = 45.0
OBSERVER_BANDWIDTH = 450.0

DESIGN_TEXT = f"""\
# the paper's plant and observer, the example's controller
[design]
name = "lsf"
extends = "paper"
controller = "{NAME}"
plugins = ["my_controller.py"]

[cfo_lsf]
bandwidth = {LAW_BANDWIDTH}

[scenario.case2]
case = 2
duration = 1.0

[analysis]
bandwidth_sweep = false

[requirements]
phase_margin_deg = 45.0
"""


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    """``lsf.toml`` next to a copy of the example; the controller is unregistered afterwards.

    The user allows the design's plugin for this module's tests (``EHSS_DESIGN_ALLOW_PLUGINS=1``, which
    the subprocesses inherit); tests/test_safety.py checks that nothing runs without that consent.
    """
    from ehss_design.design.plugins import ALLOW_ENV

    assert NAME not in registry.names()          # nothing before this module registered it
    folder = tmp_path_factory.mktemp("user")
    shutil.copy(EXAMPLE, folder / "my_controller.py")
    path = folder / "lsf.toml"
    path.write_text(DESIGN_TEXT, encoding="utf-8")
    before = os.environ.get(ALLOW_ENV)
    os.environ[ALLOW_ENV] = "1"
    try:
        yield path
    finally:
        registry.unregister(NAME)
        if before is None:
            os.environ.pop(ALLOW_ENV, None)
        else:
            os.environ[ALLOW_ENV] = before


def _cli(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main([str(a) for a in argv])
    return status, out.getvalue()


def _expected_gains(observer=OBSERVER_BANDWIDTH, law=LAW_BANDWIDTH) -> dict:
    """The example's documented gains: eq (22) for the CFO, (s + w)^3 for the law."""
    w = observer
    return {"l1": 10 * w, "l2": 25 * w ** 2, "l3": 20 * w ** 3, "filter_gain": 0.8 * w,
            "kp": law ** 3, "kv": 3 * law ** 2, "ka": 3 * law}


# ----------------------------------------------------------------------------- loading (fast)

def test_the_design_file_registers_the_example(design_file):
    design = Design.load(design_file)
    assert design.controller == NAME and NAME in registry.names()
    controller = registry.get(NAME)
    assert controller.label == "CFO-LSF" and controller.output.__module__ == "ehss_design_plugin_my_controller"
    assert "cfo_lsf" in [t.name for t in schema()]          # its table is part of the schema now
    gains = design.gains(NAME).values
    assert gains == pytest.approx(_expected_gains(), rel=1e-12)
    # the law's tracking poles: all three at -bandwidth
    np.testing.assert_allclose(np.roots([1.0, gains["ka"], gains["kv"], gains["kp"]]), -LAW_BANDWIDTH, rtol=1e-3)
    assert registry.names().index(NAME) == len(registry.names()) - 1   # order 50: listed last


def test_the_examples_tunables_are_its_two_bandwidths(design_file):
    """What the example declares tunable moves the documented gains: eq (22) and (s + w)^3."""
    design = Design.load(design_file)
    assert [t.key for t in registry.tunables(NAME)] == ["observer.bandwidth", "cfo_lsf.bandwidth"]
    assert registry.tunable_values(NAME, design) == {"observer.bandwidth": OBSERVER_BANDWIDTH,
                                                      "cfo_lsf.bandwidth": LAW_BANDWIDTH}
    tuned = design.with_values({"observer.bandwidth": 800.0, "cfo_lsf.bandwidth": 60.0})
    assert tuned.gains(NAME).values == pytest.approx(_expected_gains(800.0, 60.0), rel=1e-12)


def test_an_unregistered_plugin_is_registered_again_by_the_next_design(design_file):
    Design.load(design_file)
    registry.unregister(NAME)
    assert NAME not in registry.names()
    with pytest.raises(InputError, match="registered controller"):
        Design.from_dict({"design": {"controller": NAME}})
    again = Design.load(design_file)      # the plugin file runs again
    assert NAME in registry.names() and again.gains(NAME).values == pytest.approx(_expected_gains())


def test_the_same_file_under_another_module_name_gets_its_own_kernel(design_file):
    """numba's cached kernel imports the controller's module by name: a kernel compiled for the plugin
    (module ``ehss_design_plugin_my_controller``) must not be loaded for ``import my_controller``, or the
    other way round (which failed with ModuleNotFoundError: my_controller)."""
    from ehss_design.simulation import kernels

    Design.load(design_file)
    plugin = registry.get(NAME)
    spec = importlib.util.spec_from_file_location("my_controller", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules["my_controller"] = module
    try:
        spec.loader.exec_module(module)          # registers cfo_lsf again (replace=True)
        script = registry.get(NAME)
        assert script is not plugin and script.output.__module__ == "my_controller"
        assert registry.source_digest(script) == registry.source_digest(plugin)     # the same source
        assert kernels._kernel_path(script, False) != kernels._kernel_path(plugin, False)
    finally:
        sys.modules.pop("my_controller", None)
        registry.unregister(NAME)


# ----------------------------------------------------------------------------- simulate

@pytest.mark.slow
def test_simulate_cli_and_api_agree_with_the_scipy_reference(design_file):
    design = Design.load(design_file)
    result = simulate(design, NAME, "case2")
    assert result.time[-1] == pytest.approx(1.0) and result.settings["gains"] == pytest.approx(_expected_gains())
    ref = reference.reference_solution(design.scenario("case2"), NAME, design.gains(NAME), result.time, design.plant)
    assert float(np.max(np.abs(result.position - ref.y[0]))) <= 1e-9
    # it tracks Case 2's 5-cm sine (standing still would leave 5 cm)
    assert result.metrics.max_abs_error < 5e-3
    status, out = _cli("simulate", "--design", design_file, "--controller", NAME, "--json")
    data = json.loads(out)
    assert status == 0 and list(data["controllers"]) == [NAME]
    assert data["controllers"][NAME]["metrics"] == result.metrics.to_dict()
    assert data["controllers"][NAME]["effort"] == result.effort.to_dict()


# ----------------------------------------------------------------------------- closed loop

def _controller_matrices(module, gains, model):
    """``dz = Az z + By y + Bu u`` and ``u = Cz z + Dy y`` at r = 0, by central differences of the example's own
    functions (they are linear, so the differences are exact up to rounding)."""
    from ehss_design.design.registry import Measurement, NominalModel, Reference

    g = registry.get(NAME).gains_type(*(gains[n] for n in registry.get(NAME).gain_names))
    m = NominalModel(*model)
    r = Reference(0.0, 0.0, 0.0, 0.0)

    def evaluate(x):       # x = [z1..z4, x1, x2, x3, u]
        z, y, u = tuple(x[:4]), Measurement(*x[4:7]), x[7]
        return np.array([*module.rates(z, y, r, u, g, m), module.output(z, y, r, g, m)[0]])

    J = np.column_stack([(evaluate(np.eye(8)[i]) - evaluate(-np.eye(8)[i])) / 2 for i in range(8)])
    return J[:4, :4], J[:4, 4:7], J[:4, 7], J[4, :4], J[4, 4:7]


def _plant_at_rest(p: PlantParameters):
    """Eqs (1)-(3) linearised at rest (P_L = 0, u = 0, f_d = 0) in [x_p, v, P_L]; measured y = [x_p, v, x3]."""
    c = 4 * p.beta_e / p.V_t
    A = np.array([[0.0, 1.0, 0.0], [0.0, -p.B / p.m, p.A / p.m], [0.0, -c * p.A, -c * p.C_t]])
    b = np.array([0.0, 0.0, c * p.k_t * math.sqrt(p.P_s)])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -p.B / p.m, p.A / p.m]])
    return A, b, C


def _nominal_model(p: PlantParameters):
    """R1 and R2 at P_L = 0 of eq (5), written out: R1 = -4 A^2 beta_e/(m V_t) + B^2/m^2, R2 = 4 A beta_e k_t sqrt(P_s)/(m V_t)."""
    return (-4 * p.A ** 2 * p.beta_e / (p.m * p.V_t) + p.B ** 2 / p.m ** 2,
            4 * p.A * p.beta_e * p.k_t * math.sqrt(p.P_s) / (p.m * p.V_t))


def _closed_loop_matrix(design):
    module = importlib.import_module("ehss_design_plugin_my_controller")
    Az, By, Bu, Cz, Dy = _controller_matrices(module, design.gains(NAME).values, _nominal_model(design.plant))
    Ap, bp, Cy = _plant_at_rest(design.plant)
    # u = Cz z + Dy Cy x ;  dx = Ap x + bp u ;  dz = Az z + By Cy x + Bu u
    top = np.hstack([Ap + np.outer(bp, Dy @ Cy), np.outer(bp, Cz)])
    bottom = np.hstack([By @ Cy + np.outer(Bu, Dy @ Cy), Az + np.outer(Bu, Cz)])
    return np.vstack([top, bottom])


@pytest.mark.slow
def test_closed_loop_eigenvalues_match_an_independent_linearisation(design_file):
    design = Design.load(design_file)
    status, out = _cli("analyze", "closed-loop", "--design", design_file, "--controller", NAME, "--json")
    data = json.loads(out)
    assert status == 0 and list(data["controllers"]) == [NAME]
    result = data["controllers"][NAME]
    found = np.array([complex(re, im) for re, im in result["eigenvalues"]])
    expected = np.linalg.eigvals(_closed_loop_matrix(design))
    assert found.size == expected.size == 7 and result["stable"] is True
    cost = np.abs(found[:, None] - expected[None, :]) / np.abs(expected)[None, :]
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    assert cost[rows, cols].max() < 1e-6
    # designed eigenvalues: the observer's (s + w)^2 (s + 4w)^2 and the law's (s + 45)^3
    designed = np.array([complex(re, im) for re, im in result["designed_eigenvalues"]])
    w = OBSERVER_BANDWIDTH
    want = np.poly([-w, -w, -4 * w, -4 * w] + [-LAW_BANDWIDTH] * 3)
    np.testing.assert_allclose(np.real(np.poly(designed)), want, rtol=1e-6)


# ----------------------------------------------------------------------------- sweep

@pytest.mark.slow
def test_a_small_sweep_runs_the_users_controller(design_file, tmp_path):
    design = Design.load(design_file)
    out_dir = tmp_path / "sweep"
    status, out = _cli("sweep", "--design", design_file, "--controller", NAME, "--bandwidth", "300,450",
                       "--uncertainty", "m=uniform:10%", "--draws", "1", "--duration", "0.05", "--no-margins",
                       "-o", out_dir, "--quiet", "--json")
    data = json.loads(out)
    assert status == 0 and data["complete"] is True and data["total"] == 2
    points = json.loads((out_dir / "points.json").read_text())
    runs = [json.loads(line) for line in (out_dir / "runs.jsonl").read_text().splitlines() if line.strip()]
    assert len(points) == 2 and len(runs) == 2
    for point in points.values():
        bandwidth = point["grid"]["observer.bandwidth"]
        assert point["controller"] == NAME and point["gains"] == pytest.approx(_expected_gains(bandwidth))
    for run in runs:
        assert run["status"] == "ok" and run["controller"] == NAME
        bandwidth = run["grid"]["observer.bandwidth"]
        # the run is the simulation of the drawn plant by the controller designed for the nominal one
        drawn = PlantParameters(**{**design.plant.to_dict(), **run["plant"]})
        assert abs(drawn.m / design.plant.m - 1) <= 0.1
        scenario = dataclasses.replace(design.scenario("case2"), duration=0.05)     # --duration wins
        direct = simulate(design.with_values({"observer.bandwidth": bandwidth}), NAME, scenario, plant=drawn)
        assert direct.time[-1] == pytest.approx(0.05)
        assert run["mae"] == pytest.approx(direct.metrics.mae, rel=1e-9)


# ----------------------------------------------------------------------------- export

def _zoh(design, period):
    """The controller's zero-order-hold discretisation, from the example's own equations (inputs held)."""
    module = importlib.import_module("ehss_design_plugin_my_controller")
    gains, model = design.gains(NAME).values, _nominal_model(design.plant)
    from ehss_design.design.registry import Measurement, NominalModel, Reference

    controller = registry.get(NAME)
    g = controller.gains_type(*(gains[n] for n in controller.gain_names))
    m = NominalModel(*model)

    def evaluate(x):   # x = [z1..z4, x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, u]
        z, y, r, u = tuple(x[:4]), Measurement(*x[4:7]), Reference(*x[7:11]), x[11]
        return np.array([*module.rates(z, y, r, u, g, m), module.output(z, y, r, g, m)[0]])

    J = np.column_stack([(evaluate(np.eye(12)[i]) - evaluate(-np.eye(12)[i])) / 2 for i in range(12)])
    A, B, C, D = J[:4, :4], J[:4, 4:], J[4, :4], J[4, 4:11]
    block = scipy.linalg.expm(np.block([[A, B], [np.zeros((B.shape[1], 4 + B.shape[1]))]]) * period)
    return block[:4, :4], block[:4, 4:], C, D


def _signals(steps):
    rng = np.random.default_rng(7)
    scale = np.array([1e-3, 1e-2, 1.0, 1e-3, 1e-2, 1.0, 10.0])
    return rng.standard_normal((steps, 7)) * scale


@pytest.mark.slow
def test_export_python_and_c_run_the_zoh_discretisation(design_file, tmp_path):
    design = Design.load(design_file)
    period = design.table("export")["sample_period"]
    # zoh misses the continuous tracking (about 95x on Case 2, the CFO's l3 Ts/2 bias): written on request
    status, out = _cli("export", "--design", design_file, "-o", tmp_path / "py", "--language", "python",
                       "--method", "zoh", "--allow-inaccurate")
    assert status == 0, out
    status, out = _cli("export", "--design", design_file, "-o", tmp_path / "c", "--method", "zoh",
                       "--allow-inaccurate")
    assert status == 0, out
    Ad, Bd, C, D = _zoh(design, period)
    signals = _signals(200)
    z, expected = np.zeros(4), []
    for w in signals:
        u = C @ z + D @ w
        expected.append(u)
        z = Ad @ z + Bd @ np.append(w, u)
    expected = np.array(expected)
    spec = importlib.util.spec_from_file_location("cfo_lsf_exported", tmp_path / "py" / "cfo_lsf_controller.py")
    exported = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(exported)
    assert exported.SAMPLE_PERIOD == period
    instance = exported.CfoLsfController()
    python_u = np.array([instance.step(tuple(w[:3]), tuple(w[3:])) for w in signals])
    np.testing.assert_allclose(python_u, expected, rtol=1e-7, atol=1e-9 * np.max(np.abs(expected)))
    # the C: compiled with warnings as errors and run on the same signals, equal to the Python
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler `cc` on PATH")
    harness = tmp_path / "c" / "main.c"
    rows = ",\n".join("{" + ", ".join(repr(float(v)) for v in w) + "}" for w in signals)
    harness.write_text(f"""#include <stdio.h>
#include "cfo_lsf_controller.h"
static const double signals[{len(signals)}][7] = {{{rows}}};
int main(void) {{
    cfo_lsf_state s;
    int k;
    cfo_lsf_init(&s);
    for (k = 0; k < {len(signals)}; ++k) {{
        printf("%.17g\\n", cfo_lsf_step(&s, &signals[k][0], &signals[k][3]));
    }}
    return 0;
}}
""")
    binary = tmp_path / "c" / "run"
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-o", str(binary),
                    str(harness), str(tmp_path / "c" / "cfo_lsf_controller.c"), "-lm"], check=True,
                   capture_output=True, timeout=120)
    c_u = np.array([float(v) for v in subprocess.run([str(binary)], check=True, capture_output=True, text=True,
                                                     timeout=60).stdout.split()])
    np.testing.assert_allclose(c_u, python_u, rtol=1e-12, atol=1e-12 * np.max(np.abs(python_u)))


# ----------------------------------------------------------------------------- report

@pytest.mark.slow
def test_the_report_is_about_the_users_controller(design_file, tmp_path):
    out_dir = tmp_path / "report"
    status, out = _cli("report", "--design", design_file, "-o", out_dir, "--quiet", "--json")
    data = json.loads(out)
    assert status == 0 and data["exit_status"] == 0 and data["audit"] is False
    results = json.loads((out_dir / "results.json").read_text())
    sections = results["sections"]
    assert sections["gains"][NAME]["gains"] == pytest.approx(_expected_gains())
    assert NAME in sections["closed_loop"] and sections["closed_loop"][NAME]["stable"] is True
    assert NAME in sections["simulation"]["case2"]["controllers"]
    # the requirement is checked on the design's controller, with the closed loop's phase margin at its
    # worst over the operating envelope (or at rest, where that is lower)
    (check,) = sections["summary"]["requirements"]
    at_rest = sections["closed_loop"][NAME]["margins"]["phase_margin_deg"]
    envelope = sections["summary"]["limits"]["controllers"][NAME]["envelope_margins"]["phase_margin_deg"]
    assert envelope["at_rest"] == pytest.approx(at_rest, abs=0.05)          # the envelope's grid at rest
    assert check["measured"] == min(at_rest, envelope["worst"]) and check["passed"]
    assert sections["requirements"]["controller"] == NAME
    md = (out_dir / "report.md").read_text()
    assert "Design `lsf`: CFO-LSF on the actuator" in md
    assert "measured (CFO-LSF)" in md                                   # the requirements table
    assert "CFO-LSF (`cfo_lsf`)" in md                                  # the gains table
    rows = [line for line in md.splitlines() if line.startswith("| CFO-LSF |")]
    assert len(rows) >= 4                       # closed loop, sampling, tracking indices, estimation...
    assert (out_dir / "implementation" / "cfo_lsf_controller.c").exists()
    assert (out_dir / "implementation" / "cfo_lsf_controller.py").exists()
