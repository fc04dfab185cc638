"""export_controller: the result, the files, the poles, the operation counts, the checks of its arguments."""

import json
import math

import control
import numpy as np
import pytest

import ehss_design
from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.export import ExportResult, export_controller

TS = 1e-4
BUILT_IN = ("pid", "eso", "cfo", "ladrc")


@pytest.fixture(scope="module")
def design():
    """The paper's design with LADRC at its earlier 450/45 rad/s, whose zoh is stable at 1e-4 s."""
    return Design.paper().with_values({"ladrc.observer_bandwidth": 450.0, "ladrc.bandwidth": 45.0, "ladrc.order": 3})   # LADRC at 450/45 rad/s


def same_poles(a, b, tol=1e-10) -> bool:
    """Two pole sets are equal: their monic polynomials agree coefficient by coefficient (relative ``tol``).

    Compared through the polynomial, because a repeated pole (LADRC's four at
    -omega_o) is computed to only ``eps**(1/4)`` as a root, while the
    coefficients stay accurate to round-off.
    """
    a, b = np.poly(np.asarray(a, dtype=complex)), np.poly(np.asarray(b, dtype=complex))
    assert a.shape == b.shape
    scale = np.maximum(np.abs(a), np.abs(b)).max()
    return bool(np.all(np.abs(a - b) <= tol * scale))


def continuous_statespace(design, name):
    lin = registry.linear_part(name, design.gains(name).values, design.nominal_model)
    return control.ss(lin.A, lin.B, lin.C, np.hstack([lin.D, np.zeros((2, 1))]))


def test_result_without_directory_holds_the_sources(design):
    result = export_controller(design, "cfo", TS)
    assert isinstance(result, ExportResult)
    assert result.paths == () and set(result.sources) == {"cfo_controller.h", "cfo_controller.c"}
    assert result.files == result.sources
    assert result.settings["sample_period_s"] == TS and result.settings["method"] == "euler"
    assert result.settings["toolkit_version"] == ehss_design.__version__
    assert result.settings["gains"] == design.gains("cfo").values
    assert result.settings["provenance"]["observer"]["bandwidth"] == 450.0
    assert result.settings["measurements_used"] == ["x1", "x2", "x3"]
    json.dumps(result.to_dict())            # JSON-safe, complex poles included


def test_files_are_written_atomically(design, tmp_path):
    folder = tmp_path / "out" / "nested"
    result = export_controller(design, "ladrc", TS, language="python", directory=folder)
    (path,) = result.paths
    assert path == str(folder / "ladrc_controller.py")
    assert result.files == {"ladrc_controller.py": folder / "ladrc_controller.py"}
    assert (folder / "ladrc_controller.py").read_text() == result.sources["ladrc_controller.py"]
    assert sorted(p.name for p in folder.iterdir()) == ["ladrc_controller.py"]    # no temporary left
    again = export_controller(design, "ladrc", TS, language="python", directory=folder)
    assert (folder / "ladrc_controller.py").read_text() == again.sources["ladrc_controller.py"]


@pytest.mark.parametrize("name", BUILT_IN)
def test_zoh_poles_are_python_controls(design, name):
    result = export_controller(design, name, TS, method="zoh", allow_inaccurate=True)
    sampled = control.sample_system(continuous_statespace(design, name), TS, method="zoh")
    assert same_poles(result.discrete_poles, sampled.poles())
    assert same_poles(result.continuous_poles, continuous_statespace(design, name).poles())
    assert same_poles(result.discrete_poles, np.exp(np.array(result.continuous_poles) * TS))
    if name != "pid":   # (the integrator's pole at 1 is the same for every method)
        assert not same_poles(result.discrete_poles, 1 + np.array(result.continuous_poles) * TS, 1e-6)


@pytest.mark.parametrize("name", BUILT_IN)
def test_tustin_and_euler_poles_are_recorded(design, name):
    continuous = np.array(export_controller(design, name, TS).continuous_poles)
    tustin = export_controller(design, name, TS, method="tustin", allow_inaccurate=True)
    bilinear = control.sample_system(continuous_statespace(design, name), TS, method="tustin")
    assert same_poles(tustin.discrete_poles, bilinear.poles())
    assert same_poles(tustin.discrete_poles, (1 + continuous * TS / 2) / (1 - continuous * TS / 2))
    euler = export_controller(design, name, TS, method="euler")
    assert same_poles(euler.discrete_poles, 1 + continuous * TS)
    np.testing.assert_array_equal(tustin.exact_poles, euler.exact_poles)
    if name != "pid":   # the integrator's pole at 1 is exact for every method
        assert not same_poles(euler.discrete_poles, tustin.discrete_poles, 1e-6)
        assert euler.pole_error > 1e-4


@pytest.mark.parametrize("name", BUILT_IN)
def test_operation_counts(design, name):
    ops = export_controller(design, name, TS).operations
    discrete, generated = ops["discrete"], ops["generated"]
    # the traced output with the numbers in is one product per non-zero coefficient
    assert generated["command"]["multiplications"] == discrete["output"]["multiplications"]
    assert generated["command"]["additions"] == discrete["output"]["additions"]
    assert generated["state_update"]["additions"] == discrete["state_update"]["additions"]
    assert generated["state_update"]["multiplications"] <= discrete["state_update"]["multiplications"]
    parts = ("output", "state_update", "anti_windup")
    assert generated["total"] == sum(v for part in parts for v in generated[part].values()) + generated["comparisons"]


def test_operation_counts_of_the_paper_controllers(design):
    counts = {n: export_controller(design, n, TS, "zoh", u_max=10.0 if n == "pid" else None,
                                  allow_inaccurate=True).operations["generated"]
              for n in BUILT_IN}
    cfo = counts["cfo"]
    assert cfo["command"] == {"multiplications": 11, "divisions": 0, "additions": 10, "negations": 0, "functions": 0}
    assert cfo["state_update"] == {"multiplications": 32, "additions": 28}
    assert counts["pid"]["state_update"] == {"multiplications": 2, "additions": 2}   # integral += Ts (x_d - x1)
    assert counts["pid"]["comparisons"] == 2 + 2 and cfo["comparisons"] == 0     # saturation + anti-windup
    assert counts["pid"]["anti_windup"] == {"multiplications": 1, "additions": 2}


def test_arguments_are_checked(design):
    with pytest.raises(InputError, match="language"):
        export_controller(design, "cfo", TS, language="fortran")
    with pytest.raises(InputError, match="precision"):
        export_controller(design, "cfo", TS, precision="half")
    with pytest.raises(InputError, match="double precision"):
        export_controller(design, "cfo", TS, language="python", precision="float")
    with pytest.raises(InputError, match="controller"):
        export_controller(design, "nope", TS)
    with pytest.raises(InputError, match="method"):
        export_controller(design, "cfo", TS, method="rk4")
    with pytest.raises(InputError, match="sample_period"):
        export_controller(design, "cfo", 0.0)
    with pytest.raises(InputError, match="u_max"):
        export_controller(design, "cfo", TS, u_max=-1.0)


def test_file_in_place_of_directory_is_an_error(design, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="not a directory"):
        export_controller(design, "cfo", TS, directory=blocker)


def test_no_limit_means_no_saturation_code(design):
    unlimited = export_controller(design, "pid", TS, u_max=None).sources["pid_controller.c"]
    assert "U_MAX" not in unlimited and "anti-windup" not in unlimited
    assert export_controller(design, "pid", TS, u_max=math.inf).sources["pid_controller.c"] == unlimited
    limited = export_controller(design, "pid", TS, u_max=3.0).sources
    assert "#define PID_U_MAX 3.0" in limited["pid_controller.h"] and "anti-windup" in limited["pid_controller.c"]
