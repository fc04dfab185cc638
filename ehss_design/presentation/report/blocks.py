"""The building blocks of a report: sections of content blocks, checks, number and math formatting.

A section is data plus a list of content blocks that both templates (HTML and
Markdown) render the same way. Block kinds (dictionaries with a ``kind`` key):

``p``
    ``text`` (backticks mark code), optional ``style`` ("warning", "note")
``list``
    ``items`` (strings)
``code``
    ``text`` (preformatted)
``math``
    ``math``: a :class:`Math` (rendered as MathML in HTML, ``$$...$$`` in Markdown), ``label``
``table``
    ``header`` (strings), ``rows`` (strings or :class:`Math` cells), optional ``caption``
``figure``
    ``name``, ``caption``, ``figure`` (a matplotlib Figure or ControlPlot; the builder
    saves it and replaces it by the file paths)
``checks``
    ``checks`` (list of :class:`Check`)
"""

import dataclasses
import math

import numpy as np

__all__ = ["Math", "Check", "Section", "Context", "fmt", "fmt_complex", "math_of", "PLANT_UNITS"]

PLANT_UNITS = {
    "m": ("m", "kg", "load mass"),
    "V_t": ("V_t", "m^3", "total actuator volume"),
    "beta_e": ("beta_e", "Pa", "effective bulk modulus"),
    "A": ("A", "m^2", "ram area"),
    "k_t": ("k_t", "m^3/(s V Pa^0.5)", "valve flow gain"),
    "P_s": ("P_s", "Pa", "supply pressure"),
    "C_t": ("C_t", "m^3/(s Pa)", "total leakage coefficient"),
    "B": ("B", "N s/m", "viscous friction coefficient"),
    "stroke": ("stroke", "m", "usable piston travel"),
}


@dataclasses.dataclass(frozen=True)
class Math:
    """A sympy expression (or relation) to render as mathematics; ``text`` is its sympy string."""

    expr: object
    lhs: str = ""

    @property
    def text(self) -> str:
        import sympy as sp

        body = sp.sstr(self.expr)
        return f"{self.lhs} = {body}" if self.lhs else body

    def latex(self) -> str:
        import sympy as sp

        body = sp.latex(self.expr)
        return f"{self.lhs} = {body}" if self.lhs else body

    def mathml(self, display: bool = False) -> str:
        import sympy as sp

        body = sp.mathml(self.expr, printer="presentation")
        if self.lhs:
            body = f"<mi>{_escape(self.lhs)}</mi><mo>=</mo>{body}"
        mode = "block" if display else "inline"
        return f'<math xmlns="http://www.w3.org/1998/Math/MathML" display="{mode}"><mrow>{body}</mrow></math>'

    def __str__(self):
        return self.text


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def math_of(expr, lhs: str = "") -> Math:
    """A :class:`Math` cell or block for ``expr``."""
    return Math(expr, lhs)


@dataclasses.dataclass
class Check:
    """One pass/fail check shown in the summary.

    ``passed`` is None when the check could not be evaluated. A failing
    ``gate`` check (the stability of the design's own controller) stops the
    report unless ``--allow-unstable`` was given. ``kind`` is ``"requirement"``
    (the user's) or ``"design"`` (the toolkit's own checks).
    """

    name: str
    passed: bool | None
    detail: str = ""
    section: str = ""
    gate: bool = False
    kind: str = "design"
    measured: object = None
    limit: object = None

    def to_dict(self) -> dict:
        from ehss_design.results import jsonable

        return {"name": self.name, "passed": self.passed, "detail": self.detail, "section": self.section,
                "gate": self.gate, "kind": self.kind, "measured": jsonable(self.measured),
                "limit": jsonable(self.limit)}

    @property
    def label(self) -> str:
        return {True: "PASS", False: "FAIL", None: "N/A"}[self.passed]


@dataclasses.dataclass
class Section:
    """One section of a report: title, content blocks, data for ``results.json``, checks."""

    key: str
    title: str
    blocks: list = dataclasses.field(default_factory=list)
    data: dict = dataclasses.field(default_factory=dict)
    checks: list = dataclasses.field(default_factory=list)

    def p(self, text, style=None):
        self.blocks.append({"kind": "p", "text": text, "style": style})

    def items(self, items):
        self.blocks.append({"kind": "list", "items": list(items)})

    def code(self, text):
        self.blocks.append({"kind": "code", "text": text})

    def math(self, expr, lhs: str = "", label: str = ""):
        self.blocks.append({"kind": "math", "math": expr if isinstance(expr, Math) else Math(expr, lhs),
                            "label": label})

    def table(self, header, rows, caption=None):
        self.blocks.append({"kind": "table", "header": list(header),
                            "rows": [[c if isinstance(c, Math) else str(c) for c in r] for r in rows],
                            "caption": caption})

    def figure(self, name, figure, caption):
        self.blocks.append({"kind": "figure", "name": name, "figure": figure, "caption": caption})

    def check(self, name, passed, detail="", gate=False, kind="design", measured=None, limit=None):
        self.checks.append(Check(name, None if passed is None else bool(passed), detail, self.key, gate, kind,
                                 measured, limit))


@dataclasses.dataclass
class Context:
    """What the stages share: the design, options and the results computed once."""

    design: object
    allow_unstable: bool = False
    audit: bool = False
    results: dict = dataclasses.field(default_factory=dict)
    warnings: list = dataclasses.field(default_factory=list)
    settings: dict = dataclasses.field(default_factory=dict)


def fmt(value, digits: int = 5) -> str:
    """A number for a table: ``digits`` significant figures; booleans as yes/no; None as "-"."""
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
    """``a + bj`` with ``digits`` significant figures (``a`` alone when ``|b| <= 1e-6 |a|``)."""
    value = complex(value)
    if abs(value.imag) <= 1e-6 * abs(value.real):
        return fmt(value.real, digits)
    sign = "+" if value.imag > 0 else "-"
    return f"{fmt(value.real, digits)} {sign} {fmt(abs(value.imag), digits)}j"
