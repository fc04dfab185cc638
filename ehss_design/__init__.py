"""ehss-design: observer-based controller design for electro-hydraulic servo systems.

The pipeline, one module per stage::

    params -> symbolic -> observers / controllers -> tracking, closed_loop, engine
           -> metrics -> plots -> report

All physical quantities are SI: metres, seconds, newtons, pascals, volts (valve
command ``u``), cubic metres per second.
"""

from ehss_design.errors import InputError
from ehss_design.model.parameters import PlantParameters, CFOGains, ESOGains, BSMCGains, PIDGains

__all__ = [
    "InputError",
    "PlantParameters",
    "CFOGains",
    "ESOGains",
    "BSMCGains",
    "PIDGains",
]

__version__ = "0.1.0"
