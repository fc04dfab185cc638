"""The report's benchmark: ``report_cold_s``, the paper's report from a cold start.

Registered with :func:`ehss_design.studies.bench.benchmark` (``ehss-design bench`` runs it).
A fresh Python process with an empty numba cache (``NUMBA_CACHE_DIR`` set to a new
temporary directory, so the engine compiles from scratch) runs
``ehss-design report --quiet`` for the paper's design into a temporary
directory; the wall time of that process is ``report_cold_s``. The issue's
budget is 60 s on a 2-core machine (``report_cold_budget_s``).
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ehss_design.studies.bench import benchmark

__all__ = ["report_cold_benchmark", "COLD_BUDGET_S"]

#: The budget for the paper's report from a cold start [s].
COLD_BUDGET_S = 60.0


@benchmark("report", order=90)
def report_cold_benchmark(context) -> dict:
    """Wall time of ``ehss-design report`` for the paper's design in a cold process [s]."""
    with tempfile.TemporaryDirectory(prefix="ehss-report-bench-") as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"), MPLBACKEND="Agg")
        command = [sys.executable, "-m", "ehss_design", "report", "--quiet", "-o", str(Path(tmp) / "paper")]
        start = time.perf_counter()
        proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=900, check=False)
        elapsed = time.perf_counter() - start
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"cold report process failed (exit {proc.returncode}): {last}")
        if not (Path(tmp) / "paper" / "report.html").exists():
            raise RuntimeError("cold report process wrote no report.html")
    return {"report_cold_s": elapsed, "report_cold_budget_s": COLD_BUDGET_S,
            "report_cold_within_budget": elapsed <= COLD_BUDGET_S,
            "report_cold_cpu_count": os.cpu_count()}
