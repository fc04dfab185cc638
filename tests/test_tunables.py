"""The controllers' free design parameters (``Controller.tunables``): declared once, and each one moves the design.

Every declared key is a design-file key that ``Design.with_values`` accepts across the
declared range, it changes the gains the controller designs, and ``tunable_values`` reads
back what was set; the bandwidths are checked against the closed forms of the placements
(the BSMC's slowest tracking pole, LADRC's (s + w)^n, the PID's velocity-gain rule).
"""

import math

import numpy as np
import pytest

from ehss_design.design import Design, registry
from ehss_design.design.bsmc import tracking_poles, BSMCGains, LAW_GAINS
from ehss_design.design.pid import plant_velocity_model
from ehss_design.design.registry import Controller, Tunable
from ehss_design.errors import InputError
from ehss_design.model.schema import OBSERVER

PRESS = Design.load("examples/press.toml")
BUILT_IN = ("cfo", "eso", "pid", "ladrc")


def _set(design, controller, tunable, value):
    """``design`` with ``tunable`` at ``value``, a tunable it must stay below at its upper bound, one below it at its lower."""
    values = {tunable.key: value}
    for other in registry.tunables(controller):
        if other.key == tunable.below:
            values[other.key] = other.upper
        elif other.below == tunable.key:
            values[other.key] = other.lower
    return design.with_values(values)


def test_the_built_in_controllers_declare_their_bandwidths_and_ratios():
    assert {name: [t.key for t in registry.tunables(name)] for name in BUILT_IN} == {
        "cfo": ["observer.bandwidth", "bsmc.bandwidth"],
        "eso": ["observer.bandwidth", "bsmc.bandwidth"],
        "pid": ["pid.bandwidth", "pid.integral_ratio"],
        "ladrc": ["ladrc.observer_bandwidth", "ladrc.bandwidth"],
    }
    for name in registry.names():
        for t in registry.tunables(name):
            assert t.to_dict()["key"] == t.key and t.lower < t.upper


@pytest.mark.parametrize("name", BUILT_IN)
def test_each_tunable_is_accepted_over_its_range_and_moves_the_gains(name):
    for tunable in registry.tunables(name):
        ends = [_set(PRESS, name, tunable, v) for v in (tunable.lower, tunable.upper)]
        gains = [d.gains(name).values for d in ends]
        assert gains[0] != gains[1], tunable.key
        mid = math.sqrt(tunable.lower * tunable.upper) if tunable.scale == "log" else (tunable.lower + tunable.upper) / 2
        assert registry.tunable_values(name, _set(PRESS, name, tunable, mid))[tunable.key] == pytest.approx(mid)


@pytest.mark.parametrize("name", ["cfo", "eso"])
def test_the_bsmc_tracking_bandwidth_is_the_slowest_tracking_pole(name):
    design = PRESS.with_values({"bsmc.bandwidth": 55.0, "observer.bandwidth": 700.0})
    gains = design.gains(name).values
    poles = tracking_poles(BSMCGains(**{k: gains[k] for k in LAW_GAINS}))
    assert min(abs(p) for p in poles) == pytest.approx(55.0, rel=1e-9)
    assert gains[{"cfo": "l1", "eso": "le1"}[name]] == pytest.approx(10 * 700.0, rel=1e-12)   # eq (22): l1 = 10 w


def test_ladrc_bandwidths_place_equal_poles():
    gains = PRESS.with_values({"ladrc.observer_bandwidth": 900.0, "ladrc.bandwidth": 70.0}).gains("ladrc").values
    np.testing.assert_allclose(np.roots([1, gains["beta1"], gains["beta2"], gains["beta3"], gains["beta4"]]),
                               -900.0, rtol=2e-3)      # a quadruple root: the computed roots spread as eps^(1/4)
    np.testing.assert_allclose([gains["kp"], gains["kv"], gains["ka"]], [70.0 ** 3, 3 * 70.0 ** 2, 3 * 70.0],
                               rtol=1e-12)


def test_pid_tunables_follow_the_velocity_gain_rule():
    model = plant_velocity_model(PRESS.plant)
    w = 0.5 * model["damping_ratio"] * model["natural_frequency"]          # below the cap
    gains = PRESS.with_values({"pid.bandwidth": w, "pid.integral_ratio": 8.0}).gains("pid").values
    assert gains["kp"] == pytest.approx(w / model["velocity_gain"], rel=1e-12)
    assert gains["ki"] == pytest.approx(gains["kp"] * w / 8.0, rel=1e-12)


def test_values_in_a_design_come_from_the_file_or_the_gains_provenance():
    assert registry.tunable_values("cfo", PRESS) == {"observer.bandwidth": 300.0, "bsmc.bandwidth": 30.0}
    paper = Design.paper()          # explicit BSMC and PID gains: no bandwidths, no ratio
    assert registry.tunable_values("cfo", paper) == {"observer.bandwidth": 450.0, "bsmc.bandwidth": None}
    assert registry.tunable_values("pid", paper) == {"pid.bandwidth": None, "pid.integral_ratio": None}
    derived = paper.with_values({"observer.bandwidth": 600.0, "ladrc.observer_bandwidth": 600.0})
    assert registry.tunable_values("ladrc", derived)["ladrc.bandwidth"] == pytest.approx(60.0)   # a tenth


def test_a_tunable_bounds_clip_and_copy():
    t = Tunable("pid.integral_ratio", "ratio", "", 1.0, 100.0, scale="linear")
    assert (t.clip(0.5), t.clip(200.0), t.clip(7.0)) == (1.0, 100.0, 7.0)
    assert t.with_bounds(upper=20.0).upper == 20.0 and t.with_bounds(lower=2.0).lower == 2.0
    n = Tunable("ladrc.bandwidth", "order", "", 1, 5, scale="linear", kind="int")
    assert n.clip(3.4) == 3 and isinstance(n.lower, int)
    with pytest.raises(InputError, match="must exceed"):
        t.with_bounds(lower=200.0)


@pytest.mark.parametrize("args, field", [
    (dict(key="bandwidth"), "tunable.key"),
    (dict(key="observer.band.width"), "tunable.key"),
    (dict(scale="cubic"), "tunable observer.bandwidth.scale"),
    (dict(kind="complex"), "tunable observer.bandwidth.kind"),
    (dict(lower=0.0), "tunable observer.bandwidth.lower"),
    (dict(lower=math.inf), "tunable observer.bandwidth.lower"),
    (dict(lower=5.0, upper=5.0), "tunable observer.bandwidth.upper"),
])
def test_bad_tunables_are_refused(args, field):
    fields = {**dict(key="observer.bandwidth", label="w", unit="rad/s", lower=1.0, upper=10.0), **args}
    with pytest.raises(InputError) as info:
        Tunable(**fields)
    assert info.value.field == field


def _controller(*tunables):
    return Controller(name="zz_tunable", label="T", description="a test controller", states=(), gain_names=("k",),
                      output=lambda z, y, r, g, m: (g.k * (r.x_d - y.x1), 0.0), rates=lambda z, y, r, u, g, m: (),
                      design_gains=lambda design: ({"k": 1.0}, {}), tables=(OBSERVER,), tunables=tunables)


@pytest.mark.parametrize("tunables, match", [
    ((Tunable("bsmc.bandwidth", "w", "rad/s", 1.0, 10.0),), "not one of the controller's"),
    ((Tunable("observer.speed", "w", "rad/s", 1.0, 10.0),), "not a key of"),
    ((Tunable("observer.pattern", "p", "", 1.0, 10.0),), "not a number"),
    ((Tunable("observer.bandwidth", "w", "rad/s", 1.0, 10.0, below="observer.bandwidth"),), "another tunable"),
    ((Tunable("observer.bandwidth", "w", "rad/s", 1.0, 10.0),) * 2, "twice"),
    (("observer.bandwidth",), "must be Tunable"),
])
def test_a_controllers_tunables_must_be_keys_of_its_own_tables(tunables, match):
    with pytest.raises(InputError, match=match):
        _controller(*tunables)
    assert _controller(Tunable("observer.bandwidth", "w", "rad/s", 1.0, 10.0)).tunables[0].key == "observer.bandwidth"
