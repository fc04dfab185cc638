"""Sensors (issue 21, item 5): the filters against closed forms, in the kernels, the scipy reference, the
linearised and the sampled loops; the controllers' declared measurements against their equations."""

import math

import control
import numpy as np
import pytest

from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.model import actuators
from ehss_design.model.scenarios import case, from_args
from ehss_design.model.schema import read_toml
from ehss_design.model.sensors import sensor_filter
from ehss_design.simulation import engine, reference
from tests.test_actuator_envelope import closed_loop_matrix, controller_blocks

SERVO = "examples/servo_actuator.toml"
W_A, W_F = 3000.0, 800.0


def _servo(sensors, controller="pid"):
    tables = read_toml(SERVO)
    tables["sensors"] = sensors
    tables["design"]["controller"] = controller
    return Design.from_dict(tables)


# ----------------------------------------------------------------------------- the filter's transfer functions

@pytest.mark.parametrize("anti_aliasing", [None, W_A])
def test_the_filter_is_the_stated_transfer_functions(anti_aliasing):
    """y = G m with G from the module docstring, written here from the formulas: x1 w_a/(s + w_a), x2 and x3
    s and s^2 times w_f^2/(s + w_f)^2 of the (anti-aliased) position, the pressures' x3 anti-aliased."""
    sensors = {"velocity": "filter", "acceleration": "filter", "derivative_filter_bandwidth": W_F,
               "anti_aliasing_bandwidth": anti_aliasing}
    f = sensor_filter(sensors)
    G = f.system()
    for w in (3.0, 300.0, 3000.0, 3e4):
        s = 1j * w
        aa = 1.0 if anti_aliasing is None else W_A / (s + W_A)
        H = W_F ** 2 / (s + W_F) ** 2
        expected = np.array([[aa, 0, 0], [s * H * aa, 0, 0], [s * s * H * aa, 0, 0]])
        np.testing.assert_allclose(G(s), expected, rtol=1e-10, atol=1e-12)
    measured = sensor_filter({"acceleration": "pressures", "anti_aliasing_bandwidth": W_A}).system()
    s = 1j * 500.0
    np.testing.assert_allclose(measured(s), np.eye(3) * W_A / (s + W_A), rtol=1e-12)
    assert sensor_filter({}).direct and sensor_filter({}).n_states == 0


def test_bad_sensor_settings_are_one_line_errors():
    with pytest.raises(InputError, match="sensors.derivative_filter_bandwidth.*missing"):
        _servo({"velocity": "filter"})
    with pytest.raises(InputError, match="sensors.derivative_filter_bandwidth.*applies only"):
        _servo({"derivative_filter_bandwidth": 100.0})
    with pytest.raises(InputError, match="sensors.anti_aliasing_bandwidth"):
        _servo({"anti_aliasing_bandwidth": -1.0})
    with pytest.raises(InputError, match="sensors.velocity.*needs an \\[actuator\\]"):
        Design.from_dict({"sensors": {"velocity": "filter", "derivative_filter_bandwidth": 100.0}})


# ----------------------------------------------------------------------------- declarations

def test_each_controller_reads_what_it_declares():
    """A measurement a controller does not declare is NaN here: its command, estimate and rates stay finite (and
    each declared one, made NaN, does reach them), for every registered controller."""
    d = Design.paper()
    r = registry.Reference(0.01, 0.02, 0.03, 0.04)
    for c in registry.controllers():
        g, m = d.gains(c).as_tuple(c), d.nominal_model
        z = tuple(0.1 * (i + 1) for i in range(len(c.states)))
        for k, name in enumerate(registry.MEASUREMENTS):
            values = [1e-3, 2e-3, 3e-3]
            values[k] = math.nan
            y = registry.Measurement(*values)
            u, f_hat = c.output(z, y, r, g, m)
            finite = all(math.isfinite(v) for v in (u, f_hat, *c.rates(z, y, r, 0.5, g, m)))
            assert finite == (name not in c.measurements), (c.name, name)
    assert registry.get("pid").measurements == ("x1", "x2") and registry.get("ladrc").measurements == ("x1",)


def test_a_controller_needing_a_signal_the_sensors_do_not_give_is_refused():
    d = _servo({"velocity": "none", "acceleration": "none"}, controller="ladrc")     # LADRC reads x1 only
    assert d.actuator.sensor_filter.sources == {"x1": "measured", "x2": "none", "x3": "none"}
    with pytest.raises(InputError, match=r"sensors\.velocity.*PID reads x2"):
        engine.run(case(2), "pid", d.gains("pid"), d.plant, actuator=d.actuator)
    with pytest.raises(InputError, match=r"servo.*sensors\.acceleration.*CFO-BSMC reads x3"):
        tables = read_toml(SERVO)
        tables["sensors"] = {"acceleration": "none"}
        tables["design"]["controller"] = "cfo"
        Design.from_dict(tables, source="servo.toml")


# ----------------------------------------------------------------------------- the filters in the kernel: closed forms

def _probe_output(z, y, r, g, m):
    """No command; the 'estimate' is the measurement the gains select (recorded by the engine as f_hat)."""
    return 0.0, g.a1 * y.x1 + g.a2 * y.x2 + g.a3 * y.x3


def _probe_rates(z, y, r, u, g, m):
    return (0.0,)


def _ramp_derivatives(x, u, f_d, delta, p):
    """x_p = v0 t + A sin(w t) when started at (0, v0 + A w): a ramp or a sine, by the parameters."""
    return x[1], -p.w * p.w * x[0]


def _ramp_outputs(x, f_d, p):
    return x[0], x[1], -p.w * p.w * x[0], 0.0, -p.w * p.w * x[0]


def _ramp_rate(x, dx, f_d, df_d, p):
    return -p.w * p.w * x[1]


def _ramp_initial(f_d, p):
    return 0.0, p.v0


@pytest.fixture
def probe():
    from ehss_design.model.schema import Key, Table

    model = actuators.register(actuators.PlantModel(
        name="sensor_probe", label="a known motion", description="x_p a ramp (w = 0) or a sine",
        states=(actuators.State("x_p", "m", "position"), actuators.State("v", "m/s", "velocity")),
        parameters=(actuators.Parameter("v0", "m/s", "initial velocity", -10.0, 10.0),
                    actuators.Parameter("w", "rad/s", "oscillation frequency", 0.0, 1e4)),
        derivatives=_ramp_derivatives, outputs=_ramp_outputs, acceleration_rate=_ramp_rate,
        initial_state=_ramp_initial), replace=True)
    table = Table("probe", "the probe's selector", (Key("channel", "integer", "1, 2 or 3", "", 2, 1, 3, True),))
    controller = registry.register(registry.Controller(
        name="sensor_probe", label="probe", description="reads one measurement", states=("z0",),
        gain_names=("a1", "a2", "a3"), output=_probe_output, rates=_probe_rates,
        design_gains=lambda d: ({f"a{i}": float(i == d.table("probe")["channel"]) for i in (1, 2, 3)}, {}),
        tables=(table,)), replace=True)
    yield model, controller
    registry.unregister("sensor_probe")
    actuators.unregister("sensor_probe")


def _probe_run(sensors, channel, v0, w, duration=0.05):
    d = Design.from_dict({"design": {"name": "probe"}, "plant": {"stroke": 1.0},
                          "actuator": {"model": "sensor_probe", "parameters": {"v0": v0, "w": w}},
                          "sensors": sensors, "probe": {"channel": channel}})
    options = engine.EngineOptions(duration=duration, step=2e-6, output_period=1e-5)
    scenario = from_args(x_d="0", f_d="0", base=case(1))
    run = engine.run(scenario, "sensor_probe", d.gains("sensor_probe"), d.plant, options=options, actuator=d.actuator)
    return run.column("t"), run.column("f_hat")


def test_the_differentiator_in_the_kernel_is_its_closed_form_ramp_response(probe):
    """x_p = v0 t, filter at rest at t = 0: v_f = v0 (1 - (1 + w t) e^{-w t}) and dv_f/dt = v0 w^2 t e^{-w t}
    (the inverse Laplace transforms of v0 w^2 / (s (s + w)^2) and v0 w^2 / (s + w)^2)."""
    sensors = {"velocity": "filter", "acceleration": "filter", "derivative_filter_bandwidth": W_F}
    v0 = 0.2
    t, v = _probe_run(sensors, 2, v0, 0.0)
    np.testing.assert_allclose(v, v0 * (1 - (1 + W_F * t) * np.exp(-W_F * t)), rtol=0, atol=1e-10 * v0)
    t, a = _probe_run(sensors, 3, v0, 0.0)
    np.testing.assert_allclose(a, v0 * W_F ** 2 * t * np.exp(-W_F * t), rtol=0, atol=1e-8 * v0 * W_F)


def test_the_anti_aliasing_filter_in_the_kernel_is_its_closed_form_sine_response(probe):
    """x_p = X sin(w t) (started at rest of the filter, y1(0) = 0): y1 = X w_a/(w_a^2 + w^2) (w_a sin w t - w cos w t
    + w e^{-w_a t}), the response of w_a/(s + w_a) to the sine, written out here."""
    w, X = 400.0, 0.01
    t, y = _probe_run({"anti_aliasing_bandwidth": W_A}, 1, X * w, w)   # v0 = X w: x_p = X sin(w t)
    # the probe's model runs x_p'' = -w^2 x_p from (0, X w): x_p = X sin(w t) (to RK4's (w h)^4)
    expected = X * W_A / (W_A ** 2 + w ** 2) * (W_A * np.sin(w * t) - w * np.cos(w * t) + w * np.exp(-W_A * t))
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-9 * X)


# ----------------------------------------------------------------------------- kernel vs scipy reference, filters on

@pytest.mark.parametrize("controller, sensors", [
    ("pid", {"velocity": "filter", "derivative_filter_bandwidth": 2000.0, "anti_aliasing_bandwidth": 5000.0}),
    ("eso", {"velocity": "filter", "acceleration": "filter", "derivative_filter_bandwidth": 2000.0,
             "anti_aliasing_bandwidth": 5000.0}),
])
def test_the_kernel_agrees_with_the_scipy_reference_with_the_filters_on(controller, sensors):
    """Both integrate the filter states with the plant's (the reference with numpy's matrices, the kernel with the
    generated expressions): <= 1e-9 m on the servo actuator, and the filters do change the motion."""
    d = _servo(sensors)
    scenario = from_args(x_d="0.01*sin(pi*t)", f_d="100*sin(pi*t)", base=case(2))
    options = engine.EngineOptions(duration=0.5, step=2e-5)
    run = engine.run(scenario, controller, d.gains(controller), d.plant, options=options, actuator=d.actuator)
    times = np.arange(run.outputs.shape[0]) * options.output_period
    tight = reference.reference_solution(scenario, controller, d.gains(controller), times, d.plant,
                                         actuator=d.actuator)
    assert np.max(np.abs(run.column("x1") - tight.y[0])) <= 1e-9
    exact = _servo({})
    plain = engine.run(scenario, controller, exact.gains(controller), exact.plant, options=options,
                       actuator=exact.actuator)
    assert np.max(np.abs(plain.column("x1") - run.column("x1"))) > 1e-7


def test_the_sampled_kernel_reads_the_filtered_signals():
    """The sampled kernel integrates the filter between samples: against the continuous kernel at a short period
    (the sampled controller converges to the continuous one), and 10 times farther from the sampled run
    without the filters (1e-7 m against 4e-6 m)."""
    sensors = {"velocity": "filter", "derivative_filter_bandwidth": 2000.0, "anti_aliasing_bandwidth": 5000.0}
    d, exact = _servo(sensors), _servo({})
    scenario = from_args(x_d="0.01*sin(pi*t)", f_d="100*sin(pi*t)", base=case(2))
    base = engine.EngineOptions(duration=0.5, step=1e-5, output_period=1e-4)
    sampled = base.replace(sample_period=2e-5, discretization="tustin")
    g = d.gains("pid")
    continuous = engine.run(scenario, "pid", g, d.plant, options=base, actuator=d.actuator).column("x1")
    filtered = engine.run(scenario, "pid", g, d.plant, options=sampled, actuator=d.actuator).column("x1")
    plain = engine.run(scenario, "pid", g, d.plant, options=sampled, actuator=exact.actuator).column("x1")
    assert np.max(np.abs(filtered - continuous)) < 0.1 * np.max(np.abs(continuous - plain))


# ----------------------------------------------------------------------------- the linearised and sampled loops

def _by_hand_loop(exact_design, controller, anti_aliasing):
    """L = -K(s) F(s) P(s) built here: the plant linearised without sensor dynamics, F = diag(w_a/(s + w_a)),
    K from the controller's linear part (its own u fed back), in series by python-control."""
    from ehss_design.analysis.closed_loop import linearized_plant

    P = linearized_plant(exact_design, controller)
    P = control.ss(P.A, P.B[:, :1], P.C[:3], P.D[:3, :1])
    F = control.ss(-anti_aliasing * np.eye(3), anti_aliasing * np.eye(3), np.eye(3), np.zeros((3, 3)))
    c = registry.get(controller)
    lin = registry.linear_part(c.name, exact_design.gains(c), exact_design.nominal_model)
    By, Bu, Cu, Dy = lin.B[:, :3], lin.B[:, -1:], lin.C[:1], lin.D[:1, :3]
    K = control.ss(lin.A + Bu @ Cu, By + Bu @ Dy, Cu, Dy)
    return -control.series(P, F, K)


@pytest.mark.parametrize("controller", ["pid", "eso"])
def test_the_linearised_loop_has_the_anti_aliasing_filter_in_series(controller):
    from ehss_design.analysis.closed_loop import linearized_loop

    filtered, exact = _servo({"anti_aliasing_bandwidth": W_A}), _servo({})
    L = linearized_loop(filtered, controller)
    by_hand = _by_hand_loop(exact, controller, W_A)
    for w in (1.0, 30.0, 300.0, 3000.0):
        np.testing.assert_allclose(complex(L(1j * w)), complex(by_hand(1j * w)), rtol=1e-6)
    plain = linearized_loop(exact, controller)
    assert abs(complex(plain(3000j)) - complex(L(3000j))) > 0.1 * abs(complex(L(3000j)))


def test_the_sampled_loop_has_the_anti_aliasing_filter_in_series():
    """The sampled loop of the analysis (plant and sensors under one zero-order hold) against the same SampledLoop
    built here on the by-hand series connection F P."""
    from ehss_design.analysis import closed_loop, sampled
    from ehss_design.analysis.linearize import controllable_part

    filtered, exact = _servo({"anti_aliasing_bandwidth": W_A}), _servo({})
    op = closed_loop._linearised(filtered, registry.get("pid"), 0.0)[0]
    analysed = sampled.sampled_loop(filtered, "pid", op)
    P = closed_loop.linearized_plant(exact, "pid", load=0.0)
    P = control.ss(P.A, P.B[:, :1], P.C[:3], P.D[:3, :1])
    F = control.ss(-W_A * np.eye(3), W_A * np.eye(3), np.eye(3), np.zeros((3, 3)))
    by_hand = sampled.SampledLoop(controllable_part(control.series(P, F)), registry.get("pid"),
                                  exact.gains("pid"), exact.nominal_model, "zoh")
    Ts = 2.5e-4
    for w in (10.0, 300.0, 3000.0):
        z = np.exp(1j * w * Ts)
        np.testing.assert_allclose(complex(analysed.loop(Ts)(z)), complex(by_hand.loop(Ts)(z)), rtol=1e-6)
    assert analysed.radius(Ts) == pytest.approx(by_hand.radius(Ts), rel=1e-9)


def test_every_envelope_loop_has_the_anti_aliasing_filter_in_series():
    """The envelope's plant at each point is the model's linearisation with w_a/(s + w_a) on each measured channel,
    composed here by hand: same closed-loop spectral abscissa at every point."""
    from ehss_design.analysis import envelope as envelope_

    tables = {"actuator": {"model": "two_chamber"}, "plant": {"stroke": 0.2},
              "valve": {"dynamics": "first_order", "time_constant": 2e-3},
              "cylinder": {"type": "single_rod", "area_ratio": 0.6, "dead_volume_1": 2e-5, "dead_volume_2": 3e-5},
              "sensors": {"acceleration": "pressures", "anti_aliasing_bandwidth": 2000.0},
              "scenario": {"slow": {"x_d": "0.02*sin(t)", "f_d": "0", "duration": 2.0}}}
    d = Design.from_dict(tables)
    env = envelope_.operating_envelope(d, samples=5)
    assert env.A.shape[1] == 5 + 3
    blocks = controller_blocks(d, "pid")
    abscissa = envelope_.EnvelopeLoops(d, "pid", env).spectral_abscissa()
    for i, point in enumerate(env.points):
        lin = actuators.linearize(d.actuator, np.array(list(point["state"].values())), point["u"], point["f_d"])
        A, b = np.asarray(lin.A, float), np.asarray(lin.B, float)[:, :1]
        C = np.asarray(lin.C, float)[[0, 1, 4]]
        Ap = np.block([[A, np.zeros((5, 3))], [2000.0 * C, -2000.0 * np.eye(3)]])   # the plant, then the filter
        bp, Cp = np.vstack([b, np.zeros((3, 1))]), np.hstack([np.zeros((3, 5)), np.eye(3)])
        direct = np.linalg.eigvals(closed_loop_matrix(Ap, bp, Cp, blocks)).real.max()
        assert abscissa[i] == pytest.approx(direct, rel=1e-6, abs=1e-6 * max(1.0, abs(direct)))


def test_the_report_says_where_each_controller_reads_each_signal():
    from ehss_design.presentation.report.design_report import _source_rows

    d = _servo({"velocity": "filter", "derivative_filter_bandwidth": W_F, "acceleration": "pressures"})
    rows, data = _source_rows(d)
    assert data["pid"]["x2"].startswith("filter: s w_f^2/(s + w_f)^2") and data["pid"]["x3"] == "not read"
    assert data["ladrc"] == {"x1": "measured", "x2": "not read", "x3": "not read"}
    assert data["cfo"]["x3"].startswith("pressures")
    assert len(rows) == len(registry.names())


def test_the_noise_gain_sees_the_anti_aliasing_filter():
    """Position noise enters before the filter (as in the simulations): n1 -> u is -K1 F11 / (1 + L_F), i.e. the
    unfiltered loop's path -K1 / (1 + L_0) times (1 + L_0) w_a / (s + w_a) / (1 + L_F), derived here."""
    from ehss_design.analysis import closed_loop
    from ehss_design.analysis.linearize import linearize_scaled
    from ehss_design.design import loops

    filtered, exact = _servo({"anti_aliasing_bandwidth": W_A}), _servo({})
    c = registry.get("pid")

    def path(design):
        noisy = loops.closed_loop(design, c, measurement_noise=True)
        op, scale, _, _ = closed_loop._linearised(design, c, 0.0)
        lin = linearize_scaled(noisy, op.xeq, np.concatenate([op.ueq, np.zeros(3)]), scale=scale)
        i, j = list(noisy.output_labels).index("u"), list(noisy.input_labels).index("n1")
        return control.ss(lin.A, lin.B[:, j:j + 1], lin.C[i:i + 1], lin.D[i:i + 1, j:j + 1])

    with_filter, without = path(filtered), path(exact)
    L_f = closed_loop.linearized_loop(filtered, c)
    L_0 = closed_loop.linearized_loop(exact, c)
    for freq in (10.0, 1000.0, 10000.0):
        s = 1j * freq
        expected = complex(without(s)) * (1 + complex(L_0(s))) * (W_A / (s + W_A)) / (1 + complex(L_f(s)))
        assert complex(with_filter(s)) == pytest.approx(expected, rel=1e-5)
    assert abs(complex(with_filter(1e4j))) < 0.5 * abs(complex(without(1e4j)))   # attenuated above w_a


@pytest.mark.slow
def test_a_report_leaves_out_the_controllers_whose_signals_are_not_measured(tmp_path):
    """The servo actuator with a position sensor only, LADRC (which reads x1) as the design's controller: the
    report analyses and simulates the controllers the sensors serve, and names each one left out with the signal
    it reads that is missing -- from the registry's declarations, checked here one by one."""
    import json

    from ehss_design.cli import main
    from ehss_design.model.schema import write_toml

    tables = read_toml(SERVO)
    tables["sensors"] = {"velocity": "none", "acceleration": "none"}
    tables["design"]["controller"] = "ladrc"
    path = tmp_path / "position_only.toml"
    write_toml(path, tables)
    status = main(["report", "--design", str(path), "-o", str(tmp_path / "r"), "--quiet", "--allow-unstable"])
    assert status in (0, 1)                                 # a verdict, not a refusal (2) of the design
    sections = json.loads((tmp_path / "r" / "results.json").read_text(encoding="utf-8"))["sections"]
    served = {c.name for c in registry.controllers() if set(c.measurements) <= {"x1"}}
    assert served == {"ladrc"}
    assert set(sections["closed_loop"]) - {"options"} == served
    left = sections["summary"]["left_out"]
    assert set(left) == set(registry.names()) - served
    for name, why in left.items():
        for y, key in (("x2", "velocity"), ("x3", "acceleration")):
            assert (y in registry.get(name).measurements) == (f'{y} ([sensors] {key} = "none")' in why)
    assert "Left out, their signals not measured" in (tmp_path / "r" / "report.md").read_text(encoding="utf-8")
