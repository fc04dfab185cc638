"""The Sphinx documentation builds without a warning and documents every module of the layers."""

import os
import pkgutil
import re
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
LAYERS = ("model", "design", "analysis", "simulation", "studies", "export", "presentation")


def _modules(layer):
    package = ROOT / "ehss_design" / layer
    return sorted(info.name for info in pkgutil.walk_packages([str(package)], f"ehss_design.{layer}.")
                  if not any(part.startswith("_") for part in info.name.split(".")))


@pytest.mark.parametrize("layer", LAYERS)
def test_every_module_of_a_layer_is_on_its_api_page(layer):
    page = (DOCS / "api" / f"{layer}.rst").read_text(encoding="utf-8")
    documented = set(re.findall(r"^\.\. automodule:: (\S+)$", page, re.M))
    assert f"ehss_design.{layer}" in documented
    missing = [name for name in _modules(layer) if name not in documented]
    assert not missing, f"docs/api/{layer}.rst lacks {missing}"


def test_the_notebooks_and_the_design_file_reference_are_in_the_site():
    assert (DOCS / "notebooks").resolve() == (ROOT / "notebooks").resolve()
    listed = re.findall(r"^notebooks/(\S+)$", (DOCS / "notebooks.md").read_text(encoding="utf-8"), re.M)
    assert sorted(f"{name}.ipynb" for name in listed) == sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert "design-file" in (DOCS / "index.md").read_text(encoding="utf-8")


def test_the_design_file_reference_is_current_and_its_tables_are_whole():
    from ehss_design.presentation.reference import REFERENCE_PATH, design_file_reference

    text = (ROOT / REFERENCE_PATH).read_text(encoding="utf-8")
    assert text == design_file_reference(), "regenerate it: python -m ehss_design schema -o docs/design-file.md"
    cells = None
    for line in text.splitlines():
        if not line.startswith("|"):
            cells = None
            continue
        count = len(re.findall(r"(?<!\\)\|", line)) - 1   # an escaped \| stays inside its cell
        cells = cells or count
        assert count == cells, line


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           "-d", str(out / ".doctrees"), str(DOCS), str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    return done, out


def _inventory(out) -> dict:
    """``{"py:class": {name: page}, ...}`` from Sphinx's objects.inv (format 2: four header lines, then zlib)."""
    data = (out / "objects.inv").read_bytes()
    header = data.split(b"\n", 4)
    assert header[0] == b"# Sphinx inventory version 2"
    inventory = {}
    for line in zlib.decompress(header[4]).decode("utf-8").splitlines():
        name, kind, _priority, uri, _shown = re.match(r"(\S+)\s+(\S+)\s+(-?\d+)\s+(\S*)\s+(.*)", line).groups()
        if uri.endswith("$"):
            uri = uri[:-1] + name
        inventory.setdefault(kind, {})[name] = uri
    return inventory


@pytest.mark.slow
def test_the_docs_build_without_warnings(site):
    done, _ = site
    assert done.returncode == 0, done.stderr[-4000:]
    assert "WARNING" not in done.stderr and "ERROR" not in done.stderr, done.stderr[-4000:]


@pytest.mark.slow
@pytest.mark.parametrize("kind, name", [
    ("py:class", "ehss_design.design.designs.Design"),
    ("py:method", "ehss_design.design.designs.Design.gains"),
    ("py:function", "ehss_design.design.registry.register"),
    ("py:class", "ehss_design.design.registry.Controller"),
    ("py:function", "ehss_design.design.observers.cfo_gains"),
    ("py:function", "ehss_design.analysis.closed_loop.analyze_closed_loop"),
    ("py:function", "ehss_design.simulation.runs.simulate"),
    ("py:function", "ehss_design.export.export_controller"),
    ("py:function", "ehss_design.presentation.report.builder.build_report"),
    ("py:function", "ehss_design.presentation.plots.closed_loop.loop_bode_plot"),
])
def test_key_objects_have_api_pages(site, kind, name):
    _, out = site
    inventory = _inventory(out)
    assert name in inventory.get(kind, {}), f"{kind} {name} is not documented"
    page = inventory[kind][name].split("#")[0]
    html = (out / page).read_text(encoding="utf-8")
    assert f'id="{name}"' in html


@pytest.mark.slow
def test_the_pages_exist(site):
    _, out = site
    for page in ("index", "design-file", "api/index", "guide/workflow", "guide/own-actuator",
                 "guide/own-controller", "notebooks", "notebooks/03_closed_loop"):
        assert (out / f"{page}.html").is_file(), page
    # the design-file reference is the generated page, rendered: one section per table of the schema
    from ehss_design.design import schema

    html = (out / "design-file.html").read_text(encoding="utf-8")
    for table in schema():
        assert f"[{table.name}" in html, table.name


@pytest.mark.slow
def test_the_maths_is_served_from_the_site_not_a_cdn(site):
    """Every page with maths (the notebooks) loads MathJax from the site's own ``_static/mathjax``, and no
    page loads a script from another host: the maths renders offline."""
    _, out = site
    pages = list(out.rglob("*.html"))
    with_maths = [p for p in pages if 'class="math' in p.read_text(encoding="utf-8")]
    assert len(with_maths) >= 4, with_maths   # the four notebooks
    for page in pages:
        html = page.read_text(encoding="utf-8")
        sources = re.findall(r'<script[^>]*\bsrc="([^"]*)"', html)
        assert not [s for s in sources if "://" in s or s.startswith("//")], (page, sources)
        mathjax = [s for s in sources if "mathjax" in s.lower()]
        if page in with_maths:
            assert mathjax, f"{page} has maths but loads no MathJax"
        for src in mathjax:
            assert (page.parent / src.split("?")[0]).resolve().is_file(), (page, src)
    assert (out / "_static" / "mathjax" / "tex-chtml.js").is_file()
