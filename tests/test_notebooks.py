"""The notebooks are committed executed, with their figures, and still run top to bottom with the current API."""

import os
import re
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
EXPECTED = [
    "01_symbolic_derivation.ipynb",
    "02_error_tracking.ipynb",
    "03_closed_loop.ipynb",
    "04_cases_and_table2.ipynb",
]
PRESENT = sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))
MAX_BYTES = 2_000_000
# a notebook picks no backend: figures come from the kernel's inline backend, in Jupyter as here
FORCED_BACKEND = re.compile(r"matplotlib\.use\(|%matplotlib|switch_backend|MPLBACKEND")
# the kernel's backend in the execution test: Jupyter's default, which shows figures as PNG outputs
# (Agg would draw none, so the figures could not be compared with the committed ones)
INLINE = "module://matplotlib_inline.backend_inline"


def _read(name):
    return nbformat.read(NOTEBOOKS / name, as_version=4)


def _code(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def _figures(nb) -> int:
    return sum("image/png" in o.get("data", {}) for c in _code(nb) for o in c.outputs)


def _errors(nb) -> list:
    return [o for c in _code(nb) for o in c.outputs if o.output_type == "error"]


def test_the_four_notebooks_exist():
    assert PRESENT == EXPECTED


@pytest.mark.parametrize("name", PRESENT)
def test_committed_executed_in_order_without_errors(name):
    nb = _read(name)
    nbformat.validate(nb)
    counts = [c.execution_count for c in _code(nb)]
    assert counts == list(range(1, len(counts) + 1)), f"{name}: not executed top to bottom in one run: {counts}"
    assert not _errors(nb), f"{name}: error outputs committed"
    assert sum(len(c.outputs) for c in _code(nb)) >= len(counts) // 2, f"{name}: outputs missing"
    assert (NOTEBOOKS / name).stat().st_size < MAX_BYTES


@pytest.mark.parametrize("name", PRESENT)
def test_no_forced_backend(name):
    for cell in _code(_read(name)):
        assert not FORCED_BACKEND.search(cell.source), f"{name}: {cell.source[:80]}"


@pytest.mark.parametrize("name", [n for n in EXPECTED if not n.startswith("01")])
def test_figures_are_committed_as_png(name):
    assert _figures(_read(name)) >= 3


def test_the_closed_loop_notebook_shows_bode_and_nyquist_with_margins():
    nb = _read("03_closed_loop.ipynb")
    for call in ("loop_bode_plot(", "loop_nyquist_plot("):
        cells = [c for c in _code(nb) if call in c.source]
        assert cells, f"no {call}...) call"
        assert any("image/png" in o.get("data", {}) for c in cells for o in c.outputs), f"{call}...) drew nothing"


@pytest.mark.slow
@pytest.mark.parametrize("name", PRESENT)
def test_notebook_executes(name, tmp_path):
    nbclient = pytest.importorskip("nbclient")
    committed = _read(name)
    nb = _read(name)
    # a scratch working directory, so nothing the notebook writes lands in the repository; the
    # kernel imports this checkout and gets the inline backend in its own environment only
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND=INLINE)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute(env=env)  # raises CellExecutionError on the first failing cell
    assert not _errors(nb)
    assert _figures(nb) == _figures(committed)
