"""The shape of the public API: docstrings everywhere, the extras the README names.

"Public" is what a module lists in ``__all__``: its functions and classes, and the public
methods and properties of those classes that the module defines.
"""

import functools
import importlib
import inspect
import pkgutil
import types

import numpy as np
import pytest

import ehss_design


def _public_modules():
    for info in pkgutil.walk_packages(ehss_design.__path__, "ehss_design."):
        if not any(part.startswith("_") for part in info.name.split(".")[1:]):
            yield importlib.import_module(info.name)


def _undocumented(module) -> list:
    """``module.name`` (and ``module.Class.member``) of every public object without a docstring."""
    out = []
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name, None)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        if not inspect.getdoc(obj):
            out.append(f"{module.__name__}.{name}")
        if inspect.isclass(obj) and obj.__module__ == module.__name__:
            for member, value in vars(obj).items():
                if member.startswith("_"):
                    continue
                if isinstance(value, property):
                    documented = inspect.getdoc(value)
                elif inspect.isfunction(value):
                    documented = inspect.getdoc(getattr(obj, member))  # inherited docstrings count
                else:
                    continue
                if not documented:
                    out.append(f"{module.__name__}.{name}.{member}")
    return out


def test_undocumented_helper_can_fail():
    module = types.ModuleType("fake")
    exec("def documented():\n    'Yes.'\n\ndef bare():\n    pass\n\n"
         "class Thing:\n    'A thing.'\n    def method(self):\n        pass\n"
         "    @property\n    def size(self):\n        return 1\n"
         "    def fine(self):\n        'Fine.'\n", module.__dict__)
    for value in vars(module).values():
        if inspect.isclass(value):
            value.__module__ = "fake"
    module.__all__ = ["documented", "bare", "Thing"]
    assert _undocumented(module) == ["fake.bare", "fake.Thing.method", "fake.Thing.size"]


def test_every_public_function_class_and_method_has_a_docstring():
    missing = [name for module in _public_modules() for name in _undocumented(module)]
    assert not missing, "no docstring (they vanish from the API pages): " + ", ".join(missing)


def test_to_pandas_gives_the_time_histories():
    """``pip install "ehss-design[pandas]"`` (in the test extra): the run as a DataFrame, one column a signal."""
    pandas = pytest.importorskip("pandas")
    from ehss_design.design import Design
    from ehss_design.simulation import engine_options, simulate

    design = Design.paper()
    run = simulate(design, "pid", "case2", options=engine_options(design, duration=0.05))
    frame = run.to_pandas()
    assert isinstance(frame, pandas.DataFrame) and len(frame) == run.time.size
    np.testing.assert_array_equal(frame["time"].to_numpy(), run.time)
    np.testing.assert_array_equal(frame["x1"].to_numpy(), run.position)
    np.testing.assert_array_equal(frame["u"].to_numpy(), run.control)


# ----------------------------------------------------------------------------- one API shape

#: The computing entry points: what the README, the guides and the CLI call for a design. Each takes the
#: Design first (plus explicit options). The lower-level functions of the layers take what they compute
#: on (gains, a transfer function, a plant) and are listed in the API pages as such.
ENTRY_POINTS = (
    "ehss_design.analysis.closed_loop.analyze_closed_loop", "ehss_design.analysis.closed_loop.analyze_all",
    "ehss_design.analysis.closed_loop.designed_eigenvalues", "ehss_design.analysis.closed_loop.linearized_plant",
    "ehss_design.analysis.closed_loop.linearized_loop", "ehss_design.analysis.sampled.sampled_loop",
    "ehss_design.analysis.tracking.analyze_observers", "ehss_design.simulation.simulate",
    "ehss_design.simulation.simulate_all", "ehss_design.simulation.engine_options",
    "ehss_design.design.discrete.discretize", "ehss_design.design.loops.closed_loop",
    "ehss_design.design.loops.open_loop_at_input", "ehss_design.export.export_controller",
    "ehss_design.presentation.report.build_report",
)


def _resolve(path):
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


@pytest.mark.parametrize("path", ENTRY_POINTS)
def test_every_entry_point_takes_a_design_first(path):
    parameters = list(inspect.signature(_resolve(path)).parameters.values())
    assert parameters and parameters[0].name == "design", path


def test_design_data_are_properties_and_computations_methods():
    from ehss_design.design import Design

    for name in ("name", "plant", "controller", "observer_bandwidth", "nominal_model", "scenarios",
                 "scenario_names", "tracking_bandwidth", "is_paper"):
        assert isinstance(inspect.getattr_static(Design, name), (property, functools.cached_property)), name
    for name in ("gains", "table", "scenario", "with_values", "save", "load", "paper"):
        assert callable(getattr(Design, name)), name


def test_old_names_keep_working_with_a_deprecation_warning():
    from ehss_design.design import Design
    from ehss_design.design.discrete import discretize

    design = Design.paper()
    with pytest.warns(DeprecationWarning, match="design.nominal_model"):
        assert design.nominal_model() == design.nominal_model
    with pytest.warns(DeprecationWarning, match="design.scenario_names"):
        assert design.scenario_names() == design.scenario_names == ("case1", "case2")
    new = discretize(design, "cfo", 1e-4, "zoh")
    with pytest.warns(DeprecationWarning, match="discretize"):
        old = discretize("cfo", design.gains("cfo"), design.nominal_model, 1e-4, "zoh")
    np.testing.assert_array_equal(old.Ad, new.Ad)
    np.testing.assert_array_equal(old.Bd, new.Bd)


_OLD_SIMULATE_MODULE = """
import warnings
import ehss_design.simulation as package
from ehss_design.simulation import runs
assert package.simulate is runs.simulate and runs.__name__ == "ehss_design.simulation.runs"
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from ehss_design.simulation.simulate import SimulationResult, check_load, engine_options, simulate
assert [w.category for w in caught] == [DeprecationWarning], caught
assert "ehss_design.simulation.runs" in str(caught[0].message) and caught[0].filename == "<string>"
assert (simulate, engine_options, check_load, SimulationResult) == (runs.simulate, runs.engine_options,
                                                                    runs.check_load, runs.SimulationResult)
runs.simulate = lambda *args, **kwargs: ("ran", args, kwargs)   # the old package attribute still calls it
assert package.simulate("design", "cfo") == ("ran", ("design", "cfo"), {})
print("ok")
"""


def test_the_old_simulate_module_path_warns_and_gives_the_same_objects():
    """``ehss_design.simulation.simulate`` is the function; the module that had that name is ``runs``, its old
    path a deprecated alias (a fresh interpreter: importing it rebinds the package attribute)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    assert not (root / "ehss_design" / "simulation" / "simulate.py").exists()
    done = subprocess.run([sys.executable, "-c", _OLD_SIMULATE_MODULE], capture_output=True, text=True, timeout=300,
                          cwd=root)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-3000:]


def test_the_closed_loop_exposes_the_exact_loop_as_loop():
    """``res.loop`` is the transfer function python-control users should evaluate (no state-space trap)."""
    import control

    from ehss_design.analysis.closed_loop import analyze_closed_loop
    from ehss_design.design import Design

    result = analyze_closed_loop(Design.paper(), "pid", sampling=False)
    assert isinstance(result.loop, control.TransferFunction) and result.loop is result.margins.loop
    assert isinstance(result.loop_state_space, control.StateSpace)


def test_gains_from_a_bandwidth_are_one_type_for_every_controller():
    """``gains_from_bandwidth(design, controller, w)``: ControllerGains for each registered controller, with
    the values of that controller's own rule (bsmc, pid and ladrc modules, called directly)."""
    from ehss_design.design import ControllerGains, Design, bsmc, gains_from_bandwidth, ladrc, pid, registry

    design = Design.paper()
    for name in registry.names():
        gains = gains_from_bandwidth(design, name, 40.0)
        assert type(gains) is ControllerGains and gains.controller == name, name
        assert gains.provenance["law"]["bandwidth"] == 40.0, name
    for name in ("cfo", "eso"):
        law = gains_from_bandwidth(design, name, 40.0).values
        assert {k: law[k] for k in bsmc.BSMCGains.__dataclass_fields__} == bsmc.gains_from_bandwidth(40.0).to_dict()
    assert gains_from_bandwidth(design, "pid", 40.0).values == pid.gains_from_bandwidth(40.0, design.plant)[0].to_dict()
    assert gains_from_bandwidth(design, "ladrc", 40.0).values == ladrc.gains(
        ladrc.default_observer_bandwidth(design), 40.0, 3, design.nominal_model.R2)


def test_numeric_vectors_are_read_only_numpy_arrays_and_lists_in_to_dict():
    """Eigenvalues, poles, margins and roots are numpy arrays on the results, JSON lists in ``to_dict()``."""
    import dataclasses
    import json

    from ehss_design.analysis.closed_loop import analyze_closed_loop
    from ehss_design.design import Design
    from ehss_design.design.bsmc import PAPER_GAINS, theorem2
    from ehss_design.design.discrete import discretize
    from ehss_design.design.observers import cfo_gains, check_stability

    design = Design.paper()
    loop = analyze_closed_loop(design, "cfo", sampling=False)
    check = analyze_closed_loop(design, "cfo", sampling=("zoh",)).sampling["zoh"]
    from ehss_design.analysis.tracking import analyze_observer

    tracking = analyze_observer(cfo_gains(design.observer_bandwidth), simulate=False)
    m = loop.margins
    stability = check_stability(cfo_gains(design.observer_bandwidth))
    discrete = discretize(design, "cfo", 1e-4, "zoh")
    vectors = {"eigenvalues": loop.eigenvalues, "designed_eigenvalues": loop.designed_eigenvalues,
               "gain_crossover_frequencies": m.gain_crossover_frequencies, "phase_margins_deg": m.phase_margins_deg,
               "phase_crossover_frequencies": m.phase_crossover_frequencies, "gain_margins": m.gain_margins,
               "axis_poles": m.axis_poles, "roots": stability.roots, "coefficients": stability.coefficients,
               "routh_first_column": stability.routh_first_column, "continuous_poles": discrete.continuous_poles,
               "discrete_poles": discrete.discrete_poles, "exact_poles": discrete.exact_poles,
               "error_eigenvalues": theorem2(PAPER_GAINS).error_eigenvalues, "periods": check.periods,
               "spectral_radius": check.spectral_radius, "sampled_phase_margin_deg": check.phase_margin_deg,
               "steady_state_error": tracking.steady_state_error,
               "static_error_constants": tracking.static_error_constants}
    for name, vector in vectors.items():
        assert isinstance(vector, np.ndarray) and vector.ndim == 1 and vector.dtype.kind in "fc", name
        assert not vector.flags.writeable, name
    assert loop.eigenvalues.dtype.kind == "c" and len(loop.eigenvalues) == len(loop.to_dict()["eigenvalues"])
    data = loop.to_dict()
    assert isinstance(data["eigenvalues"], list) and all(len(z) == 2 for z in data["eigenvalues"])
    np.testing.assert_allclose([complex(*z) for z in data["eigenvalues"]], loop.eigenvalues, rtol=1e-12)
    assert isinstance(data["margins"]["phase_margins_deg"], list)
    json.dumps(data, allow_nan=True)
    # results with arrays still compare: equal to themselves, different when a vector differs
    assert m == dataclasses.replace(m) and stability == dataclasses.replace(stability)
    assert m != dataclasses.replace(m, phase_margins_deg=m.phase_margins_deg + 1.0)
    assert discrete != dataclasses.replace(discrete, exact_poles=discrete.exact_poles[:-1])
