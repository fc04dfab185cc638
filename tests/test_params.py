"""Plant parameters (Table 1): SI defaults, validated ranges, the [plant] table of a design file."""

import math

import pytest

from ehss_design import InputError, PlantParameters
from ehss_design.design import Design, registry
from ehss_design.design.observers import CFOGains
from ehss_design.design.registry import ControllerGains


def test_table1_defaults_are_si():
    p = PlantParameters()
    assert p.P_s == 10e6 and p.m == 30.0 and p.beta_e == 7e8
    assert p.stroke == 0.2 and p.force_capacity == pytest.approx(10e6 * 9.047e-4)


_ZERO_ALLOWED = {"C_t", "B"}   # leakage and friction may be 0 (low_inclusive)


@pytest.mark.parametrize("field", ["m", "V_t", "beta_e", "A", "k_t", "P_s", "C_t", "B", "stroke"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x"])
def test_invalid_plant_values_name_the_field(field, bad):
    if field in _ZERO_ALLOWED and bad == 0.0:
        assert getattr(PlantParameters(**{field: bad}), field) == 0.0
        return
    with pytest.raises(InputError) as info:
        PlantParameters(**{field: bad})
    assert f"plant.{field}" in str(info.value)


@pytest.mark.parametrize("field", ["m", "V_t", "beta_e", "A", "k_t", "P_s", "C_t", "B", "stroke"])
def test_values_above_the_range_are_refused_with_the_limit(field):
    meta = {f["name"]: f for f in PlantParameters.describe()}[field]
    with pytest.raises(InputError) as info:
        PlantParameters(**{field: meta["high"] * 2})
    assert info.value.field == f"plant.{field}" and f"<= {meta['high']:g}" in info.value.reason


def test_toml_round_trip(tmp_path):
    p = PlantParameters(m=12.5, B=100.0)
    design = Design.paper().with_values({"plant.m": 12.5, "plant.B": 100.0})
    design.save(tmp_path / "p.toml")
    assert Design.load(tmp_path / "p.toml").plant == p
    assert PlantParameters.from_mapping(p.to_dict()) == p


def test_unknown_key_is_an_error(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[plant]\nm = 30\nmass = 3\n")
    with pytest.raises(InputError, match="mass"):
        Design.load(f)
    with pytest.raises(InputError, match="mass"):
        PlantParameters.from_mapping({"m": 30, "mass": 3})


def test_malformed_toml(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[plant\nm = ")
    with pytest.raises(InputError, match="malformed"):
        Design.load(f)


def test_cfo_filter_gain_alias_and_missing():
    """The paper's lambda is CFOGains.filter_gain (``lam`` reads it); a missing gain names it."""
    g = CFOGains(l1=1, l2=2, l3=3, filter_gain=4)
    assert g.lam == 4 and g.to_dict()["filter_gain"] == 4
    cfo = registry.get("cfo")
    values = {**g.to_dict(), "k1": 1, "k2": 1, "k3": 1, "c1": 1, "c2": 1}
    del values["filter_gain"]
    with pytest.raises(InputError, match="filter_gain"):
        ControllerGains.build(cfo, values)


def test_design_round_trip(tmp_path):
    d = Design.from_dict({"design": {"name": "mine"}, "observer": {"bandwidth": 300.0, "pattern": "equal"},
                          "simulation": {"duration": 2.0}})
    d.save(tmp_path / "d.toml")
    loaded = Design.load(tmp_path / "d.toml")
    assert loaded == d and loaded.name == "mine" and loaded.table("simulation")["duration"] == 2.0
