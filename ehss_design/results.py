"""Serialisation shared by every result object (JSON-safe dictionaries)."""

import dataclasses
import math

import numpy as np

from ehss_design.numerics import clean_complex

__all__ = ["jsonable", "Result", "attached", "data_fields"]


def jsonable(value):
    """Convert a value to something ``json.dumps`` accepts without loss of meaning.

    Complex numbers become ``[re, im]`` (a part below
    :data:`~ehss_design.numerics.ROUNDOFF_FLOOR` times the modulus written as 0), non-finite floats become the strings
    ``"inf"``, ``"-inf"`` or ``"nan"``, numpy arrays become (nested) lists,
    dataclasses and objects with ``to_dict()`` become dictionaries, and sympy
    expressions become strings that ``sympy.sympify`` parses back.
    """
    if hasattr(value, "to_dict") and not isinstance(value, type):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (complex, np.complexfloating)):
        value = clean_complex(value)
        return [jsonable(float(value.real)), jsonable(float(value.imag))]
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return value
    if value is None or isinstance(value, str):
        return value
    try:  # sympy objects, without importing sympy here
        import sympy

        if isinstance(value, sympy.Basic):
            if value.is_number and value.is_real:
                return jsonable(float(value))
            return sympy.sstr(value)
    except ImportError:  # pragma: no cover
        pass
    raise TypeError(f"cannot serialise {type(value).__name__}: {value!r}")


def attached(default=None):
    """A result field holding an object attached for further work (a python-control system, curves).

    It is not part of the result's numbers: left out of ``repr``, comparisons and :meth:`Result.to_dict`.
    """
    return dataclasses.field(default=default, repr=False, compare=False, metadata={"data": False})


def data_fields(result) -> list:
    """The fields of a result dataclass that are its data (every field but the :func:`attached` ones)."""
    return [f for f in dataclasses.fields(result) if f.metadata.get("data", True)]


class Result:
    """Mixin for frozen result dataclasses: ``to_dict()`` gives a JSON-safe dict of the data fields."""

    def to_dict(self) -> dict:
        """JSON-safe dictionary of the data fields (:func:`jsonable`; attached objects left out)."""
        return {f.name: jsonable(getattr(self, f.name)) for f in data_fields(self)}
