"""Math in the report: polynomials in descending powers of s, display names, MathML that parses."""

import re
import xml.etree.ElementTree as ET

import sympy as sp
from hypothesis import given, settings, strategies as st

from ehss_design.presentation.report.blocks import Math, _in_powers

s, l1, lam = sp.symbols("s l1 lam")


def _parse(mathml: str):
    # the presentation printer uses HTML named entities, which plain XML does not define
    return ET.fromstring(re.sub(r"&(InvisibleTimes|dd|ApplyFunction);", "", mathml))


coefficients = st.lists(st.one_of(st.integers(-9, 9), st.sampled_from([l1, lam, l1 * lam, l1 + lam, -l1])),
                        min_size=1, max_size=6)


@settings(max_examples=60, deadline=None)
@given(numerator=coefficients, denominator=coefficients)
def test_polynomial_form_is_the_same_function_in_descending_powers(numerator, denominator):
    num = sum(c * s ** k for k, c in enumerate(numerator))
    den = sum(c * s ** k for k, c in enumerate(denominator)) + s ** len(denominator)   # never zero
    expr = num / den
    top, bottom = _in_powers(expr, s)
    for terms in (top, bottom or []):
        powers = [k for _, k in terms]
        assert powers == sorted(powers, reverse=True) and len(set(powers)) == len(powers)
    rebuilt = sum(c * s ** k for c, k in top) / (sum(c * s ** k for c, k in bottom) if bottom else 1)
    assert sp.simplify(rebuilt - expr) == 0
    m = Math(expr, variable=s)
    _parse(m.mathml())                     # well-formed
    exponents = [int(e) for e in re.findall(r"s\^\{(\d+)\}", m.latex().split(r"}{")[0])]
    assert exponents == sorted(exponents, reverse=True)


def test_cfo_error_transfer_function_reads_as_in_a_textbook():
    l2, l3 = sp.symbols("l2 l3")
    den = s ** 4 + l1 * s ** 3 + (l1 * lam + l2) * s ** 2 + (l2 * lam + l3) * s + l3 * lam
    latex = Math(sp.expand(s ** 4 / den), variable=s).latex()
    assert latex == (r"\frac{s^{4}}{s^{4} + l_{1} s^{3} + \left(l_{1} \lambda + l_{2}\right) s^{2} + "
                     r"\left(l_{2} \lambda + l_{3}\right) s + l_{3} \lambda}")


def test_display_names_and_signs():
    le1, le2 = sp.symbols("le1 le2")
    m = Math(-s ** 2 - le1 * s + le2, variable=s)
    assert m.latex() == r"-s^{2} - l_{e1} s + l_{e2}"
    assert "lam" not in Math(lam * l1).mathml() and "&#955;" in Math(lam * l1).mathml()
    assert m.text == "-le1*s + le2 - s**2"   # the plain text stays sympy's (for results.json)


def test_a_dotted_left_hand_side():
    m = Math(sp.Symbol("R_1") * sp.Symbol("x_2"), lhs="xdot_3")
    assert m.latex().startswith(r"\dot{x}_{3} = ")
    tree = _parse(m.mathml(display=True))
    assert tree.get("display") == "block"
    mover = tree.find(".//{http://www.w3.org/1998/Math/MathML}mover")
    assert mover is not None and mover.get("accent") == "true"
