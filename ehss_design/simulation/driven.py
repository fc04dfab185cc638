"""An actuator alone, driven by a sampled valve command: what a bench log's command does to the model.

:func:`driven_response` integrates a design's actuator model
(:class:`~ehss_design.model.actuators.Actuator`: the paper's lumped model or a
two-chamber cylinder with its valve, friction and loads -- the one definition
the engine, the scipy reference and the linearisation come from) with RK4
while the command is held between the samples of ``t`` (a zero-order hold, as
a DAC does), and returns the states and the load pressure at the sample times.
The loop is generated for the model's number of states and compiled with numba
(no Python in it, the GIL released), so a 5-s log at 1 kHz costs about a
millisecond; identification (:mod:`ehss_design.studies.identify`) runs it
hundreds of times.
"""

import dataclasses
import functools
import math
import threading

import numba
import numpy as np

from ehss_design.errors import InputError
from ehss_design.results import Result, attached

__all__ = ["DrivenResponse", "driven_response", "delayed_grid", "step_size"]

#: RK4 step as a fraction of the model's fastest time constant: 0.2 keeps the local error of a
#: mode at (0.2)^5/120, about 3e-6 of its amplitude a step, far below a position sensor's noise.
_STEP_FRACTION = 0.2

_LOCK = threading.Lock()


def step_size(actuator, sample_period: float, command: float = 10.0) -> tuple:
    """``(h, substeps)``: the RK4 step [s] and the steps per sample for ``actuator`` at ``sample_period``.

    The step is ``0.2`` over the largest eigenvalue magnitude of the model's
    exact linearisation (:func:`~ehss_design.model.actuators.linearize`) at
    rest, with the valve closed and at ``command`` [V] (where the flow-pressure
    slope adds to the pressures' own pole): the hydraulic resonance, the
    pressure poles, the valve's and the smoothed friction's.
    """
    from ehss_design.model.actuators import linearize

    x0 = actuator.initial_state(0.0)
    fastest = 1e-9
    for u in (0.0, abs(command)):
        A = linearize(actuator, x0, u=u).A
        if A.size:
            fastest = max(fastest, float(np.max(np.abs(np.linalg.eigvals(A)))))
    substeps = max(1, int(math.ceil(sample_period * fastest / _STEP_FRACTION)))
    return sample_period / substeps, substeps


@dataclasses.dataclass(frozen=True)
class DrivenResponse(Result):
    """States of an actuator driven by a logged command, at the log's sample times.

    ``states`` is ``{name: array}`` for the model's states, plus ``P_L`` (the
    load pressure output) when it is not a state; ``valid`` is False when
    ``|P_L|`` reached the supply pressure (the orifice law no longer holds) or
    a state diverged.
    """

    model: str
    parameters: dict
    substeps: int
    valid: bool
    t: np.ndarray = attached()
    states: dict = attached()

    def __getitem__(self, name):
        return self.states[name]

    def to_dict(self) -> dict:
        return {"model": self.model, "parameters": self.parameters, "substeps": self.substeps, "valid": self.valid,
                "final_state": {k: float(v[-1]) for k, v in self.states.items()}}


def _source(n: int) -> str:
    """The RK4 loop for a model of ``n`` states (tuples written out: numba keeps them in registers)."""
    def tup(terms):
        return "(" + ", ".join(terms) + ",)"

    def shifted(k, c):
        return tup(f"x[{j}] + {c} * {k}[{j}]" for j in range(n))

    combined = tup(f"x[{j}] + h / 6.0 * (k1[{j}] + 2.0 * k2[{j}] + 2.0 * k3[{j}] + k4[{j}])" for j in range(n))
    finite = " and ".join(f"math.isfinite(x[{j}])" for j in range(n))
    def store(row, indent):
        return "\n".join(f"{indent}out[{row}, {j}] = x[{j}]" for j in range(n))

    return f'''
def run(t, u, x0, p, P_s, substeps, out, load_pressure):
    # t: the grid (the samples and the delayed command's switch times), u: the command over [t[i], t[i+1]),
    # substeps[i]: the RK4 steps of that interval
    x = {tup(f"x0[{j}]" for j in range(n))}
{store("0", "    ")}
    load_pressure[0] = outputs(x, 0.0, p)[3]
    for i in range(t.size - 1):
        h = (t[i + 1] - t[i]) / substeps[i]
        c = u[i]
        for _ in range(substeps[i]):
            k1 = derivatives(x, c, 0.0, 0.0, p)
            k2 = derivatives({shifted("k1", "0.5 * h")}, c, 0.0, 0.0, p)
            k3 = derivatives({shifted("k2", "0.5 * h")}, c, 0.0, 0.0, p)
            k4 = derivatives({shifted("k3", "h")}, c, 0.0, 0.0, p)
            x = {combined}
        pl = outputs(x, 0.0, p)[3]
        if not ({finite} and abs(pl) < P_s):
            for r in range(i + 1, t.size):
                for j in range({n}):
                    out[r, j] = out[i, j]
                load_pressure[r] = load_pressure[i]
            return False
{store("i + 1", "        ")}
        load_pressure[i + 1] = pl
    return True
'''


@functools.lru_cache(maxsize=None)
def _kernel(model):
    from ehss_design.simulation.kernels import _jitted

    namespace = {"math": math, "derivatives": _jitted(model.derivatives), "outputs": _jitted(model.outputs)}
    exec(compile(_source(len(model.states)), f"<driven {model.name}>", "exec"), namespace)
    return numba.njit(error_model="numpy", nogil=True)(namespace["run"])


def delayed_grid(t, u, delay: float, substeps: int) -> tuple:
    """The command at the valve for ``u`` held between the samples ``t`` and delayed by ``delay`` [s].

    The valve receives ``u_h(t - tau_d)`` (``u_h`` the held command) and 0 V (the valve centred, the
    command of a rest state) before ``t[0] + tau_d``: a held signal again, switching at the samples
    shifted by ``tau_d``. Returns ``(grid, command, steps, rows)``: the samples with the switch times
    that fall between them (one closer than 1e-9 of the shortest interval to a sample is that
    sample), the command over each ``[grid[k], grid[k+1])``, the RK4 steps of each interval (the
    samples' step ``h = max interval / substeps``, each interval cut into whole steps of at most
    ``h``, so a switch time is always a step boundary) and the grid rows of the samples. Without a
    delay the grid is ``t``, ``steps`` all ``substeps``.
    """
    intervals = np.diff(t)
    if delay <= 0.0:
        return t, u, np.full(intervals.size, int(substeps), dtype=np.int64), np.arange(t.size)
    tolerance = 1e-9 * float(np.min(intervals))
    switches = t + delay
    switches = switches[(switches > t[0] + tolerance) & (switches < t[-1] - tolerance)]
    nearest = np.abs(t[np.clip(np.searchsorted(t, switches), 0, t.size - 1)] - switches)
    below = np.abs(t[np.clip(np.searchsorted(t, switches) - 1, 0, t.size - 1)] - switches)
    switches = switches[np.minimum(nearest, below) > tolerance]
    grid = np.sort(np.concatenate([t, switches]))
    held = np.searchsorted(t, 0.5 * (grid[:-1] + grid[1:]) - delay, side="right") - 1
    command = np.append(np.where(held >= 0, u[np.maximum(held, 0)], 0.0), 0.0)
    h = float(np.max(intervals)) / substeps
    steps = np.maximum(1, np.ceil(np.diff(grid) / h * (1.0 - 1e-12))).astype(np.int64)
    return grid, command, steps, np.searchsorted(grid, t)


def driven_response(actuator, t, u, initial_state=None, substeps: int = None) -> DrivenResponse:
    """The actuator ``actuator`` driven by command ``u`` held between the samples ``t``.

    With a ``[valve] transport_delay`` tau_d (``actuator.transport_delay``) the valve receives
    ``u`` held and delayed by tau_d, and 0 V (the valve centred) before ``t[0] + tau_d``
    (:func:`delayed_grid`): the model is integrated over the samples and the delayed switch times,
    so a delay that is not a whole number of samples is exact too.

    Parameters
    ----------
    actuator : Actuator
        The model with its parameters (``design.actuator``); no load force, no perturbation.
    t, u : array_like
        Sample times [s] (strictly increasing) and the command at each [V], held until the next sample.
    initial_state : tuple, optional
        The model's states at ``t[0]``; default its rest state
        (:meth:`~ehss_design.model.actuators.Actuator.initial_state`).
    substeps : int, optional
        RK4 steps per sample; default from :func:`step_size`.

    Returns
    -------
    DrivenResponse
    """
    t = np.ascontiguousarray(t, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    if t.ndim != 1 or t.size < 2 or u.shape != t.shape:
        raise InputError("u", int(u.size), f"must have one value per sample time ({t.size})")
    model = actuator.model
    names = model.state_names
    x0 = actuator.initial_state(0.0) if initial_state is None else tuple(float(v) for v in initial_state)
    if len(x0) != len(names):
        raise InputError("initial_state", x0, f"must have one value per state ({', '.join(names)})")
    if substeps is None:
        _, substeps = step_size(actuator, float(np.max(np.diff(t))), float(np.max(np.abs(u))))
    with _LOCK:
        run = _kernel(model)
    grid, command, steps, rows = delayed_grid(t, u, actuator.transport_delay, int(substeps))
    out = np.empty((grid.size, len(names)))
    load_pressure = np.empty(grid.size)
    p = actuator.parameters
    valid = run(grid, command, np.asarray(x0, dtype=float), p, float(p.P_s), steps, out, load_pressure)
    if grid.size != t.size:
        out, load_pressure = out[rows], load_pressure[rows]
    states = dict(zip(names, out.T))
    states.setdefault("P_L", load_pressure)
    return DrivenResponse(model.name, dict(p._asdict()), int(substeps), bool(valid), t, states)
