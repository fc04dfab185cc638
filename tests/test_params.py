import math

import pytest

from ehss_design import InputError, PlantParameters, CFOGains
from ehss_design.model.parameters import Design, load_plant, save_plant, from_mapping


def test_table1_defaults_are_si():
    p = PlantParameters()
    assert p.P_s == 10e6 and p.m == 30.0 and p.beta_e == 7e8


@pytest.mark.parametrize("field", ["m", "V_t", "beta_e", "A", "k_t", "P_s", "C_t", "B"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "x"])
def test_invalid_plant_values_name_the_field(field, bad):
    with pytest.raises(InputError) as info:
        PlantParameters(**{field: bad})
    assert f"plant.{field}" in str(info.value)


def test_toml_round_trip(tmp_path):
    p = PlantParameters(m=12.5, B=100.0)
    save_plant(tmp_path / "p.toml", p)
    assert load_plant(tmp_path / "p.toml") == p


def test_unknown_key_is_an_error(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[plant]\nm = 30\nmass = 3\n")
    with pytest.raises(InputError, match="mass"):
        load_plant(f)


def test_malformed_toml(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[plant\nm = ")
    with pytest.raises(InputError, match="malformed"):
        load_plant(f)


def test_cfo_gain_aliases_and_missing():
    g = from_mapping(CFOGains, {"l1": 1, "l2": 2, "l3": 3, "lambda": 4})
    assert g.lam == 4
    with pytest.raises(InputError, match="lambda"):
        from_mapping(CFOGains, {"l1": 1, "l2": 2, "l3": 3})


def test_design_round_trip(tmp_path):
    d = Design(name="mine", bandwidth=300.0, pattern="equal", extra={"simulation": {"duration": 2.0}})
    d.save(tmp_path / "d.toml")
    assert Design.load(tmp_path / "d.toml") == d
