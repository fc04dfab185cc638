"""The design page: Bokeh widgets and figures over one :class:`~ehss_design.presentation.app.session.DesignSession`.

Each browser tab gets its own :class:`DesignPage` (its own design and worker
thread). A change of a field is checked at once (a bad value: the
command line's one-line error beside the field, the views stay); a valid one
is sent to the worker (:class:`~ehss_design.presentation.app.session.LatestOnly`),
whose stages replace the views one by one as they arrive. Until then the
views being recomputed are outlined in orange (the requirements and the limits
get an orange rule), and the status line names the change and the stages done,
with their times.
"""

import functools
import html
import logging
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bokeh.layouts import column, row
from bokeh.models import Button, ColumnDataSource, Div, Label, Range1d, Select, Slider, Span, TextInput
from bokeh.plotting import figure

from ehss_design.design import registry
from ehss_design.errors import InputError
from ehss_design.presentation.app.session import (DesignSession, LatestOnly, compute_stages, decimate,
                                                  plant_parameters, setting_parameters)

__all__ = ["DesignPage", "css_class", "NYQUIST_LIMIT", "DRAWN_EVERY"]

log = logging.getLogger("ehss_design.app")

#: Beyond this ``|L|`` the Nyquist curve is drawn compressed, at ``limit (1 + ln(|L| / limit))``.
NYQUIST_LIMIT = 3.0
#: The loop's curves are drawn at every 4th point of the margins' grid (750 of 3000, about 94 a decade).
DRAWN_EVERY = 4
_TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
_LIGHT = {True: ("#1a9850", "PASS"), False: ("#d73027", "FAIL"), None: ("#999999", "N/A")}


def css_class(key: str) -> str:
    """The CSS class of a field's widgets: ``observer.bandwidth`` -> ``ehss-observer-bandwidth``."""
    return "ehss-" + key.replace(".", "-").replace("_", "-")


def _fmt(value, digits=4, unit="") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, float) and math.isinf(value):
        text = "inf" if value > 0 else "-inf"
    else:
        text = f"{value:.{digits}g}"
    return f"{text} {unit}".strip()


def _error(exc) -> str:
    """An error line beside a field: the InputError's message, as the command line prints it."""
    return f"<span class='ehss-error'>{html.escape(str(exc))}</span>"


def _rule():
    return Div(text="", height=6, styles={"border-top": "1px solid #ccc", "width": "300px", "margin-top": "8px"})


def _figure(title, **kwargs):
    fig = figure(title=title, tools=_TOOLS, toolbar_location="right", **kwargs)
    fig.title.text_font_size = "11pt"
    fig.min_border_left = 60
    return fig


class DesignPage:
    """One tab's page: build it into ``doc`` for ``design`` (see the module docstring).

    Parameters
    ----------
    doc : bokeh.document.Document
    design : Design
    address : str
        Where the page is served (shown in its header).
    """

    def __init__(self, doc, design, address: str = ""):
        self.doc = doc
        self.session = DesignSession(design)
        self.good = design              # the design the views show
        self.address = address
        self._syncing = False
        self._changed = {}              # generation -> (key, value text, time of the change)
        self._limits_shown = None       # (limits, warnings) of the limits panel
        self._submitted = None          # the design last sent to the worker
        self.latencies = []             # (key, stage, seconds from the change to the view update)
        self.worker = LatestOnly(self._work, self._deliver)
        self._build()
        self.change(None, None)          # the first views
        doc.on_session_destroyed(lambda context: self.worker.close())

    # -------------------------------------------------------------------------------- layout

    def _build(self):
        d = self.session.design
        self.header = Div(text=self._header_text(), css_classes=["ehss-header"], sizing_mode="stretch_width")
        self.status = Div(text="", css_classes=["ehss-status"], sizing_mode="stretch_width", height=22)
        self.sliders, self.fields, self.errors, self.params = {}, {}, {}, {}
        values = self.session.values()
        self.controller_select = Select(title="controller (design.controller)", value=self.session.controller,
                                        options=[(c.name, c.label) for c in registry.controllers()],
                                        css_classes=["ehss-controller"], width=300)
        self.controller_select.on_change("value", lambda attr, old, new: None if self._syncing
                                         else self.change("design.controller", new))
        self.errors["design.controller"] = Div(text="", width=300, styles={"color": "#b2182b"})
        self.parameter_column = column(*self._parameter_rows(values))
        parameter_rows = [Div(text="<b>Design parameters</b> (the controller's free parameters)"),
                          self.controller_select, self.errors["design.controller"], self.parameter_column]
        plant_rows = [Div(text="<b>Plant</b> [plant], SI units")]
        for p in plant_parameters():
            plant_rows.append(self._field(p, values.get(p.key)))
        plant_rows += [_rule(), Div(text="<b>Settings</b> (simulation, analysis, actuator)")]
        for p in setting_parameters():
            plant_rows.append(self._field(p, values.get(p.key)))
        shown = [n for n in d.scenario_names if n != "step"] or list(d.scenario_names)
        self.scenario_select = Select(title="scenario shown", value=shown[0],
                                      options=list(d.scenario_names), css_classes=["ehss-scenario"], width=200)
        self.scenario_select.on_change("value", lambda attr, old, new: self._show_scenario())
        self.save_path = TextInput(title="design file", value=str(Path.cwd() / f"{d.name}-app.toml"),
                                   css_classes=["ehss-save-path"], width=300)
        self.save_button = Button(label="Save design file", button_type="primary", css_classes=["ehss-save"],
                                  width=300)
        self.save_button.on_click(self.save)
        self.report_path = TextInput(title="report directory", value=str(Path.cwd() / "reports" / d.name),
                                     css_classes=["ehss-report-path"], width=300)
        self.report_button = Button(label="Write the report", css_classes=["ehss-report"], width=300)
        self.report_button.on_click(self.report)
        self.tune_button = Button(label="Run tune from this point", css_classes=["ehss-tune"], width=300)
        self.tune_button.on_click(self.tune)
        actions = [self.scenario_select, self.save_path, self.save_button, self.report_path, self.report_button,
                   self.tune_button]
        self.message = Div(text="", css_classes=["ehss-message"], width=300)
        actions.append(self.message)
        controls = column(*parameter_rows, _rule(), *actions, _rule(), *plant_rows, width=330)

        self.numbers = Div(text="", css_classes=["ehss-numbers"], width=520, height=215)
        self.requirements = Div(text="", css_classes=["ehss-requirements"], width=520)
        self.limits = Div(text="", css_classes=["ehss-limits"], width=420)

        self.bode_source = ColumnDataSource({"w": [], "db": [], "phase": []})
        self.margin_source = ColumnDataSource({"x0": [], "y0": [], "x1": [], "y1": []})
        self.gm_source = ColumnDataSource({"x0": [], "y0": [], "x1": [], "y1": []})
        self.mag = _figure("Loop L(jw) at the valve input u", x_axis_type="log", height=230, width=520)
        self.mag.line("w", "db", source=self.bode_source, line_width=2, color="#d62728")
        self.mag.segment("x0", "y0", "x1", "y1", source=self.gm_source, line_width=3, color="#333333")
        self.mag.add_layout(Span(location=0.0, dimension="width", line_color="#888888"))
        self.mag.yaxis.axis_label = "|L| [dB]"
        self.phase = _figure("Phase (segment: the phase margin)", x_axis_type="log", height=200, width=520,
                             x_range=self.mag.x_range)
        self.phase.line("w", "phase", source=self.bode_source, line_width=2, color="#d62728")
        self.phase.segment("x0", "y0", "x1", "y1", source=self.margin_source, line_width=3, color="#333333")
        self.phase.xaxis.axis_label = "frequency [rad/s]"
        self.phase.yaxis.axis_label = "phase [deg]"
        self.phase.add_layout(Span(location=-180.0, dimension="width", line_color="#888888"))
        self.crossover = [Span(location=1.0, dimension="height", line_dash="dotted", line_color="#333333",
                               visible=False) for _ in range(2)]
        self.mag.add_layout(self.crossover[0])
        self.phase.add_layout(self.crossover[1])

        self.nyquist_source = ColumnDataSource({"re": [], "im": [], "re_neg": [], "im_neg": []})
        self.circle_source = ColumnDataSource({"x": [], "y": []})
        self.nyquist = _figure(f"Nyquist plot of L (compressed beyond |L| = {NYQUIST_LIMIT:g})", height=330,
                               width=420, x_range=Range1d(-3.2, 1.2), y_range=Range1d(-2.2, 2.2), match_aspect=True)
        self.nyquist.line("re", "im", source=self.nyquist_source, line_width=2, color="#d62728",
                          legend_label="w > 0")
        self.nyquist.line("re_neg", "im_neg", source=self.nyquist_source, line_width=1, color="#d62728",
                          line_dash="dashed", legend_label="w < 0")
        self.nyquist.line("x", "y", source=self.circle_source, line_dash="dotted", color="#333333",
                          legend_label="|1 + L| = 1/Ms")
        self.nyquist.scatter([-1.0], [0.0], marker="cross", size=14, color="black", line_width=2)
        self.nyquist.legend.location = "bottom_left"
        self.nyquist.xaxis.axis_label = "Re L"
        self.nyquist.yaxis.axis_label = "Im L"

        self.pole_sources = {k: ColumnDataSource({"re": [], "im": []}) for k in ("linearised", "designed", "observer")}
        self.poles = _figure("Poles [1/s]", height=330, width=420)
        self.poles.scatter("re", "im", source=self.pole_sources["linearised"], marker="x", size=11, line_width=2,
                           color="#d62728", legend_label="closed loop, linearised")
        self.poles.scatter("re", "im", source=self.pole_sources["designed"], marker="circle", size=13,
                           fill_color=None, line_color="#1f77b4", line_width=2, legend_label="designed (nominal model)")
        self.poles.scatter("re", "im", source=self.pole_sources["observer"], marker="diamond", size=11,
                           fill_color=None, line_color="#2ca02c", line_width=2, legend_label="observer (eq 16)")
        self.poles.add_layout(Span(location=0.0, dimension="height", line_color="#888888"))
        self.poles.legend.location = "top_left"
        self.poles.xaxis.axis_label = "real part [1/s]"
        self.poles.yaxis.axis_label = "imaginary part [rad/s]"

        self.time_sources = {k: ColumnDataSource({"t": [], "x_d": [], "x1": [], "u": []}) for k in ("step", "scenario")}
        self.step = _figure("Step (nonlinear engine)", height=230, width=420)
        self.scenario = _figure("Scenario", height=230, width=420)
        for fig, source in ((self.step, self.time_sources["step"]), (self.scenario, self.time_sources["scenario"])):
            fig.line("t", "x_d", source=source, color="#777777", line_dash="dashed", legend_label="x_d")
            fig.line("t", "x1", source=source, color="#d62728", line_width=2, legend_label="x1")
            fig.legend.location = "top_left"
            fig.legend.label_text_font_size = "8pt"
            fig.legend.background_fill_alpha = 0.6
            fig.xaxis.axis_label = "time [s]"
            fig.yaxis.axis_label = "position [m]"
        self.command = _figure("Command u", height=230, width=520)
        self.command.line("t", "u", source=self.time_sources["step"], color="#1f77b4", legend_label="step")
        self.command.line("t", "u", source=self.time_sources["scenario"], color="#d62728", legend_label="scenario")
        self.command.xaxis.axis_label = "time [s]"
        self.command.yaxis.axis_label = "u [V]"
        self.command.legend.location = "top_right"
        self.scenario_runs = {}
        self.linear_figures = (self.mag, self.phase, self.nyquist, self.poles)
        self.run_figures = (self.step, self.scenario, self.command)
        self.run_labels = {}
        for fig in (self.step, self.scenario):
            self.run_labels[fig] = Label(x=8, y=8, x_units="screen", y_units="screen", text="", text_font_size="9pt",
                                         background_fill_color="white", background_fill_alpha=0.8)
            fig.add_layout(self.run_labels[fig])

        views = column(row(column(self.numbers, self.mag, self.phase, self.command),
                           column(self.nyquist, self.poles, self.step, self.scenario)),
                       row(self.requirements, self.limits))
        self.doc.add_root(column(self.header, self.status, row(controls, views)))
        self.doc.title = f"ehss-design: {d.name}"

    def _parameter_rows(self, values) -> list:
        """The slider, field and error line of each of the controller's free parameters."""
        for key in [k for k in self.sliders if not k.startswith("plant.")]:
            del self.sliders[key], self.fields[key], self.errors[key]
        return [self._field(p, values.get(p.key)) for p in self.session.parameters]

    def _controller_changed(self):
        """Another controller: its own parameters replace the sliders, the header names it."""
        self._syncing = True
        try:
            self.controller_select.value = self.session.controller
        finally:
            self._syncing = False
        self.parameter_column.children = self._parameter_rows(self.session.values())
        self.header.text = self._header_text()

    def _header_text(self) -> str:
        d = self.session.design
        c = registry.get(self.session.controller)
        where = f" &middot; served at {html.escape(self.address)}" if self.address else ""
        return (f"<h2 style='margin:4px 0'>ehss-design &middot; design <code>{html.escape(d.name)}</code> &middot; "
                f"{html.escape(c.label)}</h2><span style='color:#555'>Move a parameter: the linearised views "
                f"follow, then the nonlinear runs and the requirements{where}</span>")

    def _field(self, p, value):
        """Label, slider (for a design parameter), exact-value field and error line of parameter ``p``."""
        unit = f" [{p.unit}]" if p.unit else ""
        if p.choices:
            text = Select(value=p.text(value), options=list(p.choices), title=f"{p.label}  ({p.key})",
                          css_classes=[css_class(p.key)], width=300)
        else:
            text = TextInput(value=p.text(value), title=f"{p.label}{unit}  ({p.key})",
                             css_classes=[css_class(p.key)], width=300)
        text.on_change("value", functools.partial(self._on_text, p))
        self.fields[p.key] = text
        self.params[p.key] = p
        error = Div(text="", css_classes=[css_class(p.key) + "-error"], width=300,
                    styles={"color": "#b2182b", "font-size": "90%"})
        self.errors[p.key] = error
        parts = [text]
        if p.slider:
            start, end, step = p.positions
            slider = Slider(start=start, end=end, step=step, value=p.position(value) if value is not None
                            else (start + end) / 2, show_value=False, title=None, width=300,
                            css_classes=[css_class(p.key) + "-slider"])
            slider.on_change("value", functools.partial(self._on_slider, p))
            self.sliders[p.key] = slider
            parts.insert(0, slider)
            if value is None:
                error.text = "<span style='color:#666'>not used by this design: moving it sets it</span>"
        return column(*parts, error)

    # -------------------------------------------------------------------------------- changes

    def _on_slider(self, p, attr, old, new):
        if self._syncing:
            return
        value = p.from_position(new)
        self._sync(p.key, text=p.text(value))
        self.change(p.key, value)

    def _on_text(self, p, attr, old, new):
        if self._syncing:
            return
        self.change(p.key, new)

    def _sync(self, key, text=None, position=None):
        self._syncing = True
        try:
            if text is not None and key in self.fields:
                self.fields[key].value = text
            if position is not None and key in self.sliders:
                self.sliders[key].value = position
        finally:
            self._syncing = False

    def change(self, key, value):
        """Apply ``key = value`` (as typed): a bad value is shown beside its field, a good one is computed."""
        started = time.perf_counter()
        if key is not None:
            try:
                design = self.session.propose(key, value)
            except InputError as exc:
                self.errors[key].text = _error(exc)
                self.status.text = f"<span style='color:#b2182b'>not applied: {html.escape(str(exc))}</span>"
                log.info("change %s = %r refused: %s", key, value, exc)
                return
            if design == self._submitted:   # the design last computed (a slider sends its last value twice)
                if design == self.good:
                    self.errors[key].text = ""
                    self.status.text = (f"<b>updated</b> {html.escape(key)} = {html.escape(str(value))}: "
                                        "the views show this design")
                return
            self.errors[key].text = ""
            controller = self.session.controller
            self.session.accept(design)
            if design.controller != controller:
                self._controller_changed()
            p = next((q for q in self.session.parameters if q.key == key), None)
            if p is not None and key in self.sliders:
                new = self.session.values(design).get(key)
                if new is not None:
                    self._sync(key, position=p.position(new))
        generation = self.worker.submit(self.session.design)
        self._submitted = self.session.design
        self._limits_shown = None
        self._changed[generation] = (key, value, started)
        self._stale(self.linear_figures + self.run_figures, True)
        self._stale_panels(True)
        what = "the design" if key is None else f"{html.escape(key)} = {html.escape(str(value))}"
        self.status.text = f"<b>computing</b> {what}:"

    # -------------------------------------------------------------------------------- worker side

    def _work(self, design, current):
        return compute_stages(design, design.controller, current)

    def _deliver(self, generation, stage):
        """From the worker thread: hand the stage to the page's own thread."""
        self.doc.add_next_tick_callback(functools.partial(self._apply, generation, stage))

    def _apply(self, generation, stage):
        if generation != self.worker.generation:
            return                          # a newer change is being computed: this one is not shown
        key, value, started = self._changed.get(generation, (None, None, time.perf_counter()))
        if stage is None:
            self._changed = {g: v for g, v in self._changed.items() if g >= generation}
            self.status.text = self.status.text.replace("<b>computing</b>", "<b>updated</b>")
            return
        latency = time.perf_counter() - started
        self.latencies.append((key, stage.name, latency))
        log.info("change %s = %s: %s view updated %.0f ms after the change (computed in %.0f ms, %.0f ms CPU)",
                 key, value, stage.name, 1e3 * latency, 1e3 * stage.seconds, 1e3 * stage.cpu_seconds)
        if isinstance(stage.result, Exception):
            self._failed(key, stage)
            return
        if stage.name == "linear":
            self.good = self.session.design
            self._show_linear(*stage.result)
        elif stage.name == "sampled":
            self._show_numbers(stage.result)
        elif stage.name == "step":
            self._show_run("step", stage.result)
        elif stage.name.startswith("scenario:"):
            self.scenario_runs[stage.name.split(":", 1)[1]] = stage.result
            self._show_scenario()
        elif stage.name == "limits":
            self._limits_shown = stage.result
            self._show_limits(*self._limits_shown, pending=True)
        elif stage.name == "sampled_envelope":
            if self._limits_shown is not None:
                self._show_limits(*self._limits_shown, sampled=stage.result)
        elif stage.name == "requirements":
            self._show_requirements(stage.result)
        self.status.text += f" {html.escape(stage.name)} {1e3 * latency:.0f} ms;"

    def _failed(self, key, stage):
        exc = stage.result
        message = html.escape(str(exc))
        if stage.name == "linear":          # the views keep the last good design
            controller = self.session.controller
            self.session.accept(self.good)
            if self.good.controller != controller:
                self._controller_changed()
            if key is not None and key in self.errors:
                self.errors[key].text = _error(exc)
            self._stale(self.linear_figures + self.run_figures, False)
            self._stale_panels(False)
            values = self.session.values(self.good)
            if key in self.fields:
                p = next((q for q in self.session.parameters if q.key == key), None)
                self._sync(key, text=self.fields[key].value,
                           position=p.position(values[key]) if p is not None and values.get(key) is not None
                           else None)
        self.status.text = f"<span style='color:#b2182b'>{html.escape(stage.name)}: {message}</span>"

    # -------------------------------------------------------------------------------- views

    @staticmethod
    def _stale(figures, stale: bool):
        """Mark views being recomputed with an orange outline (paint only: no new layout in the browser)."""
        for fig in figures:
            fig.outline_line_color, fig.outline_line_width = ("#ff7f0e", 3) if stale else ("#e5e5e5", 1)

    def _stale_panels(self, stale: bool, panels=None):
        """Mark the requirements and the limits (or ``panels``) being recomputed with an orange rule on their left."""
        for div in panels or (self.requirements, self.limits):
            div.styles = {"border-left": "3px solid #ff7f0e" if stale else "3px solid transparent",
                          "padding-left": "6px"}

    def _show_linear(self, closed, observer_poles):
        m = closed.margins
        curves = closed.curves
        L = np.asarray(curves.loop)
        w = np.asarray(curves.frequency)
        with np.errstate(divide="ignore"):
            db = 20.0 * np.log10(np.abs(L))
        phase = np.degrees(np.unwrap(np.angle(L)))
        wc, pm = m.gain_crossover_frequency, m.phase_margin_deg
        if math.isfinite(wc) and wc > 0:
            # the whole curve moved by turns so that the phase at the crossover lies in (-360, 0] deg:
            # the phase margin is then the distance of that point above the -180 deg line
            at = float(np.interp(math.log(wc), np.log(w), phase))
            phase = phase - 360.0 * math.ceil(at / 360.0)
        self._show_numbers(closed)        # the numbers first: the browser draws them before the curves
        shown = slice(None, None, DRAWN_EVERY)
        self.bode_source.data = {"w": w[shown], "db": db[shown], "phase": phase[shown]}
        if math.isfinite(wc) and math.isfinite(pm) and wc > 0:
            at = float(np.interp(math.log(wc), np.log(w), phase))
            self.margin_source.data = {"x0": [wc], "y0": [at - pm], "x1": [wc], "y1": [at]}
            for span in self.crossover:
                span.location, span.visible = wc, True
        else:
            self.margin_source.data = {"x0": [], "y0": [], "x1": [], "y1": []}
            for span in self.crossover:
                span.visible = False
        wp, gm = m.phase_crossover_frequency, m.gain_margin
        if math.isfinite(wp) and math.isfinite(gm) and wp > 0 and gm > 0:
            self.gm_source.data = {"x0": [wp], "y0": [0.0], "x1": [wp], "y1": [-20.0 * math.log10(gm)]}
        else:
            self.gm_source.data = {"x0": [], "y0": [], "x1": [], "y1": []}
        r = np.abs(L)
        with np.errstate(divide="ignore", invalid="ignore"):
            shown = np.where(r > NYQUIST_LIMIT, NYQUIST_LIMIT * (1.0 + np.log(r / NYQUIST_LIMIT)) / r, 1.0) * L
        shown = shown[::DRAWN_EVERY]
        self.nyquist_source.data = {"re": shown.real, "im": shown.imag, "re_neg": shown.real, "im_neg": -shown.imag}
        theta = np.linspace(0.0, 2.0 * np.pi, 181)
        rm = m.modulus_margin
        self.circle_source.data = {"x": -1.0 + rm * np.cos(theta), "y": rm * np.sin(theta)} if math.isfinite(rm) \
            else {"x": [], "y": []}
        for name, values in (("linearised", closed.eigenvalues), ("designed", closed.designed_eigenvalues),
                             ("observer", observer_poles)):
            z = np.asarray(values, dtype=complex)
            self.pole_sources[name].data = {"re": z.real, "im": z.imag}
        self._stale(self.linear_figures, False)

    def _show_numbers(self, closed):
        m = closed.margins
        check = (closed.sampling or {}).get(closed.sampling_method)
        rows = [
            ("stable (linearised)", "stable", "yes" if closed.stable else "NO", closed.stable),
            ("phase margin", "phase_margin_deg", _fmt(m.phase_margin_deg, 4, "deg"), m.phase_margin_deg),
            ("gain crossover", "gain_crossover_frequency", _fmt(m.gain_crossover_frequency, 4, "rad/s"),
             m.gain_crossover_frequency),
            ("gain margin", "gain_margin_db", _fmt(m.gain_margin_db, 4, "dB"), m.gain_margin_db),
            ("delay margin", "delay_margin_s", _fmt(m.delay_margin_s, 4, "s"), m.delay_margin_s),
            ("sensitivity peak Ms", "sensitivity_peak", _fmt(m.sensitivity_peak, 4), m.sensitivity_peak),
            ("disk phase margin", "disk_phase_margin_deg", _fmt(m.disk_phase_margin_deg, 4, "deg"),
             m.disk_phase_margin_deg),
            ("noise gain n1 -> u", "noise_gain", _fmt(closed.noise_gain, 4, "V/m"), closed.noise_gain),
            (f"longest stable Ts ({closed.sampling_method})", "max_sampling_period_s",
             _fmt(closed.max_sampling_period_s, 4, "s") if check is not None else "computing...",
             closed.max_sampling_period_s),
        ]
        cells = "".join(
            f"<tr><td>{html.escape(label)}</td><td class='ehss-number' data-key='{key}' "
            f"data-value='{html.escape(repr(raw))}' style='text-align:right;padding-left:12px'>"
            f"<b>{html.escape(text)}</b></td></tr>" for label, key, text, raw in rows)
        self.numbers.text = ("<b>Closed loop</b> (linearised at rest, loop broken at the valve input u)"
                             f"<table style='font-size:95%'>{cells}</table>")

    def _show_run(self, which, result):
        controller = self.session.controller
        run = result.results.get(controller)
        fig = self.step if which == "step" else self.scenario
        if run is None:
            when = result.diverged.get(controller)
            self.run_labels[fig].text = f"the run diverged at t = {_fmt(when)} s"
            self._stale([fig], False)
            self.time_sources[which].data = {"t": [], "x_d": [], "x1": [], "u": []}
            return
        t, x1, x_d, u = decimate(run.time, run.position, run.reference, run.control)
        self.time_sources[which].data = {"t": t, "x_d": x_d, "x1": x1, "u": u}
        name = "" if which == "step" else f"{result.scenario.name}: "
        self.run_labels[fig].text = (f"{name}max |e1| {_fmt(run.metrics.max_abs_error, 3, 'm')}, "
                                     f"max |u| {_fmt(run.effort.control_peak, 3, 'V')}")
        self._stale([fig] + ([self.command] if which == "scenario" else []), False)

    def _show_scenario(self):
        run = self.scenario_runs.get(self.scenario_select.value)
        if run is not None:
            self._show_run("scenario", run)

    def _show_limits(self, limits, warnings, sampled=None, pending=False):
        """The report's limits of the design and of its controller, and the warnings (code and message).

        ``sampled``: the controller's ``SampledEnvelope`` (the ``sampled_envelope``
        stage), for the largest stable sampling period over the envelope;
        ``pending``: that stage is still to come.
        """
        c = limits.controllers.get(self.session.controller, {})
        method = self.session.design.table("simulation")["discretization"]
        envelope_ts = (sampled.methods.get(method) or {}).get("envelope_with_delay") if sampled is not None else None
        tau = c.get("max_valve_time_constant_s") or {}
        worst = ((c.get("envelope_margins") or {}).get("phase_margin_deg") or {}).get("worst")
        wh = limits.natural_frequency_rad_s
        rows = [
            ("hydraulic natural frequency omega_h", "natural_frequency_rad_s",
             f"{_fmt(wh, 4, 'rad/s')} ({_fmt(wh / (2 * math.pi), 4, 'Hz')})", wh),
            ("hydraulic damping zeta_h", "damping_ratio", _fmt(limits.damping_ratio, 3), limits.damping_ratio),
            ("valve bandwidth", "valve_bandwidth_rad_s", "ideal valve (eq 3)" if limits.valve_bandwidth_rad_s is None
             else _fmt(limits.valve_bandwidth_rad_s, 4, "rad/s"), limits.valve_bandwidth_rad_s),
            ("sampling Nyquist frequency pi/Ts", "nyquist_frequency_rad_s",
             _fmt(limits.nyquist_frequency_rad_s, 4, "rad/s"), limits.nyquist_frequency_rad_s),
            ("flow-limited velocity k_t u_max sqrt(P_s)/A", "max_velocity_m_s",
             _fmt(limits.max_velocity_m_s, 4, "m/s") if math.isfinite(limits.max_velocity_m_s)
             else "no command limit", limits.max_velocity_m_s),
            ("force capacity P_s A", "force_capacity_N", _fmt(limits.force_capacity_N, 4, "N"),
             limits.force_capacity_N),
            ("loop crossover", "crossover_rad_s", _fmt(c.get("crossover_rad_s"), 4, "rad/s"), c.get("crossover_rad_s")),
            ("closed-loop -3 dB bandwidth x_d -> x_p", "closed_loop_bandwidth_rad_s",
             _fmt(c.get("closed_loop_bandwidth_rad_s"), 4, "rad/s"), c.get("closed_loop_bandwidth_rad_s")),
            ("phase margin, worst over the envelope", "envelope_phase_margin_deg", _fmt(worst, 4, "deg"), worst),
            ("largest valve lag tau, envelope", "max_valve_time_constant_s", _fmt(tau.get("envelope"), 4, "s"),
             tau.get("envelope")),
            (f"largest stable Ts, envelope with delay ({method})", "envelope_with_delay_s",
             "computing..." if pending else _fmt(envelope_ts, 4, "s"), envelope_ts),
        ]
        cells = "".join(
            f"<tr><td>{html.escape(label)}</td><td class='ehss-limit' data-limit='{key}' "
            f"data-value='{html.escape(repr(raw))}' style='text-align:right;padding-left:12px'>"
            f"<b>{html.escape(text)}</b></td></tr>" for label, key, text, raw in rows)
        lines = "".join(f"<li class='ehss-warning' data-code='{html.escape(w.code)}'><b>{html.escape(w.code)}</b>: "
                        f"{html.escape(w.message)}</li>" for w in warnings)
        said = (f"<ul style='margin:2px 0;padding-left:18px;font-size:90%'>{lines}</ul>" if warnings
                else "<br><span style='color:#555'>no warnings</span>")
        self.limits.text = (f"<b>Limits</b> (the report's; {html.escape(registry.get(self.session.controller).label)})"
                            f"<table style='font-size:90%'>{cells}</table><span style='color:#555;font-size:85%'>inf: no "
                            f"limit within the analysed range</span><br><b>Warnings</b>{said}")
        self._stale_panels(False, [self.limits])

    def _show_requirements(self, section):
        self._stale_panels(False, [self.requirements])
        checks = section.checks
        if not checks:
            self.requirements.text = ("<b>Requirements</b><br>The design file has no [requirements]; only the "
                                      "toolkit's own checks apply.")
            return
        items = []
        for c in checks:
            color, word = _LIGHT[c.passed]
            items.append(f"<tr class='ehss-requirement' data-passed='{str(c.passed).lower()}'>"
                         f"<td><span style='display:inline-block;width:12px;height:12px;border-radius:6px;"
                         f"background:{color}'></span> <b>{word}</b></td><td>{html.escape(c.name)}</td>"
                         f"<td>{html.escape(c.detail)}</td></tr>")
        self.requirements.text = (f"<b>Requirements</b> ({sum(c.passed is True for c in checks)} of {len(checks)} "
                                  f"met)<table style='font-size:90%'>{''.join(items)}</table>")

    # -------------------------------------------------------------------------------- buttons

    def save(self):
        """Write the design the views show to the design-file field's path (loadable by ``Design.load``)."""
        from ehss_design.model.schema import check_output

        path = self.save_path.value.strip()
        try:
            check_output(path, "design file", kind="file")
            self.good.save(path)
        except (InputError, OSError) as exc:
            self.message.text = f"<span style='color:#b2182b'>{html.escape(str(exc))}</span>"
            return
        self.message.text = f"saved <code class='ehss-saved'>{html.escape(path)}</code>"
        log.info("saved the design to %s", path)

    def _replace_design(self, design):
        """Show ``design`` (a tuned one): every field and slider takes its values, then its views are computed."""
        self.session.accept(design)
        self._controller_changed()
        values = self.session.values()
        for key, field in self.fields.items():
            p = self.params[key]
            value = values.get(key)
            self._sync(key, text=p.text(value),
                       position=p.position(value) if p.slider and value is not None else None)
        self.change(None, None)

    def _run_command(self, label, argv_for, button, done=None):
        """Run an ``ehss-design`` command on the shown design in a subprocess; its last line goes to the page.

        ``done()`` is called on the page's thread when the command exits with status 0.
        """
        design = self.good
        folder = Path(design.source).parent if design.source else None
        handle = tempfile.NamedTemporaryFile("w", suffix=".toml", prefix=".ehss-app-", dir=folder, delete=False)
        handle.close()
        design.save(handle.name)
        button.disabled = True
        self.message.text = f"{label}: running ..."

        def run():
            try:
                finished = subprocess.run([sys.executable, "-m", "ehss_design", *argv_for(handle.name)],
                                          capture_output=True, text=True)
                lines = (finished.stdout.strip() or finished.stderr.strip()
                         or f"exit status {finished.returncode}").splitlines()
                text = f"{label} (exit {finished.returncode}): " + "<br>".join(html.escape(x) for x in lines[-4:])
                status = finished.returncode
            finally:
                Path(handle.name).unlink(missing_ok=True)

            def show():
                button.disabled = False
                self.message.text = text
                if done is not None and status == 0:
                    done()
            self.doc.add_next_tick_callback(show)

        import threading

        threading.Thread(target=run, daemon=True).start()

    def report(self):
        """``ehss-design report`` of the shown design into the report-directory field's directory."""
        directory = self.report_path.value.strip()
        self._run_command("report", lambda path: ["report", "--design", path, "-o", directory],
                          self.report_button)

    def tune(self):
        """``ehss-design tune`` from the shown design; the tuned design then replaces it on the page.

        The tuned design file is written beside the design-file field's path,
        as ``NAME-tuned.toml``.
        """
        from ehss_design.design import Design

        target = Path(self.save_path.value.strip() or Path.cwd() / "design.toml").with_name(
            f"{self.good.name}-tuned.toml")
        controller = self.good.controller
        self._run_command("tune", lambda path: ["tune", "--design", path, "--controller", controller, "-o",
                                                str(target), "--quiet"], self.tune_button,
                          done=lambda: self._replace_design(Design.load(target)))
