"""The benchmark's yardstick for the actuator engine: one closed loop written out by hand, not generated.

Issue 21's speed target compares the engine's 10-s Case 2 run on the actuator
of :data:`ehss_design.studies.bench.ACTUATOR_DESIGN` (a second-order valve, a
single-rod two-chamber cylinder, smoothed Coulomb friction, a spring) with "a
minimal hand-written kernel of the same model". :func:`eso_bsmc_two_chamber`
is that kernel: one numba function, classical RK4 at a fixed step, every
equation written out on scalars -- no registry, no template, no tuples of
states, no calls except ``math``:

* the plant of :mod:`ehss_design.model.actuators`' ``two_chamber_second_order_valve``
  (the two metering edges with ``k_o = sqrt(2) k_t``, position-dependent chamber
  volumes, internal and external leakage, viscous + Coulomb + Stribeck friction
  smoothed by ``tanh``, spring and gravity loads, the paper's perturbation
  ``delta`` on the pressure rates, the spool stops, the valve ``d2x_v/dt2 =
  omega_v^2 (clip(u) - x_v) - 2 zeta_v omega_v dx_v/dt``);
* the sensors of the design: the position quantised to the resolution
  (``floor(x / q + 1/2) q``), the true velocity, the acceleration reconstructed
  from the chamber pressures ``(A1 P1 - A2 P2 - F_f(v) - k_s x_p - F_g) / m``;
* the ESO-BSMC: the ESO driven by ``x1`` (``e = x1 - z1``; ``dz1 = z2 + l1 e``,
  ``dz2 = z3 + l2 e``, ``dz3 = R1 x2 + R2 u + z4 + l3 e``, ``dz4 = l4 e``) and
  the law (37) with ``fhat = z4``.

What makes the comparison fair: the same model, sensors, controller, step
(``h``) and scenario signals (the engine's grid ``S`` of the signals at every
half step, computed once outside the timing, as the engine's is cached);
the same numba options as the generated kernels
(:data:`ehss_design.simulation.kernels.JIT_OPTIONS`). It stores the position
every ``out_every`` steps (so that a test can check it is the same trajectory)
and nothing else: no other signals, no metrics, no validity checks, no noise,
no command limit (the benchmark's run has none). The rest state it starts from
is an argument (the engine computes it in the kernel; a few microseconds).
"""

import math

import numba

from ehss_design.simulation.kernels import JIT_OPTIONS

__all__ = ["eso_bsmc_two_chamber", "arguments"]


@numba.njit(cache=True, nogil=True, no_cpython_wrapper=True, forceinline=True, **JIT_OPTIONS)
def _rates(xp, v, P1, P2, xv, wv, z1, z2, z3, z4, S, jj, p, g, nominal, resolution):
    """The ten rates of the closed loop at one RK stage (signal column ``jj``)."""
    (m, A1, A2, beta_e, V1_0, V2_0, k_o, P_s, P_t, C_i, C_e, B, F_c, F_s, v_s, v_eps, k_s, F_g, limit,
     R1_true, omega_v, zeta_v) = p
    l1, l2, l3, l4, k1, k2, k3, c1, c2 = g
    R1, R2 = nominal
    x_d, dx_d, ddx_d, dddx_d = S[0, jj], S[1, jj], S[2, jj], S[3, jj]
    f_d, delta = S[5, jj], S[7, jj]
    # friction and the force of the pressures and the modelled loads
    friction = B * v + (F_c + F_s * math.exp(-(v / v_s) ** 2)) * math.tanh(v / v_eps)
    force = A1 * P1 - A2 * P2 - friction - k_s * xp - F_g
    # sensors: quantised position, true velocity, acceleration from the pressures
    x1 = math.floor(xp / resolution + 0.5) * resolution
    x2 = v
    x3 = force / m
    # ESO-BSMC: the law (37) with fhat = z4
    e1 = x1 - x_d
    e2 = x2 - (-k1 * e1 + dx_d)
    e3 = x3 - (-k2 * e2 - e1 - k1 * (x2 - dx_d) + ddx_d)
    surface = c1 * e1 + c2 * e2 + e3
    dx3d = -(k1 * k2 + 1.0) * x2 - (k1 + k2) * x3 + (k1 * k2 + 1.0) * dx_d + (k1 + k2) * ddx_d + dddx_d
    X_d = -(c1 + c2 * k1) * dx_d - c2 * ddx_d - dx3d
    u = -((c1 + c2 * k1) * x2 + c2 * x3 + z4 + X_d + R1 * x2 + k3 * surface) / R2
    e = x1 - z1
    # valve (spool stops), the two metering edges, the chambers
    spool = min(max(xv, -limit), limit)
    s_plus = max(spool, 0.0)
    s_minus = spool - s_plus
    Q1 = k_o * (s_plus * math.sqrt(max(P_s - P1, 0.0)) + s_minus * math.sqrt(max(P1 - P_t, 0.0)))
    Q2 = k_o * (s_plus * math.sqrt(max(P2 - P_t, 0.0)) + s_minus * math.sqrt(max(P_s - P2, 0.0)))
    V1 = V1_0 + A1 * xp
    V2 = V2_0 - A2 * xp
    leak = C_i * (P1 - P2)
    dP1 = beta_e / V1 * (Q1 - A1 * v - leak - C_e * P1) + delta * (0.5 * m * R1_true * v / A1 + beta_e * Q1 / V1)
    dP2 = beta_e / V2 * (-Q2 + A2 * v + leak - C_e * P2) - delta * (0.5 * m * R1_true * v / A2 + beta_e * Q2 / V2)
    dwv = omega_v * omega_v * (min(max(u, -limit), limit) - xv) - 2.0 * zeta_v * omega_v * wv
    return (v, (force - f_d) / m, dP1, dP2, wv, dwv,
            z2 + l1 * e, z3 + l2 * e, R1 * x2 + R2 * u + z4 + l3 * e, l4 * e)


@numba.njit(cache=True, nogil=True, **JIT_OPTIONS)
def eso_bsmc_two_chamber(S, h, n_steps, out_every, x0, p, g, nominal, resolution, positions):
    """Run the closed loop; ``positions[i]`` = ``x_p`` at step ``i out_every``; return the final ``x_p`` [m].

    ``x0 = (x_p, v, P1, P2, x_v, w_v)``; ``p`` the actuator parameters in
    :attr:`~ehss_design.model.actuators.PlantModel.parameters` order of
    ``two_chamber_second_order_valve``; ``g = (l1, l2, l3, l4, k1, k2, k3, c1,
    c2)``; ``nominal = (R1, R2)`` of the design model; ``resolution`` the
    position sensor's step [m] (> 0); ``S`` rows ``x_d, dx_d, ddx_d, dddx_d,
    ddddx_d, f_d, df_d, delta`` at times ``j h / 2``.
    """
    xp, v, P1, P2, xv, wv = x0
    z1 = z2 = z3 = z4 = 0.0
    half = 0.5 * h
    for n in range(n_steps + 1):
        if n % out_every == 0:
            positions[n // out_every] = xp
        if n == n_steps:
            break
        j = 2 * n
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9 = _rates(xp, v, P1, P2, xv, wv, z1, z2, z3, z4,
                                                        S, j, p, g, nominal, resolution)
        b0, b1, b2, b3, b4, b5, b6, b7, b8, b9 = _rates(
            xp + half * a0, v + half * a1, P1 + half * a2, P2 + half * a3, xv + half * a4, wv + half * a5,
            z1 + half * a6, z2 + half * a7, z3 + half * a8, z4 + half * a9, S, j + 1, p, g, nominal, resolution)
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = _rates(
            xp + half * b0, v + half * b1, P1 + half * b2, P2 + half * b3, xv + half * b4, wv + half * b5,
            z1 + half * b6, z2 + half * b7, z3 + half * b8, z4 + half * b9, S, j + 1, p, g, nominal, resolution)
        d0, d1, d2, d3, d4, d5, d6, d7, d8, d9 = _rates(
            xp + h * c0, v + h * c1, P1 + h * c2, P2 + h * c3, xv + h * c4, wv + h * c5,
            z1 + h * c6, z2 + h * c7, z3 + h * c8, z4 + h * c9, S, j + 2, p, g, nominal, resolution)
        w = h / 6.0
        xp += w * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        v += w * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        P1 += w * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        P2 += w * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        xv += w * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        wv += w * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
        z1 += w * (a6 + 2.0 * b6 + 2.0 * c6 + d6)
        z2 += w * (a7 + 2.0 * b7 + 2.0 * c7 + d7)
        z3 += w * (a8 + 2.0 * b8 + 2.0 * c8 + d8)
        z4 += w * (a9 + 2.0 * b9 + 2.0 * c9 + d9)
    return xp


def arguments(design, initial_load: float = 0.0, controller: str = "eso"):
    """``(x0, p, g, nominal, resolution)`` of :func:`eso_bsmc_two_chamber` for ``design`` (its actuator and gains).

    ``x0`` is the actuator at rest under the scenario's load at ``t = 0``, ``initial_load`` [N].
    """
    from ehss_design.model.jerk_form import jerk_coefficients

    actuator = design.actuator
    if actuator.name != "two_chamber_second_order_valve" or controller != "eso":
        raise ValueError("the hand-written kernel is the ESO-BSMC on a two-chamber cylinder with a second-order valve")
    if not actuator.acceleration_from_pressures or not actuator.sensors["position_resolution"] > 0.0:
        raise ValueError("the hand-written kernel reads x3 from the pressures and a quantised position")
    jc = jerk_coefficients(design.plant)
    return (tuple(actuator.initial_state(initial_load)), tuple(float(v) for v in actuator.parameters),
            tuple(float(v) for v in design.gains(controller).vector()), (float(jc.R1), float(jc.R2)),
            float(actuator.sensors["position_resolution"]))
