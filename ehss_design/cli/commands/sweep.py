"""``ehss-design sweep``: bandwidth / gain sweeps and Monte Carlo robustness runs."""

import sys

from ehss_design.errors import InputError
from ehss_design.model.parameters import Design, PATTERNS
from ehss_design.studies import sweep as sw
from ehss_design.cli.commands import Output, add_design_file, add_json, add_output_dir, add_params, add_plot, add_quiet, design_from_args, named_values, parse_assignments, parse_list, plant_from_args

__all__ = ["Sweep", "COMMANDS"]


def _controllers(text):
    if text is None:
        return None
    if text == "all":
        return sw.CONTROLLERS
    return tuple(parse_list(text))


def _named_items(items, field):
    """``["k1=10:100:5", ...]`` -> ``{"k1": "10:100:5"}``."""
    return named_values(items or (), field, "expected NAME=VALUE")


def _format_summary(result, metric="mae") -> str:
    lines = []
    varied = [k for k in result.settings.get("gain_grid", {})]
    head = f"{'controller':<10} {'omega':>8} " + "".join(f"{k:>9} " for k in varied) + \
        f"{'runs':>6} {'failed':>6} {'invalid':>7} {metric + ' mean':>12} {'p95':>11} {'worst':>11} {'noise gain':>11}" \
        f" {'disk margin':>11}"
    lines.append(head)
    for g in result.summary:
        stats = g.statistics.get(metric, {})
        noise = g.statistics.get("noise_gain", {}).get("mean")
        margin = g.statistics.get("stability_margin", {}).get("mean")
        omega = g.grid.get("bandwidth")
        lines.append(
            f"{g.controller:<10} {'-' if omega is None else f'{omega:g}':>8} "
            + "".join(f"{g.grid.get(k, float('nan')):>9.4g} " for k in varied)
            + f"{g.runs:>6} {g.failed:>6} {g.fraction_invalid:>7.1%} "
            + "".join(f"{stats.get(k, float('nan')):>12.4g} " if k == "mean" else f"{stats.get(k, float('nan')):>11.4g} "
                      for k in ("mean", "p95", "worst"))
            + ("" if noise is None else f"{noise:>11.4g}").rjust(11)
            + ("" if margin is None else f" {margin:>11.4g}"))
    done = len(result.rows)
    state = "complete" if result.complete else f"INCOMPLETE ({done} of {result.total} runs; continue with --resume)"
    lines.append(f"{done} runs, {result.elapsed_s:.1f} s, {state}")
    if result.directory:
        lines.append(f"results in {result.directory}")
    return "\n".join(lines)


class Sweep:
    COMMAND = ("sweep",)
    HELP = "sweep the observer bandwidth (and gains) with Monte Carlo plant uncertainty"

    @staticmethod
    def add_arguments(parser):
        add_design_file(parser, "design TOML (tables plant, observer, bsmc, pid, sweep, uncertainty, simulation)")
        add_params(parser)
        parser.add_argument("--case", type=int, choices=(1, 2), default=None,
                            help="the paper's Case 1 or 2 (default 2)")
        parser.add_argument("--controller", default=None, metavar="LIST",
                            help="cfo, eso, pid, a comma list, or all (default cfo)")
        parser.add_argument("--bandwidth", default=None, metavar="GRID",
                            help="omega grid [rad/s]: 450, 100,450,900, start:stop:count (e.g. 100:1500:15) "
                                 "or start:stop:count:log")
        parser.add_argument("--gain", action="append", metavar="NAME=GRID",
                            help="also sweep a controller gain (k1 k2 k3 c1 c2 kp ki kd), e.g. k3=100:400:4; repeatable")
        parser.add_argument("--pattern", choices=PATTERNS, default=None, help="observer pole pattern")
        parser.add_argument("--uncertainty", action="append", metavar="PARAM=DIST",
                            help="plant parameter distribution: m=uniform:10%% (+/- 10 %%), beta_e=normal:5%% "
                                 "(sd 5 %% of nominal) or beta_e=normal:3.5e7 (sd in SI); repeatable")
        parser.add_argument("--draws", type=int, default=None, metavar="N", help="Monte Carlo plants per grid point (default 100 when distributions are given)")
        parser.add_argument("--seed", type=int, default=None, help="root seed of the draws (default 0)")
        parser.add_argument("--duration", default=None, metavar="T", help="simulated time per run [s] (default 10)")
        parser.add_argument("--simulation", metavar="K=V,...", default=None,
                            help="engine options over the [simulation] table, e.g. u_max=10,step=2.5e-5,"
                                 "sample_period=1e-4 (noise_std: in the TOML table)")
        add_output_dir(parser, "write sweep.json, runs.jsonl, runs.csv (and runs.parquet with pyarrow), "
                               "summary.json incrementally into DIR; without it nothing is written")
        parser.add_argument("--resume", action="store_true", help="continue the unfinished sweep in DIR")
        parser.add_argument("--overwrite", action="store_true", help="replace an earlier sweep in DIR")
        parser.add_argument("--dask", metavar="ADDR", default=None,
                            help="run on dask.distributed: 'local' (a LocalCluster) or tcp://HOST:PORT")
        parser.add_argument("--workers", type=int, default=2, help="workers of --dask local (default 2)")
        parser.add_argument("--chunk", type=int, default=None, metavar="N",
                            help="runs per batch / Dask task (default 100)")
        parser.add_argument("--no-margins", action="store_true",
                            help="skip the linearised stability margins per grid point (a few s each)")
        add_plot(parser, "write the sweep figures (SVG, PNG) into DIR")
        add_quiet(parser, "no progress bar")
        add_json(parser)

    @staticmethod
    def run(args):
        spec = spec_from_args(args)
        dask = args.dask
        if dask is not None:
            if args.workers < 1:
                raise InputError("--workers", args.workers, "must be >= 1")
            dask = sw.connect_dask(dask, n_workers=args.workers) if dask == "local" else sw.connect_dask(dask)
        try:
            result = sw.run_sweep(spec, args.output, dask=dask, resume=args.resume, overwrite=args.overwrite,
                                  progress=False if args.quiet else None)
        except KeyboardInterrupt:
            if args.output:
                print(f"ehss-design: sweep interrupted; finished runs are in {args.output}; "
                      "continue with --resume", file=sys.stderr)
            raise
        finally:
            if dask is not None:
                sw.close_dask(dask)
        figures = []
        if args.plot:
            from ehss_design.presentation import plots

            figures += plots.save_figure(plots.plot_sweep_metric(result), args.plot, "sweep_mae")
            if any("stability_margin" in g.statistics for g in result.summary):
                figures += plots.save_figure(
                    plots.plot_sweep_metric(result, "stability_margin", tradeoff=None, log=False,
                                            ylabel="disk margin alpha (linearised loop at u, nominal plant)"),
                    args.plot, "sweep_stability_margin")
            # histograms at the grid bandwidth nearest the design's (pooling points would mix designs)
            target = spec_design_bandwidth(args)
            omega = min(spec.bandwidths, key=lambda w: (abs(w - target), w))
            figures += plots.save_figure(plots.plot_metric_histograms(result, bandwidth=omega), args.plot,
                                         "sweep_mae_histograms")
        data = result.to_dict()
        if args.output:  # the per-run table is in the files; keep stdout small
            data.pop("runs")
        data["figures"] = [str(p) for p in figures]
        return Output(data, _format_summary(result), 0 if result.complete else 1)


def spec_design_bandwidth(args) -> float:
    """The design bandwidth ``omega`` of ``--config`` (450 rad/s without one)."""
    return design_from_args(args).bandwidth


def spec_from_args(args) -> sw.SweepSpec:
    """The :class:`~ehss_design.studies.sweep.SweepSpec` of the command-line options (over ``--config``)."""
    design = design_from_args(args)
    if args.params:
        design = Design(design.name, plant_from_args(args), design.bandwidth, design.pattern,
                        design.bsmc, design.pid, design.extra)
    table = dict(design.extra.get("uncertainty", {}))
    table.update(_named_items(args.uncertainty, "--uncertainty"))
    if args.draws is not None:
        table["draws"] = args.draws
    if args.seed is not None:
        table["seed"] = args.seed
    simulation = None
    if args.simulation:
        simulation = {k: v for k, v in design.extra.get("simulation", {}).items() if k != "duration"}
        simulation.update(parse_assignments(args.simulation, "--simulation"))
        if "duration" in simulation:
            raise InputError("--simulation", "duration", "use --duration")
    gains = None
    if args.gain:
        gains = dict(design.extra.get("sweep", {}).get("gains", {}))
        gains.update(_named_items(args.gain, "--gain"))
    return sw.SweepSpec.from_design(
        design,
        controllers=_controllers(args.controller),
        bandwidths=None if args.bandwidth is None else sw.parse_grid(args.bandwidth, "--bandwidth"),
        gain_grid=gains,
        uncertainty=sw.Uncertainty.from_table(table),
        pattern=args.pattern,
        case=args.case,
        scenario={} if args.case is not None else None,
        duration=args.duration,
        simulation=simulation,
        chunk_size=args.chunk,
        margins=False if args.no_margins else None,
    )


COMMANDS = [Sweep]
