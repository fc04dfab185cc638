"""A controller defined outside the toolkit: the paper's CFO with a linear state-feedback law (CFO-LSF).

Importing this file registers the controller ``cfo_lsf``, after which it runs
everywhere the built-in ones do: ``simulate``, the linearised closed-loop
analysis, sweeps, the design report, and the export to Python and C. A design
file names it with ``[design] plugins = ["my_controller.py"]``.

It reuses the toolkit's compensation function observer (eq 9) and replaces
the backstepping sliding mode law with a linear law that cancels the nominal
model and the estimate and places the tracking poles:

    u = (dddx_d + ka (ddx_d - x3) + kv (dx_d - x2) + kp (x_d - x1) - R1 x2 - fhat_u) / R2

With a perfect estimate the tracking error obeys ``e''' + ka e'' + kv e' + kp e
= 0``; the ``[cfo_lsf] bandwidth`` puts all three poles at ``-bandwidth``. The
observer's gains come from ``[observer]`` as for CFO-BSMC.
"""

from ehss_design.design import observers
from ehss_design.design.registry import Controller, Tunable, register
from ehss_design.model.parameters import MAX_BANDWIDTH
from ehss_design.model.schema import OBSERVER, Key, Table

TABLE = Table("cfo_lsf", "CFO with a linear state-feedback law (examples/my_controller.py).", (
    Key("bandwidth", "number", "tracking bandwidth: all three tracking poles at -bandwidth", "rad/s", 45.0, 0.0,
        MAX_BANDWIDTH),
))


def output(z, y, r, g, m):
    """``(u, fhat_u)``: the linear law with the CFO's estimate."""
    f_hat = observers.cfo_estimate(z[0], z[1], z[2], z[3], y.x1, y.x2, y.x3, g.l1, g.l2, g.l3)
    u = (r.dddx_d + g.ka * (r.ddx_d - y.x3) + g.kv * (r.dx_d - y.x2) + g.kp * (r.x_d - y.x1)
         - m.R1 * y.x2 - f_hat) / m.R2
    return u, f_hat


def rates(z, y, r, u, g, m):
    """The CFO's right-hand side (eq 9)."""
    return observers.cfo_derivatives(z[0], z[1], z[2], z[3], y.x1, y.x2, y.x3, u,
                                     g.l1, g.l2, g.l3, g.filter_gain, m.R1, m.R2)


def design_gains(design):
    """Observer gains as CFO-BSMC's; (s + w)^3 = s^3 + 3w s^2 + 3w^2 s + w^3 for the law."""
    observer, origin = observers.design_observer_gains(design, "cfo")
    w = design.table("cfo_lsf")["bandwidth"]
    return ({**observer.to_dict(), "kp": w ** 3, "kv": 3 * w ** 2, "ka": 3 * w},
            {"observer": origin, "law": {"method": "pole placement", "bandwidth": w, "table": "cfo_lsf"}})


CONTROLLER = register(Controller(
    name="cfo_lsf",
    label="CFO-LSF",
    description="the paper's CFO with a linear state-feedback law (examples/my_controller.py)",
    states=("z1", "z2", "z3", "z4"),
    gain_names=("l1", "l2", "l3", "filter_gain", "kp", "kv", "ka"),
    output=output,
    rates=rates,
    design_gains=design_gains,
    tables=(OBSERVER, TABLE),
    tunables=(Tunable("observer.bandwidth", "observer bandwidth omega_o", "rad/s", 10.0, 3.0e4,
                      role="observer_bandwidth"),
              Tunable("cfo_lsf.bandwidth", "tracking bandwidth (triple pole)", "rad/s", 1.0, 3.0e3,
                      role="tracking_bandwidth")),
    observer="cfo",
    style={"color": "#9467bd", "linestyle": (0, (3, 1, 1, 1))},
    order=50,
), replace=True)
