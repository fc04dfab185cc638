"""Linearised closed-loop verification: linearisation against central differences, margins against
frequency sweeps and closed forms, Nyquist counts, the sampled-data check, JSON and the command line."""

import json
import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from ehss_design.analysis import closed_loop
from ehss_design.design import iosys
from ehss_design.cli import main
from ehss_design.errors import InputError
from ehss_design.model.parameters import BSMCGains, PIDGains, PlantParameters

PLANT = PlantParameters()


@pytest.fixture(scope="module")
def analyses():
    return {c: closed_loop.analyze_closed_loop(c) for c in ("cfo", "eso", "pid")}


@pytest.fixture(scope="module")
def loaded():
    return closed_loop.analyze_closed_loop("cfo", load=1000.0)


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
    for obs in ("cfo", "eso"):
        typical.update({f"{obs}_z1": 1e-3, f"{obs}_z2": 1e-2, f"{obs}_z3": 1.0, f"{obs}_z4": 1e4})
    return np.array([typical[name] for name in labels])


@pytest.mark.parametrize("controller, load", [("cfo", 0.0), ("eso", 0.0), ("pid", 0.0), ("cfo", 1000.0),
                                              ("eso", -1500.0)])
def test_linearisation_against_central_differences(controller, load):
    cl = iosys.closed_loop(controller)
    op = closed_loop.operating_point(cl, PLANT, load)
    x0 = np.array(list(op.states.values()))
    w0 = np.array(list(op.inputs.values()))
    scale = state_scale(cl.state_labels)
    J = central_jacobian(lambda x: cl.dynamics(0.0, x, w0), x0, scale)
    A = closed_loop.linearize(cl, x0, w0).A      # control.linearize in scaled coordinates
    # compare in scaled coordinates (states span 1e-3 m to 1e5 Pa)
    Js, As = J * scale[None, :] / scale[:, None], A * scale[None, :] / scale[:, None]
    assert_allclose(As, Js, rtol=1e-5, atol=1e-7 * np.abs(Js).max())
    eig_fd = np.sort_complex(np.linalg.eigvals(J))
    eig = np.sort_complex(np.linalg.eigvals(A))
    assert_allclose(eig, eig_fd, rtol=1e-5)


@pytest.mark.parametrize("controller", ["cfo", "eso", "pid"])
def test_analysis_eigenvalues_are_those_of_the_jacobian(analyses, controller):
    r = analyses[controller]
    cl = iosys.closed_loop(controller)
    x0 = np.array(list(r.operating_point.states.values()))
    w0 = np.array(list(r.operating_point.inputs.values()))
    J = central_jacobian(lambda x: cl.dynamics(0.0, x, w0), x0, state_scale(cl.state_labels))
    assert_allclose(np.sort_complex(np.array(r.eigenvalues)), np.sort_complex(np.linalg.eigvals(J)), rtol=1e-5)
    assert r.stable == bool(np.all(np.linalg.eigvals(J).real < 0))


def test_operating_point_under_load(loaded):
    op = loaded.operating_point
    assert op.converged and op.residual <= 1e-9
    P_L = op.states["plant_P_L"]
    assert P_L == pytest.approx(1000.0 / PLANT.A, rel=1e-9)
    assert abs(op.states["plant_v"]) < 1e-12
    assert abs(op.states["plant_x_p"]) < 1e-12          # the loop tracks x_d = 0 under load
    # at rest, eq (2): valve flow balances the leakage, Q_L = k_t u sqrt(P_s - P_L) = C_t P_L
    assert PLANT.k_t * op.control * math.sqrt(PLANT.P_s - P_L) == pytest.approx(PLANT.C_t * P_L, rel=1e-9)


def test_load_beyond_actuator_force_is_input_error():
    with pytest.raises(InputError, match="load"):
        closed_loop.analyze_closed_loop("pid", load=PLANT.A * PLANT.P_s * 1.01)


# ----------------------------------------------------------------------------- margins

@pytest.mark.parametrize("controller", ["cfo", "eso", "pid"])
def test_loop_closes_to_the_linearised_closed_loop(analyses, controller):
    """Closing L (u_p = u) gives back the closed-loop eigenvalues: L is the loop of that closed loop."""
    L = analyses[controller].loop
    A_closed = L.A - L.B @ L.C / (1 + L.D[0, 0])
    assert_allclose(np.sort_complex(np.linalg.eigvals(A_closed)),
                    np.sort_complex(np.array(analyses[controller].eigenvalues)), rtol=1e-6)


@pytest.mark.parametrize("controller", ["cfo", "eso", "pid"])
def test_margins_against_frequency_sweep(analyses, controller):
    """Modulus margin, phase margin, gain margin and delay margin against python-control's own
    frequency response of L on an independent, denser grid."""
    r = analyses[controller]
    m = r.margins
    L = r.loop
    w = np.logspace(-2, 6, 40001)
    resp = control.frequency_response(L, w)
    Ljw = np.squeeze(resp.complex)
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


def test_python_control_checked_against_sweep(analyses):
    for r in analyses.values():
        m = r.margins
        pc = m.python_control["stability_margins"]
        assert m.agreement["stability_margin"] == (abs(pc["sm"] - m.modulus_margin) <= 1e-3 * max(pc["sm"], m.modulus_margin))
        if all(m.agreement.values()):
            assert "agree" in m.trust
        else:
            assert "trust the sweep" in m.trust


@pytest.mark.parametrize("controller", ["cfo", "eso", "pid"])
def test_nyquist_consistent_with_eigenvalues(analyses, controller):
    m = analyses[controller].margins
    assert m.nyquist_stable == analyses[controller].stable
    assert m.open_loop_rhp_poles == 0


def test_nyquist_under_load(loaded):
    """Under load the CFO's integrator chain must stay a 4-fold pole at 0 (no spurious RHP poles)."""
    m = loaded.margins
    assert m.open_loop_rhp_poles == 0 and m.open_loop_axis_poles == 5
    assert m.nyquist_stable == loaded.stable is True


def test_loop_margins_closed_form_third_order():
    K = 4.0
    L = control.ss(control.tf([K], [1, 3, 3, 1]))
    m = closed_loop.loop_margins(L)
    assert m.phase_crossover_frequency == pytest.approx(math.sqrt(3), rel=1e-9)
    assert m.gain_margin == pytest.approx(8 / K, rel=1e-9)
    wc = math.sqrt(K ** (2 / 3) - 1)
    assert m.gain_crossover_frequency == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * math.degrees(math.atan(wc)), abs=1e-7)
    assert m.delay_margin_s == pytest.approx(math.radians(m.phase_margin_deg) / wc, rel=1e-9)
    assert m.nyquist_encirclements == 0 and m.open_loop_rhp_poles == 0 and m.nyquist_stable


def test_loop_margins_unstable_open_loop():
    """L = 2/(s - 1): one RHP pole, one counter-clockwise encirclement, stable closed loop (s + 1)."""
    m = closed_loop.loop_margins(control.ss(control.tf([2.0], [1.0, -1.0])))
    assert m.open_loop_rhp_poles == 1
    assert m.nyquist_encirclements == -1
    assert m.nyquist_stable


def test_loop_margins_integrator():
    """L = 1/s: crossover at 1 rad/s, PM 90 deg, delay margin pi/2, no phase crossover."""
    m = closed_loop.loop_margins(control.ss(control.tf([1.0], [1.0, 0.0])))
    assert m.open_loop_axis_poles == 1 and m.nyquist_stable
    assert m.phase_margin_deg == pytest.approx(90.0, abs=1e-9)
    assert m.delay_margin_s == pytest.approx(math.pi / 2, rel=1e-9)
    assert math.isinf(m.gain_margin)


# ----------------------------------------------------------------------------- sampled data

@pytest.mark.parametrize("controller", ["cfo", "pid"])
def test_sampled_loop_limits(analyses, controller):
    r = analyses[controller]
    sampled = closed_loop._sampled_pieces(controller, PLANT, r.operating_point, 450.0, "paper",
                                          BSMCGains(), PIDGains())
    # fast sampling: z = exp(lambda Ts)
    Ts = 1e-6
    z = np.linalg.eigvals(sampled.closed(Ts))
    s = np.sort_complex(np.log(z.astype(complex)) / Ts)
    assert_allclose(s, np.sort_complex(np.array(r.eigenvalues)), rtol=2e-2)
    # the reported longest stable period is a stability boundary
    Tmax = r.max_sampling_period_s
    if not r.sampling.limited_by_grid:
        assert sampled.radius(Tmax * 0.999) < 1.0 < sampled.radius(Tmax * 1.01)
    # phase margin of the sampled loop tends to the continuous one
    assert sampled.phase_margin(1e-7) == pytest.approx(r.margins.phase_margin_deg, abs=0.5)
    Tpm = r.sampling.max_period_for_phase_margin_s
    if Tpm is not None and Tpm < r.sampling.periods[-1]:
        assert sampled.phase_margin(Tpm * 0.999) >= 30.0 > sampled.phase_margin(Tpm * 1.01)


# ----------------------------------------------------------------------------- results and CLI

def test_to_dict_keys(analyses):
    d = analyses["cfo"].to_dict()
    json.dumps(d, allow_nan=False)
    for key in ("eigenvalues", "designed_eigenvalues", "stable", "theorem2", "margins",
                "max_sampling_period_s", "settings"):
        assert key in d
    assert "curves" not in d
    assert all(len(p) == 2 for p in d["eigenvalues"] + d["designed_eigenvalues"])
    for key in ("gain_margin", "phase_margin_deg", "delay_margin_s", "sensitivity_peak", "disk_gain_margin",
                "disk_phase_margin_deg", "gain_crossover_frequency", "phase_crossover_frequency"):
        assert key in d["margins"]
    assert d["theorem2"]["applicable"] and "alpha0" in d["theorem2"]
    assert not analyses["pid"].to_dict()["theorem2"]["applicable"]
    assert "nominal f_k" in d["settings"]["modelling_choices"]


def test_designed_eigenvalues(analyses):
    """CFO/ESO: observer poles (paper pattern at 450 rad/s) and the BSMC error-dynamics poles."""
    d = np.sort_complex(np.array(analyses["cfo"].designed_eigenvalues))
    assert_allclose(d.real[[1, 2, 3, 4]], [-1800, -1800, -450, -450], rtol=1e-4)
    assert -200.0 in [round(z.real, 9) for z in d]


def test_cli_json(capsys):
    assert main(["analyze", "closed-loop", "--controller", "pid", "--json", "--load", "200"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"settings", "pid"}
    assert data["settings"]["load"] == 200.0
    assert data["pid"]["stable"] is True
    assert data["pid"]["max_sampling_period_s"] > 0


def test_cli_bad_load(capsys):
    assert main(["analyze", "closed-loop", "--controller", "pid", "--load", "abc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--load" in err[0]


def test_figures(analyses, tmp_path):
    from ehss_design.presentation import plots

    for name, function in plots.CLOSED_LOOP_FIGURES.items():
        written = plots.save_figure(function(analyses), tmp_path, name, formats=("png",), dpi=60)
        assert [p.suffix for p in written] == [".png"] and written[0].stat().st_size > 1000


def test_heavy_plant_margins_do_not_crash_and_match_the_loop():
    """m = 3000 kg once put a crossing at round-off level on a grid point (brentq raised)."""
    from ehss_design import PlantParameters
    result = closed_loop.analyze_closed_loop("cfo", plant=PlantParameters(m=3000.0), sampling=False)
    margins = result.to_dict()["margins"]
    wc = margins["gain_crossover_frequency"]
    L = result.loop(1j * wc)
    L = complex(np.squeeze(L))
    assert abs(L) == pytest.approx(1.0, rel=1e-6)
    pm = (math.degrees(np.angle(L)) + 360.0) % 360.0 - 180.0
    assert margins["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
