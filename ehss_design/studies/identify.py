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

__all__ = ["identify", "IdentificationResult", "ParameterEstimate", "SignalFit", "FITTABLE", "DEFAULT_FIT",
           "IDENTIFIABLE_RELATIVE_ERROR", "FLAT_DIRECTION"]

#: Parameters ``--fit`` may name: the plant's (Table 1) and the command offset ``u_offset`` [V]
#: (a valve's null bias: the command at which the spool is centred).
FITTABLE = tuple(f.name for f in dataclasses.fields(PlantParameters) if f.name not in ("stroke",)) + ("u_offset",)
#: Fitted by default: bulk modulus, viscous friction, leakage and valve flow gain.
DEFAULT_FIT = ("beta_e", "B", "C_t", "k_t")
#: Fitted with every parameter set: the initial position and load pressure, as offsets from the first samples.
_NUISANCE = ("x_p0", "P_L0")
#: A relative standard error above this (50 %) marks a parameter as not identifiable from the data.
IDENTIFIABLE_RELATIVE_ERROR = 0.5
#: Fewest bootstrap refits for comparing their spread with the Jacobian's standard error (the sample
#: standard deviation of 10 refits is within a factor 1.6 of the true one 95 % of the time).
MIN_BOOTSTRAP_CHECK = 10
#: A singular value of the scaled Jacobian below this fraction of the largest is a flat direction.
FLAT_DIRECTION = 1e-4

_UNITS = {f.name: f.metadata.get("unit", "") for f in dataclasses.fields(PlantParameters)}
_UNITS["u_offset"] = "V"


@dataclasses.dataclass(frozen=True)
class ParameterEstimate(Result):
    """One fitted parameter: start, estimate, standard error and intervals (SI units).

    ``interval`` is the Jacobian interval at ``confidence``;
    ``bootstrap_interval`` the percentile interval of the bootstrap refits
    (``None`` without them). ``identifiable`` is False when the data cannot fix
    the parameter (see the module docstring).
    """

    name: str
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


def _check_fit(fit) -> tuple:
    names = tuple(fit)
    if not names:
        raise InputError("--fit", "", "name at least one parameter")
    for name in names:
        if name not in FITTABLE:
            raise InputError("--fit", name, f"cannot be fitted (fittable: {', '.join(FITTABLE)})")
    if len(set(names)) != len(names):
        raise InputError("--fit", ",".join(names), "a parameter is named twice")
    return names


def _typical(name: str, plant: PlantParameters) -> float:
    """A scale for a parameter whose start value is zero (so the scaled problem stays O(1))."""
    flow = plant.k_t * 10.0 * math.sqrt(plant.P_s)            # no-load flow at 10 V [m^3/s]
    if name == "C_t":
        return 0.01 * flow / plant.P_s                         # 1 % of the flow leaks at P_s
    if name == "B":
        return 0.1 * plant.P_s * plant.A / (flow / plant.A)    # 10 % of the force at full speed
    if name == "u_offset":
        return 0.1                                             # V
    return 1.0


def _measured(log: BenchLog) -> dict:
    """The log's signals the lumped model can be compared with: x_p, v, and P_L (or P1 - P2)."""
    out = {"x_p": log["x_p"]}
    if "v" in log.signals:
        out["v"] = log["v"]
    if "P_L" in log.signals:
        out["P_L"] = log["P_L"]
    elif "P1" in log.signals and "P2" in log.signals:
        out["P_L"] = log["P1"] - log["P2"]
    return out


def _initial_state(log: BenchLog, measured: dict) -> tuple:
    x0 = float(measured["x_p"][0])
    v0 = float(measured["v"][0]) if "v" in measured else 0.0
    p0 = float(measured["P_L"][0]) if "P_L" in measured else 0.0
    return x0, v0, p0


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
    """The scaled least-squares problem: theta_i = value_i / scale_i, residuals weighted by 1/noise."""

    def __init__(self, design, log, names):
        self.plant = design.plant
        self.log = log
        self.measured = _measured(log)
        self.x0 = _initial_state(log, self.measured)
        self.noise = {k: max(log.noise_level(k) if k in log.signals else _noise_of_difference(log, k),
                             1e-9 * float(np.ptp(v)) + 1e-300) for k, v in self.measured.items()}
        # the initial position and load pressure are nuisance parameters (offsets from the first samples):
        # a first sample's noise would otherwise stay in the integrated position and bias the plant's
        self.names = names + _NUISANCE
        start = {n: (0.0 if n in ("u_offset",) + _NUISANCE else getattr(self.plant, n)) for n in names + _NUISANCE}
        self.start = start
        nuisance_scale = {"x_p0": self.noise["x_p"], "P_L0": self.noise.get("P_L", 1e-3 * self.plant.P_s)}
        self.scale = np.array([nuisance_scale[n] if n in _NUISANCE else abs(start[n]) if start[n]
                               else _typical(n, self.plant) for n in self.names])
        lows = []
        for n in self.names:
            if n in ("u_offset",) + _NUISANCE:
                lows.append(-np.inf)
            else:
                meta = next(f.metadata for f in dataclasses.fields(PlantParameters) if f.name == n)
                lows.append(meta.get("low", 0.0) / self.scale[len(lows)])
        self.bounds = (np.array(lows), np.full(len(self.names), np.inf))
        self.count = sum(v.size for v in self.measured.values())
        _, self.substeps = step_size(self.plant, float(np.max(np.diff(log.t))))
        self.evaluations = 0

    def start_of(self, name) -> float:
        """The design's value of a parameter (0 for the command offset)."""
        return 0.0 if name == "u_offset" else getattr(self.plant, name)

    def values(self, theta) -> dict:
        return {n: float(th * s) for n, th, s in zip(self.names, theta, self.scale)}

    def simulate(self, theta, substeps=None) -> dict:
        values = self.values(theta)
        offset = values.pop("u_offset", 0.0)
        x0 = (self.x0[0] + values.pop("x_p0"), self.x0[1], self.x0[2] + values.pop("P_L0"))
        try:
            plant = self.plant.replace(**values)
        except InputError:
            return None
        response = driven_response(plant, self.log.t, self.log["u"] - offset, x0,
                                   substeps=substeps or self.substeps)
        self.evaluations += 1
        return response.states if response.valid else None

    def residuals(self, theta, measured=None) -> np.ndarray:
        measured = self.measured if measured is None else measured
        states = self.simulate(theta)
        if states is None:   # an invalid plant or a run beyond P_s: a large, smooth penalty
            return np.full(self.count, 1e3)
        return np.concatenate([(states[k] - measured[k]) / self.noise[k] for k in measured])


def _noise_of_difference(log, key):
    p = log["P1"] - log["P2"]
    d2 = np.diff(p, 2)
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


def identify(design, log: BenchLog, fit=DEFAULT_FIT, *, confidence: float = 0.95, bootstrap: int = 20,
             seed: int = 0, workers: int = 1) -> IdentificationResult:
    """Fit ``fit`` parameters of ``design``'s plant to ``log`` (output error, noise-weighted least squares).

    Parameters
    ----------
    design : Design
        The design; its ``[plant]`` values are the starting point and every
        parameter not fitted keeps its value.
    log : BenchLog
        The measured signals (:func:`~ehss_design.model.bench_log.read_log`).
    fit : sequence of str
        Parameters to fit (:data:`FITTABLE`; default :data:`DEFAULT_FIT`).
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
    names = _check_fit(fit)
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) or not 0.5 <= confidence <= 0.9999:
        raise InputError("--confidence", confidence, "must be in 0.5..0.9999")
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) or not 0 <= bootstrap <= 10000:
        raise InputError("--bootstrap", bootstrap, "must be an integer in 0..10000")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError("--workers", workers, "must be an integer >= 1")
    _check_log(log, design.plant)
    # a parameter in a flat direction at the start (e.g. beta_e with V_t: only their ratio is in the model)
    # would let the search wander along it: fit the first of each such group, the others fixed at the design's
    first = _Problem(design, log, names)
    groups = _flat_groups(first, np.array([first.start[n] / s for n, s in zip(first.names, first.scale)]))
    pre_fixed = tuple(n for n in names if any(n in g and n != min(g, key=names.index) for g in groups))
    fitted = _solve(design, log, tuple(n for n in names if n not in pre_fixed), confidence,
                    evaluations=first.evaluations)
    fitted["flagged_with"].update({n: g for g in groups for n in g if n in pre_fixed})
    fixed = pre_fixed + tuple(n for n in names if n in fitted["flagged"] and n not in pre_fixed)
    if len(fixed) > len(pre_fixed) and len(fixed) < len(names):
        # a parameter the data cannot fix would carry the others along its flat direction: fix it at the
        # design's value and fit the rest again
        again = _solve(design, log, tuple(n for n in names if n not in fixed), confidence,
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
            estimate, std, identifiable, interval, b_int = float(problem.start_of(name)), math.nan, False, \
                (math.nan, math.nan), None
        parameters.append(ParameterEstimate(name, _UNITS[name], float(problem.start_of(name)), estimate, std,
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
    values = {f"plant.{p.name}": p.estimate for p in parameters if p.name != "u_offset" and p.identifiable}
    uncertainty = {f"uncertainty.{p.name}": {"distribution": "normal", "sd": p.std_error}
                   for p in parameters if p.name != "u_offset" and p.identifiable and p.std_error > 0}
    identified = design.with_values({**values, **uncertainty}) if values or uncertainty else design
    settings = {"fit": list(names), "fixed_after_check": list(fixed) if len(fixed) < len(names) else [],
                "confidence": confidence, "bootstrap": bootstrap, "seed": seed,
                "block_length": _block_length(log), "substeps": problem.substeps,
                "signals": list(problem.measured), "noise": dict(problem.noise), "log": log.to_dict(),
                "initial_state": {"x_p": problem.x0[0] + float(fitted["estimate"][-2]), "v": problem.x0[1],
                                  "P_L": problem.x0[2] + float(fitted["estimate"][-1])}}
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
            group = {problem.names[i] for i in np.flatnonzero(weights >= 0.3 * weights.max())} - set(_NUISANCE)
            if group:
                groups.append(group)
    return condition, groups


def _flat_groups(problem, theta) -> list:
    """The groups of fitted parameters that share a flat direction of the cost at ``theta``."""
    return _directions(problem, _jacobian(problem, theta))[1]


def _block_length(log) -> int:
    return max(1, int(round(log.t.size ** (1.0 / 3.0))))


def _solve(design, log, names, confidence, evaluations=0) -> dict:
    """One fit of ``names`` with its Jacobian statistics and the parameters in flat directions."""
    from scipy import stats

    problem = _Problem(design, log, names)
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
    for i, name in enumerate(problem.names[:len(names)]):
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
