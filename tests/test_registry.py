"""The controller registry: one definition per controller, read by every layer."""

import pytest

from ehss_design.design import Design, loops, registry
from ehss_design.errors import InputError
from ehss_design.model.scenarios import case
from ehss_design.simulation import engine, reference

DESIGN = Design.paper()


def test_another_controllers_gains_are_refused_everywhere():
    """ESO-BSMC's gains given to CFO-BSMC: an InputError naming both, in the engine, the reference and
    the python-control block (it was a KeyError: an "internal error" on the command line)."""
    eso = DESIGN.gains("eso")
    options = engine.EngineOptions(duration=0.01)
    calls = [lambda: engine.run(case(2), "cfo", eso, DESIGN.plant, options=options),
             lambda: reference.reference_rhs(case(2), "cfo", eso, DESIGN.plant),
             lambda: loops.controller_system("cfo", eso, DESIGN.nominal_model())]
    for call in calls:
        with pytest.raises(InputError, match="gains") as info:
            call()
        assert "'eso'" in info.value.reason and "'cfo'" in info.value.reason
    again = registry.ControllerGains.build(registry.get("eso"), eso)
    assert again == eso and again.provenance == eso.provenance
