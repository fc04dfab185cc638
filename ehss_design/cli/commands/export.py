"""``ehss-design export``: the designed controller as C99 or Python code, after a sampled-data stability check."""

import sys

from ehss_design.cli.commands import (NEGATIVE_VALUE, Output, add_controller, add_design, add_json, check_output,
                                      complex_text,
                                      controllers_from_args, design_from_args)

__all__ = ["Export", "COMMANDS"]

_METHODS = ("euler", "foh", "tustin", "zoh")


def _fmt(x, digits=4) -> str:
    if x is None:
        return "none"
    if isinstance(x, float) and x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    if isinstance(x, float) and x != x:
        return "nan"
    return f"{x:.{digits}g}"


def _controller(args, design) -> str:
    from ehss_design.errors import InputError

    if args.controller is None:
        name = design.table("export")["controller"] or design.controller
        args.controller = name
    names = controllers_from_args(args)
    if len(names) != 1 or args.controller == "all":
        raise InputError("--controller", args.controller, "export one controller at a time")
    return names[0]


def _ops(counts: dict) -> str:
    names = {"multiplications": "mul", "divisions": "div", "additions": "add", "negations": "neg",
             "functions": "calls"}
    shown = [f"{v} {names.get(k, k)}" for k, v in counts.items() if v]
    return ", ".join(shown) or "none"


def _text(result, gate, compile_hint) -> str:
    from ehss_design.design import registry

    s = result.settings
    lines = [f"{registry.get(result.controller).label} ({result.controller}) of design {s['design']} exported as "
             f"{'C99' if result.language == 'c' else 'Python'} ({result.precision}), Ts = {s['sample_period_s']:g} s, "
             f"{s['method']}, u_max = {_fmt(s['u_max_V'])} V"]
    lines += [f"  wrote {p}" for p in result.paths]
    g = result.operations["generated"]
    lines.append(f"operations per step: output {_ops(g['output'])}; state update {_ops(g['state_update'])}"
                 + (f"; anti-windup {_ops(g['anti_windup'])}" if any(g['anti_windup'].values()) else "")
                 + f"; comparisons {g['comparisons']}; total {g['total']}")
    if len(result.continuous_poles):
        lines.append("controller poles: continuous [1/s] " + ", ".join(complex_text(p, 8) for p in result.continuous_poles))
        lines.append("                  discrete         " + ", ".join(complex_text(p, 8) for p in result.discrete_poles))
        lines.append("                  exp(p Ts)        " + ", ".join(complex_text(p, 8) for p in result.exact_poles)
                     + f"  (largest difference {_fmt(result.pole_error)})")
    if gate["checked"]:
        pm = gate["phase_margin_deg"]
        lines.append(f"sampled-data check ({gate['method']}, linearised plant at f_d0 = {gate['load']:g} N): "
                     f"{'stable' if gate['stable'] else 'UNSTABLE'}, spectral radius {_fmt(gate['spectral_radius'])}"
                     + (f", phase margin {_fmt(pm)} deg" if pm is not None else "")
                     + (f" (below the required {_fmt(gate['min_phase_margin_deg'])} deg)"
                        if pm is not None and pm < gate["min_phase_margin_deg"] else "")
                     + f"; stable for Ts up to {_fmt(gate['max_stable_period_s'])} s"
                     + (" (at least)" if gate["limited_by_grid"] else "")
                     + f" at rest, {_fmt(gate['envelope_with_delay_max_stable_period_s'])} s over the operating "
                     f"envelope with a computation delay of {gate['delay_samples']} sample(s)")
    else:
        lines.append(f"sampled-data check: not run ({gate['reason']}); check the loop in simulation "
                     "(ehss-design simulate --sample-period)")
    t = result.tracking
    if t is not None and t.checked:
        lines.append(f"sampled tracking ({t.method}, scenario {t.scenario}): "
                     + ("diverges" if t.ratio is None else f"{_fmt(t.ratio)} times the continuous mean error")
                     + (f" (within the {t.ratio_limit:g}x the design allows)" if t.within and t.ratio <= t.ratio_limit
                        else f" (beyond {t.ratio_limit:g}x, but below {_fmt(t.error_floor)} m, 1e-5 of the motion: kept)"
                        if t.within else f" (BEYOND the {t.ratio_limit:g}x the design allows)"))
    elif t is not None:
        lines.append(f"sampled tracking: not checked ({t.reason})")
    lines.append(compile_hint)
    return "\n".join(lines)


def _compile_hint(result) -> str:
    from ehss_design.export.text import class_name

    if result.language == "c":
        source = next(p for p in result.paths if p.endswith(".c"))
        import shlex

        return (f"compile: cc -std=c99 -c {shlex.quote(source)}   (link the object with -lm; include "
                f"{result.controller}_controller.h)")
    from pathlib import Path

    folder = str(Path(result.paths[0]).parent)
    return (f"use: import sys; sys.path.insert(0, {folder!r}); from {result.controller}_controller import "
            f"{class_name(result.controller)}")


class Export:
    """The ``ehss-design export`` command."""

    COMMAND = ("export",)
    HELP = ("generate the designed controller as C99 or Python code, refused when the sampled loop is unstable "
            "at the sample period")

    @staticmethod
    def add_arguments(parser):
        parser._negative_number_matcher = NEGATIVE_VALUE
        add_design(parser, "design file: plant, gains, [export] defaults of every option below, [analysis] load "
                           "of the stability check (default: the paper's)")
        add_controller(parser, multiple=False)
        for action in parser._actions:     # the default comes from the design, not a fixed name
            if action.dest == "controller":
                action.default = None
                action.help = action.help.replace("(default all)", "(default: [export] controller, else "
                                                                   "[design] controller, cfo)")
        parser.add_argument("--sample-period", dest="sample_period", default=None, metavar="S",
                            help="sampling period Ts [s] (default: [export] sample_period, 1e-4)")
        parser.add_argument("--method", choices=_METHODS, default=None,
                            help="discretisation (default: [export] method, euler)")
        parser.add_argument("--language", choices=("c", "python"), default=None,
                            help="C99 header and source, or a Python module (default: [export] language, c)")
        parser.add_argument("--precision", choices=("double", "float"), default=None,
                            help="floating-point type of the generated C (default: [export] precision, double)")
        parser.add_argument("--u-max", dest="u_max", default=None, metavar="V",
                            help="valve command limit [V] of the exported controller (default: [export] u_max when "
                                 "finite, else the design's [simulation] u_max; inf: none)")
        parser.add_argument("-o", "--output", metavar="DIR", required=True, help="directory of the generated files")
        parser.add_argument("--allow-unstable", dest="allow_unstable", action="store_true",
                            help="write the code even when the sampled loop is unstable at Ts (a warning instead "
                                 "of exit status 1)")
        parser.add_argument("--allow-inaccurate", dest="allow_inaccurate", action="store_true",
                            help="write the code even when the method misses the continuous tracking by more than 2x "
                                 "at Ts (a warning instead of exit status 2)")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.design import registry
        from ehss_design.errors import ComputationError, InputError
        from ehss_design.export import UnstableExport, export_controller
        from ehss_design.model.schema import EXPORT

        check_output(args.output, "--output")
        design = design_from_args(args)
        table = design.table("export")
        controller = _controller(args, design)
        period = table["sample_period"] if args.sample_period is None else \
            EXPORT.key("sample_period").check("--sample-period", args.sample_period)
        method = args.method or table["method"]
        language = args.language or table["language"]
        precision = args.precision or table["precision"]
        u_max = None if args.u_max is None else EXPORT.key("u_max").check("--u-max", args.u_max)
        if language == "python" and precision != "double":
            raise InputError("--precision", precision, "the Python module computes in double precision")
        label = registry.get(controller).label
        try:
            result = export_controller(design, controller, period, method, language, precision, u_max, args.output,
                                       allow_unstable=args.allow_unstable, allow_inaccurate=args.allow_inaccurate)
        except UnstableExport as exc:
            raise ComputationError(exc.stability.refusal(label)
                                   + "; nothing written (--allow-unstable writes it anyway)") from None
        gate = result.stability.to_dict()
        if result.stability.refused:
            print(f"ehss-design: warning: {result.stability.refusal(label)}; written anyway (--allow-unstable)",
                  file=sys.stderr)
        if result.tracking is not None and result.tracking.refused:
            print(f"ehss-design: warning: {result.tracking.refusal(label)}; written anyway (--allow-inaccurate)",
                  file=sys.stderr)
        hint = _compile_hint(result)
        data = {
            "controller": result.controller, "language": result.language, "precision": result.precision,
            "files": list(result.paths), "operations": result.operations,
            "poles": {"continuous": result.continuous_poles, "discrete": result.discrete_poles,
                      "exact": result.exact_poles, "largest_difference": result.pole_error},
            "stability": dict(gate, allowed_unstable=result.stability.refused),
            "tracking": None if result.tracking is None else dict(result.tracking.to_dict(),
                                                                  allowed_inaccurate=result.tracking.refused),
            "settings": result.settings, "compile": hint,
        }
        return Output(data, _text(result, gate, hint))


COMMANDS = [Export]
