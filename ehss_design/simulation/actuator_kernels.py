"""Engine kernels of a controller on an actuator model: one compiled RK4 loop per (controller, plant model).

The paper's lumped model runs on the kernels of :mod:`ehss_design.simulation.kernels`
(unchanged). For any other registered :class:`~ehss_design.model.actuators.PlantModel`
this module writes the same loop with the plant's part generated from the
model's definition: its ``derivatives``, ``outputs`` and ``acceleration_rate``
are compiled with numba and called at every Runge-Kutta stage, together with
the controller's ``output`` and ``rates``. The state is one tuple ``(plant
states..., z...)``; the shared pieces -- the tuple arithmetic, ``record``,
``check``, ``settle``, the noise -- are those of :mod:`~ehss_design.simulation.kernels`
(same numba options, same on-disk cache directory, a source digest in the
module name).

Kernel arguments
----------------
``S``   signals at every RK stage time ``j h/2``;
``P``   the engine's plant tuple (only the supply pressure and the position limits are read, by ``check``);
``Q``   the actuator model's parameters, in :attr:`PlantModel.parameters` order;
``G``, ``M``, ``W``  gains, nominal model, windup signs (as for the paper's kernels);
``opts`` ``u_max`` (0: none), the three noise standard deviations, 1 if the controller estimates
``f_u``, 1 if the acceleration is reconstructed from the pressures, the position resolution [m],
the sampled controller's mode (1: linear, ``Ad, Bd``; 2: Euler steps of its rates), its
computation delay [samples] and the valve's transport delay [RK4 steps] (``run_sampled``, ``run_delayed``);
``Ad``, ``Bd``  the sampled controller's matrices (:mod:`ehss_design.design.discrete`; ``run_sampled``);
``F``   the sensor filter's ``A, B, C, D`` and rest gain, flattened
(:meth:`ehss_design.model.sensors.SensorFilter.flat`; ``(0.0,)`` without sensor dynamics);
``states`` (output) the plant states at every output sample.

``run_sampled`` is the sampled-data loop of :mod:`ehss_design.simulation.kernels`' ``run_sampled``
on the actuator model: every ``hold`` steps the controller reads the sensors, computes its command
and updates its state (the same generated ``discrete_*`` functions), the command is held and
reaches the valve ``delay`` samples later (the computation delay), then a further ``lag`` steps
later (the valve's transport delay, ``[valve] transport_delay`` in whole RK4 steps: whole samples
and any fraction of one at the step's resolution); the plant alone is integrated between samples.

``run_delayed`` is ``run`` (the continuous controller, noisy or not) with the valve receiving
``u(t - tau_d)``, ``tau_d`` = ``lag`` whole RK4 steps ``h`` (``opts[9]``), and 0 V (the valve
centred, the command of the rest state the run starts in) before ``t = tau_d``. At every stage
the controller computes its command from the stage's state, and its own rates see that command;
the plant's rates see the command the controller computed at the *same stage* of the step ``lag``
steps earlier, kept in a delay line of ``lag`` rows (the four stage commands, and the first one's
unsaturated value for the saturation record), allocated once per run. The stages at ``t + h/2``
thus read the two half-step commands of that step in their order: the second stage the one
computed at ``x_n + h/2 k1``, the third the one at ``x_n + h/2 k2``; the last stage reads the
command of that step's fourth stage (at ``x_n + h k3``), not the more accurate one of the next step's
first. With ``tau_d`` a whole number of steps this is exactly RK4 applied to the method-of-steps
system -- the solution on ``[t - tau_d, t]`` integrated beside the one on ``[t, t + tau_d]``, each
stage of the later one driven by the same stage of the earlier -- so it keeps RK4's order 4, the
derivative jumps of the delayed solution (at multiples of ``tau_d``) falling on step boundaries.
Reading one half-step command in both middle stages, or the next step's first command in the last,
breaks RK4's order conditions (the stages' states differ by O(h^2) and O(h^3)): on the two-chamber
loop of the tests, either converges at about second order (the error falling 3-5 times per halved
step) instead of fourth (16 times)
(tests/test_transport_delay.py checks the fourth-order convergence to the DDE reference of
:func:`ehss_design.simulation.reference.reference_solution`). ``u`` and ``u_raw`` are recorded
and checked at the valve (delayed), as in ``run_sampled``.

Sensors: the raw signals are ``x1`` quantised to the position resolution
(``round(x / q) q``), ``x2`` and ``x3`` (true, or from the pressures), each
plus the seeded Gaussian noise of ``opts`` held over the step. Without sensor
dynamics the controller reads them as they are (the kernel is the plain one).
With a sensor filter (:mod:`ehss_design.model.sensors`: anti-aliasing, the
filtered differentiator) its ``n_s`` states follow the plant's in the state
tuple ``(plant..., sensors..., z...)``, integrated in the same RK4 steps
(``ds = A s + B m``), and the controller reads ``y = C s + D m``; one module is
generated per filter structure (the number of states and whether there is a
filter; the bandwidths are the runtime ``F``). The sampled kernel integrates
the filter between samples too and then draws the noise every step.
"""

import hashlib
import inspect
from pathlib import Path

import numba

from ehss_design.design import registry
from ehss_design.model import actuators
from ehss_design.simulation import kernels as base

__all__ = ["kernel", "compile_kernel", "N_OPTIONS"]

#: Entries of ``opts``.
N_OPTIONS = 10
#: Bumped whenever the template changes meaning.
TEMPLATE_VERSION = "4"

_MODULES: dict = {}

_HEADER = '''"""Engine kernel of controller {name!r} on plant model {plant!r}, generated by
ehss_design.simulation.actuator_kernels.

Template version {version}; source digest {digest}. Do not edit: regenerated when anything changes.
"""
import collections
import math

import numba
import numpy as np

Gains = collections.namedtuple("Gains", {gains!r})
Params = collections.namedtuple("Params", {params!r})
JIT = {jit}
INNER = dict(JIT, no_cpython_wrapper=True)
STAGE = dict(INNER, forceinline=True)
'''


def _sensor_lines(ns, direct) -> list:
    """Body of ``measure``: the raw signals, the controller's ``y`` and the sensor states' rates ``ds``.

    ``F`` holds the sensor filter's ``A (ns x ns), B (ns x 3), C (3 x ns), D (3 x 3)`` row by row
    (:meth:`ehss_design.model.sensors.SensorFilter.flat`); with ``direct`` there is no filter (``y = m``).
    """
    t = base._tuple
    lines = ["o = plant_outputs(q, fd, p)",
             "x1 = math.floor(o[0] / resolution + 0.5) * resolution if resolution > 0.0 else o[0]",
             "m1 = x1 + n1", "m2 = o[1] + n2", "m3 = (o[4] if from_pressures else o[2]) + n3"]
    if direct:
        return lines + ["return Measurement(m1, m2, m3), (), o"]
    b, c, d = ns * ns, ns * ns + 3 * ns, ns * ns + 6 * ns
    raw = ("m1", "m2", "m3")

    def row(first, columns, terms):
        return " + ".join([f"F[{first + k}] * {v}" for k, v in enumerate(terms)][:columns]) or "0.0"

    states = [f"s[{j}]" for j in range(ns)]
    ys = [" + ".join(x for x in (row(c + i * ns, ns, states) if ns else "", row(d + 3 * i, 3, raw)) if x)
          for i in range(3)]
    ds = [row(i * ns, ns, states) + " + " + row(b + 3 * i, 3, raw) for i in range(ns)]
    return lines + [f"return Measurement({', '.join(ys)}), {t(ds)}, o"]


def _rest_lines(ns, direct) -> list:
    """Body of ``sensor_rest``: the sensor states at rest under the raw signals ``m`` and the ``y`` they give."""
    if direct:
        return ["return (), Measurement(m[0], m[1], m[2])"]
    t = base._tuple
    s0 = ns * ns + 6 * ns + 9
    rest = [" + ".join(f"F[{s0 + 3 * i + k}] * m[{k}]" for k in range(3)) for i in range(ns)]
    c, d = ns * ns + 3 * ns, ns * ns + 6 * ns
    ys = [" + ".join([f"F[{c + i * ns + j}] * s[{j}]" for j in range(ns)] + [f"F[{d + 3 * i + k}] * m[{k}]"
                                                                            for k in range(3)]) for i in range(3)]
    return [f"s = {t(rest)}", f"return s, Measurement({', '.join(ys)})"]


def _stage(nq, ns, nz, integrators, direct) -> str:
    t = base._tuple
    lines = [
        "q = " + t(f"x[{i}]" for i in range(nq)),
        "s = " + t(f"x[{nq + i}]" for i in range(ns)),
        "z = " + t(f"x[{nq + ns + i}]" for i in range(nz)),
        "fd = S[5, jj]",
        "r = Reference(S[0, jj], S[1, jj], S[2, jj], S[3, jj])",
        "y, ds, o = measure(q, s, fd, p, F, n1, n2, n3, from_pressures, resolution)",
        "u_raw, fh = output(z, y, r, g, m)",
        "u = saturate(u_raw, u_max)",
        "kz = rates(z, y, r, u, g, m)",
    ]
    if integrators:
        lines.append("kz = " + base._frozen(lambda i: (f"kz[{i}]", "0.0"), nz, integrators,
                                            "u != u_raw and W[{i}] * (u_raw - u) * kz[{i}] > 0.0"))
    lines += ["kq = plant_derivatives(q, u, fd, S[7, jj], p)",
              "jerk = acceleration_rate(q, kq, fd, S[6, jj], p)",
              "return " + t([f"kq[{i}]" for i in range(nq)] + [f"ds[{i}]" for i in range(ns)]
                            + [f"kz[{i}]" for i in range(nz)])
              + ", u_raw, u, fh, o[2], jerk, o[3]"]
    # the plant and the sensors under a held command (the sampled loop), the noise held over the step
    plant = ["q = " + t(f"x[{i}]" for i in range(nq)), "s = " + t(f"x[{nq + i}]" for i in range(ns)),
             "fd = S[5, jj]", "kq = plant_derivatives(q, u, fd, S[7, jj], p)",
             "y, ds, o = measure(q, s, fd, p, F, n1, n2, n3, from_pressures, resolution)",
             "return " + t([f"kq[{i}]" for i in range(nq)] + [f"ds[{i}]" for i in range(ns)])
             + ", o[2], acceleration_rate(q, kq, fd, S[6, jj], p), o[3]"]
    # the same stage with the valve receiving the delayed command ``ua`` (the controller's own ``u`` feeds its rates)
    delayed = [line.replace("plant_derivatives(q, u, ", "plant_derivatives(q, ua, ") for line in lines]
    return (base._function("STAGE", "measure(q, s, fd, p, F, n1, n2, n3, from_pressures, resolution)",
                           _sensor_lines(ns, direct))
            + base._function("STAGE", "sensor_rest(m, F)", _rest_lines(ns, direct))
            + base._function("STAGE", "stage(x, S, jj, p, g, m, n1, n2, n3, u_max, W, from_pressures, resolution, F)",
                             lines)
            + base._function("STAGE", "plant_stage(x, u, S, jj, p, F, n1, n2, n3, from_pressures, resolution)",
                             plant)
            + base._function("STAGE", "delayed_stage(x, S, jj, p, g, m, n1, n2, n3, u_max, W, from_pressures, "
                                      "resolution, F, ua)", delayed)
            + base.discrete_helpers(nz, integrators))


def _source(controller, model, digest, minimal: bool, ns: int = 0, direct: bool = True) -> str:
    nq, nz = len(model.states), len(controller.states)
    nqs = nq + ns                         # the plant's and the sensors' states, integrated together
    n = nqs + nz
    integrators = [controller.states.index(s) for s in controller.integrators]
    header = _HEADER.format(name=controller.name, plant=model.name, version=TEMPLATE_VERSION, digest=digest,
                            gains=list(controller.gain_names), params=[q.name for q in model.parameters],
                            jit=base._options_source(base.JIT_OPTIONS))
    init = ["g = Gains(*G)", "m = NominalModel(*M)", "p = Params(*Q)",
            "q0 = plant_initial_state(S[5, 0], p)", "o0 = plant_outputs(q0, S[5, 0], p)",
            # the sensors at rest under the rest state's (exact) signals, and what the controller reads there
            "s0, y0 = sensor_rest((o0[0], o0[1], o0[4] if from_pressures else o0[2]), F)"]
    if controller.initial_state is not None:
        init += ["r0 = Reference(S[0, 0], S[1, 0], S[2, 0], S[3, 0])", "z = initial_state(y0, r0, g, m)",
                 "z = " + base._tuple(f"float(z[{i}])" for i in range(nz))]
    else:
        init += ["z = " + base._tuple("0.0" for _ in range(nz))]
    init.append("x = " + base._tuple([f"float(q0[{i}])" for i in range(nq)] + [f"s0[{i}]" for i in range(ns)]
                                     + [f"z[{i}]" for i in range(nz)]))
    call = "stage({at}, S, {jj}, p, g, m, %s, u_max, W, from_pressures, resolution, F)"
    helpers = _stage(nq, ns, nz, integrators, direct)
    if minimal:
        noise = "0.0, 0.0, 0.0"
        body = (["u_max = 0.0", "from_pressures = False", "resolution = 0.0", "F = (0.0,)"]
                + ["W = " + base._tuple("0.0" for _ in range(max(nz, 1)))] + init
                + ["for n in range(n_steps):", "    j = 2 * n",
                   "    k1 = " + (call % noise).format(at="x", jj="j") + "[0]"]
                + base._step("x", n, call % noise) + ["return x[0]"])
        return header + helpers + base._function("dict(JIT, cache=True, nogil=True)",
                                                 "minimal(S, h, n_steps, Q, G, M)", body)

    # every continuous loop records the step's outputs (and the plant's states) every out_every steps, stops
    # after the last, and checks validity after each RK4 step
    recorded = (["    if n == next_out:",
                 "        i = n // out_every",
                 "        record(acc, out, store, i, t, ts, x[0], x[1], pl, x3, jerk, u, u_raw, fhat, S, j, M, "
                 "estimates)",
                 "        if store:"] + [f"            states[i, {k}] = x[{k}]" for k in range(nq)]
                + ["        next_out += out_every", "    if n == n_steps:", "        break"])
    checked = [f"    finite = finite_{n}(x)",
               "    stop, events = check(n, h, t, finite, x[0], x[1], pl, u, u_raw, P, events)",
               "    if stop:", "        settle(acc, events, n + 1, h, stop)", "        return 1"]

    def loop(noisy):
        noise = "n1, n2, n3" if noisy else "0.0, 0.0, 0.0"
        draws = ["    n1, n2, n3 = sensor_noise(seed, run_index, n, sd1, sd2, sd3)"] if noisy else []
        return (["for n in range(n_steps + 1):", "    j = 2 * n", "    t = n * h"] + draws
                + ["    k1, u_raw, u, fhat, x3, jerk, pl = " + (call % noise).format(at="x", jj="j")]
                + recorded + base._step("x", n, call % noise) + checked)

    def delayed_loop():
        # the valve's transport delay of ``lag`` whole RK4 steps: ``line[slot]`` holds the commands the
        # controller computed at the four stages of the step ``lag`` steps ago (and the first one's
        # unsaturated value); stage i of this step reads stage i of that step (the valve centred, 0 V, before)
        call = "delayed_stage({at}, S, {jj}, p, g, m, n1, n2, n3, u_max, W, from_pressures, resolution, F, {ua})"
        stages = []
        for k, c, jj in ((2, "0.5 * h", "j + 1"), (3, "0.5 * h", "j + 1"), (4, "h", "j + 2")):
            stages.append(f"    k{k}, c{k}_raw, c{k} = " + call.format(at=f"axpy_{n}(x, {c}, k{k - 1})", jj=jj,
                                                                      ua=f"line[slot, {k - 1}]") + "[:3]")
        return (["lag = int(opts[9])", "line = np.zeros((lag, 5))", "slot = 0",
                 "noisy = sd1 > 0.0 or sd2 > 0.0 or sd3 > 0.0", "n1 = 0.0", "n2 = 0.0", "n3 = 0.0",
                 "for n in range(n_steps + 1):", "    j = 2 * n", "    t = n * h",
                 "    if noisy:", "        n1, n2, n3 = sensor_noise(seed, run_index, n, sd1, sd2, sd3)",
                 "    u = line[slot, 0]", "    u_raw = line[slot, 4]",
                 "    k1, c1_raw, c1, fhat, x3, jerk, pl = " + call.format(at="x", jj="j", ua="u")]
                + recorded + stages
                + [f"    x = rk4_{n}(x, h, k1, k2, k3, k4)",
                   "    line[slot, 0] = c1", "    line[slot, 1] = c2", "    line[slot, 2] = c3",
                   "    line[slot, 3] = c4", "    line[slot, 4] = c1_raw", "    slot = slot + 1 if slot + 1 < lag else 0"]
                + checked)

    state_init = [
        "u_max = opts[0]", "sd1 = opts[1]", "sd2 = opts[2]", "sd3 = opts[3]", "estimates = opts[4] > 0.0",
        "from_pressures = opts[5] > 0.0", "resolution = opts[6]",
        "ts = out_every * h", "u_raw = 0.0", "u = 0.0", "fhat = 0.0",
        "start(acc)", "next_out = 0", f"events = {base.EVENTS_AT_START!r}",
    ] + init
    tail = ["settle(acc, events, n_steps, h, n_steps < 0)", "return 0"]
    signature = "S, h, n_steps, out_every, P, Q, G, M, W, opts, F, seed, run_index, store, out, states, acc"

    noise = "n1, n2, n3"
    plant_call = "plant_stage({at}, ua_now, S, {jj}, p, F, %s, from_pressures, resolution)" % noise
    stored = [f"            states[i, {k}] = q[{k}]" for k in range(nq)]
    sampled_init = (
        ["mode = int(opts[7])", "delay = int(opts[8])", "noisy = sd1 > 0.0 or sd2 > 0.0 or sd3 > 0.0",
         # the transport delay: the valve gets the held command of `lag` steps ago (centred before the first)
         "lag = int(opts[9])", "line_u = np.zeros(max(lag, 1))", "line_r = np.zeros(max(lag, 1))", "slot = 0",
         "period = hold * h", "q = " + base._tuple(f"x[{i}]" for i in range(nqs)),
         "z = " + base._tuple(f"x[{nqs + i}]" for i in range(nz)),
         # the stored state xi_0 = z_0 - K v_0, so that the first corrected state is z_0
         "z = discrete_start(z, y0, Reference(S[0, 0], S[1, 0], S[2, 0], S[3, 0]), Bd)",
         "n1 = 0.0", "n2 = 0.0", "n3 = 0.0", "urh = 0.0", "uh = 0.0", "fh = 0.0", "ua = 0.0", "ura = 0.0"]
        + [f"{v}{i} = 0.0" for i in range(1, base.MAX_DELAY + 1) for v in ("w", "r")])
    # without sensor dynamics the noise is drawn at the samples (what the controller reads); a sensor
    # filter sees the noise between samples too: then it is drawn every step, held over the step
    every_step = ns > 0
    sampled = (["for n in range(n_steps + 1):", "    j = 2 * n", "    t = n * h"]
               + (["    if noisy:", "        n1, n2, n3 = sensor_noise(seed, run_index, n, sd1, sd2, sd3)"]
                  if every_step else [])
               + ["    if n % hold == 0:"]
               + ([] if every_step else
                  ["        if noisy:", "            n1, n2, n3 = sensor_noise(seed, run_index, n // hold, sd1, sd2, sd3)"])
               + ["        ys = measure(" + base._tuple(f"q[{i}]" for i in range(nq)) + ", "
                  + base._tuple(f"q[{nq + i}]" for i in range(ns)) + ", S[5, j], p, F, n1, n2, n3, from_pressures, "
                  "resolution)[0]",
                  "        rs = Reference(S[0, j], S[1, j], S[2, j], S[3, j])",
                  "        urh, fh = output(discrete_corrected(z, ys, rs, Bd), ys, rs, g, m)",
                  "        uh = saturate(urh, u_max)",
                  "        z = discrete_update(z, ys, rs, uh, urh, g, m, Ad, Bd, W, period, mode)"]
               + base.delay_line()
               + ["    if lag > 0:",
                  "        held_u, held_r = line_u[slot], line_r[slot]",
                  "        line_u[slot], line_r[slot] = ua, ura",
                  "        slot = (slot + 1) % lag",
                  "        ua_now, ura_now = held_u, held_r",
                  "    else:",
                  "        ua_now, ura_now = ua, ura",
                  "    u_raw = ura_now", "    u = ua_now", "    fhat = fh",
                  "    k1, x3, jerk, pl = " + plant_call.format(at="q", jj="j"),
                  "    if n == next_out:",
                  "        i = n // out_every",
                  "        record(acc, out, store, i, t, ts, q[0], q[1], pl, x3, jerk, u, u_raw, fhat, S, j, M, "
                  "estimates)",
                  "        if store:"] + stored
               + ["        next_out += out_every", "    if n == n_steps:", "        break"]
               + base._step("q", nqs, plant_call)
               + ["    finite = " + " and ".join([f"finite_{nqs}(q)"] + [f"math.isfinite(z[{i}])" for i in range(nz)]),
                  "    stop, events = check(n, h, t, finite, q[0], q[1], pl, u, u_raw, P, events)",
                  "    if stop:", "        settle(acc, events, n + 1, h, stop)", "        return 1"])
    sampled_signature = ("S, h, n_steps, out_every, hold, P, Q, G, M, Ad, Bd, W, opts, F, seed, run_index, store, "
                         "out, states, acc")
    kernel_options = "dict(JIT, cache=True, nogil=True)"
    return (header + helpers
            + base._function(kernel_options, f"run({signature})",
                             ['"""The closed loop on the actuator model, exact measurements."""']
                             + state_init + loop(False) + tail)
            + base._function(kernel_options, f"run_noisy({signature})",
                             ['"""The closed loop on the actuator model, noisy measurements."""']
                             + state_init + loop(True) + tail)
            + base._function(kernel_options, f"run_delayed({signature})",
                             ['"""The closed loop on the actuator model, the valve ``opts[9]`` RK4 steps behind."""']
                             + state_init + delayed_loop() + tail)
            + base._function(kernel_options, f"run_sampled({sampled_signature})",
                             ['"""The sampled controller on the actuator model, a new command every ``hold`` steps."""']
                             + state_init + sampled_init + sampled + tail))


def _model_functions(model):
    return (model.derivatives, model.outputs, model.acceleration_rate, model.initial_state)


def _digest(controller, model, minimal, structure=(0, True)) -> str:
    h = hashlib.sha256()
    h.update(repr(structure).encode())
    h.update((TEMPLATE_VERSION + base.TEMPLATE_VERSION + numba.__version__).encode())
    h.update(registry.source_digest(controller).encode())
    for fn in _model_functions(model):
        try:
            h.update(inspect.getsource(fn).encode())
        except (OSError, TypeError):
            h.update(fn.__code__.co_code)
        h.update(f"{fn.__module__}.{fn.__qualname__}".encode())
    h.update(repr((model.state_names, [q.name for q in model.parameters])).encode())
    h.update(Path(actuators.__file__).read_bytes())
    h.update(Path(base.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(b"minimal" if minimal else b"full")
    return h.hexdigest()[:20]


def _cacheable(controller, model) -> bool:
    functions = [controller.output, controller.rates, controller.initial_state, *_model_functions(model)]
    return all(base._importable(f) for f in functions if f is not None)


def _inject(namespace, controller, model, ns=0) -> None:
    done = base._COPIES
    nq, nz = len(model.states), len(controller.states)
    namespace.update({**base._tuple_functions(nq + ns + nz), **base._tuple_functions(nq + ns),
        "output": base._jitted(controller.output, done),
        "rates": base._jitted(controller.rates, done),
        "plant_derivatives": base._jitted(model.derivatives, done),
        "plant_outputs": base._jitted(model.outputs, done),
        "acceleration_rate": base._jitted(model.acceleration_rate, done),
        "plant_initial_state": base._jitted(model.initial_state, done),
        "saturate": base._jitted(base.plant_equations.saturate, done),
        "Measurement": registry.Measurement,
        # a controller still reading r.xd (0.2's names) gets a reference with those field names
        "Reference": registry.LegacyReference if registry.reads_old_reference_names(controller) else registry.Reference,
        "NominalModel": registry.NominalModel,
        "sensor_noise": base.sensor_noise, "record": base.record, "check": base.check, "settle": base.settle,
        "start": base.start,
    })
    if controller.initial_state is not None:
        namespace["initial_state"] = base._jitted(controller.initial_state, done)


def _module(controller, model, minimal, structure=(0, True)):
    key = (controller.name, id(controller), model.name, id(model), minimal, structure)
    found = _MODULES.get(key)
    if found is not None:
        return found
    ns, direct = structure
    digest = _digest(controller, model, minimal, structure)
    source = _source(controller, model, digest, minimal, ns, direct)
    sensors = "" if direct else f"s{ns}_"
    name = f"ehss_design_actuator_kernel_{controller.name}_{model.name}_{'min_' if minimal else ''}{sensors}{digest}"
    path = base.cache_directory() / f"{name}.py" if _cacheable(controller, model) else None
    module = base._load(name, source, path, lambda namespace: _inject(namespace, controller, model, ns))
    _MODULES[key] = module
    return module


def kernel(controller, model, *, noisy: bool = False, minimal: bool = False, sampled: bool = False, sensors=None,
           delayed: bool = False):
    """The compiled kernel of ``controller`` on plant model ``model`` (names or definitions).

    ``run`` (exact measurements), ``run_noisy``, ``run_sampled`` (the sampled
    controller, noisy or not) or ``minimal`` (the benchmark's bare loop: no
    recording, metrics or options); each compiles on first call and is kept in
    numba's on-disk cache when every function it calls can be imported by name.
    ``sensors`` (a :class:`~ehss_design.model.sensors.SensorFilter`) sets the
    sensor states the kernel integrates (their values are the runtime argument
    ``F``); None or a direct one: none.
    """
    controller = registry.get(controller)
    model = actuators.get(model)
    if model.name == "paper":
        raise ValueError("the paper's model runs on ehss_design.simulation.kernels")
    structure = (0, True) if sensors is None or minimal else (sensors.n_states, sensors.direct)
    with base._LOCK:
        module = _module(controller, model, minimal, structure)
        if minimal:
            return module.minimal
        if sampled:
            return module.run_sampled
        if delayed:
            return module.run_delayed
        return module.run_noisy if noisy else module.run


def compile_kernel(controller, model, *, noisy: bool = False) -> None:
    """Compile (or load) the kernel for the engine's argument types by one run of one step."""
    import numpy as np

    controller, model = registry.get(controller), actuators.get(model)
    nz = max(len(controller.states), 1)
    p = [max(q.low, 1.0) if q.high >= 1.0 else q.low for q in model.parameters]
    kernel(controller, model, noisy=noisy)(
        base._dummy_signals(), 1e-4, 1, 1, (1.0,) * base.N_PLANT, tuple(float(v) for v in p),
        (1.0,) * len(controller.gain_names), (1.0, 1.0), (0.0,) * nz, (0.0,) * N_OPTIONS, (0.0,), 0, 0, False,
        np.zeros((1, len(base.OUTPUT_COLUMNS))), np.zeros((1, len(model.states))), np.zeros(base.N_ACC))
