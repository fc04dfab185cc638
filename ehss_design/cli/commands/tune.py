"""``ehss-design tune``: the best design whose requirements hold over the uncertainty (the studies API)."""

from ehss_design.cli.commands import (Output, add_design, add_json, add_plot, add_quiet, check_output, design_from_args,
                                      worker_count)

__all__ = ["Tune", "COMMANDS", "summary_text"]


def _fmt(value, digits=4):
    if value is None:
        return "n/a"
    if isinstance(value, float) and value != value:
        return "nan"
    return f"{value:.{digits}g}" if isinstance(value, (int, float)) else str(value)


def _where(plant: dict) -> str:
    return ", ".join(f"{k} = {_fmt(v, 5)}" for k, v in plant.items()) or "nominal plant"


def summary_text(result) -> str:
    """The result as a few lines for the terminal."""
    lines = []
    values = ", ".join(f"{k} = {_fmt(v, 6)}" for k, v in result.values.items())
    objective = result.objective
    if result.feasible:
        lines.append(f"tuned {result.controller} of design {result.design}: {values}")
        lines.append(f"objective {objective['name']}: {_fmt(objective['value'], 6)} {objective['unit']}".rstrip())
    else:
        b = result.binding
        lines.append(f"no design of {result.controller} within the bounds meets the requirements")
        lines.append(f"binding requirement: {b['name']}: best {_fmt(b.get('measured'))} against {b.get('op')} "
                     f"{_fmt(b.get('limit'))} (slack {_fmt(b.get('slack'), 3)}) at {_where(b.get('corner') or {})}, "
                     f"with {values}")
        lines.append(limits_text(result))
    lines.append(f"{'requirement':<28} {'required':>14} {'nominal':>11} {'worst':>11}  where")
    for r in result.requirements:
        if r["key"] == "closed_loop_stable":
            continue
        lines.append(f"{r['name']:<28} {r['op'] + ' ' + _fmt(r['limit']):>14} {_fmt(r['nominal']):>11} "
                     f"{_fmt(r['worst']):>11}  {_where(r['worst_plant'])}{'' if r['passed'] else '  FAIL'}")
    for which, w in result.worst_case.items():
        kind = "loop at rest" if which == "loop" else which     # the envelope's worst is the nominal plant's row
        lines.append(f"worst case inside the box ({kind}): {w['requirement']} = {_fmt(w['measured'])} at "
                     f"{_where(w['plant'])} ({w['evaluations']} evaluations)")
    if result.monte_carlo:
        mc = result.monte_carlo
        lines.append(f"Monte Carlo: {mc['met']} of {mc['draws']} plants meet every requirement (seed {mc['seed']}); "
                     f"worst {mc['worst']['requirement']} = {_fmt(mc['worst']['measured'])}")
    e = result.evaluations
    lines.append(f"{e['computed']} measurements computed, {e['cached']} from the cache, {result.rounds} round(s), "
                 f"{result.elapsed_s:.1f} s")
    return "\n".join(lines)


def limits_text(result) -> str:
    """The actuator's limits, for a design that cannot meet its requirements."""
    lim = result.limits
    parts = [f"hydraulic natural frequency {_fmt(lim['natural_frequency_rad_s'])} rad/s (damping "
             f"{_fmt(lim['damping_ratio'], 3)})", f"force capacity {_fmt(lim['force_capacity_N'])} N",
             f"sampling Nyquist {_fmt(lim['nyquist_rad_s'])} rad/s"]
    if lim.get("max_velocity_m_s") is not None:
        parts.insert(1, f"flow-limited velocity {_fmt(lim['max_velocity_m_s'])} m/s")
    key = result.binding.get("key")
    cause = {"phase_margin_deg": "the hydraulic resonance", "disk_margin_deg": "the hydraulic resonance",
             "sensitivity_peak": "the hydraulic resonance", "noise_gain": "the observer and tracking gains",
             "sampling_period": "the sampling rate", "max_command": "the valve's command range",
             "max_tracking_error": "the flow-limited velocity and the force capacity",
             "closed_loop_stable": "the hydraulic resonance"}.get(key, "the actuator")
    return f"limits: {'; '.join(parts)} -- {result.binding.get('name')} is bounded by {cause}"


class Tune:
    """``ehss-design tune --design FILE [--controller NAME] [-o TUNED.toml] [--workers N] [--dask ADDR]``."""

    COMMAND = ("tune",)
    HELP = "choose a controller's bandwidths so every requirement holds at every corner of the uncertainty"

    @staticmethod
    def add_arguments(parser):
        """The command's options."""
        add_design(parser, "design file: [requirements], [uncertainty] and [tune] (objective, parameters, bounds)")
        parser.add_argument("--controller", default=None, metavar="NAME",
                            help="the controller to tune (default: [design] controller)")
        parser.add_argument("-o", "--output", metavar="TUNED.toml", default=None,
                            help="write the tuned design file (and TUNED.json, the result it records)")
        parser.add_argument("--workers", default="1", metavar="N", help="processes measuring in parallel (default 1)")
        parser.add_argument("--dask", metavar="ADDR", default=None,
                            help="measure on dask.distributed: 'local' or tcp://HOST:PORT")
        add_plot(parser, "write the trade-off figure (SVG, PNG) into DIR")
        add_quiet(parser, "no progress bar")
        add_json(parser)

    @staticmethod
    def run(args):
        """Tune, write the tuned design, its JSON result and the figure; exit 1 when no design meets the requirements."""
        import json
        from pathlib import Path

        from ehss_design.errors import InputError
        from ehss_design.model.schema import atomic_write_text
        from ehss_design.results import json_text, jsonable
        from ehss_design.studies.tune import tune, tuned_design_text

        workers = worker_count("--workers", args.workers)
        if args.dask is not None and workers != 1:
            raise InputError("--workers", args.workers, "not with --dask (the cluster has its workers)")
        if args.output is not None:
            if not str(args.output).endswith(".toml"):
                raise InputError("--output", args.output, "must be a .toml design file")
            check_output(args.output, "--output", "file")
        check_output(args.plot, "--plot")
        design = design_from_args(args)
        result = tune(design, args.controller, workers=workers, dask=args.dask, quiet=args.quiet)
        data = result.to_dict()
        text = summary_text(result)
        if result.feasible and args.output is not None:
            path = Path(args.output)
            record = path.with_suffix(".json")
            atomic_write_text(record, json_text(jsonable(data), indent=1) + "\n")
            atomic_write_text(path, tuned_design_text(result, design, path, record))
            data["files"] = {"design": str(path), "result": str(record)}
            text += f"\nwrote {path} and {record}"
        if args.plot:
            from ehss_design.presentation.plots.base import save_figure
            from ehss_design.presentation.plots.tune import tune_tradeoff_plot

            data["figures"] = [str(p) for p in save_figure(tune_tradeoff_plot(result), args.plot, "tune_tradeoff")]
            text += "\nfigures: " + ", ".join(data["figures"])
        status = 0 if result.feasible else 1
        data["exit_status"] = status
        return Output(data, text, status)


COMMANDS = [Tune]
