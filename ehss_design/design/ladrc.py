"""LADRC: linear active disturbance rejection control with Gao's bandwidth parameterisation.

The industrial baseline an engineer would pick instead of CFO-BSMC. The plant is
taken as ``dddx1 = f + b0 u`` with ``b0`` the nominal ``R2`` (eq 5 at ``P_L =
0``) and everything else -- ``R1 x2`` included -- in the total disturbance
``f``. A fourth-order linear ESO driven by the position ``x1`` alone estimates
``[x1, x2, x3, f]``:

    e = x1 - z1,  dz1 = z2 + beta1 e,  dz2 = z3 + beta2 e,
    dz3 = z4 + b0 u + beta3 e,  dz4 = beta4 e,

with every pole at ``-omega_o``; the law cancels ``z4`` and places the tracking
poles at ``-omega_c``:

    u = (kp (x_d - z1) + kv (dx_d - z2) + ka (ddx_d - z3) + dddx_d - z4) / b0.

Both gain sets are derived by matching the derived characteristic polynomials
(:func:`observer_polynomial`, :func:`tracking_polynomial`) with ``(s +
omega)^n`` (Gao 2003: ``beta = 4 w_o, 6 w_o^2, 4 w_o^3, w_o^4``; ``kp, kv, ka =
w_c^3, 3 w_c^2, 3 w_c``).

Defaults (``[ladrc]``), the rule on the plant: the ESO of a third-order LADRC
estimates everything but ``b0 u`` as the total disturbance, the hydraulic
resonance ``omega_h = sqrt(-R1)`` (1.78 krad/s for the paper's plant, from the
nominal model) included. An observer below the resonance cannot follow it and
the loop is nearly unstable (at the paper's 450 rad/s: a 6.1 deg phase margin,
a dominant pair at -0.078 +- 1.46j rad/s, Case 2 mean error 4.2 cm), so the
default ``observer_bandwidth`` is above it, ``OBSERVER_OVER_RESONANCE *
omega_h`` = 3 omega_h (5.34 krad/s for the paper's plant), and ``bandwidth`` is a
tenth of it (534 rad/s), the toolkit's rule for every tracking bandwidth and
the top of Gao's usual ``omega_o / omega_c = 3..10``. With these, the paper's
plant linearised at rest (``ehss-design analyze closed-loop --controller
ladrc``) has a 43.5 deg phase margin and a sensitivity peak of 1.85, and Case
2's mean error is 8.9e-6 m (CFO-BSMC: 1.76e-6 m): a LADRC an engineer would
accept. (At 4 omega_h the continuous loop is as good, but forward Euler at
``Ts = 1e-4`` s is at its stability limit; at 3 omega_h the sampled loop is
stable up to 1.3e-4 s.) Setting ``observer_bandwidth`` (and ``bandwidth``) gives any other;
``observer_bandwidth = 450`` reproduces the badly specified comparison.
"""

import functools
import math

import sympy as sp

from ehss_design.design.bsmc import default_bandwidth_error
from ehss_design.design.registry import Controller, Tunable, register
from ehss_design.errors import InputError
from ehss_design.model import symbolic
from ehss_design.model.cache import disk_cached
from ehss_design.model.parameters import check_bandwidth
from ehss_design.model.schema import BANDWIDTH_RANGE, OBSERVER, Key, Table

__all__ = ["eso_derivatives", "control_law", "observer_polynomial", "tracking_polynomial", "gains",
           "TABLE", "design_gains", "CONTROLLER", "output", "rates", "DEFAULT_BANDWIDTH_RATIO",
           "OBSERVER_OVER_RESONANCE", "hydraulic_resonance", "default_observer_bandwidth"]

OBSERVER_GAINS = ("beta1", "beta2", "beta3", "beta4")
LAW_GAINS = ("kp", "kv", "ka")


def eso_derivatives(z1, z2, z3, z4, x1, u, beta1, beta2, beta3, beta4, b0):
    """Right-hand side of LADRC's fourth-order linear ESO on ``x1`` (total disturbance ``z4``)."""
    e = x1 - z1
    return z2 + beta1 * e, z3 + beta2 * e, z4 + b0 * u + beta3 * e, beta4 * e


def control_law(z1, z2, z3, z4, x_d, dx_d, ddx_d, dddx_d, kp, kv, ka, b0):
    """LADRC's law with reference feed-forward [V]: cancel ``z4``, then a linear tracking law."""
    return (kp * (x_d - z1) + kv * (dx_d - z2) + ka * (ddx_d - z3) + dddx_d - z4) / b0


def output(z, y, r, g, m):
    """``(u, z4)``: the law with ``b0 = R2``; the estimate is the ESO's total disturbance ``z4``.

    The toolkit's lumped disturbance ``f_u`` excludes the nominal ``R1 x2``, so
    the comparable estimate is ``z4 - R1 z2``.
    """
    u = control_law(z[0], z[1], z[2], z[3], r.x_d, r.dx_d, r.ddx_d, r.dddx_d, g.kp, g.kv, g.ka, m.R2)
    return u, z[3] - m.R1 * z[1]


def rates(z, y, r, u, g, m):
    """``dz`` of the ESO with the applied command ``u``."""
    return eso_derivatives(z[0], z[1], z[2], z[3], y.x1, u, g.beta1, g.beta2, g.beta3, g.beta4, m.R2)


@functools.cache
def observer_polynomial() -> sp.Expr:
    """``det(sI - A_e)`` of the ESO's error dynamics against ``dddx1 = f + b0 u``, ``df = 0``, derived."""
    x = sp.symbols("x1:5", real=True)
    z = sp.symbols("z1:5", real=True)
    b, u = sp.symbols("b0 u", real=True)
    betas = sp.symbols(" ".join(OBSERVER_GAINS), positive=True)
    dx = [x[1], x[2], x[3] + b * u, 0]
    dz = eso_derivatives(*z, x[0], u, *betas, b)
    e = sp.symbols("e1:5", real=True)
    rates = sp.Matrix([sp.expand((dx[i] - dz[i]).subs({z[j]: x[j] - e[j] for j in range(4)})) for i in range(4)])
    A = rates.jacobian(sp.Matrix(e))
    if sp.simplify(rates - A * sp.Matrix(e)) != sp.zeros(4, 1):
        raise AssertionError("LADRC ESO error dynamics are not linear")
    return sp.expand((symbolic.s * sp.eye(4) - A).det())


@functools.cache
def tracking_polynomial() -> sp.Expr:
    """Characteristic polynomial of ``e1 = x1 - x_d`` under the law with exact estimates, derived."""
    e = sp.symbols("e0:3", real=True)  # e, de, dde
    x_d = sp.symbols("x_d dx_d ddx_d dddx_d", real=True)
    gains = sp.symbols(" ".join(LAW_GAINS), positive=True)
    b, f = sp.symbols("b0 f", real=True)
    states = [x_d[0] + e[0], x_d[1] + e[1], x_d[2] + e[2], f]            # z = x exactly
    u = control_law(*states, *x_d, *gains, b)
    ddde = sp.expand(f + b * u - x_d[3])                                 # dddx1 = f + b0 u
    A = sp.Matrix([[0, 1, 0], [0, 0, 1], [sp.diff(ddde, e[0]), sp.diff(ddde, e[1]), sp.diff(ddde, e[2])]])
    if sp.simplify(ddde - sum(A[2, i] * e[i] for i in range(3))) != 0:
        raise AssertionError("LADRC tracking error dynamics are not linear and autonomous")
    return sp.expand((symbolic.s * sp.eye(3) - A).det())


@disk_cached
def placement_solutions():
    """The observer's and the law's gains as formulas in ``omega`` (poles at ``-omega``), derived.

    Cached on disk (:func:`ehss_design.model.cache.disk_cached`): solving costs
    half a second, which every process designing LADRC gains would pay.
    """
    w = symbolic.omega
    obs = symbolic.place_coefficients(observer_polynomial(), sp.symbols(" ".join(OBSERVER_GAINS), positive=True),
                                      symbolic.pattern_polynomial("equal", w, 4))
    law = symbolic.place_coefficients(tracking_polynomial(), sp.symbols(" ".join(LAW_GAINS), positive=True),
                                      symbolic.pattern_polynomial("equal", w, 3))
    return obs, law


@functools.cache
def _placement():
    w = symbolic.omega
    obs, law = placement_solutions()
    return ([sp.lambdify(w, [sol[k] for k in sorted(sol, key=lambda g: OBSERVER_GAINS.index(g.name))], modules="math")
             for sol in obs.solutions][0],
            [sp.lambdify(w, [sol[k] for k in sorted(sol, key=lambda g: LAW_GAINS.index(g.name))], modules="math")
             for sol in law.solutions][0])


def gains(observer_bandwidth, bandwidth) -> dict:
    """The seven gains for the two bandwidths [rad/s]: ``beta1..beta4`` and ``kp, kv, ka``."""
    wo = check_bandwidth("ladrc.observer_bandwidth", observer_bandwidth)
    wc = check_bandwidth("ladrc.bandwidth", bandwidth)
    obs, law = _placement()
    return {**dict(zip(OBSERVER_GAINS, map(float, obs(wo)))), **dict(zip(LAW_GAINS, map(float, law(wc))))}


TABLE = Table("ladrc", "Linear ADRC (Gao's bandwidth parameterisation): ESO poles at -observer_bandwidth, "
              "tracking poles at -bandwidth, b0 = nominal R2.", (
    Key("observer_bandwidth", "number", "ESO bandwidth omega_o", default=None,
        default_doc="3 sqrt(-R1): above the hydraulic resonance", **BANDWIDTH_RANGE),
    Key("bandwidth", "number", "tracking bandwidth omega_c", default=None, default_doc="observer_bandwidth / 10",
        **BANDWIDTH_RANGE),
), owner="design.ladrc")

#: Gao's two bandwidths, the tracking one below the observer's (:func:`design_gains` refuses others).
TUNABLES = (
    Tunable("ladrc.observer_bandwidth", "ESO bandwidth omega_o", "rad/s", 10.0, 3.0e4,
            provenance=("observer", "bandwidth"), role="observer_bandwidth"),
    Tunable("ladrc.bandwidth", "tracking bandwidth omega_c", "rad/s", 1.0, 3.0e3, below="ladrc.observer_bandwidth",
            provenance=("law", "bandwidth"), role="tracking_bandwidth"),
)

#: Tracking bandwidth / observer bandwidth when ``[ladrc] bandwidth`` is not given.
DEFAULT_BANDWIDTH_RATIO = 0.1
#: Default observer bandwidth / hydraulic resonance ``sqrt(-R1)`` (the module docstring).
OBSERVER_OVER_RESONANCE = 3.0


def hydraulic_resonance(model) -> float:
    """``omega_h = sqrt(-R1)`` [rad/s] of the nominal model (``R1 < 0``: the jerk form's velocity coefficient)."""
    return math.sqrt(-float(model.R1)) if model.R1 < 0 else 0.0


def default_observer_bandwidth(design) -> float:
    """The rule's observer bandwidth [rad/s]: ``OBSERVER_OVER_RESONANCE * sqrt(-R1)``, above the resonance.

    A plant without a resonance (``R1 >= 0``) falls back to the ``[observer]`` bandwidth.
    """
    omega_h = hydraulic_resonance(design.nominal_model)
    return OBSERVER_OVER_RESONANCE * omega_h if omega_h > 0 else float(design.table("observer")["bandwidth"])


def design_gains(design):
    """Gains from ``[ladrc]``'s two bandwidths (defaults: 3 ``sqrt(-R1)``, above the resonance, and a tenth of it)."""
    table = design.table("ladrc")
    wo = table.get("observer_bandwidth")
    wo_from = "ladrc.observer_bandwidth"
    if wo is None:
        wo, wo_from = default_observer_bandwidth(design), "3 x hydraulic resonance sqrt(-R1)"
    wc = table.get("bandwidth")
    wc_from = "ladrc.bandwidth"
    if wc is None:
        wc, wc_from = DEFAULT_BANDWIDTH_RATIO * wo, "observer bandwidth x 0.1"
    if wc >= wo:
        raise InputError("ladrc.bandwidth", wc, f"must be below the observer bandwidth {wo:g} rad/s")
    try:
        values = gains(wo, wc)
    except InputError as exc:
        raise default_bandwidth_error(exc, "ladrc", wc_from != "ladrc.bandwidth") from None
    return values, {
        "observer": {"method": "pole placement", "bandwidth": wo, "pattern": "equal", "bandwidth_from": wo_from},
        "law": {"method": "pole placement", "bandwidth": wc, "pattern": "equal", "bandwidth_from": wc_from}}


CONTROLLER = register(Controller(
    name="ladrc",
    label="LADRC",
    description="linear ADRC: fourth-order ESO on x1 (poles at omega_o) + tracking law (poles at omega_c), b0 = R2",
    states=("z1", "z2", "z3", "z4"),
    gain_names=OBSERVER_GAINS + LAW_GAINS,
    output=output,
    rates=rates,
    design_gains=design_gains,
    tables=(OBSERVER, TABLE),
    tunables=TUNABLES,
    style={"color": "#2ca02c", "linestyle": "-."},
    order=40,
))
