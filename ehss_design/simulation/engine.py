"""Compiled fixed-step integration of the nonlinear closed loop, single runs and batches.

The engine integrates the physical plant of eqs (1)-(3) (states ``x_p, v, P_L``),
the observer (CFO eq (9) or the linear ESO, states ``z1..z4``) and the
controller (BSMC eq (37) or PID, with the PID's integrator state) with the
classical fourth-order Runge-Kutta method at a fixed step. Every right-hand side
is a function of :mod:`ehss_design.model.dynamics` compiled with :func:`numba.njit`
(one source of the equations; nothing is re-typed here).

Integrator and accuracy
-----------------------
RK4 at ``h = DEFAULT_STEP = 1e-4 s`` (equal to the metrics' sampling period
``T_s``). The fastest closed-loop modes are the observer poles at
``4 omega = 1800 rad/s``, the sliding-surface mode near ``-(k2 + c2) = -2100
rad/s`` and the CFO's algebraic feedthrough (``l1 = 4500`` times the
true-to-nominal input-gain ratio, up to about ``6000 rad/s`` at large load
pressure), so ``|h lambda| <= 0.6``, well inside RK4's stability interval
(2.78) and in its accurate range. Measured on Case 2 against RK4 at
``h = 1e-5``: max position difference 4e-11 m (CFO), 8e-11 m (ESO, PID) at
``h = 1e-4``; 6e-10 .. 1.3e-9 m at ``h = 2e-4`` (error ~ h^4). The tests check
the position against :func:`reference_solution` (scipy ``LSODA``,
``rtol = 1e-10``) on the same equations: the difference over Case 2 must stay
below 1e-9 m.

Reference signals are evaluated once on the grid of the RK stages (every half
step) with numpy-vectorised sympy functions (:mod:`ehss_design.model.scenarios`,
common subexpressions shared) and passed to the compiled loop as arrays; the
grid is cached per (scenario, step, duration), so repeated runs and batches
evaluate it once.

Speed: a 10-s Case 2 CFO-BSMC run (1e5 RK4 steps, 4e5 closed-loop
evaluations) takes about 14 ms on one core of the development machine
(``ehss-design bench``); the loop is bound by the latency of the chain
state -> measured x3 -> estimate -> control law -> valve flow -> derivatives in
each RK stage.

Modelling choices
-----------------
* True plant: eqs (1)-(3), valve flow ``k_t u sqrt(P_s - P_L sign u)`` (radicand
  clipped at 0, recorded as a validity violation), perturbation
  ``dddx_p += delta(t) (R1 x2 + R2(P_L, u) u)`` (Section 4).
* Controllers and observers know only ``f_k = R1 x2`` and the constant nominal
  ``R2`` at ``P_L = 0`` (:func:`ehss_design.model.plant.jerk_coefficients`) of the
  *nominal* plant (by default the same parameters as the true plant).
* ``x1, x2, x3`` are measured (``x3`` from eq (1)), optionally with seeded
  Gaussian noise held over each step (continuous controller) or each sample.
* ESO-BSMC: the BSMC law with the ESO's ``z4`` as estimate; the ESO uses the
  measured ``x2`` in ``f_k`` and ``x1`` for its correction.
* Initial state: at rest, ``x_p = v = 0``, ``P_L = f_d(0)/A``; observer and
  integrator states zero.
* Sampled-data option: measurements sampled and the command held (zero-order
  hold) every ``sample_period``; the observer integrates its ODE between samples
  with held inputs, which is its exact ZOH discretisation.

Batch API (for sweeps and Monte Carlo)
--------------------------------------
:func:`simulate_batch` runs many parameter sets of one scenario in parallel
(numba ``prange`` over both cores) without storing trajectories and returns a
:class:`BatchResult` of per-run metric arrays and failure flags (no exception
for a diverging run).

Numba cache
-----------
The compiled functions are cached on disk (``cache=True``), so a second process
loads them instead of compiling. Numba only checks the file of the cached
function, not the files of its callees, so this module stores a hash of
``dynamics.py`` next to the cache and drops the cache when it changes.
"""

import dataclasses
import functools
import hashlib
import math
import os
import types
from pathlib import Path

import numba
import numpy as np

from ehss_design.model import dynamics
from ehss_design.errors import InputError
from ehss_design.model.parameters import DEFAULT_BANDWIDTH, BSMCGains, CFOGains, ESOGains, PIDGains, PlantParameters, parse_number
from ehss_design.model.plant import jerk_coefficients
from ehss_design.results import Result

__all__ = [
    "CONTROLLERS",
    "DEFAULT_STEP",
    "DEFAULT_OUTPUT_PERIOD",
    "OUTPUT_COLUMNS",
    "DIVERGENCE_LIMITS",
    "EngineOptions",
    "EngineRun",
    "BatchResult",
    "SimulationDiverged",
    "run",
    "simulate_batch",
    "reference_rhs",
    "reference_solution",
    "warm_up",
]

#: Controller names and their engine codes.
CONTROLLERS = ("cfo", "eso", "pid")
#: Default RK4 step [s].
DEFAULT_STEP = 1e-4
#: Sampling period of the stored trajectories and of the metrics, ``T_s`` [s] (Section 4).
DEFAULT_OUTPUT_PERIOD = 1e-4
#: Columns of :attr:`EngineRun.outputs`.
OUTPUT_COLUMNS = ("t", "x1", "x2", "x3", "P_L", "u", "u_raw", "f_hat", "f_u")
#: A state beyond these is "absurd" and stops the run: |x_p| [m], |v| [m/s], |P_L| / P_s [-].
DIVERGENCE_LIMITS = {"position_m": 10.0, "velocity_m_s": 100.0, "pressure_ratio": 100.0}

# ------------------------------------------------------------------------- stale cache guard

_HERE = Path(__file__).resolve().parent


def _guard_cache() -> str:
    digest = hashlib.sha256((_HERE.parent / "model" / "dynamics.py").read_bytes()).hexdigest()[:16]
    cache_dir = _HERE / "__pycache__"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return digest  # a user cache directory: leave it alone
    stamp = cache_dir / "engine.dynamics-hash"
    try:
        if stamp.exists() and stamp.read_text().strip() == digest:
            return digest
        for path in cache_dir.glob("engine.*.nb[ic]"):
            try:
                path.unlink()
            except OSError:
                pass
        cache_dir.mkdir(exist_ok=True)
        tmp = cache_dir / f".engine.dynamics-hash.{os.getpid()}"
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:  # read-only install: numba falls back to its own cache location
        pass
    return digest


DYNAMICS_HASH = _guard_cache()


#: numba options of every compiled function (the stage helpers ``_law``, ``_deriv`` and
#: ``_continuous_stage`` are also inlined at numba-IR level, which removes their array
#: arguments and tuple returns from the inner loop: 2.2x faster): numpy error model (no zero-division checks) and
#: the fast-math flags that keep IEEE infinities and NaNs (so divergence checks stay valid):
#: FMA contraction, reciprocal and reassociation (differences ~1e-17 m in x1, ~20 % faster).
_JIT = {"error_model": "numpy", "fastmath": {"contract", "arcp", "nsz", "reassoc", "afn"}}


def _jit_dynamics():
    """``numba.njit`` versions of every function of :mod:`dynamics`, calling each other."""
    namespace = {"math": math, "__builtins__": __builtins__}
    for name in dynamics.__all__:
        fn = getattr(dynamics, name)
        copy = types.FunctionType(fn.__code__, namespace, name, fn.__defaults__, fn.__closure__)
        copy.__module__ = fn.__module__
        copy.__doc__ = fn.__doc__
        namespace[name] = numba.njit(copy, **_JIT)
    return types.SimpleNamespace(**{n: namespace[n] for n in dynamics.__all__})


_dyn = _jit_dynamics()
_plant_derivatives = _dyn.plant_derivatives
_plant_acceleration = _dyn.plant_acceleration
_load_pressure_at_rest = _dyn.load_pressure_at_rest
_cfo_derivatives = _dyn.cfo_derivatives
_cfo_estimate = _dyn.cfo_estimate
_eso_derivatives = _dyn.eso_derivatives
_bsmc_control = _dyn.bsmc_control
_pid_control = _dyn.pid_control
_saturate = _dyn.saturate

# ------------------------------------------------------------------------- compiled core
# Parameter vector P: m, A, B, beta_e, V_t, C_t, k_t, P_s, R1 (true), R1 (nominal),
#   R2 (nominal), u_max, noise std x1, x2, x3, unused.
# Gain vector G: g1..g4 (CFO l1 l2 l3 lambda or ESO le1..le4), k1 k2 k3 c1 c2, kp ki kd.
# Signal array S: rows of scenarios.SIGNALS at times j h / 2.
N_P = 16
N_G = 12
# accumulator layout (one row per run)
A_N, A_SUM_ABS, A_MEAN_ABS, A_M2_ABS, A_SUM_SQ, A_SUM_ITAE48, A_ITAE, A_MAX_ABS, \
    A_EST_SQ, A_EST_MAX, A_U_SQ, A_U_MAX, A_P_FIRST, A_P_COUNT, A_P_MAX, A_SAT_FIRST, \
    A_SAT_COUNT, A_STATUS, A_FAIL_T, A_PREV_TE, A_EST_N, A_STEPS = range(22)
N_ACC = 22


@numba.njit(cache=True, **_JIT)
def _splitmix(x):
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@numba.njit(cache=True, **_JIT)
def _normal(seed, run, index, channel):
    """Standard normal number, a pure function of (seed, run, index, channel) (Box-Muller)."""
    key = _splitmix(_splitmix(_splitmix(np.uint64(seed)) ^ np.uint64(run))
                    ^ np.uint64(4 * index + channel))
    u1 = (float(key >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16
    u2 = (float(_splitmix(key) >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@numba.njit(cache=True, inline="always", **_JIT)
def _law(ctrl, y, x1, x2, x3, j, S, P, G):
    """Estimate and unsaturated command from measured states at signal index ``j``."""
    if ctrl == 2:
        return 0.0, _pid_control(x1, x2, S[0, j], S[1, j], y[7], G[9], G[10], G[11])
    if ctrl == 0:
        fhat = _cfo_estimate(y[3], y[4], y[5], y[6], x1, x2, x3, G[0], G[1], G[2])
    else:
        fhat = y[6]
    u = _bsmc_control(x1, x2, x3, S[0, j], S[1, j], S[2, j], S[3, j], fhat,
                      G[4], G[5], G[6], G[7], G[8], P[9], P[10])
    return fhat, u


@numba.njit(cache=True, inline="always", **_JIT)
def _deriv(ctrl, y, dy, j, S, P, G, u, x1, x2, x3):
    """Closed-loop state derivative with applied command ``u`` and measurements ``x1..x3``."""
    dxp, dv, dpl = _plant_derivatives(y[0], y[1], y[2], u, S[5, j], S[7, j],
                                      P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8])
    dy[0] = dxp
    dy[1] = dv
    dy[2] = dpl
    if ctrl == 0:
        a, b, c, d = _cfo_derivatives(y[3], y[4], y[5], y[6], x1, x2, x3, u,
                                      G[0], G[1], G[2], G[3], P[9], P[10])
        dy[7] = 0.0
    elif ctrl == 1:
        a, b, c, d = _eso_derivatives(y[3], y[4], y[5], y[6], x1, x2, u,
                                      G[0], G[1], G[2], G[3], P[9], P[10])
        dy[7] = 0.0
    else:
        a, b, c, d = 0.0, 0.0, 0.0, 0.0
        dy[7] = S[0, j] - x1
    dy[3] = a
    dy[4] = b
    dy[5] = c
    dy[6] = d


@numba.njit(cache=True, inline="always", **_JIT)
def _continuous_stage(ctrl, y, dy, j, S, P, G, n1, n2, n3):
    x1 = y[0] + n1
    x2 = y[1] + n2
    x3 = _plant_acceleration(y[1], y[2], S[5, j], P[0], P[1], P[2]) + n3
    fhat, u_raw = _law(ctrl, y, x1, x2, x3, j, S, P, G)
    u = _saturate(u_raw, P[11])
    _deriv(ctrl, y, dy, j, S, P, G, u, x1, x2, x3)
    return fhat, u_raw, u


@numba.njit(cache=True, inline="always", **_JIT)
def _noise(P, seed, run_index, index):
    """Measurement noise on ``x1, x2, x3`` of sample ``index``."""
    return (P[12] * _normal(seed, run_index, index, 0), P[13] * _normal(seed, run_index, index, 1),
            P[14] * _normal(seed, run_index, index, 2))


@numba.njit(cache=True, inline="always", **_JIT)
def _rk4_stage(ctrl, y, yt, k_prev, c, k, j, S, P, G, hold, uh, x1h, x2h, x3h, n1, n2, n3):
    """One later RK4 stage: ``k = f(y + c k_prev)`` at signal index ``j``."""
    for q in range(8):
        yt[q] = y[q] + c * k_prev[q]
    if hold == 0:
        _continuous_stage(ctrl, yt, k, j, S, P, G, n1, n2, n3)
    else:
        _deriv(ctrl, yt, k, j, S, P, G, uh, x1h, x2h, x3h)


@numba.njit(cache=True, **_JIT)
def _run(S, h, n_steps, out_every, hold, ctrl, P, G, seed, run_index, store, out, acc):
    """Integrate one closed-loop run; fill ``out`` (if ``store``) and the accumulators ``acc``.

    Accumulators are kept in local scalars inside the loop (no stores to ``acc``
    on the integration's critical path) and written to ``acc`` at the end.
    """
    y = np.zeros(8)
    yt = np.zeros(8)
    k1 = np.zeros(8)
    k2 = np.zeros(8)
    k3 = np.zeros(8)
    k4 = np.zeros(8)
    y[2] = _load_pressure_at_rest(S[5, 0], P[1])
    noisy = P[12] > 0.0 or P[13] > 0.0 or P[14] > 0.0
    ts = out_every * h
    p_s = P[7]
    # accumulators
    n_samp = 0.0
    sum_abs = 0.0
    mean_abs = 0.0
    m2_abs = 0.0
    sum_sq = 0.0
    sum_itae48 = 0.0
    itae = 0.0
    max_abs = 0.0
    est_sq = 0.0
    est_n = 0.0
    est_max = 0.0
    u_sq = 0.0
    u_max = 0.0
    prev_te = 0.0
    p_first = -1.0
    p_count = 0.0
    p_max = 0.0
    sat_first = -1.0
    sat_count = 0.0
    status = 0
    fail_t = -1.0
    steps_done = 0
    x1h = 0.0
    x2h = 0.0
    x3h = 0.0
    fh = 0.0
    urh = 0.0
    uh = 0.0
    n1 = 0.0
    n2 = 0.0
    n3 = 0.0
    for n in range(n_steps + 1):
        j = 2 * n
        t = n * h
        if hold == 0:
            if noisy:
                n1, n2, n3 = _noise(P, seed, run_index, n)
            fhat, u_raw, u = _continuous_stage(ctrl, y, k1, j, S, P, G, n1, n2, n3)
        else:
            if n % hold == 0:
                if noisy:
                    n1, n2, n3 = _noise(P, seed, run_index, n // hold)
                x1h = y[0] + n1
                x2h = y[1] + n2
                x3h = _plant_acceleration(y[1], y[2], S[5, j], P[0], P[1], P[2]) + n3
                fh, urh = _law(ctrl, y, x1h, x2h, x3h, j, S, P, G)
                uh = _saturate(urh, P[11])
            fhat = fh
            u_raw = urh
            u = uh
            _deriv(ctrl, y, k1, j, S, P, G, uh, x1h, x2h, x3h)
        if u != u_raw:
            if sat_first < 0.0:
                sat_first = t
            sat_count += 1.0
        if n % out_every == 0:
            i = n // out_every
            x3 = _plant_acceleration(y[1], y[2], S[5, j], P[0], P[1], P[2])
            # true lumped disturbance, eqs (6)-(7): jerk - R1n x2 - R2n u; the jerk is eq (1)
            # differentiated, i.e. the acceleration formula applied to (dv, dP_L, df_d)
            jerk = _plant_acceleration(k1[1], k1[2], S[6, j], P[0], P[1], P[2])
            fu = jerk - P[9] * y[1] - P[10] * u
            e = y[0] - S[0, j]
            ae = abs(e)
            te = t * ae
            if i >= 1:
                n_samp += 1.0
                sum_abs += ae
                delta = ae - mean_abs
                mean_abs += delta / n_samp
                m2_abs += delta * (ae - mean_abs)
                sum_sq += e * e
                sum_itae48 += te
                itae += 0.5 * ts * (te + prev_te)
                if ae > max_abs:
                    max_abs = ae
                if ctrl != 2:
                    de = fu - fhat
                    est_sq += de * de
                    est_n += 1.0
                    if abs(de) > est_max:
                        est_max = abs(de)
                u_sq += u * u
            if abs(u) > u_max:
                u_max = abs(u)
            prev_te = te
            if store:
                out[i, 0] = t
                out[i, 1] = y[0]
                out[i, 2] = y[1]
                out[i, 3] = x3
                out[i, 4] = y[2]
                out[i, 5] = u
                out[i, 6] = u_raw
                out[i, 7] = fhat
                out[i, 8] = fu
        if n == n_steps:
            break
        _rk4_stage(ctrl, y, yt, k1, 0.5 * h, k2, j + 1, S, P, G, hold, uh, x1h, x2h, x3h, n1, n2, n3)
        _rk4_stage(ctrl, y, yt, k2, 0.5 * h, k3, j + 1, S, P, G, hold, uh, x1h, x2h, x3h, n1, n2, n3)
        _rk4_stage(ctrl, y, yt, k3, h, k4, j + 2, S, P, G, hold, uh, x1h, x2h, x3h, n1, n2, n3)
        finite = True
        for q in range(8):
            y[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])
            if not math.isfinite(y[q]):
                finite = False
        steps_done = n + 1
        ratio = abs(y[2]) / p_s
        if not finite or abs(y[0]) > 10.0 or abs(y[1]) > 100.0 or ratio > 100.0:
            status = 1
            fail_t = (n + 1) * h
            break
        if ratio >= 1.0:
            if p_first < 0.0:
                p_first = (n + 1) * h
            p_count += 1.0
        if ratio > p_max:
            p_max = ratio
    acc[A_N] = n_samp
    acc[A_SUM_ABS] = sum_abs
    acc[A_MEAN_ABS] = mean_abs
    acc[A_M2_ABS] = m2_abs
    acc[A_SUM_SQ] = sum_sq
    acc[A_SUM_ITAE48] = sum_itae48
    acc[A_ITAE] = itae
    acc[A_MAX_ABS] = max_abs
    acc[A_EST_SQ] = est_sq
    acc[A_EST_MAX] = est_max
    acc[A_U_SQ] = u_sq
    acc[A_U_MAX] = u_max
    acc[A_P_FIRST] = p_first
    acc[A_P_COUNT] = p_count
    acc[A_P_MAX] = p_max
    acc[A_SAT_FIRST] = sat_first
    acc[A_SAT_COUNT] = sat_count
    acc[A_STATUS] = float(status)
    acc[A_FAIL_T] = fail_t
    acc[A_PREV_TE] = prev_te
    acc[A_EST_N] = est_n
    acc[A_STEPS] = float(steps_done)
    return status


@numba.njit(cache=True, parallel=True, **_JIT)
def _batch(S, h, n_steps, out_every, hold, ctrls, P, G, seed, acc):
    dummy = np.zeros((1, 9))
    for r in numba.prange(P.shape[0]):
        _run(S, h, n_steps, out_every, hold, ctrls[r], P[r], G[r], seed, r, False, dummy, acc[r])


# ------------------------------------------------------------------------- python side


class SimulationDiverged(RuntimeError):
    """A run left the physically meaningful range (non-finite or absurd state).

    Attributes
    ----------
    controller : str
        ``"cfo"``, ``"eso"`` or ``"pid"``.
    time : float
        Simulation time [s] at which the state became non-finite or absurd.
    scenario : str
        Scenario name.
    """

    def __init__(self, controller: str, time: float, scenario: str = ""):
        self.controller = controller
        self.time = float(time)
        self.scenario = scenario
        limits = ", ".join(f"{k} {v:g}" for k, v in DIVERGENCE_LIMITS.items())
        super().__init__(f"{controller} run of {scenario or 'scenario'} diverged at t = {self.time:.6g} s "
                         f"(non-finite state or beyond {limits})")


def _positive(field, value, allow_zero=False, allow_inf=False):
    number = parse_number(field, value)
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        raise InputError(field, value, "must be finite")
    if number < 0 or (number == 0 and not allow_zero):
        raise InputError(field, value, "must be >= 0" if allow_zero else "must be > 0")
    return number


def _multiple(field, period, step):
    ratio = period / step
    k = int(round(ratio))
    if k < 1 or abs(ratio - k) > 1e-9 * max(1.0, ratio):
        raise InputError(field, period, f"must be a positive integer multiple of the step {step:g} s")
    return k


@dataclasses.dataclass(frozen=True)
class EngineOptions(Result):
    """Numerical and modelling options of a run, validated on construction.

    Parameters
    ----------
    duration : float
        Simulated time [s] (Section 4: 10 s).
    step : float
        RK4 step ``h`` [s] (default :data:`DEFAULT_STEP`).
    output_period : float
        Sampling period ``T_s`` of the stored signals and of the metrics [s]
        (default 1e-4 s); an integer multiple of ``step``.
    u_max : float
        Valve command limit ``|u| <= u_max`` [V]; ``inf`` means no limit.
    noise_std : tuple of 3 floats
        Standard deviations of the Gaussian measurement noise on ``x1`` [m],
        ``x2`` [m/s], ``x3`` [m/s^2]; zeros mean exact measurements.
    seed : int
        Seed of the noise (a counter-based generator: the same seed gives the
        same noise in single and batch runs).
    sample_period : float
        Controller sampling period ``T_s`` [s] for the sampled-data option
        (zero-order hold); ``0`` means a continuous controller. An integer
        multiple of ``step``.
    """

    duration: float = 10.0
    step: float = DEFAULT_STEP
    output_period: float = DEFAULT_OUTPUT_PERIOD
    u_max: float = math.inf
    noise_std: tuple = (0.0, 0.0, 0.0)
    seed: int = 0
    sample_period: float = 0.0

    def __post_init__(self):
        setattr_ = object.__setattr__
        setattr_(self, "duration", _positive("duration", self.duration))
        setattr_(self, "step", _positive("step", self.step))
        setattr_(self, "output_period", _positive("output_period", self.output_period))
        setattr_(self, "u_max", _positive("u_max", self.u_max, allow_inf=True))
        setattr_(self, "sample_period", _positive("sample_period", self.sample_period, allow_zero=True))
        noise = self.noise_std
        if isinstance(noise, (int, float)):
            noise = (noise, noise, noise)
        if not isinstance(noise, (list, tuple)) or len(noise) != 3:
            raise InputError("noise_std", self.noise_std, "must be three standard deviations (x1, x2, x3)")
        setattr_(self, "noise_std", tuple(_positive(f"noise_std[{i}]", v, allow_zero=True)
                                          for i, v in enumerate(noise)))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError("seed", self.seed, "must be an integer >= 0")
        setattr_(self, "seed", int(self.seed))
        if self.step > self.output_period:
            raise InputError("step", self.step, f"must not exceed the output period {self.output_period:g} s")
        self.out_every
        self.hold_steps
        if self.n_steps < self.out_every:
            raise InputError("duration", self.duration, "must cover at least one output period")

    @property
    def out_every(self) -> int:
        """Steps per output sample."""
        return _multiple("output_period", self.output_period, self.step)

    @property
    def hold_steps(self) -> int:
        """Steps per controller sample (0: continuous)."""
        if self.sample_period == 0:
            return 0
        return _multiple("sample_period", self.sample_period, self.step)

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps (``duration`` rounded down to whole output periods)."""
        return int(math.floor(self.duration / self.output_period + 1e-9)) * self.out_every

    def settings(self) -> dict:
        """Everything needed to reproduce the numerics, JSON-safe."""
        return {
            "solver": "classical Runge-Kutta 4 (fixed step, numba)",
            "step_s": self.step,
            "duration_s": self.n_steps * self.step,
            "output_period_s": self.output_period,
            "u_max_V": self.u_max,
            "noise_std": {"x1_m": self.noise_std[0], "x2_m_s": self.noise_std[1],
                          "x3_m_s2": self.noise_std[2]},
            "seed": self.seed,
            "controller_sampling": ("continuous" if self.sample_period == 0
                                    else f"zero-order hold, T_s = {self.sample_period:g} s"),
            "sample_period_s": self.sample_period,
        }


def _controller_code(controller) -> int:
    if controller not in CONTROLLERS:
        raise InputError("controller", controller, "must be cfo, eso or pid")
    return CONTROLLERS.index(controller)


def _default_observer_gains(controller, bandwidth, pattern):
    from ehss_design.design.observers import design_gains
    if controller == "pid":
        return None
    return design_gains(controller, bandwidth, pattern)


def _gain_vector(controller, observer_gains, bsmc, pid) -> np.ndarray:
    G = np.zeros(N_G)
    if controller == "cfo":
        if not isinstance(observer_gains, CFOGains):
            raise InputError("observer_gains", observer_gains, "the cfo controller needs CFOGains")
        G[0:4] = (observer_gains.l1, observer_gains.l2, observer_gains.l3, observer_gains.filter_gain)
    elif controller == "eso":
        if not isinstance(observer_gains, ESOGains):
            raise InputError("observer_gains", observer_gains, "the eso controller needs ESOGains")
        G[0:4] = (observer_gains.le1, observer_gains.le2, observer_gains.le3, observer_gains.le4)
    G[4:9] = (bsmc.k1, bsmc.k2, bsmc.k3, bsmc.c1, bsmc.c2)
    G[9:12] = (pid.kp, pid.ki, pid.kd)
    return G


def _parameter_vector(plant: PlantParameters, nominal: PlantParameters, options: EngineOptions) -> np.ndarray:
    true = jerk_coefficients(plant)
    nom = jerk_coefficients(nominal)
    return np.array([plant.m, plant.A, plant.B, plant.beta_e, plant.V_t, plant.C_t, plant.k_t, plant.P_s,
                     true.R1, nom.R1, nom.R2, options.u_max if math.isfinite(options.u_max) else 0.0,
                     *options.noise_std, 0.0])


@functools.lru_cache(maxsize=8)
def _cached_grid(scenario, step, n_steps) -> np.ndarray:
    times = np.arange(2 * n_steps + 1) * (0.5 * step)
    grid = np.ascontiguousarray(scenario.signals(times))
    grid.setflags(write=False)
    return grid


def _signal_grid(scenario, options: EngineOptions) -> np.ndarray:
    """Scenario signals at every RK stage time ``j h / 2`` (cached per scenario and grid)."""
    return _cached_grid(scenario, options.step, options.n_steps)


@dataclasses.dataclass(frozen=True)
class EngineRun(Result):
    """Raw output of one engine run.

    Attributes
    ----------
    controller : str
    scenario : Scenario
    options : EngineOptions
    outputs : numpy.ndarray, shape (N + 1, 9)
        Columns :data:`OUTPUT_COLUMNS` at ``t_i = i T_s``: time [s], position
        ``x1`` [m], velocity ``x2`` [m/s], acceleration ``x3`` [m/s^2], load
        pressure ``P_L`` [Pa], applied command ``u`` [V], unsaturated command
        [V], estimate ``fhat_u`` [m/s^3] (0 for PID) and the true lumped
        disturbance ``f_u`` [m/s^3] (eqs 6-7 against the nominal model).
    reference : numpy.ndarray, shape (8, N + 1)
        The scenario signals (:data:`~ehss_design.model.scenarios.SIGNALS`) at ``t_i``.
    accumulators : numpy.ndarray
        In-loop sums (metrics and validity) of the compiled run.
    """

    controller: str
    scenario: object
    options: EngineOptions
    outputs: np.ndarray
    reference: np.ndarray
    accumulators: np.ndarray

    def column(self, name) -> np.ndarray:
        """One output column by name (see :data:`OUTPUT_COLUMNS`)."""
        return self.outputs[:, OUTPUT_COLUMNS.index(name)]

    def validity(self) -> dict:
        """Physical validity of the run (pressure limit and saturation), JSON-safe."""
        return _validity(self.accumulators, self.options)


def _validity(acc, options) -> dict:
    steps = max(acc[A_STEPS], 1.0)
    first_p = acc[A_P_FIRST]
    first_s = acc[A_SAT_FIRST]
    return {
        "pressure_limit_reached": bool(first_p >= 0),
        "pressure_limit_first_time_s": float(first_p) if first_p >= 0 else None,
        "pressure_limit_fraction": float(acc[A_P_COUNT] / steps),
        "max_abs_P_L_over_P_s": float(acc[A_P_MAX]),
        "saturated": bool(first_s >= 0),
        "saturation_first_time_s": float(first_s) if first_s >= 0 else None,
        "saturation_fraction": float(acc[A_SAT_COUNT] / (steps + 1.0)),
        "u_max_V": options.u_max,
        "note": "valve formula eq (3) holds only while |P_L| < P_s; beyond, the flow is clipped to 0",
    }


def run(scenario, controller: str, plant: PlantParameters = PlantParameters(), *,
        observer_gains=None, bandwidth: float = DEFAULT_BANDWIDTH, pattern: str = "paper",
        bsmc: BSMCGains = BSMCGains(), pid: PIDGains = PIDGains(),
        nominal: PlantParameters | None = None, options: EngineOptions = EngineOptions()) -> EngineRun:
    """Integrate one closed-loop run.

    Parameters
    ----------
    scenario : Scenario or int or str
        A :class:`~ehss_design.model.scenarios.Scenario` or a paper case (1, 2).
    controller : {"cfo", "eso", "pid"}
        CFO-BSMC, ESO-BSMC or PID.
    plant : PlantParameters
        The true plant (Table 1 by default).
    observer_gains : CFOGains or ESOGains, optional
        Default: placed from ``bandwidth`` and ``pattern`` (:func:`~ehss_design.design.observers.design_gains`).
    bandwidth : float
        Observer bandwidth ``omega`` [rad/s] (Section 4: 450).
    pattern : str
        Observer pole pattern.
    bsmc, pid : BSMCGains, PIDGains
        Controller gains (Section 4 defaults).
    nominal : PlantParameters, optional
        The model the controller and observer know (``R1``, ``R2`` at ``P_L = 0``);
        default ``plant``.
    options : EngineOptions

    Returns
    -------
    EngineRun

    Raises
    ------
    SimulationDiverged
        When the state becomes non-finite or absurd (:data:`DIVERGENCE_LIMITS`).
    InputError
        For invalid inputs.
    """
    from ehss_design.model.scenarios import resolve
    scenario = resolve(scenario)
    code = _controller_code(controller)
    if observer_gains is None:
        observer_gains = _default_observer_gains(controller, bandwidth, pattern)
    G = _gain_vector(controller, observer_gains, bsmc, pid)
    P = _parameter_vector(plant, nominal or plant, options)
    S = _signal_grid(scenario, options)
    n_out = options.n_steps // options.out_every + 1
    out = np.full((n_out, len(OUTPUT_COLUMNS)), np.nan)
    acc = np.zeros(N_ACC)
    status = _run(S, options.step, options.n_steps, options.out_every, options.hold_steps, code,
                  P, G, options.seed, 0, True, out, acc)
    if status != 0:
        raise SimulationDiverged(controller, acc[A_FAIL_T], scenario.name)
    reference = S[:, ::2 * options.out_every]
    return EngineRun(controller, scenario, options, out, reference, acc)


def warm_up() -> float:
    """Compile (or load from the numba cache) the engine; returns the seconds it took."""
    import time
    from ehss_design.model.scenarios import case
    start = time.perf_counter()
    options = EngineOptions(duration=1e-3, step=5e-5, output_period=1e-4)
    for controller in CONTROLLERS:
        run(case(2), controller, options=options)
    simulate_batch(case(2), "cfo", [PlantParameters()], options=options)
    return time.perf_counter() - start


# ------------------------------------------------------------------------- batch


@dataclasses.dataclass(frozen=True)
class BatchResult(Result):
    """Per-run metrics of :func:`simulate_batch` (arrays of length ``n_runs``).

    Attributes
    ----------
    mae, rmse_eq47, rmse, itae_eq48, itae, max_abs_error : numpy.ndarray
        Tracking metrics as in :mod:`ehss_design.simulation.metrics` (eqs 46-48 and the
        standard definitions) of ``e1 = x1 - x_d`` sampled every ``T_s``.
    estimation_rms, estimation_max : numpy.ndarray
        RMS and maximum of ``f_u - fhat_u`` [m/s^3] (NaN for PID).
    u_rms, u_max_abs : numpy.ndarray
        Control effort [V].
    pressure_limit_reached, saturated : numpy.ndarray of bool
        Validity flags.
    failed : numpy.ndarray of bool
        The run diverged (its metrics are those of the part before failing and
        should not be used).
    failure_time : numpy.ndarray
        Time of divergence [s] (NaN when not failed).
    controllers : tuple of str
    settings : dict
    """

    mae: np.ndarray
    rmse_eq47: np.ndarray
    rmse: np.ndarray
    itae_eq48: np.ndarray
    itae: np.ndarray
    max_abs_error: np.ndarray
    estimation_rms: np.ndarray
    estimation_max: np.ndarray
    u_rms: np.ndarray
    u_max_abs: np.ndarray
    pressure_limit_reached: np.ndarray
    saturated: np.ndarray
    failed: np.ndarray
    failure_time: np.ndarray
    controllers: tuple
    settings: dict

    def __len__(self):
        return len(self.mae)


def _batch_metrics(acc: np.ndarray) -> dict:
    n = np.maximum(acc[:, A_N], 1.0)
    est_n = acc[:, A_EST_N]
    with np.errstate(invalid="ignore", divide="ignore"):
        est_rms = np.where(est_n > 0, np.sqrt(acc[:, A_EST_SQ] / np.maximum(est_n, 1.0)), np.nan)
    return {
        "mae": acc[:, A_SUM_ABS] / n,
        "rmse_eq47": np.sqrt(np.maximum(acc[:, A_M2_ABS], 0.0) / n),
        "rmse": np.sqrt(acc[:, A_SUM_SQ] / n),
        "itae_eq48": acc[:, A_SUM_ITAE48].copy(),
        "itae": acc[:, A_ITAE].copy(),
        "max_abs_error": acc[:, A_MAX_ABS].copy(),
        "estimation_rms": est_rms,
        "estimation_max": np.where(est_n > 0, acc[:, A_EST_MAX], np.nan),
        "u_rms": np.sqrt(acc[:, A_U_SQ] / n),
        "u_max_abs": acc[:, A_U_MAX].copy(),
        "pressure_limit_reached": acc[:, A_P_FIRST] >= 0,
        "saturated": acc[:, A_SAT_FIRST] >= 0,
        "failed": acc[:, A_STATUS] > 0,
        "failure_time": np.where(acc[:, A_STATUS] > 0, acc[:, A_FAIL_T], np.nan),
    }


def _per_run(value, n_runs, field):
    if isinstance(value, (list, tuple)):
        if len(value) != n_runs:
            raise InputError(field, f"{len(value)} items", f"must have one item per run ({n_runs})")
        return list(value)
    return [value] * n_runs


def _plants(plants) -> list:
    if isinstance(plants, PlantParameters):
        return [plants]
    if isinstance(plants, dict):  # {field: array} of equal lengths, missing fields nominal
        names = [f.name for f in dataclasses.fields(PlantParameters)]
        for key in plants:
            if key not in names:
                raise InputError("plants", key, f"unknown plant parameter (known: {', '.join(names)})")
        lengths = {len(np.atleast_1d(v)) for v in plants.values()}
        if len(lengths) != 1:
            raise InputError("plants", sorted(lengths), "arrays must have equal lengths")
        n = lengths.pop()
        cols = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in plants.items()}
        return [PlantParameters(**{k: float(c[i]) for k, c in cols.items()}) for i in range(n)]
    plants = list(plants)
    if not plants or not all(isinstance(p, PlantParameters) for p in plants):
        raise InputError("plants", type(plants).__name__,
                         "must be PlantParameters, a non-empty list of them or a dict of arrays")
    return plants


def simulate_batch(scenario, controller, plants, *, observer_gains=None, bandwidth: float = DEFAULT_BANDWIDTH,
                   pattern: str = "paper", bsmc=BSMCGains(), pid=PIDGains(), nominal=None,
                   options: EngineOptions = EngineOptions()) -> BatchResult:
    """Run many closed loops of one scenario in parallel; metrics per run, no trajectories.

    Parameters
    ----------
    scenario : Scenario or int or str
        Shared by every run.
    controller : str or list of str
        ``"cfo"``, ``"eso"``, ``"pid"`` for all runs, or one per run.
    plants : PlantParameters, list of PlantParameters, or dict of arrays
        The true plant of each run; a dict maps :class:`PlantParameters` field
        names to equal-length arrays (missing fields take Table 1 values).
    observer_gains : CFOGains/ESOGains or list, optional
        One for all runs or one per run; default placed from ``bandwidth`` and
        ``pattern`` for each run's controller.
    bandwidth, pattern : float, str
        Used when ``observer_gains`` is None.
    bsmc, pid : gains or list of gains
        One for all runs or one per run.
    nominal : PlantParameters or list, optional
        The model the controllers know (``R1``, ``R2`` at ``P_L = 0``).
        Default: each run's own plant. For robustness studies pass the
        nominal ``PlantParameters()`` so that the controller does not know the
        perturbed plant.
    options : EngineOptions
        Shared numerical options; noise (if any) differs per run (run index in
        the counter-based generator) and is reproducible from ``options.seed``.

    Returns
    -------
    BatchResult
        Arrays of per-run metrics and ``failed`` flags; a diverging run does not
        raise.

    Examples
    --------
    >>> from ehss_design.simulation.engine import simulate_batch, EngineOptions
    >>> from ehss_design.model.parameters import PlantParameters
    >>> runs = simulate_batch(2, "cfo", {"m": [27.0, 30.0, 33.0]},
    ...                       nominal=PlantParameters(), options=EngineOptions(duration=0.1))
    >>> runs.mae.shape, bool(runs.failed.any())
    ((3,), False)
    """
    from ehss_design.model.scenarios import resolve
    scenario = resolve(scenario)
    plant_list = _plants(plants)
    n = len(plant_list)
    ctrls = _per_run(controller, n, "controller")
    codes = np.array([_controller_code(c) for c in ctrls], dtype=np.int64)
    if observer_gains is None:
        cache = {}
        gains = []
        for c in ctrls:
            if c not in cache:
                cache[c] = _default_observer_gains(c, bandwidth, pattern)
            gains.append(cache[c])
    else:
        gains = _per_run(observer_gains, n, "observer_gains")
    bsmcs = _per_run(bsmc, n, "bsmc")
    pids = _per_run(pid, n, "pid")
    nominals = _per_run(nominal, n, "nominal")
    G = np.array([_gain_vector(c, g, b, p) for c, g, b, p in zip(ctrls, gains, bsmcs, pids)])
    P = np.array([_parameter_vector(pl, nom or pl, options) for pl, nom in zip(plant_list, nominals)])
    S = _signal_grid(scenario, options)
    acc = np.zeros((n, N_ACC))
    _batch(S, options.step, options.n_steps, options.out_every, options.hold_steps, codes,
           P, G, options.seed, acc)
    settings = dict(options.settings(), scenario=scenario.to_dict(), runs=n,
                    threads=numba.get_num_threads())
    return BatchResult(**_batch_metrics(acc), controllers=tuple(ctrls), settings=settings)


# ------------------------------------------------------------------------- scipy reference


def reference_rhs(scenario, controller: str, plant: PlantParameters = PlantParameters(), *,
                  observer_gains=None, bandwidth: float = DEFAULT_BANDWIDTH, pattern: str = "paper",
                  bsmc=BSMCGains(), pid=PIDGains(), nominal=None, u_max: float = math.inf):
    """Pure-python closed-loop right-hand side ``f(t, y)`` from the :mod:`dynamics` functions.

    Independent of the compiled loop (plain python, ``math``-lambdified
    scenario signals evaluated at the solver's times), for checking the engine
    against tight-tolerance adaptive solvers. Continuous controller, no noise.

    Returns
    -------
    (rhs, y0) : (callable, numpy.ndarray)
        State ``y = [x_p, v, P_L, z1, z2, z3, z4, integral]``.
    """
    from ehss_design.model.scenarios import resolve
    scenario = resolve(scenario)
    code = _controller_code(controller)
    if observer_gains is None:
        observer_gains = _default_observer_gains(controller, bandwidth, pattern)
    G = [float(g) for g in _gain_vector(controller, observer_gains, bsmc, pid)]
    true = jerk_coefficients(plant)
    nom = jerk_coefficients(nominal or plant)
    p = plant
    xd_f, dxd_f, ddxd_f, dddxd_f, _, fd_f, _, delta_f = scenario.scalar_functions()
    d = dynamics
    limit = u_max if math.isfinite(u_max) else 0.0

    def rhs(t, y):
        x_p, v, P_L, z1, z2, z3, z4, _integral = (float(q) for q in y)
        f_d = fd_f(t)
        xd, dxd = xd_f(t), dxd_f(t)
        x3 = d.plant_acceleration(v, P_L, f_d, p.m, p.A, p.B)
        if code == 2:
            u = d.pid_control(x_p, v, xd, dxd, _integral, G[9], G[10], G[11])
        else:
            fhat = (d.cfo_estimate(z1, z2, z3, z4, x_p, v, x3, G[0], G[1], G[2]) if code == 0 else z4)
            u = d.bsmc_control(x_p, v, x3, xd, dxd, ddxd_f(t), dddxd_f(t), fhat,
                               G[4], G[5], G[6], G[7], G[8], nom.R1, nom.R2)
        u = d.saturate(u, limit)
        dplant = d.plant_derivatives(x_p, v, P_L, u, f_d, delta_f(t), p.m, p.A, p.B, p.beta_e,
                                     p.V_t, p.C_t, p.k_t, p.P_s, true.R1)
        if code == 0:
            dobs = d.cfo_derivatives(z1, z2, z3, z4, x_p, v, x3, u, G[0], G[1], G[2], G[3], nom.R1, nom.R2)
        elif code == 1:
            dobs = d.eso_derivatives(z1, z2, z3, z4, x_p, v, u, G[0], G[1], G[2], G[3], nom.R1, nom.R2)
        else:
            dobs = (0.0, 0.0, 0.0, 0.0)
        return [*dplant, *dobs, xd - x_p if code == 2 else 0.0]

    y0 = np.zeros(8)
    y0[2] = d.load_pressure_at_rest(fd_f(0.0), p.A)
    return rhs, y0


def reference_solution(scenario, controller: str, times, plant: PlantParameters = PlantParameters(), *,
                       method: str = "LSODA", rtol: float = 1e-10, atol=None, **kwargs):
    """Tight-tolerance scipy ``solve_ivp`` solution of :func:`reference_rhs` at ``times`` [s].

    ``atol`` defaults to per-state absolute tolerances well below the required
    accuracy (1e-15 m on ``x_p``). Returns the ``scipy`` solution object
    (``.y`` of shape (8, len(times))).
    """
    from scipy.integrate import solve_ivp
    rhs, y0 = reference_rhs(scenario, controller, plant, **kwargs)
    times = np.asarray(times, dtype=float)
    if atol is None:
        atol = np.array([1e-15, 1e-13, 1e-4, 1e-15, 1e-13, 1e-11, 1e-5, 1e-15])
    solution = solve_ivp(rhs, (float(times[0]), float(times[-1])), y0, method=method, t_eval=times,
                         rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(f"reference solver failed: {solution.message}")
    return solution
