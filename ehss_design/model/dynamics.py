"""Plant, observer and control-law equations as plain numeric functions.

This is the single source of every right-hand side in the toolkit: the compiled
engine (:mod:`ehss_design.simulation.engine`) compiles these very functions with numba, and
the python-control I/O systems (:mod:`ehss_design.design.iosys`) call them as they are.
They take and return plain floats (scalars, tuples) and use only :mod:`math`, so
numba can compile them in ``nopython`` mode.

Units: SI throughout (m, m/s, m/s^2, Pa, N, V for the valve command ``u``).
"""

import math

__all__ = [
    "valve_flow",
    "plant_derivatives",
    "plant_acceleration",
    "load_pressure_at_rest",
    "cfo_derivatives",
    "cfo_estimate",
    "eso_derivatives",
    "bsmc_control",
    "bsmc_surface",
    "pid_control",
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
    :func:`ehss_design.model.plant.jerk_coefficients`.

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


def cfo_derivatives(z1, z2, z3, z4, x1, x2, x3, u, l1, l2, l3, filter_gain, R1, R2):
    """Right-hand side of the compensation function observer, eq (9).

    ``L e_c = l3 (x1 - z1) + l2 (x2 - z2) + l1 (x3 - z3)``;
    ``dz3 = f_k + R2 u + L e_c + z4`` with the nominal ``f_k = R1 x2``;
    ``dz4 = lambda L e_c`` (``filter_gain`` is ``lambda``).
    """
    correction = l3 * (x1 - z1) + l2 * (x2 - z2) + l1 * (x3 - z3)
    return z2, z3, R1 * x2 + R2 * u + correction + z4, filter_gain * correction


def cfo_estimate(z1, z2, z3, z4, x1, x2, x3, l1, l2, l3):
    """Lumped-disturbance estimate of the CFO, ``fhat_u = L e_c + z4`` (eq 9) [m/s^3]."""
    return l3 * (x1 - z1) + l2 * (x2 - z2) + l1 * (x3 - z3) + z4


def eso_derivatives(z1, z2, z3, z4, x1, x2, u, le1, le2, le3, le4, R1, R2):
    """Right-hand side of the fourth-order linear ESO driven by ``x1`` only.

    ``e = x1 - z1``; ``dz1 = z2 + le1 e``, ``dz2 = z3 + le2 e``,
    ``dz3 = f_k + R2 u + z4 + le3 e``, ``dz4 = le4 e``. The nominal
    ``f_k = R1 x2`` uses the measured velocity, as the CFO does, so that the
    ESO's error polynomial is exactly ``s^4 + le1 s^3 + le2 s^2 + le3 s + le4``.
    The estimate is ``z4``.
    """
    e = x1 - z1
    return z2 + le1 * e, z3 + le2 * e, R1 * x2 + R2 * u + z4 + le3 * e, le4 * e


def bsmc_surface(x1, x2, x3, xd, dxd, ddxd, k1, k2, c1, c2):
    """Tracking errors and sliding surface of the backstepping design, eqs (23)-(32).

    Returns ``(e1, e2, e3, S)`` with ``x2d = -k1 e1 + dx_d`` (26) and
    ``x3d = -k2 e2 - e1 + dx2d`` (30).
    """
    e1 = x1 - xd
    x2d = -k1 * e1 + dxd
    e2 = x2 - x2d
    dx2d = -k1 * (x2 - dxd) + ddxd
    x3d = -k2 * e2 - e1 + dx2d
    e3 = x3 - x3d
    return e1, e2, e3, c1 * e1 + c2 * e2 + e3


def bsmc_control(x1, x2, x3, xd, dxd, ddxd, dddxd, f_hat, k1, k2, k3, c1, c2, R1, R2):
    """Backstepping sliding mode control law, eq (37) [V].

    ``u = -[(c1 + c2 k1) x2 + c2 x3 + fhat + X_d + f_k + k3 S] / R2`` with
    ``X_d = -(c1 + c2 k1) dx_d - c2 ddx_d - dx3d`` and ``dx3d`` from eq (34);
    ``f_k = R1 x2`` and ``R2`` is the nominal input gain. ``f_hat`` is the
    observer's lumped-disturbance estimate.
    """
    S = bsmc_surface(x1, x2, x3, xd, dxd, ddxd, k1, k2, c1, c2)[3]
    dx3d = (-(k1 * k2 + 1.0) * x2 - (k1 + k2) * x3
            + (k1 * k2 + 1.0) * dxd + (k1 + k2) * ddxd + dddxd)
    X_d = -(c1 + c2 * k1) * dxd - c2 * ddxd - dx3d
    return -((c1 + c2 * k1) * x2 + c2 * x3 + f_hat + X_d + R1 * x2 + k3 * S) / R2


def pid_control(x1, x2, xd, dxd, integral, kp, ki, kd):
    """PID baseline ``u = kp e + ki int(e) + kd de/dt``, ``e = x_d - x1`` [V].

    ``de/dt = dx_d - x2`` uses the measured velocity (no derivative filter).
    ``integral`` is the integrator state, whose derivative is ``e``.
    """
    return kp * (xd - x1) + ki * integral + kd * (dxd - x2)


def saturate(u, u_max):
    """Clip ``u`` to ``[-u_max, u_max]``; ``u_max <= 0`` or infinite means no limit."""
    if u_max > 0.0 and u_max < math.inf:
        if u > u_max:
            return u_max
        if u < -u_max:
            return -u_max
    return u
