import os

os.environ.setdefault("MPLBACKEND", "Agg")
# Every matrix of the suite is small: BLAS threads only cost time (see ehss_design.threads); set before
# numpy is imported, and inherited by the subprocesses the tests start.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

_ROOT = Path(__file__).resolve().parents[1]


def _visible_entries():
    return {p.name for p in _ROOT.iterdir() if not p.name.startswith(".") and not p.name.endswith(".egg-info")}


@pytest.fixture(autouse=True)
def no_figure_left_open():
    """Close the pyplot figures a test made (a plot function called without ``ax=`` opens one, as it should)."""
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


@pytest.fixture(scope="session", autouse=True)
def repository_root_stays_clean():
    """No test leaves files in the repository's top level (a relative output path of a test, say)."""
    before = _visible_entries()
    yield
    added = _visible_entries() - before
    assert not added, f"tests wrote into {_ROOT}: {sorted(added)}"
