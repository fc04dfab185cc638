"""The paper's printed equations and numbers, entered once, and their comparison with ours.

Everything the paper prints that the toolkit checks is in :data:`PRINTED`, written
as the paper shows it (``sympy`` strings in the symbols of
:mod:`ehss_design.symbolic`, or numbers). :func:`errata` compares each entry with
what the code derives or measures and returns the differences as data.
"""

import dataclasses

from .results import Result

__all__ = ["PRINTED", "Erratum", "Comparison"]

#: Printed expressions and numbers, keyed by the equation or place in the paper.
#: Values are sympy-parsable strings (as printed) or numbers.
PRINTED: dict = {}


@dataclasses.dataclass(frozen=True)
class Comparison(Result):
    """One printed item against the derived or measured one.

    Attributes
    ----------
    equation : str
        Where the paper prints it, e.g. ``"eq (5): F"`` or ``"Section 4: ESO/CFO gain ratio"``.
    printed : str
        What the paper prints.
    derived : str
        What the toolkit derives or measures.
    agrees : bool
        True when the two are equal (symbolically, or numerically within the
        stated tolerance).
    note : str
        Why they differ, or how they were compared.
    """

    equation: str
    printed: str
    derived: str
    agrees: bool
    note: str = ""


Erratum = Comparison  # a comparison that does not agree
