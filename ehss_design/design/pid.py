"""PID: the paper's linear baseline, ``u = kp e + ki int(e) + kd de/dt`` with ``e = x_d - x1``.

Gains are explicit in ``[pid]`` (the paper's are ``kp = 550, ki = 1600, kd =
0``) or come from a tracking bandwidth by the velocity-gain rule for
valve-controlled cylinders (:func:`gains_from_bandwidth`). The derivative uses
the measured velocity (``de/dt = dx_d - x2``, no filter). The integrator is
frozen while the valve command is saturated in the direction it pushes
(conditional-integration anti-windup).
"""

import dataclasses

from ehss_design.design.bsmc import default_bandwidth_error
from ehss_design.design.registry import Controller, Tunable, register
from ehss_design.errors import InputError
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import Validated, check_bandwidth, check_range, field
from ehss_design.model.schema import BANDWIDTH_RANGE, OBSERVER, Key, Table

__all__ = ["PIDGains", "PAPER_GAINS", "pid_control", "TABLE", "gains_from_bandwidth", "plant_velocity_model",
           "design_gains", "CONTROLLER", "output", "rates", "loop_poles"]


@dataclasses.dataclass(frozen=True)
class PIDGains(Validated):
    """PID gains [V/m, V/(m s), V s/m]."""

    kp: float = field(dataclasses.MISSING, unit="V/m", doc="proportional gain", low=0.0, high=1e12, symbol="k_p")
    ki: float = field(dataclasses.MISSING, unit="V/(m s)", doc="integral gain", low=0.0, high=1e15,
                      low_inclusive=True, symbol="k_i")
    kd: float = field(dataclasses.MISSING, unit="V s/m", doc="derivative gain", low=0.0, high=1e9,
                      low_inclusive=True, symbol="k_d")

    _table = "pid"


#: The paper's Section 4 PID gains (the gains of the paper's design).
PAPER_GAINS = PIDGains(kp=550.0, ki=1600.0, kd=0.0)


def pid_control(x1, x2, x_d, dx_d, integral, kp, ki, kd):
    """PID law ``u = kp e + ki int(e) + kd de/dt``, ``e = x_d - x1`` [V].

    ``de/dt = dx_d - x2`` uses the measured velocity (no derivative filter).
    ``integral`` is the integrator state, whose derivative is ``e``.
    """
    return kp * (x_d - x1) + ki * integral + kd * (dx_d - x2)


def output(z, y, r, g, m):
    """``(u, 0.0)``: the PID law; PID has no disturbance estimate."""
    return pid_control(y.x1, y.x2, r.x_d, r.dx_d, z[0], g.kp, g.ki, g.kd), 0.0


def rates(z, y, r, u, g, m):
    """``d(integral)/dt = x_d - x1``."""
    return (r.x_d - y.x1,)


def plant_velocity_model(plant) -> dict:
    """The linearised actuator at rest seen by a position loop: ``x1/u = K_v / (s (s^2/w_h^2 + 2 zeta_h s/w_h + 1))``.

    From the derived jerk form (5) at ``P_L = 0`` with ``P_L = (m x3 + B x2)/A``:
    ``dx3 = R1 x2 + R2 u + phi (m x3 + B x2)/A``, so ``w_h^2 = -(R1 + phi B/A)``,
    ``2 zeta_h w_h = -phi m/A`` and the velocity gain ``K_v = R2 / w_h^2``
    [m/(s V)]. ``w_h`` and ``zeta_h`` are taken from the jerk form's derived closed forms
    (:class:`~ehss_design.model.jerk_form.JerkCoefficients`), which equal these sums
    without their cancellation: ``R1`` and ``phi B/A`` both hold ``B^2/m^2``, which can
    exceed ``w_h^2`` by 40 orders of magnitude at the edges of the plant ranges.
    """
    jc = jerk_coefficients(plant)
    wh = jc.natural_frequency
    return {"velocity_gain": jc.R2 / wh ** 2, "natural_frequency": wh, "damping_ratio": jc.damping_ratio}


def gains_from_bandwidth(bandwidth, plant, *, integral_ratio=5.0, field_name: str = "pid.bandwidth") -> tuple:
    """PID gains by the velocity-gain rule for a valve-controlled cylinder.

    The position loop of an integrating actuator crosses over near its
    velocity gain ``K = kp K_v`` [1/s]. The rule sets ``K = min(omega_c,
    zeta_h w_h)`` -- the cap keeps the loop gain at the hydraulic resonance at
    or below 1/2, a gain margin of at least 6 dB (``K < 2 zeta_h w_h`` is the
    stability limit; Merritt, *Hydraulic Control Systems*, 1967, ch. 7) --
    puts the integral zero ``integral_ratio`` below the crossover
    (``ki = kp K / integral_ratio``), and uses no derivative (``kd = 0``),
    which would excite the lightly damped resonance.

    Returns
    -------
    (PIDGains, dict)
        The gains and the numbers of the rule (velocity gain, ``w_h``,
        ``zeta_h``, the loop gain used, whether the cap was active).
    """
    w = check_bandwidth(field_name, bandwidth)
    ratio = check_range(field_name.replace("bandwidth", "integral_ratio"), integral_ratio, 0.0, 1e6)
    model = plant_velocity_model(plant)
    cap = model["damping_ratio"] * model["natural_frequency"]
    loop_gain = min(w, cap)
    kp = loop_gain / model["velocity_gain"]
    try:
        gains = PIDGains(kp=kp, ki=kp * loop_gain / ratio, kd=0.0)
    except InputError as exc:        # the rule's gain, not one the user gave: say where it came from
        raise InputError(exc.field, exc.value, f"{exc.reason}, which the velocity-gain rule gives at "
                         f"{w:g} rad/s for this plant (K_v = {model['velocity_gain']:.3g} m/(s V)); give "
                         "[pid] kp, ki and kd instead") from None
    return gains, {**model, "loop_gain": loop_gain, "capped": loop_gain < w, "integral_ratio": ratio}


TABLE = Table("pid", "Gains of the PID baseline: all three explicitly, or from a tracking bandwidth by the "
              "velocity-gain rule (loop gain min(omega_c, zeta_h w_h), integral zero a factor integral_ratio "
              "below, no derivative).", (
    Key("kp", "number", "proportional gain", "V/m", None, 0.0, 1e12, default_doc="from the bandwidth"),
    Key("ki", "number", "integral gain", "V/(m s)", None, 0.0, 1e15, True, default_doc="from the bandwidth"),
    Key("kd", "number", "derivative gain", "V s/m", None, 0.0, 1e9, True, default_doc="from the bandwidth"),
    Key("bandwidth", "number", "tracking bandwidth omega_c (the loop gain before the cap)", default=None,
        default_doc="[observer] bandwidth / 10, unless the three gains are given", **BANDWIDTH_RANGE),
    Key("integral_ratio", "number", "crossover / integral zero", "", 5.0, 0.0, 1e6),
), owner="design.pid", exclusive=(("kp", "ki", "kd"), ("bandwidth",)))

#: The free parameters of the velocity-gain rule: the tracking bandwidth (the loop gain until the
#: cap zeta_h w_h) and the crossover / integral-zero ratio.
TUNABLES = (
    Tunable("pid.bandwidth", "tracking bandwidth omega_c", "rad/s", 1.0, 3.0e3, provenance=("law", "bandwidth"),
            role="tracking_bandwidth"),
    Tunable("pid.integral_ratio", "crossover / integral zero", "", 1.0, 100.0, provenance=("law", "integral_ratio")),
)

#: Tracking bandwidth of a design without PID gains or bandwidth: a tenth of the observer
#: bandwidth, the same rule as the BSMC's, so the baselines are designed alike.
DEFAULT_BANDWIDTH_RATIO = 0.1


def design_gains(design):
    """``[pid]``'s explicit gains, or the velocity-gain rule at its bandwidth."""
    table = design.table("pid")
    names = ("kp", "ki", "kd")
    given = [n for n in names if table.get(n) is not None]
    if given:
        if len(given) < 3:
            missing = [n for n in names if n not in given]
            raise InputError("pid", ", ".join(missing), "missing: give kp, ki and kd, or none and a bandwidth")
        if table.get("bandwidth") is not None:
            raise InputError("pid.bandwidth", table["bandwidth"], "give the three gains or a bandwidth, not both")
        return PIDGains(**{n: table[n] for n in names}).to_dict(), {"law": {"method": "explicit", "table": "pid"}}
    bandwidth = table.get("bandwidth")
    derived = bandwidth is None
    if derived:
        bandwidth = DEFAULT_BANDWIDTH_RATIO * design.table("observer")["bandwidth"]
    try:
        gains, rule = gains_from_bandwidth(bandwidth, design.plant, integral_ratio=table["integral_ratio"])
    except InputError as exc:
        raise default_bandwidth_error(exc, "pid", derived) from None
    return gains.to_dict(), {"law": {"method": "velocity-gain rule", "bandwidth": bandwidth,
                                     "bandwidth_from": "observer bandwidth x 0.1" if derived else "pid.bandwidth",
                                     **rule}}


CONTROLLER = register(Controller(
    name="pid",
    label="PID",
    description="the paper's PID baseline (kd = 0 in the paper, so a PI), derivative from the measured velocity",
    states=("integral",),
    gain_names=("kp", "ki", "kd"),
    output=output,
    rates=rates,
    design_gains=design_gains,
    tables=(OBSERVER, TABLE),
    tunables=TUNABLES,
    estimates_disturbance=False,
    integrators=("integral",),
    style={"color": "#7f7f7f", "linestyle": ":"},
    order=10,
    measurements=("x1", "x2"),   # the derivative term on the measured velocity
))


def loop_poles(gains: PIDGains, plant) -> list:
    """Closed-loop poles of the PID around the linearised actuator at rest [1/s], sorted by real part.

    With ``x1/u = K_v / (s (s^2/w_h^2 + 2 zeta_h s/w_h + 1))`` (:func:`plant_velocity_model`)
    and ``C = kp + ki/s + kd s``, the characteristic polynomial is
    ``s^2 (s^2/w_h^2 + 2 zeta_h s/w_h + 1) + K_v (kd s^2 + kp s + ki)``.
    """
    import numpy as np

    model = plant_velocity_model(plant)
    w, z, k = model["natural_frequency"], model["damping_ratio"], model["velocity_gain"]
    poly = np.array([1 / w ** 2, 2 * z / w, 1.0 + k * gains.kd, k * gains.kp, k * gains.ki])
    from ehss_design.numerics import canonical_roots

    return [complex(r) for r in canonical_roots(np.roots(poly))]
