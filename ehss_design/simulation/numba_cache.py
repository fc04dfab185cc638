"""numba's on-disk cache of the toolkit's kernels, made safe against corrupt files and full disks.

numba stores a compiled function as an index (``.nbi``) and data files
(``.nbc``). A flipped or truncated file made every later run fail ("LLVM
bitcode parsing error") until the user found and deleted it, and a cache on a
full disk made the compilation itself fail. :func:`install` wraps numba's
``Cache.load_overload`` and ``Cache.save_overload`` for the toolkit's own
functions (those whose module is ``ehss_design`` or a kernel it generated):

* an entry that cannot be loaded is dropped (its index and data files) and the
  function is compiled again (numba then saves a good entry);
* an entry that cannot be saved (``OSError``: a full or failing disk) leaves the
  compiled function in memory, and the cache of that function is not used again
  in this process.

Other numba functions of the same process are not affected.
"""

import os

__all__ = ["install", "drop_entry"]

_INSTALLED = False
#: Module-name prefixes of the functions whose cache is guarded.
OWNED = ("ehss_design",)


def _owned(cache) -> bool:
    module = getattr(getattr(cache, "_py_func", None), "__module__", "") or ""
    return module.startswith(OWNED)


def drop_entry(cache) -> list:
    """Remove the index of ``cache`` (a numba ``Cache``) and its data files; returns the removed paths."""
    cache_file = getattr(cache, "_cache_file", None)
    directory = getattr(cache_file, "_cache_path", None)
    index_name = getattr(cache_file, "_index_name", None)
    if not directory or not index_name:
        return []
    stem = index_name[:-len(".nbi")]
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:   # plain string tests on the names numba made for this function
        if name == index_name or (name.startswith(stem + ".") and name.endswith(".nbc")
                                  and name[len(stem) + 1:-len(".nbc")].isdigit()):
            try:
                os.unlink(os.path.join(directory, name))
                removed.append(os.path.join(directory, name))
            except OSError:
                pass
    return removed


def install() -> None:
    """Guard numba's cache loading and saving for the toolkit's functions (idempotent)."""
    global _INSTALLED
    if _INSTALLED:
        return
    from numba.core import caching

    load, save = caching.Cache.load_overload, caching.Cache.save_overload

    def load_overload(self, sig, target_context):
        if not _owned(self):
            return load(self, sig, target_context)
        try:
            return load(self, sig, target_context)
        except Exception:  # noqa: BLE001 - corrupt, truncated or foreign: drop it and compile again
            drop_entry(self)
            return None

    def save_overload(self, sig, data):
        if not _owned(self):
            return save(self, sig, data)
        try:
            return save(self, sig, data)
        except OSError:            # a full or failing disk: the compiled code stays in memory
            self.disable()
            return None

    load_overload.__wrapped__, save_overload.__wrapped__ = load, save
    caching.Cache.load_overload, caching.Cache.save_overload = load_overload, save_overload
    _INSTALLED = True
