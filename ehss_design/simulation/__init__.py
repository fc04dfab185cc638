"""Simulation layer: the compiled engine generated from the controller registry, its scipy reference, metrics.

``simulate(design, controller, scenario)`` and ``simulate_all(design, scenario)``
are the entry points, ``engine_options(design, duration=...)`` their options (:mod:`ehss_design.simulation.simulate`);
:mod:`~ehss_design.simulation.engine` holds the single-run and batch API.
"""

from ehss_design.simulation.simulate import SimulationResult, SimulationSet, engine_options, simulate, simulate_all

__all__ = ["SimulationResult", "SimulationSet", "engine_options", "simulate", "simulate_all"]
