"""The sensors between an actuator and its controller: where each measurement comes from, and its filters.

A controller reads ``y = (x1, x2, x3)`` (position [m], velocity [m/s],
acceleration [m/s^2]); each controller declares which of them it reads
(:attr:`ehss_design.design.registry.Controller.measurements`). The design's
``[sensors]`` table says where each comes from:

``x1``
    the position sensor (quantised to ``position_resolution``, noise ``noise_std[0]``);
``x2``
    ``velocity = "measured"`` (a velocity sensor, noise ``noise_std[1]``), ``"filter"``
    (the filtered differentiator below) or ``"none"``;
``x3``
    ``acceleration = "measured"`` (an accelerometer, noise ``noise_std[2]``),
    ``"pressures"`` (``m x3 = A1 P1 - A2 P2 - friction - modelled loads``, noise from
    ``pressure_noise``), ``"filter"`` or ``"none"``.

The raw signals ``m = (m1, m2, m3)`` -- the sensed position, the velocity
sensor's and the acceleration source's signals, noise included -- pass a linear
time-invariant sensor filter ``ds/dt = A s + B m``, ``y = C s + D m``
(:class:`SensorFilter`), whose two parts are:

**Anti-aliasing** (``anti_aliasing_bandwidth = w_a`` [rad/s]): a first-order
low-pass ``w_a / (s + w_a)`` on each channel in use, ``da_i/dt = w_a (m_i -
a_i)``, before the controller reads (and, for a sampled controller, samples) it.

**Filtered differentiator** (``derivative_filter_bandwidth = w_f`` [rad/s]):
the critically damped second-order state-variable filter of the (anti-aliased)
position ``p``, ``dp_f/dt = v_f``, ``dv_f/dt = w_f^2 (p - p_f) - 2 w_f v_f``,
i.e. ``H(s) = w_f^2 / (s + w_f)^2``; its velocity estimate is ``v_f = s H(s)
p`` and its acceleration estimate ``dv_f/dt = s^2 H(s) p``.

Both are realised in continuous time (analog filters, or digital ones running
far above the controller's rate): the simulations integrate their states with
the plant's by the same RK4 steps, the sampled-data loop samples their outputs
with the other sensors (the plant and the sensors discretised together under
the zero-order hold), and the linearised loop has them in series between the
plant's outputs and the controller's inputs. Without ``[sensors]`` (or with
neither filter and every source measured) there is no sensor state and ``y =
m``: the paper's exact measurements.
"""

import dataclasses

from ehss_design.errors import InputError
from ehss_design.results import Result

__all__ = ["SensorFilter", "sensor_filter", "VELOCITY_SOURCES", "ACCELERATION_SOURCES", "MEASUREMENT_FIELDS",
           "check_served", "describe_source"]

#: Where the velocity x2 comes from (``[sensors] velocity``).
VELOCITY_SOURCES = ("measured", "filter", "none")
#: Where the acceleration x3 comes from (``[sensors] acceleration``).
ACCELERATION_SOURCES = ("measured", "pressures", "filter", "none")
#: The ``[sensors]`` key that says where each measurement comes from.
MEASUREMENT_FIELDS = {"x1": None, "x2": "velocity", "x3": "acceleration"}
_UNITS = ("m", "m/s", "m/s^2")
_NAMES = {"x1": "position", "x2": "velocity", "x3": "acceleration"}


@dataclasses.dataclass(frozen=True)
class SensorFilter(Result):
    """The sensors' dynamics ``ds/dt = A s + B m``, ``y = C s + D m`` (module docstring).

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        ``(n, n)``, ``(n, 3)``, ``(3, n)``, ``(3, 3)``; ``n`` may be 0.
    states : tuple of str
        ``aa_x1, aa_x2, aa_x3`` (anti-aliasing of the channels in use), ``df_p``, ``df_v``
        (the differentiator's filtered position [m] and velocity [m/s]).
    units : tuple of str
        SI unit of each state.
    sources : dict
        ``x1, x2, x3`` -> ``measured``, ``pressures``, ``filter`` or ``none``.
    anti_aliasing_bandwidth, derivative_filter_bandwidth : float or None
        ``w_a``, ``w_f`` [rad/s]; None: no such filter.
    """

    A: object
    B: object
    C: object
    D: object
    states: tuple
    units: tuple
    sources: dict
    anti_aliasing_bandwidth: object = None
    derivative_filter_bandwidth: object = None

    @property
    def n_states(self) -> int:
        """Number of sensor states."""
        return len(self.states)

    @property
    def direct(self) -> bool:
        """No sensor dynamics and every channel passed as it is (``y = m``): the kernels' plain path."""
        import numpy as np

        return self.n_states == 0 and bool(np.array_equal(self.D, np.eye(3)))

    def rest_gain(self):
        """``S0`` with ``s = S0 m`` at rest under constant raw signals ``m`` (``-A^{-1} B``; every pole is stable)."""
        import numpy as np

        if self.n_states == 0:
            return np.zeros((0, 3))
        return -np.linalg.solve(self.A, self.B)

    def rest_state(self, m):
        """The sensor states at rest under the constant raw signals ``m``."""
        import numpy as np

        return self.rest_gain() @ np.asarray(m, dtype=float)

    def flat(self) -> tuple:
        """``A, B, C, D, S0`` row by row as one tuple of floats: the kernels' argument ``F``."""
        import numpy as np

        return tuple(float(v) for M in (self.A, self.B, self.C, self.D, self.rest_gain()) for v in np.ravel(M))

    def system(self, name: str = "sensors"):
        """The filter as a :class:`control.StateSpace`: inputs ``m1, m2, m3``, outputs ``y1, y2, y3``."""
        import numpy as np

        import control

        n = self.n_states
        A = self.A if n else np.zeros((0, 0))
        return control.ss(A, self.B.reshape(n, 3), self.C.reshape(3, n), self.D,
                          inputs=["m1", "m2", "m3"], outputs=["y1", "y2", "y3"],
                          states=list(self.states) or None, name=name)

    def to_dict(self) -> dict:
        """Sources, bandwidths, states and matrices, JSON-safe."""
        return {"sources": dict(self.sources), "anti_aliasing_bandwidth": self.anti_aliasing_bandwidth,
                "derivative_filter_bandwidth": self.derivative_filter_bandwidth, "states": list(self.states),
                "units": list(self.units), "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist()}


def sensor_filter(sensors: dict) -> SensorFilter:
    """The :class:`SensorFilter` of a complete ``[sensors]`` table (checked: one-line errors naming the key)."""
    import numpy as np

    velocity = sensors.get("velocity", "measured")
    acceleration = sensors.get("acceleration", "measured")
    w_a = sensors.get("anti_aliasing_bandwidth")
    w_f = sensors.get("derivative_filter_bandwidth")
    differentiating = "filter" in (velocity, acceleration)
    if differentiating and w_f is None:
        field = "velocity" if velocity == "filter" else "acceleration"
        raise InputError("sensors.derivative_filter_bandwidth", None,
                         f"missing (required for {field} = \"filter\": the differentiator's bandwidth in rad/s)")
    if not differentiating and w_f is not None:
        raise InputError("sensors.derivative_filter_bandwidth", w_f,
                         "applies only when velocity or acceleration = \"filter\"")
    used = [True, velocity == "measured", acceleration in ("measured", "pressures")]
    names, units = [], []
    if w_a is not None:
        for i, use in enumerate(used):
            if use:
                names.append(f"aa_x{i + 1}")
                units.append(_UNITS[i])
    if differentiating:
        names += ["df_p", "df_v"]
        units += ["m", "m/s"]
    n = len(names)
    A, B, C, D = np.zeros((n, n)), np.zeros((n, 3)), np.zeros((3, n)), np.zeros((3, 3))

    def channel(i):
        """``(c, d)``: the channel ``i`` as the controller (or the differentiator) reads it, ``c s + d m``."""
        c, d = np.zeros(n), np.zeros(3)
        if w_a is not None:
            c[names.index(f"aa_x{i + 1}")] = 1.0
        else:
            d[i] = 1.0
        return c, d

    if w_a is not None:
        for name in names:
            if name.startswith("aa_x"):
                k, i = names.index(name), int(name[-1]) - 1
                A[k, k], B[k, i] = -w_a, w_a
    for i in range(3):
        if used[i]:
            C[i], D[i] = channel(i)
    if differentiating:
        p, v = names.index("df_p"), names.index("df_v")
        c, d = channel(0)
        A[p, v] = 1.0
        A[v] += w_f * w_f * c
        A[v, p] -= w_f * w_f
        A[v, v] -= 2.0 * w_f
        B[v] += w_f * w_f * d
        if velocity == "filter":
            C[1, v] = 1.0
        if acceleration == "filter":           # dv_f/dt: the differentiator's second derivative
            C[2], D[2] = A[v], B[v]
    sources = {"x1": "measured", "x2": velocity, "x3": acceleration}
    return SensorFilter(A, B, C, D, tuple(names), tuple(units), sources,
                        None if w_a is None else float(w_a), None if w_f is None else float(w_f))


def check_served(controller, sensors: SensorFilter) -> None:
    """Refuse (one-line :class:`InputError` naming the ``[sensors]`` key) a controller reading a missing signal."""
    for y in controller.measurements:
        if sensors.sources[y] == "none":
            key = MEASUREMENT_FIELDS[y]
            raise InputError(f"sensors.{key}", "none", f"{controller.label} reads {y} ({_NAMES[y]}): measure it or "
                             f"estimate it ({key} = \"filter\" with derivative_filter_bandwidth)")


def describe_source(y: str, sensors: SensorFilter, resolution: float = 0.0) -> str:
    """Where measurement ``y`` comes from, in words (for the report)."""
    source = sensors.sources[y]
    aa = (f", anti-aliased by w_a/(s + w_a), w_a = {sensors.anti_aliasing_bandwidth:g} rad/s"
          if sensors.anti_aliasing_bandwidth is not None else "")
    if source == "filter":
        order = "s" if y == "x2" else "s^2"
        return (f"filter: {order} w_f^2/(s + w_f)^2 of the position{aa.replace(', anti-aliased', ' (anti-aliased')}"
                f"{')' if aa else ''}, w_f = {sensors.derivative_filter_bandwidth:g} rad/s")
    if source == "pressures":
        return "pressures: m x3 = A1 P1 - A2 P2 - friction - modelled loads (f_d unknown)" + aa
    if source == "none":
        return "none"
    quantised = f", quantised to {resolution:g} m" if y == "x1" and resolution else ""
    return "measured" + quantised + aa
