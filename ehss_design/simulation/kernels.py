"""Engine kernels generated from the controller registry: one compiled RK4 loop per controller.

For a registered :class:`~ehss_design.design.registry.Controller` this module
writes the Python source of a fixed-step loop that integrates the plant of
eqs (1)-(3) (:mod:`ehss_design.model.plant`) together with the controller's
states, with the controller's own ``output`` and ``rates`` functions called at
every Runge-Kutta stage. The state is one tuple ``(x_p, v, P_L, z...)`` passed
through a few small generated functions (one RK stage, ``x + c k``, the RK4
combination), so numba types a handful of statements per kernel (its cost is
per statement) and LLVM inlines them back into one loop that keeps the whole
closed loop in registers. The
source goes to a cache directory under a name that includes a hash of the
template and of every function it calls, and of the modules the controller's
functions live in, and is compiled with numba's on-disk cache: a second
process loads the machine code instead of compiling, and a changed definition
never reuses a stale kernel. (numba's cached code imports the modules of the
functions it was compiled from by name, so the same plugin file imported under
another module name -- ``import my_controller`` in a script, or through a
design file's ``[design] plugins`` -- gets a kernel of its own.)

Every option is a runtime argument -- recording, metrics, noise, valve limit,
sampled-data control -- so one compilation per controller serves every run
(single runs and batches, which call the same kernel from threads: it releases
the GIL). A *minimal* kernel of the same closed loop (no recording, metrics or
options) is generated on request for the benchmark's ``engine_vs_minimal``.

Kernel arguments
----------------
``S``   signals at every RK stage time ``j h/2`` (rows of :data:`~ehss_design.model.scenarios.SIGNALS`);
``P``   plant: ``m, A, B, beta_e, V_t, C_t, k_t, P_s, R1 (true), position limit, stroke/2``;
``G``   the controller's gains in :attr:`~ehss_design.design.registry.Controller.gain_names` order;
``M``   the nominal model ``R1, R2``;
``Ad, Bd``  the discrete controller ``xi+ = Ad xi + Bd[:, :8] [x1, x2, x3, x_d, dx_d, ddx_d, dddx_d, u]`` of
its stored state ``xi`` (sampled mode 1), and in ``Bd[:, 8:15]`` the correction ``K`` of the
state at the sample, ``z = xi + K [x1, ..., dddx_d]`` (:mod:`ehss_design.design.discrete`);
``W``   per state: the sign of ``du/dz`` for integrator states (anti-windup), else 0;
``opts`` ``u_max`` (0: none), the three noise standard deviations, the sampled mode (0 continuous,
1 linear discrete, 2 forward Euler), 1 if the controller estimates ``f_u``;
``hold`` steps per controller sample (0: continuous controller).

``P``, ``G``, ``M``, ``W`` and ``opts`` are tuples of floats (values the loop keeps in registers, and
no element-by-element copy for numba to type); ``S``, ``Ad``, ``Bd`` and the outputs are arrays.
"""

import contextlib
import hashlib
import importlib.util
import math
import os
import sys
import threading
import types
from pathlib import Path

import numba
import numpy as np

from ehss_design.design import registry
from ehss_design.model import plant as plant_equations
from ehss_design.simulation import numba_cache
from ehss_design.workers import HelperQueue

numba_cache.install()   # a corrupt cache entry is recompiled, a full disk keeps the kernel in memory

__all__ = ["kernel", "compile_kernel", "compile_shared", "precompile", "compiling", "is_cached", "forget", "cache_directory", "OUTPUT_COLUMNS", "N_ACC", "ACCUMULATORS", "JIT_OPTIONS", "TEMPLATE_VERSION"]

#: Columns of the recorded outputs.
OUTPUT_COLUMNS = ("t", "x1", "x2", "x3", "P_L", "u", "u_raw", "f_hat", "f_u")

#: In-loop accumulators, in the order of the kernel's ``acc`` array.
ACCUMULATORS = ("n", "sum_abs", "mean_abs", "m2_abs", "sum_sq", "sum_itae48", "itae", "max_abs", "est_sq",
                "est_max", "u_sq", "u_max", "p_first", "p_count", "p_max", "sat_first", "sat_count", "status",
                "fail_t", "prev_te", "est_n", "steps", "x_first", "x_count", "x_max")
N_ACC = len(ACCUMULATORS)
#: Entries of the plant vector ``P`` (see the module docstring).
N_PLANT = 11

#: numba options of every generated kernel: numpy error model (no zero-division checks), the
#: fast-math flags that keep IEEE infinities and NaNs (so the divergence checks stay valid):
#: FMA contraction, reciprocal, reassociation, no signed zeros, approximate functions; and no
#: C-callable wrapper (nothing takes a kernel as a first-class function: less to compile).
JIT_OPTIONS = {"error_model": "numpy", "fastmath": {"contract", "arcp", "nsz", "reassoc", "afn"},
               "no_cfunc_wrapper": True}
#: ... and of the functions only kernels call (no wrapper for calls from Python either).
_INNER = dict(JIT_OPTIONS, no_cpython_wrapper=True)

#: Bumped whenever the template changes meaning (part of every kernel's hash).
TEMPLATE_VERSION = "13"

_LOCK = threading.RLock()
_MODULES: dict = {}


def cache_directory() -> Path:
    """Where generated kernels and numba's cache go.

    ``$EHSS_DESIGN_CACHE`` if set, else ``$XDG_CACHE_HOME/ehss-design`` or
    ``~/.cache/ehss-design``, with a ``kernels`` subdirectory.
    """
    root = os.environ.get("EHSS_DESIGN_CACHE")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "ehss-design")
    return Path(root) / "kernels"


# ----------------------------------------------------------------------------- random numbers

@numba.njit(cache=True, **JIT_OPTIONS)
def splitmix(x):
    """SplitMix64 step (a counter-based generator's mixing function)."""
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@numba.njit(cache=True, **JIT_OPTIONS)
def normal(seed, run, index, channel):
    """Standard normal number, a pure function of (seed, run, index, channel) (Box-Muller)."""
    key = splitmix(splitmix(splitmix(np.uint64(seed)) ^ np.uint64(run)) ^ np.uint64(4 * index + channel))
    u1 = (float(key >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16
    u2 = (float(splitmix(key) >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@numba.njit(cache=True, **JIT_OPTIONS)
def sensor_noise(seed, run, index, sd1, sd2, sd3):
    """The three sensors' noise at sample ``index``: ``sd_i`` times :func:`normal` of channels 0, 1, 2.

    One function (not three calls with literal channels), so it is compiled once.
    """
    return (sd1 * normal(seed, run, index, 0), sd2 * normal(seed, run, index, 1),
            sd3 * normal(seed, run, index, 2))


# ----------------------------------------------------------------------------- jitted copies

#: Jitted copies by original function, shared by every kernel of the process (a helper such as
#: the BSMC law or the plant is compiled once for all controllers that call it).
_COPIES: dict = {}


def _jitted(fn, done=None):
    """An ``njit`` copy of ``fn`` whose Python-function globals are ``njit`` copies too (recursively)."""
    done = _COPIES if done is None else done
    if fn in done:
        return done[fn]
    namespace = dict(fn.__globals__)
    copy = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__module__ = fn.__module__
    copy.__qualname__ = fn.__qualname__
    # the plant's functions call nothing outside their module, so numba's on-disk cache (invalidated
    # when that file changes) is safe for them; a controller's may call other modules' functions
    jitted = numba.njit(cache=fn.__module__ == plant_equations.__name__, **_INNER)(copy)
    done[fn] = jitted
    for name in fn.__code__.co_names:
        value = namespace.get(name)
        if isinstance(value, types.FunctionType):
            namespace[name] = _jitted(value, done)
        elif isinstance(value, types.ModuleType) and not value.__name__.startswith(("math", "numpy", "numba")):
            shim = types.ModuleType(value.__name__)
            for key, attr in vars(value).items():
                setattr(shim, key, _jitted(attr, done) if isinstance(attr, types.FunctionType)
                        and attr.__module__ == value.__name__ else attr)
            namespace[name] = shim
    return jitted


# ----------------------------------------------------------------------------- shared loop parts

(I_N, I_SUM_ABS, I_MEAN_ABS, I_M2_ABS, I_SUM_SQ, I_ITAE48, I_ITAE, I_MAX_ABS, I_EST_SQ, I_EST_MAX, I_U_SQ,
 I_U_MAX, I_P_FIRST, I_P_COUNT, I_P_MAX, I_SAT_FIRST, I_SAT_COUNT, I_STATUS, I_FAIL_T, I_PREV_TE, I_EST_N,
 I_STEPS, I_X_FIRST, I_X_COUNT, I_X_MAX) = range(N_ACC)


@numba.njit(cache=True, **_INNER)
def start(acc):
    """Reset the accumulators (first-event times to -1)."""
    acc[:] = 0.0
    acc[I_P_FIRST] = -1.0
    acc[I_SAT_FIRST] = -1.0
    acc[I_FAIL_T] = -1.0
    acc[I_X_FIRST] = -1.0


@numba.njit(cache=True, **_INNER)
def record(acc, out, store, i, t, ts, xp, v, pl, x3, jerk, u, u_raw, fhat, S, j, M, estimates):
    """Metrics and stored outputs of output sample ``i`` at signal column ``j`` (shared by every kernel).

    ``x3`` is the true acceleration and ``jerk`` its rate (eq 1 differentiated), from the RK stage.
    """
    # the true lumped disturbance, eqs (6)-(7): jerk - R1n x2 - R2n u
    fu = jerk - M[0] * v - M[1] * u
    e = xp - S[0, j]
    ae = abs(e)
    te = t * ae
    if i >= 1:
        acc[I_N] += 1.0
        acc[I_SUM_ABS] += ae
        delta = ae - acc[I_MEAN_ABS]
        acc[I_MEAN_ABS] += delta / acc[I_N]
        acc[I_M2_ABS] += delta * (ae - acc[I_MEAN_ABS])
        acc[I_SUM_SQ] += e * e
        acc[I_ITAE48] += te
        acc[I_ITAE] += 0.5 * ts * (te + acc[I_PREV_TE])
        if ae > acc[I_MAX_ABS]:
            acc[I_MAX_ABS] = ae
        if estimates:
            de = fu - fhat
            acc[I_EST_SQ] += de * de
            acc[I_EST_N] += 1.0
            if abs(de) > acc[I_EST_MAX]:
                acc[I_EST_MAX] = abs(de)
        acc[I_U_SQ] += u * u
    if abs(u) > acc[I_U_MAX]:
        acc[I_U_MAX] = abs(u)
    acc[I_PREV_TE] = te
    if store:
        out[i, 0] = t
        out[i, 1] = xp
        out[i, 2] = v
        out[i, 3] = x3
        out[i, 4] = pl
        out[i, 5] = u
        out[i, 6] = u_raw
        out[i, 7] = fhat
        out[i, 8] = fu


#: The per-step event record carried by a kernel in registers, not in ``acc``: first saturation time,
#: saturated steps, first time at |P_L| >= P_s, steps there, max |P_L|/P_s, first time beyond half the
#: stroke, steps there, max |x_p|/(stroke/2); :func:`settle` writes it to ``acc``.
EVENTS_AT_START = (-1.0, 0.0, -1.0, 0.0, 0.0, -1.0, 0.0, 0.0)


@numba.njit(cache=True, **_INNER)
def check(n, h, t, finite, xp, v, pl, u, u_raw, P, events):
    """Saturation, divergence and validity after step ``n``: ``(stop, events)``."""
    sat_first, sat_count, p_first, p_count, p_max, x_first, x_count, x_max = events
    if u != u_raw:
        if sat_first < 0.0:
            sat_first = t
        sat_count += 1.0
    ratio = abs(pl) / P[7]
    if not finite or abs(xp) > P[9] or abs(v) > 100.0 or ratio > 100.0:
        return True, (sat_first, sat_count, p_first, p_count, p_max, x_first, x_count, x_max)
    t_next = (n + 1) * h
    if ratio >= 1.0:
        if p_first < 0.0:
            p_first = t_next
        p_count += 1.0
    p_max = max(p_max, ratio)
    travel = abs(xp) / P[10]
    if travel > 1.0:
        if x_first < 0.0:
            x_first = t_next
        x_count += 1.0
    x_max = max(x_max, travel)
    return False, (sat_first, sat_count, p_first, p_count, p_max, x_first, x_count, x_max)


@numba.njit(cache=True, **_INNER)
def settle(acc, events, steps, h, failed):
    """Write the event record and the step count (and, when ``failed``, the failure time) to ``acc``."""
    (acc[I_SAT_FIRST], acc[I_SAT_COUNT], acc[I_P_FIRST], acc[I_P_COUNT], acc[I_P_MAX], acc[I_X_FIRST],
     acc[I_X_COUNT], acc[I_X_MAX]) = events
    acc[I_STEPS] = steps
    if failed:
        acc[I_STATUS] = 1.0
        acc[I_FAIL_T] = steps * h


def _shared_signatures():
    """The argument types with which every kernel calls the shared functions (see :func:`compile_shared`)."""
    f, i, b = numba.float64, numba.int64, numba.boolean
    acc = numba.typeof(np.zeros(N_ACC))
    S = _dummy_signals()
    P, events = numba.typeof((1.0,) * N_PLANT), numba.typeof(EVENTS_AT_START)
    return ((start, (acc,)),
            (record, (acc, numba.typeof(np.zeros((1, len(OUTPUT_COLUMNS)))), b, i) + (f,) * 10
             + (numba.typeof(S), i, numba.typeof((1.0, 1.0)), b)),
            (check, (i, f, f, b) + (f,) * 5 + (P, events)),
            (settle, (acc, events, i, f, b)))


def compile_shared() -> None:
    """Compile (or load from numba's cache) the functions every kernel calls, for the kernels' argument types.

    They depend on nothing outside this module, so they are cached on disk
    like the kernels; compiled here first (as :func:`compiling` does at
    entry, before its helper has imported the toolkit), a kernel compiled
    afterwards in any process loads them instead of compiling its own copy.
    Called per call site they would be typed again in every kernel;
    compiled once, LLVM still inlines them (``check`` runs every step, and
    its event record stays in registers).
    """
    for dispatcher, signature in _shared_signatures():
        dispatcher.compile(signature)


# ----------------------------------------------------------------------------- source generation

def _tuple(items):
    items = list(items)
    if not items:
        return "()"
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def _indent(lines, n):
    return "\n".join(" " * n + line if line else "" for line in lines)


def _options_source(options) -> str:
    """``dict(...)`` source of numba options, written the same in every process (a sorted fastmath set)."""
    items = [f"{k}=set({sorted(v)!r})" if isinstance(v, (set, frozenset)) else f"{k}={v!r}"
             for k, v in sorted(options.items())]
    return "dict(" + ", ".join(items) + ")"


_HEADER = '''"""Engine kernel of controller {name!r}, generated by ehss_design.simulation.kernels.

Template version {version}; source digest {digest}. Do not edit: regenerated when anything changes.
"""
import collections
import math

import numba
import numpy as np

Gains = collections.namedtuple("Gains", {gains!r})
JIT = {jit}
INNER = dict(JIT, no_cpython_wrapper=True)
STAGE = dict(INNER, forceinline=True)
'''


def _frozen(parts_of, nz, integrators, condition):
    """``(a0, a1, ...)`` with integrator entries replaced by ``frozen`` under ``condition``."""
    parts = []
    for i in range(nz):
        value, frozen = parts_of(i)
        parts.append(f"{frozen} if ({condition.format(i=i)}) else {value}" if i in integrators else value)
    return _tuple(parts)


def _function(decorator, signature, lines) -> str:
    return f"\n\n@numba.njit(**{decorator})\ndef {signature}:\n{_indent(lines, 4)}\n"


def _arithmetic(n) -> str:
    """``axpy_n`` (``x + c k``), ``rk4_n`` (the RK4 combination) and ``finite_n`` of ``n``-tuples."""
    axpy = _tuple(f"x[{i}] + c * k[{i}]" for i in range(n))
    combined = _tuple(f"x[{i}] + h / 6.0 * (k1[{i}] + 2.0 * k2[{i}] + 2.0 * k3[{i}] + k4[{i}])" for i in range(n))
    finite = " and ".join(f"math.isfinite(x[{i}])" for i in range(n))
    return (_function("INNER", f"axpy_{n}(x, c, k)", [f"return {axpy}"])
            + _function("INNER", f"rk4_{n}(x, h, k1, k2, k3, k4)", [f"return {combined}"])
            + _function("INNER", f"finite_{n}(x)", [f"return {finite}"]))


def _helpers(nz, integrators) -> str:
    """The per-kernel functions the loops call, on state tuples ``x = (x_p, v, P_L, z...)``.

    ``stage`` is one RK stage of the whole loop at signal column ``jj`` (the
    rates of ``x`` and the command), ``plant_stage`` the same for the plant
    alone under a held command (``q = (x_p, v, P_L)``), ``axpy_n``, ``rk4_n``
    and ``finite_n`` the arithmetic on ``n``-tuples (:func:`_tuple_functions`), and
    ``discrete_update`` the sampled controller's update. Writing the loop from
    these few calls (not unrolled over the states) keeps numba's typing, which
    costs per statement, to a fraction of a second per kernel; LLVM inlines
    them back into one loop. (A separate function for the whole RK4 step would
    compile no faster and is not inlined: a call per step costs 20% more.)
    """
    n = 3 + nz
    stage = [
        "xp = x[0]",
        "v = x[1]",
        "pl = x[2]",
        "z = " + _tuple(f"x[{3 + i}]" for i in range(nz)),
        "fd = S[5, jj]",
        "r = Reference(S[0, jj], S[1, jj], S[2, jj], S[3, jj])",
        "x3 = plant_acceleration(v, pl, fd, *P[:3])",
        "y = Measurement(xp + n1, v + n2, x3 + n3)",
        "u_raw, fh = output(z, y, r, g, m)",
        "u = saturate(u_raw, u_max)",
        "kz = rates(z, y, r, u, g, m)",
    ]
    if integrators:
        stage.append("kz = " + _frozen(lambda i: (f"kz[{i}]", "0.0"), nz, integrators,
                                       "u != u_raw and W[{i}] * (u_raw - u) * kz[{i}] > 0.0"))
    stage += ["kxp, kv, kpl = plant_derivatives(xp, v, pl, u, fd, S[7, jj], *P[:9])",
              # the jerk (eq 1 differentiated) for record(); unused at stages 2-4, where LLVM drops it
              "jerk = plant_acceleration(kv, kpl, S[6, jj], *P[:3])",
              "return " + _tuple(["kxp", "kv", "kpl"] + [f"kz[{i}]" for i in range(nz)]) + ", u_raw, u, fh, x3, jerk"]
    plant_stage = ["kq = plant_derivatives(q[0], q[1], q[2], u, S[5, jj], S[7, jj], *P[:9])",
                   "x3 = plant_acceleration(q[1], q[2], S[5, jj], *P[:3])",
                   "return kq, x3, plant_acceleration(kq[1], kq[2], S[6, jj], *P[:3])"]
    return (_function("STAGE", "stage(x, S, jj, P, g, m, n1, n2, n3, u_max, W)", stage)
            + _function("STAGE", "plant_stage(q, u, S, jj, P)", plant_stage)
            + discrete_helpers(nz, integrators))


def discrete_helpers(nz, integrators) -> str:
    """The sampled controller's functions on its state tuple ``z`` (shared with the actuator kernels).

    ``discrete_update`` advances ``z`` by one sample (the discrete matrices ``Ad, Bd`` of
    :mod:`ehss_design.design.discrete` for a linear controller, else a forward-Euler
    step of its rates), ``discrete_corrected`` and ``discrete_start`` map between the
    stored state and the corrected one of the predictor-corrector methods.
    """
    rows = [" + ".join([f"Ad[{i}, {j}] * z[{j}]" for j in range(nz)] + [f"Bd[{i}, {k}] * w[{k}]" for k in range(8)])
            for i in range(nz)]
    update = ["w = (y.x1, y.x2, y.x3, r[0], r[1], r[2], r[3], u)", "if mode == 1:",
              f"    zn = {_tuple(rows)}", "else:", "    dz = rates(z, y, r, u, g, m)",
              f"    zn = {_tuple(f'z[{i}] + period * dz[{i}]' for i in range(nz))}"]
    if integrators:
        update.append("zn = " + _frozen(lambda i: (f"zn[{i}]", f"z[{i}]"), nz, integrators,
                                        "u != u_raw and W[{i}] * (u_raw - u) * (zn[{i}] - z[{i}]) > 0.0"))
    update.append("return zn")
    # the predictor-corrector methods' correction z = xi + K v (K in Bd's columns 8..14; zero for zoh and euler)
    names = ("y.x1", "y.x2", "y.x3", "r[0]", "r[1]", "r[2]", "r[3]")
    correct = ["return " + _tuple(" + ".join([f"z[{i}]"] + [f"Bd[{i}, {8 + k}] * {v}" for k, v in enumerate(names)])
                                  for i in range(nz))]
    start = ["return " + _tuple(" - ".join([f"z[{i}]"] + [f"Bd[{i}, {8 + k}] * {v}" for k, v in enumerate(names)])
                                for i in range(nz))]
    return (_function("INNER", "discrete_corrected(z, y, r, Bd)", correct)
            + _function("INNER", "discrete_start(z, y, r, Bd)", start)
            + _function("INNER", "discrete_update(z, y, r, u, u_raw, g, m, Ad, Bd, W, period, mode)", update))


def _step(state, n, call, pad="    "):
    """The rest of an RK4 step of ``state`` (an ``n``-tuple) from ``k1``: three stages and the combination.

    ``call`` is the stage call with ``{at}`` for the state it is evaluated at and ``{jj}`` for the
    signal column; it returns the rates first.
    """
    stages = [f"k{k} = " + call.format(at=f"axpy_{n}({state}, {c}, k{k - 1})", jj=jj) + "[0]"
              for k, c, jj in ((2, "0.5 * h", "j + 1"), (3, "0.5 * h", "j + 1"), (4, "h", "j + 2"))]
    return [pad + line for line in stages + [f"{state} = rk4_{n}({state}, h, k1, k2, k3, k4)"]]


def _loop_step(n, noise):
    """:func:`_step` of the whole closed loop ``x``."""
    return _step("x", n, f"stage({{at}}, S, {{jj}}, P, g, m, {noise}, u_max, W)")


def _source(controller, digest, *, minimal: bool) -> str:
    nz = len(controller.states)
    n = 3 + nz
    integrators = [controller.states.index(s) for s in controller.integrators]
    header = _HEADER.format(name=controller.name, version=TEMPLATE_VERSION, digest=digest,
                            gains=list(controller.gain_names), jit=_options_source(JIT_OPTIONS))
    init = ["g = Gains(*G)",
            "m = NominalModel(*M)",
            "pl0 = load_pressure_at_rest(S[5, 0], P[1])"]
    if controller.initial_state is not None:
        init += ["y0 = Measurement(0.0, 0.0, plant_acceleration(0.0, pl0, S[5, 0], *P[:3]))",
                 "r0 = Reference(S[0, 0], S[1, 0], S[2, 0], S[3, 0])", "z = initial_state(y0, r0, g, m)",
                 "z = " + _tuple(f"float(z[{i}])" for i in range(nz))]
    else:
        init += ["z = " + _tuple("0.0" for _ in range(nz))]
    init.append("x = " + _tuple(["0.0", "0.0", "pl0"] + [f"z[{i}]" for i in range(nz)]))
    helpers = _helpers(nz, integrators)
    if minimal:
        body = (["u_max = 0.0", "for n in range(n_steps):", "    j = 2 * n",
                "    k1 = stage(x, S, j, P, g, m, 0.0, 0.0, 0.0, u_max, W)[0]"]
                + _loop_step(n, "0.0, 0.0, 0.0") + ["return x[0]"])
        return header + helpers + _function(
            "dict(JIT, cache=True, nogil=True)", "minimal(S, h, n_steps, P, G, M)",
            ["W = " + _tuple("0.0" for _ in range(max(nz, 1)))] + init + body)
    record = lambda x: ["    if n == next_out:",  # noqa: E731
                        f"        record(acc, out, store, n // out_every, t, ts, {x}[0], {x}[1], {x}[2], x3, jerk, u, "
                        "u_raw, fhat, S, j, M, estimates)",
                        "        next_out += out_every",
                        "    if n == n_steps:", "        break"]
    finish = lambda x: [f"    stop, events = check(n, h, t, finite, {x}[0], {x}[1], {x}[2], u, u_raw, P, events)",  # noqa: E731
                        "    if stop:",
                        "        settle(acc, events, n + 1, h, stop)",
                        "        return 1"]

    def continuous(noisy):
        # two kernels, not one with both branches: the exact one (the default) has no noise code at all,
        # so its additions of zero fold away and it compiles in half the time; the noisy one compiles on use
        noise = "n1, n2, n3" if noisy else "0.0, 0.0, 0.0"
        draws = ["    n1, n2, n3 = sensor_noise(seed, run_index, n, sd1, sd2, sd3)"] if noisy else []
        return (["for n in range(n_steps + 1):", "    j = 2 * n", "    t = n * h"] + draws
                + [f"    k1, u_raw, u, fhat, x3, jerk = stage(x, S, j, P, g, m, {noise}, u_max, W)"] + record("x")
                + _loop_step(n, noise) + [f"    finite = finite_{n}(x)"]
                + finish("x"))
    sampled = (["q = (x[0], x[1], x[2])",
                "for n in range(n_steps + 1):", "    j = 2 * n", "    t = n * h", "    if n % hold == 0:",
                "        if noisy:",
                "            n1, n2, n3 = sensor_noise(seed, run_index, n // hold, sd1, sd2, sd3)",
                "        ys = Measurement(q[0] + n1, q[1] + n2, plant_acceleration(q[1], q[2], S[5, j], *P[:3]) + n3)",
                "        rs = Reference(S[0, j], S[1, j], S[2, j], S[3, j])",
                "        urh, fh = output(discrete_corrected(z, ys, rs, Bd), ys, rs, g, m)",
                "        uh = saturate(urh, u_max)",
                "        z = discrete_update(z, ys, rs, uh, urh, g, m, Ad, Bd, W, period, mode)"]
               + delay_line() + [
                "    u_raw = ura", "    u = ua", "    fhat = fh", "    k1, x3, jerk = plant_stage(q, ua, S, j, P)"] + record("q")
               + _step("q", 3, "plant_stage({at}, ua, S, {jj}, P)") + [
                  "    finite = " + " and ".join(["finite_3(q)"] + [f"math.isfinite(z[{i}])" for i in range(nz)])]
               + finish("q"))
    state_init = init + [
        "u_max = opts[0]", "sd1 = opts[1]", "sd2 = opts[2]", "sd3 = opts[3]", "estimates = opts[5] > 0.0",
        "ts = out_every * h", "u_raw = 0.0", "u = 0.0", "fhat = 0.0",
        "start(acc)", "next_out = 0", f"events = {EVENTS_AT_START!r}",
    ]
    sampled_init = ["mode = int(opts[4])", "noisy = sd1 > 0.0 or sd2 > 0.0 or sd3 > 0.0", "period = hold * h",
                    # the stored state xi_0 = z_0 - K v_0, so that the first corrected state is z_0
                    "z = discrete_start(z, Measurement(0.0, 0.0, plant_acceleration(0.0, pl0, S[5, 0], *P[:3])), "
                    "Reference(S[0, 0], S[1, 0], S[2, 0], S[3, 0]), Bd)",
                    "n1 = 0.0", "n2 = 0.0", "n3 = 0.0", "urh = 0.0", "uh = 0.0", "fh = 0.0", "ua = 0.0",
                    "ura = 0.0", "delay = int(opts[6])"] + [
        f"{v}{i} = 0.0" for i in range(1, MAX_DELAY + 1) for v in ("w", "r")]
    tail = ["settle(acc, events, n_steps, h, n_steps < 0)", "return 0"]
    signature = "S, h, n_steps, out_every, hold, P, G, M, Ad, Bd, W, opts, seed, run_index, store, out, acc"
    kernel = "dict(JIT, cache=True, nogil=True)"
    doc = '"""The closed loop with the {}."""'
    return (header + helpers
            + _function(kernel, f"run({signature})",
                        [doc.format("continuous controller and exact measurements (``hold`` is ignored)")]
                        + state_init + continuous(False) + tail)
            + _function(kernel, f"run_noisy({signature})",
                        [doc.format("continuous controller and noisy measurements (``hold`` is ignored)")]
                        + state_init + continuous(True) + tail)
            + _function(kernel, f"run_sampled({signature})",
                        [doc.format("sampled controller, a new command every ``hold`` steps")]
                        + state_init + sampled_init + sampled + tail))


#: The longest computation delay the sampled kernel holds commands for [samples].
MAX_DELAY = 10
#: Entries of the kernels' ``opts``: u_max, the three noise sds, the discrete mode, estimates, the delay.
N_OPTS = 7


def delay_line() -> list:
    """Kernel lines of the computation delay: the valve gets the command computed ``delay`` samples ago.

    ``w1 .. w{MAX_DELAY}`` hold the last commands (``w1`` the newest) and ``r1 ..`` their unsaturated
    values (the saturation record compares the two); before the first command reaches it the valve
    is centred (0 V).
    """
    lines = ["        if delay == 0:", "            ua = uh", "            ura = urh"]
    for i in range(1, MAX_DELAY + 1):
        lines += [f"        elif delay == {i}:", f"            ua = w{i}", f"            ura = r{i}"]
    for i in range(MAX_DELAY, 1, -1):
        lines += [f"        w{i} = w{i - 1}", f"        r{i} = r{i - 1}"]
    return lines + ["        w1 = uh", "        r1 = urh"]


def _digest(controller, minimal) -> str:
    h = hashlib.sha256()
    h.update(TEMPLATE_VERSION.encode())
    h.update(numba.__version__.encode())
    h.update(registry.source_digest(controller).encode())
    h.update(repr([(f.__module__, f.__qualname__) for f in (controller.output, controller.rates,
                                                            controller.initial_state) if f is not None]).encode())
    h.update(Path(plant_equations.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(b"minimal" if minimal else b"full")
    return h.hexdigest()[:20]


def _importable(fn) -> bool:
    module = sys.modules.get(getattr(fn, "__module__", None) or "")
    return module is not None and module.__name__ != "__main__" and getattr(module, fn.__name__, None) is fn


def _module(controller, minimal: bool):
    """The generated module of ``controller`` (written to the cache directory when cacheable)."""
    key = (controller.name, id(controller), minimal)
    found = _MODULES.get(key)
    if found is not None:
        return found
    digest = _digest(controller, minimal)
    source = _source(controller, digest, minimal=minimal)
    module_name = f"ehss_design_kernel_{controller.name}_{'min_' if minimal else ''}{digest}"
    path = _kernel_path(controller, minimal, digest) if _cacheable(controller) else None
    module = _load(module_name, source, path, lambda namespace: _inject(namespace, controller))
    _MODULES[key] = module
    return module


def _load(module_name, source, path, inject):
    """Import generated ``source`` as ``module_name`` from ``path`` (numba caches it), or in memory if None.

    ``inject(namespace)`` fills the module's globals before it runs. A path
    that cannot be written (a read-only home) falls back to memory.
    """
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if not path.exists() or path.read_text() != source:
                tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                tmp.write_text(source)
                os.replace(tmp, path)
        except OSError:
            path = None
    if path is None:
        module = types.ModuleType(module_name)
        sys.modules[module_name] = module
        inject(module.__dict__)
        exec(compile(source.replace("cache=True", "cache=False"), f"<{module_name}>", "exec"), module.__dict__)
    else:
        spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        inject(module.__dict__)
        spec.loader.exec_module(module)
    return module


def _tuple_functions(n) -> dict:
    """``axpy_n``, ``rk4_n`` and ``finite_n`` (see :func:`_arithmetic`), one module per ``n`` for every kernel.

    They call nothing, so numba caches them on disk under a name made of their
    source's hash: a kernel with as many states as an earlier one, in any
    process, reuses them.
    """
    found = _MODULES.get(("tuples", n))
    if found is None:
        body = _arithmetic(n)
        digest = hashlib.sha256((TEMPLATE_VERSION + numba.__version__ + body).encode()).hexdigest()[:20]
        source = (f'"""State-tuple arithmetic of length {n} for the engine kernels, generated by '
                  f'ehss_design.simulation.kernels."""\nimport math\n\nimport numba\n\n'
                  f'INNER = {_options_source(dict(_INNER, cache=True))}\n' + body)
        name = f"ehss_design_tuples_{n}_{digest}"
        found = _MODULES[("tuples", n)] = _load(name, source, cache_directory() / f"{name}.py", lambda ns: None)
    return {f"{stem}_{n}": getattr(found, f"{stem}_{n}") for stem in ("axpy", "rk4", "finite")}


def _cacheable(controller) -> bool:
    return all(_importable(f) for f in (controller.output, controller.rates, controller.initial_state)
               if f is not None)


def _kernel_path(controller, minimal, digest=None) -> Path:
    digest = digest or _digest(controller, minimal)
    return cache_directory() / f"ehss_design_kernel_{controller.name}_{'min_' if minimal else ''}{digest}.py"


def _variant(sampled: bool, noisy: bool) -> str:
    return "run_sampled" if sampled else ("run_noisy" if noisy else "run")


def kernel(controller, *, sampled: bool = False, noisy: bool = False, minimal: bool = False):
    """The compiled kernel of ``controller`` (a name or a Controller), generating it if needed.

    Returns the numba dispatcher ``run`` (continuous controller, exact
    measurements), ``run_noisy`` (continuous, noisy measurements),
    ``run_sampled`` (sampled-data controller, with or without noise) or
    ``minimal`` (the benchmark's bare loop); each is compiled on its first call. The numba cache is used when every function the
    controller calls can be imported by name (the built-in controllers, and a
    user's controller defined in a module); a controller defined in ``__main__``
    or a notebook is compiled in each process.
    """
    controller = registry.get(controller)
    with _LOCK:
        module = _module(controller, minimal)
        return module.minimal if minimal else getattr(module, _variant(sampled, noisy))


def is_cached(controller, *, sampled: bool = False, noisy: bool = False) -> bool:
    """True when the compiled kernel is in numba's on-disk cache (a new process loads it in milliseconds)."""
    controller = registry.get(controller)
    if not _cacheable(controller):
        return False
    dispatcher = kernel(controller, sampled=sampled, noisy=noisy)   # generates and imports; compiles nothing
    cache = getattr(dispatcher, "_cache", None)       # numba's own locator (honours NUMBA_CACHE_DIR)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return bool(index) and os.path.exists(index)


def _dummy_signals():
    """A read-only signal grid of the engine's type (it passes its grid read-only)."""
    S = np.zeros((8, 3))
    S.setflags(write=False)
    return S


def _dummy_arguments(controller):
    nz = max(len(controller.states), 1)
    return (_dummy_signals(), 1e-4, 1, 1, 1, (1.0,) * N_PLANT, (1.0,) * len(controller.gain_names), (1.0, 1.0),
            np.zeros((nz, nz)), np.zeros((nz, 15)), (0.0,) * nz, (0.0,) * N_OPTS, 0, 0, False, np.zeros((1, 9)),
            np.zeros(N_ACC))


def compile_kernel(controller, *, sampled: bool = False, noisy: bool = False) -> None:
    """Compile (or load) the kernel of ``controller`` for the engine's argument types, without running a case."""
    controller = registry.get(controller)
    kernel(controller, sampled=sampled, noisy=noisy)(*_dummy_arguments(controller))


def precompile(controllers, *, sampled: bool = False, noisy: bool = False) -> float:
    """Compile the kernels of ``controllers`` that are not cached, two at a time; returns the seconds taken.

    See :func:`compiling`, which also runs other work while the helper compiles.
    """
    import time

    start_time = time.perf_counter()
    with compiling(controllers, sampled=sampled, noisy=noisy):
        pass
    return time.perf_counter() - start_time


@contextlib.contextmanager
def compiling(controllers, *, sampled: bool = False, noisy: bool = False):
    """Compile the kernels of ``controllers`` that are not cached, while the ``with`` body runs.

    Built-in controllers missing from the cache are queued, from entry, for one
    helper process (:class:`ehss_design.workers.HelperQueue`; it imports only
    the toolkit, never the caller's script), which compiles them one after the
    other while the body runs. While the helper imports, this process compiles
    the functions every kernel shares (:func:`compile_shared`), so neither
    compiles them twice. When the body is done, this process compiles
    user-defined controllers, then the queued kernels the helper has not
    started, beside it; the block ends when every kernel is loaded. A fresh
    install thus compiles what a report needs on both cores, partly while the
    report computes. If the body raises, the helper is stopped.
    """
    names = [registry.get(c).name for c in controllers]
    missing = [n for n in names if not is_cached(n, sampled=sampled, noisy=noisy)]
    builtin = [n for n in missing if registry.get(n).output.__module__.startswith("ehss_design.")]
    helper = None
    if builtin and (os.cpu_count() or 1) > 1:
        code = ("from ehss_design import workers; from ehss_design.simulation import kernels; "
                f"workers.serve_and_exit(lambda name: kernels._compile_named(name, {sampled}, {noisy}))")
        helper = HelperQueue(["-c", code])
        for name in builtin:
            helper.put(name, name.encode())
    try:
        if missing:
            compile_shared()   # while the helper imports: its kernels then load these from the cache
        yield
        for name in missing:
            if helper is None or name not in builtin:
                compile_kernel(name, sampled=sampled, noisy=noisy)
        if helper is not None:
            helper.finish(lambda name: compile_kernel(name, sampled=sampled, noisy=noisy))
    except BaseException:
        if helper is not None:
            helper.abort()
        raise
    for name in names:   # loaded from the cache the helper wrote (or compiled here if it failed)
        compile_kernel(name, sampled=sampled, noisy=noisy)


def _compile_named(name: bytes, sampled: bool, noisy: bool) -> dict:
    """The helper's side of :func:`compiling`."""
    compile_kernel(name.decode(), sampled=sampled, noisy=noisy)
    return {"name": name.decode()}


def _inject(namespace, controller) -> None:
    done = _COPIES
    n = 3 + len(controller.states)
    namespace.update({**_tuple_functions(n), **_tuple_functions(3),
        "output": _jitted(controller.output, done),
        "rates": _jitted(controller.rates, done),
        "plant_acceleration": _jitted(plant_equations.plant_acceleration, done),
        "plant_derivatives": _jitted(plant_equations.plant_derivatives, done),
        "load_pressure_at_rest": _jitted(plant_equations.load_pressure_at_rest, done),
        "saturate": _jitted(plant_equations.saturate, done),
        "Measurement": registry.Measurement,
        # a controller still reading r.xd (0.2's names) gets a reference with those field names
        "Reference": registry.LegacyReference if registry.reads_old_reference_names(controller) else registry.Reference,
        "NominalModel": registry.NominalModel,
        "sensor_noise": sensor_noise,
        "record": record,
        "check": check,
        "settle": settle,
        "start": start,
    })
    if controller.initial_state is not None:
        namespace["initial_state"] = _jitted(controller.initial_state, done)


def forget() -> None:
    """Drop the kernels of this process (after a controller was redefined)."""
    with _LOCK:
        _MODULES.clear()
        _COPIES.clear()
