"""Helpers shared by the export tests: the generated Python class, and a DiscreteController as a step function."""

import types


def load(result):
    """The generated module of an ExportResult (Python), executed in a fresh module object."""
    (name, source), = result.sources.items()
    module = types.ModuleType(name[:-3])
    exec(compile(source, name, "exec"), module.__dict__)
    return module


def controller_class(module):
    """The one ``...Controller`` class a generated module defines."""
    (cls,) = [v for k, v in vars(module).items() if k.endswith("Controller") and isinstance(v, type)]
    return cls


def python_class(result):
    """The controller class of an ExportResult (Python)."""
    return controller_class(load(result))


def dc_step_function(dc):
    """``step(y, r) -> u`` of a DiscreteController (its own state), for run_controller."""
    memory = {"z": None}

    def step(y, r):
        if memory["z"] is None:
            memory["z"] = dc.initial_state(y, r)
        u, _, _, memory["z"] = dc.step(memory["z"], y, r)
        return u

    return step
