"""The interactive design page (``ehss-design app``): move a parameter, watch the loop, the runs and the requirements.

A local web page served by a `Bokeh <https://bokeh.org>`_ server
(:func:`~ehss_design.presentation.app.server.serve`): sliders and fields for
the design's free parameters (:func:`ehss_design.design.registry.tunables`, the
set ``ehss-design tune`` searches) and its plant, and live views of what the
command line computes for the same design: the loop's Bode plot with its
margins, the Nyquist plot, the closed-loop, designed and observer poles, a step
and a scenario run of the nonlinear engine, the command, and the
``[requirements]`` as pass/fail lights with the measured values, and beside
them the design's limits as the report computes them
(:func:`ehss_design.analysis.limits.design_limits`: the hydraulic natural
frequency, the valve bandwidth, the flow-limited velocity, the loop's crossover
and closed-loop bandwidth...) with the report's warnings. Buttons save the
design file, write the report and run ``tune`` from the shown design (the tuned
design then replaces it on the page).

Why Bokeh's server: it is pure Python with no build step (the page's
JavaScript ships inside the ``bokeh`` wheel and is served by the server itself,
so nothing is fetched from the network), its plots are native (log axes,
zoom, hover) and updated in place by sending only the changed data, and the
server keeps one Python session per browser tab, so a change runs the
toolkit's own functions directly. Panel adds a layer of widgets and templates
on top of the same server that this page does not need; Dash and Streamlit
re-run a script or a callback graph per change and draw with Plotly, a second
plotting stack.

Modules: :mod:`~ehss_design.presentation.app.session` (what is computed, the
worker that computes only the latest change; no Bokeh),
:mod:`~ehss_design.presentation.app.page` (widgets and figures),
:mod:`~ehss_design.presentation.app.server` (the server, localhost by default).
Bokeh is the optional extra ``app`` (``pip install "ehss-design[app]"``).
"""

__all__ = ["serve"]


def serve(design, **kwargs):
    """:func:`ehss_design.presentation.app.server.serve` (imports Bokeh only when called)."""
    from ehss_design.presentation.app.server import serve as run

    return run(design, **kwargs)
