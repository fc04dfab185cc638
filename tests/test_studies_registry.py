"""Sweeps take their controllers from the registry: a controller registered by a test is swept like the rest."""

import pytest

from ehss_design.design import Design, registry
from ehss_design.errors import InputError
from ehss_design.model.schema import Key, Table
from ehss_design.simulation import engine
from ehss_design.studies import sweep as sw

NAME = "ptest"
TABLE = Table(NAME, "a proportional controller for the tests", (
    Key("gain", "number", "proportional gain", "V/m", 400.0, 0.0, 1e9),
    Key("bias", "number", "constant command added", "V", 0.0, -10.0, 10.0, True),
))


def output(z, y, r, g, m):
    return g.kp * (r.x_d - y.x1) + g.bias, 0.0


def rates(z, y, r, u, g, m):
    return ()


def design_gains(design):
    table = design.table(NAME)
    return {"kp": table["gain"], "bias": table["bias"]}, {"law": {"method": "explicit", "table": NAME}}


@pytest.fixture
def ptest():
    controller = registry.register(registry.Controller(
        name=NAME, label="P (test)", description="proportional test controller", states=(),
        gain_names=("kp", "bias"), output=output, rates=rates, design_gains=design_gains, tables=(TABLE,),
        estimates_disturbance=False, order=1000))
    try:
        yield controller
    finally:
        registry.unregister(NAME)


def test_a_registered_controller_is_swept_and_its_runs_are_engine_runs(ptest):
    spec = sw.SweepSpec.from_design(Design.paper(), controllers="all", bandwidth=[300.0, 450.0],
                                    gains={"gain": [200.0, 400.0]}, duration=0.2, margins=False,
                                    uncertainty={"m": "uniform:10%"}, draws=2)
    assert spec.controllers == registry.names() and NAME in spec.controllers
    assert [a.key for a in spec.axes] == ["observer.bandwidth", "ptest.gain"]
    points = spec.points(NAME)
    # the test controller ignores the observer bandwidth; the others ignore its gain
    assert [p.grid for p in points] == [{"observer.bandwidth": None, "ptest.gain": 200.0},
                                        {"observer.bandwidth": None, "ptest.gain": 400.0}]
    assert all(p.grid["ptest.gain"] is None for c in spec.controllers if c != NAME for p in spec.points(c))
    result = sw.run_sweep(spec, quiet=True)
    assert result.complete
    rows = [r for r in result.rows if r["controller"] == NAME]
    assert len(rows) == 4 and {g.controller for g in result.summary} == set(registry.names())
    options = engine.EngineOptions(duration=0.2)
    for row in rows:
        plant = spec.design.plant.replace(**row["plant"])
        direct = engine.run(spec.scenario_object, NAME, {"kp": row["grid"]["ptest.gain"], "bias": 0.0}, plant,
                            nominal=spec.design.plant, options=options)
        e = direct.column("x1") - direct.reference[0]
        assert row["status"] == "ok" and row["estimation_rms"] is None
        assert row["max_abs_error"] == pytest.approx(abs(e).max(), rel=1e-12)
        assert row["control_peak"] == pytest.approx(abs(direct.column("u")).max(), rel=1e-12)


def test_plain_gain_keys_of_a_registered_table_and_ambiguity(ptest):
    assert sw.resolve_gain_key("gain") == "ptest.gain"
    assert sw.resolve_gain_key("bias") == "ptest.bias"
    spec = sw.SweepSpec.from_design(Design.paper(), controllers=[NAME], gains={"bias": "-1:1:3"}, duration=0.05,
                                    margins=False)
    assert [p.gains.values["bias"] for p in spec.points(NAME)] == [-1.0, 0.0, 1.0]
    with pytest.raises(InputError, match="ptest.bias"):
        sw.SweepSpec.from_design(Design.paper(), controllers=[NAME], gains={"bias": [-20, 0]})


def test_an_unregistered_controller_is_refused_with_the_known_ones(ptest):
    with pytest.raises(InputError, match=NAME):
        sw.SweepSpec.from_design(Design.paper(), controllers=["nope"])
