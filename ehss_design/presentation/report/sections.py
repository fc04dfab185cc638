"""The report's sections, each built from the public API of one computing module.

A section is data plus a list of content blocks (paragraphs, tables, code,
figures) that both templates (HTML and Markdown) render the same way. Section
functions only call the toolkit's public API and format its result objects;
they compute nothing themselves. Figures are drawn by :mod:`ehss_design.presentation.plots`.

Block kinds (dictionaries with a ``kind`` key):

``p``       ``text`` (backticks mark code), optional ``style`` ("warning", "note")
``list``    ``items`` (strings)
``code``    ``text`` (preformatted)
``table``   ``header`` (strings), ``rows`` (lists of strings), optional ``caption``
``figure``  ``name``, ``caption``, ``figure`` (matplotlib Figure; the builder saves
            it and replaces it by ``svg`` / ``png`` paths)
``checks``  ``checks`` (list of :class:`Check`)
"""

import dataclasses
import importlib
import math
import platform

import numpy as np

from ehss_design.results import jsonable

__all__ = ["Check", "Section", "Context", "MODELLING_CHOICES", "fmt", "fmt_complex", "api",
           "summary_section", "settings_section", "inputs_section", "plant_section",
           "errata_section", "pending_section", "PendingAPI", "paper_findings"]

#: The modelling choices every result states (shown in the report's settings section).
MODELLING_CHOICES = (
    "The controllers and observers know only the nominal f_k = R1 x2 and the constant nominal "
    "R2 evaluated at P_L = 0 (from the derived jerk form); the rest of the jerk is the lumped "
    "disturbance f_u they estimate.",
    "x1 (position), x2 (velocity) and x3 (acceleration) are measured; x3 is the plant's "
    "acceleration from eq (1).",
    "The CFO uses x1, x2, x3 in its correction L e_c; the ESO uses the measured x2 in f_k and "
    "x1 only for its correction.",
    "ESO-BSMC is the same backstepping sliding mode law with the same gains, using the ESO's z4 "
    "as the disturbance estimate.",
    "The true plant is the physical model of eqs (1)-(3) with valve flow k_t u sqrt(P_s - P_L "
    "sign u), with the Section 4 perturbations Delta R1 = delta R1, Delta R2 = delta R2, "
    "delta(t) = 0.1 sin(pi t).",
    "Initial state at rest: x_p = v = 0 and P_L = f_d(0)/A (so the acceleration is zero); "
    "observer and integrator states are zero.",
)

PLANT_UNITS = {
    "m": ("m", "kg", "load mass"),
    "V_t": ("V_t", "m^3", "total actuator volume"),
    "beta_e": ("beta_e", "Pa", "effective bulk modulus"),
    "A": ("A", "m^2", "ram area"),
    "k_t": ("k_t", "m^3/(s V Pa^0.5)", "valve flow gain"),
    "P_s": ("P_s", "Pa", "supply pressure"),
    "C_t": ("C_t", "m^3/(s Pa)", "total leakage coefficient"),
    "B": ("B", "N s/m", "viscous friction coefficient"),
}


class PendingAPI(Exception):
    """The computing module a section needs is not part of this toolkit version."""


def api(module: str, name: str):
    """``ehss_design.<module>.<name>``, or :class:`PendingAPI` when it does not exist.

    Only a missing module or attribute counts as pending; any other import
    error propagates (a broken module must not be reported as "not yet there").
    """
    try:
        mod = importlib.import_module(f"ehss_design.{module}")
    except ModuleNotFoundError as exc:
        if exc.name == f"ehss_design.{module}":
            raise PendingAPI(f"ehss_design.{module}") from None
        raise
    try:
        return getattr(mod, name)
    except AttributeError:
        raise PendingAPI(f"ehss_design.{module}.{name}") from None


@dataclasses.dataclass
class Check:
    """One pass/fail design check shown in the summary.

    ``passed`` is None when the check could not be evaluated. A failing
    ``gate`` check (stability of the design itself) stops the report unless
    ``--allow-unstable`` was given.
    """

    name: str
    passed: bool | None
    detail: str = ""
    section: str = ""
    gate: bool = False

    def to_dict(self) -> dict:
        return {"name": self.name, "passed": self.passed, "detail": self.detail, "section": self.section,
                "gate": self.gate}

    @property
    def label(self) -> str:
        return {True: "PASS", False: "FAIL", None: "N/A"}[self.passed]


@dataclasses.dataclass
class Section:
    """One section of the report: title, content blocks, data for ``results.json``, checks."""

    key: str
    title: str
    blocks: list = dataclasses.field(default_factory=list)
    data: dict = dataclasses.field(default_factory=dict)
    checks: list = dataclasses.field(default_factory=list)
    available: bool = True

    # small builders, so section functions read as prose
    def p(self, text, style=None):
        self.blocks.append({"kind": "p", "text": text, "style": style})

    def items(self, items):
        self.blocks.append({"kind": "list", "items": list(items)})

    def code(self, text):
        self.blocks.append({"kind": "code", "text": text})

    def table(self, header, rows, caption=None):
        self.blocks.append({"kind": "table", "header": list(header),
                            "rows": [[str(c) for c in r] for r in rows], "caption": caption})

    def figure(self, name, figure, caption):
        self.blocks.append({"kind": "figure", "name": name, "figure": figure, "caption": caption})

    def check(self, name, passed, detail="", gate=False):
        self.checks.append(Check(name, None if passed is None else bool(passed), detail, self.key, gate))


@dataclasses.dataclass
class Context:
    """What the sections share: the design, options and results computed so far."""

    design: object
    allow_unstable: bool = False
    results: dict = dataclasses.field(default_factory=dict)
    warnings: list = dataclasses.field(default_factory=list)


# ----------------------------------------------------------------------------- formatting

def fmt(value, digits: int = 5) -> str:
    """A number for a table: ``digits`` significant figures; booleans as yes/no."""
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    if isinstance(value, (complex, np.complexfloating)):
        return fmt_complex(value, digits)
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{digits}g}"


def fmt_complex(value, digits: int = 5) -> str:
    """``a + bj`` with ``digits`` significant figures.

    ``a`` alone when ``|b| <= 1e-6 |a|``: an imaginary part that small is the
    rounding of a root finder at a repeated root, not a property of the system.
    """
    value = complex(value)
    if abs(value.imag) <= 1e-6 * abs(value.real):
        return fmt(value.real, digits)
    sign = "+" if value.imag > 0 else "-"
    return f"{fmt(value.real, digits)} {sign} {fmt(abs(value.imag), digits)}j"


def sstr(expr) -> str:
    """A sympy expression as a string that ``sympy.sympify`` parses back."""
    import sympy as sp

    return sp.sstr(expr)


# ----------------------------------------------------------------------------- sections

def inputs_section(ctx: Context) -> Section:
    """The complete inputs: plant parameters, observer and controller settings, extra tables."""
    d = ctx.design
    sec = Section("inputs", "Inputs")
    sec.p(f"Design `{d.name}`: the complete inputs are in `design.toml` next to this report; "
          f"`ehss-design report --config design.toml` reproduces it.")
    rows = [[PLANT_UNITS[k][0], PLANT_UNITS[k][2], fmt(v, 6), PLANT_UNITS[k][1]]
            for k, v in d.plant.to_dict().items()]
    sec.table(["symbol", "quantity", "value", "unit"], rows, "Plant parameters (Table 1 unless changed)")
    sec.table(["quantity", "value"], [
        ["observer bandwidth omega [rad/s]", fmt(d.bandwidth, 6)],
        ["observer pole pattern", d.pattern],
        *[[f"BSMC {k}", fmt(v, 6)] for k, v in d.bsmc.to_dict().items()],
        *[[f"PID {k}", fmt(v, 6)] for k, v in d.pid.to_dict().items()],
    ], "Observer and controller settings")
    for table, values in d.extra.items():
        rows = [[k, fmt(v, 6) if isinstance(v, (int, float)) else str(v)] for k, v in values.items()]
        sec.table(["key", "value"], rows, f"[{table}] table")
    sec.data = d.to_dict()
    return sec


def plant_section(ctx: Context) -> Section:
    """The derived jerk form (4)-(5) and its numbers (:mod:`ehss_design.model.symbolic`, :mod:`ehss_design.model.plant`)."""
    derive_plant = api("model.symbolic", "derive_plant")
    jerk_coefficients = api("model.plant", "jerk_coefficients")
    sec = Section("plant", "Plant model and the derived jerk form")
    form = derive_plant()
    coeffs = jerk_coefficients(ctx.design.plant)
    ctx.results["jerk"] = coeffs
    sec.p("The third-order (jerk) form (4) is derived by sympy from eqs (1)-(3): eq (1) is "
          "differentiated once, eq (2) with the valve flow (3) substituted for the pressure rate, "
          "and the acceleration eliminated with eq (1) again. Nothing here is typed in from the paper.")
    sec.code("dddx_p = R1*x2 + R2*u + F\n"
             f"R1  = {sstr(form.R1)}\n"
             f"R2  = {sstr(form.R2)}\n"
             f"phi = {sstr(form.phi)}\n"
             f"F   = {sstr(form.F)}")
    sec.table(["coefficient", "value", "unit"], [
        ["R1", fmt(coeffs.R1, 6), "1/s^2"],
        ["R2 (P_L = 0, nominal)", fmt(coeffs.R2, 6), "m/(s^3 V)"],
        ["phi", fmt(coeffs.phi, 6), "m/(s^3 Pa)"],
        ["hydraulic natural frequency omega_h", fmt(coeffs.natural_frequency, 6), "rad/s"],
        ["hydraulic damping ratio zeta_h", fmt(coeffs.damping_ratio, 6), "-"],
    ], "Derived coefficients for these plant parameters")
    sec.data = {"symbolic": {"R1": sstr(form.R1), "R2": sstr(form.R2), "phi": sstr(form.phi),
                             "F": sstr(form.F),
                             "natural_frequency": sstr(form.natural_frequency),
                             "damping_ratio": sstr(form.damping_ratio)},
                "numeric": coeffs.to_dict()}
    return sec


def errata_section(ctx: Context) -> Section:
    """Every registered comparison of :mod:`ehss_design.studies.paper`: the errata first, then what agrees."""
    compare_all = api("studies.paper", "compare_all")
    sec = Section("errata", "The paper's printed equations against the derived ones")
    items = list(compare_all())
    ctx.results["errata"] = items
    differ = [c for c in items if not c.agrees]
    sec.p(f"{len(items)} printed items (equations, numbers, claims) are compared with what the toolkit "
          f"derives or measures: {len(items) - len(differ)} agree and {len(differ)} differ. Where they differ "
          "the toolkit's derivation stands; each note says how the two were compared.")
    if differ:
        sec.table(["where", "printed", "derived / measured", "note"],
                  [[c.equation, c.printed, c.derived, c.note] for c in differ],
                  f"Errata: the {len(differ)} items that differ")
    sec.table(["where", "printed", "derived / measured", "agrees"],
              [[c.equation, c.printed, c.derived, fmt(c.agrees)] for c in items if c.agrees],
              f"The {len(items) - len(differ)} items that agree")
    sec.data = {"comparisons": [c.to_dict() for c in items], "agree": len(items) - len(differ),
                "differ": len(differ)}
    return sec


def pending_section(key: str, title: str, missing: str) -> Section:
    """Placeholder for a section whose computing module is not available."""
    sec = Section(key, title, available=False)
    sec.p(f"Not available in this toolkit version ({missing} is missing).", style="warning")
    sec.data = {"available": False, "missing": missing}
    return sec


def summary_section(ctx: Context, sections: list) -> Section:
    """The summary: the design checks of every section, and the verdict."""
    sec = Section("summary", "Summary")
    checks = [c for s in sections for c in s.checks]
    failed = [c for c in checks if c.passed is False]
    unstable = ctx.results.get("unstable", [])
    d = ctx.design
    sec.p(f"Design `{d.name}`: {d.pattern} observer pole pattern at omega = {fmt(d.bandwidth)} rad/s, "
          f"BSMC k1 = {fmt(d.bsmc.k1)}, k2 = {fmt(d.bsmc.k2)}, k3 = {fmt(d.bsmc.k3)}, "
          f"c1 = {fmt(d.bsmc.c1)}, c2 = {fmt(d.bsmc.c2)}.")
    if unstable:
        sec.p("UNSTABLE DESIGN: " + "; ".join(unstable) + ". This report was produced on request "
              "(--allow-unstable); its simulations and margins describe an unstable system.",
              style="warning")
    passed = sum(1 for c in checks if c.passed)
    sec.p(f"{passed} of {len(checks)} design checks pass"
          + (f"; failing: {', '.join(c.name for c in failed)}." if failed else "."),
          style="warning" if failed else "note")
    sec.blocks.append({"kind": "checks", "checks": checks})
    for w in ctx.warnings:
        sec.p(w, style="warning")
    findings = paper_findings(ctx)
    if findings:
        sec.p("What the toolkit finds about the paper (details in the sections below):")
        sec.items(findings)
    sec.data = {"checks": [c.to_dict() for c in checks], "passed": passed, "failed": len(failed),
                "unstable": list(unstable), "all_passed": not failed and not unstable,
                "findings": findings}
    return sec


def paper_findings(ctx: Context) -> list:
    """Short statements of where the paper and the toolkit's results differ, built from the results."""
    out = []
    items = ctx.results.get("errata")
    if items:
        differ = [c for c in items if not c.agrees]
        out.append(f"{len(differ)} of {len(items)} printed equations, numbers and claims differ from what the "
                   "toolkit derives or measures: " + "; ".join(c.equation for c in differ[:12])
                   + ("; ..." if len(differ) > 12 else "") + ".")
    tracking = ctx.results.get("tracking")
    if tracking is not None:
        for claim in tracking.claims:
            if not claim.holds:
                out.append(f"Claim not confirmed: {claim.claim}. Finding: {claim.finding}.")
    closed = ctx.results.get("closed_loop")
    if closed:
        cfo = closed.get("cfo")
        if cfo is not None and cfo.eigenvalue_pairs:
            worst = max(cfo.eigenvalue_pairs, key=lambda p: p["relative_shift"])
            out.append("The separation the design assumes (observer and tracking-error dynamics independent) does "
                       "not hold on the physical plant: the linearised CFO-BSMC eigenvalues move by up to "
                       f"{100 * worst['relative_shift']:.3g} % from the designed ones, because the lumped "
                       "disturbance depends on the state; the loop stays stable.")
    simulation = ctx.results.get("simulation", {})
    case2 = simulation.get("case2")
    if case2 is not None:
        differ = [c for c in case2.table.comparisons if not c.agrees]
        if differ:
            from ehss_design.studies.paper import PRINTED

            imp = case2.table.improvements["mae"]
            printed = [PRINTED.get(f"Section 4: E_MAE improvement CFO-BSMC vs {b} (%)") for b in ("PID", "ESO-BSMC")]
            out.append(f"Table 2 (Case 2): {len(differ)} of {len(case2.table.comparisons)} printed values and "
                       f"percentages are not reproduced; recomputed, CFO-BSMC improves the MAE by "
                       f"{imp['pid']:.4g} % over PID and {imp['eso']:.4g} % over ESO-BSMC (printed: "
                       f"{fmt(printed[0])} % and {fmt(printed[1])} %). Eq (47) is the standard deviation of |e1|, "
                       "not an RMS, and eq (48) is a sum over samples in m s.")
    return out


def settings_section(ctx: Context) -> Section:
    """Modelling choices, settings of each analysis, and software versions."""
    import control
    import matplotlib
    import scipy
    import sympy

    from ehss_design import __version__

    sec = Section("settings", "Settings, modelling choices and versions")
    sec.p("Modelling choices (the same in every analysis and simulation):")
    sec.items(MODELLING_CHOICES)
    settings = {k: jsonable(v) for k, v in ctx.results.get("settings", {}).items()}
    for name, values in settings.items():
        if isinstance(values, dict) and values:
            rows = [[k, _setting(v)] for k, v in _flatten(values)
                    if k.split(".")[0] not in ("plant", "nominal_plant", "nominal")]
            sec.table(["setting", "value"], rows, f"Settings: {name}")
    versions = {"ehss-design": __version__, "python-control": control.__version__,
                "numpy": np.__version__, "scipy": scipy.__version__, "sympy": sympy.__version__,
                "matplotlib": matplotlib.__version__, "python": platform.python_version()}
    try:
        import numba

        versions["numba"] = numba.__version__
    except ImportError:  # pragma: no cover
        pass
    sec.table(["package", "version"], [[k, v] for k, v in versions.items()], "Software versions")
    sec.data = {"modelling_choices": list(MODELLING_CHOICES), "settings": settings}
    ctx.results["versions"] = versions
    return sec


def _flatten(values: dict, prefix: str = ""):
    """``(dotted key, value)`` pairs of a nested mapping."""
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            yield from _flatten(value, name + ".")
        else:
            yield name, value


def _setting(value) -> str:
    if isinstance(value, bool) or isinstance(value, (int, float)):
        return fmt(value, 6)
    if isinstance(value, list):
        return ", ".join(_setting(v) for v in value)
    return "-" if value is None else str(value)
