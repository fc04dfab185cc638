"""An on-disk cache for the slow symbolic derivations, keyed on the code and the inputs.

A derivation (a sympy solve, simplify or Routh array) depends only on the
toolkit's source code, sympy's version and its arguments. :func:`disk_cached`
stores its result (pickled) under a key made of all three, so a second process
loads it in milliseconds, and a changed line anywhere in the package -- or
another sympy -- gives a new key: a stale entry can never be returned.

The cache lives in ``$EHSS_DESIGN_CACHE/results`` (default
``~/.cache/ehss-design/results``); ``EHSS_DESIGN_NO_CACHE=1`` disables it.
Unreadable or corrupt entries are recomputed and rewritten.
"""

import functools
import hashlib
import os
import pickle
import sys
from pathlib import Path

__all__ = ["disk_cached", "cache_root", "package_digest", "source_digest"]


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


def disk_cached(fn):
    """Cache ``fn``'s result on disk (and in memory) by the package digest and ``repr`` of its arguments.

    For pure functions of hashable, ``repr``-stable arguments whose results
    pickle; anything that fails to pickle is simply not stored.
    """
    memory = {}

    @functools.wraps(fn)
    def wrapper(*args):
        if args in memory:
            return memory[args]
        if os.environ.get("EHSS_DESIGN_NO_CACHE"):
            value = memory[args] = fn(*args)
            return value
        key = hashlib.sha256(repr((fn.__module__, fn.__qualname__, args, package_digest())).encode()).hexdigest()[:32]
        path = cache_root() / "results" / f"{fn.__module__}.{fn.__qualname__}-{key}.pickle"
        try:
            value = pickle.loads(path.read_bytes())
        except Exception:  # noqa: BLE001 - missing, unreadable or corrupt: recompute
            value = fn(*args)
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                tmp.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
                os.replace(tmp, path)
            except Exception:  # noqa: BLE001 - not picklable or not writable: memory only
                pass
        memory[args] = value
        return value

    wrapper.cache_clear = memory.clear
    return wrapper
