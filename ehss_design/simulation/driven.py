"""The plant alone, driven by a sampled valve command: what a bench log's command does to the model.

:func:`driven_response` integrates the plant of eqs (1)-(3)
(:func:`ehss_design.model.plant.plant_derivatives`, the one source of the
plant's right-hand side) with RK4 while the command is held between the
samples of ``t`` (a zero-order hold, as a DAC does), and returns the states at
the sample times. It is compiled with numba (one loop, no Python in it), so a
5-s log at 1 kHz costs about a millisecond; identification
(:mod:`ehss_design.studies.identify`) runs it hundreds of times.
"""

import dataclasses
import functools
import math

import numba
import numpy as np

from ehss_design.errors import InputError
from ehss_design.model import plant as plant_equations
from ehss_design.model.jerk_form import jerk_coefficients
from ehss_design.model.parameters import PlantParameters
from ehss_design.results import Result, attached

__all__ = ["DrivenResponse", "driven_response", "step_size", "STATES"]

#: The states of the response, by name.
STATES = ("x_p", "v", "P_L")

#: RK4 step as a fraction of the plant's fastest time constant: 0.2 keeps the local error of a
#: mode at (0.2)^5/120, about 3e-6 of its amplitude a step, far below a position sensor's noise.
_STEP_FRACTION = 0.2


def step_size(plant: PlantParameters, sample_period: float) -> tuple:
    """``(h, substeps)``: the RK4 step [s] and the steps per sample for ``plant`` at ``sample_period``.

    The step is ``0.2`` of the fastest of the hydraulic natural frequency
    ``omega_h = sqrt(4 beta_e A^2 / (V_t m))``, the pressure's own pole
    ``4 beta_e (C_t + dQ/dP) / V_t`` at full command, and the friction pole ``B/m``.
    """
    p = plant
    omega_h = math.sqrt(4.0 * p.beta_e * p.A**2 / (p.V_t * p.m))
    flow_slope = p.k_t * 10.0 / (2.0 * math.sqrt(p.P_s))  # dQ/dP_L at 10 V, P_L = 0
    fastest = max(omega_h, 4.0 * p.beta_e * (p.C_t + flow_slope) / p.V_t, p.B / p.m, 1e-9)
    substeps = max(1, int(math.ceil(sample_period * fastest / _STEP_FRACTION)))
    return sample_period / substeps, substeps


@dataclasses.dataclass(frozen=True)
class DrivenResponse(Result):
    """States of the plant driven by a logged command, at the log's sample times.

    ``states`` is ``{name: array}`` for :data:`STATES`; ``valid`` is False when
    the pressure reached the supply pressure (the orifice law no longer holds)
    or a state diverged.
    """

    plant: PlantParameters
    substeps: int
    valid: bool
    t: np.ndarray = attached()
    states: dict = attached()

    def __getitem__(self, name):
        return self.states[name]

    def to_dict(self) -> dict:
        return {"plant": self.plant.to_dict(), "substeps": self.substeps, "valid": self.valid,
                "final_state": {k: float(v[-1]) for k, v in self.states.items()}}


@functools.cache
def _kernel():
    from ehss_design.simulation.kernels import _jitted

    derivatives = _jitted(plant_equations.plant_derivatives)

    @numba.njit(error_model="numpy", nogil=True)
    def run(t, u, x0, P, substeps, out):
        m, A, B, beta_e, V_t, C_t, k_t, P_s, R1 = P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8]
        x, v, pl = x0[0], x0[1], x0[2]
        out[0, 0], out[0, 1], out[0, 2] = x, v, pl
        valid = True
        for i in range(t.size - 1):
            h = (t[i + 1] - t[i]) / substeps
            c = u[i]
            for _ in range(substeps):
                k1 = derivatives(x, v, pl, c, 0.0, 0.0, m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
                k2 = derivatives(x + 0.5 * h * k1[0], v + 0.5 * h * k1[1], pl + 0.5 * h * k1[2], c, 0.0, 0.0,
                                 m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
                k3 = derivatives(x + 0.5 * h * k2[0], v + 0.5 * h * k2[1], pl + 0.5 * h * k2[2], c, 0.0, 0.0,
                                 m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
                k4 = derivatives(x + h * k3[0], v + h * k3[1], pl + h * k3[2], c, 0.0, 0.0,
                                 m, A, B, beta_e, V_t, C_t, k_t, P_s, R1)
                x += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
                v += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
                pl += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            if abs(pl) >= P_s or not (math.isfinite(x) and math.isfinite(v) and math.isfinite(pl)):
                valid = False
                for j in range(i + 1, t.size):
                    out[j, 0], out[j, 1], out[j, 2] = x, v, pl
                return valid
            out[i + 1, 0], out[i + 1, 1], out[i + 1, 2] = x, v, pl
        return valid

    return run


def driven_response(plant: PlantParameters, t, u, initial_state=(0.0, 0.0, 0.0), substeps: int = None
                    ) -> DrivenResponse:
    """The plant ``plant`` driven by command ``u`` held between the samples ``t``.

    Parameters
    ----------
    plant : PlantParameters
        The plant (eqs 1-3, no perturbation, no load force).
    t, u : array_like
        Sample times [s] (strictly increasing) and the command at each [V],
        held until the next sample.
    initial_state : tuple
        ``(x_p, v, P_L)`` at ``t[0]`` [m, m/s, Pa].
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
    if substeps is None:
        _, substeps = step_size(plant, float(np.max(np.diff(t))))
    p = plant
    P = np.array([p.m, p.A, p.B, p.beta_e, p.V_t, p.C_t, p.k_t, p.P_s, jerk_coefficients(p).R1])
    out = np.empty((t.size, 3))
    valid = _kernel()(t, u, np.asarray(initial_state, dtype=float), P, int(substeps), out)
    return DrivenResponse(plant, int(substeps), bool(valid), t, dict(zip(STATES, out.T)))
