"""Controllers from a user's own Python files, named by a design file's ``[design] plugins``.

A plugin is a Python file that defines a :class:`~ehss_design.design.registry.Controller`
and calls :func:`~ehss_design.design.registry.register` (see ``examples/my_controller.py``).
It is imported as a module named after the file, once per process, so the
engine can cache its compiled kernel like a built-in one. A plugin whose
controllers were unregistered since (:func:`ehss_design.design.registry.unregister`,
e.g. by a test cleaning up) is run again by the next design that names it, so
its controllers are registered again.
"""

import importlib.util
import sys
from pathlib import Path

from ehss_design.design import registry
from ehss_design.errors import InputError

__all__ = ["load_plugins"]

_LOADED: dict = {}


def load_plugins(paths, base=None) -> list:
    """Import each plugin file once (paths relative to ``base``, the design file's directory); returns the modules.

    A plugin that cannot be found, or that raises while it is imported, is an
    :class:`InputError` naming the file and the error.
    """
    modules = []
    for entry in paths or ():
        path = Path(entry)
        if not path.is_absolute() and base is not None:
            path = Path(base) / path
        path = path.resolve()
        if path in _LOADED and _registered(_LOADED[path]):
            modules.append(_LOADED[path])
            continue
        if not path.is_file() or path.suffix != ".py":
            raise InputError("design.plugins", str(entry), "must name an existing Python file (.py)")
        name = "ehss_design_plugin_" + "".join(c if c.isalnum() else "_" for c in path.stem)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except InputError:
            sys.modules.pop(name, None)
            raise
        except Exception as exc:  # a user's file: say which one and why, in one line
            sys.modules.pop(name, None)
            raise InputError("design.plugins", str(entry), f"failed to load ({type(exc).__name__}: {exc})") from None
        _LOADED[path] = module
        modules.append(module)
    return modules


def _registered(module) -> bool:
    """Whether every controller the plugin ``module`` defines is still registered."""
    defined = [v.name for v in vars(module).values() if isinstance(v, registry.Controller)]
    return all(name in registry.names() for name in defined)
