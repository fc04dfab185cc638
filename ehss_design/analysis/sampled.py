"""Sampled-data check: the designed controller in discrete time around the exactly sampled plant.

The controller is the one discrete controller of
:func:`ehss_design.design.discrete.discretize` (its ``Ad, Bd, C, D``; the same
the engine's sampled option and the exported code run): at each sample it
reads ``y_k = [x1, x2, x3]``, outputs ``u_k = C_u z_k + D_u y_k`` (held over the
period) and updates ``z_{k+1} = Ad z_k + Bd [y_k, r_k, u_k]``, its own command
fed back as an implementation does. The plant is linearised at the operating
point and discretised exactly for the held input (zero-order hold,
:func:`control.sample_system`). References are zero (deviations at rest).

For a period grid ``Ts`` and each method (``zoh``, ``tustin``, ``euler``) the
check gives the spectral radius of the sampled closed loop, the phase margin
of the sampled loop broken at the plant input, the longest stable period and
the longest period keeping the required phase margin (both refined by
bisection).
"""

import dataclasses
import functools
import math

import control
import numpy as np
import scipy.linalg

from ehss_design.analysis.linearize import linearize_scaled
from ehss_design.analysis.margins import sampled_phase_margin
from ehss_design.design import discrete, registry
from ehss_design.design.loops import plant_system
from ehss_design.errors import InputError
from ehss_design.results import Result
from ehss_design.threads import on_one_blas_thread

__all__ = ["PERIOD_RANGE", "PERIOD_POINTS", "METHODS", "SampledLoop", "SamplingCheck", "sampling_check",
           "sampled_loop"]

#: Sampling-period grid [s] and its number of (log-spaced) points.
PERIOD_RANGE = (1e-6, 1.0)
PERIOD_POINTS = 25
#: Discretisation methods checked (those of :mod:`ehss_design.design.discrete`).
METHODS = discrete.METHODS
#: Relative resolution of the bisections.
BISECTION_RTOL = 1e-3


def _balanced(sys):
    """The same continuous system in balanced state coordinates (eigenvalues and I/O unchanged).

    The plant matrices span many decades (``4 beta_e / V_t ~ 1e14``); balancing
    keeps the matrix exponential of :func:`control.sample_system` accurate.
    """
    if sys.nstates == 0:
        return sys
    _, (scale, _) = scipy.linalg.matrix_balance(np.asarray(sys.A), permute=False, separate=True)
    T, Ti = np.diag(scale), np.diag(1.0 / scale)
    return control.ss(Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T, sys.D)


@functools.lru_cache(maxsize=1024)
def _sampled_plant(matrices: tuple, Ts: float) -> control.StateSpace:
    """The plant sampled by zero-order hold at ``Ts``, shared by every controller and method checked on it."""
    A, B, C, D = (np.frombuffer(data, dtype=float).reshape(shape) for data, shape in matrices)
    return control.sample_system(control.ss(A, B, C, D), Ts, method="zoh")


class SampledLoop:
    """The linear pieces of one sampled loop at an operating point, for any period.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous plant linearised at the point: input ``u``, outputs ``x1, x2, x3``.
    controller, gains, model
        The registered controller, its :class:`~ehss_design.design.registry.ControllerGains`
        and the :class:`~ehss_design.design.registry.NominalModel` it knows.
    method : {"zoh", "tustin", "euler"}
    """

    def __init__(self, plant, controller, gains, model, method: str = "zoh"):
        if np.any(np.asarray(plant.D) != 0):
            raise InputError("plant", "D != 0", "the sampled loop needs a plant without feedthrough from u")
        self.plant = _balanced(plant)
        self._plant_key = tuple((np.ascontiguousarray(m, dtype=float).tobytes(), np.shape(m))
                                for m in (self.plant.A, self.plant.B, self.plant.C, self.plant.D))
        self.controller = registry.get(controller)
        self.gains = gains
        self.model = registry.NominalModel(*model)
        self.method = method
        self._cache = {}

    def discrete_controller(self, Ts) -> discrete.DiscreteController:
        """:func:`ehss_design.design.discrete.discretize` of the controller at ``Ts`` (cached)."""
        return self._pieces(Ts)[1]

    def _pieces(self, Ts):
        Ts = float(Ts)
        if Ts not in self._cache:
            P = _sampled_plant(self._plant_key, Ts)
            dc = discrete.discretize_with_gains(self.controller, self.gains, self.model, Ts, self.method)
            if not dc.linear:
                raise InputError("controller", self.controller.name, "is not linear: no sampled-data check")
            self._cache[Ts] = (P, dc)
        return self._cache[Ts]

    def matrices(self, Ts):
        """``(Ap, Bp, Cp), (Ak, Bk, Ck, Dk)``: sampled plant, and the controller from ``y`` to ``u`` with its own ``u`` fed back."""
        P, dc = self._pieces(Ts)
        Ad, Bd, C, D = dc.Ad, dc.Bd, dc.C, dc.D
        Bdy, Bdu = Bd[:, :3], Bd[:, -1:]
        Cu, Duy = C[:1], D[:1, :3]
        Ak = Ad + Bdu @ Cu
        Bk = Bdy + Bdu @ Duy
        return (np.asarray(P.A), np.asarray(P.B), np.asarray(P.C)), (Ak, Bk, Cu, Duy)

    def closed(self, Ts) -> np.ndarray:
        """State matrix of the sampled closed loop ``[x_plant; z][k+1]``."""
        (Ap, Bp, Cp), (Ak, Bk, Ck, Dk) = self.matrices(Ts)
        top = np.hstack([Ap + Bp @ Dk @ Cp, Bp @ Ck])
        bottom = np.hstack([Bk @ Cp, Ak])
        return np.vstack([top, bottom])

    def loop(self, Ts) -> control.StateSpace:
        """``L_d = -K_d P_d`` broken at the plant input (``dt = Ts``)."""
        (Ap, Bp, Cp), (Ak, Bk, Ck, Dk) = self.matrices(Ts)
        n, m = Ap.shape[0], Ak.shape[0]
        A = np.block([[Ap, np.zeros((n, m))], [Bk @ Cp, Ak]])
        B = np.vstack([Bp, np.zeros((m, 1))])
        C = -np.hstack([Dk @ Cp, Ck])
        return control.ss(A, B, C, np.zeros((1, 1)), Ts)

    def radius(self, Ts) -> float:
        """Spectral radius of the sampled closed loop (< 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed(Ts)))))

    def phase_margin(self, Ts) -> float:
        """Phase margin [deg] of the sampled loop (nan when the sampled closed loop is unstable)."""
        if self.radius(Ts) >= 1.0:
            return math.nan
        return sampled_phase_margin(self.loop(Ts))


def sampled_loop(design, controller, op, method: str = "zoh") -> SampledLoop:
    """The :class:`SampledLoop` of ``controller`` of ``design`` at the operating point ``op``."""
    c = registry.get(controller)
    xp = [op.states["plant_x_p"], op.states["plant_v"], op.states["plant_P_L"]]
    psys = plant_system(design.true_plant)
    lin = linearize_scaled(psys, xp, [op.control, op.load_force])
    outputs = list(psys.output_labels)
    rows = [outputs.index(n) for n in registry.MEASUREMENTS]
    plant = control.ss(lin.A, lin.B[:, :1], lin.C[rows], lin.D[rows][:, :1])
    return SampledLoop(plant, c, design.gains(c), design.nominal_model, method)


@dataclasses.dataclass(frozen=True)
class SamplingCheck(Result):
    """Closed-loop stability and phase margin with the controller sampled at ``Ts`` by one method.

    Attributes
    ----------
    method : {"zoh", "tustin", "euler"}
    periods : list of float
        ``Ts`` grid [s] (it stops a few points past the first instability).
    spectral_radius : list of float
        Largest ``|z|`` of the sampled closed loop per ``Ts`` (< 1: stable).
    phase_margin_deg : list of float
        Phase margin of the sampled loop per ``Ts`` (nan where unstable or past
        the first period below the required margin).
    max_stable_period_s : float
        Longest ``Ts`` such that the loop is stable at every grid period up to it (bisection-refined).
    min_phase_margin_deg : float
        The required phase margin [deg].
    max_period_for_phase_margin_s : float or None
        Longest ``Ts`` keeping PM >= ``min_phase_margin_deg`` (None when the
        continuous loop or the shortest period does not meet it).
    limited_by_grid : bool
        Stable up to the longest grid period: ``max_stable_period_s`` is a lower bound.
    """

    method: str
    periods: list
    spectral_radius: list
    phase_margin_deg: list
    max_stable_period_s: float
    min_phase_margin_deg: float
    max_period_for_phase_margin_s: object
    limited_by_grid: bool


def _bisect(ok, lo, hi, rtol=BISECTION_RTOL):
    """Largest Ts in [lo, hi] with ok(Ts), given ok(lo) and not ok(hi) (log bisection)."""
    while hi / lo > 1 + rtol:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


@on_one_blas_thread
def sampling_check(sampled: SampledLoop, min_phase_margin_deg: float = 30.0, continuous_pm=None
                   ) -> SamplingCheck:
    """Stability and phase margin of the sampled loop over the ``Ts`` grid, refined by bisection.

    The grid is scanned from the shortest period up; the longest stable ``Ts`` is
    bisected between the last stable and the first unstable grid period (a
    stable window beyond a first instability is not reported). The scan stops
    three points past the first instability.
    """
    periods = np.logspace(math.log10(PERIOD_RANGE[0]), math.log10(PERIOD_RANGE[1]), PERIOD_POINTS)
    radius, pms = [], []
    first_bad = first_low = None
    for i, Ts in enumerate(periods):
        r = sampled.radius(Ts)
        radius.append(r)
        pm = sampled.phase_margin(Ts) if r < 1.0 and first_low is None else math.nan
        pms.append(pm)
        if first_low is None and not (math.isfinite(pm) and pm >= min_phase_margin_deg):
            first_low = i
        if first_bad is None and r >= 1.0:
            first_bad = i
        if first_bad is not None and i >= first_bad + 3:
            break
    periods = periods[:len(radius)]

    def meets(Ts):
        pm = sampled.phase_margin(Ts)
        return math.isfinite(pm) and pm >= min_phase_margin_deg

    if first_bad is None:
        max_stable = float(periods[-1])
    elif first_bad == 0:
        max_stable = 0.0
    else:
        max_stable = _bisect(lambda Ts: sampled.radius(Ts) < 1.0, periods[first_bad - 1], periods[first_bad])
    if (continuous_pm is not None and not continuous_pm >= min_phase_margin_deg) or first_low == 0:
        max_pm = None
    elif first_low is None:
        max_pm = float(periods[-1])
    else:
        max_pm = _bisect(meets, periods[first_low - 1], periods[first_low])
    return SamplingCheck(
        method=sampled.method, periods=[float(p) for p in periods], spectral_radius=radius, phase_margin_deg=pms,
        max_stable_period_s=float(max_stable), min_phase_margin_deg=float(min_phase_margin_deg),
        max_period_for_phase_margin_s=max_pm, limited_by_grid=first_bad is None,
    )
