"""Sampled-data check: the designed controller in discrete time around the exactly sampled plant.

The controller is the one discrete controller of
:func:`ehss_design.design.discrete.discretize` (its ``Ad, Bd, C, D``; the same
the engine's sampled option and the exported code run): at each sample it
reads ``y_k = [x1, x2, x3]``, outputs ``u_k = C_u z_k + D_u y_k`` (held over the
period) and updates ``z_{k+1} = Ad z_k + Bd [y_k, r_k, u_k]``, its own command
fed back as an implementation does. The plant is linearised at the operating
point and discretised exactly for the held input (zero-order hold,
:func:`control.sample_system`). References are zero (deviations at rest).

For a period grid ``Ts`` and each method (``zoh``, ``tustin``, ``euler``) the
check gives the spectral radius of the sampled closed loop, the phase margin
of the sampled loop broken at the plant input, the longest stable period and
the longest period keeping the required phase margin (both refined by
bisection).

Over the operating envelope (:mod:`ehss_design.analysis.envelope`: the
scenarios' points, both valve directions, the corners of ``[uncertainty]``)
:func:`analyze_sampled` gives the largest stable period at rest, as the
worst case over the envelope, and over the envelope with the design's
computation delay (``[analysis] computation_delay``, whole samples, default
one: the command computed from ``y_k`` reaches the valve at sample ``k + 1``),
with the operating point where it is decided (:class:`EnvelopeSampled`).
"""

import dataclasses
import functools
import math
import warnings

import control
import numpy as np
import scipy.linalg

from ehss_design.analysis.linearize import controllable_part, linearize_scaled
from ehss_design.analysis.margins import sampled_phase_margin
from ehss_design.design import discrete, registry
from ehss_design.design.loops import design_plant_system
from ehss_design.errors import InputError
from ehss_design.numerics import stacked_expm
from ehss_design.results import Result, vector_fields
from ehss_design.threads import on_one_blas_thread

__all__ = ["PERIOD_RANGE", "PERIOD_POINTS", "METHODS", "DEFAULT_DELAY", "SampledLoop", "SamplingCheck",
           "sampling_check", "sampled_loop", "EnvelopeSampled", "EnvelopeLimit", "envelope_limit", "SampledEnvelope",
           "analyze_sampled"]

#: Sampling-period grid [s] and its number of (log-spaced) points.
PERIOD_RANGE = (1e-6, 1.0)
PERIOD_POINTS = 25
#: Discretisation methods checked (those of :mod:`ehss_design.design.discrete`).
METHODS = discrete.METHODS
#: Relative resolution of the bisections.
BISECTION_RTOL = 1e-3


def _balanced(sys):
    """The same continuous system in balanced state coordinates (eigenvalues and I/O unchanged).

    The plant matrices span many decades (``4 beta_e / V_t ~ 1e14``); balancing
    keeps the matrix exponential of :func:`control.sample_system` accurate.
    """
    if sys.nstates == 0:
        return sys
    with warnings.catch_warnings():   # scipy casts the scalings to int for its permutation too: above 2^63 that
        warnings.filterwarnings("ignore", "invalid value encountered in cast", RuntimeWarning)   # warns, harmlessly
        _, (scale, _) = scipy.linalg.matrix_balance(np.asarray(sys.A), permute=False, separate=True)
    T, Ti = np.diag(scale), np.diag(1.0 / scale)
    return control.ss(Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T, sys.D)


@functools.lru_cache(maxsize=1024)
def _sampled_plant(matrices: tuple, Ts: float) -> control.StateSpace:
    """The plant sampled by zero-order hold at ``Ts``, shared by every controller and method checked on it."""
    A, B, C, D = (np.frombuffer(data, dtype=float).reshape(shape) for data, shape in matrices)
    return control.sample_system(control.ss(A, B, C, D), Ts, method="zoh")


class SampledLoop:
    """The linear pieces of one sampled loop at an operating point, for any period.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous plant linearised at the point: input ``u``, outputs ``x1, x2, x3``.
    controller, gains, model
        The registered controller, its :class:`~ehss_design.design.registry.ControllerGains`
        and the :class:`~ehss_design.design.registry.NominalModel` it knows.
    method : {"zoh", "tustin", "euler"}
    """

    def __init__(self, plant, controller, gains, model, method: str = "zoh"):
        if np.any(np.asarray(plant.D) != 0):
            raise InputError("plant", "D != 0", "the sampled loop needs a plant without feedthrough from u")
        self.plant = _balanced(plant)
        self._plant_key = tuple((np.ascontiguousarray(m, dtype=float).tobytes(), np.shape(m))
                                for m in (self.plant.A, self.plant.B, self.plant.C, self.plant.D))
        self.controller = registry.get(controller)
        self.gains = gains
        self.model = registry.NominalModel(*model)
        self.method = method
        self._cache = {}

    def discrete_controller(self, Ts) -> discrete.DiscreteController:
        """:func:`ehss_design.design.discrete.discretize` of the controller at ``Ts`` (cached)."""
        return self._pieces(Ts)[1]

    def _pieces(self, Ts):
        Ts = float(Ts)
        if Ts not in self._cache:
            P = _sampled_plant(self._plant_key, Ts)
            dc = discrete.discretize_with_gains(self.controller, self.gains, self.model, Ts, self.method)
            if not dc.linear:
                raise InputError("controller", self.controller.name, "is not linear: no sampled-data check")
            self._cache[Ts] = (P, dc)
        return self._cache[Ts]

    def matrices(self, Ts):
        """``(Ap, Bp, Cp), (Ak, Bk, Ck, Dk)``: sampled plant, and the controller from ``y`` to ``u`` with its own ``u`` fed back."""
        P, dc = self._pieces(Ts)
        Ad, Bd, C, D = dc.Ad, dc.Bd, dc.C, dc.D
        Bdy, Bdu = Bd[:, :3], Bd[:, -1:]
        Cu, Duy = C[:1], D[:1, :3]
        Ak = Ad + Bdu @ Cu
        Bk = Bdy + Bdu @ Duy
        return (np.asarray(P.A), np.asarray(P.B), np.asarray(P.C)), (Ak, Bk, Cu, Duy)

    def closed(self, Ts) -> np.ndarray:
        """State matrix of the sampled closed loop ``[x_plant; z][k+1]``."""
        (Ap, Bp, Cp), (Ak, Bk, Ck, Dk) = self.matrices(Ts)
        top = np.hstack([Ap + Bp @ Dk @ Cp, Bp @ Ck])
        bottom = np.hstack([Bk @ Cp, Ak])
        return np.vstack([top, bottom])

    def loop(self, Ts) -> control.StateSpace:
        """``L_d = -K_d P_d`` broken at the plant input (``dt = Ts``)."""
        (Ap, Bp, Cp), (Ak, Bk, Ck, Dk) = self.matrices(Ts)
        n, m = Ap.shape[0], Ak.shape[0]
        A = np.block([[Ap, np.zeros((n, m))], [Bk @ Cp, Ak]])
        B = np.vstack([Bp, np.zeros((m, 1))])
        C = -np.hstack([Dk @ Cp, Ck])
        return control.ss(A, B, C, np.zeros((1, 1)), Ts)

    def radius(self, Ts) -> float:
        """Spectral radius of the sampled closed loop (< 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed(Ts)))))

    def phase_margin(self, Ts) -> float:
        """Phase margin [deg] of the sampled loop (nan when the sampled closed loop is unstable)."""
        if self.radius(Ts) >= 1.0:
            return math.nan
        return sampled_phase_margin(self.loop(Ts))


def sampled_loop(design, controller, op, method: str = "zoh") -> SampledLoop:
    """The :class:`SampledLoop` of ``controller`` of ``design`` at the operating point ``op``."""
    c = registry.get(controller)
    xp = [op.states[f"plant_{name}"] for name in design.actuator.loop_state_names]   # the sensors' states too
    psys = design_plant_system(design)
    ratio = 0.0 if design.actuator.is_paper else 1e-9   # an actuator's neutral pressure level (see closed_loop)
    lin = linearize_scaled(psys, xp, [op.control, op.load_force], min_frequency_ratio=ratio)
    outputs = list(psys.output_labels)
    rows = [outputs.index(n) for n in registry.MEASUREMENTS]
    plant = control.ss(lin.A, lin.B[:, :1], lin.C[rows], lin.D[rows][:, :1])
    if not design.actuator.is_paper:   # e.g. a two-chamber cylinder's pressure level, unreachable at rest
        plant = controllable_part(plant)
    return SampledLoop(plant, c, design.gains(c), design.nominal_model, method)


@dataclasses.dataclass(frozen=True)
class SamplingCheck(Result):
    """Closed-loop stability and phase margin with the controller sampled at ``Ts`` by one method.

    Attributes
    ----------
    method : {"euler", "foh", "tustin", "zoh"}
    periods : numpy.ndarray
        ``Ts`` grid [s] (it stops a few points past the first instability).
    spectral_radius : numpy.ndarray
        Largest ``|z|`` of the sampled closed loop per ``Ts`` (< 1: stable).
    phase_margin_deg : numpy.ndarray
        Phase margin of the sampled loop per ``Ts`` (nan where unstable or past
        the first period below the required margin).
    max_stable_period_s : float
        Longest ``Ts`` such that the loop is stable at every grid period up to it (bisection-refined).
    min_phase_margin_deg : float
        The required phase margin [deg].
    max_period_for_phase_margin_s : float or None
        Longest ``Ts`` keeping PM >= ``min_phase_margin_deg`` (None when the
        continuous loop or the shortest period does not meet it).
    limited_by_grid : bool
        Stable up to the longest grid period: ``max_stable_period_s`` is a lower bound.
    """

    method: str
    periods: np.ndarray
    spectral_radius: np.ndarray
    phase_margin_deg: np.ndarray
    max_stable_period_s: float
    min_phase_margin_deg: float
    max_period_for_phase_margin_s: object
    limited_by_grid: bool

    def __post_init__(self):
        vector_fields(self, "periods", "spectral_radius", "phase_margin_deg")


def log_bisect(ok, lo, hi, rtol=BISECTION_RTOL) -> tuple:
    """``(lo, hi)`` within ``rtol`` of each other around the largest value with ``ok``, given ``ok(lo)`` and
    not ``ok(hi)`` (bisection in the logarithm: periods and time constants span decades)."""
    while hi / lo > 1 + rtol:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


@on_one_blas_thread
def sampling_check(sampled: SampledLoop, min_phase_margin_deg: float = 30.0, continuous_pm=None
                   ) -> SamplingCheck:
    """Stability and phase margin of the sampled loop over the ``Ts`` grid, refined by bisection.

    The grid is scanned from the shortest period up; the longest stable ``Ts`` is
    bisected between the last stable and the first unstable grid period (a
    stable window beyond a first instability is not reported). The scan stops
    three points past the first instability.
    """
    periods = np.logspace(math.log10(PERIOD_RANGE[0]), math.log10(PERIOD_RANGE[1]), PERIOD_POINTS)
    radius, pms = [], []
    first_bad = first_low = None
    for i, Ts in enumerate(periods):
        r = sampled.radius(Ts)
        radius.append(r)
        pm = sampled.phase_margin(Ts) if r < 1.0 and first_low is None else math.nan
        pms.append(pm)
        if first_low is None and not (math.isfinite(pm) and pm >= min_phase_margin_deg):
            first_low = i
        if first_bad is None and r >= 1.0:
            first_bad = i
        if first_bad is not None and i >= first_bad + 3:
            break
    periods = periods[:len(radius)]

    def meets(Ts):
        pm = sampled.phase_margin(Ts)
        return math.isfinite(pm) and pm >= min_phase_margin_deg

    if first_bad is None:
        max_stable = float(periods[-1])
    elif first_bad == 0:
        max_stable = 0.0
    else:
        max_stable = log_bisect(lambda Ts: sampled.radius(Ts) < 1.0, periods[first_bad - 1], periods[first_bad])[0]
    if (continuous_pm is not None and not continuous_pm >= min_phase_margin_deg) or first_low == 0:
        max_pm = None
    elif first_low is None:
        max_pm = float(periods[-1])
    else:
        max_pm = log_bisect(meets, periods[first_low - 1], periods[first_low])[0]
    return SamplingCheck(
        method=sampled.method, periods=[float(p) for p in periods], spectral_radius=radius, phase_margin_deg=pms,
        max_stable_period_s=float(max_stable), min_phase_margin_deg=float(min_phase_margin_deg),
        max_period_for_phase_margin_s=max_pm, limited_by_grid=first_bad is None,
    )


# ----------------------------------------------------------------------------- over the operating envelope

#: Computation delay of the sampled controller by default [samples]: it reads ``y_k``, computes ``u_k``
#: and writes it when the computation ends, at the next sample (read-compute-write timing).
DEFAULT_DELAY = 1


class EnvelopeSampled:
    """The sampled loops of one controller at every point of an operating envelope, vectorised.

    At each point the plant linearised there (:class:`~ehss_design.analysis.envelope.EnvelopeLoops`)
    is sampled exactly for the held command (zero-order hold, the matrix
    exponential of ``[[A, B], [0, 0]] Ts`` in scaled states); the controller is
    the one discrete controller of :mod:`ehss_design.design.discrete` (its
    ``Ad, Bd`` by the same formulas). With a computation delay of ``d``
    samples the command computed from ``y_k`` reaches the valve at sample
    ``k + d``: ``d`` more states hold the commands on their way
    (``w_1[k+1] = u_k``, ``w_{i+1}[k+1] = w_i[k]``, the valve gets ``w_d``); the
    controller's state update keeps its own command ``u_k``, as the exported
    code does.
    """

    def __init__(self, loops, method: str = "zoh"):
        if method not in METHODS:
            raise InputError("method", method, f"must be one of {', '.join(METHODS)}")
        self.loops = loops
        self.method = method
        env = loops.envelope
        scale = np.asarray(env.state_scales, dtype=float)   # states in natural sizes: an accurate matrix exponential
        self._A = env.A * scale[None, None, :] / scale[None, :, None]
        self._B = env.B / scale[None, :]
        self._C = env.C * scale[None, None, :]
        self._plant_cache = {}
        self._radii = {}

    def _plant(self, Ts, index):
        key = (float(Ts), None if index is None else tuple(index))
        if key not in self._plant_cache:
            idx = slice(None) if index is None else np.asarray(index)
            A, B = self._A[idx], self._B[idx]
            N, n = A.shape[0], A.shape[1]
            block = np.zeros((N, n + 1, n + 1))
            block[:, :n, :n] = A * Ts
            block[:, :n, n] = B * Ts
            phi = stacked_expm(block)
            if len(self._plant_cache) > 64:
                self._plant_cache.clear()
            self._plant_cache[key] = (phi[:, :n, :n], phi[:, :n, n:], self._C[idx])
        return self._plant_cache[key]

    def _controller(self, Ts):
        lin = self.loops.linear
        Ad, Bd, C, D, _ = discrete.stored_state_matrices(lin, float(Ts), self.method)
        ny = len(registry.MEASUREMENTS)
        Bdy, Bdu = Bd[:, :ny], Bd[:, -1:]
        Cu, Duy = C[:1], D[:1, :ny]
        return Ad + Bdu @ Cu, Bdy + Bdu @ Duy, Cu, Duy

    def closed(self, Ts, delay: int = 0, index=None) -> np.ndarray:
        """State matrices of the sampled closed loops per point, ``(N, n, n)``: ``[x_plant; z; w_1..w_d]``."""
        Ap, Bp, Cp = self._plant(Ts, index)
        Ak, Bk, Ck, Dk = self._controller(Ts)
        N, nz = Ap.shape[0], Ak.shape[0]
        BkC, DkC = Bk[None] @ Cp, Dk[None] @ Cp
        Akb, Ckb = np.broadcast_to(Ak, (N, nz, nz)), np.broadcast_to(Ck, (N, 1, nz))
        if delay == 0:
            top = np.concatenate([Ap + Bp @ DkC, Bp @ Ckb], axis=2)
            return np.concatenate([top, np.concatenate([BkC, Akb], axis=2)], axis=1)
        npl = Ap.shape[1]
        n = npl + nz + delay
        M = np.zeros((N, n, n))
        M[:, :npl, :npl] = Ap
        M[:, :npl, n - 1:] = Bp                       # the valve gets the oldest command w_d
        M[:, npl:npl + nz, :npl] = BkC
        M[:, npl:npl + nz, npl:npl + nz] = Akb
        M[:, npl + nz:npl + nz + 1, :npl] = DkC       # w_1 <- u_k = Ck z_k + Dk y_k
        M[:, npl + nz:npl + nz + 1, npl:npl + nz] = Ckb
        for i in range(1, delay):
            M[:, npl + nz + i, npl + nz + i - 1] = 1.0
        return M

    def radii(self, Ts, delay: int = 0, index=None) -> np.ndarray:
        """Spectral radius of the sampled closed loop per point (< 1: stable)."""
        key = (float(Ts), int(delay), None if index is None else tuple(np.asarray(index).tolist()))
        if key not in self._radii:
            if len(self._radii) > 256:
                self._radii.clear()
            self._radii[key] = np.abs(np.linalg.eigvals(self.closed(Ts, delay, index))).max(axis=1)
        return self._radii[key]


@dataclasses.dataclass(frozen=True)
class EnvelopeLimit(Result):
    """The largest stable sampling period over a set of operating points, and where it is decided.

    Attributes
    ----------
    method : str
    delay_samples : int
    max_stable_period_s : float
        Largest ``Ts`` at which the sampled loop is stable at every point (0: none).
    worst_point : dict
        The point whose loop turns unstable first (largest spectral radius just
        above the limit): its entry of :attr:`OperatingEnvelope.points
        <ehss_design.analysis.envelope.OperatingEnvelope.points>` with ``index``.
    limited_by_grid : bool
        Stable up to the longest period checked (``PERIOD_RANGE[1]``).
    points : int
        Operating points checked.
    """

    method: str
    delay_samples: int
    max_stable_period_s: float
    worst_point: dict
    limited_by_grid: bool
    points: int


def _scan_limit(radius, index, start=None):
    """Largest ``Ts`` with ``max radius < 1`` over ``index``: ``(Ts, first unstable Ts or None)``.

    Without ``start``: scanned on the period grid from the shortest up, then bisected. With
    ``start`` (an unstable period): stepped down by factors of 1.25 until stable, then bisected.
    """
    if start is None:
        periods = np.logspace(math.log10(PERIOD_RANGE[0]), math.log10(PERIOD_RANGE[1]), PERIOD_POINTS)
        lo = None
        for Ts in periods:
            if radius(Ts, index).max() >= 1.0:
                hi = float(Ts)
                break
            lo = float(Ts)
        else:
            return float(periods[-1]), None
        if lo is None:
            return 0.0, hi
    else:
        hi = float(start)
        lo = hi / 1.25
        while radius(lo, index).max() >= 1.0:
            hi, lo = lo, lo / 1.25
            if lo < PERIOD_RANGE[0]:
                return 0.0, hi
    return log_bisect(lambda Ts: radius(Ts, index).max() < 1.0, lo, hi)


def envelope_limit(sampled: EnvelopeSampled, delay: int = 0, index=None, start=None, candidates: int = 6
                   ) -> EnvelopeLimit:
    """:class:`EnvelopeLimit` of ``sampled`` over the points ``index`` (default: all), with ``delay`` samples.

    The bisection runs on the few points with the largest spectral radius at
    the first unstable period (``candidates``), and the result is then
    checked at every point; a point found unstable there joins the
    candidates and the bisection is repeated, so the limit holds at every point.
    """
    env = sampled.loops.envelope
    every = np.arange(len(env.points)) if index is None else np.asarray(index)

    def radius(Ts, idx):
        return sampled.radii(Ts, delay, idx)

    if start is None:
        lo, hi = _scan_limit(radius, every)
    else:
        hi = float(start)
        while radius(hi, every).max() < 1.0 and hi < PERIOD_RANGE[1]:
            hi *= 2.0
        hi = min(hi, PERIOD_RANGE[1])
        if radius(hi, every).max() < 1.0:
            lo, hi = hi, None
        else:
            r = radius(hi, every)
            chosen = every[np.argsort(r)[::-1][:candidates]]
            while True:
                lo, hi_c = _scan_limit(radius, chosen, start=hi)
                bad = every[radius(lo, every) >= 1.0] if lo > 0 else np.zeros(0, dtype=int)
                if bad.size == 0:
                    hi = hi_c
                    break
                chosen = np.union1d(chosen, bad)
    if hi is None:
        return EnvelopeLimit(method=sampled.method, delay_samples=int(delay), max_stable_period_s=float(lo),
                             worst_point={}, limited_by_grid=True, points=int(every.size))
    r = radius(hi, every)
    worst = env.point(every[int(np.argmax(r))])
    return EnvelopeLimit(method=sampled.method, delay_samples=int(delay), max_stable_period_s=float(lo),
                         worst_point=worst, limited_by_grid=False, points=int(every.size))


@dataclasses.dataclass(frozen=True)
class SampledEnvelope(Result):
    """Largest stable sampling periods of one controller: at rest, over the envelope, and with the computation delay.

    Attributes
    ----------
    controller : str
    delay_samples : int
        The design's computation delay ``[analysis] computation_delay`` [samples].
    scenario : str or None
        The scenario whose points (with the points at rest) make the envelope; None: every scenario.
    methods : dict
        Method -> ``{"at_rest", "envelope", "envelope_with_delay"}`` (largest
        stable periods [s]: at rest under ``[analysis] load`` with both valve
        directions and no delay; over the envelope without delay; over the
        envelope with the delay), ``"at_rest_with_delay"``, and
        ``"worst_point"`` (of the envelope with the delay) and
        ``"worst_point_without_delay"``.
    points : int
        Operating points of the envelope.
    """

    controller: str
    delay_samples: int
    scenario: object
    methods: dict
    points: int

    def limit(self, method: str = "zoh") -> float:
        """The period the design may use with ``method``: the envelope's, with the delay [s]."""
        return self.methods[method]["envelope_with_delay"]


def _computation_delay(design) -> int:
    return int(design.table("analysis").get("computation_delay", DEFAULT_DELAY))


@on_one_blas_thread
def analyze_sampled(design, controller, methods=None, scenario=None, delay=None, envelope=None) -> SampledEnvelope:
    """:class:`SampledEnvelope` of ``controller`` of ``design`` (see :class:`EnvelopeSampled`).

    Parameters
    ----------
    design : Design
    controller : str or Controller
        A controller whose equations are linear.
    methods : sequence of str, optional
        Discretisation methods (default all of :data:`METHODS`).
    scenario : str, optional
        Only this scenario's points (and those at rest).
    delay : int, optional
        Computation delay [samples] (default the design's ``[analysis] computation_delay``).
    envelope : OperatingEnvelope, optional
    """
    c = registry.get(controller)
    delay = _computation_delay(design) if delay is None else int(delay)
    methods = tuple(METHODS) if methods is None else tuple(methods)
    if envelope is None:
        try:
            return _analyze_sampled_cached(design, c, methods, scenario, delay)
        except TypeError:            # an unhashable user definition
            pass
    return _analyze_sampled(design, c, methods, scenario, delay, envelope)


@functools.lru_cache(maxsize=64)
def _analyze_sampled_cached(design, c, methods, scenario, delay):
    return _analyze_sampled(design, c, methods, scenario, delay, None)


def _analyze_sampled(design, c, methods, scenario, delay, envelope):
    from ehss_design.analysis.envelope import EnvelopeLoops, operating_envelope

    env = operating_envelope(design) if envelope is None else envelope
    if scenario is not None:
        names = {s.name for s in design.scenarios}
        if scenario not in names:
            raise InputError("--scenario", scenario, f"not a scenario of the design ({', '.join(sorted(names))})")
        index = np.array([i for i, p in enumerate(env.points) if p["kind"] == "rest" or p["scenario"] == scenario])
    else:
        index = None
    try:
        loops = EnvelopeLoops(design, c, env)
    except registry.NotLinear:
        raise InputError("controller", c.name, "is not linear: no sampled-data check") from None
    out = {}
    for method in methods:
        s = EnvelopeSampled(loops, method)
        rest = envelope_limit(s, 0, env.rest)
        rest_delay = envelope_limit(s, delay, env.rest) if delay else rest
        start = rest.max_stable_period_s * (1 + 2 * BISECTION_RTOL) if rest.max_stable_period_s > 0 else None
        whole = envelope_limit(s, 0, index, start=start)
        if delay:
            start_d = rest_delay.max_stable_period_s * (1 + 2 * BISECTION_RTOL) if rest_delay.max_stable_period_s else None
            delayed = envelope_limit(s, delay, index, start=start_d)
        else:
            delayed = whole
        out[method] = {"at_rest": rest.max_stable_period_s, "envelope": whole.max_stable_period_s,
                       "envelope_with_delay": delayed.max_stable_period_s,
                       "at_rest_with_delay": rest_delay.max_stable_period_s,
                       "worst_point": delayed.worst_point, "worst_point_without_delay": whole.worst_point}
    return SampledEnvelope(controller=c.name, delay_samples=delay, scenario=scenario, methods=out,
                           points=int(len(env.points) if index is None else len(index)))
