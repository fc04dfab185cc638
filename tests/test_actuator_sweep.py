"""Monte Carlo sweeps of a design with an [actuator] run on that actuator model, at each drawn plant."""

import math

import pytest

from ehss_design.design import Design
from ehss_design.model import actuators
from ehss_design.simulation import engine
from ehss_design.studies import sweep as sw

TWO_CHAMBER = {"plant": {"stroke": 0.02}, "actuator": {"model": "two_chamber"},
               "valve": {"dynamics": "first_order", "time_constant": 1e-3},
               "friction": {"coulomb": 5.0, "smoothing_velocity": 0.05}}


def test_monte_carlo_rows_are_runs_of_the_actuator_at_the_drawn_plant():
    design = Design.from_dict(TWO_CHAMBER)
    spec = sw.SweepSpec.from_design(design, controllers=["pid"], duration=0.2, seed=3, draws=3, chunk_size=2,
                                    uncertainty={"m": "uniform:20%", "beta_e": "uniform:20%"}, margins=False)
    result = sw.run_sweep(spec, quiet=True)
    assert len(result.rows) == 3 and all(r["status"] == "ok" for r in result.rows)
    for row in result.rows:
        true = design.true_plant.replace(**row["plant"])
        # an independent path: the engine with the actuator model bound to the drawn plant's values
        actuator = actuators.actuator_of({**design.tables, "plant": true.to_dict()})
        gains = spec.point(row["controller"], row["point"]).gains
        options = spec.engine_options()
        run = engine.run(spec.scenario_object, "pid", gains, true, nominal=design.plant, options=options,
                         actuator=actuator)
        error = run.column("x1") - run.reference[0]
        mae = float(abs(error[1:]).mean())
        assert row["mae"] == pytest.approx(mae, rel=1e-9)
        lumped = engine.run(spec.scenario_object, "pid", gains, true, nominal=design.plant, options=options)
        lumped_mae = float(abs((lumped.column("x1") - lumped.reference[0])[1:]).mean())
        assert not math.isclose(row["mae"], lumped_mae, rel_tol=1e-6)   # not the paper's lumped model
