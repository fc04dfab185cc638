"""Controllers from a user's own Python files, named by a design file's ``[design] plugins``.

A plugin is a Python file that defines a :class:`~ehss_design.design.registry.Controller`
and calls :func:`~ehss_design.design.registry.register` (see ``examples/my_controller.py``).
It is imported as a module named after the file, once per process, so the
engine can cache its compiled kernel like a built-in one. A plugin whose
controllers were unregistered since (:func:`ehss_design.design.registry.unregister`,
e.g. by a test cleaning up) is run again by the next design that names it, so
its controllers are registered again.

A design file is data that users pass to each other, so it runs no code unless
the user allows it: ``allow=True`` (the command line's ``--allow-plugins``) or
the environment variable :data:`ALLOW_ENV` set to ``1``. Without that, a design
that would run a plugin file is refused with an :class:`InputError` that names
the file and both ways to allow it. A plugin already imported in this process
(with consent) is not run again, so it needs no second consent.

While a plugin is imported its output goes to stderr (stdout carries the
commands' ``--json`` answer), a standard stream it closes or replaces is
restored afterwards, and anything it raises -- ``SystemExit`` included -- is an
:class:`InputError` naming the file.
"""

import contextlib
import importlib.util
import io
import os
import sys
from pathlib import Path

from ehss_design.design import registry
from ehss_design.errors import InputError

__all__ = ["load_plugins", "plugins_allowed", "plugin_path", "ALLOW_ENV", "ALLOW_OPTION"]

#: The environment variable that allows design files to run their plugins (value ``1``).
ALLOW_ENV = "EHSS_DESIGN_ALLOW_PLUGINS"
#: The command-line option that allows them for one command.
ALLOW_OPTION = "--allow-plugins"

_LOADED: dict = {}


def plugins_allowed(allow=None) -> bool:
    """Whether plugins may run: ``allow`` when given, else whether :data:`ALLOW_ENV` is ``1`` (or true/yes)."""
    if allow is not None:
        return bool(allow)
    return os.environ.get(ALLOW_ENV, "").strip().lower() in ("1", "true", "yes")


def plugin_path(entry, base) -> Path:
    """The absolute path of plugin ``entry`` (relative to ``base``, the design file's folder, when relative)."""
    path = Path(entry)
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    return path.resolve()


def load_plugins(paths, base=None, allow=None, field: str = "design.plugins") -> list:
    """Import each plugin file once (paths relative to ``base``, the design file's directory); returns the modules.

    Every file is checked (an existing regular ``.py`` file) before any runs.
    A file that has to run needs consent (:func:`plugins_allowed` of ``allow``);
    without it nothing runs and the :class:`InputError` says how to allow it. A
    plugin that raises while it is imported (``SystemExit`` included) is an
    :class:`InputError` naming the file and the error.
    """
    entries = [(entry, plugin_path(entry, base)) for entry in (paths or ())]
    for entry, path in entries:
        if not path.is_file() or path.suffix != ".py":
            raise InputError(field, str(entry), "must name an existing Python file (.py)")
    to_run = [(entry, path) for entry, path in entries if not (path in _LOADED and _registered(_LOADED[path]))]
    if to_run and not plugins_allowed(allow):
        entry, path = to_run[0]
        raise InputError(field, str(entry), f"would run the Python file {path}; a design file runs code only when "
                                            f"you allow it: {ALLOW_OPTION}, or {ALLOW_ENV}=1 "
                                            "(only for files you trust)")
    for entry, path in to_run:
        name = "ehss_design_plugin_" + "".join(c if c.isalnum() else "_" for c in path.stem)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            with _guarded_streams():
                spec.loader.exec_module(module)
        except InputError:
            sys.modules.pop(name, None)
            raise
        except (Exception, SystemExit) as exc:  # a user's file: say which one and why, in one line
            sys.modules.pop(name, None)
            raise InputError(field, str(entry), f"failed to load ({type(exc).__name__}: {exc})") from None
        _LOADED[path] = module
    return [_LOADED[path] for _, path in entries]


def _registered(module) -> bool:
    """Whether every controller the plugin ``module`` defines is still registered."""
    defined = [v.name for v in vars(module).values() if isinstance(v, registry.Controller)]
    return all(name in registry.names() for name in defined)


@contextlib.contextmanager
def _guarded_streams():
    """Run a plugin with its prints on stderr; afterwards the standard streams are the ones before, usable."""
    saved = {name: getattr(sys, name) for name in ("stdin", "stdout", "stderr")}
    descriptors = {}
    for name, stream in saved.items():
        try:
            descriptors[name] = stream.fileno()
        except (AttributeError, ValueError, OSError, io.UnsupportedOperation):
            descriptors[name] = None
    try:
        with contextlib.redirect_stdout(saved["stderr"]):
            yield
    finally:
        for name, stream in saved.items():
            setattr(sys, name, _reopened(stream, descriptors[name], "r" if name == "stdin" else "w"))


def _reopened(stream, descriptor, mode):
    """``stream`` itself, or a new one on the same file descriptor when the plugin closed it."""
    if stream is None or not getattr(stream, "closed", False) or descriptor is None:
        return stream
    try:
        return open(descriptor, mode, encoding=getattr(stream, "encoding", None),
                    errors=getattr(stream, "errors", None), closefd=False, buffering=1 if mode == "w" else -1)
    except (OSError, ValueError):
        return stream
