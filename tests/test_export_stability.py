"""One stability check for the three export paths: the CLI's ``export``, ``export_controller`` and the report.

For each controller the periods a little inside and a little outside its
longest stable period (from the check itself, so the test follows the
design) are tried on every path: the CLI exits 1 and writes nothing,
``export_controller`` raises ``UnstableExport`` and writes nothing, and the
report's implementation section writes the files marked UNSTABLE with a
failed check -- at exactly the same periods. The spectral radius the check
reports is recomputed here from the sampled plant and the discrete
controller's matrices (a separate assembly of the loop).
"""

import json
import math

import control
import numpy as np
import pytest

from ehss_design.cli import main
from ehss_design.design import Design
from ehss_design.errors import ComputationError
from ehss_design.export import UnstableExport, check_export, export_controller
from ehss_design.presentation.report.blocks import Context
from ehss_design.presentation.report.design_report import implementation_section


@pytest.fixture(scope="module")
def design():
    return Design.paper()


def _cli(capsys, *argv):
    status = main(["export", *argv, "--json"])
    out = capsys.readouterr()
    return status, json.loads(out.out), out.err


def _periods(design, name, method="zoh"):
    """Inside and outside the longest period the check accepts: at rest and over the operating envelope with the delay."""
    verdict = check_export(design, name, 1e-4, method)
    limit = min(verdict.max_stable_period_s, verdict.envelope_with_delay_max_stable_period_s)
    return 0.9 * limit, 1.1 * limit


@pytest.mark.parametrize("name", ["cfo", "pid"])
def test_the_three_paths_refuse_the_same_periods(design, name, capsys, tmp_path):
    inside, outside = _periods(design, name)
    for period, refused in ((inside, False), (outside, True)):
        verdict = check_export(design, name, period, "zoh")
        assert verdict.refused is refused
        # CLI
        target = tmp_path / f"cli_{period:g}"
        status, data, _ = _cli(capsys, "--controller", name, "--sample-period", repr(period), "--method", "zoh",
                               "--allow-inaccurate", "-o", str(target))
        assert (status == 1) is refused and target.exists() is not refused
        if refused:
            assert "unstable" in data["error"]["message"]
        # Python
        folder = tmp_path / f"api_{period:g}"
        if refused:
            with pytest.raises(UnstableExport) as info:
                export_controller(design, name, period, "zoh", directory=folder, allow_inaccurate=True)
            assert isinstance(info.value, ComputationError) and info.value.stability == verdict
            assert not folder.exists()
            marked = export_controller(design, name, period, "zoh", allow_unstable=True, allow_inaccurate=True)
            assert "WARNING: UNSTABLE" in marked.sources[f"{name}_controller.h"]
        else:
            result = export_controller(design, name, period, "zoh", directory=folder, allow_inaccurate=True)
            assert result.stability == verdict and "UNSTABLE" not in result.sources[f"{name}_controller.h"]
        # report
        d = design.with_values({"analysis.sampling_period": period, "export.controller": name,
                                "export.method": "zoh"})
        section = implementation_section(Context(design=d))
        (check,) = [c for c in section.checks if c.name.startswith("Exported")]
        assert check.passed is not refused
        assert section.data["c"]["stability"]["stable"] is not refused
        header = ctx_header(d, name, period)
        assert ("WARNING: UNSTABLE" in header) is refused


def ctx_header(design, name, period):
    """The header the report writes (the report exports with allow_unstable=True)."""
    return export_controller(design, name, period, "zoh", allow_unstable=True, allow_inaccurate=True).sources[f"{name}_controller.h"]


def test_the_spectral_radius_is_that_of_the_loop_assembled_here(design):
    """Plant linearised at rest and sampled by control.sample_system, the controller's own matrices."""
    from ehss_design.analysis import linearize
    from ehss_design.design import loops
    from ehss_design.design.discrete import discretize

    period = 2e-4
    verdict = check_export(design, "cfo", period, "zoh")
    op = linearize.operating_point(loops.closed_loop(design, "cfo"), design.plant, 0.0)
    psys = loops.plant_system(design.plant)
    lin = psys.linearize([op.states["plant_x_p"], op.states["plant_v"], op.states["plant_P_L"]],
                         [op.control, op.load_force])
    rows = [list(psys.output_labels).index(n) for n in ("x1", "x2", "x3")]
    plant = control.sample_system(control.ss(lin.A, lin.B[:, :1], lin.C[rows], lin.D[rows][:, :1]), period)
    dc = discretize(design, "cfo", period, "zoh")
    Ap, Bp, Cp = (np.asarray(m) for m in (plant.A, plant.B, plant.C))
    # u = C z + D y; z+ = Ad z + By y + Bu u  (reference zero)
    Cu, Dy, By, Bu = dc.C[:1], dc.D[:1, :3], dc.Bd[:, :3], dc.Bd[:, -1:]
    closed = np.block([[Ap + Bp @ Dy @ Cp, Bp @ Cu], [By @ Cp + Bu @ Dy @ Cp, dc.Ad + Bu @ Cu]])
    radius = max(abs(np.linalg.eigvals(closed)))
    assert math.isclose(verdict.spectral_radius, radius, rel_tol=1e-6)
    # stable at rest at 2e-4 s, but not over the envelope with the one-sample delay (1.05e-4 s): refused
    assert verdict.stable is bool(radius < 1 and period <= verdict.envelope_with_delay_max_stable_period_s)
    assert radius < 1 and verdict.stable is False


def test_the_header_states_the_designs_command_limit(design):
    limited = design.with_values({"simulation.u_max": 10.0})
    header = export_controller(limited, "pid", 1e-4).sources["pid_controller.h"]
    assert "|u| <= 10.0 V" in header and "[simulation] u_max" in header
    assert "PID_U_MAX" in header
    header = export_controller(limited.with_values({"export.u_max": 8.0}), "pid", 1e-4).sources["pid_controller.h"]
    assert "|u| <= 8.0 V" in header and "[export] u_max" in header
    header = export_controller(limited, "pid", 1e-4, u_max=math.inf).sources["pid_controller.h"]
    assert "none (no saturation)" in header and "given to the export" in header
