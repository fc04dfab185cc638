"""An on-disk cache for the slow symbolic derivations, keyed on the code and the inputs.

A derivation (a sympy solve, simplify or Routh array) depends only on the
toolkit's source code, sympy's version and its arguments. :func:`disk_cached`
stores its result under a key made of all three, so a second process loads it
in milliseconds, and a changed line anywhere in the package -- or another sympy
-- gives a new key: a stale entry can never be returned.

The cache directory can be written by others (a shared home, a copied cache), so
an entry is data that cannot run code: JSON of a tagged tree (:func:`encode`),
rebuilt by :func:`decode` from numbers, strings, containers, sympy atoms and
sympy classes applied to already rebuilt sympy arguments (never a string that
sympy would parse), and the toolkit's own dataclasses -- never pickle. Each
entry records its function, key, arguments and package digest, and is used only
when all four match the call; anything else (a missing, unreadable, corrupt,
crafted or misplaced entry) is recomputed and rewritten.

The cache lives in ``$EHSS_DESIGN_CACHE/results`` (default
``~/.cache/ehss-design/results``); ``EHSS_DESIGN_NO_CACHE=1`` disables it.
"""

import dataclasses
import enum
import functools
import hashlib
import json
import math
import os
import sys
from pathlib import Path

from ehss_design.results import FrozenDict, FrozenList, frozen

__all__ = ["disk_cached", "cache_root", "package_digest", "source_digest", "encode", "decode", "Unstorable",
           "ENTRY_FORMAT"]

#: Version of the entry format (part of every entry; another version is recomputed).
ENTRY_FORMAT = 2
#: Entries larger than this are not read [bytes] (the largest derivation is well below 1 MB).
MAX_ENTRY_BYTES = 64 * 2 ** 20


def cache_root() -> Path:
    """The toolkit's cache directory (kernels and results live below it)."""
    root = os.environ.get("EHSS_DESIGN_CACHE")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "ehss-design")
    return Path(root)


@functools.cache
def package_digest() -> str:
    """A hash of every Python source file of the package (and of sympy's and Python's versions)."""
    return source_digest(Path(__file__).resolve().parent.parent)


def source_digest(package: Path) -> str:
    """A hash of every ``*.py`` file below ``package`` (path and content), sympy's version and Python's."""
    import sympy

    digest = hashlib.sha256(f"{sympy.__version__}|{sys.version}".encode())
    for path in sorted(Path(package).rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:24]


class Unstorable(ValueError):
    """A value (or an entry) that the cache's format does not represent; it is kept in memory only."""


def _lookup(module: str, qualname: str, prefix: str):
    """The object ``module:qualname`` of an imported module under ``prefix`` (``sympy`` or ``ehss_design``).

    Only modules already imported are looked in (an entry never imports one, so it cannot run a
    module's top level, e.g. ``ehss_design.__main__``); anything else is Unstorable.
    """
    if not (module == prefix or module.startswith(prefix + ".")) or module not in sys.modules:
        raise Unstorable(f"{module} is not an imported module of {prefix}")
    target = sys.modules[module]
    for part in qualname.split("."):
        if part.startswith("__"):
            raise Unstorable(f"{qualname} is not a public name")
        try:
            target = getattr(target, part)
        except AttributeError:
            raise Unstorable(f"{module}:{qualname} cannot be found by its name") from None
    return target


def _path(kind) -> str:
    return f"{kind.__module__}:{kind.__qualname__}"


def _class(path: str, prefix: str, base=None):
    module, _, qualname = path.partition(":")
    kind = _lookup(module, qualname, prefix)
    if not isinstance(kind, type) or (base is not None and not issubclass(kind, base)):
        raise Unstorable(f"{path} is not a class of {prefix}")
    return kind


def _number(value):
    if isinstance(value, float) and not math.isfinite(value):
        return {"float": repr(value)}
    return value


def encode(value):
    """``value`` as JSON-ready data of tagged nodes (every JSON object has one key, the tag); Unstorable otherwise."""
    import numpy as np
    import sympy as sp

    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)) and type(value) in (int, float):
        return _number(value)
    if isinstance(value, np.generic) and value.dtype.kind in "biuf":
        return {"numpy_scalar": [value.dtype.str, _number(value.item())]}
    if isinstance(value, complex):
        return {"complex": [_number(value.real), _number(value.imag)]}
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biufc":
            raise Unstorable(f"an array of {value.dtype}")
        flat = [encode(v) for v in value.ravel().tolist()]
        return {"ndarray": [value.dtype.str, list(value.shape), flat]}
    if isinstance(value, sp.MatrixBase):
        return {"matrix": [_path(type(value)), value.rows, value.cols, [encode(v) for v in value]]}
    if isinstance(value, sp.Basic):
        return _encode_sympy(value, sp)
    if isinstance(value, enum.Enum) and type(value).__module__.startswith("ehss_design"):
        return {"enum": [_path(type(value)), value.name]}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        kind = type(value)
        if _class(_path(kind), "ehss_design") is not kind:
            raise Unstorable(f"{_path(kind)} cannot be found by its name")
        return {"dataclass": [_path(kind), [[f.name, encode(getattr(value, f.name))]
                                            for f in dataclasses.fields(value)]]}
    if isinstance(value, tuple) and hasattr(type(value), "_fields"):
        kind = type(value)
        if _class(_path(kind), "ehss_design") is not kind:
            raise Unstorable(f"{_path(kind)} cannot be found by its name")
        return {"namedtuple": [_path(kind), [encode(v) for v in value]]}
    if isinstance(value, FrozenList):              # a read-only result (ehss_design.results.frozen)
        return {"list": [encode(v) for v in value]}
    if isinstance(value, FrozenDict):
        return {"dict": [[encode(k), encode(v)] for k, v in value.items()]}
    if type(value) in (tuple, list, set, frozenset):
        items = [encode(v) for v in value]
        return {type(value).__name__: sorted(items, key=json.dumps) if isinstance(value, (set, frozenset)) else items}
    if type(value) is dict:
        return {"dict": [[encode(k), encode(v)] for k, v in value.items()]}
    raise Unstorable(f"a {type(value).__module__}.{type(value).__qualname__}")


def _encode_sympy(value, sp):
    kind = type(value)
    if isinstance(value, sp.Dummy):
        return {"dummy": [value.name, value.dummy_index, sorted(value.assumptions0.items())]}
    if kind is sp.Symbol:
        return {"symbol": [value.name, sorted(value.assumptions0.items())]}
    if kind is sp.Integer:
        return {"integer": int(value)}
    if kind is sp.Rational:
        return {"rational": [int(value.p), int(value.q)]}
    if kind is sp.Float:
        return {"float_mpf": [list(value._mpf_), value._prec]}
    if isinstance(value, sp.core.function.AppliedUndef):
        return {"function": [kind.__name__, [encode(a) for a in value.args]]}
    if isinstance(kind, sp.core.singleton.Singleton):       # S.Half, S.One, S.Infinity, S.ImaginaryUnit, pi, ...
        return {"sympy": [_path(kind), []]}
    if (not kind.__module__.startswith("sympy.") or value.is_Atom
            or isinstance(value, sp.core.function.UndefinedFunction)):
        raise Unstorable(f"the sympy object {_path(kind)}")   # an atom the cases above do not rebuild exactly
    return {"sympy": [_path(kind), [encode(a) for a in value.args]]}


def _float(value):
    if isinstance(value, dict) and set(value) == {"float"} and value["float"] in ("nan", "inf", "-inf"):
        return float(value["float"])
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise Unstorable(f"not a number: {value!r:.40}")
    return value


def decode(data):
    """The value :func:`encode` gave ``data`` for; anything else in ``data`` is Unstorable (nothing else runs)."""
    if data is None or isinstance(data, (bool, str)):
        return data
    if isinstance(data, (int, float)):
        return data
    if not isinstance(data, dict) or len(data) != 1:
        raise Unstorable(f"not a tagged node: {data!r:.60}")
    (tag, body), = data.items()
    decoder = _DECODERS.get(tag)
    if decoder is None:
        raise Unstorable(f"unknown tag {tag!r:.40}")
    try:
        return decoder(body)
    except Unstorable:
        raise
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, ImportError, RecursionError) as exc:
        raise Unstorable(f"a bad {tag} node ({type(exc).__name__})") from None


def _sequence(body):
    if not isinstance(body, list):
        raise Unstorable("not a list")
    return [decode(v) for v in body]


def _ndarray(body):
    import numpy as np

    dtype, shape, flat = body
    dtype = np.dtype(dtype)
    if dtype.kind not in "biufc" or not all(isinstance(n, int) and n >= 0 for n in shape):
        raise Unstorable("a bad array")
    return np.array(_sequence(flat), dtype=dtype).reshape(shape)


def _numpy_scalar(body):
    import numpy as np

    dtype, value = body
    dtype = np.dtype(dtype)
    if dtype.kind not in "biuf":
        raise Unstorable("a bad numpy scalar")
    return dtype.type(_float(value))


def _assumptions(items) -> dict:
    out = {}
    for name, flag in items:
        if not isinstance(name, str) or not isinstance(flag, bool):
            raise Unstorable("bad assumptions")
        out[name] = flag
    return out


def _symbol(body):
    import sympy as sp

    name, assumptions = body
    if not isinstance(name, str):
        raise Unstorable("a bad symbol")
    return sp.Symbol(name, **_assumptions(assumptions))


def _dummy(body):
    import sympy as sp

    name, index, assumptions = body
    if not isinstance(name, str) or not isinstance(index, int):
        raise Unstorable("a bad dummy")
    return sp.Dummy(name, dummy_index=index, **_assumptions(assumptions))


def _integer(body):
    import sympy as sp

    if isinstance(body, bool) or not isinstance(body, int):
        raise Unstorable("a bad integer")
    return sp.Integer(body)


def _rational(body):
    import sympy as sp

    p, q = body
    if not all(isinstance(n, int) and not isinstance(n, bool) for n in (p, q)) or q == 0:
        raise Unstorable("a bad rational")
    return sp.Rational(p, q)


def _float_mpf(body):
    import sympy as sp

    mpf, precision = body
    if len(mpf) != 4 or not all(isinstance(n, int) and not isinstance(n, bool) for n in (*mpf, precision)):
        raise Unstorable("a bad float")
    return sp.Float._new(tuple(mpf), precision)


def _function(body):
    import sympy as sp

    name, args = body
    if not isinstance(name, str):
        raise Unstorable("a bad function")
    return sp.Function(name)(*_sympy_args(args, sp))


def _sympy_args(args, sp):
    values = _sequence(args)
    if not all(isinstance(v, sp.Basic) for v in values):        # sympy never sees a string to parse
        raise Unstorable("a sympy node with arguments that are not sympy objects")
    return values


def _sympy(body):
    import sympy as sp

    path, args = body
    return _class(path, "sympy", sp.Basic)(*_sympy_args(args, sp))


def _matrix(body):
    import sympy as sp

    path, rows, cols, entries = body
    values = _sympy_args(entries, sp)
    if not (isinstance(rows, int) and isinstance(cols, int)) or rows * cols != len(values):
        raise Unstorable("a bad matrix")
    return _class(path, "sympy", sp.MatrixBase)(rows, cols, values)


def _dataclass(body):
    path, fields = body
    kind = _class(path, "ehss_design")
    if not dataclasses.is_dataclass(kind):
        raise Unstorable(f"{path} is not a dataclass")
    names = [f.name for f in dataclasses.fields(kind)]
    if [name for name, _ in fields] != names:
        raise Unstorable(f"the fields of {path} differ")
    value = object.__new__(kind)
    for name, item in fields:
        object.__setattr__(value, name, decode(item))
    return value


def _namedtuple(body):
    path, items = body
    kind = _class(path, "ehss_design", tuple)
    if not hasattr(kind, "_fields"):
        raise Unstorable(f"{path} is not a namedtuple")
    return kind(*_sequence(items))


def _enum(body):
    path, name = body
    return _class(path, "ehss_design", enum.Enum)[name]


def _dict(body):
    out = {}
    for key, value in body:
        out[decode(key)] = decode(value)
    return out


_DECODERS = {
    "float": lambda body: _float({"float": body}),
    "complex": lambda body: complex(_float(body[0]), _float(body[1])),
    "numpy_scalar": _numpy_scalar,
    "ndarray": _ndarray,
    "list": _sequence,
    "tuple": lambda body: tuple(_sequence(body)),
    "set": lambda body: set(_sequence(body)),
    "frozenset": lambda body: frozenset(_sequence(body)),
    "dict": _dict,
    "symbol": _symbol,
    "dummy": _dummy,
    "integer": _integer,
    "rational": _rational,
    "float_mpf": _float_mpf,
    "function": _function,
    "sympy": _sympy,
    "matrix": _matrix,
    "dataclass": _dataclass,
    "namedtuple": _namedtuple,
    "enum": _enum,
}


def _entry(fn, args, key: str, value) -> bytes:
    """The bytes of a cache entry, or Unstorable when ``value`` does not come back as itself."""
    encoded = encode(value)
    if encode(decode(encoded)) != encoded:          # rebuilt differently (sympy re-evaluated a node): not stored
        raise Unstorable("does not rebuild to itself")
    entry = {"format": ENTRY_FORMAT, "function": f"{fn.__module__}.{fn.__qualname__}", "key": key,
             "arguments": repr(args), "digest": package_digest(), "value": encoded}
    return json.dumps(entry, allow_nan=False, separators=(",", ":")).encode("utf-8")


def _read_entry(path: Path, fn, args, key: str):
    """The value stored at ``path`` for this call; Unstorable (or OSError) when it is missing or not this call's."""
    with open(path, "rb") as handle:
        raw = handle.read(MAX_ENTRY_BYTES + 1)
    if len(raw) > MAX_ENTRY_BYTES:
        raise Unstorable("too large")
    try:
        entry = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise Unstorable("not JSON") from None
    expected = {"format": ENTRY_FORMAT, "function": f"{fn.__module__}.{fn.__qualname__}", "key": key,
                "arguments": repr(args), "digest": package_digest()}
    if not isinstance(entry, dict) or any(entry.get(name) != want for name, want in expected.items()):
        raise Unstorable("an entry of another call")
    return decode(entry.get("value"))


def disk_cached(fn):
    """Cache ``fn``'s result on disk (and in memory) by the package digest and ``repr`` of its arguments.

    For pure functions of hashable, ``repr``-stable arguments. A result that
    :func:`encode` cannot represent, or a cache that cannot be written (read-only,
    full), is kept in memory only; an entry that is not exactly this call's is
    recomputed (see the module's docstring).
    """
    memory = {}

    @functools.wraps(fn)
    def wrapper(*args):
        if args in memory:
            return memory[args]
        if os.environ.get("EHSS_DESIGN_NO_CACHE"):
            value = memory[args] = frozen(fn(*args))
            return value
        key = hashlib.sha256(repr((fn.__module__, fn.__qualname__, args, package_digest())).encode()).hexdigest()[:32]
        path = cache_root() / "results" / f"{fn.__module__}.{fn.__qualname__}-{key}.json"
        try:
            value = _read_entry(path, fn, args, key)
        except (Unstorable, OSError, RecursionError):   # missing, unreadable, corrupt, crafted or misplaced
            value = fn(*args)
            try:
                data = _entry(fn, args, key, value)
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                try:
                    tmp.write_bytes(data)
                    os.replace(tmp, path)
                finally:
                    tmp.unlink(missing_ok=True)
            except (Unstorable, OSError, RecursionError):    # not representable, or not writable: memory only
                pass
        value = memory[args] = frozen(value)      # every caller shares it: read-only
        return value

    wrapper.cache_clear = memory.clear
    return wrapper
