"""Closed-loop simulations of Section 4: one controller, or all three with Table 2.

:func:`simulate` runs the compiled engine (:mod:`ehss_design.simulation.engine`) for one
controller and returns a :class:`SimulationResult` with the time histories
(tracking, error, true lumped disturbance against the estimate, command), the
metrics of :mod:`ehss_design.simulation.metrics`, the physical-validity record and every
setting needed to reproduce it. :func:`simulate_all` runs PID, ESO-BSMC and
CFO-BSMC on one scenario and recomputes Table 2.

Modelling choices (also in every result's ``settings``)
-------------------------------------------------------
* True plant: physical eqs (1)-(3), valve flow ``k_t u sqrt(P_s - P_L sign u)``,
  perturbed jerk ``dddx_p += delta(t) (R1 x2 + R2(P_L, u) u)`` with
  ``delta = 0.1 sin(pi t)`` (``Delta R1 = 0.1 R1 sin(pi t)``, ``Delta R2 = 0.1 R2
  sin(pi t)``, Section 4).
* Controllers and observers know only ``f_k = R1 x2`` and the constant nominal
  ``R2`` at ``P_L = 0``; ``x1, x2, x3`` measured.
* ESO-BSMC: the BSMC law and gains of CFO-BSMC with the ESO's ``z4`` as the
  estimate; ESO gains from the same pole pattern and bandwidth.
* Initial state at rest (``x_p = v = 0``, ``P_L = f_d(0)/A``), observer and
  integrator states zero.
* Metrics from ``e1 = x1 - x_d`` sampled every ``T_s = 1e-4 s``.
"""

import dataclasses
import math

import numpy as np

from ehss_design.simulation import engine
from ehss_design.simulation.metrics import ControlMetrics, EstimationMetrics, Table2, TrackingMetrics, control_metrics, estimation_metrics, table2, tracking_metrics
from ehss_design.model.parameters import DEFAULT_BANDWIDTH, BSMCGains, PIDGains, PlantParameters
from ehss_design.model.plant import jerk_coefficients
from ehss_design.results import Result, jsonable
from ehss_design.model.scenarios import Scenario, resolve

__all__ = ["SimulationResult", "SimulationSet", "simulate", "simulate_all", "MODELLING_CHOICES",
           "CONTROLLER_NAMES"]

#: Display names of the controllers.
CONTROLLER_NAMES = {"cfo": "CFO-BSMC", "eso": "ESO-BSMC", "pid": "PID"}

#: The modelling choices, stated in every result's settings.
MODELLING_CHOICES = {
    "true_plant": ("physical eqs (1)-(3); valve flow k_t u sqrt(P_s - P_L sign u), radicand clipped at 0 "
                   "(recorded in validity)"),
    "perturbation": ("dddx_p += delta(t) (R1 x2 + R2(P_L, u) u), i.e. Delta R1 = delta R1, Delta R2 = delta R2 "
                     "on the true R1, R2 (Section 4: delta = 0.1 sin(pi t))"),
    "controller_model": "f_k = R1 x2 and constant nominal R2 at P_L = 0 (jerk_coefficients of the nominal plant)",
    "measurements": "x1, x2, x3 measured (x3 = (A P_L - B x2 - f_d)/m), exact unless noise_std > 0",
    "eso": "linear 4th-order ESO on x1, measured x2 in f_k; ESO-BSMC = same BSMC law and gains with z4",
    "cfo": "eq (9): estimate L e_c + z4 with e_c = measured states - z1..z3",
    "pid": "u = kp e + ki int e + kd (dx_d - x2), e = x_d - x1",
    "initial_state": "at rest: x_p = v = 0, P_L = f_d(0)/A; observer and integrator states zero",
    "true_lumped_disturbance": "f_u = dddx_p (from eqs 1-3) - R1_nominal x2 - R2_nominal u, eqs (6)-(7)",
    "tracking_error": "e1 = x1 - x_d sampled every output period (T_s)",
}


@dataclasses.dataclass(frozen=True)
class SimulationResult(Result):
    """One closed-loop run of one controller.

    Attributes
    ----------
    controller : str
        ``"cfo"``, ``"eso"`` or ``"pid"``.
    scenario : Scenario
    time : numpy.ndarray
        ``t_i = i T_s`` [s].
    reference : numpy.ndarray
        ``x_d(t_i)`` [m].
    position : numpy.ndarray
        ``x1 = x_p`` [m].
    error : numpy.ndarray
        ``e1 = x1 - x_d`` [m].
    disturbance : numpy.ndarray
        True lumped disturbance ``f_u`` [m/s^3] (eqs 6-7 against the nominal model).
    estimate : numpy.ndarray
        Observer estimate ``fhat_u`` [m/s^3] (zeros for PID).
    control : numpy.ndarray
        Applied valve command ``u`` [V].
    load_pressure : numpy.ndarray
        ``P_L`` [Pa].
    settings : dict
        Solver, step, duration, gains, plant, scenario and the modelling choices.
    metrics : TrackingMetrics
    estimation : EstimationMetrics or None
        None for PID (no observer).
    effort : ControlMetrics
        Control effort (JSON key ``control``).
    validity : dict
        Pressure limit (``|P_L| >= P_s``) and saturation record.
    """

    controller: str
    scenario: Scenario
    time: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    error: np.ndarray
    disturbance: np.ndarray
    estimate: np.ndarray
    control: np.ndarray
    load_pressure: np.ndarray
    settings: dict
    metrics: TrackingMetrics
    estimation: EstimationMetrics | None
    effort: ControlMetrics
    validity: dict

    @property
    def name(self) -> str:
        """Display name (``"CFO-BSMC"``, ...)."""
        return CONTROLLER_NAMES[self.controller]

    def to_dict(self, arrays: bool = False) -> dict:
        """``settings``, ``metrics``, ``estimation``, ``control``, ``validity`` (+ arrays if asked)."""
        out = {
            "controller": self.controller,
            "name": self.name,
            "scenario": self.scenario.to_dict(),
            "settings": jsonable(self.settings),
            "metrics": self.metrics.to_dict(),
            "metric_units": self.metrics.units(),
            "estimation": self.estimation.to_dict() if self.estimation is not None else None,
            "control": self.effort.to_dict(),
            "validity": jsonable(self.validity),
        }
        if arrays:
            for key in ("time", "reference", "position", "error", "disturbance", "estimate",
                        "control", "load_pressure"):
                out.setdefault("arrays", {})[key] = jsonable(getattr(self, key))
        return out


@dataclasses.dataclass(frozen=True)
class SimulationSet(Result):
    """PID, ESO-BSMC and CFO-BSMC on one scenario, with Table 2.

    Attributes
    ----------
    scenario : Scenario
    results : dict
        ``{"pid": SimulationResult, "eso": ..., "cfo": ...}``.
    table : Table2
    """

    scenario: Scenario
    results: dict
    table: Table2

    def to_dict(self) -> dict:
        return {"scenario": self.scenario.to_dict(),
                "controllers": {k: v.to_dict() for k, v in self.results.items()},
                "table": self.table.to_dict()}


def simulate(case_or_scenario, controller: str, plant: PlantParameters = PlantParameters(), *,
             bandwidth: float = DEFAULT_BANDWIDTH, pattern: str = "paper", bsmc: BSMCGains = BSMCGains(),
             pid: PIDGains = PIDGains(), observer_gains=None, nominal: PlantParameters | None = None,
             duration: float = 10.0, step: float = engine.DEFAULT_STEP,
             output_period: float = engine.DEFAULT_OUTPUT_PERIOD, u_max: float = math.inf,
             noise_std=(0.0, 0.0, 0.0), seed: int = 0, sample_period: float = 0.0) -> SimulationResult:
    """Simulate one controller on a paper case or a user scenario.

    Parameters
    ----------
    case_or_scenario : int, str, dict or Scenario
        ``1``, ``2``, ``"case1"``, a ``[scenario]`` mapping or a :class:`Scenario`.
    controller : {"cfo", "eso", "pid"}
    plant : PlantParameters
        True plant (Table 1).
    bandwidth : float
        Observer bandwidth ``omega`` [rad/s] (Section 4: 450).
    pattern : str
        Observer pole pattern (``"paper"``: ``(s + omega)^2 (s + 4 omega)^2``).
    bsmc, pid : BSMCGains, PIDGains
        Section 4 gains by default.
    observer_gains : CFOGains or ESOGains, optional
        Overrides ``bandwidth``/``pattern``.
    nominal : PlantParameters, optional
        The model the controller knows (default: ``plant``).
    duration : float
        [s] (10 s).
    step : float
        RK4 step [s].
    output_period : float
        Sampling period ``T_s`` of the metrics [s] (1e-4 s).
    u_max : float
        Valve command limit [V] (``inf``: none).
    noise_std : float or 3 floats
        Measurement-noise standard deviations on ``x1`` [m], ``x2`` [m/s], ``x3`` [m/s^2].
    seed : int
        Noise seed.
    sample_period : float
        Sampled-data controller with zero-order hold at this period [s]; 0 = continuous.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ehss_design.simulation.engine.SimulationDiverged
        When the run diverges (names the controller and time).
    InputError
        For invalid inputs.
    """
    scenario = resolve(case_or_scenario)
    options = engine.EngineOptions(duration=duration, step=step, output_period=output_period,
                                   u_max=u_max, noise_std=noise_std, seed=seed, sample_period=sample_period)
    if observer_gains is None and controller in ("cfo", "eso"):
        observer_gains = engine._default_observer_gains(controller, bandwidth, pattern)
    raw = engine.run(scenario, controller, plant, observer_gains=observer_gains, bsmc=bsmc, pid=pid,
                     nominal=nominal, options=options)
    return _result(raw, plant, nominal or plant, observer_gains, bsmc, pid, bandwidth, pattern)


def _result(raw: engine.EngineRun, plant, nominal, observer_gains, bsmc, pid, bandwidth, pattern):
    t = raw.column("t")
    x1 = raw.column("x1")
    xd = raw.reference[0]
    error = x1 - xd
    u = raw.column("u")
    f_u = raw.column("f_u")
    f_hat = raw.column("f_hat")
    coefficients = jerk_coefficients(nominal)
    settings = dict(raw.options.settings())
    settings.update({
        "scenario": raw.scenario.to_dict(),
        "controller": raw.controller,
        "plant": plant.to_dict(),
        "nominal_plant": nominal.to_dict(),
        "nominal_R1": coefficients.R1,
        "nominal_R2": coefficients.R2,
        "bandwidth": bandwidth if observer_gains is not None and raw.controller != "pid" else None,
        "pattern": pattern if raw.controller != "pid" else None,
        "observer_gains": observer_gains.to_dict() if raw.controller != "pid" else None,
        "bsmc": bsmc.to_dict() if raw.controller != "pid" else None,
        "pid": pid.to_dict() if raw.controller == "pid" else None,
        "modelling_choices": MODELLING_CHOICES,
        "dynamics_hash": engine.DYNAMICS_HASH,
    })
    return SimulationResult(
        controller=raw.controller, scenario=raw.scenario, time=t, reference=xd, position=x1,
        error=error, disturbance=f_u, estimate=f_hat, control=u, load_pressure=raw.column("P_L"),
        settings=settings, metrics=tracking_metrics(t, error),
        estimation=estimation_metrics(t, f_u, f_hat) if raw.controller != "pid" else None,
        effort=control_metrics(t, u), validity=raw.validity(),
    )


def simulate_all(case_or_scenario, controllers=("pid", "eso", "cfo"), **kwargs) -> SimulationSet:
    """Run PID, ESO-BSMC and CFO-BSMC (same options) and recompute Table 2.

    ``kwargs`` are those of :func:`simulate`. Raises
    :class:`~ehss_design.simulation.engine.SimulationDiverged` if any run diverges.
    """
    scenario = resolve(case_or_scenario)
    results = {c: simulate(scenario, c, **kwargs) for c in controllers}
    table = table2({c: r.metrics for c, r in results.items()}, scenario.name)
    return SimulationSet(scenario, results, table)
