"""Linearised closed-loop verification: linearisation against central differences, margins against
frequency sweeps and closed forms, Nyquist counts, the sampled-data check, JSON."""

import json
import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis import closed_loop, linearize, margins, sampled
from ehss_design.design import Design, loops
from ehss_design.errors import InputError

#: The paper's design with LADRC at its earlier 450/45 rad/s (the numbers below are of it).
PAPER = Design.paper().with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.bandwidth": 45.0, "ladrc.order": 3})
PLANT = PAPER.plant
CONTROLLERS = ("cfo", "eso", "pid", "ladrc")


@pytest.fixture(scope="module")
def analyses():
    """The four analyses at the paper's design (~6 s: the tests that use it are marked slow)."""
    zoh = PAPER.with_values({"simulation.discretization": "zoh"})     # the checks below are of zoh
    return {c: closed_loop.analyze_closed_loop(zoh, c, sampling=("zoh",)) for c in CONTROLLERS}


@pytest.fixture(scope="module")
def loaded():
    return closed_loop.analyze_closed_loop(PAPER, "cfo", load=1000.0)


def central_jacobian(f, x0, scale):
    """Central differences of ``f`` at ``x0`` with per-coordinate steps ``1e-5 * scale``."""
    cols = []
    for j in range(x0.size):
        h = 1e-5 * scale[j]
        e = np.zeros_like(x0)
        e[j] = h
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * h))
    return np.array(cols).T


def state_scale(labels):
    typical = {"plant_x_p": 1e-3, "plant_v": 1e-2, "plant_P_L": 1e5, "pid_integral": 1e-4}
    for obs in ("cfo", "eso", "ladrc"):
        typical.update({f"{obs}_z1": 1e-3, f"{obs}_z2": 1e-2, f"{obs}_z3": 1.0, f"{obs}_z4": 1e4})
    return np.array([typical[name] for name in labels])


@pytest.mark.parametrize("controller, load", [("cfo", 0.0), ("eso", 0.0), ("pid", 0.0), ("ladrc", 0.0),
                                              ("cfo", 1000.0), ("eso", -1500.0), ("ladrc", 800.0)])
def test_linearisation_against_central_differences(controller, load):
    cl = loops.closed_loop(PAPER, controller)
    op = linearize.operating_point(cl, PLANT, load)
    x0, w0 = op.xeq, op.ueq
    scale = state_scale(cl.state_labels)
    J = central_jacobian(lambda x: cl.dynamics(0.0, x, w0), x0, scale)
    A = linearize.linearize_scaled(cl, x0, w0).A      # control.linearize in scaled coordinates
    # compare in scaled coordinates (states span 1e-3 m to 1e5 Pa)
    Js, As = J * scale[None, :] / scale[:, None], A * scale[None, :] / scale[:, None]
    assert_allclose(As, Js, rtol=1e-5, atol=1e-7 * np.abs(Js).max())
    eig_fd = np.sort_complex(np.linalg.eigvals(J))
    eig = np.sort_complex(np.linalg.eigvals(A))
    assert_allclose(eig, eig_fd, rtol=1e-5)


def test_linearize_scaled_keeps_small_exact_entries():
    """The nominal CFO loop's z4 -> x3 coupling (-1, on a state of tiny natural size) survives the
    round-off filter: without it the designed loop gets a spurious pole at 0."""
    nominal = loops.closed_loop(PAPER, "cfo", plant_model="nominal")
    x0, w0 = np.zeros(nominal.nstates), np.zeros(nominal.ninputs)
    A = np.asarray(linearize.linearize_scaled(nominal, x0, w0).A)
    exact = np.asarray(control.linearize(nominal, x0, w0).A)    # exact: the nominal loop is linear
    i, j = list(nominal.state_labels).index("nominal_plant_x3"), list(nominal.state_labels).index("cfo_z4")
    assert A[i, j] == pytest.approx(-1.0, rel=1e-9)
    assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.linalg.eigvals(exact)), rtol=1e-6)
    assert np.all(np.linalg.eigvals(A).real < -40.0)


@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_analysis_eigenvalues_are_those_of_the_jacobian(analyses, controller):
    r = analyses[controller]
    cl = loops.closed_loop(PAPER, controller)
    x0, w0 = r.operating_point.xeq, r.operating_point.ueq
    J = central_jacobian(lambda x: cl.dynamics(0.0, x, w0), x0, state_scale(cl.state_labels))
    assert_allclose(np.sort_complex(np.array(r.eigenvalues)), np.sort_complex(np.linalg.eigvals(J)), rtol=1e-5)
    assert r.stable == bool(np.all(np.linalg.eigvals(J).real < 0))


@pytest.mark.slow
def test_operating_point_under_load(loaded):
    op = loaded.operating_point
    assert op.converged and op.residual <= 1e-9
    P_L = op.states["plant_P_L"]
    assert P_L == pytest.approx(1000.0 / PLANT.A, rel=1e-9)
    assert abs(op.states["plant_v"]) < 1e-12
    assert abs(op.states["plant_x_p"]) < 1e-12          # the loop tracks x_d = 0 under load
    # at rest, eq (2): valve flow balances the leakage, Q_L = k_t u sqrt(P_s - P_L) = C_t P_L
    assert PLANT.k_t * op.control * math.sqrt(PLANT.P_s - P_L) == pytest.approx(PLANT.C_t * P_L, rel=1e-9)
    assert loaded.settings["load"] == 1000.0


def test_load_beyond_actuator_force_is_input_error():
    with pytest.raises(InputError, match="load"):
        closed_loop.analyze_closed_loop(PAPER, "pid", load=PLANT.A * PLANT.P_s * 1.01)


def test_defaults_come_from_the_analysis_table():
    design = PAPER.with_values({"analysis.load": 500.0, "analysis.min_phase_margin_deg": 45.0})
    r = closed_loop.analyze_closed_loop(design, "pid", sampling=("zoh",))
    assert r.settings["load"] == 500.0 and r.operating_point.load_force == 500.0
    assert r.settings["min_phase_margin_deg"] == 45.0 and r.sampling["zoh"].min_phase_margin_deg == 45.0
    assert set(r.sampling) == {"zoh"}
    with pytest.raises(InputError, match="sampling"):
        closed_loop.analyze_closed_loop(PAPER, "pid", sampling=("bilinear",))


# ----------------------------------------------------------------------------- margins

@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_loop_closes_to_the_linearised_closed_loop(analyses, controller):
    """Closing L (u_p = u) gives back the closed-loop eigenvalues: L is the loop of that closed loop."""
    L = analyses[controller].loop_state_space
    A_closed = L.A - L.B @ L.C / (1 + L.D[0, 0])
    assert_allclose(np.sort_complex(np.linalg.eigvals(A_closed)),
                    np.sort_complex(np.array(analyses[controller].eigenvalues)), rtol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_margins_against_frequency_sweep(analyses, controller):
    """Modulus, phase, gain and delay margins against python-control's frequency response of L's
    transfer function on an independent, denser grid (interpolated crossings)."""
    r = analyses[controller]
    m = r.margins
    L = m.loop
    w = np.logspace(-2, 6, 40001)
    Ljw = np.squeeze(control.frequency_response(L, w).complex)
    rd = np.abs(1 + Ljw)
    assert m.modulus_margin <= rd.min() * (1 + 1e-9)
    assert m.modulus_margin >= rd.min() * (1 - 1e-3) or (math.isinf(m.sensitivity_peak_frequency)
                                                          and m.modulus_margin == 1.0)
    assert m.sensitivity_peak == pytest.approx(1 / m.modulus_margin)
    # gain crossovers: sign changes of log|L|, phase margin there by interpolation
    mag = np.log(np.abs(Ljw))
    idx = np.nonzero(np.diff(np.sign(mag)))[0]
    assert len(idx) == len(m.gain_crossover_frequencies)
    pms = []
    for i in idx:
        t = mag[i] / (mag[i] - mag[i + 1])
        L_x = Ljw[i] + t * (Ljw[i + 1] - Ljw[i])
        pms.append((math.degrees(np.angle(L_x)) + 360.0) % 360.0 - 180.0)
    pm = min(pms, key=abs)
    assert m.phase_margin_deg == pytest.approx(pm, abs=0.05)
    # phase crossovers with Re L < 0: gain margin closest to 1 in log
    im = Ljw.imag
    gms = [1 / abs(Ljw[i]) for i in np.nonzero(np.diff(np.sign(im)))[0] if Ljw[i].real < 0]
    if gms:
        assert m.gain_margin == pytest.approx(min(gms, key=lambda g: abs(math.log(g))), rel=2e-3)
    # the delay margin puts a point of L(jw) exp(-jw tau) on -1
    tau = m.delay_margin_s
    wc = np.logspace(math.log10(min(m.gain_crossover_frequencies)) - 0.5,
                     math.log10(max(m.gain_crossover_frequencies)) + 0.5, 20001)
    Lc = np.squeeze(control.frequency_response(L, wc).complex)
    assert np.abs(1 + Lc * np.exp(-1j * wc * tau)).min() < 2e-3
    assert np.abs(1 + Lc * np.exp(-1j * wc * 0.9 * tau)).min() > 1e-2
    # disk margin: min over the grid of 2 |1 + L| / |1 - L| (balanced, skew 0)
    alpha = (2 * rd / np.abs(1 - Ljw)).min()
    assert m.disk_margin == pytest.approx(alpha, rel=1e-3)
    assert m.disk_phase_margin_deg == pytest.approx(math.degrees(2 * math.atan(alpha / 2)), rel=1e-3)
    assert m.disk_gain_margin == pytest.approx((1 + alpha / 2) / (1 - alpha / 2), rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_nyquist_consistent_with_eigenvalues(analyses, controller):
    m = analyses[controller].margins
    assert m.nyquist_stable == analyses[controller].stable
    assert m.open_loop_rhp_poles == 0
    assert m.open_loop_axis_poles == len(m.axis_poles) >= 2   # the piston's integrator and the controller's


@pytest.mark.slow
def test_nyquist_under_load(loaded):
    """Under load the CFO's integrator chain must stay a 4-fold pole at 0 (no spurious RHP poles)."""
    m = loaded.margins
    assert m.open_loop_rhp_poles == 0 and m.open_loop_axis_poles == 5
    assert all(p == 0 for p in m.axis_poles)
    assert m.nyquist_stable == loaded.stable is True


def test_loop_margins_closed_form_third_order():
    K = 4.0
    L = control.ss(control.tf([K], [1, 3, 3, 1]))
    m = margins.loop_margins(L)
    assert m.phase_crossover_frequency == pytest.approx(math.sqrt(3), rel=1e-9)
    assert m.gain_margin == pytest.approx(8 / K, rel=1e-9)
    wc = math.sqrt(K ** (2 / 3) - 1)
    assert m.gain_crossover_frequency == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * math.degrees(math.atan(wc)), abs=1e-7)
    assert m.delay_margin_s == pytest.approx(math.radians(m.phase_margin_deg) / wc, rel=1e-9)
    assert m.nyquist_encirclements == 0 and m.open_loop_rhp_poles == 0 and m.nyquist_stable
    # |1 + L| = |(jw + 1)^3 + 4| / |jw + 1|^3 has its minimum where d/dw = 0
    w = np.logspace(-3, 3, 200001)
    rd = np.abs(1 + K / (1j * w + 1) ** 3)
    assert rd.min() * (1 - 1e-8) <= m.modulus_margin <= rd.min()


def test_loop_margins_unstable_open_loop():
    """L = 2/(s - 1): one RHP pole, one counter-clockwise encirclement, stable closed loop (s + 1)."""
    m = margins.loop_margins(control.ss(control.tf([2.0], [1.0, -1.0])))
    assert m.open_loop_rhp_poles == 1
    assert m.nyquist_encirclements == -1
    assert m.nyquist_stable


def test_loop_margins_integrator():
    """L = 1/s: crossover at 1 rad/s, PM 90 deg, delay margin pi/2, no phase crossover, |1 + L| -> 1."""
    m = margins.loop_margins(control.ss(control.tf([1.0], [1.0, 0.0])))
    assert m.open_loop_axis_poles == 1 and m.nyquist_stable and m.axis_poles.tolist() == [0j]
    assert m.phase_margin_deg == pytest.approx(90.0, abs=1e-9)
    assert m.delay_margin_s == pytest.approx(math.pi / 2, rel=1e-9)
    assert math.isinf(m.gain_margin)
    assert m.modulus_margin == 1.0 and math.isinf(m.sensitivity_peak_frequency)


# ----------------------------------------------------------------------------- sampled data

@pytest.mark.slow
@pytest.mark.parametrize("controller", ["cfo", "pid", "ladrc"])
def test_sampled_loop_limits(analyses, controller):
    r = analyses[controller]
    loop = sampled.sampled_loop(PAPER, controller, r.operating_point, "zoh")
    # fast sampling: z = exp(lambda Ts)
    Ts = 1e-6
    z = np.linalg.eigvals(loop.closed(Ts))
    s = np.sort_complex(np.log(z.astype(complex)) / Ts)
    assert_allclose(s, np.sort_complex(np.array(r.eigenvalues)), rtol=2e-2)
    # the reported longest stable period is a stability boundary
    check = r.sampling["zoh"]
    Tmax = r.max_sampling_period_s
    assert Tmax == check.max_stable_period_s
    if not check.limited_by_grid:
        assert loop.radius(Tmax * 0.999) < 1.0 < loop.radius(Tmax * 1.01)
    # phase margin of the sampled loop tends to the continuous one
    assert loop.phase_margin(1e-7) == pytest.approx(r.margins.phase_margin_deg, abs=0.5)
    Tpm = check.max_period_for_phase_margin_s
    if Tpm is not None and Tpm < check.periods[-1]:
        assert loop.phase_margin(Tpm * 0.999) >= 30.0 > loop.phase_margin(Tpm * 1.01)


# ----------------------------------------------------------------------------- results

@pytest.mark.slow
def test_to_dict_keys(analyses):
    d = analyses["cfo"].to_dict()
    json.dumps(d, allow_nan=False)
    for key in ("eigenvalues", "designed_eigenvalues", "stable", "checks", "margins", "max_sampling_period_s",
                "settings", "sampling", "worst_shift", "lumped_disturbance"):
        assert key in d
    for key in ("curves", "loop", "closed", "explanation"):
        assert key not in d
    assert all(len(p) == 2 for p in d["eigenvalues"] + d["designed_eigenvalues"])
    for key in ("gain_margin", "phase_margin_deg", "delay_margin_s", "sensitivity_peak", "disk_gain_margin",
                "disk_phase_margin_deg", "gain_crossover_frequency", "phase_crossover_frequency", "axis_poles"):
        assert key in d["margins"]
    assert "trust" not in d["margins"] and "note" not in d["lumped_disturbance"]
    t2 = d["checks"]["theorem2"]
    assert t2["satisfied"] and t2["alpha0"] == 40.0 and [c["satisfied"] for c in t2["conditions"]] == [True] * 3
    assert analyses["cfo"].theorem2.satisfied
    assert analyses["pid"].to_dict()["checks"] == {} and analyses["pid"].theorem2 is None
    assert set(d["sampling"]) == {"zoh"} and d["sampling"]["zoh"]["method"] == "zoh"
    assert d["settings"]["gains"]["filter_gain"] == 360.0 and d["settings"]["controller_linear"] is True
    json.dumps(analyses["eso"].to_dict(curves=True), allow_nan=False)
    assert "modelling_choices" not in d["settings"] and isinstance(d["settings"]["linearisation"], dict)


@pytest.mark.slow
def test_lumped_disturbance_numbers(analyses, loaded):
    """f_u in the measured states at rest: dfu_dx3 = phi m / A, dfu_dx2 = phi B / A; R2 unchanged at P_L = 0."""
    ld = analyses["cfo"].lumped_disturbance
    assert ld.dfu_dx3 == pytest.approx(ld.phi * PLANT.m / PLANT.A, rel=1e-12)
    assert ld.dfu_dx2 == pytest.approx(ld.phi * PLANT.B / PLANT.A, rel=1e-12)
    assert ld.dfu_du == pytest.approx(0.0, abs=1e-9 * ld.R2_nominal)
    assert loaded.lumped_disturbance.R2_at_operating_point < ld.R2_nominal     # P_L0 > 0 lowers the valve gain


@pytest.mark.slow
def test_frequency_data_for_python_control(analyses):
    r = analyses["eso"]
    frd = r.frequency_data("loop")
    assert isinstance(frd, control.FrequencyResponseData)
    assert_allclose(np.squeeze(frd.complex), r.curves.loop)
    _, pm, *_ = control.stability_margins(frd)
    assert pm == pytest.approx(r.margins.phase_margin_deg, abs=0.1)
    assert_allclose(r.curves.sensitivity, 1 / (1 + r.curves.loop))
    with pytest.raises(InputError):
        r.frequency_data("bode")


@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_curves_against_the_closed_loop(analyses, controller):
    """x1/x_d (with the derivative inputs) and x1/f_d against a direct solve of the linearised closed loop."""
    r = analyses[controller]
    c, cl = r.curves, r.closed
    A, B, C = (np.asarray(m, dtype=float) for m in (cl.A, cl.B, cl.C))
    i = list(cl.output_labels).index("x1")
    cols = [list(cl.input_labels).index(n) for n in ("x_d", "dx_d", "ddx_d", "dddx_d", "f_d")]
    for k in np.searchsorted(c.frequency, [1.0, 30.0, 1e3, 3e4]):
        s = 1j * c.frequency[k]
        G = C[i] @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B[:, cols])
        assert c.reference_to_position[k] == pytest.approx(sum(s ** n * G[n] for n in range(4)), rel=1e-6)
        assert c.load_to_error[k] == pytest.approx(G[4], rel=1e-6)
    assert abs(c.reference_to_position[0] - 1) < 1e-2          # type >= 1 tracking: x1/x_d -> 1 as w -> 0


@pytest.mark.slow
def test_designed_eigenvalues(analyses):
    """CFO/ESO: observer poles (paper pattern at 450 rad/s) and the BSMC error-dynamics poles."""
    d = np.sort_complex(np.array(analyses["cfo"].designed_eigenvalues))
    assert_allclose(d.real[[1, 2, 3, 4]], [-1800, -1800, -450, -450], rtol=1e-4)
    assert -200.0 in [round(z.real, 6) for z in d]


def test_heavy_plant_margins_do_not_crash_and_match_the_loop():
    """m = 3000 kg once put a crossing at round-off level on a grid point (brentq raised)."""
    result = closed_loop.analyze_closed_loop(PAPER.with_values({"plant.m": 3000.0}), "cfo", sampling=False)
    assert result.sampling is None and result.max_sampling_period_s is None
    margins_ = result.to_dict()["margins"]
    wc = margins_["gain_crossover_frequency"]
    L = complex(np.squeeze(result.loop(1j * wc)))
    assert abs(L) == pytest.approx(1.0, rel=1e-6)
    pm = (math.degrees(np.angle(L)) + 360.0) % 360.0 - 180.0
    assert margins_["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    assert result.margins.nyquist_stable == result.stable is True


@pytest.mark.slow
def test_results_plot_with_python_control(analyses):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cp = analyses["pid"].plot()
    assert isinstance(cp, control.ControlPlot) and len(cp.lines.flat) > 0
    cp = control.nyquist_plot(analyses["pid"].margins.loop)     # the loop's transfer function
    assert isinstance(cp, control.ControlPlot)
    plt.close("all")


def test_attached_fields_are_left_out_of_the_data():
    """results.attached: python-control objects ride along, but to_dict() and comparisons hold numbers only."""
    import dataclasses

    from ehss_design.results import Result, attached, data_fields

    @dataclasses.dataclass(frozen=True)
    class Demo(Result):
        value: float
        system: object = attached()

    a, b = Demo(1.0, system=object()), Demo(1.0, system=object())
    assert a == b and "system" not in repr(a)
    assert a.to_dict() == {"value": 1.0} and [f.name for f in data_fields(a)] == ["value"]
