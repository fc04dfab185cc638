"""Engine: accuracy against scipy and python-control, batch = single, options, validity, failures."""

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from ehss_design.simulation import engine
from ehss_design.simulation.engine import EngineOptions, SimulationDiverged, reference_solution, simulate_batch
from ehss_design.errors import InputError
from ehss_design.simulation.metrics import control_metrics, estimation_metrics, tracking_metrics
from ehss_design.model.parameters import PIDGains, PlantParameters
from ehss_design.model.plant import jerk_coefficients
from ehss_design.model.scenarios import Scenario, case


@pytest.fixture(scope="module", autouse=True)
def compiled():
    engine.warm_up()


def test_case2_cfo_matches_tight_scipy_reference():
    """10-s Case 2 CFO-BSMC: position within 1e-9 m of LSODA at rtol 1e-10 (independent python rhs)."""
    run = engine.run(case(2), "cfo")
    ref = reference_solution(case(2), "cfo", run.column("t"), rtol=1e-10)
    assert np.max(np.abs(run.column("x1") - ref.y[0])) <= 1e-9
    assert np.max(np.abs(run.column("P_L") - ref.y[2])) <= 1e-3 * PlantParameters().P_s * 1e-3


@pytest.mark.parametrize("controller", ["eso", "pid"])
def test_other_controllers_match_reference_short_horizon(controller):
    opts = EngineOptions(duration=2.0)
    run = engine.run(case(2), controller, options=opts)
    ref = reference_solution(case(2), controller, run.column("t"), method="LSODA")
    assert np.max(np.abs(run.column("x1") - ref.y[0])) <= 1e-9


@pytest.mark.parametrize("controller", ["cfo", "eso", "pid"])
def test_python_control_input_output_response_agrees(controller):
    from ehss_design.design import iosys
    opts = EngineOptions(duration=0.25)
    run = engine.run(case(2), controller, options=opts)
    t = run.column("t")
    loop, resp = iosys.scenario_response(case(2), controller, t)
    out = dict(zip(loop.output_labels, np.asarray(resp.outputs)))
    # x1 is up to 0.04 m here; python-control's own error at rtol 1e-8 is ~1e-9 m
    assert np.max(np.abs(out["x1"] - run.column("x1"))) <= 1e-7
    u_scale = np.max(np.abs(run.column("u")))
    assert np.max(np.abs(out["u"][10:] - run.column("u")[10:])) <= 1e-3 * u_scale


def test_initial_state_and_true_lumped_disturbance():
    """P_L(0) = f_d(0)/A; stored f_u equals d(x3)/dt - R1 x2 - R2 u by finite differences."""
    opts = EngineOptions(duration=0.2, step=1e-5, output_period=1e-5)
    run = engine.run(case(2), "eso", options=opts)
    plant = PlantParameters()
    assert run.column("P_L")[0] == pytest.approx(1000.0 / plant.A)
    assert run.column("x3")[0] == pytest.approx(0.0, abs=1e-9)
    coeff = jerk_coefficients(plant)
    t, x2, x3, u, fu = (run.column(k) for k in ("t", "x2", "x3", "u", "f_u"))
    jerk = np.gradient(x3, t)
    independent = jerk - coeff.R1 * x2 - coeff.R2 * u
    inner = slice(2000, -2)
    scale = np.max(np.abs(fu[inner]))
    assert np.median(np.abs(independent[inner] - fu[inner])) <= 1e-4 * scale


def test_batch_equals_single_runs():
    opts = EngineOptions(duration=0.5)
    plants = [PlantParameters(), PlantParameters(m=33.0), PlantParameters(B=3500.0)]
    ctrls = ["cfo", "eso", "pid"]
    batch = simulate_batch(case(2), ctrls, plants, nominal=PlantParameters(), options=opts)
    assert not batch.failed.any() and len(batch) == 3
    for i, (p, c) in enumerate(zip(plants, ctrls)):
        run = engine.run(case(2), c, p, nominal=PlantParameters(), options=opts)
        t = run.column("t")
        m = tracking_metrics(t, run.column("x1") - run.reference[0])
        for key in ("mae", "rmse_eq47", "rmse", "itae_eq48", "itae", "max_abs_error"):
            assert getattr(batch, key)[i] == pytest.approx(getattr(m, key), rel=1e-9), key
        cm = control_metrics(t, run.column("u"))
        assert batch.u_rms[i] == pytest.approx(cm.rms_u, rel=1e-9)
        assert batch.u_max_abs[i] == pytest.approx(cm.max_abs_u, rel=1e-12)
        if c != "pid":
            em = estimation_metrics(t, run.column("f_u"), run.column("f_hat"))
            assert batch.estimation_rms[i] == pytest.approx(em.rms_error, rel=1e-9)
            assert batch.estimation_max[i] == pytest.approx(em.max_abs_error, rel=1e-9)
        else:
            assert math.isnan(batch.estimation_rms[i])
    # a dict of arrays is the same as the list of plants
    again = simulate_batch(case(2), ctrls, {"m": [30.0, 33.0, 30.0], "B": [4000.0, 4000.0, 3500.0]},
                           nominal=PlantParameters(), options=opts)
    np.testing.assert_array_equal(again.mae, batch.mae)


def test_batch_noise_and_sampling_match_single_run():
    """Run 0 of a batch draws the same seeded noise as a single run; ZOH identical too."""
    opts = EngineOptions(duration=0.3, step=5e-5, sample_period=2e-4, noise_std=(1e-7, 1e-5, 1e-3), seed=11)
    batch = simulate_batch(case(1), "cfo", [PlantParameters()] * 2, options=opts)
    run = engine.run(case(1), "cfo", options=opts)
    m = tracking_metrics(run.column("t"), run.column("x1") - run.reference[0])
    assert batch.mae[0] == pytest.approx(m.mae, rel=1e-12)
    assert batch.mae[1] != batch.mae[0]   # run 1 has its own noise


def test_divergence_raises_single_and_flags_batch():
    opts = EngineOptions(duration=0.1)
    with pytest.raises(SimulationDiverged) as info:
        engine.run(case(2), "pid", pid=PIDGains(kp=1e7), options=opts)
    assert info.value.controller == "pid" and 0 < info.value.time < 0.1
    assert "pid" in str(info.value) and "t = " in str(info.value)
    batch = simulate_batch(case(2), "pid", [PlantParameters()] * 2, pid=[PIDGains(kp=1e7), PIDGains()],
                           options=opts)
    assert batch.failed.tolist() == [True, False]
    assert batch.failure_time[0] == pytest.approx(info.value.time) and math.isnan(batch.failure_time[1])


def test_saturation_and_pressure_limit_are_recorded():
    opts = EngineOptions(duration=1.0, u_max=2.0)
    run = engine.run(case(2), "cfo", options=opts)
    v = run.validity()
    assert v["saturated"] and np.max(np.abs(run.column("u"))) <= 2.0
    assert np.max(np.abs(run.column("u_raw"))) > 2.0
    assert not engine.run(case(2), "cfo", options=EngineOptions(duration=1.0)).validity()["saturated"]
    heavy = engine.run(Scenario("heavy", "0.01*sin(pi*t)", "9500*sin(pi*t)"), "cfo",
                       options=EngineOptions(duration=1.0))
    hv = heavy.validity()
    assert hv["pressure_limit_reached"] and hv["max_abs_P_L_over_P_s"] >= 1.0
    first = hv["pressure_limit_first_time_s"]
    ratio = np.abs(heavy.column("P_L")) / PlantParameters().P_s
    assert ratio[heavy.column("t") < first - 1e-4].max() < 1.0


def test_noise_is_seeded_and_gaussian():
    draws = np.array([engine._normal(7, 0, i, 2) for i in range(40000)])
    assert abs(draws.mean()) < 0.03 and abs(draws.std() - 1) < 0.03
    opts = EngineOptions(duration=0.2, noise_std=(1e-6, 1e-4, 1e-2), seed=3)
    a = engine.run(case(2), "cfo", options=opts)
    b = engine.run(case(2), "cfo", options=opts)
    c = engine.run(case(2), "cfo", options=EngineOptions(duration=0.2, noise_std=(1e-6, 1e-4, 1e-2), seed=4))
    clean = engine.run(case(2), "cfo", options=EngineOptions(duration=0.2))
    np.testing.assert_array_equal(a.outputs, b.outputs)
    assert not np.array_equal(a.outputs, c.outputs) and not np.array_equal(a.outputs, clean.outputs)


def test_sampled_data_controller_holds_the_command():
    opts = EngineOptions(duration=0.5, step=2.5e-5, output_period=2.5e-5, sample_period=1e-4)
    run = engine.run(case(2), "cfo", options=opts)
    u = run.column("u").reshape(-1)[: 4 * 5000].reshape(-1, 4)
    assert np.all(u == u[:, :1])   # constant within every sampling period
    fast = engine.run(case(2), "cfo", options=EngineOptions(duration=0.5, step=1e-5, output_period=1e-4,
                                                            sample_period=1e-5))
    cont = engine.run(case(2), "cfo", options=EngineOptions(duration=0.5, step=1e-5, output_period=1e-4))
    err_fast = np.max(np.abs(fast.column("x1") - cont.column("x1")))
    slow = engine.run(case(2), "cfo", options=EngineOptions(duration=0.5, step=1e-5, output_period=1e-4,
                                                            sample_period=1e-4))
    assert err_fast < np.max(np.abs(slow.column("x1") - cont.column("x1")))   # ZOH -> continuous as Ts -> 0


@pytest.mark.parametrize("kwargs", [
    {"duration": -1}, {"step": 0}, {"step": 3e-5}, {"output_period": 1.5e-4},
    {"sample_period": 1.5e-4}, {"u_max": float("nan")}, {"noise_std": (1, 2)}, {"seed": -1},
    {"duration": 1e-5}, {"step": 2e-4},
])
def test_options_validation(kwargs):
    with pytest.raises(InputError):
        EngineOptions(**kwargs)


def test_bad_controller_and_gains():
    with pytest.raises(InputError):
        engine.run(case(2), "lqr", options=EngineOptions(duration=0.01))
    from ehss_design.design.observers import eso_gains
    with pytest.raises(InputError):
        engine.run(case(2), "cfo", observer_gains=eso_gains(450), options=EngineOptions(duration=0.01))


def test_cache_guard_hash_is_the_dynamics_source():
    source = (Path(engine.__file__).parent.parent / "model" / "dynamics.py").read_bytes()
    assert engine.DYNAMICS_HASH == hashlib.sha256(source).hexdigest()[:16]
