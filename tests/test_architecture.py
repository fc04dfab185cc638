"""The architecture: the layer and acyclicity contracts (import-linter) and a light command line."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: Heavy libraries the command line must not load for --help or --version.
HEAVY = ("control", "scipy", "sympy", "numba", "matplotlib")


def _env():
    """This checkout first on the path (not whichever copy is installed)."""
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


@pytest.mark.slow
def test_import_contracts_are_kept():
    """``lint-imports`` from the repository root: the layers contract and the acyclic-siblings contract KEPT."""
    exe = shutil.which("lint-imports")
    assert exe, "import-linter is not installed (pip install -e '.[test]')"
    done = subprocess.run([exe, "--no-cache"], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=600)
    output = done.stdout + done.stderr
    kept = re.findall(r"^(.*?)\s+KEPT\s*$", output, flags=re.MULTILINE)
    broken = re.findall(r"^(.*?)\s+BROKEN\s*$", output, flags=re.MULTILINE)
    assert not broken and done.returncode == 0, output
    assert len(kept) == 2, output
    assert re.search(r"Contracts: 2 kept, 0 broken", output), output


_MODULES_AFTER_PARSER = """
import json, sys
from ehss_design.cli import build_parser
build_parser()
print(json.dumps(sorted({name.split(".")[0] for name in sys.modules})))
"""


def test_building_the_parser_imports_no_heavy_library():
    done = subprocess.run([sys.executable, "-c", _MODULES_AFTER_PARSER], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout))
    assert "ehss_design" in loaded and "argparse" in loaded
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["simulate", "--help"], ["gains", "--help"]])
def test_help_and_version_import_no_heavy_library(argv):
    """``python -X importtime -m ehss_design ARGS`` in a fresh process: every imported module is listed on
    stderr; none of python-control, scipy, sympy, numba or matplotlib may be among them."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "ehss_design", *argv], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    imported = {line.rsplit("|", 1)[-1].strip().split(".")[0]
                for line in done.stderr.splitlines() if line.startswith("import time:") and "|" in line}
    assert "ehss_design" in imported and len(imported) > 20          # the listing really is there
    assert not imported & set(HEAVY), sorted(imported & set(HEAVY))
    if argv == ["--version"]:
        from ehss_design import __version__

        assert done.stdout.strip() == f"ehss-design {__version__}"
    else:
        assert "usage: ehss-design" in done.stdout


def test_one_version_everywhere(capsys):
    from importlib.metadata import version

    import ehss_design
    from ehss_design import cli

    assert version("ehss-design") == ehss_design.__version__    # pyproject takes it from the package
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"ehss-design {ehss_design.__version__}"


def test_readme_set_up_is_two_commands_and_ci_runs_the_readme_tests():
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text(encoding="utf-8")
    block = readme.split("```bash", 1)[1].split("```", 1)[0].strip().splitlines()
    assert block == ['pip install -e ".[test]" && ehss-design report', "python -m pytest -q"]
    ci = (root / ".ci" / "run").read_text(encoding="utf-8")
    assert 'pip install -e ".[test]"' in ci
    commands = [line.strip() for line in ci.splitlines() if line.strip().startswith("python -m pytest")]
    assert commands == ["python -m pytest -q"]
    assert "apt-get install -y $missing" in ci                     # what is missing of these two:
    assert 'missing="$missing chromium"' in ci and 'missing="$missing build-essential"' in ci


def test_readme_python_example_is_the_tested_script():
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text(encoding="utf-8")
    blocks = [b.split("```", 1)[0] for b in readme.split("```python\n")[1:]]
    # every Python block of the README is the script tests/test_example_script.py runs (no untested code)
    assert blocks and all(b == (root / "examples" / "example.py").read_text(encoding="utf-8") for b in blocks)


def test_readme_audit_counts_are_the_committed_reports():
    """The README's paper-audit paragraph quotes examples/paper-report/results.json, not numbers typed once."""
    import json
    import re

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text(encoding="utf-8")
    summary = json.loads((root / "examples" / "paper-report" / "results.json").read_text())["audit"]["audit_summary"]
    counts = summary["summary"]
    text = " ".join(readme.split())
    head = re.search(r"Of the (\d+) items, (\d+) agree and (\d+) are errors", text)
    tail = re.search(r"The rest are (\d+) slips, (\d+) conservative results, (\d+) possible text-extraction "
                     r"artefacts, (\d+) remarks and (\d+) items left unchecked", text)
    assert head and tail
    others = counts["others"]
    assert [int(x) for x in head.groups()] == [counts["total"], others["agrees"], counts["errors"]]
    assert [int(x) for x in tail.groups()] == [others[k] for k in
                                               ("slip", "conservative", "extraction", "remark", "unchecked")]
