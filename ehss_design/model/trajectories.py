"""Commanded reference trajectories: jerk-limited moves, smooth steps and ramps as piecewise polynomials.

A :class:`Trajectory` is the desired piston position ``x_d(t)`` [m] written as
a piecewise polynomial of time ``t`` [s]: breakpoints ``b_0 < b_1 < ... < b_n``
and one polynomial per interval in the local time ``tau = t - b_k`` [s],

* before ``b_0`` the trajectory rests at its value at ``b_0`` (all derivatives 0);
* polynomial ``k`` (``k = 0 .. n-1``) holds on ``[b_k, b_(k+1))``, evaluated at
  ``tau = min(t - b_k, L_k)`` with its nominal length ``L_k``, which equals
  ``b_(k+1) - b_k`` up to the rounding of the absolute breakpoints: a short
  phase late in a long move (a 3 us jerk phase at ``t = 100 s``) is never
  evaluated past its end, so the bounds of an S-curve hold to round-off
  whatever ``t0`` and the spread of the phase durations;
* polynomial ``n``, the *tail*, holds on ``[b_n, inf)``: a constant for the
  rest-to-rest moves (the trajectory is constant after its end), a line for
  :func:`ramp`.

Each polynomial's highest derivative is constant on its interval (the jerk of
an S-curve, the 9th derivative of a smooth step). Evaluation is
right-continuous: at a breakpoint the polynomial that starts there is used
(``tau = 0``), so ``x_d`` there is its constant coefficient, exactly. :meth:`Trajectory.evaluate`
returns ``x_d`` and its first four time derivatives (the rows the control law
and the simulation engine use) vectorised with numpy; :meth:`Trajectory.scalar`
returns the same five numbers with the ``math`` module for reference solvers.

Constructors:

* :func:`point_to_point`: the time-optimal jerk-limited (7-segment S-curve)
  rest-to-rest move with bounds on ``|v|``, ``|a|``, ``|j|``;
* :func:`smooth_step`: a rest-to-rest move of given duration with the 9th-order
  "smootherstep", C^4 at both ends;
* :func:`ramp`: constant velocity reached through a C^4 blend;
* :func:`sequence` and :func:`points`: moves chained in time, with dwells.

Inputs are validated; a bad value raises
:class:`~ehss_design.errors.InputError` naming the argument and the limit.
"""

import bisect
import dataclasses
import functools
import math
from collections.abc import Mapping

import numpy as np

from ehss_design.errors import InputError

__all__ = ["from_table", 
    "Trajectory",
    "Limits",
    "point_to_point",
    "smooth_step",
    "ramp",
    "sequence",
    "points",
    "KINDS",
    "SMOOTH_STEP_PEAKS",
    "MAX_POSITION",
    "MAX_DURATION",
    "MIN_DURATION",
    "MAX_RATE",
]

#: Largest ``|position|`` and ``|amplitude|`` accepted [m].
MAX_POSITION = 1e3
#: Largest duration (of a trajectory, a blend, a dwell) and ``|t0|`` accepted [s].
MAX_DURATION = 1e6
#: Smallest duration of a smooth step or a ramp blend [s].
MIN_DURATION = 1e-6
#: Largest bound on ``|v|`` [m/s], ``|a|`` [m/s^2], ``|j|`` [m/s^3] and ramp slope [m/s].
MAX_RATE = 1e12
#: Largest polynomial degree of a segment.
MAX_DEGREE = 15

#: Trajectory kinds; all but ``"piecewise"`` are rebuilt from their parameters by :meth:`Trajectory.from_dict`.
KINDS = ("piecewise", "point_to_point", "smooth_step", "ramp", "points", "sequence")

#: Smootherstep ``s(u) = 126 u^5 - 420 u^6 + 540 u^7 - 315 u^8 + 70 u^9``, ascending powers of ``u``.
_SMOOTHERSTEP = (0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0)
#: Its integral ``S(u) = 21 u^6 - 60 u^7 + 67.5 u^8 - 35 u^9 + 7 u^10`` (``S(1) = 1/2``).
_SMOOTHERSTEP_INTEGRAL = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 21.0, -60.0, 67.5, -35.0, 7.0)

#: Peaks of ``|d^k s / du^k|`` on ``[0, 1]`` for ``k = 1 .. 4``: a smooth step of amplitude ``A``
#: and duration ``T`` peaks at ``|v| = 315/128 A/T``, ``|a| = 1215 sqrt(7)/343 A/T^2``,
#: ``|j| = 315/4 A/T^3``, ``|snap| = 622.5327... A/T^4``.
SMOOTH_STEP_PEAKS = (315.0 / 128.0, 1215.0 * math.sqrt(7.0) / 343.0, 315.0 / 4.0, 622.5327355054242)

_ROWS = 5  # x, v, a, j, snap


# -- validation ---------------------------------------------------------------------------
def _g(x: float) -> str:
    return f"{x:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def _real(field: str, value) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(field, value, "must be a real number")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(field, value, "must be finite")
    return x


def _signed(field: str, value, limit: float, unit: str) -> float:
    x = _real(field, value)
    if abs(x) > limit:
        raise InputError(field, value, f"must satisfy |{field}| <= {_g(limit)} {unit}")
    return x


def _positive(field: str, value, limit: float, unit: str, low: float = 0.0) -> float:
    x = _real(field, value)
    if not (x > 0.0 and x >= low):
        raise InputError(field, value, f"must be > 0 {unit}" if low == 0.0 else f"must be >= {_g(low)} {unit}")
    if x > limit:
        raise InputError(field, value, f"must be <= {_g(limit)} {unit}")
    return x


def _nonnegative(field: str, value, limit: float, unit: str) -> float:
    x = _real(field, value)
    if x < 0.0:
        raise InputError(field, value, f"must be >= 0 {unit}")
    if x > limit:
        raise InputError(field, value, f"must be <= {_g(limit)} {unit}")
    return x


def _frozen(value):
    """Parameters as hashable values: lists become tuples, numpy scalars floats."""
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, (np.integer, np.floating)):
        return float(value)
    return value


def _jsonable(value):
    if isinstance(value, Trajectory):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


# -- result objects -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Limits:
    """Peaks reached by a trajectory over all time.

    Parameters
    ----------
    velocity : float
        ``max |dx_d/dt|`` [m/s].
    acceleration : float
        ``max |d^2x_d/dt^2|`` [m/s^2].
    jerk : float
        ``max |d^3x_d/dt^3|`` [m/s^3] (in-segment values; ``inf`` never occurs
        for the constructors of this module).
    """

    velocity: float
    acceleration: float
    jerk: float

    def to_dict(self) -> dict:
        """The limits as a dictionary (:func:`dataclasses.asdict`)."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A piecewise-polynomial reference position ``x_d(t)`` [m].

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`: the constructor that made it, or ``"piecewise"``
        for a trajectory given directly by its polynomials.
    parameters : tuple of (str, value) pairs
        The constructor's arguments (a mapping is accepted and stored as pairs);
        empty for ``"piecewise"``.
    breakpoints : tuple of float
        ``b_0 < b_1 < ... < b_n`` [s], at least one; ``b_0`` is the start and
        ``b_n`` the end of the trajectory.
    coefficients : tuple of tuple of float
        ``n + 1`` polynomials, ascending powers of the local time
        ``tau = t - b_k`` [s]: ``x_d = sum_i c_i tau^i`` with ``c_i`` in
        [m/s^i]. Polynomial ``k < n`` holds on ``[b_k, b_(k+1))``, polynomial
        ``n`` (the tail) on ``[b_n, inf)``. Before ``b_0`` the trajectory rests
        at ``coefficients[0][0]``.
    lengths : tuple of float, optional
        Nominal lengths ``L_k`` [s] of the ``n`` polynomials before the tail;
        polynomial ``k`` is evaluated at ``min(t - b_k, L_k)``. Default
        ``b_(k+1) - b_k``; given, each must agree with it to
        ``1e-9 max(1, |b_k|, |b_(k+1)|)`` (rounding of the breakpoints).

    Raises
    ------
    InputError
        When the breakpoints are not finite and strictly increasing, the
        numbers of breakpoints and polynomials differ, a coefficient is not
        finite, a degree exceeds :data:`MAX_DEGREE`, ``|b_0|`` or the duration
        exceeds :data:`MAX_DURATION`, or a length disagrees with its interval.
    """

    kind: str
    parameters: tuple
    breakpoints: tuple
    coefficients: tuple
    lengths: tuple = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise InputError("trajectory.kind", self.kind, f"must be one of {', '.join(KINDS)}")
        params = self.parameters
        if isinstance(params, Mapping):
            params = tuple(params.items())
        try:
            params = tuple((str(name), _frozen(value)) for name, value in params)
        except (TypeError, ValueError):
            raise InputError("trajectory.parameters", self.parameters,
                             "must be a mapping or (name, value) pairs") from None
        object.__setattr__(self, "parameters", params)

        try:
            bps = tuple(float(b) for b in self.breakpoints)
        except (TypeError, ValueError):
            raise InputError("trajectory.breakpoints", self.breakpoints, "must be a sequence of numbers [s]") from None
        if not bps or not all(math.isfinite(b) for b in bps):
            raise InputError("trajectory.breakpoints", self.breakpoints, "must be a non-empty sequence of finite times [s]")
        if any(b1 <= b0 for b0, b1 in zip(bps, bps[1:])):
            raise InputError("trajectory.breakpoints", self.breakpoints, "must be strictly increasing")
        if abs(bps[0]) > MAX_DURATION:
            raise InputError("trajectory.breakpoints", bps[0], f"must start at |t| <= {_g(MAX_DURATION)} s")
        if bps[-1] - bps[0] > MAX_DURATION:
            raise InputError("trajectory.duration", bps[-1] - bps[0], f"must be <= {_g(MAX_DURATION)} s")
        try:
            coefs = tuple(tuple(float(c) for c in poly) for poly in self.coefficients)
        except (TypeError, ValueError):
            raise InputError("trajectory.coefficients", self.coefficients,
                             "must be a sequence of sequences of numbers") from None
        if len(coefs) != len(bps):
            raise InputError("trajectory.coefficients", len(coefs),
                             f"must hold one polynomial per breakpoint ({len(bps)}), the last being the tail")
        for k, poly in enumerate(coefs):
            if not poly or len(poly) > MAX_DEGREE + 1 or not all(math.isfinite(c) for c in poly):
                raise InputError(f"trajectory.coefficients[{k}]", poly,
                                 f"must be 1 to {MAX_DEGREE + 1} finite numbers")
        spans = tuple(b1 - b0 for b0, b1 in zip(bps, bps[1:]))
        if self.lengths is None:
            lengths = spans
        else:
            try:
                lengths = tuple(float(x) for x in self.lengths)
            except (TypeError, ValueError):
                raise InputError("trajectory.lengths", self.lengths, "must be a sequence of numbers [s]") from None
            if len(lengths) != len(spans):
                raise InputError("trajectory.lengths", len(lengths),
                                 f"must hold one length per interval ({len(spans)})")
            for k, (length, span) in enumerate(zip(lengths, spans)):
                if not (math.isfinite(length) and length > 0.0
                        and abs(length - span) <= 1e-9 * max(1.0, abs(bps[k]), abs(bps[k + 1]))):
                    raise InputError(f"trajectory.lengths[{k}]", length,
                                     f"must be > 0 and equal b[{k + 1}] - b[{k}] = {span!r} s up to rounding")
        object.__setattr__(self, "breakpoints", bps)
        object.__setattr__(self, "coefficients", coefs)
        object.__setattr__(self, "lengths", lengths)

    # -- properties ------------------------------------------------------------------------
    @property
    def t_start(self) -> float:
        """Start time ``b_0`` [s]."""
        return self.breakpoints[0]

    @property
    def t_end(self) -> float:
        """End time ``b_n`` [s], where the tail starts."""
        return self.breakpoints[-1]

    @property
    def duration(self) -> float:
        """``b_n - b_0`` [s]; 0 for a move of zero distance."""
        return self.breakpoints[-1] - self.breakpoints[0]

    @property
    def start_position(self) -> float:
        """``x_d(b_0)`` [m]."""
        return self.coefficients[0][0]

    @property
    def end_position(self) -> float:
        """``x_d(b_n)`` [m] (the tail's constant term)."""
        return self.coefficients[-1][0]

    # -- evaluation --------------------------------------------------------------------
    @functools.cached_property
    def _derivative_coefficients(self):
        # [order][segment] -> tuple of ascending coefficients of d^order x / dt^order;
        # segment 0 is the rest before b_0, segment k + 1 is polynomial k.
        polys = ((self.coefficients[0][0],),) + self.coefficients
        out = []
        for order in range(_ROWS):
            out.append(tuple(
                tuple(c * math.perm(i + order, order) for i, c in enumerate(poly[order:])) or (0.0,)
                for poly in polys))
        return tuple(out)

    @functools.cached_property
    def _tables(self):
        origins = np.array((self.breakpoints[0],) + self.breakpoints, dtype=float)
        tables = []
        for per_segment in self._derivative_coefficients:
            width = max(len(p) for p in per_segment)
            table = np.zeros((len(per_segment), width))
            for k, p in enumerate(per_segment):
                table[k, :len(p)] = p
            tables.append(table)
        extents = np.array((0.0,) + self.lengths + (math.inf,), dtype=float)
        return np.array(self.breakpoints, dtype=float), origins, extents, tables

    def evaluate(self, times) -> np.ndarray:
        """``x_d`` and its first four derivatives at ``times``.

        Parameters
        ----------
        times : array_like, shape (N,)
            Times [s], finite, in any order.

        Returns
        -------
        numpy.ndarray, shape (5, N)
            Rows ``x_d [m], dx_d [m/s], ddx_d [m/s^2], dddx_d [m/s^3],
            ddddx_d [m/s^4]``. Values are right-continuous at breakpoints.
            Rows above the polynomial degree are the in-segment values: for an
            S-curve (piecewise-constant jerk) ``ddddx_d`` is 0; the impulses of
            the snap at the breakpoints are not represented.

        Raises
        ------
        InputError
            When ``times`` is not a one-dimensional array of finite numbers.
        """
        try:
            t = np.asarray(times, dtype=float)
        except (TypeError, ValueError):
            raise InputError("times", times, "must be an array of numbers [s]") from None
        if t.ndim > 1:
            raise InputError("times", t.shape, "must be one-dimensional")
        t = t.reshape(-1)
        if not np.all(np.isfinite(t)):
            raise InputError("times", float(t[~np.isfinite(t)][0]), "must be finite [s]")
        bps, origins, extents, tables = self._tables
        index = np.searchsorted(bps, t, side="right")  # 0: before b_0; k + 1: polynomial k
        tau = np.clip(t - origins[index], 0.0, extents[index])
        out = np.empty((_ROWS, t.size))
        for row, table in enumerate(tables):
            y = table[index, -1]
            for i in range(table.shape[1] - 2, -1, -1):
                y = y * tau + table[index, i]
            out[row] = y
        return out

    def scalar(self, t) -> tuple:
        """``(x_d, dx_d, ddx_d, dddx_d, ddddx_d)`` at one time ``t`` [s], pure python (``math``).

        Same values as one column of :meth:`evaluate` (units m, m/s, m/s^2,
        m/s^3, m/s^4).

        Raises
        ------
        InputError
            When ``t`` is not a finite number.
        """
        t = _real("t", t)
        k = bisect.bisect_right(self.breakpoints, t)
        if k == 0:
            tau = 0.0
        elif k == len(self.breakpoints):
            tau = t - self.breakpoints[-1]
        else:
            tau = min(t - self.breakpoints[k - 1], self.lengths[k - 1])
        values = []
        for per_segment in self._derivative_coefficients:
            poly = per_segment[k]
            y = poly[-1]
            for c in reversed(poly[:-1]):
                y = y * tau + c
            values.append(float(y))
        return tuple(values)

    def limits(self) -> Limits:
        """Peak ``|v|``, ``|a|``, ``|j|`` reached, from the polynomials (stationary points and ends).

        Returns
        -------
        Limits
            Peaks in [m/s], [m/s^2], [m/s^3]; ``inf`` when the tail's
            derivative is not constant.
        """
        peaks = []
        for order in (1, 2, 3):
            per_segment = self._derivative_coefficients[order][1:]
            peak = 0.0
            for k, poly in enumerate(per_segment[:-1]):
                peak = max(peak, _peak_abs(poly, self.lengths[k]))
            tail = np.trim_zeros(np.asarray(per_segment[-1]), "b")
            if tail.size > 1:
                peak = math.inf
            elif tail.size == 1:
                peak = max(peak, abs(float(tail[0])))
            peaks.append(peak)
        return Limits(*peaks)

    def sympy(self, t):
        """``x_d`` as a :class:`sympy.Piecewise` in the symbol ``t`` [s] (for documentation and plots).

        The coefficients are the floats of the trajectory. Each piece's
        condition is ``t < b_(k+1)``, the tail's ``True``; before ``b_0`` the
        constant start position. The pieces are not clamped to their nominal
        lengths (a difference at the rounding of the breakpoints).
        """
        import sympy as sp

        bps = [sp.Float(b) for b in self.breakpoints]

        def poly(coefs, origin):
            return sp.Add(*(sp.Float(c) * (t - origin) ** i for i, c in enumerate(coefs) if c != 0.0))

        pieces = [(sp.Float(self.coefficients[0][0]), t < bps[0])]
        for k in range(len(bps) - 1):
            pieces.append((poly(self.coefficients[k], bps[k]), t < bps[k + 1]))
        pieces.append((poly(self.coefficients[-1], bps[-1]), True))
        return sp.Piecewise(*pieces)

    # -- serialisation -----------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-safe dictionary: ``kind``, ``parameters``, ``breakpoints`` [s], ``coefficients``, ``lengths`` [s]."""
        return {
            "kind": self.kind,
            "parameters": {name: _jsonable(value) for name, value in self.parameters},
            "breakpoints": list(self.breakpoints),
            "coefficients": [list(p) for p in self.coefficients],
            "lengths": list(self.lengths),
        }

    @classmethod
    def from_dict(cls, data) -> "Trajectory":
        """Inverse of :meth:`to_dict`.

        A known kind is rebuilt by its constructor from ``parameters``; the
        stored ``breakpoints``, when present, must agree (to 1e-12 relative).
        ``"piecewise"`` is built from ``breakpoints``, ``coefficients`` and
        (optional) ``lengths``.

        Raises
        ------
        InputError
            When the dictionary is malformed, a parameter is invalid or the
            breakpoints disagree with the parameters.
        """
        if not isinstance(data, Mapping):
            raise InputError("trajectory", data, "must be a mapping with kind, parameters, breakpoints")
        kind = data.get("kind")
        if kind not in KINDS:
            raise InputError("trajectory.kind", kind, f"must be one of {', '.join(KINDS)}")
        if kind == "piecewise":
            if "breakpoints" not in data or "coefficients" not in data:
                raise InputError("trajectory", sorted(data), "piecewise needs breakpoints and coefficients")
            return cls("piecewise", (), data["breakpoints"], data["coefficients"], data.get("lengths"))
        params = data.get("parameters", {})
        if not isinstance(params, Mapping):
            raise InputError("trajectory.parameters", params, "must be a mapping")
        required, optional = _SIGNATURES[kind]
        for name in params:
            if name not in required + optional:
                raise InputError(f"trajectory.parameters.{name}", params[name],
                                 f"unknown for {kind} (known: {', '.join(required + optional)})")
        for name in required:
            if name not in params:
                raise InputError(f"trajectory.parameters.{name}", None, f"is required for {kind}")
        params = dict(params)
        if kind == "sequence":
            moves = params.pop("moves")
            if not isinstance(moves, (list, tuple)):
                raise InputError("trajectory.parameters.moves", moves, "must be a list of trajectories")
            built = sequence(*(cls.from_dict(m) for m in moves), **params)
        else:
            built = _BUILDERS[kind](**params)
        stored = data.get("breakpoints")
        if stored is not None:
            try:
                stored = [float(b) for b in stored]
            except (TypeError, ValueError):
                raise InputError("trajectory.breakpoints", stored, "must be a sequence of numbers [s]") from None
            scale = max(1.0, max(abs(b) for b in built.breakpoints))
            if len(stored) != len(built.breakpoints) or any(
                    abs(a - b) > 1e-12 * scale for a, b in zip(stored, built.breakpoints)):
                raise InputError("trajectory.breakpoints", stored, f"do not match the parameters of {kind}")
        return built


def _peak_abs(coefs, length: float) -> float:
    """``max |p(tau)|`` for ``0 <= tau <= length`` of the polynomial with ascending ``coefs``."""
    if len(coefs) == 1:
        return abs(coefs[0])
    # in u = tau / length the coefficients are of one scale and roots lie in [0, 1]
    scaled = np.array([c * length**i for i, c in enumerate(coefs)])
    candidates = [0.0, 1.0]
    derivative = np.polynomial.polynomial.polyder(scaled)
    if np.any(derivative != 0.0):
        for root in np.polynomial.polynomial.polyroots(derivative):
            if abs(root.imag) < 1e-7 and -1e-12 < root.real < 1.0 + 1e-12:
                candidates.append(min(max(root.real, 0.0), 1.0))
    return float(np.max(np.abs(np.polynomial.polynomial.polyval(np.array(candidates), scaled))))


def _assemble(kind, parameters, starts, polys, lengths, end, tail) -> Trajectory:
    """A trajectory from segment start times, polynomials and nominal lengths, the end time and the tail.

    Segments of zero length (after rounding of the absolute times) are dropped:
    they are never evaluated.
    """
    bps, coefs, kept = [], [], []
    bounds = list(starts) + [end]
    for k, (poly, length) in enumerate(zip(polys, lengths)):
        if bounds[k + 1] > bounds[k] and length > 0.0:
            bps.append(bounds[k])
            coefs.append(tuple(poly))
            kept.append(length)
    bps.append(end)
    coefs.append(tuple(tail))
    return Trajectory(kind, parameters, tuple(bps), tuple(coefs), tuple(kept))


# -- S-curve -------------------------------------------------------------------------------
def _scurve_phases(distance: float, v: float, a: float, j: float):
    """Durations ``(T_j, T_a, T_v)`` [s] of the jerk, constant-acceleration and cruise phases.

    For ``distance > 0``; the formulas are in the Notes of :func:`point_to_point`.
    """
    if v * j >= a * a:
        tj, ta = a / j, max(v / a - a / j, 0.0)
    else:
        tj, ta = math.sqrt(v / j), 0.0
    d_v = v * (2.0 * tj + ta)
    if distance >= d_v:
        return tj, ta, (distance - d_v) / v
    tj = a / j
    if distance >= 2.0 * a * tj * tj:
        vp = 2.0 * distance / (tj + math.sqrt(tj * tj + 4.0 * distance / a))
        return tj, max(vp / a - tj, 0.0), 0.0
    return math.cbrt(distance / (2.0 * j)), 0.0, 0.0


def point_to_point(start, end, *, max_velocity, max_acceleration, max_jerk, t0=0.0) -> Trajectory:
    """Time-optimal jerk-limited rest-to-rest move (7-segment S-curve) from ``start`` to ``end``.

    The jerk is ``+j, 0, -j, 0, -j, 0, +j`` (signed with the direction) over
    phase durations ``T_j, T_a, T_j, T_v, T_j, T_a, T_j``; phases of zero
    duration are dropped, so a short move has no cruise (``T_v = 0``, the peak
    velocity is below ``max_velocity``) and possibly no constant-acceleration
    phase (``T_a = 0``, the peak acceleration ``j T_j`` is below
    ``max_acceleration``). In every phase a bound is active (``|j| = j``,
    ``|a| = a`` or ``|v| = v``), which makes the move time optimal. The second
    half is the point reflection of the first, so the move ends at ``end``
    with zero velocity and acceleration (checked on construction to 1e-12
    relative; the tail is exactly ``end``).

    Parameters
    ----------
    start, end : float
        Positions [m], ``|x| <= 1e3``.
    max_velocity : float
        Bound ``v > 0`` on ``|dx_d/dt|`` [m/s].
    max_acceleration : float
        Bound ``a > 0`` on ``|d^2x_d/dt^2|`` [m/s^2].
    max_jerk : float
        Bound ``j > 0`` on ``|d^3x_d/dt^3|`` [m/s^3].
    t0 : float, optional
        Start time [s], ``|t0| <= 1e6``.

    Returns
    -------
    Trajectory
        Kind ``"point_to_point"``; piecewise cubic (jerk piecewise constant,
        so ``ddddx_d`` is 0 inside segments, its impulses at the breakpoints
        not represented). Zero distance gives a constant trajectory of
        duration 0.

    Raises
    ------
    InputError
        For a non-finite or out-of-range argument, a bound not in
        ``(0, 1e12]``, or a move longer than 1e6 s.

    Notes
    -----
    Closed-form durations for ``d = |end - start| > 0``, bounds ``v, a, j``:

    1. velocity ``v`` reached: ``T_j = a/j``, ``T_a = v/a - a/j`` if
       ``v j >= a^2`` (``a`` reached), else ``T_j = sqrt(v/j)``, ``T_a = 0``;
       accelerating to ``v`` and back covers ``d_v = v (2 T_j + T_a)``; when
       ``d >= d_v`` the cruise lasts ``T_v = (d - d_v)/v``, and
       ``T = d/v + v/a + a/j`` (or ``d/v + 2 sqrt(v/j)`` when ``v j < a^2``);
    2. no cruise, ``a`` reached (``d >= 2 a^3/j^2``): ``T_j = a/j``, the peak
       velocity solves ``v_p^2/a + v_p a/j = d``, computed as
       ``v_p = 2d / (a/j + sqrt((a/j)^2 + 4d/a))``, ``T_a = v_p/a - a/j``;
       ``T = a/j + sqrt((a/j)^2 + 4d/a)``;
    3. jerk phases only: ``d = 2 j T_j^3``, ``T_j = (d/(2j))^(1/3)``,
       ``T = 4 T_j``.

    Positions are in the local time of each phase, the polynomials clamped to
    their nominal lengths (see :class:`Trajectory`), so the bounds hold to
    round-off even when the absolute breakpoints are rounded.
    """
    x0 = _signed("start", start, MAX_POSITION, "m")
    x1 = _signed("end", end, MAX_POSITION, "m")
    v = _positive("max_velocity", max_velocity, MAX_RATE, "m/s")
    a = _positive("max_acceleration", max_acceleration, MAX_RATE, "m/s^2")
    j = _positive("max_jerk", max_jerk, MAX_RATE, "m/s^3")
    t0 = _signed("t0", t0, MAX_DURATION, "s")
    params = (("start", x0), ("end", x1), ("max_velocity", v), ("max_acceleration", a),
              ("max_jerk", j), ("t0", t0))
    distance = abs(x1 - x0)
    if distance == 0.0:
        return Trajectory("point_to_point", params, (t0,), ((x1,),))
    tj, ta, tv = _scurve_phases(distance, v, a, j)
    total = 4.0 * tj + 2.0 * ta + tv
    if not (math.isfinite(total) and total <= MAX_DURATION):
        raise InputError("point_to_point.duration", total,
                         f"must be <= {_g(MAX_DURATION)} s; raise the bounds or shorten the move")
    sign = 1.0 if x1 > x0 else -1.0

    # first half forward from rest: (s, v, a) at the start of each phase
    first = []
    s = vel = acc = 0.0
    for dur, jerk in ((tj, j), (ta, 0.0), (tj, -j)):
        first.append((s, vel, acc, jerk))
        s, vel, acc = (s + dur * (vel + dur * (acc / 2.0 + dur * jerk / 6.0)),
                       vel + dur * (acc + dur * jerk / 2.0), acc + dur * jerk)
    cruise = (s, vel, 0.0, 0.0)
    # second half: x(T - tau) = d - x(tau), v even, a odd, jerk even about the end
    mirror = lambda state, jerk: (distance - state[0], state[1], -state[2], jerk)  # noqa: E731
    s3 = (s, vel, acc)
    second = [mirror(s3, -j), mirror(first[2], 0.0), mirror(first[1], j)]
    states = first + [cruise] + second
    durations = (tj, ta, tj, tv, tj, ta, tj)

    starts, local = [], 0.0
    for dur in durations:
        starts.append(t0 + local)
        local += dur
    polys = [(x0 + sign * s_, sign * v_, sign * a_ / 2.0, sign * j_ / 6.0) for s_, v_, a_, j_ in states]
    traj = _assemble("point_to_point", params, starts, polys, durations, t0 + local, (x1,))
    _check_end(traj, x1, max(abs(x0), abs(x1)))
    return traj


def _check_end(traj: Trajectory, end: float, scale: float) -> None:
    """Self-check: the last moving polynomial reaches ``end`` at rest (1e-12 relative)."""
    if len(traj.breakpoints) < 2:
        return
    poly, length = traj.coefficients[-2], traj.lengths[-1]
    x = sum(c * length**i for i, c in enumerate(poly))
    if abs(x - end) > 1e-12 * scale:
        raise RuntimeError(f"S-curve ends at {x!r} m instead of {end!r} m")


# -- smooth step and ramp --------------------------------------------------------------
def smooth_step(amplitude, *, duration, t0=0.0, start=0.0) -> Trajectory:
    """Rest-to-rest move of ``amplitude`` over ``duration`` with the C^4 "smootherstep".

    ``x_d = start + A s(u)``, ``u = (t - t0)/T`` on ``[t0, t0 + T]``, with
    ``s(u) = 126 u^5 - 420 u^6 + 540 u^7 - 315 u^8 + 70 u^9``
    (``s' = 630 u^4 (1-u)^4``): derivatives 1 to 4 vanish at both ends, so
    ``x_d`` is four times continuously differentiable; ``s(1/2) = 1/2``.
    Peaks (:data:`SMOOTH_STEP_PEAKS`):

    * ``|v| = 315/128 A/T = 2.4609375 A/T`` at ``u = 1/2``;
    * ``|a| = 1215 sqrt(7)/343 A/T^2 = 9.3719762 A/T^2`` at ``u = 1/2 -+ sqrt(7)/14``;
    * ``|j| = 315/4 A/T^3 = 78.75 A/T^3`` at ``u = 1/2``;
    * ``|snap| = 622.53274 A/T^4`` at ``u = 0.33001, 0.66999``.

    Parameters
    ----------
    amplitude : float
        Displacement ``A`` [m], ``|A| <= 1e3`` (0 gives a constant).
    duration : float
        ``T`` [s], ``1e-6 <= T <= 1e6``.
    t0 : float, optional
        Start time [s], ``|t0| <= 1e6``.
    start : float, optional
        Start position [m], ``|start| <= 1e3``.

    Returns
    -------
    Trajectory
        Kind ``"smooth_step"``: one polynomial of degree 9, then constant ``start + A``.

    Raises
    ------
    InputError
        For a non-finite or out-of-range argument.
    """
    amp = _signed("amplitude", amplitude, MAX_POSITION, "m")
    T = _positive("duration", duration, MAX_DURATION, "s", low=MIN_DURATION)
    t0 = _signed("t0", t0, MAX_DURATION, "s")
    x0 = _signed("start", start, MAX_POSITION, "m")
    params = (("amplitude", amp), ("duration", T), ("t0", t0), ("start", x0))
    poly = [amp * c / T**i for i, c in enumerate(_SMOOTHERSTEP)]
    poly[0] = x0
    return _assemble("smooth_step", params, [t0], [poly], [T], t0 + T, (x0 + amp,))


def ramp(slope, *, blend, t0=0.0, start=0.0) -> Trajectory:
    """Ramp of constant velocity ``slope`` reached through a C^4 blend, then linear forever.

    Over the blend ``[t0, t0 + B]`` the velocity is a smooth step from 0 to
    ``slope``: ``dx_d/dt = slope s(u)``, ``u = (t - t0)/B``, so
    ``x_d = start + slope B S(u)`` with ``S(u) = 21 u^6 - 60 u^7 + 67.5 u^8
    - 35 u^9 + 7 u^10``; derivatives 1 to 5 vanish at ``t0`` and 2 to 5 at the
    blend's end, where ``x_d = start + slope B/2``. After it
    ``x_d = start + slope (t - t0 - B/2)``. Peaks: ``|v| = |slope|``,
    ``|a| = 2.4609375 |slope|/B``, ``|j| = 9.3719762 |slope|/B^2``,
    ``|snap| = 78.75 |slope|/B^3``.

    Parameters
    ----------
    slope : float
        Final velocity [m/s], ``|slope| <= 1e12``.
    blend : float
        Blend time ``B`` [s], ``1e-6 <= B <= 1e6``.
    t0 : float, optional
        Start time [s], ``|t0| <= 1e6``.
    start : float, optional
        Start position [m], ``|start| <= 1e3``.

    Returns
    -------
    Trajectory
        Kind ``"ramp"``: one polynomial of degree 10, then the line (tail).

    Raises
    ------
    InputError
        For a non-finite or out-of-range argument.
    """
    k = _signed("slope", slope, MAX_RATE, "m/s")
    B = _positive("blend", blend, MAX_DURATION, "s", low=MIN_DURATION)
    t0 = _signed("t0", t0, MAX_DURATION, "s")
    x0 = _signed("start", start, MAX_POSITION, "m")
    params = (("slope", k), ("blend", B), ("t0", t0), ("start", x0))
    poly = [k * c / B ** (i - 1) for i, c in enumerate(_SMOOTHERSTEP_INTEGRAL)]
    poly[0] = x0
    return _assemble("ramp", params, [t0], [poly], [B], t0 + B, (x0 + k * B / 2.0, k))


# -- chaining ------------------------------------------------------------------------------
def _dwells(value, count: int) -> tuple:
    if isinstance(value, (list, tuple, np.ndarray)):
        values = list(value)
        if len(values) != count:
            raise InputError("dwell", value, f"must be one number or {count} numbers (one per junction) [s]")
    else:
        values = [value] * count
    return tuple(_nonnegative(f"dwell[{i}]" if isinstance(value, (list, tuple, np.ndarray)) else "dwell",
                              d, MAX_DURATION, "s") for i, d in enumerate(values))


def sequence(*moves, dwell=0.0) -> Trajectory:
    """Moves chained in time: each starts where and (after ``dwell``) when the previous one ends.

    The first move keeps its start time; every later move is shifted in time
    (its own ``t0`` is ignored) to start ``dwell`` after the previous end. Each
    move must start at the previous move's end position (1e-12 relative), and
    every move but the last must end at rest (constant tail; a ramp can only
    be last).

    Parameters
    ----------
    *moves : Trajectory
        At least one.
    dwell : float or sequence of float, optional
        Rest [s] at each junction, ``0 <= dwell <= 1e6``: one number for all or
        ``len(moves) - 1`` numbers.

    Returns
    -------
    Trajectory
        Kind ``"sequence"``, total duration at most 1e6 s.

    Raises
    ------
    InputError
        For a move that is not a :class:`Trajectory`, does not end at rest or
        does not start where the previous one ends, a bad dwell, or a total
        duration above 1e6 s.
    """
    if not moves:
        raise InputError("moves", (), "needs at least one trajectory")
    for i, move in enumerate(moves):
        if not isinstance(move, Trajectory):
            raise InputError(f"moves[{i}]", move, "must be a Trajectory")
    dwells = _dwells(dwell, len(moves) - 1)
    params = (("moves", tuple(moves)), ("dwell", dwells))
    starts, polys, lengths = [], [], []
    time = moves[0].t_start
    for i, move in enumerate(moves):
        if i > 0:
            previous = moves[i - 1].end_position
            if not math.isclose(move.start_position, previous, rel_tol=1e-12, abs_tol=1e-12):
                raise InputError(f"moves[{i}]", move.start_position,
                                 f"must start where moves[{i - 1}] ends ({previous!r} m)")
            if dwells[i - 1] > 0.0:
                starts.append(time)
                polys.append((previous,))
                lengths.append(dwells[i - 1])
                time += dwells[i - 1]
        if i < len(moves) - 1 and len(np.trim_zeros(np.asarray(move.coefficients[-1]), "b")) > 1:
            raise InputError(f"moves[{i}]", move.kind, "must end at rest (constant tail); only the last move may be a ramp")
        shifted = [time + (b - move.t_start) for b in move.breakpoints]
        starts.extend(shifted[:-1])
        polys.extend(move.coefficients[:-1])
        lengths.extend(move.lengths)
        time = shifted[-1]
    if time - moves[0].t_start > MAX_DURATION:
        raise InputError("sequence.duration", time - moves[0].t_start, f"must be <= {_g(MAX_DURATION)} s")
    return _assemble("sequence", params, starts, polys, lengths, time, moves[-1].coefficients[-1])


def points(positions, *, max_velocity, max_acceleration, max_jerk, dwell=0.0, t0=0.0) -> Trajectory:
    """S-curve moves (:func:`point_to_point`) through ``positions``, resting ``dwell`` at each stop.

    Parameters
    ----------
    positions : sequence of float
        At least two positions [m], ``|x| <= 1e3``; the trajectory starts at
        the first at ``t0``.
    max_velocity, max_acceleration, max_jerk : float
        Bounds [m/s], [m/s^2], [m/s^3] of every move, in ``(0, 1e12]``.
    dwell : float or sequence of float, optional
        Rest [s] at each intermediate position: one number or
        ``len(positions) - 2`` numbers, ``0 <= dwell <= 1e6``.
    t0 : float, optional
        Start time [s], ``|t0| <= 1e6``.

    Returns
    -------
    Trajectory
        Kind ``"points"``.

    Raises
    ------
    InputError
        For fewer than two positions or a bad argument (field ``positions[i]``
        for a bad position).
    """
    if isinstance(positions, (str, bytes, Mapping)) or not hasattr(positions, "__len__"):
        raise InputError("positions", positions, "must be a sequence of at least two positions [m]")
    xs = tuple(_signed(f"positions[{i}]", p, MAX_POSITION, "m") for i, p in enumerate(positions))
    if len(xs) < 2:
        raise InputError("positions", positions, "must hold at least two positions [m]")
    dwells = _dwells(dwell, len(xs) - 2)
    t0 = _signed("t0", t0, MAX_DURATION, "s")
    bounds = dict(max_velocity=max_velocity, max_acceleration=max_acceleration, max_jerk=max_jerk)
    moves = [point_to_point(p, q, t0=t0, **bounds) for p, q in zip(xs, xs[1:])]
    chained = sequence(*moves, dwell=dwells)
    checked = dict(moves[0].parameters)  # the bounds as validated floats
    params = (("positions", xs),
              *((name, checked[name]) for name in ("max_velocity", "max_acceleration", "max_jerk")),
              ("dwell", dwells), ("t0", t0))
    return dataclasses.replace(chained, kind="points", parameters=params)


_BUILDERS = {
    "point_to_point": point_to_point,
    "smooth_step": smooth_step,
    "ramp": ramp,
    "points": points,
}

#: Required and optional parameter names of each kind rebuilt by :meth:`Trajectory.from_dict`.
_SIGNATURES = {
    "point_to_point": (("start", "end", "max_velocity", "max_acceleration", "max_jerk"), ("t0",)),
    "smooth_step": (("amplitude", "duration"), ("t0", "start")),
    "ramp": (("slope", "blend"), ("t0", "start")),
    "points": (("positions", "max_velocity", "max_acceleration", "max_jerk"), ("dwell", "t0")),
    "sequence": (("moves",), ("dwell",)),
}


#: Constructors a design file's ``trajectory = {kind = ..., ...}`` table may name, with their keywords.
_CONSTRUCTORS = {
    "point_to_point": (point_to_point, ("start", "end"), ("max_velocity", "max_acceleration", "max_jerk", "t0")),
    "smooth_step": (smooth_step, ("amplitude",), ("duration", "t0", "start")),
    "ramp": (ramp, ("slope",), ("blend", "t0", "start")),
    "points": (points, ("positions",), ("max_velocity", "max_acceleration", "max_jerk", "dwell", "t0")),
}


def from_table(table, field: str = "trajectory") -> Trajectory:
    """A trajectory from a design-file table ``{kind = "smooth_step", amplitude = 0.01, duration = 0.2}``.

    ``kind`` names a constructor (``point_to_point``, ``smooth_step``, ``ramp``,
    ``points``) and the other keys are its arguments; a table written by
    :meth:`Trajectory.to_dict` (with ``breakpoints``) is read back exactly.
    """
    if isinstance(table, Trajectory):
        return table
    if not isinstance(table, dict):
        raise InputError(field, table, "must be a table with a kind")
    if "breakpoints" in table:
        return Trajectory.from_dict(table)
    kind = table.get("kind")
    if kind not in _CONSTRUCTORS:
        raise InputError(f"{field}.kind", kind, f"must be one of {', '.join(_CONSTRUCTORS)}")
    make, positional, keywords = _CONSTRUCTORS[kind]
    known = ("kind",) + positional + keywords
    for key in table:
        if key not in known:
            raise InputError(f"{field}.{key}", table[key], f"unknown key for {kind} (known: {', '.join(known[1:])})")
    missing = [k for k in positional if k not in table]
    if missing:
        raise InputError(f"{field}.{missing[0]}", None, f"missing (a {kind} needs {', '.join(positional)})")
    try:
        return make(*(table[k] for k in positional), **{k: table[k] for k in keywords if k in table})
    except TypeError as exc:
        raise InputError(field, table, f"bad arguments for {kind} ({exc})") from None
