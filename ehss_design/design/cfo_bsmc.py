"""CFO-BSMC: the compensation function observer (eq 9) feeding the backstepping sliding mode law (eq 37).

The paper's proposed controller. States ``z1..z4`` of the CFO; the estimate
``fhat_u = L e_c + z4`` replaces ``x4 = f_u`` in the law. Gains: the CFO's
from the ``[observer]`` bandwidth and pattern (eq 21), the law's from ``[bsmc]``
(explicit, or from a tracking bandwidth).
"""

from ehss_design.design import bsmc, observers
from ehss_design.design.registry import Controller, register
from ehss_design.model.schema import OBSERVER

__all__ = ["CONTROLLER", "output", "rates", "design_gains"]


def output(z, y, r, g, m):
    """``(u, fhat_u)``: the law (37) with the CFO's estimate (eq 9)."""
    f_hat = observers.cfo_estimate(z[0], z[1], z[2], z[3], y.x1, y.x2, y.x3, g.l1, g.l2, g.l3)
    u = bsmc.bsmc_control(y.x1, y.x2, y.x3, r.x_d, r.dx_d, r.ddx_d, r.dddx_d, f_hat,
                          g.k1, g.k2, g.k3, g.c1, g.c2, m.R1, m.R2)
    return u, f_hat


def rates(z, y, r, u, g, m):
    """``dz``: the CFO's right-hand side (eq 9) with the applied command ``u``."""
    return observers.cfo_derivatives(z[0], z[1], z[2], z[3], y.x1, y.x2, y.x3, u,
                                     g.l1, g.l2, g.l3, g.filter_gain, m.R1, m.R2)


def design_gains(design):
    """CFO gains from ``[observer]``, law gains from ``[bsmc]``."""
    return bsmc.observer_law_gains(design, "cfo")


CONTROLLER = register(Controller(
    name="cfo",
    label="CFO-BSMC",
    description="compensation function observer (eq 9) + backstepping sliding mode law (eq 37), the paper's",
    states=("z1", "z2", "z3", "z4"),
    gain_names=("l1", "l2", "l3", "filter_gain", "k1", "k2", "k3", "c1", "c2"),
    output=output,
    rates=rates,
    design_gains=design_gains,
    tables=(OBSERVER, bsmc.TABLE),
    tunables=bsmc.TUNABLES,
    observer="cfo",
    style={"color": "#d62728", "linestyle": "-"},
    order=30,
    measurements=("x1", "x2", "x3"),   # the CFO and the law read all three
    checks=bsmc.law_checks,
))
