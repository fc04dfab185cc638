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
import re

import numpy as np

__all__ = ["Math", "Check", "Section", "Context", "Verdict", "fmt", "fmt_complex", "fmt_sum", "math_of", "PLANT_UNITS"]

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


#: How the toolkit's symbol names are displayed (sympy renders Greek names and subscripts itself).
DISPLAY_NAMES = {"lam": "lambda"}

_ACCENTS = {"dddot": "&#x20DB;", "ddot": "&#xA8;", "dot": "&#x2D9;", "hat": "^", "tilde": "~"}
_ACCENTED_MI = re.compile(r"<mi>([A-Za-z]+?)(" + "|".join(_ACCENTS) + r")</mi>")


def _display_symbol(symbol):
    """``lam`` -> lambda, ``le1`` -> l_e1 (the ESO's gains), ``l1`` stays (sympy subscripts it)."""
    import sympy as sp

    name = DISPLAY_NAMES.get(symbol.name) or re.sub(r"^le(\d+)$", r"l_e\1", symbol.name)
    return sp.Symbol(name, **symbol.assumptions0) if name != symbol.name else symbol


def _in_powers(expr, variable):
    """``expr`` as (numerator, denominator), each a list of (coefficient, power of ``variable``), descending."""
    import sympy as sp

    def terms(side):
        return [(sp.factor(c), k) for (k,), c in sp.Poly(sp.expand(side), variable).terms()]

    num, den = sp.fraction(sp.together(expr))
    if variable not in den.free_symbols:   # a constant denominator goes into the coefficients
        return terms(num / den), None
    return terms(num), terms(den)


def _polynomial(terms, variable, printer, mathml: bool) -> str:
    """One polynomial in descending powers, printed term by term (sympy would reorder the terms)."""
    import sympy as sp

    out = []
    for i, (c, k) in enumerate(terms):
        negative = c.could_extract_minus_sign()
        c = -c if negative else c
        power = None if k == 0 else (variable if k == 1 else variable ** k)
        if power is None:
            body = printer(c)
        elif c == 1:
            body = printer(power)
        else:
            coefficient = printer(c)
            if isinstance(c, sp.Add):
                coefficient = (f"<mrow><mo>(</mo>{coefficient}<mo>)</mo></mrow>" if mathml
                               else rf"\left({coefficient}\right)")
            body = f"{coefficient}<mo>&InvisibleTimes;</mo>{printer(power)}" if mathml \
                else f"{coefficient} {printer(power)}"
        sign = "-" if negative else ("+" if i else "")
        if mathml:
            out.append((f"<mo>{sign}</mo>" if sign else "") + body)
        else:
            out.append((f" {sign} " if i else ("-" if negative else "")) + body)
    return f"<mrow>{''.join(out)}</mrow>" if mathml else "".join(out)


@dataclasses.dataclass(frozen=True)
class Math:
    """A sympy expression (or equation) to render as mathematics.

    Parameters
    ----------
    expr : sympy expression
    lhs : str or sympy expression, optional
        Left-hand side: the block shows ``lhs = expr``. A string is a symbol name
        (``"xdddot_p"`` is x_p with three dots).
    variable : sympy Symbol, optional
        Show ``expr`` as a ratio of polynomials in descending powers of it (``s``).
    """

    expr: object
    lhs: object = ""
    variable: object = None

    def _parts(self):
        import sympy as sp

        expr = sp.sympify(self.expr)
        names = {s: _display_symbol(s) for s in expr.free_symbols if isinstance(s, sp.Symbol)}
        names = {k: v for k, v in names.items() if k is not v}
        if names:
            expr = expr.xreplace(names)
        lhs = sp.Symbol(self.lhs) if isinstance(self.lhs, str) and self.lhs else (self.lhs or None)
        return lhs, expr

    @property
    def text(self) -> str:
        """The expression as plain text (sympy ``sstr``)."""
        import sympy as sp

        body = sp.sstr(self.expr)
        return f"{sp.sstr(self.lhs)} = {body}" if self.lhs else body

    def _body(self, expr, printer, mathml):
        if self.variable is None:
            return printer(expr)
        num, den = _in_powers(expr, self.variable)
        top = _polynomial(num, self.variable, printer, mathml)
        if den is None:
            return top
        bottom = _polynomial(den, self.variable, printer, mathml)
        return f"<mfrac>{top}{bottom}</mfrac>" if mathml else rf"\frac{{{top}}}{{{bottom}}}"

    def latex(self) -> str:
        """The expression as LaTeX."""
        import sympy as sp

        lhs, expr = self._parts()
        body = self._body(expr, sp.latex, mathml=False)
        return f"{sp.latex(lhs)} = {body}" if lhs is not None else body

    def mathml(self, display: bool = False) -> str:
        """The expression as presentation MathML (for the HTML report)."""
        import sympy as sp

        def printer(e):
            return sp.mathml(e, printer="presentation")

        lhs, expr = self._parts()
        body = self._body(expr, printer, mathml=True)
        if lhs is not None:
            body = f"{printer(lhs)}<mo>=</mo>{body}"
        body = _ACCENTED_MI.sub(lambda m: f'<mover accent="true"><mi>{m.group(1)}</mi><mo>{_ACCENTS[m.group(2)]}'
                                          "</mo></mover>", body)
        mode = "block" if display else "inline"
        return f'<math xmlns="http://www.w3.org/1998/Math/MathML" display="{mode}"><mrow>{body}</mrow></math>'

    def __str__(self):
        return self.text


def math_of(expr, lhs="", variable=None) -> Math:
    """A :class:`Math` cell or block for ``expr`` (see :class:`Math`)."""
    return Math(expr, lhs, variable)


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
        """JSON-safe dictionary of the check."""
        from ehss_design.results import jsonable

        return {"name": self.name, "passed": self.passed, "detail": self.detail, "section": self.section,
                "gate": self.gate, "kind": self.kind, "measured": jsonable(self.measured),
                "limit": jsonable(self.limit)}

    @property
    def label(self) -> str:
        """``PASS``, ``FAIL`` or ``N/A``."""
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
        """Append a paragraph (``style``: optional CSS class)."""
        self.blocks.append({"kind": "p", "text": text, "style": style})

    def items(self, items):
        """Append a bulleted list."""
        self.blocks.append({"kind": "list", "items": list(items)})

    def code(self, text):
        """Append a code block."""
        self.blocks.append({"kind": "code", "text": text})

    def math(self, expr, lhs="", label: str = "", variable=None):
        """Append a displayed formula."""
        self.blocks.append({"kind": "math", "math": expr if isinstance(expr, Math) else Math(expr, lhs, variable),
                            "label": label})

    def table(self, header, rows, caption=None):
        """Append a table."""
        self.blocks.append({"kind": "table", "header": list(header),
                            "rows": [[c if isinstance(c, (Math, Verdict)) else str(c) for c in r] for r in rows],
                            "caption": caption})

    def figure(self, name, figure, caption):
        """Append a figure."""
        self.blocks.append({"kind": "figure", "name": name, "figure": figure, "caption": caption})

    def check(self, name, passed, detail="", gate=False, kind="design", measured=None, limit=None):
        """Record a check of this section (name, verdict, detail; ``gate`` for a requirement)."""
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


class Verdict(str):
    """A yes/no table cell that knows whether its answer is the good one: the HTML colours it by that.

    ``Verdict(True)`` is a good "yes", ``Verdict(False)`` a bad "no" (``fmt`` of a boolean);
    ``Verdict(flag, good=not flag)`` for a question whose "no" is the good answer ("saturated?").
    It is the string "yes" or "no" everywhere else (Markdown, results.json, comparisons).
    """

    good: bool

    def __new__(cls, answer, good=None):
        if isinstance(answer, str):
            text, good = answer, bool(good)
        else:
            text, good = ("yes" if answer else "no"), (bool(answer) if good is None else bool(good))
        obj = super().__new__(cls, text)
        obj.good = good
        return obj

    def __getnewargs__(self):
        return str(self), self.good


def fmt(value, digits: int = 5) -> str:
    """A number for a table: ``digits`` significant figures; booleans as a :class:`Verdict` (yes is good); None as "-"."""
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return Verdict(bool(value))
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


def fmt_sum(terms, digits: int = 4) -> str:
    """``c1 name1 - c2 name2 ...`` from (coefficient, name) pairs, signs written once."""
    out = ""
    for i, (c, name) in enumerate(terms):
        c = float(c)
        sign = "-" if c < 0 else "+"
        out += (f" {sign} " if i else ("-" if c < 0 else "")) + f"{fmt(abs(c), digits)} {name}"
    return out or "0"


def fmt_complex(value, digits: int = 5) -> str:
    """``a + bj`` with ``digits`` significant figures (``a`` alone when ``|b| <= 1e-6 |a|``)."""
    value = complex(value)
    if abs(value.imag) <= 1e-6 * abs(value.real):
        return fmt(value.real, digits)
    sign = "+" if value.imag > 0 else "-"
    return f"{fmt(value.real, digits)} {sign} {fmt(abs(value.imag), digits)}j"
