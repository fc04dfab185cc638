"""The actuator benchmark's yardstick is the same closed loop as the engine's: the hand-written kernel
(:mod:`ehss_design.studies.bench_hand_written`) against the generated engine kernel, on the bench's design."""

from pathlib import Path

import numpy as np
import pytest

from ehss_design.design import Design
from ehss_design.model.scenarios import case, from_args
from ehss_design.simulation import engine
from ehss_design.studies import bench, bench_hand_written

DESIGN = Path(__file__).resolve().parents[1] / bench.ACTUATOR_DESIGN


def _both(design, scenario, options):
    name = bench.ACTUATOR_BENCH_CONTROLLER
    run = engine.run(scenario, name, design.gains(name), design.plant, options=options, actuator=design.actuator)
    S = engine.signal_grid(scenario, options)
    positions = np.empty(options.n_steps // options.out_every + 1)
    final = bench_hand_written.eso_bsmc_two_chamber(S, options.step, options.n_steps, options.out_every,
                                                    *bench_hand_written.arguments(design, S[5, 0], name), positions)
    return run.column("x1"), positions, final


def test_the_hand_written_kernel_runs_the_engines_trajectory():
    """10-s Case 2 on the servo actuator (as the bench runs it): the hand-written positions are the engine's
    to round-off, while the motion itself is centimetres (so a wrong term anywhere would show)."""
    design = Design.load(DESIGN)
    options = engine.EngineOptions()
    x1, positions, final = _both(design, case(2), options)
    assert np.max(np.abs(x1)) > 0.03
    np.testing.assert_allclose(positions, x1, rtol=0, atol=1e-12)
    assert final == positions[-1]


@pytest.mark.parametrize("change", [{"friction": {"coulomb": 600.0}}, {"load": {"inclination_deg": 30.0}},
                                    {"cylinder": {"internal_leakage": 2e-11, "external_leakage": 1e-13}}])
def test_the_hand_written_kernel_follows_every_parameter(change):
    """Parameters the bench's design leaves at zero or at a default (leakage, gravity, more friction): still the
    engine's trajectory, and a different one from the bench design's (the parameter is read)."""
    from ehss_design.model.schema import read_toml

    tables = read_toml(DESIGN)
    base = Design.from_dict(tables)
    for table, values in change.items():
        tables.setdefault(table, {}).update(values)
    changed = Design.from_dict(tables)
    options = engine.EngineOptions(duration=1.0)
    scenario = from_args(x_d="0.02*sin(pi*t)", f_d="200*sin(2*pi*t)", base=case(2))
    x1, positions, _ = _both(changed, scenario, options)
    np.testing.assert_allclose(positions, x1, rtol=0, atol=1e-12)
    assert np.max(np.abs(positions - _both(base, scenario, options)[1])) > 1e-7


def test_the_hand_written_kernel_is_only_for_its_own_loop():
    design = Design.load(DESIGN)
    with pytest.raises(ValueError, match="ESO-BSMC"):
        bench_hand_written.arguments(design, 0.0, "cfo")
    with pytest.raises(ValueError, match="ESO-BSMC"):
        bench_hand_written.arguments(Design.paper(), 0.0)
