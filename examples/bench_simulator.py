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
#: Sensor noise: position [m], load pressure [Pa].
NOISE = {"x_p": 2e-6, "P_L": 3e4}


def rhs(t, x, u, p):
    """Eqs (1)-(3): ``m dv/dt = A P_L - B v``, ``V_t/(4 beta_e) dP_L/dt = Q_L - A v - C_t P_L``."""
    x_p, v, P_L = x
    radicand = p["P_s"] - math.copysign(1.0, u) * P_L if u != 0.0 else 0.0
    Q = p["k_t"] * u * math.sqrt(max(radicand, 0.0))
    return [v, (p["A"] * P_L - p["B"] * v) / p["m"], 4.0 * p["beta_e"] / p["V_t"] * (Q - p["A"] * v - p["C_t"] * P_L)]


def run_test(t, x_ref, kp, params, u_max=10.0):
    """The noise-free states and commands of the P loop at the sample times ``t`` (rows: samples)."""
    x = np.zeros(3)
    states = np.empty((t.size, 3))
    commands = np.empty(t.size)
    for k in range(t.size):
        states[k] = x
        u = float(np.clip(kp * (x_ref[k] - x[0]), -u_max, u_max))
        commands[k] = u
        if k + 1 < t.size:
            x = solve_ivp(rhs, (t[k], t[k + 1]), x, args=(u, params), method="LSODA", rtol=1e-10,
                          atol=[1e-13, 1e-11, 1e-4]).y[:, -1]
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
