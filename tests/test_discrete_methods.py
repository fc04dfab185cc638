"""What each discretisation assumes between samples, checked independently, and whether it keeps the design.

* ``foh``: exact for measurements and reference linear between samples with the
  command held -- against scipy's ``solve_ivp`` of the continuous controller
  (rtol 1e-12) over one period;
* ``tustin``: its transfer from the sampled signals to the output is the
  continuous one at ``s = (2/Ts)(z - 1)/(z + 1)`` (the bilinear transform,
  evaluated here in closed form);
* ``zoh`` and ``euler``: exact for held inputs, and ``z + Ts dz``;
* the predictor-corrector bookkeeping: ``step`` from the stored state equals
  the linear form ``C xi + D v`` and ``Ad xi + Bd w``;
* Case 2 at ``Ts = 1e-4`` s: every controller sampled by the default method
  tracks within 2x of its continuous run, and the default is the method that
  tracks best; every method offered either tracks within 2x or is refused at
  that period, with the reason: by the stability check when the loop is
  unstable, else by the tracking check (``export`` exits 2 naming the
  method, ``export_controller`` raises an InputError, nothing is written).
"""

import math

import numpy as np
import pytest
import scipy.integrate

from ehss_design.design import Design, registry
from ehss_design.design.discrete import DEFAULT_METHOD, METHODS, discretize
from ehss_design.simulation.sampled_tracking import sampled_tracking

TS = 1e-4
BUILT_IN = ("pid", "eso", "cfo", "ladrc")


@pytest.fixture(scope="module")
def design():
    return Design.paper()


def _linear(design, name):
    return registry.linear_part(name, design.gains(name).values, design.nominal_model)


def _dc(design, name, method, period=TS):
    return discretize(design, name, period, method)


def _continuous_step(lin, z0, v0, v1, u, period):
    """z(Ts) of dz = A z + B [v(t), u], v linear from v0 to v1, u held: solve_ivp at rtol 1e-12."""
    def rhs(t, z):
        v = v0 + (v1 - v0) * t / period
        return lin.A @ z + lin.B @ np.concatenate([v, [u]])
    sol = scipy.integrate.solve_ivp(rhs, (0.0, period), z0, method="DOP853", rtol=1e-12, atol=1e-14 * (1 + abs(z0).max()))
    return sol.y[:, -1]


@pytest.mark.parametrize("name", ["cfo", "ladrc", "pid"])
def test_foh_is_exact_for_linearly_moving_measurements(design, name):
    lin = _linear(design, name)
    dc = _dc(design, name, "foh", 2e-4)
    rng = np.random.default_rng(3)
    n = lin.A.shape[0]
    scale = np.array([1e-3, 1e-2, 1.0, 1e-3, 1e-2, 1.0, 10.0])
    for _ in range(3):
        z0 = rng.normal(size=n) * 1e-3
        v0, v1 = rng.normal(size=7) * scale, rng.normal(size=7) * scale
        u = float(rng.normal())
        expected = _continuous_step(lin, z0, v0, v1, u, 2e-4)
        # stored state at k: xi_k = z_k - K v_k; the update gives xi_{k+1}; the state at k+1 is xi_{k+1} + K v_{k+1}
        xi0 = z0 - dc.correction @ v0
        xi1 = dc.Ad @ xi0 + dc.Bd @ np.concatenate([v0, [u]])
        got = xi1 + dc.correction @ v1
        np.testing.assert_allclose(got, expected, rtol=1e-8, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("name", ["cfo", "eso", "ladrc"])
def test_tustin_is_the_bilinear_transform_from_the_sampled_signals(design, name):
    lin = _linear(design, name)
    dc = _dc(design, name, "tustin")
    n = lin.A.shape[0]
    for w in (10.0, 300.0, 3000.0):
        zed = np.exp(1j * w * TS)
        s = 2.0 / TS * (zed - 1) / (zed + 1)
        # continuous: output = C (sI - A)^-1 B_v v + D v   (u = 0)
        continuous = lin.C @ np.linalg.solve(s * np.eye(n) - lin.A, lin.B[:, :7]) + lin.D
        # discrete, stored-state form: C (zI - Ad)^-1 Bd_v + D
        discrete = dc.C @ np.linalg.solve(zed * np.eye(n) - dc.Ad, dc.Bd[:, :7]) + dc.D
        np.testing.assert_allclose(discrete, continuous, rtol=1e-7, atol=1e-9 * np.abs(continuous).max())


@pytest.mark.parametrize("name", ["cfo", "pid"])
def test_zoh_and_euler_are_what_they_say(design, name):
    import scipy.linalg

    lin = _linear(design, name)
    n = lin.A.shape[0]
    euler = _dc(design, name, "euler")
    np.testing.assert_allclose(euler.Ad, np.eye(n) + lin.A * TS, rtol=0, atol=1e-15)
    np.testing.assert_allclose(euler.Bd, lin.B * TS, rtol=1e-15)
    zoh = _dc(design, name, "zoh")
    np.testing.assert_allclose(zoh.Ad, scipy.linalg.expm(lin.A * TS), rtol=1e-9, atol=1e-12)
    for dc in (euler, zoh):
        assert not np.any(dc.correction) and np.array_equal(dc.D, lin.D)


@pytest.mark.parametrize("method", METHODS)
def test_step_from_the_stored_state_is_the_linear_form(design, method):
    dc = _dc(design, "cfo", method)
    xi = np.array([1e-3, 2e-2, 0.3, 5.0])
    y, r = (1.1e-3, 2.1e-2, 0.31), (1e-3, 2e-2, 0.3, 4.0)
    v = np.array([*y, *r])
    u, u_raw, f_hat, xi_next = dc.step(xi, y, r)
    np.testing.assert_allclose([u_raw, f_hat], dc.C @ xi + dc.D @ v, rtol=1e-9)
    np.testing.assert_allclose(xi_next, dc.Ad @ xi + dc.Bd @ np.concatenate([v, [u]]), rtol=1e-12)


@pytest.fixture(scope="module")
def case2(design):
    return {name: sampled_tracking(design, name, "case2", TS) for name in BUILT_IN}


@pytest.mark.parametrize("name", BUILT_IN)
def test_the_default_method_keeps_the_case2_tracking_within_2x(case2, name):
    t = case2[name]
    assert t.ratio[DEFAULT_METHOD] is not None and t.ratio[DEFAULT_METHOD] <= 2.0, t.ratio
    assert t.within_limit[DEFAULT_METHOD] and t.max_period_s[DEFAULT_METHOD] >= TS


def test_the_default_method_tracks_best(case2):
    """Over the four controllers the default's worst ratio is the smallest worst ratio of any method."""
    worst = {m: max(abs(math.log(case2[n].ratio[m])) if case2[n].ratio[m] else math.inf for n in BUILT_IN)
             for m in METHODS}
    assert min(worst, key=worst.get) == DEFAULT_METHOD, worst


def test_what_the_other_methods_cost_cfo_bsmc(case2):
    """Recorded: the command hold costs foh and tustin their accuracy on CFO-BSMC (about 2.6x at 1e-4 s), and
    zoh, which also holds the measurements, biases the CFO by l3 Ts/2 times the velocity (about 260x); the
    export refuses the three at that period (the next test); the other controllers keep every method within 2x."""
    cfo = case2["cfo"]
    assert 2.0 < cfo.ratio["foh"] < 3.5 and 2.0 < cfo.ratio["tustin"] < 3.5
    assert cfo.ratio["zoh"] > 100.0
    for name in ("pid", "eso"):
        assert all(r is not None and r <= 2.0 for r in case2[name].ratio.values()), (name, case2[name].ratio)


@pytest.mark.parametrize("name", BUILT_IN)
def test_every_method_keeps_the_case2_tracking_or_is_refused_with_the_reason(design, case2, name, tmp_path):
    """The issue's test: CFO-BSMC, ESO-BSMC, PID and LADRC sampled at 1e-4 s on Case 2, every method: within 2x
    of the continuous run, or refused at that period -- by the stability check (unstable) or by the tracking
    check, whose verdict is the simulations' ratio and whose reason names the ratio and the method that keeps
    the design; the CLI exits 2 with that one line and writes nothing."""
    from ehss_design import cli
    from ehss_design.errors import InputError
    from ehss_design.export import UnstableExport, check_export, check_tracking, export_controller

    t = case2[name]
    label = registry.get(name).label
    for method in METHODS:
        kept = t.ratio[method] is not None and t.ratio[method] <= 2.0
        stability = check_export(design, name, TS, method)
        if stability.refused:
            assert not kept, (method, t.ratio[method])
            with pytest.raises(UnstableExport, match="unstable"):
                export_controller(design, name, TS, method)
            continue
        verdict = check_tracking(design, name, TS, method)
        assert verdict.checked and verdict.scenario == "case2"
        assert verdict.ratio == pytest.approx(t.ratio[method], rel=1e-9) if t.ratio[method] else verdict.ratio is None
        assert verdict.refused is not kept, (method, verdict)
        folder = tmp_path / method
        if kept:
            assert export_controller(design, name, TS, method, directory=folder).tracking.within
            continue
        with pytest.raises(InputError) as info:
            export_controller(design, name, TS, method, directory=folder)
        message = str(info.value)
        assert info.value.field == "method" and info.value.value == method and "\n" not in message
        assert f"{label} sampled at Ts = 0.0001 s by {method}" in message and "times the continuous" in message
        assert f"euler keeps the design ({verdict.default_ratio:.3g} times it)" in message
        assert not folder.exists()
        status = cli.main(["export", "--controller", name, "--method", method, "--sample-period", "1e-4",
                           "-o", str(folder)])
        assert status == 2 and not folder.exists()
        marked = export_controller(design, name, TS, method, allow_inaccurate=True)
        assert marked.tracking.refused and "WARNING: INACCURATE" in marked.sources[f"{name}_controller.h"]


def test_ladrc_keeps_its_tracking_or_the_method_is_refused(design, case2):
    """The default LADRC (observer at 3 sqrt(-R1) = 5.3 krad/s): euler, foh and tustin within 2x; zoh
    diverges at 1e-4 s, and the export's stability check refuses it there, saying why."""
    from ehss_design.export import check_export

    t = case2["ladrc"]
    for method in METHODS:
        verdict = check_export(design, "ladrc", TS, method)
        if t.ratio[method] is None or t.ratio[method] > 2.0:
            assert verdict.refused and "unstable" in verdict.refusal("LADRC"), (method, t.ratio)
        else:
            assert not verdict.refused
    assert not check_export(design, "ladrc", TS, DEFAULT_METHOD).refused
