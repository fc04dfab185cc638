"""ehss-design: observer-based controller design for electro-hydraulic servo systems.

The package is a pipeline of layers, each a subpackage that imports only the
layers below it (see ``ARCHITECTURE.md``)::

    model -> design -> analysis | simulation -> studies | export -> presentation -> cli

All physical quantities are SI: metres, seconds, newtons, pascals, volts (valve
command ``u``), cubic metres per second.

Importing the package is cheap: it loads the parameter classes only. The
computing layers are imported when used, e.g. ``from ehss_design.design import
Design`` or ``from ehss_design.simulation import simulate``.
"""

from ehss_design.errors import InputError
from ehss_design.model.parameters import PlantParameters

__all__ = ["InputError", "PlantParameters", "__version__"]

__version__ = "0.2.0"
