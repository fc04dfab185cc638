"""The operating envelope: where a design's loop runs, and its linearised loops there, vectorised over the points.

A design's loop is linearised at rest by :mod:`ehss_design.analysis.closed_loop`;
along a scenario the plant's small-signal gains change. The valve gain
``dQ/du = k_t sqrt(P_s - sign(u) P_L)`` (eq 3) rises when the valve opens
against the load, the flow-pressure coefficient ``dQ/dP_L`` (damping) falls
as ``|u|`` does, and the perturbation ``delta(t)`` of Section 4 scales both.
The envelope (:func:`operating_envelope`) is the set of points

* **at rest** under ``[analysis] load``, with the valve opening in **both
  directions** (``u -> 0+`` and ``u -> 0-``: under a load the two differ), at
  mid-stroke and at the stroke ends ``x_p = +-stroke/2`` (where chamber volumes
  differ in a plant model that has them; the lumped model of eqs 1-3 gives
  the same loop there);
* **along each scenario**: ``SAMPLES_PER_SCENARIO`` times of the reference (a
  prime number, so that periodic references are not sampled at the same
  phase each period), where the plant follows the reference exactly:
  ``x_p = x_d``, ``v = dx_d``, the load pressure from eq (1),
  ``P_L = (m ddx_d + B dx_d + f_d)/A``, its rate, and the valve command that
  gives that rate in eq (2) (from the plant's right-hand side itself, which
  is affine in ``u`` on each side of ``u = 0``); at every reversal of the
  command the point where ``u = 0`` is found by bisection and taken in both
  valve directions;
* for every **corner of** ``[uncertainty]`` (each uncertain parameter at
  ``nominal (1 +- p)`` for ``uniform:p``, ``nominal +- 3 sd`` for a normal
  distribution; the controller keeps its nominal model).

At each point the plant is linearised by differences of
:func:`ehss_design.model.plant.plant_derivatives` (the one source of the
plant's equations): central in the states, one-sided in ``u`` in the valve
direction of the point (the flow is linear in ``u`` on each side). Points
whose linearisation repeats one already kept (to 1e-9) are kept once.
"""

import dataclasses
import functools
import itertools
import math

import numpy as np

from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.uncertainty import Uncertainty
from ehss_design.results import Result, attached

__all__ = ["SAMPLES_PER_SCENARIO", "NORMAL_CORNER_SD", "MAX_CORNER_PARAMETERS", "OperatingEnvelope",
           "operating_envelope", "plant_linearisation", "required_command", "EnvelopeLoops", "grid_margins"]

#: Reference samples per scenario (prime: a periodic reference is not sampled at one phase per period).
SAMPLES_PER_SCENARIO = 97
#: A normal distribution's corners, in standard deviations from the nominal value.
NORMAL_CORNER_SD = 3.0
#: Up to this many uncertain parameters every corner (2^k) is taken; beyond, one parameter at a time (2k).
MAX_CORNER_PARAMETERS = 6
#: Relative step of the state differences.
STEP = 1e-6


def _rhs(plant, R1, x_p, v, P_L, u, f_d, delta):
    p = plant
    return plant_equations.plant_derivatives(x_p, v, P_L, u, f_d, delta, p.m, p.A, p.B, p.beta_e, p.V_t, p.C_t,
                                             p.k_t, p.P_s, R1)


def _state_scales(plant):
    """Natural sizes of ``x_p, v, P_L``: the stroke, the no-load velocity at 1 V, the supply pressure."""
    return np.array([plant.stroke, plant.k_t * math.sqrt(plant.P_s) / plant.A, plant.P_s])


def plant_linearisation(plant, x_p, v, P_L, u, f_d, delta, direction):
    """``(A, B)`` of the plant's eqs (1)-(3) at a point: ``d(x_p, v, P_L)/dt ~ A dx + B du``.

    ``direction`` (+1 or -1) is the valve opening the derivative in ``u`` is
    taken along (one-sided from ``u``: the flow of eq 3 is linear in ``u`` on
    each side of ``u = 0``). The state derivatives are central differences
    with steps ``STEP`` times the states' natural sizes.
    """
    R1 = jerk_coefficients(plant).R1
    x = np.array([x_p, v, P_L], dtype=float)
    steps = STEP * np.maximum(_state_scales(plant), np.abs(x))
    A = np.empty((3, 3))
    for j in range(3):
        up, down = x.copy(), x.copy()
        up[j] += steps[j]
        down[j] -= steps[j]
        A[:, j] = (np.array(_rhs(plant, R1, *up, u, f_d, delta)) - np.array(_rhs(plant, R1, *down, u, f_d, delta))
                   ) / (2 * steps[j])
    du = direction * STEP * max(abs(u), 1.0)
    B = (np.array(_rhs(plant, R1, *x, u + du, f_d, delta)) - np.array(_rhs(plant, R1, *x, u, f_d, delta))) / du
    return A, B


def _output_matrix(plant):
    """``y = [x1, x2, x3] = C [x_p, v, P_L]`` (eq 1's acceleration, linear in the states)."""
    acc = [plant_equations.plant_acceleration(*e, 0.0, plant.m, plant.A, plant.B) for e in ((1.0, 0.0), (0.0, 1.0))]
    return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, acc[0], acc[1]]])


def required_command(plant, x_p, v, P_L, dP_L, f_d, delta):
    """The valve command ``u`` [V] that gives ``dP_L/dt = dP_L`` at the point (eq 2), or ``nan`` when none can.

    ``dP_L/dt`` is affine in ``u`` on each side of ``u = 0`` (eq 3), so the
    command is ``(dP_L - r(0)) / slope`` with the slope of the side it falls on;
    a side whose orifice has no pressure drop (``P_s - sign(u) P_L <= 0``)
    has slope 0 and no command.
    """
    R1 = jerk_coefficients(plant).R1
    at_zero = _rhs(plant, R1, x_p, v, P_L, 0.0, f_d, delta)[2]
    need = dP_L - at_zero
    if need == 0.0:
        return 0.0
    side = 1.0 if need > 0 else -1.0
    slope = (_rhs(plant, R1, x_p, v, P_L, side, f_d, delta)[2] - at_zero) * side
    return need / slope if slope > 0 else math.nan


def _corners(design) -> list:
    """``[(label, plant)]``: the nominal plant, then the corners of ``[uncertainty]``."""
    table = {k: v for k, v in design.table("uncertainty").items() if v is not None}
    nominal = design.plant
    out = [({}, nominal)]
    dists = Uncertainty.from_table(table).distributions
    if not dists:
        return out
    ranges = []
    for d in dists:
        value = getattr(nominal, d.parameter)
        spread = d.spread / 100.0 * value if d.relative else d.spread
        if d.kind == "normal":
            spread *= NORMAL_CORNER_SD
        low = max(value - spread, value * 1e-3)
        ranges.append((d.parameter, (low, value + spread)))
    if len(ranges) <= MAX_CORNER_PARAMETERS:
        combos = [dict(zip([r[0] for r in ranges], vals)) for vals in itertools.product(*[r[1] for r in ranges])]
    else:
        combos = [{name: v} for name, pair in ranges for v in pair]
    for values in combos:
        try:
            out.append((values, nominal.replace(**values)))
        except InputError:
            continue    # a corner outside a parameter's admissible range is no plant
    return out


@dataclasses.dataclass(frozen=True)
class OperatingEnvelope(Result):
    """The operating points of a design and the linearised plant at each (see the module docstring).

    Attributes
    ----------
    points : list of dict
        Per point: ``kind`` (``rest`` or ``scenario``), ``scenario`` (None at
        rest), ``time`` [s], ``x_p`` [m], ``v`` [m/s], ``P_L`` [Pa], ``f_d`` [N],
        ``delta`` [-], ``u`` [V], ``valve_direction`` (+1: ``u > 0`` side, -1),
        ``uncertainty`` (the corner's parameter values; empty: nominal).
    rest : list of int
        Indices of the points at rest (mid-stroke, nominal plant).
    infeasible : list of dict
        Scenario samples the plant cannot follow at any command (``|P_L| >= P_s``
        on the side the flow needs): ``scenario``, ``time``, ``P_L``, ``uncertainty``.
    peak_command : dict
        Scenario name -> largest ``|u|`` [V] the reference needs (nominal plant).
    samples_per_scenario : int
    corners : int
        Plants: the nominal one and the corners of ``[uncertainty]``.
    A, B : numpy.ndarray
        ``(N, 3, 3)``, ``(N, 3)``: the linearised plant per point (not serialised).
    C : numpy.ndarray
        ``(N, 3, 3)``: the measured outputs ``x1, x2, x3`` from the states (not serialised).
    """

    points: list
    rest: list
    infeasible: list
    peak_command: dict
    samples_per_scenario: int
    corners: int
    A: object = attached()
    B: object = attached()
    C: object = attached()

    def point(self, i) -> dict:
        """Point ``i`` with its index."""
        return dict(self.points[int(i)], index=int(i))


def _scenario_samples(plant, scenario, duration, samples):
    """Reference samples of one scenario: ``[((time, x_p, v, P_L, f_d, delta, u), directions)]`` and the infeasible ones."""

    def states(times):
        xd, dxd, ddxd, dddxd, _, f_d, df_d, delta = scenario.signals(times)
        P_L = (plant.m * ddxd + plant.B * dxd + f_d) / plant.A
        dP_L = (plant.m * dddxd + plant.B * ddxd + df_d) / plant.A
        u = np.array([required_command(plant, *args) for args in zip(xd, dxd, P_L, dP_L, f_d, delta)])
        return np.array([times, xd, dxd, P_L, f_d, delta, u]).T

    rows = states(np.linspace(0.0, duration, samples))
    u = rows[:, 6]
    ok = np.isfinite(u)
    out = [(tuple(map(float, r)), (1.0 if r[6] >= 0 else -1.0,)) for r in rows[ok]]
    flips = np.nonzero(ok[:-1] & ok[1:] & (u[:-1] * u[1:] < 0))[0]
    if flips.size:                       # each reversal u = 0, by bisection on the command's sign
        lo, hi, sign = rows[flips, 0], rows[flips + 1, 0], np.sign(u[flips])
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            same = states(mid)[:, 6] * sign > 0
            lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
        for r in states(0.5 * (lo + hi)):
            out.append(((*map(float, r[:6]), 0.0), (1.0, -1.0)))
    return out, [tuple(map(float, r)) for r in rows[~ok]]


@functools.lru_cache(maxsize=16)
def _envelope_cached(design, samples):
    points, A, B, C, infeasible, peak = [], [], [], [], [], {}
    corners = _corners(design)
    load = design.table("analysis")["load"]
    seen = {}

    def add(plant, label, record, direction):
        a, b = plant_linearisation(plant, record["x_p"], record["v"], record["P_L"], record["u"], record["f_d"],
                                   record["delta"], direction)
        c = _output_matrix(plant)
        signature = np.concatenate([a.ravel(), b, c.ravel()])
        scale = np.where(signature == 0, 1.0, np.abs(signature))
        key = tuple(np.round(np.log(scale) * 1e8).astype(np.int64)) + tuple(np.sign(signature).astype(int))
        if key in seen:
            return seen[key]
        seen[key] = len(points)
        points.append(dict(record, valve_direction=int(direction), uncertainty=dict(label)))
        A.append(a)
        B.append(b)
        C.append(c)
        return seen[key]

    rest = []
    for label, plant in corners:
        P0 = plant_equations.load_pressure_at_rest(load, plant.A)
        for x_p in (0.0, -plant.stroke / 2, plant.stroke / 2):
            for direction in (1.0, -1.0):
                i = add(plant, label, {"kind": "rest", "scenario": None, "time": None, "x_p": x_p, "v": 0.0,
                                       "P_L": P0, "f_d": load, "delta": 0.0, "u": 0.0}, direction)
                if not label and x_p == 0.0:
                    rest.append(i)
        for scenario in design.scenarios:
            duration = scenario.duration or design.table("simulation")["duration"]
            rows, bad = _scenario_samples(plant, scenario, duration, samples)
            infeasible += [{"scenario": scenario.name, "time": r[0], "P_L": r[3], "uncertainty": dict(label)}
                           for r in bad]
            if not label:
                peak[scenario.name] = max((abs(r[6]) for r, _ in rows), default=math.nan) if not bad else math.inf
            for row, directions in rows:
                t, x_p, v, P_L, f_d, delta, u = row
                for direction in directions:
                    add(plant, label, {"kind": "scenario", "scenario": scenario.name, "time": t, "x_p": x_p,
                                       "v": v, "P_L": P_L, "f_d": f_d, "delta": delta, "u": u}, direction)
    return OperatingEnvelope(points=points, rest=sorted(set(rest)), infeasible=infeasible, peak_command=peak,
                             samples_per_scenario=samples, corners=len(corners), A=np.array(A), B=np.array(B),
                             C=np.array(C))


def operating_envelope(design, samples: int = SAMPLES_PER_SCENARIO) -> OperatingEnvelope:
    """The :class:`OperatingEnvelope` of ``design`` (cached per design)."""
    return _envelope_cached(design, int(samples))


# ----------------------------------------------------------------------------- loops at the points

class EnvelopeLoops:
    """One linear controller around the linearised plant at every point of an envelope, as stacked matrices.

    The controller is its exact linear part
    (:func:`ehss_design.design.registry.linear_part`) with its own command fed
    back (as in :mod:`ehss_design.design.loops`): from the measurements ``y`` to
    the command ``u``, ``dz = Ak z + Bk y``, ``u = Ck z + Dk y`` (references
    zero: deviations). The loop is broken at the plant input: ``L = -K P``
    (negative feedback, as :func:`ehss_design.analysis.margins.loop_margins`).

    Parameters
    ----------
    design : Design
    controller : str or Controller
    envelope : OperatingEnvelope, optional
        Default :func:`operating_envelope` of ``design``.

    Raises
    ------
    ehss_design.design.registry.NotLinear
        For a controller whose equations are not linear.
    """

    def __init__(self, design, controller, envelope=None):
        from ehss_design.design import registry

        self.controller = registry.get(controller)
        self.design = design
        self.envelope = operating_envelope(design) if envelope is None else envelope
        self.linear = registry.linear_part(self.controller.name, design.gains(self.controller), design.nominal_model)
        lin = self.linear
        ny = len(registry.MEASUREMENTS)
        By, Bu = lin.B[:, :ny], lin.B[:, -1:]
        Cu, Dy = lin.C[:1], lin.D[:1, :ny]
        self.Ak, self.Bk, self.Ck, self.Dk = lin.A + Bu @ Cu, By + Bu @ Dy, Cu, Dy

    @property
    def size(self) -> int:
        """Number of operating points."""
        return len(self.envelope.points)

    def closed_matrices(self, lag: float = 0.0, index=None) -> np.ndarray:
        """State matrices of the continuous closed loops ``[x_plant; z (; q)]`` per point, ``(N, n, n)``.

        With ``lag > 0`` a first-order lag ``dq/dt = (u - q)/lag`` sits between
        the controller's command and the valve.
        """
        e = self.envelope
        idx = slice(None) if index is None else np.asarray(index)
        A, B, C = e.A[idx], e.B[idx][:, :, None], e.C[idx]
        n, nz = 3, self.Ak.shape[0]
        N = A.shape[0]
        Ak = np.broadcast_to(self.Ak, (N, nz, nz))
        BkC = self.Bk[None] @ C
        DkC = self.Dk[None] @ C
        Ck = np.broadcast_to(self.Ck, (N, 1, nz))
        if lag <= 0.0:
            top = np.concatenate([A + B @ DkC, B @ Ck], axis=2)
            bottom = np.concatenate([BkC, Ak], axis=2)
            return np.concatenate([top, bottom], axis=1)
        zeros = np.zeros
        row1 = np.concatenate([A, zeros((N, n, nz)), B], axis=2)
        row2 = np.concatenate([BkC, Ak, zeros((N, nz, 1))], axis=2)
        row3 = np.concatenate([DkC / lag, Ck / lag, np.full((N, 1, 1), -1.0 / lag)], axis=2)
        return np.concatenate([row1, row2, row3], axis=1)

    def spectral_abscissa(self, lag: float = 0.0, index=None) -> np.ndarray:
        """Largest real part of the closed-loop eigenvalues per point [1/s] (< 0: stable)."""
        return np.linalg.eigvals(self.closed_matrices(lag, index)).real.max(axis=1)

    def loop_response(self, omega, index=None) -> np.ndarray:
        """``L(j w)`` per point, ``(N, len(omega))``."""
        e = self.envelope
        idx = slice(None) if index is None else np.asarray(index)
        w = np.asarray(omega, dtype=float)
        s = 1j * w
        nz = self.Ak.shape[0]
        K = (np.linalg.solve(s[:, None, None] * np.eye(nz) - self.Ak[None], np.broadcast_to(
            self.Bk.astype(complex), (w.size, nz, 3))) if nz else np.zeros((w.size, 0, 3)))
        K = (self.Ck[None] @ K)[:, 0, :] + self.Dk[0][None, :]                       # (W, 3)
        lam, V = np.linalg.eig(e.A[idx])                                              # (N, 3), (N, 3, 3)
        left = e.C[idx] @ V                                                           # (N, 3, 3)
        right = np.linalg.solve(V, e.B[idx][:, :, None].astype(complex))[:, :, 0]     # (N, 3)
        KV = np.einsum("wi,nik->nwk", K, left)                                        # K C V
        return -np.einsum("nwk,nwk->nw", KV * right[:, None, :], 1.0 / (s[None, :, None] - lam[:, None, :]))


def _crossings(x, y):
    """Indices ``k`` where ``y`` changes sign between ``k`` and ``k + 1`` and the linear-interpolation fraction."""
    k = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return k, y[k] / (y[k] - y[k + 1])


def grid_margins(L, omega) -> dict:
    """Margins of one loop from ``L(j w)`` on a dense grid (interpolated crossings), as :class:`~ehss_design.analysis.margins.LoopMargins` names them.

    ``phase_margin_deg`` (smallest ``|PM|`` over the gain crossovers),
    ``gain_crossover_frequency``, ``gain_margin`` (the phase crossover with
    the smallest ``|log gm|``), ``delay_margin_s``, ``sensitivity_peak`` (``max
    1/|1 + L|``), ``disk_margin`` (``min 2|1 + L|/|1 - L|``) and its
    ``disk_gain_margin`` ``(2 + a)/(2 - a)`` and ``disk_phase_margin_deg``
    ``2 atan(a/2)``.
    """
    w = np.asarray(omega, dtype=float)
    lw = np.log(w)
    mag = np.log(np.abs(L))
    k, f = _crossings(lw, mag)
    pms, wgc = [], []
    for kk, ff in zip(k, f):
        wc = math.exp(lw[kk] + ff * (lw[kk + 1] - lw[kk]))
        phase = np.unwrap(np.angle(L[kk:kk + 2]))
        angle = math.degrees(phase[0] + ff * (phase[1] - phase[0]))
        pms.append((angle + 360.0) % 360.0 - 180.0)
        wgc.append(wc)
    k2, f2 = _crossings(lw, L.imag)
    gms = []
    for kk, ff in zip(k2, f2):
        re = L.real[kk] + ff * (L.real[kk + 1] - L.real[kk])
        if re < 0:
            gms.append(-1.0 / re)
    i_pm = int(np.argmin(np.abs(pms))) if pms else None
    delays = [math.radians(pm % 360.0) / wc for pm, wc in zip(pms, wgc)]
    dm = float(np.min(2.0 * np.abs(1.0 + L) / np.abs(1.0 - L)))
    return {
        "phase_margin_deg": float(pms[i_pm]) if pms else math.inf,
        "gain_crossover_frequency": float(wgc[i_pm]) if pms else math.nan,
        "gain_margin": float(min(gms, key=lambda g: abs(math.log(g)))) if gms else math.inf,
        "delay_margin_s": float(min(delays)) if delays else math.inf,
        "sensitivity_peak": float(np.max(1.0 / np.abs(1.0 + L))),
        "disk_margin": dm,
        "disk_gain_margin": (2.0 + dm) / (2.0 - dm) if dm < 2.0 else math.inf,
        "disk_phase_margin_deg": math.degrees(2.0 * math.atan(dm / 2.0)),
    }
