"""How long the design page's stages take after a change (``python -m ehss_design.presentation.app.latency``).

What ``ehss-design bench --only app`` measures, in a fresh process: the
page's warm-up (kernels loaded, first views), then, for changes of the
observer bandwidth of a design, the time from the change to each stage of
:func:`~ehss_design.presentation.app.session.compute_stages` being ready on the
server: ``linear`` (the Bode, Nyquist and pole views, the margins), the last
nonlinear run (the step and every scenario) and the last stage (the limits
and the requirements too). The browser's drawing
is not included (``tests/test_app_browser.py`` measures it and prints it).
Prints one JSON object; a design file may be given as the only argument.
"""

import json
import statistics
import sys
import time

__all__ = ["measure", "main"]


def measure(design=None, bandwidths=(380.0, 420.0, 470.0, 520.0, 580.0, 640.0, 700.0)) -> dict:
    """Warm-up time [s] and the median times [ms] from a change to the linear views, the runs and every view.

    Each time is given as wall-clock time (``app_*_ms``) and as the CPU time
    of the process over the same span (``app_*_cpu_ms``): on a shared machine
    the first grows with the load, the second hardly.

    Parameters
    ----------
    design : Design, optional
        Default: the paper's design (its two 10-s cases are the runs).
    bandwidths : sequence of float
        The observer bandwidths the changes set, one after the other [rad/s].
    """
    from ehss_design.design import Design
    from ehss_design.presentation.app.server import warm_up
    from ehss_design.presentation.app.session import DesignSession, compute_stages

    design = design or Design.paper()
    warm = warm_up(design)
    session = DesignSession(design)
    wall, cpu_time = {"linear": [], "runs": [], "all_views": []}, {"linear": [], "runs": [], "all_views": []}
    for bandwidth in bandwidths:
        start, cpu = time.perf_counter(), time.process_time()
        changed = session.propose("observer.bandwidth", str(bandwidth))
        session.accept(changed)
        runs = None
        for stage in compute_stages(changed):
            if stage.name == "linear":
                wall["linear"].append(1e3 * (time.perf_counter() - start))
                cpu_time["linear"].append(1e3 * (time.process_time() - cpu))
            if stage.name == "step" or stage.name.startswith("scenario:"):
                runs = (1e3 * (time.perf_counter() - start), 1e3 * (time.process_time() - cpu))
        wall["runs"].append(runs[0])
        cpu_time["runs"].append(runs[1])
        wall["all_views"].append(1e3 * (time.perf_counter() - start))
        cpu_time["all_views"].append(1e3 * (time.process_time() - cpu))
    out = {"design": design.name, "changes": len(bandwidths), "warm_up_s": warm}
    out.update({f"app_{k}_ms": statistics.median(v) for k, v in wall.items()})
    out.update({f"app_{k}_cpu_ms": statistics.median(v) for k, v in cpu_time.items()})
    return out


def main(argv=None) -> int:
    """Print :func:`measure` as JSON (of the design file given as the only argument, or the paper's design)."""
    from ehss_design.design import Design

    argv = sys.argv[1:] if argv is None else argv
    print(json.dumps(measure(Design.load(argv[0]) if argv else None)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
