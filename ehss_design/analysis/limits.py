"""What limits a design: the actuator's physics, the sampling and each controller's loop, and the warnings that say why.

:func:`design_limits` gathers, for one design,

* the hydraulic natural frequency ``omega_h`` and damping ``zeta_h`` of the
  plant linearised at rest (the complex pair of eqs 1-3: for the lumped model
  ``omega_h^2 = 4 beta_e (A^2 + C_t B) / (V_t m)`` and
  ``2 zeta_h omega_h = B/m + 4 beta_e C_t / V_t``), at mid-stroke and at the
  stroke ends;
* the valve bandwidth (of the design's valve model; none for the ideal valve
  of eq 3), the sampling Nyquist frequency ``pi / Ts`` of ``[analysis]
  sampling_period``, the flow-limited velocity ``k_t u_max sqrt(P_s) / A``
  (no-load, ``[simulation] u_max``) and the force capacity ``P_s A``;
* per controller: the loop crossover (the gain crossover of ``L`` broken at
  the valve input, at rest), the closed-loop -3 dB bandwidth from ``x_d`` to
  ``x_p``, and the largest first-order lag ``1/(tau s + 1)`` in series with
  the valve that keeps the loop stable (:func:`max_valve_time_constant`), at
  rest and over the operating envelope;

and :func:`design_warnings` turns them into :class:`DesignWarning` objects with
the codes of :data:`THRESHOLDS`, each threshold with the rule of thumb it
comes from.
"""

import dataclasses
import math

import numpy as np

from ehss_design.analysis.sampled import log_bisect
from ehss_design.results import Result

__all__ = ["THRESHOLDS", "DesignWarning", "DesignLimits", "hydraulic_resonance", "closed_loop_bandwidth",
           "max_valve_time_constant", "envelope_margins", "ENVELOPE_FREQUENCY_POINTS", "design_limits", "design_warnings", "scenario_warnings", "plant_warnings",
           "direction_warning"]

#: Warning codes: the threshold each applies and where the rule comes from.
THRESHOLDS = {
    "bandwidth_above_natural_frequency": {
        "ratio": 1.0,
        "rule": "a designed bandwidth (the tracking bandwidth, the observer bandwidth, a controller's closed-loop "
                "-3 dB bandwidth) above the hydraulic natural frequency omega_h",
        "source": "H. E. Merritt, Hydraulic Control Systems, Wiley 1967, ch. 7: the hydraulic resonance bounds "
                  "the loop gain of a valve-controlled actuator (K_v < 2 zeta_h omega_h); faster loops rely on "
                  "cancelling the resonance with a model, which the resonance's uncertainty limits",
    },
    "crossover_above_valve_bandwidth": {
        "ratio": 1.0,
        "rule": "a controller's loop crossover above the valve bandwidth",
        "source": "W. J. Thayer, Transfer functions for Moog servovalves, Moog Technical Bulletin 103 (1965): at "
                  "its bandwidth a servovalve lags 45 deg (first order) to 90 deg (second order), the phase a "
                  "loop crossing over there no longer has",
    },
    "sampling_too_slow_for_bandwidth": {
        "ratio": 0.5,
        "rule": "omega Ts > 0.5 for a controller's loop crossover or the fastest pole of its observer",
        "source": "K. J. Astrom and B. Wittenmark, Computer-Controlled Systems, 3rd ed., Prentice Hall 1997, "
                  "ch. 8: choose the sampling period with omega_c h between about 0.15 and 0.5",
    },
    "scenario_beyond_flow_capacity": {
        "ratio": 1.0,
        "rule": "a scenario whose reference needs a valve command beyond [simulation] u_max (its velocity beyond "
                "the flow-limited k_t u_max sqrt(P_s - |P_L|) / A at its load), or a load pressure the valve "
                "cannot deliver flow against",
        "source": "eq (3): the valve's flow k_t u sqrt(P_s - sign(u) P_L) at u = u_max is the largest the "
                  "actuator gets (Merritt 1967, ch. 5)",
    },
    "scenario_beyond_force_capacity": {
        "ratio": 2.0 / 3.0,
        "rule": "a scenario whose peak force |m ddx_d + B dx_d + f_d| exceeds 2/3 of the force capacity P_s A",
        "source": "Merritt 1967, ch. 5: a valve delivers its largest power at P_L = 2 P_s / 3; above it the "
                  "flow, and with it the velocity, falls to zero at P_L = P_s",
    },
    "leakage_reverses_valve": {
        "rule": "scenario samples with no steady valve opening because the cylinder's leakage exceeds one "
                "chamber's displacement flow (single-rod cylinder at low speed): the valve's opening reverses "
                "there, and the envelope has no linearisation at those samples",
        "source": "flow continuity of each chamber (Merritt 1967, ch. 6): A1 v + C_i (P1 - P2) + C_e P1 in and "
                  "A2 v + C_i (P1 - P2) - C_e P2 out need one sign of the opening",
    },
    "plant_default_used": {
        "rule": "a [plant] key left out of the design file, so that the paper's value (Table 1) is used",
        "source": "the design file: the toolkit cannot know the actuator's parameters",
    },
    "one_valve_direction": {
        "rule": "a linearisation at rest under a load (the two valve directions have gains "
                "k_t sqrt(P_s -+ P_L)) that covers one direction only",
        "source": "eq (3)",
    },
}


@dataclasses.dataclass(frozen=True)
class DesignWarning(Result):
    """One warning: a code of :data:`THRESHOLDS`, a sentence, and the numbers behind it."""

    code: str
    message: str
    details: dict = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict:
        from ehss_design.results import jsonable

        return {"code": self.code, "message": self.message, **jsonable(self.details)}


def hydraulic_resonance(A) -> tuple:
    """``(omega_h, zeta_h)`` of a plant's linearised state matrix ``A`` (states ``x_p, v, P_L``, or an
    actuator model's without its valve states).

    The two eigenvalues of largest modulus ``lambda_1, lambda_2`` (the others are the
    piston's integrator at 0 and, for two chambers, their pressure level):
    ``omega_h = sqrt(lambda_1 lambda_2)``, ``zeta_h = -(lambda_1 + lambda_2) / (2 omega_h)``
    (also for an overdamped pair).
    """
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    lam = sorted(lam, key=abs)[-2:]
    product, total = (lam[0] * lam[1]).real, (lam[0] + lam[1]).real
    omega = math.sqrt(product)
    return omega, -total / (2.0 * omega)


def closed_loop_bandwidth(frequency, reference_to_position) -> float:
    """First frequency [rad/s] where ``|x1/x_d|`` falls below ``|x1/x_d|(0) / sqrt(2)`` (interpolated in log-log), or inf."""
    w = np.asarray(frequency, dtype=float)
    mag = np.abs(np.asarray(reference_to_position))
    level = mag[0] / math.sqrt(2.0)
    below = np.nonzero(mag < level)[0]
    if below.size == 0:
        return math.inf
    k = int(below[0])
    if k == 0:
        return float(w[0])
    a, b = math.log(mag[k - 1]), math.log(mag[k])
    f = (a - math.log(level)) / (a - b)
    return float(math.exp(math.log(w[k - 1]) + f * (math.log(w[k]) - math.log(w[k - 1]))))


#: The shortest valve lag [s] :func:`max_valve_time_constant` tries: a loop unstable with every lag down to it
#: tolerates none (its gain at high frequency stays at or above 1, where any lag's phase destabilises it).
MIN_VALVE_TIME_CONSTANT = 1e-12


def max_valve_time_constant(loops, index=None, start=None, rtol: float = 1e-3) -> tuple:
    """Largest ``tau`` [s] of a lag ``1/(tau s + 1)`` between the command and the valve keeping every loop stable.

    ``loops`` is an :class:`~ehss_design.analysis.envelope.EnvelopeLoops`;
    ``index`` the points (default all). Returns ``(tau, point)``: ``inf``
    when every loop stays stable up to 1 s (a lag of 1 s is no servo valve);
    0 when a loop is unstable without a lag, or with every lag down to :data:`MIN_VALVE_TIME_CONSTANT`. The bisection (relative ``rtol``)
    runs on the least stable points and is checked at every point.
    """
    every = np.arange(loops.size) if index is None else np.asarray(index)

    def worst(tau, idx):
        return loops.spectral_abscissa(tau, idx)

    if worst(0.0, every).max() >= 0.0:
        return 0.0, loops.envelope.point(every[int(np.argmax(worst(0.0, every)))])
    hi = 1.0 if start is None else float(start)
    while worst(hi, every).max() < 0.0:
        if hi >= 1.0:
            return math.inf, {}
        hi = min(1.0, hi * 4.0)
    chosen = every[np.argsort(worst(hi, every))[::-1][:6]]
    lo_start = hi
    while True:
        lo = lo_start / 2.0
        while worst(lo, chosen).max() >= 0.0:
            lo /= 2.0
            if lo < MIN_VALVE_TIME_CONSTANT:    # unstable for every lag: |L| >= 1 where the lag's phase is lost
                r = worst(lo * 2.0, every)
                return 0.0, loops.envelope.point(every[int(np.argmax(r))])
        lo, top = log_bisect(lambda tau: worst(tau, chosen).max() < 0.0, lo, lo_start, rtol)
        bad = every[worst(lo, every) >= 0.0]
        if bad.size == 0:
            break
        chosen = np.union1d(chosen, bad)
    r = worst(top, every)
    return float(lo), loops.envelope.point(every[int(np.argmax(r))])


@dataclasses.dataclass(frozen=True)
class DesignLimits(Result):
    """The limits of a design (see the module docstring); ``inf`` (JSON null) means no limit.

    Attributes
    ----------
    natural_frequency_rad_s, damping_ratio : float
        ``omega_h``, ``zeta_h`` at rest at mid-stroke.
    stroke_ends : dict
        ``natural_frequency_rad_s`` and ``damping_ratio`` at ``x_p = -stroke/2`` and ``+stroke/2``.
    valve_bandwidth_rad_s : float or None
        None: the ideal valve of eq (3) (no valve model).
    sampling_period_s, nyquist_frequency_rad_s : float
        ``[analysis] sampling_period`` and ``pi / Ts``.
    max_velocity_m_s : float
        ``k_t u_max sqrt(P_s) / A`` (inf without a command limit).
    force_capacity_N : float
        ``P_s A``.
    u_max_V : float
    controllers : dict
        Name -> ``crossover_rad_s``, ``closed_loop_bandwidth_rad_s``,
        ``delay_margin_s``, ``max_valve_time_constant_s`` (``{"at_rest", "envelope"}``),
        ``fastest_controller_pole_rad_s``, ``envelope_margins`` (:func:`envelope_margins`).
    """

    natural_frequency_rad_s: float
    damping_ratio: float
    stroke_ends: dict
    valve_bandwidth_rad_s: object
    sampling_period_s: float
    nyquist_frequency_rad_s: float
    max_velocity_m_s: float
    force_capacity_N: float
    u_max_V: float
    controllers: dict


def _valve_bandwidth(design):
    """The valve model's bandwidth [rad/s], or None (the ideal valve of eq 3)."""
    if design.actuator.is_paper:
        return None
    table = design.table("valve")
    dynamics = table.get("dynamics", "static")
    if dynamics == "first_order" and table.get("time_constant"):
        return 1.0 / float(table["time_constant"])                 # the lag's -3 dB frequency
    if dynamics == "second_order":
        if table.get("natural_frequency"):
            return float(table["natural_frequency"])               # the -90 deg frequency omega_v
        if table.get("phase_90_frequency"):
            return 2.0 * math.pi * float(table["phase_90_frequency"])
    return None


def design_limits(design, closed_loops=None, envelope=None) -> DesignLimits:
    """:class:`DesignLimits` of ``design``.

    Parameters
    ----------
    design : Design
    closed_loops : dict, optional
        ``{name: ClosedLoopAnalysis}`` (:func:`ehss_design.analysis.closed_loop.analyze_all`,
        computed when not given).
    envelope : OperatingEnvelope, optional
    """
    from ehss_design.analysis.closed_loop import analyze_all
    from ehss_design.analysis.envelope import EnvelopeLoops, operating_envelope
    from ehss_design.design import registry

    env = operating_envelope(design) if envelope is None else envelope
    p = design.true_plant
    omega, zeta = hydraulic_resonance(env.resonance["mid"])
    ends = [hydraulic_resonance(A) for A in env.resonance["ends"]]
    Ts = design.table("analysis")["sampling_period"]
    u_max = design.table("simulation")["u_max"]
    results = analyze_all(design, sampling=False) if closed_loops is None else closed_loops
    controllers = {}
    for name, r in results.items():
        m = r.margins
        entry = {"crossover_rad_s": m.gain_crossover_frequency, "delay_margin_s": m.delay_margin_s,
                 "closed_loop_bandwidth_rad_s": (closed_loop_bandwidth(r.curves.frequency,
                                                                       r.curves.reference_to_position)
                                                 if r.curves is not None else None)}
        try:
            loops = EnvelopeLoops(design, name, env)
        except registry.NotLinear:
            loops = None
        if loops is not None:
            entry["envelope_margins"] = envelope_margins(loops)
            rest_tau, _ = max_valve_time_constant(loops, env.rest)
            tau, point = max_valve_time_constant(loops, None, start=rest_tau if math.isfinite(rest_tau)
                                                 and rest_tau > 0 else None)
            entry["max_valve_time_constant_s"] = {"at_rest": rest_tau, "envelope": tau, "worst_point": point}
            poles = np.linalg.eigvals(loops.linear.A) if loops.linear.A.size else np.zeros(0)
            entry["fastest_controller_pole_rad_s"] = float(np.max(np.abs(poles))) if poles.size else 0.0
        controllers[name] = entry
    return DesignLimits(
        natural_frequency_rad_s=omega, damping_ratio=zeta,
        stroke_ends={"x_p": [-p.stroke / 2, p.stroke / 2], "natural_frequency_rad_s": [e[0] for e in ends],
                     "damping_ratio": [e[1] for e in ends]},
        valve_bandwidth_rad_s=_valve_bandwidth(design), sampling_period_s=Ts, nyquist_frequency_rad_s=math.pi / Ts,
        max_velocity_m_s=p.k_t * u_max * math.sqrt(p.P_s) / p.A if math.isfinite(u_max) else math.inf,
        force_capacity_N=p.force_capacity, u_max_V=u_max, controllers=controllers)


#: Points of the log frequency grid of the margins over the envelope (over margins.FREQUENCY_RANGE).
ENVELOPE_FREQUENCY_POINTS = 1500


def envelope_margins(loops) -> dict:
    """Margins at rest and their worst case over the operating envelope, with the point where it occurs.

    From ``L(j w)`` of every point of ``loops`` (an
    :class:`~ehss_design.analysis.envelope.EnvelopeLoops`) on a log grid of
    ``ENVELOPE_FREQUENCY_POINTS`` (:func:`~ehss_design.analysis.envelope.grid_margins`).
    Returns, for ``phase_margin_deg``, ``disk_phase_margin_deg``, ``gain_margin``
    (closest to 1 in log), ``sensitivity_peak`` and ``delay_margin_s``:
    ``{"at_rest", "worst", "worst_point"}``.
    """
    from ehss_design.analysis.margins import FREQUENCY_RANGE, frequency_grid

    env = loops.envelope
    w = frequency_grid(FREQUENCY_RANGE[0], FREQUENCY_RANGE[1], ENVELOPE_FREQUENCY_POINTS)
    margins = loops.margins(w)
    rest = env.rest[0]
    out = {}
    with np.errstate(divide="ignore", invalid="ignore"):
        for key, worse in (("phase_margin_deg", np.abs), ("disk_phase_margin_deg", lambda m: m),
                           ("delay_margin_s", lambda m: m), ("sensitivity_peak", np.negative),
                           ("gain_margin", lambda m: np.where((m > 0) & (m < math.inf), np.abs(np.log(m)), math.inf))):
            values = margins[key]
            i = int(np.argmin(worse(values)))
            out[key] = {"at_rest": float(values[rest]), "worst": float(values[i]), "worst_point": env.point(i)}
    return out


# ----------------------------------------------------------------------------- warnings

def plant_warnings(design) -> list:
    """``plant_default_used``: one warning naming every ``[plant]`` key the design file left out."""
    keys = list(getattr(design, "defaulted_plant_keys", ()) or ())
    if not keys:
        return []
    values = {k: getattr(design.plant, k) for k in keys}
    return [DesignWarning("plant_default_used",
                          "[plant] " + ", ".join(f"{k} = {v:g}" for k, v in values.items())
                          + " taken from the paper's Table 1 (the design file does not give "
                          + ("it" if len(keys) == 1 else "them") + "); give the actuator's own values",
                          {"keys": keys, "values": values})]


def direction_warning(design, load=None) -> list:
    """``one_valve_direction``: a linearisation at rest under a non-zero load covers one valve direction."""
    load = design.table("analysis")["load"] if load is None else load
    if load == 0.0:
        return []
    p = design.plant
    P0 = load / p.A
    side = "u > 0" if P0 > 0 else "u < 0"       # the command that holds the load against the leakage
    ratio = math.sqrt((p.P_s + abs(P0)) / (p.P_s - abs(P0)))
    return [DesignWarning("one_valve_direction",
                          f"the linearisation at rest under f_d0 = {load:g} N (P_L0 = {P0:.4g} Pa) takes the valve "
                          f"opening {side} only; the other direction's valve gain is {ratio:.3g} times larger; "
                          "`ehss-design analyze sampled` covers both directions over the operating envelope",
                          {"load_N": load, "direction": side, "gain_ratio": ratio})]


def scenario_warnings(design, envelope=None) -> list:
    """``scenario_beyond_flow_capacity`` and ``scenario_beyond_force_capacity`` for each scenario of ``design``."""
    from ehss_design.analysis.envelope import operating_envelope

    env = operating_envelope(design) if envelope is None else envelope
    p = design.true_plant
    u_max = design.table("simulation")["u_max"]
    q = design.actuator.parameters
    two_chamber = not design.actuator.is_paper and all(hasattr(q, k) for k in ("A1", "A2", "P_s"))
    out = []
    for s in design.scenarios:
        duration = s.duration or design.table("simulation")["duration"]
        times = np.linspace(0.0, duration, env.samples_per_scenario)
        x_d, dx_d, ddx_d, _, _, f_d, _, _ = s.signals(times)
        signed = p.m * ddx_d + p.B * dx_d + f_d
        if two_chamber:   # the cylinder's own loads, and its capacity in each direction (P_s A1 out, P_s A2 in)
            signed = signed + getattr(q, "k_s", 0.0) * x_d + getattr(q, "F_g", 0.0)
            capacity = np.where(signed >= 0.0, q.P_s * q.A1, q.P_s * q.A2)
        else:
            capacity = np.full_like(signed, p.force_capacity)
        force = np.abs(signed)
        k = int(np.argmax(force / capacity))
        peak_force = float(force[k])
        ratio = peak_force / float(capacity[k])
        limit = THRESHOLDS["scenario_beyond_force_capacity"]["ratio"]
        if ratio > limit:
            out.append(DesignWarning(
                "scenario_beyond_force_capacity",
                f"scenario {s.name} needs a force of up to {peak_force:.4g} N at t = {times[k]:.4g} s, "
                f"{100 * ratio:.3g} % of the force capacity P_s A = {float(capacity[k]):.4g} N in that direction "
                f"(above {100 * limit:.3g} % the valve's flow falls, to none at 100 %)",
                {"scenario": s.name, "peak_force_N": peak_force, "force_capacity_N": float(capacity[k]),
                 "fraction": ratio, "threshold": limit}))
        own = [b for b in env.infeasible if b["scenario"] == s.name and not b["uncertainty"]]
        bad = [b for b in own if b["cause"] == "capacity"]
        leaking = [b for b in own if b["cause"] == "leakage"]
        if leaking:
            out.append(DesignWarning(
                "leakage_reverses_valve",
                f"scenario {s.name} has no steady valve opening at {len(leaking)} of its "
                f"{env.samples_per_scenario} samples (first at t = {leaking[0]['time']:.4g} s): the cylinder's "
                "leakage exceeds one chamber's displacement flow there, so the valve's opening reverses; the "
                "margins over the envelope leave these samples out (without leakage the motion has a steady state)",
                {"scenario": s.name, "samples": len(leaking), "first_time_s": leaking[0]["time"],
                 "times_s": [b["time"] for b in leaking]}))
        need = env.peak_command.get(s.name, math.nan)
        if bad or (math.isfinite(u_max) and need > u_max):
            v = float(np.abs(dx_d).max())
            no_load = p.k_t * u_max * math.sqrt(p.P_s) / p.A if math.isfinite(u_max) else math.inf
            msg = (f"scenario {s.name} needs a valve command of up to {need:.4g} V, {need / u_max:.3g} times "
                   f"[simulation] u_max = {u_max:g} V (peak velocity {v:.4g} m/s; the no-load flow-limited velocity "
                   f"k_t u_max sqrt(P_s)/A is {no_load:.4g} m/s): every controller saturates"
                   if not bad else
                   f"scenario {s.name} asks for a load pressure the valve cannot move against at "
                   f"{len(bad)} of its {env.samples_per_scenario} samples (first at t = {bad[0]['time']:.4g} s, "
                   f"P_L = {bad[0]['P_L']:.4g} Pa, P_s = {p.P_s:.4g} Pa)")
            out.append(DesignWarning("scenario_beyond_flow_capacity", msg,
                                     {"scenario": s.name, "peak_command_V": need, "u_max_V": u_max,
                                      "peak_velocity_m_s": v, "flow_limited_velocity_m_s": no_load,
                                      "infeasible_samples": len(bad)}))
    return out


def design_warnings(design, limits: DesignLimits, envelope=None) -> list:
    """Every warning of ``design`` from its :class:`DesignLimits` (plant, bandwidths, sampling, scenarios)."""
    out = plant_warnings(design)
    wh = limits.natural_frequency_rad_s
    bands = [("tracking bandwidth", design.tracking_bandwidth), ("observer bandwidth", design.observer_bandwidth)]
    bands += [(f"{name} closed-loop bandwidth", c.get("closed_loop_bandwidth_rad_s"))
              for name, c in limits.controllers.items()]
    high = [(what, w) for what, w in bands if w is not None and math.isfinite(w)
            and w > THRESHOLDS["bandwidth_above_natural_frequency"]["ratio"] * wh]
    if high:
        out.append(DesignWarning(
            "bandwidth_above_natural_frequency",
            ", ".join(f"{what} {w:.4g} rad/s" for what, w in high)
            + f" above the hydraulic natural frequency omega_h = {wh:.4g} rad/s ({wh / (2 * math.pi):.4g} Hz, "
            f"damping {limits.damping_ratio:.3g}): such a loop relies on the model of the resonance",
            {"bandwidths_rad_s": dict(high), "natural_frequency_rad_s": wh}))
    wv = limits.valve_bandwidth_rad_s
    if wv is not None:
        fast = {n: c["crossover_rad_s"] for n, c in limits.controllers.items()
                if math.isfinite(c["crossover_rad_s"] or math.nan) and c["crossover_rad_s"] > wv}
        if fast:
            out.append(DesignWarning(
                "crossover_above_valve_bandwidth",
                ", ".join(f"{n} crosses over at {w:.4g} rad/s" for n, w in fast.items())
                + f", above the valve bandwidth {wv:.4g} rad/s", {"crossover_rad_s": fast, "valve_bandwidth_rad_s": wv}))
    Ts = limits.sampling_period_s
    ratio = THRESHOLDS["sampling_too_slow_for_bandwidth"]["ratio"]
    slow = {}
    for n, c in limits.controllers.items():
        for what, w in (("loop crossover", c.get("crossover_rad_s")),
                        ("fastest controller pole", c.get("fastest_controller_pole_rad_s"))):
            if w is not None and math.isfinite(w) and w * Ts > ratio:
                slow[f"{n} {what}"] = w
    if slow:
        out.append(DesignWarning(
            "sampling_too_slow_for_bandwidth",
            f"sampling at Ts = {Ts:g} s (Nyquist {math.pi / Ts:.4g} rad/s) is slow for "
            + ", ".join(f"the {what} at {w:.4g} rad/s (omega Ts = {w * Ts:.3g})" for what, w in slow.items())
            + f"; omega Ts <= {ratio:g} wants Ts <= {ratio / max(slow.values()):.3g} s",
            {"sampling_period_s": Ts, "frequencies_rad_s": slow, "threshold": ratio}))
    out += scenario_warnings(design, envelope)
    return out
