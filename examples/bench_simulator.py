"""A stand-in for a test bench: an actuator with hidden parameters, run through an identification test.

This script is independent of the toolkit's engine: it writes the plant of the
paper's eqs (1)-(3) again, integrates it with scipy's ``solve_ivp`` (LSODA,
tight tolerances) between the samples of a proportional position loop
``u = K_p (x_ref - x_p)`` held by a zero-order hold, and adds white sensor
noise. The tests use it as the "hidden actuator" that ``ehss-design identify``
must recover, and it wrote ``examples/press_bench_log.csv``::

    ehss-design experiment --design examples/press.toml -o plan.csv
    python examples/bench_simulator.py plan.csv examples/press_bench_log.csv

The hidden actuator is the press of ``examples/press.toml`` with the
parameters in :data:`HIDDEN` changed (what a bench would reveal).
"""

import math
import sys

import numpy as np
from scipy.integrate import solve_ivp

#: The press's parameters as the "bench" has them (examples/press.toml has the nominal ones).
PRESS = {"m": 500.0, "A": 2.5e-3, "P_s": 21.0e6, "V_t": 1.2e-4, "beta_e": 1.0e9, "k_t": 4.0e-8,
         "B": 5.0e3, "C_t": 2.0e-12}
HIDDEN = dict(PRESS, beta_e=0.82e9, B=6.5e3, C_t=6.0e-12, k_t=4.3e-8)
#: The same press as a two-chamber cylinder behind a first-order valve with Coulomb friction
#: (examples/press.toml with [actuator] model = "two_chamber", a 5 ms valve and 200 N of Coulomb friction).
HIDDEN_TWO_CHAMBER = dict(HIDDEN, tau_v=3.5e-3, F_c=450.0, v_eps=1e-3)
#: Sensor noise: position [m], load pressure [Pa].
NOISE = {"x_p": 2e-6, "P_L": 3e4}


def rhs(t, x, u, p):
    """Eqs (1)-(3): ``m dv/dt = A P_L - B v``, ``V_t/(4 beta_e) dP_L/dt = Q_L - A v - C_t P_L``."""
    x_p, v, P_L = x
    radicand = p["P_s"] - math.copysign(1.0, u) * P_L if u != 0.0 else 0.0
    Q = p["k_t"] * u * math.sqrt(max(radicand, 0.0))
    return [v, (p["A"] * P_L - p["B"] * v) / p["m"], 4.0 * p["beta_e"] / p["V_t"] * (Q - p["A"] * v - p["C_t"] * P_L)]


def rhs_two_chamber(t, x, u, p):
    """A symmetric two-chamber cylinder behind a first-order valve, with Coulomb friction.

    ``tau dx_v/dt = u - x_v``; metering edges ``Q1 = k_o (x_v+ sqrt(P_s - P1) + x_v- sqrt(P1))``,
    ``Q2 = k_o (x_v+ sqrt(P2) + x_v- sqrt(P_s - P2))`` with ``k_o = sqrt(2) k_t`` (tank at 0 Pa);
    chambers ``(V_t/2 +- A x_p) / beta_e dP/dt = +-(Q - A v) - C_t (P1 - P2)``;
    ``m dv/dt = A (P1 - P2) - B v - F_c tanh(v / v_eps)``.
    """
    x_p, v, P1, P2, x_v = x
    k_o = math.sqrt(2.0) * p["k_t"]
    opening, closing = max(x_v, 0.0), min(x_v, 0.0)
    Q1 = k_o * (opening * math.sqrt(max(p["P_s"] - P1, 0.0)) + closing * math.sqrt(max(P1, 0.0)))
    Q2 = k_o * (opening * math.sqrt(max(P2, 0.0)) + closing * math.sqrt(max(p["P_s"] - P2, 0.0)))
    leak = p["C_t"] * (P1 - P2)
    V1, V2 = p["V_t"] / 2.0 + p["A"] * x_p, p["V_t"] / 2.0 - p["A"] * x_p
    friction = p["B"] * v + p["F_c"] * math.tanh(v / p["v_eps"])
    return [v, (p["A"] * (P1 - P2) - friction) / p["m"], p["beta_e"] / V1 * (Q1 - p["A"] * v - leak),
            p["beta_e"] / V2 * (-Q2 + p["A"] * v + leak), (u - x_v) / p["tau_v"]]


def run_test(t, x_ref, kp, params, u_max=10.0, two_chamber=False):
    """The noise-free states and commands of the P loop at the sample times ``t`` (rows: samples).

    The lumped model's states are ``x_p, v, P_L``; the two-chamber one's ``x_p, v, P1, P2, x_v``, starting
    at rest with both chambers at ``P_s / 2``.
    """
    x = np.array([0.0, 0.0, params["P_s"] / 2, params["P_s"] / 2, 0.0]) if two_chamber else np.zeros(3)
    f = rhs_two_chamber if two_chamber else rhs
    tol = [1e-13, 1e-11, 1e-4, 1e-4, 1e-12] if two_chamber else [1e-13, 1e-11, 1e-4]
    states = np.empty((t.size, x.size))
    commands = np.empty(t.size)
    for k in range(t.size):
        states[k] = x
        u = float(np.clip(kp * (x_ref[k] - x[0]), -u_max, u_max))
        commands[k] = u
        if k + 1 < t.size:
            x = solve_ivp(f, (t[k], t[k + 1]), x, args=(u, params), method="LSODA", rtol=1e-10,
                          atol=tol).y[:, -1]
    return states, commands


def noisy(states, seed, noise=NOISE):
    """Measured position and load pressure: the states plus white noise of ``noise``'s standard deviations."""
    rng = np.random.default_rng(seed)
    return (states[:, 0] + rng.normal(0.0, noise["x_p"], len(states)),
            states[:, 2] + rng.normal(0.0, noise["P_L"], len(states)))


def read_plan(path):
    """``(t, x_ref, K_p)`` of a plan written by ``ehss-design experiment``."""
    with open(path, encoding="utf-8") as handle:
        header = [line for line in handle if line.startswith("#")]
    kp = next(float(line.split("K_p =")[1].split()[0]) for line in header if "K_p =" in line)
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=len(header) + 1)
    return data[:, 0], data[:, 1], kp


def main(plan, output, seed=1):
    t, x_ref, kp = read_plan(plan)
    states, commands = run_test(t, x_ref, kp, HIDDEN)
    x_p, P_L = noisy(states, seed)
    rows = np.column_stack([t, commands, x_p, P_L])
    np.savetxt(output, rows, delimiter=",", fmt=["%.6f", "%.8g", "%.8g", "%.8g"],
               header="t [s],u [V],x_p [m],P_L [Pa]", comments="")


if __name__ == "__main__":
    main(*sys.argv[1:3])
