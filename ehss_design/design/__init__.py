"""Design layer: observers, control laws, the controllers built from them, the registry, the design bundle.

Importing this package registers the built-in controllers (one module each):
``pid`` (PID baseline), ``eso`` (ESO-BSMC), ``cfo`` (CFO-BSMC, the paper's) and
``ladrc`` (linear ADRC). A user's controller is registered the same way, with
:func:`ehss_design.design.registry.register`.
"""

from ehss_design.design import cfo_bsmc, eso_bsmc, ladrc, pid  # noqa: F401  (registration)
from ehss_design.design.designs import Design, gains_from_bandwidth, schema
from ehss_design.design.registry import Controller, ControllerGains, get, names, register

__all__ = ["Controller", "ControllerGains", "Design", "gains_from_bandwidth", "get", "names", "register", "schema"]
