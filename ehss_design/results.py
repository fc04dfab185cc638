"""Serialisation shared by every result object (JSON-safe dictionaries)."""

import dataclasses
import json
import math

import numpy as np

from ehss_design.numerics import clean_complex

__all__ = ["jsonable", "Result", "attached", "data_fields", "frozen", "thawed", "FrozenDict", "FrozenList",
           "NULL_REASONS", "json_document", "json_text", "from_json_document", "numeric_vector", "vector_fields"]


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


# ----------------------------------------------------------------------------- strict JSON documents

#: The key of a written JSON document that lists its nulls standing for non-finite numbers.
NULL_REASONS = "null_reasons"

#: The reason written for each non-finite number (``float(reason)`` gives the number back).
_REASONS = {"inf": "inf", "-inf": "-inf", "nan": "nan"}


def _pointer_token(key) -> str:
    return str(key).replace("~", "~0").replace("/", "~1")


def _nonfinite(value):
    """The reason for a value that stands for a non-finite number (a float, or :func:`jsonable`'s string), else None."""
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return _REASONS.get(value)
    return None


def json_document(data: dict) -> dict:
    """The strict-JSON document written for ``data``: non-finite numbers as ``null``, their reasons listed.

    Every JSON file the toolkit writes (``results.json``, a sweep's ``summary.json``
    and ``points.json``, a tuning record) and every ``--json`` output is such a
    document. JSON has no infinity or NaN: a value that is one (a float, or the
    string ``"inf"``, ``"-inf"`` or ``"nan"`` that :func:`jsonable` gives in memory)
    is written as ``null``, and the top-level object gets a key
    :data:`NULL_REASONS` (``"null_reasons"``) mapping the JSON Pointer (RFC 6901) of
    each such null to its reason: ``"inf"``, ``"-inf"`` or ``"nan"`` (``float(reason)``
    gives the number back). A null that is not listed is a null of its own (e.g.
    ``u_max: null``, no command limit). The key is left out when no number is
    non-finite. :func:`from_json_document` reads a document back.

    Parameters
    ----------
    data : dict
        A JSON-safe dictionary (:func:`jsonable` output); not changed.

    Returns
    -------
    dict
        A new dictionary that ``json.dumps(..., allow_nan=False)`` writes.

    Examples
    --------
    >>> json_document({"margins": {"gain_margin": "inf", "phase_margin": 43.5}, "noise": [float("nan"), 1.0]})
    {'margins': {'gain_margin': None, 'phase_margin': 43.5}, 'noise': [None, 1.0], \
'null_reasons': {'/margins/gain_margin': 'inf', '/noise/0': 'nan'}}
    """
    if not isinstance(data, dict):
        raise TypeError(f"a JSON document is an object, not {type(data).__name__}")
    reasons = dict(data.get(NULL_REASONS) or {})

    def walk(value, path):
        reason = _nonfinite(value)
        if reason is not None:
            reasons[path] = reason
            return None
        if isinstance(value, dict):
            return {k: walk(v, f"{path}/{_pointer_token(k)}") for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [walk(v, f"{path}/{i}") for i, v in enumerate(value)]
        return value

    out = {k: walk(v, f"/{_pointer_token(k)}") for k, v in data.items() if k != NULL_REASONS}
    if reasons:
        out[NULL_REASONS] = reasons
    return out


def json_text(data: dict, indent=None, **options) -> str:
    """``json.dumps`` of :func:`json_document` (strict JSON: no ``NaN`` or ``Infinity`` token), no final newline."""
    return json.dumps(json_document(data), indent=indent, allow_nan=False, **options)


def from_json_document(data):
    """The inverse of :func:`json_document`: each null listed under :data:`NULL_REASONS` back as
    :func:`jsonable`'s string (``"inf"``, ``"-inf"``, ``"nan"``), the key removed. Other data are returned as given."""
    if not isinstance(data, dict) or not isinstance(data.get(NULL_REASONS), dict):
        return data
    out = thawed({k: v for k, v in data.items() if k != NULL_REASONS})
    for pointer, reason in data[NULL_REASONS].items():
        if reason not in _REASONS or not isinstance(pointer, str) or not pointer.startswith("/"):
            continue
        *parents, last = [t.replace("~1", "/").replace("~0", "~") for t in pointer[1:].split("/")]
        node = out
        try:
            for token in parents:
                node = node[int(token)] if isinstance(node, list) else node[token]
            if isinstance(node, list) and node[int(last)] is None:
                node[int(last)] = reason
            elif isinstance(node, dict) and node.get(last, 0) is None:
                node[last] = reason
        except (KeyError, IndexError, ValueError, TypeError):
            continue
    return out


def attached(default=None):
    """A result field holding an object attached for further work (a python-control system, curves).

    It is not part of the result's numbers: left out of ``repr``, comparisons and :meth:`Result.to_dict`.
    """
    return dataclasses.field(default=default, repr=False, compare=False, metadata={"data": False})


def data_fields(result) -> list:
    """The fields of a result dataclass that are its data (every field but the :func:`attached` ones)."""
    return [f for f in dataclasses.fields(result) if f.metadata.get("data", True)]


def numeric_vector(values) -> np.ndarray:
    """``values`` as a read-only one-dimensional numpy array: float, or complex when any value is complex."""
    array = np.array(list(values) if not isinstance(values, np.ndarray) else values)
    if array.size == 0:
        array = np.zeros(0)
    elif array.dtype.kind not in "fc":
        array = array.astype(complex if array.dtype.kind == "O" and any(isinstance(v, complex) for v in array.flat)
                             else float)
    array = array.reshape(-1)
    array.setflags(write=False)
    return array


def vector_fields(result, *names) -> None:
    """Store each named field of a frozen result dataclass as a :func:`numeric_vector` (in ``__post_init__``)."""
    for name in names:
        value = getattr(result, name)
        if value is not None:
            object.__setattr__(result, name, numeric_vector(value))


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc" and b.dtype.kind in "fc"))
    return bool(a == b)


class Result:
    """Mixin for frozen result dataclasses: ``to_dict()`` gives a JSON-safe dict of the data fields.

    Results whose numeric vectors are numpy arrays (:func:`vector_fields`) are declared with
    ``eq=False`` and compare here: field by field, arrays by shape and values.
    """

    def to_dict(self) -> dict:
        """JSON-safe dictionary of the data fields (:func:`jsonable`; attached objects left out)."""
        return {f.name: jsonable(getattr(self, f.name)) for f in data_fields(self)}

    def __eq__(self, other):
        if other.__class__ is not self.__class__ or not dataclasses.is_dataclass(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self) if f.compare)

    __hash__ = None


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
