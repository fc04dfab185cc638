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

A design with an ``[actuator]`` other than the paper's model gets the same
kinds of points on that model (:func:`_actuator_envelope`): at rest at
mid-stroke and at the stroke ends, along each scenario at the reference's
quasi-static operating point (:func:`quasi_static_state`: steady flows
through the chambers, the valve at rest at its opening), both valve
directions, every corner; each linearised exactly from the model's one
definition (:func:`ehss_design.model.actuators.linearize`), in scaled states
and with the modes the command cannot reach (a pressure level behind a
centred valve) replaced by decoupled fast ones.
"""

import collections
import dataclasses
import itertools
import math

import numpy as np

from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.actuators import PADE_ORDER
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.uncertainty import Uncertainty
from ehss_design.results import Result, attached

__all__ = ["SAMPLES_PER_SCENARIO", "NORMAL_CORNER_SD", "MAX_CORNER_PARAMETERS", "OperatingEnvelope",
           "operating_envelope", "plant_linearisation", "required_command", "EnvelopeLoops", "grid_margins", "grid_margins_many"]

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
    """``[(label, plant)]``: the plant the loop is verified on, then the corners of ``[uncertainty]`` around it."""
    table = {k: v for k, v in design.table("uncertainty").items() if v is not None}
    nominal = design.true_plant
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
        Scenario samples at which the plant has no quasi-static state at any command:
        ``scenario``, ``time``, ``P_L``, ``uncertainty``, ``cause`` (``"capacity"``: ``|P_L| >= P_s``
        on the side the flow needs, or a chamber below tank pressure; ``"leakage"``: the
        leakage reverses the valve's opening there, see ``_quasi_static_retry``).
    peak_command : dict
        Scenario name -> largest ``|u|`` [V] the reference needs (nominal plant).
    samples_per_scenario : int
    corners : int
        Plants: the nominal one and the corners of ``[uncertainty]``.
    A, B : numpy.ndarray
        ``(N, n, n)``, ``(N, n)``: the linearised plant per point (not serialised); ``n = 3``
        (``x_p, v, P_L``) for the paper's model, the actuator model's state count otherwise.
    C : numpy.ndarray
        ``(N, 3, n)``: the measured outputs ``x1, x2, x3`` from the states (not serialised).
    state_scales : numpy.ndarray
        ``(n,)``: natural sizes of the states of ``A``, ``B``, ``C`` (the sampled check
        exponentiates in scaled states).
    resonance : dict
        Plant state matrices (without the valve's states) at rest at mid-stroke (``"mid"``)
        and at the stroke ends (``"ends"``, ``x_p = -stroke/2, +stroke/2``), for the
        hydraulic natural frequency.
    actuator : str
        The plant model the points are linearised on.
    transport_delay : float
        The valve's transport delay ``tau_d`` [s] (``[valve] transport_delay``; not serialised): ``A``, ``B``,
        ``C`` have its Pade approximant's states (last, after the reduced plant's: ``undelayed`` in front of them).
    undelayed : tuple or None
        ``(A, B, C)`` of the same points without the delay's Pade states (in scaled states, like ``A``;
        not serialised), for the sampled-data check, which discretises the delay exactly
        (:class:`~ehss_design.analysis.sampled.EnvelopeSampled`); None without a delay.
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
    state_scales: object = attached()
    resonance: object = attached()
    actuator: str = "paper"
    transport_delay: float = attached(0.0)
    undelayed: object = attached()

    def point(self, i) -> dict:
        """Point ``i`` with its index."""
        return dict(self.points[int(i)], index=int(i))


def _scenario_samples(plant, scenario, duration, samples):
    """Reference samples of one scenario: ``[((time, x_p, v, P_L, f_d, delta, u), directions)]`` and the infeasible ones."""

    def states(times):
        x_d, dx_d, ddx_d, dddx_d, _, f_d, df_d, delta = scenario.signals(times)
        P_L = (plant.m * ddx_d + plant.B * dx_d + f_d) / plant.A
        dP_L = (plant.m * dddx_d + plant.B * ddx_d + df_d) / plant.A
        u = np.array([required_command(plant, *args) for args in zip(x_d, dx_d, P_L, dP_L, f_d, delta)])
        return np.array([times, x_d, dx_d, P_L, f_d, delta, u]).T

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


class _Points:
    """The envelope's points and their linearised plants; a linearisation already kept (to 1e-8 in
    log magnitude, same signs) is kept once, under the first point that gave it."""

    def __init__(self):
        self.points, self.A, self.B, self.C, self.extra, self._seen = [], [], [], [], [], {}

    def add(self, point, a, b, c, extra=None) -> int:
        """Index of ``(a, b, c)`` among the kept points (``point`` and ``extra`` are kept with it when it is new)."""
        signature = np.concatenate([a.ravel(), b, c.ravel()])
        size = np.where(signature == 0, 1.0, np.abs(signature))
        key = tuple(np.round(np.log(size) * 1e8).astype(np.int64)) + tuple(np.sign(signature).astype(int))
        if key not in self._seen:
            self._seen[key] = len(self.points)
            self.points.append(point)
            self.A.append(a)
            self.B.append(b)
            self.C.append(c)
            self.extra.append(extra)
        return self._seen[key]


#: The design-file tables an envelope is computed from (the controller's tables do not move it).
_ENVELOPE_TABLES = ("plant", "true_plant", "simulation", "analysis", "uncertainty", "actuator", "valve", "cylinder",
                    "friction", "load", "sensors")
_ENVELOPES = collections.OrderedDict()
_ENVELOPES_KEPT = 16


def _envelope_key(design, samples) -> str:
    """What an envelope depends on: the plant's tables, the scenarios (sized from a bandwidth when not given), plug-ins."""
    tables = {name: design.tables.get(name) for name in _ENVELOPE_TABLES}
    return repr((sorted(tables.items()), design.tables["design"].get("plugins"), design.scenarios, samples))


def _envelope_cached(design, samples):
    key = _envelope_key(design, samples)
    if key in _ENVELOPES:
        _ENVELOPES.move_to_end(key)
        return _ENVELOPES[key]
    envelope = _envelope(design, samples)
    _ENVELOPES[key] = envelope
    while len(_ENVELOPES) > _ENVELOPES_KEPT:
        _ENVELOPES.popitem(last=False)
    return envelope


def _envelope(design, samples):
    if not design.actuator.is_paper:
        return _actuator_envelope(design, samples)
    kept, infeasible, peak = _Points(), [], {}
    corners = _corners(design)
    load = design.table("analysis")["load"]

    def add(plant, label, record, direction):
        a, b = plant_linearisation(plant, record["x_p"], record["v"], record["P_L"], record["u"], record["f_d"],
                                   record["delta"], direction)
        return kept.add(dict(record, valve_direction=int(direction), uncertainty=dict(label)), a, b,
                        _output_matrix(plant))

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
            infeasible += [{"scenario": scenario.name, "time": r[0], "P_L": r[3], "uncertainty": dict(label),
                           "cause": "capacity"}
                           for r in bad]
            if not label:
                peak[scenario.name] = max((abs(r[6]) for r, _ in rows), default=math.nan) if not bad else math.inf
            for row, directions in rows:
                t, x_p, v, P_L, f_d, delta, u = row
                for direction in directions:
                    add(plant, label, {"kind": "scenario", "scenario": scenario.name, "time": t, "x_p": x_p,
                                       "v": v, "P_L": P_L, "f_d": f_d, "delta": delta, "u": u}, direction)
    p = design.true_plant
    P0 = plant_equations.load_pressure_at_rest(load, p.A)
    ends = [plant_linearisation(p, x, 0.0, P0, 0.0, load, 0.0, 1.0)[0] for x in (-p.stroke / 2, p.stroke / 2)]
    return OperatingEnvelope(points=kept.points, rest=sorted(set(rest)), infeasible=infeasible, peak_command=peak,
                             samples_per_scenario=samples, corners=len(corners), A=np.array(kept.A),
                             B=np.array(kept.B), C=np.array(kept.C), state_scales=_state_scales(design.plant),
                             resonance={"mid": kept.A[rest[0]], "ends": ends})


# ----------------------------------------------------------------------------- an actuator model's envelope

#: The spool opening [V] at which a point "at zero opening" is linearised in one valve direction.
VALVE_OPENING_EPS = 1e-9
#: Newton iterations of the quasi-static operating point, and its residual tolerance (scaled).
QUASI_STATIC_ITERATIONS = 60
QUASI_STATIC_TOLERANCE = 1e-9
#: Relative size (in scaled states) below which a direction counts as out of the command's reach (as in
#: the sampled check at rest, :func:`ehss_design.analysis.sampled.sampled_loop`): larger values drop the
#: piston position of a stiff actuator, whose Krylov vectors are dominated by the fast valve modes.
CONTROLLABLE_RTOL = 1e-9
#: Valve state units: their states are left out of the hydraulic natural frequency.
_VALVE_UNITS = ("V", "V/s")


def _actuator_scales(actuator, plant) -> np.ndarray:
    """Natural sizes of an actuator model's states, by unit (stroke, no-load velocity at 1 V, supply pressure, 1 V)."""
    sizes = {"m": plant.stroke, "m/s": plant.k_t * math.sqrt(plant.P_s) / plant.A, "Pa": plant.P_s, "V": 1.0}
    rates = [abs(z) for z in np.linalg.eigvals(_actuator_linear(actuator, actuator.initial_state(0.0), 0.0, 0.0)[0])]
    sizes["V/s"] = max(rates + [1.0])                      # a spool velocity: 1 V over the fastest mode's time
    units = [state.unit for state in actuator.model.states] + ["V"] * (PADE_ORDER if actuator.transport_delay else 0) \
        + list(actuator.sensor_filter.units)
    return np.array([sizes.get(unit, 1.0) for unit in units])


def _actuator_linear(actuator, x, u, f_d):
    """``(A, b, C)`` of ``actuator`` and its sensors at the model state ``x``: the state matrix, the command
    column, the rows of the ``x1, x2, x3`` the controller reads (through the sensor filter, whose states follow
    the model's; :class:`~ehss_design.model.sensors.SensorFilter`)."""
    from ehss_design.model import actuators as models

    lin = models.linearize(actuator, x, u, f_d)
    rows = [0, 1, 4 if actuator.acceleration_from_pressures else 2]    # the raw x3: true or from pressures
    A, b, C = np.asarray(lin.A, float), np.asarray(lin.B, float)[:, 0], np.asarray(lin.C, float)[rows]
    delay = actuator.delay_state_space()
    if delay is not None:                # the transport delay's Pade approximant before the valve: states last
        Ad, Bd, Cd, Dd = delay
        nd = Ad.shape[0]
        A = np.block([[A, b[:, None] @ Cd], [np.zeros((nd, A.shape[0])), Ad]])
        b, C = np.concatenate([b * Dd[0, 0], Bd[:, 0]]), np.hstack([C, np.zeros((3, nd))])
    sensors = actuator.sensor_filter
    if sensors.direct:
        return A, b, C
    n, ns = A.shape[0], sensors.n_states
    As, Bs, Cs, Ds = (np.asarray(M, float).reshape(shape) for M, shape in
                      ((sensors.A, (ns, ns)), (sensors.B, (ns, 3)), (sensors.C, (3, ns)), (sensors.D, (3, 3))))
    return (np.block([[A, np.zeros((n, ns))], [Bs @ C, As]]), np.concatenate([b, np.zeros(ns)]),
            np.hstack([Ds @ C, Cs]))


def _with_pade(A, b, C, delay):
    """``(A, b, C)`` driven through the transport delay's Pade approximant ``delay = (Ad, Bd, Cd, Dd)``: its states last."""
    Ad, Bd, Cd, Dd = (np.asarray(M, dtype=float) for M in delay)
    n, nd = A.shape[0], Ad.shape[0]
    return (np.block([[A, b[:, None] @ Cd], [np.zeros((nd, n)), Ad]]), np.concatenate([b * Dd[0, 0], Bd[:, 0]]),
            np.hstack([C, np.zeros((C.shape[0], nd))]))


def _valve_states(actuator) -> list:
    return [i for i, state in enumerate(actuator.model.states) if state.unit in _VALVE_UNITS]


def quasi_static_state(actuator, x_p, v, a, f_d, delta, guess, scales):
    """The state and command at which ``actuator`` moves at ``x_p, v`` with acceleration ``a``, or None.

    The mechanical states are the reference's; the others (chamber pressures, the
    valve's states) and the command ``u`` solve ``dz/dt = 0`` for every other
    state ``z`` and the measured acceleration ``x3 = a``: steady flow continuity
    through each chamber (the compressibility flows ``V/beta dP/dt`` are neglected)
    and a valve at rest at its opening. Newton steps with the model's exact
    Jacobian (:func:`ehss_design.model.actuators.linearize`), of minimum norm in
    scaled unknowns, so that a level the equations leave free (the pressure level
    behind a centred valve) stays at the guess's. Returns ``(x, u)`` or None when
    no state between tank and supply pressure does it.
    """
    from ehss_design.model import actuators as models

    n = len(guess)
    x = np.array(guess, dtype=float)
    x[0], x[1] = x_p, v
    valve = _valve_states(actuator)
    u = float(x[valve[0]]) if valve else 0.0
    size = np.concatenate([scales[2:n], [1.0]])   # the model's states (not the delay's or the sensors')
    pressure = [i for i, state in enumerate(actuator.model.states) if state.unit == "Pa"]
    supply = getattr(actuator.parameters, "P_s", math.inf)
    tank = getattr(actuator.parameters, "P_t", 0.0)
    inside = 1e-9 * (supply - tank) if math.isfinite(supply) else 0.0

    def residual_at(x, u):
        rates = np.array(actuator.derivatives(x, u, f_d, delta))
        return np.concatenate([rates[2:], [actuator.outputs(x, f_d)[2] - a]])

    try:
        residual = residual_at(x, u)
        for _ in range(QUASI_STATIC_ITERATIONS):
            lin = models.linearize(actuator, x, u, f_d)
            A, b, C = np.asarray(lin.A, float), np.asarray(lin.B, float)[:, 0], np.asarray(lin.C, float)[2]
            J = np.zeros((n - 1, n - 1))
            J[:n - 2, :n - 2], J[:n - 2, n - 2] = A[2:, 2:], b[2:]
            J[n - 2, :n - 2] = C[2:]
            Js = J * size[None, :]
            norms = np.linalg.norm(Js, axis=1)
            norms[norms == 0] = 1.0
            error = float(np.max(np.abs(residual) / norms))
            if error < QUASI_STATIC_TOLERANCE:
                return x, u
            step = np.linalg.lstsq(Js / norms[:, None], -residual / norms, rcond=1e-10)[0] * size
            for _ in range(30):                   # damped: a step that does not reduce the residual is halved
                trial, trial_u = x.copy(), u + step[n - 2]
                trial[2:] += step[:n - 2]
                if math.isfinite(supply):         # the orifice laws hold between tank and supply pressure
                    trial[pressure] = np.clip(trial[pressure], tank + inside, supply - inside)
                trial_residual = residual_at(trial, trial_u)
                if np.max(np.abs(trial_residual) / norms) < error:
                    break
                step = step / 2.0
            else:
                return None
            x, u, residual = trial, trial_u, trial_residual
    except (ZeroDivisionError, ValueError, OverflowError):
        return None
    return None


#: The leakage coefficients of a plant model (``_quasi_static_retry`` sets them to zero).
_LEAKAGE_PARAMETERS = ("C_i", "C_e")


def _quasi_static_retry(actuator, motion, rest, scales):
    """``(found, cause)``: the quasi-static state from the motion's leak-free state, or None and why there is none.

    Newton from the previous sample stalls where the opening changes sign; it is
    restarted from the state of the same motion without leakage. That failing too,
    the cause is ``"leakage"`` when the motion has a leak-free state, else ``"capacity"``.
    With leakage, the flow the valve must give chamber 1, ``A1 v + C_i (P1 - P2) + C_e P1``,
    and the flow it must take from chamber 2, ``A2 v + C_i (P1 - P2) - C_e P2``, can have
    opposite signs (a single-rod cylinder at low speed): no valve opening gives both. That
    is no lack of flow or force.
    """
    names = actuator.parameters._fields
    leaks = {k: 0.0 for k in _LEAKAGE_PARAMETERS if k in names and getattr(actuator.parameters, k)}
    tight = None
    if leaks:
        tight = quasi_static_state(dataclasses.replace(actuator, parameters=actuator.parameters._replace(**leaks)),
                                   *motion, rest, scales)
    if tight is None:
        return None, "capacity"
    found = quasi_static_state(actuator, *motion, tight[0], scales)
    return (found, None) if found is not None else (None, "leakage")


def _controllable_padded(A, b, C, scales):
    """``(A, b, C)`` in scaled states with the modes the command does not reach replaced by decoupled fast ones.

    A two-chamber cylinder behind a centred valve has a pressure level no flow
    changes at rest (an eigenvalue at zero that no controller moves, on the unit
    circle of every sampled loop): the loop's stability is that of the part the
    command reaches (:func:`ehss_design.analysis.linearize.controllable_part`).
    The other modes are replaced by decoupled modes at ten times the fastest,
    so that every point keeps ``n`` states (they move no margin and no limit).
    """
    import control

    from ehss_design.analysis.linearize import controllable_part

    As = A * scales[None, :] / scales[:, None]
    bs = b / scales
    Cs = C * scales[None, :]
    n = As.shape[0]
    part = controllable_part(control.ss(As, bs[:, None], Cs, np.zeros((3, 1))), rtol=CONTROLLABLE_RTOL)
    r = part.nstates
    if r == n:
        return As, bs, Cs
    fast = 10.0 * max(float(np.max(np.abs(np.linalg.eigvals(part.A)))) if r else 0.0, 1.0)
    Ap = -fast * np.eye(n)
    Ap[:r, :r] = part.A
    bp = np.zeros(n)
    bp[:r] = np.asarray(part.B)[:, 0]
    Cp = np.zeros((3, n))
    Cp[:, :r] = part.C
    return Ap, bp, Cp


def _actuator_envelope(design, samples):
    """:class:`OperatingEnvelope` of a design whose ``[actuator]`` is not the paper's model.

    The points of the module docstring, on the actuator model: at rest
    (mid-stroke and the stroke ends, the valve opening ``+-VALVE_OPENING_EPS``
    in both directions) and along each scenario at the reference's
    quasi-static operating points (:func:`quasi_static_state`; where the valve
    opening changes sign between two samples, the earlier one is taken in both
    directions), for the nominal plant and every corner of ``[uncertainty]``.
    Each is linearised exactly (sympy Jacobians of the model's one definition).
    """
    from ehss_design.model import actuators as models

    corners = _corners(design)
    load = design.table("analysis")["load"]
    base = design.actuator
    delayed = base.transport_delay > 0.0   # the points and their scales are those of the undelayed actuator
    scales = _actuator_scales(dataclasses.replace(base, transport_delay=0.0) if delayed else base, design.plant)
    scales_undelayed = scales
    valve = _valve_states(base)
    kept, infeasible, peak, rest = _Points(), [], {}, []
    resonance = {}

    def add(actuator, label, record, x, u, direction):
        x = np.array(x, dtype=float)
        if abs(u) < VALVE_OPENING_EPS:
            u = direction * VALVE_OPENING_EPS
            for i in valve[:1]:
                x[i] = u
        if delayed:      # the part the command reaches, then the delay's Pade states before it (reduced first: the
            extra = _controllable_padded(*_actuator_linear(dataclasses.replace(actuator, transport_delay=0.0), x, u,
                                                           record["f_d"]), scales_undelayed)
            a, b, c = _with_pade(*extra, actuator.delay_state_space())   # chain in front hides slow modes' Krylov
        else:                                                            # vectors below CONTROLLABLE_RTOL)
            extra = None
            a, b, c = _controllable_padded(*_actuator_linear(actuator, x, u, record["f_d"]), scales)
        point = dict(record, u=float(u), P_L=float(actuator.outputs(x, record["f_d"])[3]),
                     valve_direction=int(direction), uncertainty=dict(label),
                     state=dict(zip(actuator.model.state_names, map(float, x))))
        return kept.add(point, a, b, c, extra)

    others = [i for i in range(len(base.model.states)) if i not in valve]
    for label, plant in corners:
        actuator = base if not label else models.actuator_of({**design.tables, "plant": plant.to_dict()})
        x0 = np.array(actuator.initial_state(load), dtype=float)
        for x_p in (0.0, -plant.stroke / 2, plant.stroke / 2):
            x = x0.copy()
            x[0] = x_p
            if not label:
                Araw = _actuator_linear(actuator, x, 0.0, load)[0]
                sub = Araw[np.ix_(others, others)]
                if x_p == 0.0:
                    resonance["mid"] = sub
                else:
                    resonance.setdefault("ends", []).append(sub)
            for direction in (1.0, -1.0):
                i = add(actuator, label, {"kind": "rest", "scenario": None, "time": None, "x_p": x_p, "v": 0.0,
                                          "f_d": load, "delta": 0.0}, x, 0.0, direction)
                if not label and x_p == 0.0:
                    rest.append(i)
        for scenario in design.scenarios:
            duration = scenario.duration or design.table("simulation")["duration"]
            times = np.linspace(0.0, duration, samples)
            x_d, dx_d, ddx_d, _, _, f_d, _, delta = scenario.signals(times)
            guess, previous, commands = x0.copy(), None, []
            for k, t in enumerate(times):
                motion = (x_d[k], dx_d[k], ddx_d[k], f_d[k], delta[k])
                found = quasi_static_state(actuator, *motion, guess, scales)
                if found is None:           # Newton from the last point may stall where the opening changes sign
                    found, cause = _quasi_static_retry(actuator, motion, x0, scales)
                if found is None:           # (P_L: the lumped model's load pressure of the same motion)
                    infeasible.append({"scenario": scenario.name, "time": float(t), "uncertainty": dict(label),
                                       "P_L": float((plant.m * ddx_d[k] + plant.B * dx_d[k] + f_d[k]) / plant.A),
                                       "cause": cause})
                    previous = None
                    continue
                x, u = found
                guess = x
                commands.append(abs(u))
                spool = x[valve[0]] if valve else u
                record = {"kind": "scenario", "scenario": scenario.name, "time": float(t), "x_p": float(x_d[k]),
                          "v": float(dx_d[k]), "f_d": float(f_d[k]), "delta": float(delta[k])}
                flips = previous is not None and previous[2] * spool < 0
                directions = (1.0, -1.0) if spool == 0.0 else (math.copysign(1.0, spool),)
                for direction in directions:
                    add(actuator, label, record, x, u, direction)
                if flips:                              # the opening changed sign: the earlier point both ways
                    px, pu, _, precord = previous
                    add(actuator, label, precord, px, pu, -math.copysign(1.0, previous[2]))
                previous = (x.copy(), u, spool, record)
            if not label:
                bad = any(r["scenario"] == scenario.name and not r["uncertainty"] and r["cause"] == "capacity"
                          for r in infeasible)
                peak[scenario.name] = math.inf if bad else max(commands, default=math.nan)
    return OperatingEnvelope(points=kept.points, rest=sorted(set(rest)), infeasible=infeasible, peak_command=peak,
                             samples_per_scenario=samples, corners=len(corners), A=np.array(kept.A),
                             B=np.array(kept.B), C=np.array(kept.C), state_scales=np.ones(len(scales) + (PADE_ORDER if delayed else 0)),
                             resonance=resonance, actuator=base.name, transport_delay=base.transport_delay,
                             undelayed=tuple(np.array([e[i] for e in kept.extra]) for i in range(3)) if delayed
                             else None)


def operating_envelope(design, samples: int = SAMPLES_PER_SCENARIO) -> OperatingEnvelope:
    """The :class:`OperatingEnvelope` of ``design`` (cached on what it depends on: designs that differ only in their
    controller share one)."""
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
        n, nz = A.shape[1], self.Ak.shape[0]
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
        """``L(j w)`` per point, ``(N, len(omega))``.

        From the plant's modes: ``C (sI - A)^-1 B = sum_k r_k / (s - lambda_k)``
        with residues ``r_k = (C v_k)(w_k^T B)``, so that each point costs a
        few elementwise operations per mode on the frequency grid (the
        envelope has thousands of points).
        """
        return np.concatenate(list(self._responses(omega, index)), axis=0)

    def margins(self, omega, index=None) -> dict:
        """:func:`grid_margins_many` of every point's ``L(j w)``, block by block (``{name: (N,) array}``)."""
        blocks = [grid_margins_many(L, omega) for L in self._responses(omega, index)]
        return {key: np.concatenate([b[key] for b in blocks]) for key in blocks[0]}

    def _responses(self, omega, index=None):
        """``L(j w)`` of blocks of :data:`_CHUNK` points, in order."""
        e = self.envelope
        idx = slice(None) if index is None else np.asarray(index)
        w = np.asarray(omega, dtype=float)
        s = 1j * w
        nz = self.Ak.shape[0]
        K = (np.linalg.solve(s[:, None, None] * np.eye(nz) - self.Ak[None], np.broadcast_to(
            self.Bk.astype(complex), (w.size, nz, 3))) if nz else np.zeros((w.size, 0, 3)))
        K = (self.Ck[None] @ K)[:, 0, :] + self.Dk[0][None, :]                       # (W, 3)
        lam, V = np.linalg.eig(e.A[idx])                                              # (N, n), (N, n, n)
        left = e.C[idx] @ V                                                           # (N, 3, n)
        right = np.linalg.solve(V, e.B[idx][:, :, None].astype(complex))[:, :, 0]     # (N, n)
        residues = left * right[:, None, :]                                           # (N, 3, n)
        for start in range(0, max(lam.shape[0], 1), _CHUNK):
            chunk = slice(start, start + _CHUNK)
            r, poles = residues[chunk], lam[chunk]
            total = np.zeros((poles.shape[0], w.size), dtype=complex)
            for k in range(poles.shape[1]):
                numerator = K[None, :, 0] * r[:, 0, k, None]
                for i in range(1, K.shape[1]):
                    numerator += K[None, :, i] * r[:, i, k, None]
                total += numerator / (s[None, :] - poles[:, k, None])
            yield -total


#: Operating points per block of :meth:`EnvelopeLoops.loop_response` (keeps the block's arrays in cache).
_CHUNK = 64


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
    ``2 atan(a/2)``. One loop of :func:`grid_margins_many`.
    """
    return {key: float(value[0]) for key, value in grid_margins_many(np.asarray(L)[None, :], omega).items()}


def _first_of_each(rows, key, count):
    """Per row ``0..count-1``: the index (into ``rows``) of its entry with the smallest ``key`` (-1: none)."""
    best = np.full(count, -1)
    if rows.size:
        order = np.lexsort((key, rows))
        first = np.unique(rows[order], return_index=True)
        best[first[0]] = order[first[1]]
    return best


def grid_margins_many(L, omega) -> dict:
    """:func:`grid_margins` of every row of ``L`` (``(N, W)``, ``L(j w)`` of N loops): ``{name: (N,) array}``."""
    L = np.asarray(L)
    N = L.shape[0]
    lw = np.log(np.asarray(omega, dtype=float))
    with np.errstate(divide="ignore"):             # |L| = 0 (a zero on the axis): log |L| = -inf, below 1
        mag = np.log(np.abs(L))
    rows, k = np.nonzero(np.sign(mag[:, :-1]) * np.sign(mag[:, 1:]) < 0)
    f = mag[rows, k] / (mag[rows, k] - mag[rows, k + 1])
    wc = np.exp(lw[k] + f * (lw[k + 1] - lw[k]))
    phase0, phase1 = np.angle(L[rows, k]), np.angle(L[rows, k + 1])
    step = phase1 - phase0                                        # as numpy.unwrap of the pair
    wrapped = np.mod(step + np.pi, 2.0 * np.pi) - np.pi
    wrapped[(wrapped == -np.pi) & (step > 0)] = np.pi
    step = np.where(np.abs(step) < np.pi, step, (phase1 + (wrapped - step)) - phase0)
    pm = (np.degrees(phase0 + f * step) + 360.0) % 360.0 - 180.0
    best = _first_of_each(rows, np.abs(pm), N)
    delays = np.radians(pm % 360.0) / wc
    delay_margin = np.full(N, np.inf)
    np.minimum.at(delay_margin, rows, delays)
    rows2, k2 = np.nonzero(np.sign(L.imag[:, :-1]) * np.sign(L.imag[:, 1:]) < 0)
    f2 = L.imag[rows2, k2] / (L.imag[rows2, k2] - L.imag[rows2, k2 + 1])
    re = L.real[rows2, k2] + f2 * (L.real[rows2, k2 + 1] - L.real[rows2, k2])
    negative = re < 0
    rows2, gm = rows2[negative], -1.0 / re[negative]
    best_gm = _first_of_each(rows2, np.abs(np.log(gm)), N)
    disk = np.min(2.0 * np.abs(1.0 + L) / np.abs(1.0 - L), axis=1)
    with np.errstate(divide="ignore"):
        disk_gain = np.where(disk < 2.0, (2.0 + disk) / (2.0 - disk), np.inf)
    return {
        "phase_margin_deg": np.append(pm, np.inf)[best],          # index -1 (no crossing): the appended value
        "gain_crossover_frequency": np.append(wc, np.nan)[best],
        "gain_margin": np.append(gm, np.inf)[best_gm],
        "delay_margin_s": delay_margin,
        "sensitivity_peak": np.max(1.0 / np.abs(1.0 + L), axis=1),
        "disk_margin": disk,
        "disk_gain_margin": disk_gain,
        "disk_phase_margin_deg": np.degrees(2.0 * np.arctan(disk / 2.0)),
    }
