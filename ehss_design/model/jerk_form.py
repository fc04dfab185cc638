"""The jerk form (4)-(5) in numbers: derived coefficients for one parameter set.

The coefficients come from :func:`ehss_design.model.symbolic.derive_plant` (derived, not
typed in) and are compiled once with :func:`sympy.lambdify`.
"""

import dataclasses
import functools

import sympy as sp

from ehss_design.model.parameters import PlantParameters
from ehss_design.results import Result
from ehss_design.model import symbolic

__all__ = ["JerkCoefficients", "jerk_coefficients"]


@dataclasses.dataclass(frozen=True)
class JerkCoefficients(Result):
    """Numbers of the jerk form (4)-(5) for one parameter set, SI units.

    Attributes
    ----------
    R1 : float
        Coefficient of ``x2`` [1/s^2] (eq 5).
    R2 : float
        Input gain at ``P_L = 0`` [m/s^3/V], the constant nominal ``R2`` the
        controllers and observers use.
    phi : float
        Coefficient of ``P_L`` in ``F`` [m/(s^3 Pa)].
    natural_frequency : float
        Hydraulic natural frequency ``omega_h`` [rad/s] of the linearised actuator.
    damping_ratio : float
        Its damping ratio ``zeta_h`` [-].
    """

    R1: float
    R2: float
    phi: float
    natural_frequency: float
    damping_ratio: float


@functools.cache
def _compiled():
    form = symbolic.derive_plant()
    names = [f.name for f in dataclasses.fields(PlantParameters) if f.name in symbolic.SYMBOLS]
    args = [symbolic.SYMBOLS[n] for n in names]
    exprs = [form.R1, form.R2.subs(symbolic.P_L, 0), form.phi,
             form.natural_frequency, form.damping_ratio]
    return names, sp.lambdify(args, exprs, modules="math")


@functools.lru_cache(maxsize=4096)
def jerk_coefficients(plant: PlantParameters = PlantParameters()) -> JerkCoefficients:
    """Derived jerk-form coefficients (eq 5) for ``plant``; ``R2`` is at ``P_L = 0``."""
    names, fn = _compiled()
    return JerkCoefficients(*map(float, fn(*(getattr(plant, n) for n in names))))
