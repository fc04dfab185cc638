"""Figures drawn from result objects, python-control style: ``ax=`` in, :class:`control.ControlPlot` out.

Importing this package never changes the matplotlib backend; figures appear
inline in notebooks and in whatever backend the user has chosen.
"""

from ehss_design.presentation.plots.base import axes_for, controller_style, observer_style, save_figure
from ehss_design.presentation.plots.closed_loop import (CLOSED_LOOP_PLOTS, closed_loop_response_plot, eigenvalue_plot,
                                                        loop_bode_plot, loop_nyquist_plot, sampling_plot,
                                                        save_closed_loop_figures)
from ehss_design.presentation.plots.identification import (experiment_plot, identification_plot,
                                                           save_identification_figures)
from ehss_design.presentation.plots.observers import observer_poles_plot
from ehss_design.presentation.plots.simulation import (SIMULATION_PLOTS, control_plot, error_plot, estimation_plot,
                                                       save_simulation_figures, tracking_plot)
from ehss_design.presentation.plots.sweeps import metric_histogram_plot, save_sweep_figures, sweep_metric_plot
from ehss_design.presentation.plots.tracking import (TRACKING_PLOTS, error_pole_zero_plot, noise_vs_bandwidth_plot,
                                                     save_tracking_figures, steady_state_error_plot,
                                                     tracking_bode_plot)

__all__ = ["axes_for", "controller_style", "observer_style", "save_figure",
           "SIMULATION_PLOTS", "tracking_plot", "error_plot", "estimation_plot", "control_plot",
           "save_simulation_figures",
           "TRACKING_PLOTS", "tracking_bode_plot", "error_pole_zero_plot", "steady_state_error_plot",
           "noise_vs_bandwidth_plot", "save_tracking_figures",
           "CLOSED_LOOP_PLOTS", "eigenvalue_plot", "loop_bode_plot", "loop_nyquist_plot", "closed_loop_response_plot",
           "sampling_plot", "save_closed_loop_figures",
           "observer_poles_plot",
           "identification_plot", "experiment_plot", "save_identification_figures",
           "sweep_metric_plot", "metric_histogram_plot", "save_sweep_figures"]
