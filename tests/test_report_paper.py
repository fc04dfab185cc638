"""The committed example ``examples/paper-report/`` is current: regenerating it gives the same numbers.

The full pipeline runs once (module fixture) for the paper's design; its
``results.json`` is compared with the committed one (numbers within a relative
tolerance, strings and structure exactly; timings and versions excluded).
"""

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ehss_design.presentation.report import is_report_directory
from ehss_design.results import from_json_document

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "examples" / "paper-report"  # not where `ehss-design report` writes (reports/paper)
#: Why these tolerances: the committed report must hold on any BLAS kernel. Between OpenBLAS's
#: Haswell and SkylakeX kernels (same machine, same code) 924 numbers of results.json differ in
#: their last digits. Of those larger than ATOL in absolute terms, the largest difference relative to
#: its list (see _differences) is 3.1e-8 (the shift of a CFO eigenvalue from its designed double
#: root, a difference of two nearly equal numbers); all others are below 3.1e-10. RTOL leaves a
#: factor of 30 above that, and is still far below any digit the report prints (4 to 7).
RTOL = 1e-6
#: Absolute floor for values that are zero up to rounding: simulated steady-state errors of exactly
#: cancelling disturbances (1e-26 to 1e-20 m, kernel-dependent), a pole error of 4e-16 against 2e-15.
ATOL = 1e-12
#: A simulation's relative deviation from its expected value is the difference of two nearly equal
#: numbers (4e-11 and 9e-11, 1.5e-9 and 2.1e-9 on two OpenBLAS kernels, for an "agrees" tolerance of 1e-6):
#: deviations both below this fraction of their tolerance give the same verdict and count as equal.
DEVIATION_FLOOR = 1e-2
VERSION_KEYS = {"python_control", "numpy", "scipy", "sympy", "numba", "matplotlib", "toolkit_version",
                "dynamics_hash"}  # versions of packages and of the engine source, recorded in settings

pytestmark = pytest.mark.slow


#: The committed report is generated with this hash seed (``PYTHONHASHSEED=0 ehss-design report``)
#: and regenerated here the same way: a few sympy strings in the comparisons' notes order
#: terms by hash when two symbols share a name, and the seed makes that order reproducible.
HASH_SEED = "0"


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "paper"
    command = [sys.executable, "-m", "ehss_design", "report", "--quiet", "-o", str(out)]   # the paper's design
    env = dict(os.environ, PYTHONHASHSEED=HASH_SEED, MPLBACKEND="Agg")
    proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def _number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _differences(a, b, path="$", scale=0.0):
    """Every place where ``a`` and ``b`` differ (numbers within RTOL/ATOL count as equal).

    Numbers in a list are compared relative to the largest number of that list
    (``scale``), so the imaginary part of a complex pair ``[re, im]`` or a
    coefficient that cancels to rounding noise is judged against its siblings.
    """
    if isinstance(a, bool) or isinstance(b, bool):
        return [] if a == b else [f"{path}: {a!r} != {b!r}"]
    if _number(a) and _number(b):
        if math.isclose(a, b, rel_tol=RTOL, abs_tol=max(ATOL, RTOL * scale)):
            return []
        return [f"{path}: {a!r} != {b!r}"]
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}: keys {sorted(set(a) ^ set(b))} only on one side"] if set(a) != set(b) else []
        for key in sorted(set(a) & set(b)):
            if key in VERSION_KEYS and isinstance(a[key], str) and isinstance(b[key], str):
                continue  # a package version recorded in settings, not a result
            if key == "deviation" and _number(a.get("tolerance")) and _number(b.get("tolerance")) and \
                    _number(a[key]) and _number(b[key]) and \
                    max(abs(a[key]), abs(b[key])) < DEVIATION_FLOOR * min(a["tolerance"], b["tolerance"]):
                continue  # a simulation's round-off against its expected value, far below the verdict's tolerance
            out += _differences(a[key], b[key], f"{path}.{key}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        scale = max([abs(x) for x in a if _number(x) and math.isfinite(x)], default=0.0)
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]", scale)]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def _comparable(results):
    return {k: v for k, v in results.items() if k != "meta"}


def test_differences_helper_can_fail():
    assert _differences({"x": [1.0, "a"]}, {"x": [1.0 + 1e-9, "a"]}) == []
    assert _differences({"x": [1.0]}, {"x": [1.001]})
    assert _differences({"x": "a"}, {"x": "b"})
    assert _differences({"x": 1}, {"y": 1})
    assert _differences({"python_control": "0.10.2"}, {"python_control": "0.10.3"}) == []
    assert _differences({"deviation": 4e-11, "tolerance": 1e-6}, {"deviation": 9e-11, "tolerance": 1e-6}) == []
    assert _differences({"deviation": 4e-7, "tolerance": 1e-6}, {"deviation": 9e-7, "tolerance": 1e-6})
    assert _differences({"python_control": {"gm": 1.0}}, {"python_control": {"gm": 2.0}})
    assert _differences([-1800.0, 5.8e-5], [-1800.0, -3.1e-5]) == []  # pair: noise of a repeated root
    assert _differences([-1800.0, 1.0], [-1800.0, 2.0])
    assert _differences({"mae": 1e-7}, {"mae": 1.1e-7})  # small numbers are still compared


def _not_strict_json(token):
    raise AssertionError(f"{token} in results.json: not strict JSON")


def test_committed_report_is_current(fresh):
    assert is_report_directory(COMMITTED), f"{COMMITTED} is not a generated report"
    committed = json.loads((COMMITTED / "results.json").read_text(), parse_constant=_not_strict_json)
    regenerated = json.loads((fresh / "results.json").read_text(), parse_constant=_not_strict_json)
    diffs = _differences(_comparable(regenerated), _comparable(committed))
    assert not diffs, ("examples/paper-report/ is stale; regenerate with "
                       "`PYTHONHASHSEED=0 ehss-design report -o examples/paper-report`:\n"
                       + "\n".join(diffs[:30]))
    committed_files = set(json.loads((COMMITTED / "manifest.json").read_text())["files"])
    fresh_files = set(json.loads((fresh / "manifest.json").read_text())["files"])
    assert committed_files == fresh_files


def test_full_report_figures_are_svg_and_png_only_when_large(fresh):
    """Every linked figure exists; each is an SVG, with a PNG beside it only when the SVG is too large to embed."""
    from ehss_design.presentation.report.figures import EMBED_SVG_LIMIT

    md = (fresh / "report.md").read_text()
    links = re.findall(r"\]\((figures/[^)]+)\)", md)
    assert len(links) >= 10, "the report has too few figures"
    for link in links:
        assert (fresh / link).stat().st_size > 0, link
    svgs = {p.stem: p.stat().st_size for p in (fresh / "figures").glob("*.svg")}
    pngs = {p.stem for p in (fresh / "figures").glob("*.png")}
    assert {Path(link).stem for link in links} <= set(svgs)
    assert pngs == {name for name, size in svgs.items() if size > EMBED_SVG_LIMIT}


def test_full_report_sections_and_checks(fresh):
    results = from_json_document(json.loads((fresh / "results.json").read_text()))
    sections = results["sections"]
    for key in ("summary", "inputs", "plant", "observers", "gains", "tracking", "closed_loop", "sampled",
                "simulation", "validity", "implementation", "settings"):
        assert key in sections, key
        assert sections[key].get("available", True), f"section {key} is missing its API: {sections[key]}"
    checks = sections["summary"]["checks"]
    assert checks and all(c["passed"] in (True, False, None) for c in checks)
    from markupsafe import escape          # what the HTML template escapes with

    page = (fresh / "report.html").read_text()
    for check in checks:
        assert str(escape(check["name"])) in page, check["name"]
    assert "meta" in results and "versions" in results["meta"]
    assert set(results["audit"]) == {"audit_summary", "audit_items", "audit_coverage", "audit_table2"}
    assert (fresh / "audit.html").exists() and (fresh / "audit.md").exists()


def test_simulation_settings_name_every_simulated_controller(fresh):
    """"Settings: simulation" lists the controllers that ran, not the first run's controller as if it were all."""
    md = (fresh / "report.md").read_text()
    table = md.split("**Settings: simulation**", 1)[1].split("**Settings:", 1)[0]
    rows = dict(re.findall(r"^\| ([^|]+?) \| ([^|]+?) \|$", table, re.M))
    assert "controller" not in rows
    assert set(rows["controllers"].split(", ")) == {"pid", "eso", "cfo", "ladrc"}, rows.get("controllers")


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?"
_CELL = re.compile(rf"^(?P<re>{_NUMBER})(?: [-+] (?P<im>{_NUMBER})j)?$")


def _numbers(value, out):
    """Every number in a results.json tree (``"inf"`` strings, the non-finite nulls read back, included)."""
    if isinstance(value, bool):
        return
    if isinstance(value, (int, float)):
        out.append(float(value))
    elif isinstance(value, dict):
        for v in value.values():
            _numbers(v, out)
    elif isinstance(value, list):
        for v in value:
            _numbers(v, out)
    elif value in ("inf", "-inf"):
        out.append(math.inf)
    elif isinstance(value, str) and re.fullmatch(_NUMBER, value.strip()):
        out.append(float(value))  # a printed number, kept as the paper prints it


def _tolerance(text: str) -> float:
    """Half a unit in the last significant digit shown (the rounding error), plus a hair."""
    value = abs(float(text))
    if value == 0 or math.isinf(value):
        return 0.0
    mantissa = re.split("e", text.lstrip("+-"), flags=re.I)[0]
    digits = len(mantissa.replace(".", "").lstrip("0")) or 1
    return 0.5 * 10.0 ** (math.floor(math.log10(value)) - digits + 1) * (1 + 1e-9)


def _unbacked(cells, pool) -> list:
    """Table cells holding a number (or complex number) that no value of ``pool`` rounds to."""
    import bisect

    magnitudes = sorted({abs(p) for p in pool})
    out = []
    for cell in cells:
        match = _CELL.match(cell)
        if not match:
            continue
        for text in filter(None, (match["re"], match["im"])):
            value, tol = abs(float(text)), _tolerance(text)
            i = bisect.bisect_left(magnitudes, value - tol)
            if not (i < len(magnitudes) and magnitudes[i] <= value + tol):
                out.append(cell)
    return out


def test_unbacked_helper_can_fail():
    pool = [4500.0, -1800.0000423, 5.8e-05, 0.0145845]
    assert _unbacked(["4500", "-1800 - 5.8e-05j", "0.01458"], pool) == []
    assert _unbacked(["4501", "-1800 - 7e-05j"], pool) == ["4501", "-1800 - 7e-05j"]
    assert _unbacked(["PID", "0 / 0", "-"], pool) == []


def test_every_number_in_the_tables_is_in_results_json(fresh):
    """The report shows no number that results.json does not hold (to the digits shown)."""
    results = from_json_document(json.loads((fresh / "results.json").read_text()))
    pool = []
    _numbers({k: v for k, v in results.items() if k != "meta"}, pool)
    md = (fresh / "report.md").read_text()
    cells = [c.strip() for line in md.splitlines() if line.startswith("|") and "---" not in line
             for c in line.strip().strip("|").split(" | ")]
    numeric = [c for c in cells if _CELL.match(c)]
    assert len(numeric) > 200
    missing = _unbacked(numeric, pool)
    assert not missing, f"numbers shown but not in results.json: {missing[:20]}"
