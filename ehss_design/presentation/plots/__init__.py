"""Figures drawn from result objects, python-control style: ``ax=`` in, :class:`control.ControlPlot` out.

Importing this package never changes the matplotlib backend; figures appear
inline in notebooks and in whatever backend the user has chosen.
"""

from ehss_design.presentation.plots.base import axes_for, controller_style, observer_style, save_figure
from ehss_design.presentation.plots.simulation import (SIMULATION_PLOTS, control_plot, error_plot, estimation_plot,
                                                       save_simulation_figures, tracking_plot)

__all__ = ["axes_for", "controller_style", "observer_style", "save_figure", "SIMULATION_PLOTS", "tracking_plot",
           "error_plot", "estimation_plot", "control_plot", "save_simulation_figures"]
