"""The on-disk cache of symbolic results: keyed on the code and the arguments, never stale, optional."""

import json

import pytest

from ehss_design.model import cache


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("EHSS_DESIGN_CACHE", str(tmp_path))
    monkeypatch.delenv("EHSS_DESIGN_NO_CACHE", raising=False)
    return tmp_path


def _stored(path):
    """The value of a cache entry, read as the cache reads it (JSON of tagged nodes, never pickle)."""
    return cache.decode(json.loads(path.read_bytes())["value"])


def _counting():
    calls = []

    def square(x):
        calls.append(x)
        return {"x": x, "square": x * x}

    square.__module__, square.__qualname__ = "tests.cache_probe", f"square_{id(calls)}"
    return cache.disk_cached(square), calls


def test_a_result_is_stored_and_loaded_by_a_fresh_wrapper(cache_dir):
    fn, calls = _counting()
    assert fn(3) == {"x": 3, "square": 9} and calls == [3]
    assert fn(3) == {"x": 3, "square": 9} and calls == [3]            # memory
    files = list((cache_dir / "results").glob("tests.cache_probe.*"))
    assert len(files) == 1 and _stored(files[0]) == {"x": 3, "square": 9}
    fn.cache_clear()
    assert fn(3)["square"] == 9 and calls == [3]                      # from disk, not recomputed
    assert fn(4)["square"] == 16 and calls == [3, 4]                  # another argument, another entry


def test_a_code_change_gives_a_new_key(cache_dir, monkeypatch):
    fn, calls = _counting()
    fn(5)
    fn.cache_clear()
    monkeypatch.setattr(cache, "package_digest", lambda: "another version of the source")
    assert fn(5)["square"] == 25 and calls == [5, 5]                  # recomputed, the old entry unused


def test_a_corrupt_entry_is_recomputed_and_rewritten(cache_dir):
    fn, calls = _counting()
    fn(6)
    (path,) = (cache_dir / "results").glob("tests.cache_probe.*")
    path.write_bytes(b"not an entry")
    fn.cache_clear()
    assert fn(6)["square"] == 36 and calls == [6, 6]
    assert _stored(path)["square"] == 36


def test_no_cache_switch(cache_dir, monkeypatch):
    monkeypatch.setenv("EHSS_DESIGN_NO_CACHE", "1")
    fn, calls = _counting()
    fn(7)
    assert not (cache_dir / "results").exists()


def test_the_digest_covers_every_source_file(tmp_path):
    import shutil
    from pathlib import Path

    package = tmp_path / "ehss_design"
    shutil.copytree(Path(cache.__file__).resolve().parents[1], package,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    assert cache.source_digest(package) == cache.package_digest()
    deep = package / "presentation" / "report" / "blocks.py"
    deep.write_bytes(deep.read_bytes() + b"\n# a comment\n")
    changed = cache.source_digest(package)
    (package / "design" / "new_module.py").write_text("X = 1\n")
    assert len({cache.package_digest(), changed, cache.source_digest(package)}) == 3


@pytest.mark.parametrize("item", ["eq5_F", "eq15_second_inequality", "eq22_solution", "eq44_alpha0"])
def test_cached_audit_checks_equal_fresh_ones(cache_dir, monkeypatch, item):
    from ehss_design.studies.audit import checks as audit

    cached = audit.compare(item).to_dict()
    audit._static_check.cache_clear()
    again = audit.compare(item).to_dict()            # from disk
    monkeypatch.setenv("EHSS_DESIGN_NO_CACHE", "1")
    audit._static_check.cache_clear()
    fresh = audit.compare(item).to_dict()            # computed
    assert cached == again == fresh
