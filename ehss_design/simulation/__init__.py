"""Simulation layer: the compiled engine generated from the controller registry, its scipy reference, metrics.

``simulate(design, controller, scenario)`` and ``simulate_all(design, scenario)``
are the entry points, ``engine_options(design, duration=...)`` their options (:mod:`ehss_design.simulation.runs`);
:mod:`~ehss_design.simulation.engine` holds the single-run and batch API.

``ehss_design.simulation.simulate`` is the function. The module that held it was
also called ``simulate`` until 0.2; it is :mod:`ehss_design.simulation.runs`
now. ``import ehss_design.simulation.simulate`` (and ``from
ehss_design.simulation.simulate import ...``) still works for one release with a
:class:`DeprecationWarning`: it gives a module with the same objects, callable as
the function, so ``ehss_design.simulation.simulate(...)`` keeps working after it.
"""

import importlib.abc
import importlib.util
import sys
import types
import warnings

from ehss_design.simulation import runs
from ehss_design.simulation.runs import SimulationResult, SimulationSet, engine_options, simulate, simulate_all

__all__ = ["SimulationResult", "SimulationSet", "engine_options", "simulate", "simulate_all"]

_OLD_MODULE = __name__ + ".simulate"


class _CallableModule(types.ModuleType):
    """The deprecated module path: :mod:`~ehss_design.simulation.runs`'s names, callable as ``simulate``."""

    def __call__(self, *args, **kwargs):
        """Run :func:`ehss_design.simulation.runs.simulate`."""
        return runs.simulate(*args, **kwargs)


class _OldModulePath(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``ehss_design.simulation.simulate`` (no file has that name) and warns once it is imported."""

    def find_spec(self, fullname, path, target=None):
        return importlib.util.spec_from_loader(fullname, self) if fullname == _OLD_MODULE else None

    def create_module(self, spec):
        return _CallableModule(spec.name, runs.__doc__)

    def exec_module(self, module):
        warnings.warn(f"the module {_OLD_MODULE} is deprecated: import simulate, simulate_all and engine_options "
                      f"from {__name__}, the rest from {runs.__name__}", DeprecationWarning, stacklevel=2)
        module.__dict__.update({name: value for name, value in vars(runs).items() if not name.startswith("__")})
        module.__all__ = list(runs.__all__)


if not any(isinstance(finder, _OldModulePath) for finder in sys.meta_path):
    sys.meta_path.append(_OldModulePath())
