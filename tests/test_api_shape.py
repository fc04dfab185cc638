"""The shape of the public API: docstrings everywhere, the extras the README names.

"Public" is what a module lists in ``__all__``: its functions and classes, and the public
methods and properties of those classes that the module defines.
"""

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
