"""Closed-loop checks of the exported controller: a python-control discrete plant and a plain sampled loop.

Both integrate the plant of :mod:`ehss_design.model.plant` exactly as the
engine's sampled-controller option does
(:func:`ehss_design.simulation.engine.run` with ``EngineOptions(sample_period=Ts,
step=h)``): the command is held over the sample period ``Ts``, the plant is
advanced by ``Ts / h`` classical Runge-Kutta steps of ``h`` with the scenario's
load force ``f_d`` and perturbation ``delta`` evaluated at the stage times
``j h / 2``, and the measurements ``x1, x2, x3`` (``x3`` from eq 1) are taken
at the sample instants. Starting at rest (``P_L = f_d(0) / A``).

* :func:`discrete_plant` is that plant as a discrete
  :class:`control.NonlinearIOSystem` (``dt = Ts``), to join with
  ``DiscreteController.iosystem()`` by :func:`control.interconnect`;
  :func:`sampled_response` builds the loop and runs
  :func:`control.input_output_response`.
* :func:`run_controller` drives any ``step(y, r) -> u`` callable -- the
  generated Python class, the compiled C through ``ctypes`` -- with the same
  plant in a plain loop (much faster than python-control).
"""

import dataclasses

import numpy as np

from ehss_design.design import registry
from ehss_design.model import plant as plant_equations
from ehss_design.model.parameters import PlantParameters, check_range
from ehss_design.model.scenarios import SIGNALS, resolve
from ehss_design.results import Result
from ehss_design.simulation.engine import DEFAULT_STEP, plant_arguments, steps_per_period

__all__ = ["DEFAULT_STEP", "PLANT_STATES", "PLANT_OUTPUTS", "discrete_plant", "sampled_loop", "sampled_response",
           "run_controller", "SampledRun"]

PLANT_STATES = ["x_p", "v", "P_L"]
PLANT_OUTPUTS = ["x1", "x2", "x3", "P_L"]

_FD, _DELTA = SIGNALS.index("f_d"), SIGNALS.index("delta")


def _hold(sample_period, step) -> int:
    period = check_range("sample_period", sample_period, 0.0, 1.0, unit="s")
    return steps_per_period("sample_period", period, check_range("step", step, 0.0, 1.0, unit="s"))


class _Signals:
    """Scenario signals at the stage times ``j h / 2`` (the engine's grid), precomputed for ``duration``.

    :meth:`sample` gives ``(rows, j0)``: the rows of :data:`SIGNALS` as lists of
    floats and the index of sample ``k``'s instant in them (its stages follow).
    """

    def __init__(self, scenario, step, hold, duration):
        self.scenario, self.h, self.hold = scenario, step, hold
        self.rows = None
        if duration is not None:
            n_steps = int(round(duration / step)) + hold
            self.rows = scenario.signals(np.arange(2 * n_steps + 1) * (0.5 * step)).tolist()
        self._last = (None, None)

    def sample(self, k):
        first = 2 * k * self.hold
        if self.rows is not None and first + 2 * self.hold < len(self.rows[0]):
            return self.rows, first
        if self._last[0] != k:
            times = (first + np.arange(2 * self.hold + 1)) * (0.5 * self.h)
            self._last = (k, self.scenario.signals(times).tolist())
        return self._last[1], 0


def _advance(xp, v, pl, u, rows, j0, hold, h, P):
    """``hold`` RK4 steps of ``h`` with ``u`` held, from stage index ``j0`` of ``rows`` (as the engine's kernel)."""
    deriv = plant_equations.plant_derivatives
    m, A, B, beta_e, V_t, C_t, k_t, P_s, R1 = P
    fd, delta = rows[_FD], rows[_DELTA]
    for i in range(hold):
        j = j0 + 2 * i
        k1xp, k1v, k1pl = deriv(xp, v, pl, u, fd[j], delta[j], m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
        k2xp, k2v, k2pl = deriv(xp + 0.5 * h * k1xp, v + 0.5 * h * k1v, pl + 0.5 * h * k1pl, u, fd[j + 1],
                                delta[j + 1], m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
        k3xp, k3v, k3pl = deriv(xp + 0.5 * h * k2xp, v + 0.5 * h * k2v, pl + 0.5 * h * k2pl, u, fd[j + 1],
                                delta[j + 1], m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
        k4xp, k4v, k4pl = deriv(xp + h * k3xp, v + h * k3v, pl + h * k3pl, u, fd[j + 2], delta[j + 2],
                                m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
        xp += h / 6.0 * (k1xp + 2.0 * k2xp + 2.0 * k3xp + k4xp)
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        pl += h / 6.0 * (k1pl + 2.0 * k2pl + 2.0 * k3pl + k4pl)
    return xp, v, pl


def _initial_plant(plant, fd0):
    return 0.0, 0.0, plant_equations.load_pressure_at_rest(fd0, plant.A)


def discrete_plant(plant: PlantParameters, scenario, sample_period: float, step: float = DEFAULT_STEP, *,
                   duration: float = None, name: str = "plant"):
    """The plant sampled at ``sample_period`` as a discrete :class:`control.NonlinearIOSystem`.

    Parameters
    ----------
    plant : PlantParameters
        The true plant.
    scenario : Scenario or int or str
        Its load force ``f_d(t)`` and perturbation ``delta(t)`` act inside the
        plant (its reference is an input of the controller).
    sample_period : float
        ``Ts`` [s], ``dt`` of the system; an integer multiple of ``step``.
    step : float
        RK4 step ``h`` [s].
    duration : float, optional
        Precompute the signals for this long [s] (faster; otherwise each sample evaluates its own).

    Returns
    -------
    control.NonlinearIOSystem
        States ``x_p, v, P_L``; input ``u`` [V] (held over the period);
        outputs ``x1, x2, x3, P_L`` at the sample instant.
    """
    import control

    scenario = resolve(scenario)
    hold = _hold(sample_period, step)
    signals = _Signals(scenario, step, hold, duration)
    P = plant_arguments(plant)

    def index(t):
        return int(round(t / sample_period))

    def updfcn(t, x, w, params):
        rows, j0 = signals.sample(index(t))
        return np.array(_advance(float(x[0]), float(x[1]), float(x[2]), float(w[0]), rows, j0, hold, step, P))

    def outfcn(t, x, w, params):
        rows, j0 = signals.sample(index(t))
        fd = rows[_FD][j0]
        x3 = plant_equations.plant_acceleration(float(x[1]), float(x[2]), fd, plant.m, plant.A, plant.B)
        return np.array([x[0], x[1], x3, x[2]], dtype=float)

    return control.nlsys(updfcn, outfcn, inputs=["u"], outputs=PLANT_OUTPUTS, states=PLANT_STATES,
                         dt=sample_period, name=name)


def sampled_loop(discrete_controller, plant: PlantParameters, scenario, step: float = DEFAULT_STEP, *,
                 duration: float = None):
    """:func:`discrete_plant` and ``discrete_controller.iosystem()`` joined by :func:`control.interconnect`.

    Inputs ``x_d, dx_d, ddx_d, dddx_d``; outputs ``x1, x2, x3, P_L, u, f_hat``;
    states the plant's, then the controller's.
    """
    import control

    plant_block = discrete_plant(plant, scenario, discrete_controller.sample_period, step, duration=duration)
    controller_block = discrete_controller.iosystem(name="controller")
    inputs = list(registry.REFERENCES)
    outputs = PLANT_OUTPUTS + ["u", "f_hat"]
    return control.interconnect([plant_block, controller_block], inplist=inputs, outlist=outputs, inputs=inputs,
                                outputs=outputs, dt=discrete_controller.sample_period,
                                name=f"{discrete_controller.controller}_sampled_loop")


def sampled_response(discrete_controller, plant: PlantParameters, scenario, duration: float,
                     step: float = DEFAULT_STEP):
    """Run :func:`sampled_loop` on ``scenario`` for ``duration`` [s] with :func:`control.input_output_response`.

    Starts as the engine does: plant at rest, the controller's initial state
    for the first sample. Returns ``(loop, response)``; ``response.outputs``
    are at the sample instants ``k Ts``.
    """
    import control

    scenario = resolve(scenario)
    Ts = discrete_controller.sample_period
    hold = _hold(Ts, step)
    n = int(round(check_range("duration", duration, 0.0, 1e6, unit="s") / Ts))
    loop = sampled_loop(discrete_controller, plant, scenario, step, duration=duration)
    signals = _Signals(scenario, step, hold, duration)
    reference = np.array([[rows[i][j0] for i in range(4)] for rows, j0 in map(signals.sample, range(n + 1))]).T
    x0 = _initial_state(discrete_controller, plant, *signals.sample(0))
    times = np.arange(n + 1) * Ts
    return loop, control.input_output_response(loop, times, reference, x0)


def _initial_state(discrete_controller, plant, rows, j0):
    fd0 = rows[_FD][j0]
    xp, v, pl = _initial_plant(plant, fd0)
    y0 = (xp, v, plant_equations.plant_acceleration(v, pl, fd0, plant.m, plant.A, plant.B))
    z0 = discrete_controller.initial_state(y0, tuple(rows[i][j0] for i in range(4)))
    return np.concatenate([[xp, v, pl], z0])


@dataclasses.dataclass(frozen=True)
class SampledRun(Result):
    """A sampled closed loop of :func:`run_controller`: signals at the sample instants ``k Ts``.

    Attributes
    ----------
    t, x1, x2, x3, P_L, u : numpy.ndarray
        Time [s], position [m], velocity [m/s], acceleration [m/s^2], load
        pressure [Pa] and the command applied over the following period [V].
    reference : numpy.ndarray, shape (4, N + 1)
        ``x_d, dx_d, ddx_d, dddx_d`` given to the controller.
    settings : dict
    """

    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    x3: np.ndarray
    P_L: np.ndarray
    u: np.ndarray
    reference: np.ndarray
    settings: dict


def run_controller(step_function, plant: PlantParameters, scenario, sample_period: float, duration: float,
                   step: float = DEFAULT_STEP) -> SampledRun:
    """Drive ``step_function(y, r) -> u`` in closed loop with the plant, as the engine's sampled option does.

    Parameters
    ----------
    step_function : callable
        Called once per sample with ``y = (x1, x2, x3)`` and ``r = (x_d, dx_d,
        ddx_d, dddx_d)`` (tuples of floats); returns the command [V], held over
        the period (e.g. ``CFOController().step`` of the generated module, or a
        wrapper around the compiled C).
    plant : PlantParameters
        The true plant.
    scenario : Scenario or int or str
    sample_period, duration, step : float
        ``Ts``, the run's length and the RK4 step ``h`` [s].

    Returns
    -------
    SampledRun
    """
    scenario = resolve(scenario)
    hold = _hold(sample_period, step)
    n = int(round(check_range("duration", duration, 0.0, 1e6, unit="s") / sample_period))
    signals = _Signals(scenario, step, hold, duration)
    P = plant_arguments(plant)
    rows, j0 = signals.sample(0)
    xp, v, pl = _initial_plant(plant, rows[_FD][j0])
    m, A, B = plant.m, plant.A, plant.B
    accel = plant_equations.plant_acceleration
    record = []
    for k in range(n + 1):
        rows, j0 = signals.sample(k)
        y = (xp, v, accel(v, pl, rows[_FD][j0], m, A, B))
        r = (rows[0][j0], rows[1][j0], rows[2][j0], rows[3][j0])
        u = float(step_function(y, r))
        record.append((k * sample_period, xp, v, y[2], pl, u) + r)
        if k < n:
            xp, v, pl = _advance(xp, v, pl, u, rows, j0, hold, step, P)
    data = np.array(record).T
    out, reference = data[:6], data[6:]
    settings = {"scenario": scenario.to_dict(), "sample_period_s": sample_period, "step_s": step,
                "duration_s": n * sample_period, "plant": dataclasses.asdict(plant)}
    return SampledRun(*out, reference=reference, settings=settings)
