"""Engine: accuracy against scipy and python-control, batch = single, options, validity, failures."""

import dataclasses
import json
import math
import shutil

import numpy as np
import pytest

from ehss_design.design import Design, loops, registry
from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters
from ehss_design.model.scenarios import Scenario, case
from ehss_design.simulation import engine, kernels
from ehss_design.simulation.engine import BatchRun, EngineOptions, SimulationDiverged, simulate_batch
from ehss_design.simulation.metrics import control_metrics, estimation_metrics, tracking_metrics
from ehss_design.simulation.reference import reference_solution

DESIGN = Design.paper()
PLANT = DESIGN.plant
CONTROLLERS = registry.names()


def gains(controller):
    return DESIGN.gains(controller)


def run(scenario, controller, plant=PLANT, **kwargs):
    return engine.run(scenario, controller, gains(controller), plant, **kwargs)


@pytest.fixture(scope="module", autouse=True)
def compiled():
    engine.warm_up()


def test_every_registered_controller_is_tested():
    assert set(CONTROLLERS) >= {"pid", "eso", "cfo", "ladrc"}


@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_case2_matches_tight_scipy_reference(controller):
    """10-s Case 2: position within 1e-9 m of LSODA at rtol 1e-10 (the pure-Python rhs of the same
    definition), for every registered controller."""
    result = run(case(2), controller)
    assert result.column("t")[-1] == pytest.approx(10.0)
    ref = reference_solution(case(2), controller, gains(controller), result.column("t"), PLANT, rtol=1e-10)
    assert np.max(np.abs(result.column("x1") - ref.y[0])) <= 1e-9
    if controller == "cfo":   # the others' first-step transients in P_L are of ~10 Pa at h = 1e-4 s
        assert np.max(np.abs(result.column("P_L") - ref.y[2])) <= 1e-3 * PlantParameters().P_s * 1e-3


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_python_control_input_output_response_agrees(controller):
    opts = EngineOptions(duration=0.25)
    result = run(case(2), controller, options=opts)
    t = result.column("t")
    loop, resp = loops.scenario_response(DESIGN, controller, case(2), t)
    out = dict(zip(loop.output_labels, np.asarray(resp.outputs)))
    # x1 is up to 0.04 m here; python-control's own error at rtol 1e-8 is ~1e-9 m
    assert np.max(np.abs(out["x1"] - result.column("x1"))) <= 1e-7
    u_scale = np.max(np.abs(result.column("u")))
    assert np.max(np.abs(out["u"][10:] - result.column("u")[10:])) <= 1e-3 * u_scale


def test_initial_state_and_true_lumped_disturbance():
    """P_L(0) = f_d(0)/A; stored f_u equals d(x3)/dt - R1 x2 - R2 u by finite differences."""
    opts = EngineOptions(duration=0.2, step=1e-5, output_period=1e-5)
    result = run(case(2), "eso", options=opts)
    plant = PlantParameters()
    assert result.column("P_L")[0] == pytest.approx(1000.0 / plant.A)
    assert result.column("x3")[0] == pytest.approx(0.0, abs=1e-9)
    coeff = jerk_coefficients(plant)
    t, x2, x3, u, fu = (result.column(k) for k in ("t", "x2", "x3", "u", "f_u"))
    jerk = np.gradient(x3, t)
    independent = jerk - coeff.R1 * x2 - coeff.R2 * u
    inner = slice(2000, -2)
    scale = np.max(np.abs(fu[inner]))
    assert np.median(np.abs(independent[inner] - fu[inner])) <= 1e-4 * scale


def test_batch_equals_single_runs():
    opts = EngineOptions(duration=0.5)
    plants = [PlantParameters(), PlantParameters(m=33.0), PlantParameters(B=3500.0), PlantParameters(m=27.0)]
    ctrls = ["cfo", "eso", "pid", "ladrc"]
    runs = [BatchRun(c, gains(c), p, PLANT) for c, p in zip(ctrls, plants)]
    batch = simulate_batch(case(2), runs, options=opts)
    assert not batch.failed.any() and len(batch) == 4 and batch.controllers == tuple(ctrls)
    for i, (p, c) in enumerate(zip(plants, ctrls)):
        single = run(case(2), c, p, nominal=PLANT, options=opts)
        t = single.column("t")
        m = tracking_metrics(t, single.column("x1") - single.reference[0])
        for key in ("mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error"):
            assert getattr(batch, key)[i] == pytest.approx(getattr(m, key), rel=1e-9), key
        cm = control_metrics(t, single.column("u"))
        assert batch.control_rms[i] == pytest.approx(cm.control_rms, rel=1e-9)
        assert batch.control_peak[i] == pytest.approx(cm.control_peak, rel=1e-12)
        if c != "pid":
            em = estimation_metrics(t, single.column("f_u"), single.column("f_hat"))
            assert batch.estimation_rms[i] == pytest.approx(em.rms_error, rel=1e-9)
            assert batch.estimation_max[i] == pytest.approx(em.max_abs_error, rel=1e-9)
        else:
            assert math.isnan(batch.estimation_rms[i])
    # one thread gives exactly what every core gives
    again = simulate_batch(case(2), runs, options=opts, threads=1)
    np.testing.assert_array_equal(again.mae, batch.mae)
    np.testing.assert_array_equal(again.control_peak, batch.control_peak)


def test_batch_noise_and_sampling_match_single_run():
    """Run 0 of a batch draws the same seeded noise as a single run; ZOH identical too."""
    opts = EngineOptions(duration=0.3, step=5e-5, sample_period=2e-4, noise_std=(1e-7, 1e-5, 1e-3), seed=11)
    batch = simulate_batch(case(1), [BatchRun("cfo", gains("cfo"), PLANT)] * 2, options=opts)
    single = run(case(1), "cfo", options=opts)
    m = tracking_metrics(single.column("t"), single.column("x1") - single.reference[0])
    assert batch.mae[0] == pytest.approx(m.mae, rel=1e-12)
    assert batch.mae[1] != batch.mae[0]   # run 1 has its own noise


def test_divergence_raises_single_and_flags_batch():
    opts = EngineOptions(duration=0.1)
    unstable = {"kp": 1e7, "ki": 1600.0, "kd": 0.0}
    with pytest.raises(SimulationDiverged) as info:
        engine.run(case(2), "pid", unstable, PLANT, options=opts)
    assert info.value.controller == "pid" and 0 < info.value.time < 0.1
    assert "pid" in str(info.value) and "t = " in str(info.value)
    batch = simulate_batch(case(2), [BatchRun("pid", unstable, PLANT), BatchRun("pid", gains("pid"), PLANT)],
                           options=opts)
    assert batch.failed.tolist() == [True, False]
    assert batch.failure_time[0] == pytest.approx(info.value.time) and math.isnan(batch.failure_time[1])


def test_saturation_and_pressure_limit_are_recorded():
    opts = EngineOptions(duration=1.0, u_max=2.0)
    result = run(case(2), "cfo", options=opts)
    v = result.validity()
    assert v["saturated"] and np.max(np.abs(result.column("u"))) <= 2.0
    assert np.max(np.abs(result.column("u_raw"))) > 2.0
    assert not run(case(2), "cfo", options=EngineOptions(duration=1.0)).validity()["saturated"]
    # 9100 N exceeds P_s A = 9047 N: the model leaves its valid range, which is recorded. Much heavier
    # loads make this invalid regime chaotic (the run may diverge, and rounding decides when).
    heavy = run(Scenario("heavy", "0.01*sin(pi*t)", "9100*sin(pi*t)"), "cfo", options=EngineOptions(duration=1.0))
    hv = heavy.validity()
    assert hv["pressure_limit_reached"] and hv["max_abs_P_L_over_P_s"] >= 1.0
    first = hv["pressure_limit_first_time_s"]
    ratio = np.abs(heavy.column("P_L")) / PlantParameters().P_s
    assert ratio[heavy.column("t") < first - 1e-4].max() < 1.0


def test_stroke_is_recorded():
    """Case 2's +-5 cm uses half of the 0.2 m stroke; a 4 cm stroke is exceeded."""
    ok = run(case(2), "cfo", options=EngineOptions(duration=1.0)).validity()
    assert not ok["stroke_exceeded"] and ok["max_abs_x_p_over_half_stroke"] == pytest.approx(0.5, rel=1e-3)
    short = PLANT.replace(stroke=0.04)
    v = engine.run(case(2), "cfo", gains("cfo"), short, options=EngineOptions(duration=1.0)).validity()
    assert v["stroke_exceeded"] and 0 < v["stroke_first_time_s"] < 0.5
    assert v["max_abs_x_p_over_half_stroke"] == pytest.approx(2.5, rel=1e-3)


def test_noise_is_seeded_and_gaussian():
    draws = np.array([kernels.normal(7, 0, i, 2) for i in range(40000)])
    assert abs(draws.mean()) < 0.03 and abs(draws.std() - 1) < 0.03
    opts = EngineOptions(duration=0.2, noise_std=(1e-6, 1e-4, 1e-2), seed=3)
    a = run(case(2), "cfo", options=opts)
    b = run(case(2), "cfo", options=opts)
    c = run(case(2), "cfo", options=EngineOptions(duration=0.2, noise_std=(1e-6, 1e-4, 1e-2), seed=4))
    clean = run(case(2), "cfo", options=EngineOptions(duration=0.2))
    np.testing.assert_array_equal(a.outputs, b.outputs)
    assert not np.array_equal(a.outputs, c.outputs) and not np.array_equal(a.outputs, clean.outputs)


def test_sampled_data_controller_holds_the_command():
    opts = EngineOptions(duration=0.5, step=2.5e-5, output_period=2.5e-5, sample_period=1e-4)
    result = run(case(2), "cfo", options=opts)
    u = result.column("u").reshape(-1)[: 4 * 5000].reshape(-1, 4)
    assert np.all(u == u[:, :1])   # constant within every sampling period
    fast = run(case(2), "cfo", options=EngineOptions(duration=0.5, step=1e-5, output_period=1e-4,
                                                     sample_period=1e-5))
    cont = run(case(2), "cfo", options=EngineOptions(duration=0.5, step=1e-5, output_period=1e-4))
    err_fast = np.max(np.abs(fast.column("x1") - cont.column("x1")))
    slow = run(case(2), "cfo", options=EngineOptions(duration=0.5, step=1e-5, output_period=1e-4,
                                                     sample_period=1e-4))
    assert err_fast < np.max(np.abs(slow.column("x1") - cont.column("x1")))   # ZOH -> continuous as Ts -> 0


@pytest.mark.parametrize("kwargs", [
    {"duration": -1}, {"step": 0}, {"step": 3e-5}, {"output_period": 1.5e-4},
    {"sample_period": 1.5e-4}, {"u_max": float("nan")}, {"noise_std": (1, 2)}, {"seed": -1},
    {"duration": 1e-5}, {"step": 2e-4}, {"discretization": "bilinear"}, {"duration": 1e3, "step": 1e-5},
])
def test_options_validation(kwargs):
    with pytest.raises(InputError):
        EngineOptions(**kwargs)


def test_bad_controller_and_gains():
    with pytest.raises(InputError):
        engine.run(case(2), "lqr", gains("cfo"), PLANT, options=EngineOptions(duration=0.01))
    with pytest.raises(InputError, match="gains"):
        engine.run(case(2), "cfo", gains("eso"), PLANT, options=EngineOptions(duration=0.01))
    with pytest.raises(InputError, match="missing"):
        engine.run(case(2), "pid", {"kp": 1.0}, PLANT, options=EngineOptions(duration=0.01))


def test_kernel_cache_name_hashes_the_plant_source_and_the_equations(tmp_path, monkeypatch):
    """A stale compiled kernel is never reused: the kernel's name hashes model/plant.py and the source of
    the controller's equations (and what they call)."""
    cfo = registry.get("cfo")
    before = kernels._digest(cfo, False)
    assert before in kernels._kernel_path(cfo, False).name
    changed = tmp_path / "plant.py"
    shutil.copy(plant_equations.__file__, changed)
    changed.write_text(changed.read_text() + "\n# changed\n")
    monkeypatch.setattr(plant_equations, "__file__", str(changed))
    assert kernels._digest(cfo, False) != before
    monkeypatch.undo()
    assert kernels._digest(cfo, False) == before

    def rates(z, y, r, u, g, m):      # the same equations with a different body
        dz = cfo.rates(z, y, r, u, g, m)
        return dz[0], dz[1], dz[2], dz[3] * 1.0

    other = dataclasses.replace(cfo, rates=rates)
    assert registry.source_digest(other) != registry.source_digest(cfo)
    assert kernels._digest(other, False) != before


class _Helper:
    """Stands in for the HelperQueue of kernels.compiling: it never compiles, so all is done here."""

    started = []

    def __init__(self, argv, env=None):
        self.argv, self.items, self.finished, self.aborted = argv, [], False, False
        _Helper.started.append(self)

    def put(self, key, payload):
        self.items.append(key)

    def finish(self, here):
        self.finished = True
        for key in reversed(self.items):
            here(key)
        return {}

    def abort(self):
        self.aborted = True


def test_compiling_queues_the_missing_kernels_and_stops_the_helper_on_error(monkeypatch):
    """Missing built-in kernels are queued for one helper at entry; after the body this process takes
    what the helper has not started; an error in the body stops the helper and compiles nothing."""
    compiled = []
    monkeypatch.setattr(kernels, "is_cached", lambda name, **kw: False)
    monkeypatch.setattr(kernels, "compile_kernel", lambda name, **kw: compiled.append(name))
    shared = []
    monkeypatch.setattr(kernels, "compile_shared", lambda: shared.append(len(_Helper.started)))
    monkeypatch.setattr(kernels, "HelperQueue", _Helper)
    monkeypatch.setattr(kernels.os, "cpu_count", lambda: 2)
    _Helper.started.clear()
    names = ["pid", "eso", "cfo", "ladrc"]
    with kernels.compiling(names):
        assert len(_Helper.started) == 1 and compiled == []
        assert shared == [1]                         # the shared functions, once the helper has started
    helper = _Helper.started[0]
    assert helper.items == names and helper.finished and not helper.aborted
    assert "_compile_named" in helper.argv[-1]
    assert compiled == names[::-1] + names          # taken from the back here, then all loaded
    compiled.clear()
    with pytest.raises(KeyboardInterrupt):
        with kernels.compiling(names):
            raise KeyboardInterrupt
    assert _Helper.started[1].aborted and compiled == []
    monkeypatch.setattr(kernels.os, "cpu_count", lambda: 1)
    with kernels.compiling(names):
        pass
    assert len(_Helper.started) == 2 and compiled == names + names


def test_the_compile_helper_writes_the_cache_this_process_loads(tmp_path, monkeypatch):
    """The real helper process compiles a kernel into a fresh cache; this process only loads it."""
    import time

    monkeypatch.setenv("EHSS_DESIGN_CACHE", str(tmp_path))
    kernels.forget()
    calls = []
    compile_here = kernels.compile_kernel
    monkeypatch.setattr(kernels, "compile_kernel",
                        lambda name, **kw: calls.append((name, kernels.is_cached(name))) or compile_here(name, **kw))
    monkeypatch.setattr(kernels.os, "cpu_count", lambda: 2)
    try:
        assert not kernels.is_cached("pid")
        with kernels.compiling(["pid"]):
            deadline = time.monotonic() + 30
            while kernels.is_cached("pid") is False and time.monotonic() < deadline:
                time.sleep(0.05)          # the helper has it; nothing is left for this process
        assert calls == [("pid", True)]   # only the final load, from the cache the helper wrote
    finally:
        kernels.forget()


_CALLED_HELPERS = r"""
import json, re
from ehss_design.simulation import kernels
kernels.compile_shared()
kernels.compile_kernel("cfo")
k = kernels.kernel("cfo")
asm = k.inspect_asm(k.signatures[0])
called = set(re.findall(r"movabsq\s+\$(_ZN\w+)", asm))
print(json.dumps({
    "calls": sorted(n for n in called if re.search(r"\d(stage|plant_stage|axpy_\d+|rk4_\d+|finite_\d+|check)B", n)),
    "shared_signatures": {f.py_func.__name__: len(f.signatures)
                          for f in (kernels.start, kernels.record, kernels.check, kernels.settle)}}))
"""


@pytest.mark.slow
def test_the_compiled_loop_calls_none_of_its_step_helpers(tmp_path):
    """LLVM inlined every RK stage, the tuple arithmetic and the per-step check into the loop.

    Checked in the machine code of a kernel compiled in a fresh cache (numba
    shows no code for a cached one). A stage left as a call cost 60% more run
    time when the stage grew past LLVM's inlining threshold. Also: the kernel
    called the shared functions with the types ``compile_shared`` compiled them
    for (one signature each), so it reused them instead of compiling its own.
    """
    import os
    import subprocess
    import sys

    env = dict(os.environ, EHSS_DESIGN_CACHE=str(tmp_path), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    done = subprocess.run([sys.executable, "-c", _CALLED_HELPERS], env=env, capture_output=True, text=True,
                          timeout=600, check=True)
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found["calls"] == []
    assert found["shared_signatures"] == {"start": 1, "record": 1, "check": 1, "settle": 1}
