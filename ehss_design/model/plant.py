"""The plant: eqs (1)-(3) of the servo valve and cylinder as plain numeric functions.

This is the single source of the plant's right-hand side: the compiled engine
kernels (:mod:`ehss_design.simulation.kernels`) compile these very functions with
numba, the scipy reference and the python-control plant call them as they are,
and :mod:`ehss_design.model.symbolic` calls them with sympy symbols. They take
and return plain floats (scalars, tuples) and use only :mod:`math` and
arithmetic, so numba compiles them in ``nopython`` mode.

Units: SI throughout (m, m/s, m/s^2, Pa, N, V for the valve command ``u``).
"""

import math

__all__ = [
    "valve_flow",
    "plant_derivatives",
    "plant_acceleration",
    "load_pressure_at_rest",
    "saturate",
]


def valve_flow(u, P_L, k_t, P_s):
    """Load flow of the servo valve, eq (3): ``Q_L = k_t u sqrt(P_s - P_L sign u)`` [m^3/s].

    Where ``P_s - P_L sign(u) < 0`` the orifice formula no longer holds; the
    radicand is clipped at zero (no flow) and the engine records the event as a
    validity violation.
    """
    if u > 0.0:
        radicand = P_s - P_L
    elif u < 0.0:
        radicand = P_s + P_L
    else:
        return 0.0
    if radicand <= 0.0:
        return 0.0
    return k_t * u * math.sqrt(radicand)


def plant_derivatives(x_p, v, P_L, u, f_d, perturbation, m, A, B, beta_e, V_t, C_t, k_t, P_s, R1):
    """Time derivatives of the physical plant, eqs (1)-(3), with the paper's perturbation.

    States: piston position ``x_p`` [m], velocity ``v`` [m/s], load pressure
    ``P_L`` [Pa]. Inputs: valve command ``u`` [V], load force ``f_d`` [N].

    ``perturbation`` is the relative parameter perturbation ``delta(t)`` of
    Section 4 (``Delta R1 = delta R1``, ``Delta R2 = delta R2``, with
    ``delta = 0.1 sin(pi t)`` in the paper's cases, 0 for the nominal plant).
    It adds ``delta (R1 x2 + R2(P_L, u) u)`` to the jerk ``dddx_p``, i.e.
    ``(m/A) delta (R1 v + R2 u)`` to ``dP_L/dt``, which is exactly the
    perturbed jerk form of eqs (4)-(6) written in the physical states.
    ``R1`` is the jerk-form coefficient of eq (5), computed by
    :func:`ehss_design.model.jerk_form.jerk_coefficients`.

    Returns
    -------
    (dx_p, dv, dP_L) : tuple of float
    """
    flow = valve_flow(u, P_L, k_t, P_s)
    dx_p = v
    dv = plant_acceleration(v, P_L, f_d, m, A, B)
    dP_L = 4.0 * beta_e / V_t * (flow - A * v - C_t * P_L)
    if perturbation != 0.0:
        # R2(P_L, u) u = 4 A beta_e Q_L / (m V_t); times m/A gives 4 beta_e Q_L / V_t
        dP_L += perturbation * ((m / A) * R1 * v + 4.0 * beta_e / V_t * flow)
    return dx_p, dv, dP_L


def plant_acceleration(v, P_L, f_d, m, A, B):
    """Piston acceleration ``x3 = ddx_p = (A P_L - B v - f_d) / m`` from eq (1) [m/s^2]."""
    return (A * P_L - B * v - f_d) / m


def load_pressure_at_rest(f_d, A):
    """Load pressure that balances the load force at rest, ``P_L = f_d / A`` [Pa] (eq 1)."""
    return f_d / A


def saturate(u, u_max):
    """Clip ``u`` to ``[-u_max, u_max]``; ``u_max <= 0`` or infinite means no limit."""
    if u_max > 0.0 and u_max < math.inf:
        if u > u_max:
            return u_max
        if u < -u_max:
            return -u_max
    return u
