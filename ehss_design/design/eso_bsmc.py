"""ESO-BSMC: the fourth-order linear extended state observer feeding the same backstepping sliding mode law.

The paper's ESO-based comparison. The ESO corrects with ``x1`` only and uses
the measured ``x2`` in ``f_k = R1 x2``; its extended state ``z4`` replaces
``x4 = f_u`` in the law (37), with the same ``[bsmc]`` gains as CFO-BSMC and
poles on the same ``[observer]`` pattern.
"""

from ehss_design.design import bsmc, observers
from ehss_design.design.registry import Controller, register
from ehss_design.model.schema import OBSERVER

__all__ = ["CONTROLLER", "output", "rates", "design_gains"]


def output(z, y, r, g, m):
    """``(u, fhat_u)``: the law (37) with the ESO's extended state ``z4`` as the estimate."""
    u = bsmc.bsmc_control(y.x1, y.x2, y.x3, r.x_d, r.dx_d, r.ddx_d, r.dddx_d, z[3],
                          g.k1, g.k2, g.k3, g.c1, g.c2, m.R1, m.R2)
    return u, z[3]


def rates(z, y, r, u, g, m):
    """``dz``: the ESO's right-hand side with the applied command ``u``."""
    return observers.eso_derivatives(z[0], z[1], z[2], z[3], y.x1, y.x2, u,
                                     g.le1, g.le2, g.le3, g.le4, m.R1, m.R2)


def design_gains(design):
    """ESO gains from ``[observer]``, law gains from ``[bsmc]``."""
    return bsmc.observer_law_gains(design, "eso")


CONTROLLER = register(Controller(
    name="eso",
    label="ESO-BSMC",
    description="linear extended state observer (x1 only) + the same backstepping sliding mode law",
    states=("z1", "z2", "z3", "z4"),
    gain_names=("le1", "le2", "le3", "le4", "k1", "k2", "k3", "c1", "c2"),
    output=output,
    rates=rates,
    design_gains=design_gains,
    tables=(OBSERVER, bsmc.TABLE),
    tunables=bsmc.TUNABLES,
    observer="eso",
    style={"color": "#1f77b4", "linestyle": "--"},
    order=20,
    measurements=("x1", "x2", "x3"),   # f_k = R1 x2 in the ESO, x2 and x3 in the law
    checks=bsmc.law_checks,
))
