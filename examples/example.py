"""The design workflow from Python: gains, stability, closed loop, a short simulation, the report.

Run ``python examples/example.py OUTDIR``: the report goes to OUTDIR/report (a temporary directory without OUTDIR).
"""

import sys
import tempfile
from pathlib import Path

from ehss_design.analysis.closed_loop import analyze_closed_loop
from ehss_design.design import Design
from ehss_design.design.observers import cfo_gains, check_stability
from ehss_design.presentation.report import build_report
from ehss_design.simulation import engine_options, simulate


def main(outdir):
    design = Design.paper().with_values({"design.name": "faster", "observer.bandwidth": 600.0})  # or Design.load(path)
    gains = cfo_gains(design.observer_bandwidth)              # pole placement on the paper's pattern, eq (21)
    print("CFO gains:", gains.to_dict(), "stable:", check_stability(gains).stable)
    loop = analyze_closed_loop(design, "cfo")                 # linearised at rest, loop broken at the valve input
    print(f"closed loop stable: {loop.stable}, phase margin {loop.margins.phase_margin_deg:.1f} deg, "
          f"Ms {loop.margins.sensitivity_peak:.2f}, longest sampling period {loop.max_sampling_period_s:.3g} s")
    run = simulate(design, "cfo", "case2", options=engine_options(design, duration=2.0))
    print(f"Case 2, 2 s: MAE {run.metrics.mae:.3e} m, max |e1| {run.metrics.max_abs_error:.3e} m")
    report = build_report(design, Path(outdir) / "report", quiet=True)
    print(f"report: {report.directory / 'report.html'} ({report.checks_failed} checks failed)")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp())
