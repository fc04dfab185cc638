"""Identification: the plant parameters a design needs, fitted to a bench log, with their uncertainty.

The chosen parameters of the design's plant are fitted by nonlinear least
squares (:func:`scipy.optimize.least_squares`, trust-region reflective with
bounds) on the *output error*: the plant is driven by the logged command
(:func:`ehss_design.simulation.driven.driven_response`, the compiled plant
held between samples), and the simulated position -- and velocity and load
pressure where the log has them -- are compared with the measured ones, each
signal weighted by the inverse of its estimated noise level
(:meth:`~ehss_design.model.bench_log.BenchLog.noise_level`), which makes the
fit the maximum-likelihood estimate under white Gaussian sensor noise.

A design's ``[valve] transport_delay`` tau_d is part of the model: the simulated valve receives
the logged command ``tau_d`` late (0 V before ``t0 + tau_d``; see
:func:`~ehss_design.simulation.driven.delayed_grid`, exact for any tau_d, not only whole
samples), whether tau_d is fixed at the design's value or fitted itself (``--fit
valve.transport_delay``, when the design gives one to start from: the response is continuous in
tau_d, so the finite-difference Jacobian holds).

Uncertainty comes two ways, and both are reported:

* **Jacobian** (asymptotic): ``cov = s^2 (J^T J)^-1`` at the optimum, with the
  residual variance ``s^2 = |r|^2 / (N - p)`` and Student's t quantile;
* **bootstrap**: the fit repeated on ``fitted + resampled residuals`` (moving
  blocks, so correlated residuals keep their correlation), percentile intervals.

A parameter whose relative standard error exceeds
:data:`IDENTIFIABLE_RELATIVE_ERROR`, or that dominates a direction of the
Jacobian whose singular value is below :data:`FLAT_DIRECTION` of the largest,
is flagged as not identifiable from the data (a flat direction of the cost).

Why scipy: ``least_squares`` is the well-kept bounded Gauss-Newton /
Levenberg-Marquardt family that grey-box identification uses (MATLAB's
``nlgreyest`` is the same idea); the cost here is a few hundred simulations
of a millisecond each, so no heavier library earns its place.
"""

import concurrent.futures
import dataclasses
import math
import time

import numpy as np

from ehss_design.errors import ComputationError, InputError
from ehss_design.model.bench_log import BenchLog, COLUMNS
from ehss_design.model.parameters import PlantParameters
from ehss_design.results import Result, attached
from ehss_design.simulation.driven import driven_response, step_size

__all__ = ["identify", "fittable", "default_fit", "IdentificationResult", "ParameterEstimate", "SignalFit",
           "DEFAULT_FIT", "IDENTIFIABLE_RELATIVE_ERROR", "FLAT_DIRECTION"]

#: Fitted by default: bulk modulus, viscous friction, leakage and valve flow gain (and the valve's
#: time constant or natural frequency when the design has a valve with dynamics; :func:`default_fit`).
DEFAULT_FIT = ("beta_e", "B", "C_t", "k_t")
#: The actuator tables whose numeric keys ``--fit`` may name by their bare name when it is unique.
_ACTUATOR_TABLES = ("valve", "friction", "cylinder", "load")
#: A relative standard error above this (50 %) marks a parameter as not identifiable from the data.
IDENTIFIABLE_RELATIVE_ERROR = 0.5
#: Fewest bootstrap refits for comparing their spread with the Jacobian's standard error (the sample
#: standard deviation of 10 refits is within a factor 1.6 of the true one 95 % of the time).
MIN_BOOTSTRAP_CHECK = 10
#: A singular value of the scaled Jacobian below this fraction of the largest is a flat direction.
FLAT_DIRECTION = 1e-4


@dataclasses.dataclass(frozen=True)
class ParameterEstimate(Result):
    """One fitted parameter: start, estimate, standard error and intervals (SI units).

    ``key`` is the design-file key the value goes to (``plant.beta_e``,
    ``valve.time_constant``; ``u_offset`` for the command offset).
    ``interval`` is the Jacobian interval at ``confidence``;
    ``bootstrap_interval`` the percentile interval of the bootstrap refits
    (``None`` without them). ``identifiable`` is False when the data cannot fix
    the parameter (see the module docstring).
    """

    name: str
    key: str
    unit: str
    initial: float
    estimate: float
    std_error: float
    interval: tuple
    bootstrap_interval: tuple
    identifiable: bool

    @property
    def relative_error(self) -> float:
        """``std_error / |estimate|`` (inf at a zero estimate)."""
        return self.std_error / abs(self.estimate) if self.estimate else math.inf

    def to_dict(self) -> dict:
        return dict(super().to_dict(), relative_error=self.relative_error)


@dataclasses.dataclass(frozen=True)
class SignalFit(Result):
    """How well the fitted model reproduces one logged signal.

    ``fit_percent`` is ``100 (1 - |y - y_hat| / |y - mean y|)`` (100: exact;
    MATLAB's ``compare`` uses the same figure); ``rmse`` is in the signal's SI
    unit, ``noise`` the log's noise estimate of it, so ``rmse / noise`` near 1
    means the model fits down to the noise.
    """

    name: str
    unit: str
    rmse: float
    fit_percent: float
    noise: float


@dataclasses.dataclass(frozen=True)
class IdentificationResult(Result):
    """Parameters fitted to a bench log, with intervals, fit quality and warnings.

    ``design`` (attached) is the input design with the identified ``[plant]``
    values and an ``[uncertainty]`` table of normal distributions whose
    standard deviations are the standard errors; ``simulated`` the fitted
    model's signals at the log's times; ``log`` the log.
    """

    parameters: tuple
    signals: tuple
    confidence: float
    cost: float
    evaluations: int
    bootstrap_samples: int
    condition_number: float
    warnings: tuple
    settings: dict
    elapsed_s: float
    design: object = attached()
    simulated: dict = attached()
    log: BenchLog = attached()

    def parameter(self, name: str) -> ParameterEstimate:
        """The estimate of parameter ``name``."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise InputError("parameter", name, f"not fitted (fitted: {', '.join(p.name for p in self.parameters)})")

    @property
    def estimates(self) -> dict:
        """``{name: estimate}``."""
        return {p.name: p.estimate for p in self.parameters}


def _numeric_keys(table) -> dict:
    return {k.name: k for k in table.keys if k.kind == "number"}


def _tables():
    from ehss_design.design import schema

    return {t.name: t for t in schema()}


@dataclasses.dataclass(frozen=True)
class _Unknown:
    """A fitted quantity: the user's name, its design-file key, unit, lower bound and start value."""

    name: str
    key: str
    unit: str
    low: float
    start: float


def _resolve(design, name: str, tables) -> _Unknown:
    """What ``--fit`` name ``name`` means for ``design`` (see :func:`fittable`)."""
    if name == "u_offset":
        return _Unknown(name, "u_offset", "V", -math.inf, 0.0)
    if "." in name:
        table, key = name.split(".", 1)
    elif name in design.tables["plant"]:
        table, key = "plant", name
        two_chamber = design.actuator.model.name.startswith("two_chamber")
        override = {"B": ("friction", "viscous"), "C_t": ("cylinder", "internal_leakage")}.get(name)
        if two_chamber and override and design.table(override[0]).get(override[1]) is not None:
            table, key = override                          # the design sets it in the actuator's own table
    else:
        owners = [t for t in _ACTUATOR_TABLES if name in _numeric_keys(tables[t]) and design.tables.get(t)]
        if len(owners) != 1:
            raise InputError("--fit", name, f"cannot be fitted for this design (fittable: {', '.join(fittable(design))})"
                             if not owners else f"is a key of {' and '.join(owners)}: write table.key")
        table, key = owners[0], name
    spec = _numeric_keys(tables[table]).get(key) if table in tables else None
    if spec is None or table == "plant" and key == "stroke":
        raise InputError("--fit", name, f"cannot be fitted (fittable: {', '.join(fittable(design))})")
    start = design.table(table).get(key)
    if start is None:
        raise InputError("--fit", name, f"{table}.{key} has no value in the design to start from; give one in [{table}]")
    low = spec.low if spec.low is not None else -math.inf
    if not spec.low_inclusive and math.isfinite(low):
        low = low + 1e-9 * max(abs(start), 1e-300)
    return _Unknown(name, f"{table}.{key}", spec.unit, float(low), float(start))


def fittable(design) -> tuple:
    """The names ``--fit`` accepts for ``design``: its ``[plant]`` parameters (but the stroke), the numeric
    keys the design gives in ``[valve]``, ``[friction]``, ``[cylinder]``, ``[load]`` (bare when unique,
    else ``table.key``), and ``u_offset`` (a valve's null bias [V], the command that centres the spool)."""
    tables = _tables()
    names = [n for n in design.tables["plant"] if n != "stroke"]
    for table in _ACTUATOR_TABLES:
        if design.tables.get(table):
            names += [f"{table}.{k}" for k in _numeric_keys(tables[table]) if design.table(table).get(k) is not None]
    return tuple(names) + ("u_offset",)


def default_fit(design) -> tuple:
    """:data:`DEFAULT_FIT`, and the valve's time constant (first order) or natural frequency (second
    order, or its -90 deg frequency when the design gives that) when the design's valve has dynamics."""
    valve = design.table("valve") if design.tables.get("valve") else {}
    extra = ()
    if valve.get("dynamics") == "first_order":
        extra = ("valve.time_constant",)
    elif valve.get("dynamics") == "second_order":
        extra = ("valve.natural_frequency",) if valve.get("natural_frequency") is not None \
            else ("valve.phase_90_frequency",)
    return DEFAULT_FIT + extra


def _check_fit(design, fit) -> tuple:
    names = tuple(fit)
    if not names:
        raise InputError("--fit", "", "name at least one parameter")
    if len(set(names)) != len(names):
        raise InputError("--fit", ",".join(names), "a parameter is named twice")
    tables = _tables()
    unknowns = tuple(_resolve(design, n, tables) for n in names)
    keys = [u.key for u in unknowns]
    if len(set(keys)) != len(keys):
        raise InputError("--fit", ",".join(names), "two names mean the same design key")
    return unknowns


def _typical(unknown: _Unknown, plant: PlantParameters) -> float:
    """A scale for a quantity whose start value is zero (so the scaled problem stays O(1))."""
    flow = plant.k_t * 10.0 * math.sqrt(plant.P_s)            # no-load flow at 10 V [m^3/s]
    key = unknown.key
    if key in ("plant.C_t", "cylinder.internal_leakage", "cylinder.external_leakage"):
        return 0.01 * flow / plant.P_s                         # 1 % of the flow leaks at P_s
    if key in ("plant.B", "friction.viscous"):
        return 0.1 * plant.P_s * plant.A / (flow / plant.A)    # 10 % of the force at full speed
    if key in ("friction.coulomb", "friction.stribeck"):
        return 0.01 * plant.P_s * plant.A                      # 1 % of the force capacity
    if key == "u_offset":
        return 0.1                                             # V
    if key == "valve.transport_delay":
        return 1e-3                                            # s, a servo valve's few milliseconds at most
    return 1.0


def _measured(log: BenchLog, states) -> dict:
    """The log's signals the model is compared with: x_p, v, and the pressures.

    A model with chamber pressures (``P1``, ``P2`` states) is compared with logged ``P1`` and ``P2``;
    otherwise the load pressure is compared, logged as ``P_L`` or (symmetric cylinder) ``P1 - P2``.
    """
    out = {"x_p": log["x_p"]}
    if "v" in log.signals:
        out["v"] = log["v"]
    if {"P1", "P2"} <= set(states) and {"P1", "P2"} <= set(log.signals):
        out["P1"], out["P2"] = log["P1"], log["P2"]
    elif "P_L" in log.signals:
        out["P_L"] = log["P_L"]
    elif "P1" in log.signals and "P2" in log.signals:
        out["P_L"] = log["P1"] - log["P2"]
    return out


def _check_log(log: BenchLog, plant: PlantParameters) -> None:
    """The log must move the actuator and stay where the model holds."""
    x = log["x_p"]
    span = float(np.ptp(x))
    noise = log.noise_level("x_p")
    if float(np.ptp(log["u"])) == 0.0:
        raise InputError(f"{log.source}: u", float(log["u"][0]), "the command never changes: nothing to fit")
    if span <= max(20.0 * noise, 1e-9 * plant.stroke):
        raise InputError(f"{log.source}: x_p", span,
                         f"the command never moves the actuator: x_p spans {span:.3g} m, within the noise "
                         f"({noise:.3g} m); log a larger excitation (see `ehss-design experiment`)")
    half = plant.stroke / 2.0
    outside = np.flatnonzero(np.abs(x) > half)
    if outside.size:
        i = int(outside[0])
        raise InputError(f"{log.source}: x_p", float(x[i]),
                         f"outside the model's validity: beyond the stroke's +-{half:g} m at t = {log.t[i]:g} s "
                         "(position is measured from mid-stroke)")
    for name in ("P_L", "P1", "P2"):
        if name in log.signals:
            values = log[name]
            low = -plant.P_s if name == "P_L" else 0.0
            bad = np.flatnonzero((values < low - 0.05 * plant.P_s) | (values > 1.05 * plant.P_s))
            if bad.size:
                i = int(bad[0])
                raise InputError(f"{log.source}: {name}", float(values[i]),
                                 f"outside the model's validity: beyond the supply pressure {plant.P_s:g} Pa "
                                 f"at t = {log.t[i]:g} s")


class _Problem:
    """The scaled least-squares problem: theta_i = value_i / scale_i, residuals weighted by 1/noise.

    The unknowns are the fitted design keys, then nuisance offsets of the initial position and of
    each logged pressure state: a first sample's noise would otherwise stay in the integrated
    position (and the pressures' start) and bias the fitted parameters.
    """

    def __init__(self, design, log, unknowns):
        self.design = design
        self.plant = design.plant
        self.log = log
        actuator = design.actuator
        names = actuator.model.state_names
        self.states = names
        self.measured = _measured(log, names)
        self.noise = {k: max(_noise_level(log, k), 1e-9 * float(np.ptp(v)) + 1e-300)
                      for k, v in self.measured.items()}
        rest = list(actuator.initial_state(0.0))
        rest[0] = float(self.measured["x_p"][0])
        if "v" in self.measured:
            rest[1] = float(self.measured["v"][0])
        nuisance = [("x_p", 0)]
        for i, state in enumerate(names):
            if state in self.measured and state not in ("x_p", "v"):
                rest[i] = float(self.measured[state][0])
                nuisance.append((state, i))
        self.x0 = tuple(rest)
        self.unknowns = tuple(unknowns) + tuple(
            _Unknown(f"{state}_0", f"initial.{state}", "", -math.inf, 0.0) for state, _ in nuisance)
        self.nuisance = tuple(i for _, i in nuisance)
        self.names = tuple(u.name for u in self.unknowns)
        self.fitted = len(unknowns)
        self.start = {u.name: u.start for u in self.unknowns}
        scales = []
        for u in self.unknowns:
            if u.key.startswith("initial."):
                state = u.key.split(".", 1)[1]
                scales.append(self.noise.get(state, 1e-3 * self.plant.P_s))
            else:
                scales.append(abs(u.start) if u.start else _typical(u, self.plant))
        self.scale = np.array(scales)
        self.bounds = (np.array([u.low / s for u, s in zip(self.unknowns, self.scale)]),
                       np.full(len(self.unknowns), np.inf))
        self.count = sum(v.size for v in self.measured.values())
        _, self.substeps = step_size(actuator, float(np.max(np.diff(log.t))), float(np.max(np.abs(log["u"]))))
        self.evaluations = 0

    def start_of(self, name) -> float:
        """The design's value of a fitted quantity (0 for the command offset)."""
        return self.start[name]

    def values(self, theta) -> dict:
        return {n: float(th * s) for n, th, s in zip(self.names, theta, self.scale)}

    def simulate(self, theta, substeps=None) -> dict:
        values = self.values(theta)
        offset = values.get("u_offset", 0.0)
        x0 = list(self.x0)
        for u, i in zip(self.unknowns[self.fitted:], self.nuisance):
            x0[i] += values[u.name]
        keys = {u.key: values[u.name] for u in self.unknowns[:self.fitted] if u.key != "u_offset"}
        try:
            actuator = self.design.with_values(keys).actuator if keys else self.design.actuator
        except InputError:
            return None
        response = driven_response(actuator, self.log.t, self.log["u"] - offset, x0,
                                   substeps=substeps or self.substeps)
        self.evaluations += 1
        return response.states if response.valid else None

    def residuals(self, theta, measured=None) -> np.ndarray:
        measured = self.measured if measured is None else measured
        states = self.simulate(theta)
        if states is None:   # an invalid parameter set or a run beyond P_s: a large, smooth penalty
            return np.full(self.count, 1e3)
        return np.concatenate([(states[k] - measured[k]) / self.noise[k] for k in measured])


def _noise_level(log, key) -> float:
    if key in log.signals:
        return log.noise_level(key)
    d2 = np.diff(log["P1"] - log["P2"], 2)                     # P_L = P1 - P2 of a symmetric cylinder
    return float(np.std(d2) / math.sqrt(6.0))


def _fit(problem, theta0, measured=None, max_nfev=None):
    from scipy.optimize import least_squares

    return least_squares(problem.residuals, theta0, bounds=problem.bounds, x_scale="jac", method="trf",
                         kwargs={"measured": measured} if measured is not None else {},
                         max_nfev=max_nfev, xtol=1e-10, ftol=1e-10, gtol=1e-10)


def _block_resample(residuals, rng, block):
    n = residuals.size
    starts = rng.integers(0, n - block + 1, size=int(math.ceil(n / block)))
    return np.concatenate([residuals[s:s + block] for s in starts])[:n]


def identify(design, log: BenchLog, fit=None, *, confidence: float = 0.95, bootstrap: int = 20,
             seed: int = 0, workers: int = 1) -> IdentificationResult:
    """Fit ``fit`` parameters of ``design``'s plant to ``log`` (output error, noise-weighted least squares).

    Parameters
    ----------
    design : Design
        The design; its ``[plant]`` values are the starting point and every
        parameter not fitted keeps its value.
    log : BenchLog
        The measured signals (:func:`~ehss_design.model.bench_log.read_log`).
    fit : sequence of str, optional
        What to fit (names of :func:`fittable`); default :func:`default_fit`.
    confidence : float
        Level of the intervals (0.5 to 0.9999).
    bootstrap : int
        Bootstrap refits (0: none).
    seed : int
        Seed of the bootstrap's resampling.
    workers : int
        Threads for the bootstrap refits (the compiled plant releases the GIL).

    Returns
    -------
    IdentificationResult
    """
    started = time.perf_counter()
    unknowns = _check_fit(design, default_fit(design) if fit is None else fit)
    names = tuple(u.name for u in unknowns)
    by_name = {u.name: u for u in unknowns}
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not 0.5 <= confidence <= 0.9999:
        raise InputError("--confidence", confidence, "must be in 0.5..0.9999")
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) or not 0 <= bootstrap <= 10000:
        raise InputError("--bootstrap", bootstrap, "must be an integer in 0..10000")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError("--workers", workers, "must be an integer >= 1")
    _check_log(log, design.plant)
    # a parameter in a flat direction at the start (e.g. beta_e with V_t: only their ratio is in the model)
    # would let the search wander along it: fit the first of each such group, the others fixed at the design's
    first = _Problem(design, log, unknowns)
    groups = _flat_groups(first, np.array([first.start[n] / s for n, s in zip(first.names, first.scale)]))
    pre_fixed = tuple(n for n in names if any(n in g and n != min(g, key=names.index) for g in groups))
    fitted = _solve(design, log, tuple(by_name[n] for n in names if n not in pre_fixed), confidence,
                    evaluations=first.evaluations)
    fitted["flagged_with"].update({n: g for g in groups for n in g if n in pre_fixed})
    fixed = pre_fixed + tuple(n for n in names if n in fitted["flagged"] and n not in pre_fixed)
    if len(fixed) > len(pre_fixed) and len(fixed) < len(names):
        # a parameter the data cannot fix would carry the others along its flat direction: fix it at the
        # design's value and fit the rest again
        again = _solve(design, log, tuple(by_name[n] for n in names if n not in fixed), confidence,
                       evaluations=fitted["problem"].evaluations)
        again["flagged_with"].update(fitted["flagged_with"])
        fitted = again
    problem = fitted["problem"]
    boot = _bootstrap(problem, fitted["theta"], bootstrap, seed, workers) if bootstrap else None
    alpha = (1.0 - confidence) / 2.0
    parameters = []
    for name in names:
        if name in problem.names:
            i = problem.names.index(name)
            estimate, std = float(fitted["estimate"][i]), float(fitted["std"][i])
            relative = std / abs(estimate) if estimate else math.inf
            identifiable = name not in fitted["flagged"] and relative <= IDENTIFIABLE_RELATIVE_ERROR
            interval = (estimate - fitted["quantile"] * std, estimate + fitted["quantile"] * std)
            b_int = tuple(float(q) for q in np.quantile(boot[:, i], [alpha, 1.0 - alpha])) if boot is not None else None
        else:                                       # fixed at the design's value after the first fit
            estimate, std, identifiable, interval, b_int = by_name[name].start, math.nan, False, \
                (math.nan, math.nan), None
        parameters.append(ParameterEstimate(name, by_name[name].key, by_name[name].unit, by_name[name].start,
                                            estimate, std,
                                            tuple(float(x) for x in interval), b_int, bool(identifiable)))
    states = problem.simulate(fitted["theta"])
    signals = []
    for key, y in problem.measured.items():
        err = states[key] - y
        spread = float(np.linalg.norm(y - y.mean()))
        signals.append(SignalFit(key, COLUMNS[key][0], float(np.sqrt(np.mean(err**2))),
                                 float(100.0 * (1.0 - np.linalg.norm(err) / spread)) if spread else math.nan,
                                 float(problem.noise[key])))
    warnings = []
    for p in parameters:
        if not p.identifiable:
            reason = ("it lies in a flat direction of the cost (with "
                      + ", ".join(sorted(fitted["flagged_with"].get(p.name, {p.name}) - {p.name}) or "the others")
                      + ")" if p.name in fitted["flagged_with"] else f"its relative standard error is "
                      f"{p.relative_error:.3g}")
            action = (f"it is kept at the design's value {p.estimate:.6g} {p.unit} and the others fitted"
                      if p.name in fixed and len(fixed) < len(names) else "fix it at a known value")
            warnings.append({"code": "parameter_not_identifiable", "parameter": p.name,
                             "message": f"{p.name} is not identifiable from this log: {reason}; {action}, or "
                                        "excite the actuator more (or log the pressures)"})
        elif boot is not None and len(boot) >= MIN_BOOTSTRAP_CHECK and p.std_error > 0:
            ratio = float(np.std(boot[:, problem.names.index(p.name)], ddof=1)) / p.std_error
            if not 1.0 / 3.0 <= ratio <= 3.0:
                warnings.append({"code": "intervals_disagree", "parameter": p.name, "ratio": ratio,
                                 "message": f"{p.name}: the bootstrap's spread is {ratio:.2g} times the Jacobian's "
                                            "standard error: the residuals are not white noise (a model error?)"})
    values = {p.key: p.estimate for p in parameters if p.key != "u_offset" and p.identifiable}
    # [uncertainty] draws [plant] parameters only; the other keys' intervals are in the result
    uncertainty = {f"uncertainty.{p.key.split('.', 1)[1]}": {"distribution": "normal", "sd": p.std_error}
                   for p in parameters if p.key.startswith("plant.") and p.identifiable and p.std_error > 0}
    identified = design.with_values({**values, **uncertainty}) if values or uncertainty else design
    settings = {"fit": list(names), "fixed_after_check": list(fixed) if len(fixed) < len(names) else [],
                "confidence": confidence, "bootstrap": bootstrap, "seed": seed,
                "block_length": _block_length(log), "substeps": problem.substeps,
                "signals": list(problem.measured), "noise": dict(problem.noise), "log": log.to_dict(),
                "model": design.actuator.model.name, "keys": {p.name: p.key for p in parameters},
                "transport_delay_s": design.actuator.transport_delay,
                "initial_state": _initial_state(problem, fitted["estimate"])}
    return IdentificationResult(tuple(parameters), tuple(signals), float(confidence), fitted["cost"],
                                int(problem.evaluations), 0 if boot is None else int(len(boot)),
                                fitted["condition"], tuple(warnings), settings, time.perf_counter() - started,
                                identified, states, log)


def _jacobian(problem, theta) -> np.ndarray:
    """Central-difference Jacobian of the weighted residuals (steps of 1e-4 of each scaled parameter).

    Central differences (error of order step^2) keep an exactly flat direction's singular value near
    1e-8 of the largest, far below :data:`FLAT_DIRECTION`; forward differences would put it near 1e-4.
    """
    columns = []
    for i in range(theta.size):
        step = 1e-4 * max(abs(theta[i]), 1.0)
        up, down = theta.copy(), theta.copy()
        up[i] += step
        down[i] -= step
        columns.append((problem.residuals(up) - problem.residuals(down)) / (2.0 * step))
    return np.column_stack(columns)


def _directions(problem, J) -> tuple:
    """``(condition number, [set of parameter names of each flat direction])`` of Jacobian ``J``."""
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0.0] = 1.0
    _, sv, Vt = np.linalg.svd(J / norms, full_matrices=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    groups = []
    for value, direction in zip(sv, Vt):
        if value < FLAT_DIRECTION * sv[0]:
            weights = np.abs(direction)
            group = {problem.names[i] for i in np.flatnonzero(weights >= 0.3 * weights.max())
                     if i < problem.fitted}
            if group:
                groups.append(group)
    return condition, groups


def _flat_groups(problem, theta) -> list:
    """The groups of fitted parameters that share a flat direction of the cost at ``theta``."""
    return _directions(problem, _jacobian(problem, theta))[1]


def _initial_state(problem, estimate) -> dict:
    """The fitted initial state by name: the first samples plus the nuisance offsets."""
    x0 = list(problem.x0)
    for k, i in enumerate(problem.nuisance):
        x0[i] += float(estimate[problem.fitted + k])
    return dict(zip(problem.states, x0))


def _block_length(log) -> int:
    return max(1, int(round(log.t.size ** (1.0 / 3.0))))


def _solve(design, log, unknowns, confidence, evaluations=0) -> dict:
    """One fit of ``unknowns`` with its Jacobian statistics and the parameters in flat directions."""
    from scipy import stats

    problem = _Problem(design, log, unknowns)
    problem.evaluations = evaluations
    theta0 = np.array([problem.start[n] / s for n, s in zip(problem.names, problem.scale)])
    solution = _fit(problem, theta0)
    if not np.all(np.isfinite(solution.fun)) or np.all(solution.fun == 1e3):
        raise ComputationError("identification: the model driven by the logged command leaves its validity "
                               "(the pressure reaches P_s) for every parameter tried; check the log's units")
    # the second-difference noise estimates see the signals' own fast content too; with several signals the
    # relative weights must be right for the intervals to hold, so weight again by each signal's residual
    # (the maximum-likelihood estimate of its noise, unknown per signal) and refit from the optimum
    if len(problem.measured) > 1:
        states = problem.simulate(solution.x)
        problem.noise = {k: max(float(np.sqrt(np.mean((states[k] - y) ** 2))), problem.noise[k] * 1e-6)
                         for k, y in problem.measured.items()}
        solution = _fit(problem, solution.x)
    J = solution.jac
    dof = max(problem.count - len(problem.names), 1)
    s2 = float(solution.fun @ solution.fun) / dof
    # columns scaled to unit norm before the SVD, so the flat-direction test does not depend on units
    condition, groups = _directions(problem, J)
    flagged_with = {}
    for group in groups:
        for name in group:
            flagged_with.setdefault(name, set()).update(group)
    covariance = s2 * np.linalg.pinv(J.T @ J, rcond=1e-15) * np.outer(problem.scale, problem.scale)
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    estimate = solution.x * problem.scale
    flagged = set(flagged_with)
    for i, name in enumerate(problem.names[:problem.fitted]):
        if (std[i] / abs(estimate[i]) if estimate[i] else math.inf) > IDENTIFIABLE_RELATIVE_ERROR:
            flagged.add(name)
    return {"problem": problem, "theta": solution.x, "estimate": estimate, "std": std, "cost": float(solution.cost),
            "condition": condition, "flagged": flagged, "flagged_with": flagged_with,
            "quantile": float(stats.t.ppf(0.5 + confidence / 2.0, dof))}


def _bootstrap(problem, theta, count, seed, workers) -> np.ndarray:
    """``count`` refits on the fitted signals plus moving-block resampled residuals (rows: refits)."""
    states = problem.simulate(theta)
    fitted = {k: states[k] for k in problem.measured}
    residual = {k: problem.measured[k] - fitted[k] for k in problem.measured}
    block = _block_length(problem.log)
    rngs = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(b,))) for b in range(count)]

    def refit(rng):
        measured = {k: fitted[k] + _block_resample(residual[k], rng, block) for k in fitted}
        return _fit(problem, theta, measured=measured, max_nfev=50 * len(problem.names)).x * problem.scale

    if workers > 1:
        with concurrent.futures.ThreadPoolExecutor(workers) as pool:
            return np.array(list(pool.map(refit, rngs)))
    return np.array([refit(r) for r in rngs])
