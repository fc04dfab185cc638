"""``ehss-design sweep``: bandwidth / gain sweeps with Monte Carlo plant uncertainty (the studies API)."""

import sys

from ehss_design.cli.commands import (Output, add_controller, add_design, add_json, add_plot, add_quiet, check_output,
                                      controllers_from_args, design_from_args, named_values, worker_count)

__all__ = ["Sweep", "COMMANDS", "spec_from_args"]

_PATTERNS = ("paper", "equal", "butterworth")
_BANDWIDTH = "observer.bandwidth"


def _fmt(x, width=11, spec=".4g") -> str:
    if x is None or (isinstance(x, float) and x != x):
        return "-".rjust(width)
    return format(x, spec).rjust(width)


def spec_from_args(args):
    """The :class:`~ehss_design.studies.sweep.SweepSpec` of the options, over the design's ``[sweep]`` and
    ``[uncertainty]`` tables (each option given wins; errors name the option)."""
    from ehss_design.model.schema import SWEEP, UNCERTAINTY, parse_grid
    from ehss_design.studies import sweep as sw

    design = design_from_args(args)
    if args.pattern is not None:
        design = design.with_values({"observer.pattern": args.pattern})
    gains = None
    if args.gain:
        gains = {k: parse_grid(v, f"--gain {k}") for k, v in
                 named_values(args.gain, "--gain", "expected NAME=GRID, e.g. k3=100:400:4").items()}
    uncertainty = None
    if args.uncertainty:
        uncertainty = named_values(args.uncertainty, "--uncertainty",
                                   "expected PARAM=DIST, e.g. m=uniform:10% or beta_e=normal:5%")
        for parameter, text in uncertainty.items():
            sw.parse_distribution(parameter, text)
    return sw.SweepSpec.from_design(
        design,
        controllers=None if args.controller is None else controllers_from_args(args),
        bandwidth=None if args.bandwidth is None else SWEEP.key("bandwidth").check("--bandwidth", args.bandwidth),
        gains=gains,
        uncertainty=uncertainty,
        draws=None if args.draws is None else UNCERTAINTY.key("draws").check("--draws", args.draws),
        seed=None if args.seed is None else UNCERTAINTY.key("seed").check("--seed", args.seed),
        scenario=args.scenario,
        duration=None if args.duration is None else SWEEP.key("duration").check("--duration", args.duration),
        chunk_size=None if args.chunk is None else SWEEP.key("chunk_size").check("--chunk", args.chunk),
        margins=False if args.no_margins else None,
    )


def _summary(result, metric="mae") -> str:
    axes = list(result.settings.get("axes", {}))
    names = ["omega" if a == _BANDWIDTH else a.split(".", 1)[-1] for a in axes]
    head = (f"{'controller':<10} " + "".join(f"{n:>9} " for n in names) + f"{'runs':>6} {'failed':>6} {'invalid':>7} "
            f"{metric + ' mean':>11} {'p95':>11} {'worst':>11} {'noise to u':>11} {'disk margin':>11} {'linear':>8}")
    lines = [head]
    for g in result.summary:
        stats = g.statistics.get(metric, {})
        noise = g.statistics.get("noise_gain", {}).get("mean")
        margin = g.statistics.get("stability_margin", {}).get("mean")
        linear = "-" if g.linear_stable is None else "stable" if g.linear_stable else "UNSTABLE"
        cells = "".join(_fmt(g.grid.get(a), 9, ".4g") + " " for a in axes)
        lines.append(f"{g.controller:<10} {cells}{g.runs:>6} {g.failed:>6} {g.fraction_invalid:>7.1%} "
                     f"{_fmt(stats.get('mean'))} {_fmt(stats.get('p95'))} {_fmt(stats.get('worst'))} "
                     f"{_fmt(noise)} {_fmt(margin)} {linear:>8}")
    done = len(result.rows)
    state = "complete" if result.complete else f"INCOMPLETE ({done} of {result.total} runs; continue with --resume)"
    lines.append(f"{done} runs in {result.elapsed_s:.1f} s, {state}; {metric} in m (eq 46); '-' under an axis: the "
                 "controller's gains do not depend on it, elsewhere: not applicable")
    if result.directory:
        lines.append(f"results in {result.directory}")
    return "\n".join(lines)


class Sweep:
    """The ``ehss-design sweep`` command."""

    COMMAND = ("sweep",)
    HELP = "sweep the observer bandwidth (and controller gains) with Monte Carlo plant uncertainty"

    @staticmethod
    def add_arguments(parser):
        add_design(parser, "design file: [sweep] and [uncertainty] (the defaults of the options below), plant, "
                           "gains, scenarios, [simulation] (default: the paper's)")
        add_controller(parser)
        for action in parser._actions:     # the default comes from the design's [sweep] table
            if action.dest == "controller":
                action.default = None
                action.help = action.help.replace("(default all)", "(default: [sweep] controllers, cfo)")
        parser.add_argument("--bandwidth", default=None, metavar="GRID",
                            help="observer bandwidths [rad/s]: 450, 100,450,900, start:stop:count (100:1500:15) or "
                                 "start:stop:count:log (default: [sweep] bandwidth, else the design's)")
        parser.add_argument("--gain", action="append", metavar="NAME=GRID",
                            help="also sweep a controller-table key, e.g. k3=100:400:4 or ladrc.bandwidth=30,60; "
                                 "repeatable (merged into [sweep] gains)")
        parser.add_argument("--pattern", choices=_PATTERNS, default=None,
                            help="observer pole pattern (default: the design's)")
        parser.add_argument("--uncertainty", action="append", metavar="PARAM=DIST",
                            help="plant parameter distribution: m=uniform:10%% (+/- 10 %%), beta_e=normal:5%% "
                                 "(sd 5 %% of nominal) or beta_e=normal:3.5e7 (sd in SI); repeatable")
        parser.add_argument("--draws", default=None, metavar="N",
                            help="plants drawn per grid point (default: [uncertainty] draws, 100 with distributions)")
        parser.add_argument("--seed", default=None, metavar="N", help="root seed of the draws (default 0)")
        parser.add_argument("--scenario", default=None, metavar="NAME",
                            help="the scenario every run simulates (default: case2 for the paper's scenarios, else "
                                 "the design's first)")
        parser.add_argument("--duration", default=None, metavar="S",
                            help="simulated time per run [s] (default: the scenario's, else [simulation] duration)")
        parser.add_argument("--chunk", default=None, metavar="N", help="runs per batch / Dask task (default 100)")
        parser.add_argument("--no-margins", dest="no_margins", action="store_true",
                            help="skip the linearised margins per grid point")
        parser.add_argument("-o", "--output", metavar="DIR", required=True,
                            help="the sweep's directory: sweep.toml, sweep.json, points.json, runs.jsonl, runs.csv "
                                 "(and runs.parquet with pyarrow), summary.json, written as runs finish")
        parser.add_argument("--resume", action="store_true", help="continue the unfinished sweep in DIR")
        parser.add_argument("--overwrite", action="store_true", help="replace an earlier sweep in DIR")
        parser.add_argument("--dask", metavar="ADDR", default=None,
                            help="run on dask.distributed: 'local' (a LocalCluster) or tcp://HOST:PORT")
        parser.add_argument("--workers", default=None, metavar="N", help="workers of --dask local (default 2)")
        add_plot(parser, "write the sweep figures (SVG, PNG) into DIR")
        add_quiet(parser, "no progress bars")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.errors import InputError
        from ehss_design.studies import sweep as sw

        if args.resume and args.overwrite:
            raise InputError("--resume", "--overwrite", "give one: --resume continues the sweep in the directory, "
                                                        "--overwrite discards it")
        check_output(args.output, "--output")
        sw.check_output_directory(args.output)
        check_output(args.plot, "--plot")
        workers = None
        if args.workers is not None:
            if args.dask != "local":
                raise InputError("--workers", args.workers, "only with --dask local")
            workers = worker_count("--workers", args.workers)
        spec = spec_from_args(args)
        client = None
        if args.dask is not None:
            client = sw.connect_dask(args.dask, **({"n_workers": workers} if workers else {}))
        try:
            result = sw.run_sweep(spec, args.output, dask=client, resume=args.resume, overwrite=args.overwrite,
                                  progress=not args.quiet, quiet=args.quiet)
        except KeyboardInterrupt:
            print(f"ehss-design: sweep interrupted; the finished runs are in {args.output}; continue with --resume",
                  file=sys.stderr)
            raise
        finally:
            if client is not None:
                sw.close_dask(client)
        data = result.to_dict()
        data.pop("runs")       # every run is in the directory's files; stdout keeps the summary
        status = 0 if result.complete else 1
        text = _summary(result)
        if args.plot:
            from ehss_design.presentation.plots import save_sweep_figures

            target = spec.design.observer_bandwidth
            bandwidths = spec.axes[0].values
            omega = min(bandwidths, key=lambda w: (abs(w - target), w))
            data["figures"] = [str(p) for p in save_sweep_figures(result, args.plot, bandwidth=omega)]
            text += "\nfigures: " + ", ".join(data["figures"])
        data["exit_status"] = status
        return Output(data, text, status)


COMMANDS = [Sweep]
