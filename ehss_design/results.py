"""Serialisation shared by every result object (JSON-safe dictionaries)."""

import dataclasses
import math

import numpy as np

from ehss_design.numerics import clean_complex

__all__ = ["jsonable", "Result", "attached", "data_fields", "frozen", "thawed", "FrozenDict", "FrozenList"]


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


# ----------------------------------------------------------------------------- immutable results

class FrozenDict(dict):
    """A ``dict`` that cannot be changed: a result shared by caches is never altered by one of its users.

    It compares, prints and serialises like a ``dict`` (``json.dumps`` and TOML writers take it);
    ``dict(frozen)`` or :func:`thawed` gives a mutable copy.
    """

    def _refuse(self, *args, **kwargs):
        """Refused: this dict is read-only (``dict(result)`` gives a copy to change)."""
        raise TypeError("this result is read-only (shared by every caller): change a copy, e.g. dict(result)")

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _refuse

    def __reduce__(self):
        return FrozenDict, (dict(self),)

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self

    __hash__ = None


class FrozenList(list):
    """A ``list`` that cannot be changed (see :class:`FrozenDict`)."""

    def _refuse(self, *args, **kwargs):
        """Refused: this list is read-only (``list(result)`` gives a copy to change)."""
        raise TypeError("this result is read-only (shared by every caller): change a copy, e.g. list(result)")

    __setitem__ = __delitem__ = __iadd__ = __imul__ = append = extend = insert = pop = remove = clear = sort = \
        reverse = _refuse

    def __reduce__(self):
        return FrozenList, (list(self),)

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


def frozen(value):
    """``value`` with every dict, list and array inside it read-only (dataclass fields included, in place).

    Dicts become :class:`FrozenDict`, lists :class:`FrozenList`, numpy arrays
    read-only views, sympy mutable matrices immutable ones; frozen dataclasses
    get frozen fields. Used on every result a cache hands to more than one caller.
    """
    if isinstance(value, (FrozenDict, FrozenList)):
        return value
    if isinstance(value, dict):
        return FrozenDict({k: frozen(v) for k, v in value.items()})
    if isinstance(value, list):
        return FrozenList(frozen(v) for v in value)
    if isinstance(value, tuple):
        items = tuple(frozen(v) for v in value)
        if all(a is b for a, b in zip(items, value)):
            return value
        return type(value)(*items) if hasattr(type(value), "_fields") else type(value)(items)
    if isinstance(value, set):
        return frozenset(frozen(v) for v in value)
    if isinstance(value, np.ndarray):
        if not value.flags.writeable:
            return value
        view = value.view()
        view.setflags(write=False)
        return view
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for field in dataclasses.fields(value):
            current = getattr(value, field.name)
            new = frozen(current)
            if new is not current:
                object.__setattr__(value, field.name, new)
        return value
    matrix = _immutable_matrix(value)
    return value if matrix is None else matrix


def _immutable_matrix(value):
    sympy = __import__("sys").modules.get("sympy")      # only when sympy is in use already
    if sympy is not None and isinstance(value, sympy.MatrixBase) and not isinstance(value, sympy.ImmutableMatrix):
        return sympy.ImmutableMatrix(value)
    return None


def thawed(value):
    """A mutable deep copy of plain data (dicts, lists, tuples as lists where they were lists): the inverse of :func:`frozen`."""
    if isinstance(value, dict):
        return {k: thawed(v) for k, v in value.items()}
    if isinstance(value, FrozenList):
        return [thawed(v) for v in value]
    if isinstance(value, list):
        return [thawed(v) for v in value]
    return value
