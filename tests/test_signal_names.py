"""One spelling per signal: the reference is ``x_d`` (and ``dx_d, ddx_d, dddx_d``) in the design file, the
controllers' ``r``, the python-control signal names, the scenario signals, the JSON and the exported code; the
0.2 names (``xd`` ...) keep working for one release with a DeprecationWarning where users could have used them."""

import math
import warnings

import numpy as np
import pytest

from ehss_design.design import Design, registry
from ehss_design.design.loops import CLOSED_LOOP_INPUTS, closed_loop
from ehss_design.model.scenarios import OLD_SIGNAL_NAMES, SIGNALS, case

NEW = ("x_d", "dx_d", "ddx_d", "dddx_d")


def test_the_reference_fields_are_x_d_and_the_old_names_warn():
    assert registry.Reference._fields == registry.REFERENCES == NEW
    r = registry.Reference(0.1, 0.2, 0.3, 0.4)
    assert (r.x_d, r.dx_d, r.ddx_d, r.dddx_d) == (0.1, 0.2, 0.3, 0.4) and tuple(r) == (0.1, 0.2, 0.3, 0.4)
    for old, new in registry.OLD_REFERENCE_NAMES.items():
        with pytest.warns(DeprecationWarning, match=rf"Reference\.{old} is deprecated: it is Reference\.{new}"):
            assert getattr(r, old) == getattr(r, new)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert r.x_d == 0.1                                      # the new names do not warn


def test_python_control_signals_and_scenario_signals_say_x_d():
    assert CLOSED_LOOP_INPUTS == [*NEW, "f_d"]
    loop = closed_loop(Design.paper(), "pid")
    assert list(loop.input_labels) == [*NEW, "f_d"]
    assert SIGNALS[:5] == (*NEW, "ddddx_d")
    expressions = case(2).expressions()
    assert str(expressions["x_d"]) == "0.05*sin(pi*t)"
    for old, new in OLD_SIGNAL_NAMES.items():
        with pytest.warns(DeprecationWarning, match=f"signal '{old}' is deprecated"):
            assert expressions[old] == expressions[new]
    with pytest.raises(KeyError):
        expressions["x_dd"]


def test_no_old_spelling_in_exports_and_json(capsys, tmp_path):
    """The exported C and Python and the JSON of export and simulate name the reference x_d, never xd."""
    import json
    import re

    from ehss_design import cli

    target = tmp_path / "c"
    assert cli.main(["export", "--controller", "cfo", "--sample-period", "1e-4", "--language", "c", "-o",
                     str(target), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    texts = [p.read_text() for p in target.iterdir()] + [json.dumps(data)]
    target = tmp_path / "py"
    assert cli.main(["export", "--controller", "ladrc", "--sample-period", "1e-4", "--language", "python", "-o",
                     str(target), "--json"]) == 0
    texts += [p.read_text() for p in target.iterdir()] + [capsys.readouterr().out]
    assert cli.main(["simulate", "--controller", "pid", "--duration", "0.01", "--json"]) in (0, 1)
    texts.append(capsys.readouterr().out)
    old = re.compile(r"\b(?:d{0,4}xd)\b")
    assert not [m.group(0) for text in texts for m in old.finditer(text)]
    assert any("x_d" in text for text in texts[:-1])


def _controller(name, output):
    return registry.Controller(
        name=name, label=name.upper(), description="a PD law", states=(), gain_names=("kp", "kd"), output=output,
        rates=lambda z, y, r, u, g, m: (), design_gains=lambda design: ({"kp": 300.0, "kd": 2.0}, {}), order=100)


@pytest.fixture
def pd_controllers():
    new = _controller("zz_pd_new", lambda z, y, r, g, m: (g.kp * (r.x_d - y.x1) + g.kd * (r.dx_d - y.x2), 0.0))
    old = _controller("zz_pd_old", lambda z, y, r, g, m: (g.kp * (r.xd - y.x1) + g.kd * (r.dxd - y.x2), 0.0))
    registry.register(new, replace=True)
    with pytest.warns(DeprecationWarning, match="'zz_pd_old' reads the reference as r.xd"):
        registry.register(old, replace=True)
    yield new, old
    registry.unregister(new.name)
    registry.unregister(old.name)


def test_a_controller_reading_the_old_names_is_told_at_register_and_still_runs(pd_controllers):
    new, old = pd_controllers
    assert not registry.reads_old_reference_names(new) and registry.reads_old_reference_names(old)
    y, r = registry.Measurement(0.001, 0.01, 0.0), registry.Reference(0.002, 0.02, 0.0, 0.0)
    gains = new.gains_type(300.0, 2.0)
    with pytest.warns(DeprecationWarning, match=r"Reference\.d{0,3}xd is deprecated"):
        u_old = old.output((), y, r, gains, registry.NominalModel(-1.0, 1.0))
    assert u_old == new.output((), y, r, gains, registry.NominalModel(-1.0, 1.0))
    assert math.isclose(u_old[0], 300.0 * (0.002 - 0.001) + 2.0 * (0.02 - 0.01), rel_tol=1e-12)


@pytest.mark.slow
def test_the_compiled_kernel_of_an_old_names_controller_gives_the_same_run(pd_controllers):
    from ehss_design.simulation import engine_options, simulate

    design = Design.paper()
    options = engine_options(design, duration=0.05)
    runs = [simulate(design, c.name, "case2", options=options) for c in pd_controllers]
    np.testing.assert_array_equal(runs[0].position, runs[1].position)
    np.testing.assert_array_equal(runs[0].control, runs[1].control)
