"""The generated C: compiles warning-free (double and float), and runs the controller of the Python class."""

import ctypes
import re
import shutil
import subprocess

import export_helpers
import numpy as np
import pytest

import ehss_design
from ehss_design.design import Design
from ehss_design.export import export_controller
from ehss_design.export.closed_loop import run_controller
from ehss_design.model.scenarios import case

TS = 1e-4
BUILT_IN = ("pid", "eso", "cfo", "ladrc")
CC = shutil.which("cc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-shared", "-fPIC"]
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler `cc` on PATH: the generated C is not compiled")


@pytest.fixture(scope="module")
def design():
    return Design.paper()


def compile_c(result, directory, extra=()):
    """Compile the source of ``result`` (written in ``directory``) to a shared library; returns its path."""
    source = next(p for p in result.paths if p.endswith(".c"))
    library = str(directory / f"lib{result.controller}_{result.precision}.so")
    done = subprocess.run([CC, *FLAGS, *extra, "-o", library, source, "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    return library


class CController:
    """The compiled controller through ctypes, with ``step(y, r) -> u`` like the Python class."""

    def __init__(self, library, result):
        name = result.controller
        header = result.sources[f"{name}_controller.h"]
        n = int(re.search(rf"#define {name.upper()}_N_STATES (\d+)", header).group(1))
        real = ctypes.c_float if result.precision == "float" else ctypes.c_double
        fields = [("z", real * max(n, 1)), ("u", real), ("u_raw", real), ("f_hat", real)]
        if "int started;" in header:
            fields.append(("started", ctypes.c_int))
        state_type = type("State", (ctypes.Structure,), {"_fields_": fields})
        lib = ctypes.CDLL(library)
        self._step = getattr(lib, f"{name}_step")
        self._step.restype = real
        self._step.argtypes = [ctypes.POINTER(state_type), ctypes.POINTER(real), ctypes.POINTER(real)]
        self._estimate = getattr(lib, f"{name}_estimate")
        self._estimate.restype = real
        self._estimate.argtypes = [ctypes.POINTER(state_type)]
        self._gains = getattr(lib, f"{name}_gains")
        self.n, self.real, self.lib, self.name = n, real, lib, name
        self.state = state_type()
        getattr(lib, f"{name}_init")(ctypes.byref(self.state))
        self._y, self._r = (real * 3)(), (real * 4)()

    def step(self, y, r):
        self._y[0], self._y[1], self._y[2] = y
        self._r[0], self._r[1], self._r[2], self._r[3] = r
        return self._step(ctypes.byref(self.state), self._y, self._r)

    @property
    def estimate(self):
        return self._estimate(ctypes.byref(self.state))

    @property
    def z(self):
        return list(self.state.z)[:self.n]

    def gains(self, count):
        out = (self.real * max(count, 1))()
        self._gains(out)
        return list(out)[:count]


def python_class(design, name, **options):
    return export_helpers.python_class(export_controller(design, name, TS, language="python", **options))


def test_the_skip_message_names_the_compiler():
    assert "`cc`" in needs_cc.kwargs["reason"]


@needs_cc
@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("name", BUILT_IN)
def test_compiles_warning_free(design, tmp_path, name, precision):
    result = export_controller(design, name, TS, precision=precision, u_max=10.0 if name == "pid" else None,
                               directory=tmp_path)
    assert sorted(p.rsplit("/", 1)[1] for p in result.paths) == [f"{name}_controller.c", f"{name}_controller.h"]
    compile_c(result, tmp_path)
    source = "".join(result.sources.values())
    includes = set(re.findall(r"#include\s*[<\"]([^>\"]+)[>\"]", source))
    assert includes == {"math.h", f"{name}_controller.h"}
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", source)
    assert f"ehss-design {ehss_design.__version__}" in source
    for line in ("Ts = 0.0001 s; discretisation: euler", "Bandwidths:" if name != "pid" else "Gains:",
                 "m = 30.0 kg", f"arithmetic: {precision}"):
        assert line in source


@needs_cc
@pytest.mark.parametrize("name", BUILT_IN)
def test_float_build_has_no_double_arithmetic(design, tmp_path, name):
    """Every constant carries the f suffix: the float build compiles with -Wdouble-promotion -Wfloat-conversion."""
    result = export_controller(design, name, TS, precision="float", u_max=10.0 if name == "pid" else None,
                               directory=tmp_path)
    compile_c(result, tmp_path, extra=["-Wdouble-promotion", "-Wfloat-conversion", "-Wconversion", "-Wshadow"])
    code = re.sub(r"/\*.*?\*/", "", result.sources[f"{name}_controller.c"], flags=re.S)
    literals = re.findall(r"(?<![\w.])(\d+\.\d*(?:e[+-]?\d+)?|\d+e[+-]?\d+)(f?)\b", code)
    assert literals and all(suffix == "f" for _, suffix in literals), [x for x in literals if not x[1]]
    assert "typedef float" in result.sources[f"{name}_controller.h"]


@needs_cc
def test_gains_getter_and_init(design, tmp_path):
    result = export_controller(design, "cfo", TS, directory=tmp_path)
    c = CController(compile_c(result, tmp_path), result)
    gains = design.gains("cfo").values
    assert c.gains(len(gains)) == list(gains.values())
    assert c.z == [0.0] * 4 and c.estimate == 0.0


def _closed_loop(design, tmp_path, name, precision, duration, **options):
    result = export_controller(design, name, TS, precision=precision, directory=tmp_path / precision, **options)
    c = CController(compile_c(result, tmp_path / precision), result)
    return run_controller(c.step, design.plant, case(2), TS, duration), c


@needs_cc
def test_cfo_in_closed_loop_equals_python_class(design, tmp_path, record_property):
    """Case 2, 10 s, Ts = h = 1e-4 s: the compiled CFO-BSMC gives the Python class's run to 1e-12 relative."""
    duration = 10.0
    py = run_controller(python_class(design, "cfo")().step, design.plant, case(2), TS, duration)
    c, controller = _closed_loop(design, tmp_path, "cfo", "double", duration)
    assert len(c.t) == 100001
    du = np.max(np.abs(c.u - py.u)) / np.max(np.abs(py.u))
    dx = np.max(np.abs(c.x1 - py.x1)) / np.max(np.abs(py.x1))
    record_property("c_vs_python_relative_u", float(du))
    record_property("c_vs_python_relative_x1", float(dx))
    print(f"\nC double vs Python over Case 2 (10 s): max relative |du| = {du:.3g}, |dx1| = {dx:.3g}")
    assert du <= 1e-12 and dx <= 1e-12
    assert np.max(np.abs(py.x1 - py.reference[0])) < 1e-3        # and it tracks (the paper's CFO-BSMC)
    assert controller.estimate != 0.0

    # the float build: same controller in single precision; measured, bounded, and really single precision
    f, _ = _closed_loop(design, tmp_path, "cfo", "float", duration)
    dx_f = np.max(np.abs(f.x1 - py.x1))
    du_f = np.max(np.abs(f.u - py.u))
    record_property("float_vs_double_x1_m", float(dx_f))
    record_property("float_vs_double_u_V", float(du_f))
    print(f"C float vs double: max |dx1| = {dx_f:.3g} m ({dx_f / np.max(np.abs(py.x1)):.3g} relative), "
          f"max |du| = {du_f:.3g} V ({du_f / np.max(np.abs(py.u)):.3g} relative)")
    assert 1e-12 < dx_f < 1e-5 and 1e-9 < du_f < 1e-2


@needs_cc
@pytest.mark.parametrize("name", BUILT_IN)
def test_every_controller_in_closed_loop_equals_python_class(design, tmp_path, name):
    """2 s of Case 2, PID with a small valve limit (saturation and anti-windup in C as in Python)."""
    options = {"u_max": 0.5} if name == "pid" else {}
    py_controller = python_class(design, name, **options)()
    py = run_controller(py_controller.step, design.plant, case(2), TS, 2.0)
    c, controller = _closed_loop(design, tmp_path, name, "double", 2.0, **options)
    if name == "pid":
        assert np.mean(np.abs(c.u) == 0.5) > 0.5                  # mostly saturated
    assert np.array_equal(c.u, py.u) or np.max(np.abs(c.u - py.u)) <= 1e-12 * np.max(np.abs(py.u))
    assert np.max(np.abs(c.x1 - py.x1)) <= 1e-12 * np.max(np.abs(py.x1))
    assert controller.z == pytest.approx(py_controller.z, rel=1e-12, abs=1e-300)
    assert controller.estimate == pytest.approx(py_controller.estimate, rel=1e-12, abs=1e-300)
