"""A bench test that identifies the actuator: steps and a multisine, in closed loop around a safe P controller.

:func:`experiment` sizes the test from the design:

* the **proportional controller** ``u = K_p (x_ref - x_p)``: on the linearised
  actuator the position loop is ``L = K_p K_v / (s (s^2/omega_h^2 + 2 zeta_h s/omega_h + 1))``
  with the no-load velocity gain ``K_v = k_t sqrt(P_s) A / (A^2 + C_t B)`` and the
  hydraulic natural frequency and damping (``omega_h``, ``zeta_h``, derived by
  sympy, :func:`~ehss_design.model.jerk_form.jerk_coefficients`). Its gain
  margin is ``2 zeta_h omega_h / (K_p K_v)`` (the phase crosses -180 deg at
  ``omega_h``), so ``K_p K_v = min(omega_h / 5, zeta_h omega_h / GAIN_MARGIN * 2)``
  gives a crossover well below the resonance and at least :data:`GAIN_MARGIN`;
* the **reference**: a staircase of steps (first :data:`STEP_SHARE` of the
  test), then a multisine with Schroeder phases (a low crest factor) over
  log-spaced frequencies from ``2/duration`` to ``1.5 omega_h`` (capped at
  a quarter of the sampling rate), so the resonance that fixes ``beta_e`` is
  excited, faded in and out so the command does not jump;
* its **size**: the steps and the multisine are each scaled to the largest
  amplitude whose peaks -- from the linearised loop sampled with a zero-order
  hold, simulated over the whole reference -- keep the position within
  :data:`LIMITS` ``["stroke"]`` of the half-stroke, the velocity within
  ``["velocity"]`` of the flow-limited velocity ``k_t u_max sqrt(P_s) / A``,
  the force ``A P_L`` within ``["force"]`` of ``P_s A`` and the command
  within ``["command"]`` of ``u_max``.
"""

import dataclasses
import math

import numpy as np

from ehss_design.errors import InputError
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.results import Result, attached

__all__ = ["ExperimentPlan", "experiment", "proportional_gain", "GAIN_MARGIN", "LIMITS", "STEP_SHARE"]

#: Gain margin of the test's proportional loop (a factor, 2 = 6 dB).
GAIN_MARGIN = 2.0
#: Fractions of the actuator's limits the test may use.
LIMITS = {"stroke": 0.25, "velocity": 0.5, "force": 0.3, "command": 0.8}
#: Share of the test spent on steps (the rest is the multisine).
STEP_SHARE = 0.2
#: Frequencies of the multisine.
COMPONENTS = 24
#: Command limit assumed when the design gives none [V].
DEFAULT_COMMAND_LIMIT = 10.0


@dataclasses.dataclass(frozen=True)
class ExperimentPlan(Result):
    """A bench test: reference ``x_ref(t)`` for a proportional position loop, and the numbers that sized it (SI).

    ``predicted`` holds the peaks the linearised loop predicts for the
    reference (position, velocity, force, command) beside the ``limits`` they
    were sized to.
    """

    proportional_gain: float
    crossover_rad_s: float
    gain_margin: float
    natural_frequency_rad_s: float
    damping_ratio: float
    velocity_gain: float
    frequencies_hz: tuple
    step_amplitude_m: float
    predicted: dict
    limits: dict
    settings: dict
    t: np.ndarray = attached()
    x_ref: np.ndarray = attached()


def proportional_gain(plant) -> tuple:
    """``(K_p [V/m], crossover [rad/s], gain margin, K_v [m/(s V)])`` of the safe test loop (module docstring)."""
    form = jerk_coefficients(plant)
    omega_h, zeta = form.natural_frequency, form.damping_ratio
    velocity_gain = plant.k_t * math.sqrt(plant.P_s) * plant.A / (plant.A**2 + plant.C_t * plant.B)
    crossover = min(omega_h / 5.0, 2.0 * zeta * omega_h / GAIN_MARGIN)
    return crossover / velocity_gain, crossover, 2.0 * zeta * omega_h / crossover, velocity_gain


def _sampled_loop(plant, kp, sample_period):
    """The linearised P loop sampled with a zero-order hold: ``(Phi, Gamma)`` of ``z+ = Phi z + Gamma r``.

    Plant at rest (eqs 1-3 linearised, ``K_q = k_t sqrt(P_s)``): states ``x_p, v, P_L``,
    output ``x_p``; the command ``u = K_p (r - x_p)`` is computed at each sample and held.
    """
    from scipy.linalg import expm

    p = plant
    c = 4.0 * p.beta_e / p.V_t
    A = np.array([[0.0, 1.0, 0.0], [0.0, -p.B / p.m, p.A / p.m], [0.0, -c * p.A, -c * p.C_t]])
    B = np.array([0.0, 0.0, c * p.k_t * math.sqrt(p.P_s)])
    M = np.zeros((4, 4))
    M[:3, :3], M[:3, 3] = A * sample_period, B * sample_period
    E = expm(M)
    Ad, Bd = E[:3, :3], E[:3, 3]
    C = np.array([1.0, 0.0, 0.0])
    return Ad - kp * np.outer(Bd, C), kp * Bd, kp


def _peaks(loop, reference, plant) -> dict:
    """Peak position, velocity, force ``A P_L`` and command of the sampled loop following ``reference``."""
    Phi, Gamma, kp = loop
    z = np.zeros(3)
    states = np.empty((reference.size, 3))
    for k, r in enumerate(reference):
        states[k] = z
        z = Phi @ z + Gamma * r
    command = kp * (reference - states[:, 0])
    return {"position_m": float(np.max(np.abs(states[:, 0]))), "velocity_m_s": float(np.max(np.abs(states[:, 1]))),
            "force_N": float(np.max(np.abs(plant.A * states[:, 2]))), "command_V": float(np.max(np.abs(command)))}


def experiment(design, *, duration: float = 5.0, sample_period: float = 1e-3) -> ExperimentPlan:
    """The identification test for ``design``'s actuator (see the module docstring).

    Parameters
    ----------
    design : Design
        The design (its plant, and ``[simulation] u_max`` for the command limit).
    duration : float
        Length of the test [s] (1 to 3600).
    sample_period : float
        Sampling period of the plan and of the log to record [s].

    Returns
    -------
    ExperimentPlan
    """
    from ehss_design.model.parameters import check_range

    duration = check_range("--duration", duration, 1.0, 3600.0, low_inclusive=True, unit="s")
    sample_period = check_range("--sample-period", sample_period, 1e-6, duration / 100.0, unit="s")
    plant = design.plant
    u_max = design.table("simulation").get("u_max") or DEFAULT_COMMAND_LIMIT
    if not math.isfinite(u_max) or u_max <= 0:
        u_max = DEFAULT_COMMAND_LIMIT
    kp, crossover, margin, kv = proportional_gain(plant)
    form = jerk_coefficients(plant)
    omega_h, zeta = form.natural_frequency, form.damping_ratio
    nyquist = math.pi / sample_period
    f_low = 2.0 / duration
    f_high = min(1.5 * omega_h, 0.5 * nyquist) / (2.0 * math.pi)
    if 0.5 * nyquist < omega_h:
        raise InputError("--sample-period", sample_period,
                         f"too slow to excite the actuator's resonance ({omega_h:.4g} rad/s), which fixes the "
                         f"bulk modulus: sample at least {2.0 * omega_h / math.pi:.4g} times a second")
    t = np.arange(0.0, duration + 0.5 * sample_period, sample_period)
    f = np.geomspace(f_low, f_high, COMPONENTS)
    f = np.round(f * duration) / duration                    # whole periods over the test
    f = np.unique(np.maximum(f, 1.0 / duration))
    k = np.arange(1, f.size + 1)
    phases = -np.pi * k * (k - 1) / f.size                   # Schroeder phases
    weights = 1.0 / f                                        # equal velocity per component
    step_end = STEP_SHARE * duration
    ramp = np.clip((t - step_end) / (0.1 * duration), 0.0, 1.0) * np.clip((duration - t) / (0.1 * duration), 0.0, 1.0)
    fade = np.sin(0.5 * np.pi * ramp) ** 2
    unit_sine = fade * np.sum(weights[:, None] * np.sin(2.0 * np.pi * f[:, None] * t + phases[:, None]), axis=0)
    unit_steps = np.zeros_like(t)
    edges = np.linspace(0.0, step_end, 5)
    for level, (a, b) in zip((1.0, -1.0, 0.5, 0.0), zip(edges[:-1], edges[1:])):
        unit_steps[(t >= a) & (t < b)] = level

    half = plant.stroke / 2.0
    v_limit = plant.k_t * u_max * math.sqrt(plant.P_s) / plant.A
    force_limit = plant.P_s * plant.A
    limits = {"position_m": half, "velocity_m_s": v_limit, "force_N": force_limit, "command_V": u_max}
    fractions = {"position_m": LIMITS["stroke"], "velocity_m_s": LIMITS["velocity"], "force_N": LIMITS["force"],
                 "command_V": LIMITS["command"]}
    # the loop is linear at this size (the valve's sqrt(P_s - P_L sign u) stays near sqrt(P_s) at 30 % of
    # the force), so each part is scaled to the limits from the peaks of its own unit response
    loop = _sampled_loop(plant, kp, sample_period)
    scales = []
    for unit in (unit_steps, unit_sine):
        peaks = _peaks(loop, unit, plant)
        scales.append(min(fractions[k] * limits[k] / peaks[k] for k in limits if peaks[k] > 0))
    step, scale = scales
    step = min(step, LIMITS["stroke"] * half)
    x_ref = scale * unit_sine + step * unit_steps
    predicted = _peaks(loop, x_ref, plant)
    excess = max(predicted[k] / (fractions[k] * limits[k]) for k in limits)
    if excess > 1.0:                 # the two parts' transients overlap a little
        x_ref = x_ref / excess
        step, predicted = step / excess, {k: v / excess for k, v in predicted.items()}
    settings = {"duration_s": duration, "sample_period_s": sample_period, "fractions": dict(LIMITS),
                "step_share": STEP_SHARE, "components": int(f.size)}
    return ExperimentPlan(kp, crossover, margin, omega_h, zeta, kv, tuple(float(x) for x in f), float(step),
                          predicted, limits, settings, t, x_ref)
