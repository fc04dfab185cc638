"""Simulation scenarios: the paper's Cases 1 and 2, user expressions of ``t``, trajectories, sized defaults.

A :class:`Scenario` is the desired position ``x_d(t)`` [m], the load force
``f_d(t)`` [N] and the relative parameter perturbation ``delta(t)`` [-] of
Section 4 (``Delta R1 = delta R1``, ``Delta R2 = delta R2``), each a sympy
expression of the time ``t`` [s]. The derivatives the controllers need
(``dx_d .. d4x_d``) and the rate of the load force ``df_d`` (part of the true
lumped disturbance, eq 5) are computed symbolically and evaluated with
numpy-vectorised :func:`sympy.lambdify` functions.

Cases (Section 4):

* Case 1: ``x_d = 0.005 (1 - exp(-50 t))`` m, ``f_d = 350 sin(pi t)`` N;
* Case 2: ``x_d = 0.05 sin(pi t)`` m, ``f_d = 1000 + 3500 sin(pi t)`` N;

both with ``delta = 0.1 sin(pi t)``.

A scenario's reference may instead come from the trajectory generator
(:mod:`ehss_design.model.trajectories`: smooth steps, ramps, jerk-limited
point-to-point moves). A design without scenarios gets two sized for its
actuator (:func:`sized_scenarios`).
"""

import dataclasses
import functools

import numpy as np
import sympy as sp

from ehss_design.errors import InputError
from ehss_design.model import expressions
from ehss_design.results import Result
from ehss_design.model.symbolic import t as T_SYMBOL

__all__ = ["Scenario", "SIGNALS", "OLD_SIGNAL_NAMES", "SignalDict", "CASES", "case", "from_mapping", "from_args",
           "parse_expression", "resolve", "sized_scenarios", "SIZING"]

#: Names of the evaluated signals, in the order :meth:`Scenario.signals` returns them.
SIGNALS = ("x_d", "dx_d", "ddx_d", "dddx_d", "ddddx_d", "f_d", "df_d", "delta")
#: 0.2's names of the reference signals (``xd`` ...), read with a DeprecationWarning for one release.
OLD_SIGNAL_NAMES = {"xd": "x_d", "dxd": "dx_d", "ddxd": "ddx_d", "dddxd": "dddx_d", "ddddxd": "ddddx_d"}


class SignalDict(dict):
    """Signals by their :data:`SIGNALS` name; 0.2's names (``"xd"`` ...) still read, with a DeprecationWarning."""

    def __missing__(self, key):
        new = OLD_SIGNAL_NAMES.get(key)
        if new is None or new not in self:
            raise KeyError(key)
        import warnings

        warnings.warn(f"signal {key!r} is deprecated: it is {new!r} (x_d everywhere)", DeprecationWarning, stacklevel=2)
        return self[new]

#: The paper's perturbation of Section 4.
PAPER_PERTURBATION = "0.1*sin(pi*t)"

#: Derivatives each field must have: the control law and the engine use x_d up to d4x_d, and df_d.
_DERIVATIVES = {"x_d": 4, "f_d": 1}


def parse_expression(field: str, text) -> sp.Expr:
    """Parse ``text`` as a real, smooth expression of ``t`` alone.

    Delegates to :func:`ehss_design.model.expressions.parse_expression` (explicit
    grammar, bounded size, smooth functions only, ``smooth_step``/``smooth_ramp``),
    asking for four derivatives when ``field`` ends in ``x_d`` and one for ``f_d``.

    Parameters
    ----------
    field : str
        Name used in the error message (e.g. ``"scenario.x_d"``).
    text : str or number
        The expression, e.g. ``"0.05*sin(pi*t)"``; ``^`` is read as a power.

    Raises
    ------
    InputError
        When the text does not parse, uses names other than ``t`` and the
        elementary functions, is not smooth, or is not finite at ``t = 0``.
    """
    derivatives = _DERIVATIVES.get(str(field).rsplit(".", 1)[-1], 0)
    return expressions.parse_expression(field, text, derivatives=derivatives)


@dataclasses.dataclass(frozen=True)
class Scenario(Result):
    """Reference trajectory, load force and parameter perturbation as expressions of ``t``.

    Parameters
    ----------
    name : str
        ``"case1"``, ``"case2"`` or a user name.
    x_d : str
        Desired piston position ``x_d(t)`` [m].
    f_d : str
        Load force / external disturbance ``f_d(t)`` [N] (eq 1).
    perturbation : str
        Relative perturbation ``delta(t)`` of ``R1`` and ``R2`` [-]
        (Section 4: ``0.1 sin(pi t)``).

    The strings are parsed by :func:`parse_expression` on construction; a bad
    expression raises :class:`~ehss_design.errors.InputError`.
    """

    name: str
    x_d: str
    f_d: str
    perturbation: str = PAPER_PERTURBATION
    trajectory: object = None
    duration: float = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError("scenario.name", self.name, "must be a non-empty string")
        for field in ("x_d", "f_d", "perturbation"):
            expr = parse_expression(f"scenario.{field}", getattr(self, field))
            object.__setattr__(self, field, sp.sstr(expr) if not isinstance(getattr(self, field), str)
                               else getattr(self, field))
        if self.trajectory is not None:
            from ehss_design.model import trajectories

            traj = self.trajectory
            if isinstance(traj, dict):
                traj = trajectories.from_table(traj, f"scenario {self.name}: trajectory")
            if not isinstance(traj, trajectories.Trajectory):
                raise InputError(f"scenario {self.name}: trajectory", traj, "must be a trajectory table")
            object.__setattr__(self, "trajectory", traj)
        if self.duration is not None:
            from ehss_design.model.parameters import check_range

            object.__setattr__(self, "duration", check_range(f"scenario {self.name}: duration", self.duration,
                                                             0.0, 1e6, unit="s"))

    # -- symbolic --------------------------------------------------------------------------
    def expressions(self) -> dict:
        """Sympy expressions of every signal in :data:`SIGNALS` (derivatives symbolic)."""
        return SignalDict(zip(SIGNALS, _expressions(self.x_d, self.f_d, self.perturbation)))

    # -- numeric ---------------------------------------------------------------------------
    def signals(self, times) -> np.ndarray:
        """Evaluate every signal of :data:`SIGNALS` at ``times`` [s].

        Returns
        -------
        numpy.ndarray, shape (8, len(times))
            Rows ``x_d [m], dx_d [m/s], ddx_d [m/s^2], dddx_d [m/s^3], ddddx_d [m/s^4],
            f_d [N], df_d [N/s], delta [-]``.

        Raises
        ------
        InputError
            When a signal is not finite somewhere on ``times``.
        """
        times = np.asarray(times, dtype=float)
        with np.errstate(all="ignore"):  # non-finite values are reported below
            values = _vector_function(self.x_d, self.f_d, self.perturbation)(times)
        out = np.empty((len(SIGNALS), times.size))
        for row, value in enumerate(values):
            out[row] = np.broadcast_to(np.asarray(value, dtype=float), times.shape)
        if self.trajectory is not None:
            out[:5] += self.trajectory.evaluate(times)
        bad = ~np.isfinite(out)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise InputError(f"scenario {self.name}: {SIGNALS[row]}", float(times[col]),
                             "is not finite at this time [s]")
        return out

    def scalar_functions(self):
        """Scalar functions ``t -> float`` (``math`` module) of every signal, for reference solvers."""
        functions = _scalar_functions(self.x_d, self.f_d, self.perturbation)
        if self.trajectory is None:
            return functions
        traj = self.trajectory
        derived = [(lambda t, k=k, f=f: f(t) + traj.scalar(t)[k]) for k, f in enumerate(functions[:5])]
        return (*derived, *functions[5:])

    def to_dict(self) -> dict:
        """JSON-safe dictionary: the name, the expressions of x_d, f_d and the perturbation, and the trajectory."""
        out = {"name": self.name, "x_d": self.x_d, "f_d": self.f_d, "perturbation": self.perturbation}
        if self.trajectory is not None:
            out["trajectory"] = self.trajectory.to_dict()
        if self.duration is not None:
            out["duration"] = self.duration
        return out

    def __hash__(self):
        return hash((self.name, self.x_d, self.f_d, self.perturbation, repr(self.to_dict().get("trajectory")),
                     self.duration))

    def __eq__(self, other):
        return isinstance(other, Scenario) and self.to_dict() == other.to_dict()


@functools.lru_cache(maxsize=64)
def _expressions(x_d: str, f_d: str, perturbation: str):
    position = parse_expression("scenario.x_d", x_d)
    fd = parse_expression("scenario.f_d", f_d)
    delta = parse_expression("scenario.perturbation", perturbation)
    derivs = [position]
    for _ in range(4):
        derivs.append(sp.diff(derivs[-1], T_SYMBOL))
    return (*derivs, fd, sp.diff(fd, T_SYMBOL), delta)


@functools.lru_cache(maxsize=64)
def _vector_function(x_d: str, f_d: str, perturbation: str):
    # one function for all signals, common subexpressions (sin(pi t), ...) evaluated once
    return sp.lambdify(T_SYMBOL, list(_expressions(x_d, f_d, perturbation)), modules="numpy", cse=True)


@functools.lru_cache(maxsize=64)
def _scalar_functions(x_d: str, f_d: str, perturbation: str):
    return tuple(sp.lambdify(T_SYMBOL, e, modules="math") for e in _expressions(x_d, f_d, perturbation))


#: The paper's two cases (Section 4.1 and 4.2).
CASES = {
    1: Scenario("case1", "0.005*(1 - exp(-50*t))", "350*sin(pi*t)", PAPER_PERTURBATION),
    2: Scenario("case2", "0.05*sin(pi*t)", "1000 + 3500*sin(pi*t)", PAPER_PERTURBATION),
}


def case(number) -> Scenario:
    """The paper's Case 1 or Case 2 (``number`` may be ``1``, ``"2"``, ``"case1"``)."""
    key = str(number).strip().lower().removeprefix("case")
    if key not in ("1", "2"):
        raise InputError("case", number, "must be 1 or 2")
    return CASES[int(key)]


def from_mapping(table: dict, source: str = "scenario") -> Scenario:
    """A scenario from a TOML ``[scenario.NAME]`` table.

    Keys: ``x_d`` (an expression of ``t``) or ``trajectory`` (a table for
    :func:`ehss_design.model.trajectories.from_dict`), ``f_d`` (default 0),
    ``perturbation`` (default ``0.1*sin(pi*t)``), ``duration`` [s], ``name``,
    or ``case = 1|2`` to start from a paper case and override some of its
    expressions. With ``case`` alone (and a name) the scenario is the case.
    """
    if not isinstance(table, dict):
        raise InputError(source, table, "must be a TOML table")
    known = ("name", "case", "x_d", "f_d", "perturbation", "trajectory", "duration")
    for key in table:
        if key not in known:
            raise InputError(f"{source}.{key}", table[key], f"unknown key (known: {', '.join(known)})")
    table = {k: v for k, v in table.items() if v is not None}
    base = case(table["case"]) if "case" in table else None
    if "x_d" in table and "trajectory" in table:
        raise InputError(f"{source}.trajectory", table["trajectory"], "give x_d or a trajectory, not both")
    values = {}
    for key, default in (("x_d", "0"), ("f_d", "0")):
        if key in table:
            values[key] = table[key]
        elif base is not None and not (key == "x_d" and "trajectory" in table):
            values[key] = getattr(base, key)
        elif key == "x_d" and "trajectory" not in table:
            raise InputError(f"{source}.x_d", None, "missing (an expression of t, or a trajectory table)")
        else:
            values[key] = default
    values["perturbation"] = table.get("perturbation", base.perturbation if base else PAPER_PERTURBATION)
    name = table.get("name", base.name if base and set(table) <= {"case", "name"} else "user")
    return Scenario(name=name, **{k: v if isinstance(v, str) else repr(v) for k, v in values.items()},
                    trajectory=table.get("trajectory"), duration=table.get("duration"))


#: The rule of :func:`sized_scenarios` (fractions of the stroke and of the force capacity P_s A,
#: frequencies as fractions of the tracking bandwidth omega_c).
SIZING = {
    "step_amplitude_of_stroke": 0.1,
    "step_rise_times_bandwidth": 10.0,
    "step_load_of_capacity": 0.1,
    "sine_amplitude_of_stroke": 0.25,
    "sine_frequency_of_bandwidth": 0.1,
    "sine_mean_load_of_capacity": 0.1,
    "sine_load_amplitude_of_capacity": 0.3,
    "sine_periods": 2,
    "sine_fade_in_periods": 1,
    "peak_force_of_capacity": 2.0 / 3.0,
    "sine_velocity_of_flow_limit": 0.5,
}


def sized_scenarios(plant, bandwidth, load: float = 0.0, u_max: float = float("inf"), *,
                    retraction_capacity: float = None, stiffness: float = 0.0) -> list:
    """A step and a sine sized for the actuator (the default scenarios of a design without any).

    * ``step``: a smooth (C^4) step of ``0.1 stroke`` rising over ``10/omega_c``
      from ``t = 0.1 s``, against a constant load of ``0.1 P_s A``, simulated
      for the rise time plus five more;
    * ``sine``: ``x_d = 0.25 stroke S(t) sin(omega t)`` at ``omega = omega_c/10`` (a
      decade below the tracking bandwidth), faded in by the smooth step
      ``S = smooth_step(t, 0, T)`` over the first period ``T = 2 pi/omega`` (a sine
      at full speed from rest would make its largest error a start transient),
      against ``f_d = P_s A (0.1 + 0.3 sin(omega t))``, for the fade-in plus two
      periods.

    Both have the Section 4 perturbation ``delta = 0.1 sin(pi t)`` and add the
    constant ``load`` (``[analysis] load``, e.g. a crane's gravity load) to
    their load force. Both stay inside the actuator's capacity: the sine's
    load (with ``load``) is scaled down so that its peak force, inertia
    included, is at most ``peak_force_of_capacity`` (2/3, Merritt's
    maximum-power load pressure) of ``P_s A``, and with a command limit
    ``u_max`` its amplitude so that its peak velocity is at most
    ``sine_velocity_of_flow_limit`` (1/2) of the flow-limited velocity
    ``k_t u_max sqrt(P_s - |P_L|) / A`` at its peak load pressure. For the
    paper's plant (stroke 0.2 m, ``P_s A`` = 9047 N) the sine is Case 2's
    amplitude with a load of the same size as Case 2's.

    Parameters
    ----------
    plant : PlantParameters
    bandwidth : float
        The designed tracking bandwidth ``omega_c`` [rad/s].
    load : float
        Constant load force [N] added to both scenarios.
    u_max : float
        Valve command limit [V] (inf: none).
    retraction_capacity : float, optional
        The force [N] the actuator can push against a pulling load (``P_s A2`` of a
        single-rod cylinder; default ``P_s A``). With it, or with ``stiffness``, the
        sine's peak force is kept within ``peak_force_of_capacity`` of the capacity
        *in each direction*: the load scaled down, and the amplitude too when the
        spring force alone would take more than half of it.
    stiffness : float
        A spring load ``k_s x_p`` [N/m] of the actuator, counted in the sine's force.
    """
    from ehss_design.model.parameters import MAX_BANDWIDTH, MIN_BANDWIDTH, check_range
    from ehss_design.errors import InputError

    try:
        wc = check_range("tracking bandwidth", bandwidth, MIN_BANDWIDTH, MAX_BANDWIDTH, low_inclusive=True,
                         unit="rad/s")
    except InputError as exc:
        raise InputError("tracking bandwidth (the slowest tracking pole, which sizes the default scenarios)",
                         bandwidth, f"{exc.reason}; give the design [scenario.NAME] tables or faster "
                                    "tracking gains") from None
    rule = SIZING
    capacity = plant.force_capacity
    rise = rule["step_rise_times_bandwidth"] / wc
    import math

    step = Scenario(
        "step", "0", repr(load + rule["step_load_of_capacity"] * capacity), PAPER_PERTURBATION,
        trajectory={"kind": "smooth_step", "amplitude": rule["step_amplitude_of_stroke"] * plant.stroke,
                    "duration": rise, "t0": 0.1},
        duration=0.1 + 6 * rise)
    w = rule["sine_frequency_of_bandwidth"] * wc
    period = 2 * np.pi / w
    fade = rule["sine_fade_in_periods"] * period
    amplitude = rule["sine_amplitude_of_stroke"] * plant.stroke
    mean, swing = rule["sine_mean_load_of_capacity"] * capacity, rule["sine_load_amplitude_of_capacity"] * capacity
    top = rule["peak_force_of_capacity"] * capacity
    inertia = plant.m * amplitude * w ** 2 + plant.B * amplitude * w
    if retraction_capacity is None and not stiffness:
        room = top - abs(load) - inertia
        if mean + swing > room:        # the varying load shrinks so that the peak force stays at 2/3 P_s A
            scale = max(room, 0.0) / (mean + swing)
            mean, swing = mean * scale, swing * scale
    else:                              # a cylinder whose two directions differ, or a spring: each direction
        top_in = rule["peak_force_of_capacity"] * (capacity if retraction_capacity is None else retraction_capacity)
        moving = plant.m * amplitude * w ** 2 + plant.B * amplitude * w + stiffness * amplitude
        limit = 0.5 * min(top - load, top_in + load)
        if moving > limit:             # the motion itself (inertia, friction, spring) takes at most half of it
            amplitude *= max(limit, 0.0) / moving
            moving = max(limit, 0.0)
        inertia = moving
        # peak pushing force load + s (mean + swing) + moving <= top; peak pulling force
        # -(load + s (mean - swing) - moving) <= top_in; the varying load scaled by s in [0, 1]
        bounds = [1.0, (top - load - moving) / (mean + swing)]
        if swing > mean:
            bounds.append((top_in + load - moving) / (swing - mean))
        scale = min(max(b, 0.0) for b in bounds)
        mean, swing = mean * scale, swing * scale
    if math.isfinite(u_max):           # and the velocity within half the flow-limited one at the peak load
        peak_pressure = min(abs(load) + mean + swing + inertia, capacity) / plant.A
        flow_limited = plant.k_t * u_max * math.sqrt(max(plant.P_s - peak_pressure, 0.0)) / plant.A
        amplitude = min(amplitude, rule["sine_velocity_of_flow_limit"] * flow_limited / w)
    sine = Scenario(
        "sine", f"{amplitude!r}*smooth_step(t, 0, {fade!r})*sin({w!r}*t)",
        f"{load + mean!r} + {swing!r}*sin({w!r}*t)",
        PAPER_PERTURBATION, duration=fade + rule["sine_periods"] * period)
    return [step, sine]


def from_args(x_d=None, f_d=None, perturbation=None, base=None) -> Scenario:
    """A scenario from command-line expressions, starting from ``base`` (a case or scenario)."""
    start = resolve(base) if base is not None else None
    table = {}
    if start is not None:
        table = {"name": start.name, "x_d": start.x_d, "f_d": start.f_d,
                 "perturbation": start.perturbation}
    for key, value in (("x_d", x_d), ("f_d", f_d), ("perturbation", perturbation)):
        if value is not None:
            table[key] = value
            table["name"] = "user"
    return from_mapping(table, source="--scenario")


def resolve(case_or_scenario) -> Scenario:
    """A :class:`Scenario` from a case number/name, a ``[scenario]`` mapping or a scenario."""
    if isinstance(case_or_scenario, Scenario):
        return case_or_scenario
    if isinstance(case_or_scenario, dict):
        return from_mapping(case_or_scenario)
    return case(case_or_scenario)

