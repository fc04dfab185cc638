"""LADRC: linear active disturbance rejection control of order 1, 2 or 3, Gao's bandwidth parameterisation.

The industrial baseline an engineer would pick instead of CFO-BSMC. LADRC of
order ``n`` takes the plant as ``x1^(n) = f + b0 u``, everything but ``b0 u``
in the total disturbance ``f``, and estimates ``[x1, ..., x1^(n-1), f]`` with
a linear ESO of order ``n + 1`` driven by the position ``x1`` alone; the law
cancels the estimate of ``f`` and places ``n`` tracking poles:

    e = x1 - z_1,   dz_i = z_{i+1} + beta_i e  (i < n),   dz_n = f_hat + b0 u + beta_n e,
    df_hat = beta_{n+1} e,
    u = (sum_j k_j (x_d^(j) - z_{j+1}) + x_d^(n) - f_hat) / b0.

Gao (2003): every ESO pole at ``-omega_o`` and every tracking pole at
``-omega_c``; both gain sets are derived here by matching the characteristic
polynomials derived from the equations (:func:`observer_polynomial`,
:func:`tracking_polynomial`) with ``(s + omega)^m`` (order 3: ``beta = 4 w_o,
6 w_o^2, 4 w_o^3, w_o^4``, ``kp, kv, ka = w_c^3, 3 w_c^2, 3 w_c``; order 1:
``beta = 2 w_o, w_o^2``, ``kp = w_c``).

``b0`` from the nominal model, per order
-----------------------------------------
The jerk form at ``P_L = 0`` (eq 5) is ``dddx1 = R1 dx1 + R2 u + ...``, from
``u`` to ``x1`` ``G(s) = R2 / (s (s^2 - R1))`` with the hydraulic resonance
``omega_h = sqrt(-R1)`` (1.78 krad/s for the paper's plant).

* order 3: ``b0 = R2``, the plant's own gain from ``u`` to the jerk: ``G ->
  R2 / s^3`` above the resonance;
* order 1: ``b0 = -R2 / R1``, the integrator approximation: below the
  resonance ``R1 dx1 + R2 u ~ 0``, so ``dx1 ~ -(R2/R1) u`` and ``G -> (-R2/R1)
  / s``; ``-R2/R1`` is the valve's flow gain over the piston area, ``k_t
  sqrt(P_s) / A``, up to the damping and leakage terms of ``R1`` (0.035150
  against 0.034954 m/(s V) for the paper's plant);
* order 2: no band of frequencies where ``G`` is a double integrator, so
  ``b0`` is matched where the ESO must model the plant, at the observer
  bandwidth: ``b0 / omega_o^2 = |G(j omega_o)|``, ``b0 = R2 omega_o /
  |omega_h^2 - omega_o^2|`` (``-(R2/R1) omega_o`` well below the resonance;
  matched at ``omega_c`` instead, ten times smaller, the paper's plant is
  unstable at 450/45 rad/s).

The default rule (``[ladrc]`` keys left out)
--------------------------------------------
The observer bandwidth defaults to ``OBSERVER_OVER_RESONANCE * omega_h`` =
3 omega_h (5.34 krad/s for the paper's plant), above the resonance, and the
tracking bandwidth to a tenth of the observer's (the toolkit's rule for every
tracking bandwidth, the top of Gao's usual ``omega_o / omega_c = 3..10``). The
order follows where the observer is. Above half the resonance the order is 3
with ``b0 = R2``: the jerk form is the plant the ESO sees. At or below
``INTEGRATOR_UP_TO * omega_h`` = omega_h / 2 (an ``observer_bandwidth`` given
there) the order is 1 with ``b0 = -R2/R1``: up to omega_h / 2 the integrator
approximation's gain is within ``1 / (1 - 1/4)`` = 4/3 of the plant's
(``|G(j w)| w / b0 = omega_h^2 / |omega_h^2 - w^2|``), and beyond it the
resonance the model leaves out destabilises the loop (the paper's plant: PM 60
deg at 1 krad/s, unstable from 1.2 krad/s). Order 2 fits the plant in no band,
so the rule never picks it (``order = 2`` gives it; at 450/45 rad/s it is
stable, but its dominant pair is at -9.3 +- 17j rad/s and Case 2's mean error
is 7.4e-4 m). A third-order ESO below the resonance must cancel it and cannot
(at the paper's 450 rad/s: a 6.1 deg phase margin, Case 2 mean error 4.2 cm;
``order = 3`` reproduces it). The default (order 3 at 3 omega_h) has a 43.5
deg phase margin and Case 2's mean error is 8.9e-6 m (CFO-BSMC: 1.76e-6 m);
order 1 at 450/45 rad/s (``observer_bandwidth = 450``) has a 64.4 deg phase
margin and 9.2e-6 m.

One definition for every order
------------------------------
The order is a structural setting carried by the gains: the four states are
``z1`` (position), ``z2`` (velocity, orders 2 and 3), ``z3`` (acceleration,
order 3) and ``z4`` (the total disturbance ``f_hat``, every order); the
selectors ``s1, s2, s3`` (1 for the design's order, 0 for the others) route
``f_hat + b0 u`` into the chain's last derivative, and ``b0`` is a gain. So
one branch-free definition gives every order its engine kernel, scipy
reference, python-control blocks and exported code. A slot the order does not
use starts at zero, nothing drives it, and it decays at ``beta1`` (so the
linearised loop has no spurious pole at the origin); the exported code keeps
its one-term update.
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

__all__ = ["eso_derivatives", "control_law", "observer_polynomial", "tracking_polynomial", "placement_solutions",
           "gains", "TABLE", "design_gains", "CONTROLLER", "output", "rates", "DEFAULT_BANDWIDTH_RATIO",
           "OBSERVER_OVER_RESONANCE", "INTEGRATOR_UP_TO", "ORDERS", "SLOTS", "check_order", "hydraulic_resonance",
           "default_observer_bandwidth", "default_order", "input_gain", "used_gains", "idealised_poles", "describe"]

ORDERS = (1, 2, 3)
OBSERVER_GAINS = ("beta1", "beta2", "beta3", "beta4")
LAW_GAINS = ("kp", "kv", "ka")
STRUCTURE_GAINS = ("b0", "s1", "s2", "s3")
#: The state slots an order uses (``z4`` is the total disturbance of every order).
SLOTS = {1: (0, 3), 2: (0, 1, 3), 3: (0, 1, 2, 3)}


def eso_derivatives(z1, z2, z3, z4, x1, u, beta1, beta2, beta3, beta4, b0, s1, s2, s3):
    """Right-hand side of LADRC's linear ESO on ``x1`` for the order selected by ``s1, s2, s3``.

    Order 1: ``dz1 = z4 + b0 u + beta1 e``; order 2: ``dz1 = z2 + beta1 e``,
    ``dz2 = z4 + b0 u + beta2 e``; order 3: the chain through ``z3``; always
    ``dz4 = beta4 e``. Unused slots decay at ``beta1`` (module docstring).
    """
    e = x1 - z1
    drive = z4 + b0 * u
    return ((1 - s1) * z2 + s1 * drive + beta1 * e,
            s3 * z3 + s2 * drive + beta2 * e - s1 * beta1 * z2,
            s3 * drive + beta3 * e - (1 - s3) * beta1 * z3,
            beta4 * e)


def control_law(z1, z2, z3, z4, x_d, dx_d, ddx_d, dddx_d, kp, kv, ka, b0, s1, s2, s3):
    """LADRC's law with reference feed-forward [V]: cancel ``z4``, then the order's linear tracking law."""
    return (kp * (x_d - z1) + kv * (dx_d - z2) + ka * (ddx_d - z3) + s1 * dx_d + s2 * ddx_d + s3 * dddx_d - z4) / b0


def output(z, y, r, g, m):
    """``(u, f_hat)``: the law; for order 3 the estimate comparable with ``f_u``, ``z4 - R1 z2``.

    The toolkit's lumped disturbance ``f_u`` [m/s^3] excludes the nominal ``R1
    x2``. The total disturbance of orders 1 and 2 is a velocity or acceleration
    rate, not comparable with ``f_u``: their ``f_hat`` is 0.
    """
    u = control_law(z[0], z[1], z[2], z[3], r.x_d, r.dx_d, r.ddx_d, r.dddx_d, g.kp, g.kv, g.ka, g.b0,
                    g.s1, g.s2, g.s3)
    return u, g.s3 * (z[3] - m.R1 * z[1])


def rates(z, y, r, u, g, m):
    """``dz`` of the ESO with the applied command ``u``."""
    return eso_derivatives(z[0], z[1], z[2], z[3], y.x1, u, g.beta1, g.beta2, g.beta3, g.beta4, g.b0,
                           g.s1, g.s2, g.s3)


def check_order(order, field: str = "ladrc.order") -> int:
    """``order`` as an int of :data:`ORDERS`; an InputError naming ``field`` otherwise."""
    if isinstance(order, bool) or not isinstance(order, (int, float)) or order not in ORDERS:
        raise InputError(field, order, "must be 1, 2 or 3 (the LADRC's order)")
    return int(order)


def _selectors(order, kind=float):
    return {f"s{i}": kind(i == order) for i in ORDERS}


@functools.cache
def observer_polynomial(order: int = 3) -> sp.Expr:
    """``det(sI - A_e)`` of the order's ESO error dynamics against ``x1^(n) = f + b0 u``, ``df = 0``, derived.

    Also checks, from the same equations, that the slots the order does not
    use are driven by nothing and decay (an AssertionError otherwise).
    """
    order = check_order(order, "order")
    slots = SLOTS[order]
    unused = [i for i in range(4) if i not in slots]
    x = sp.symbols(f"x1:{order + 2}", real=True)           # x1, ..., x1^(n-1), f
    z = sp.symbols("z1:5", real=True)
    b, u = sp.symbols("b0 u", real=True)
    betas = list(sp.symbols(" ".join(OBSERVER_GAINS), positive=True))
    for i in unused:
        betas[i] = sp.Integer(0)
    dx = [x[i + 1] for i in range(order - 1)] + [x[order] + b * u, 0]
    dz = [sp.expand(r) for r in eso_derivatives(*z, x[0], u, *betas, b, *_selectors(order, sp.Integer).values())]
    for i in unused:           # an unused slot: dz_i = -beta1 z_i, and it enters no used slot's rate
        if sp.expand(dz[i] + betas[0] * z[i]) != 0 or any(sp.diff(dz[k], z[i]) != 0 for k in slots):
            raise AssertionError(f"LADRC order {order}: unused slot z{i + 1} is coupled ({dz[i]})")
    e = sp.symbols(f"e1:{order + 2}", real=True)
    estimate = {z[slot]: x[j] - e[j] for j, slot in enumerate(slots)}
    rates = sp.Matrix([sp.expand((dx[j] - dz[slot]).subs(estimate)) for j, slot in enumerate(slots)])
    A = rates.jacobian(sp.Matrix(e))
    if sp.simplify(rates - A * sp.Matrix(e)) != sp.zeros(order + 1, 1):
        raise AssertionError(f"LADRC order {order}: ESO error dynamics are not linear")
    return sp.expand((symbolic.s * sp.eye(order + 1) - A).det())


@functools.cache
def tracking_polynomial(order: int = 3) -> sp.Expr:
    """Characteristic polynomial of ``e1 = x1 - x_d`` under the order's law with exact estimates, derived."""
    order = check_order(order, "order")
    slots = SLOTS[order]
    e = sp.symbols(f"e0:{order}", real=True)                # e, de, ...
    x_d = sp.symbols("x_d dx_d ddx_d dddx_d", real=True)
    law = sp.symbols(" ".join(LAW_GAINS), positive=True)
    b, f = sp.symbols("b0 f", real=True)
    z = [sp.Integer(0)] * 4
    for j, slot in enumerate(slots[:-1]):
        z[slot] = x_d[j] + e[j]                               # z = x exactly
    z[3] = f
    gains = [law[j] if j < order else 0 for j in range(3)]
    u = control_law(*z, *x_d, *gains, b, *_selectors(order, sp.Integer).values())
    highest = sp.expand(f + b * u - x_d[order])              # x1^(n) = f + b0 u
    rows = [[1 if k == j + 1 else 0 for k in range(order)] for j in range(order - 1)]
    rows.append([sp.diff(highest, e[k]) for k in range(order)])
    A = sp.Matrix(rows)
    if sp.simplify(highest - sum(A[order - 1, k] * e[k] for k in range(order))) != 0:
        raise AssertionError(f"LADRC order {order}: tracking error dynamics are not linear and autonomous")
    return sp.expand((symbolic.s * sp.eye(order) - A).det())


@disk_cached
def placement_solutions(order: int = 3):
    """The order's observer and law gains as formulas in ``omega`` (poles at ``-omega``), derived.

    Cached on disk (:func:`ehss_design.model.cache.disk_cached`): solving costs
    half a second, which every process designing LADRC gains would pay.
    """
    w = symbolic.omega
    slots = SLOTS[check_order(order, "order")]
    obs = symbolic.place_coefficients(observer_polynomial(order),
                                      [sp.Symbol(OBSERVER_GAINS[i], positive=True) for i in slots],
                                      symbolic.pattern_polynomial("equal", w, order + 1))
    law = symbolic.place_coefficients(tracking_polynomial(order),
                                      [sp.Symbol(LAW_GAINS[j], positive=True) for j in range(order)],
                                      symbolic.pattern_polynomial("equal", w, order))
    return obs, law


@functools.cache
def _placement(order):
    w = symbolic.omega
    obs, law = placement_solutions(order)

    def lambdified(solution):
        names = sorted(solution, key=lambda g: (OBSERVER_GAINS + LAW_GAINS).index(g.name))
        return [g.name for g in names], sp.lambdify(w, [solution[k] for k in names], modules="math")

    return lambdified(obs.solutions[0]), lambdified(law.solutions[0])


def input_gain(model, order: int, observer_bandwidth: float = None) -> float:
    """``b0`` of the order from the nominal model ``(R1, R2)`` [m/(s^n V)] (the module docstring).

    Order 3: ``R2``; order 1: ``-R2/R1``; order 2: ``R2 omega_o / |R1 + omega_o^2|``
    at the observer bandwidth ``omega_o`` (required for order 2).
    """
    order = check_order(order)
    R1, R2 = float(model.R1), float(model.R2)
    if order == 3:
        return R2
    if R1 >= 0:
        raise InputError("ladrc.order", order, f"needs a hydraulic resonance (R1 < 0; the model has R1 = {R1:g})")
    if order == 1:
        return -R2 / R1
    if observer_bandwidth is None:
        raise InputError("observer_bandwidth", observer_bandwidth,
                         "order 2's b0 is matched at the observer bandwidth: give it")
    gap = abs(R1 + observer_bandwidth ** 2)
    if gap <= 1e-3 * abs(R1):
        raise InputError("ladrc.observer_bandwidth", observer_bandwidth,
                         f"is at the hydraulic resonance {math.sqrt(-R1):g} rad/s, where order 2's b0 is undefined")
    return R2 * observer_bandwidth / gap


def gains(observer_bandwidth, bandwidth, order: int = 3, b0: float = None) -> dict:
    """Every gain for the two bandwidths [rad/s], the order and ``b0``, unused ones zero.

    ``beta1..beta4`` (zero outside the order's slots), ``kp, kv, ka`` (zero
    beyond the order), ``b0`` and the selectors ``s1, s2, s3``. ``b0=None``
    gives the gains without ``b0`` and the selectors (the placement alone).
    """
    wo = check_bandwidth("ladrc.observer_bandwidth", observer_bandwidth)
    wc = check_bandwidth("ladrc.bandwidth", bandwidth)
    order = check_order(order)
    (obs_names, obs), (law_names, law) = _placement(order)
    values = dict.fromkeys(OBSERVER_GAINS + LAW_GAINS, 0.0)
    values.update(zip(obs_names, map(float, obs(wo))))
    values.update(zip(law_names, map(float, law(wc))))
    if b0 is None:
        return values
    if isinstance(b0, bool) or not isinstance(b0, (int, float)) or not math.isfinite(b0) or b0 == 0:
        raise InputError("b0", b0, "must be a finite non-zero number")
    return {**values, "b0": float(b0), **_selectors(order)}


def used_gains(values: dict, order: int) -> dict:
    """The gains the order reads (its observer slots, its law gains, ``b0``), without the selectors."""
    slots = SLOTS[check_order(order)]
    names = [OBSERVER_GAINS[i] for i in slots] + list(LAW_GAINS[:order]) + ["b0"]
    return {n: values[n] for n in names}


def idealised_poles(observer_bandwidth, bandwidth, order) -> list:
    """The designed poles with exact estimates: ``-omega_o`` (``n + 1`` times) and ``-omega_c`` (``n`` times)."""
    return [complex(-observer_bandwidth)] * (order + 1) + [complex(-bandwidth)] * order


TABLE = Table("ladrc", "Linear ADRC of order 1, 2 or 3 (Gao's bandwidth parameterisation): ESO poles at "
              "-observer_bandwidth, tracking poles at -bandwidth, b0 from the nominal model per order.", (
    Key("order", "integer", "the plant model x1^(n) = f + b0 u: 3 (b0 = R2), 1 (b0 = -R2/R1, the "
        "integrator below the resonance) or 2 (b0 matched at the observer bandwidth)", default=None,
        default_doc="1 with the observer at or below half the hydraulic resonance sqrt(-R1), else 3",
        low=1, high=3, low_inclusive=True),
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
#: Observer bandwidth / resonance up to which the rule takes order 1, the integrator (the module docstring).
INTEGRATOR_UP_TO = 0.5


def hydraulic_resonance(model) -> float:
    """``omega_h = sqrt(-R1)`` [rad/s] of the nominal model (``R1 < 0``: the jerk form's velocity coefficient)."""
    return math.sqrt(-float(model.R1)) if model.R1 < 0 else 0.0


def default_observer_bandwidth(design) -> float:
    """The rule's observer bandwidth [rad/s]: ``OBSERVER_OVER_RESONANCE * sqrt(-R1)``, above the resonance.

    A plant without a resonance (``R1 >= 0``) falls back to the ``[observer]`` bandwidth.
    """
    omega_h = hydraulic_resonance(design.nominal_model)
    return OBSERVER_OVER_RESONANCE * omega_h if omega_h > 0 else float(design.table("observer")["bandwidth"])


def default_order(model, observer_bandwidth) -> int:
    """The rule's order: 1 with the observer at or below ``INTEGRATOR_UP_TO sqrt(-R1)``, else (or no resonance) 3."""
    omega_h = hydraulic_resonance(model)
    return 1 if omega_h > 0 and observer_bandwidth <= INTEGRATOR_UP_TO * omega_h else 3


def design_gains(design):
    """Gains from ``[ladrc]`` (defaults: the rule of the module docstring)."""
    table = design.table("ladrc")
    model = design.nominal_model
    wo = table.get("observer_bandwidth")
    wo_from = "ladrc.observer_bandwidth"
    if wo is None:
        wo, wo_from = default_observer_bandwidth(design), "3 x hydraulic resonance sqrt(-R1)"
    wc = table.get("bandwidth")
    wc_from = "ladrc.bandwidth"
    if wc is None:
        wc, wc_from = DEFAULT_BANDWIDTH_RATIO * wo, "observer bandwidth x 0.1"
    order = table.get("order")
    order_from = "ladrc.order"
    if order is None:
        order = default_order(model, wo)
        order_from = ("observer above half the hydraulic resonance" if order == 3
                      else "observer at or below half the hydraulic resonance")
    order = check_order(order)
    b0_from = {1: "-R2/R1 (integrator below the resonance)", 2: "matched at omega_o", 3: "R2"}[order]
    if wc >= wo:
        raise InputError("ladrc.bandwidth", wc, f"must be below the observer bandwidth {wo:g} rad/s")
    try:
        b0 = input_gain(model, order, wo)
        values = gains(wo, wc, order, b0)
    except InputError as exc:
        raise default_bandwidth_error(exc, "ladrc", wc_from != "ladrc.bandwidth") from None
    return values, {
        "structure": {"method": f"order {order} ({order_from}), b0 = {b0_from}", "order": order,
                      "order_from": order_from, "b0": b0, "b0_from": b0_from},
        "observer": {"method": "pole placement", "bandwidth": wo, "pattern": "equal", "bandwidth_from": wo_from},
        "law": {"method": "pole placement", "bandwidth": wc, "pattern": "equal", "bandwidth_from": wc_from}}


def describe(provenance) -> str:
    """``"order 3, b0 = R2 = 1.1135e+05, observer 5340 rad/s, tracking 534 rad/s"`` from a LADRC gains' provenance."""
    s = provenance["structure"]
    return (f"order {s['order']}, b0 = {s['b0_from'].split(' (')[0]} = {s['b0']:.5g}, observer "
            f"{provenance['observer']['bandwidth']:.4g} rad/s, tracking {provenance['law']['bandwidth']:.4g} rad/s")


CONTROLLER = register(Controller(
    name="ladrc",
    label="LADRC",
    description="linear ADRC of order 1-3: ESO on x1 (poles at omega_o) + tracking law (poles at omega_c), "
                "b0 from the model",
    states=("z1", "z2", "z3", "z4"),
    gain_names=OBSERVER_GAINS + LAW_GAINS + STRUCTURE_GAINS,
    output=output,
    rates=rates,
    design_gains=design_gains,
    tables=(OBSERVER, TABLE),
    tunables=TUNABLES,
    style={"color": "#2ca02c", "linestyle": "-."},
    order=40,
    measurements=("x1",),   # its ESO is driven by the position only
))
