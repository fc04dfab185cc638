"""``ehss-design gains``, ``check`` and ``derive``: observer design and the symbolic derivation."""

import math
import re

from ehss_design.errors import InputError
from ehss_design.design.observers import OBSERVERS, design, check_stability, check_poles
from ehss_design.model.parameters import PATTERNS, CFOGains, ESOGains, from_mapping
from ehss_design.cli.commands import Output, add_json, add_params, plant_from_args, parse_assignments

__all__ = ["Gains", "Check", "Derive", "COMMANDS", "GAIN_NAMES", "parse_poles"]

# let option values that start with "-digit" (``--poles -450,-450,...``) through as values
_NEGATIVE_VALUE = re.compile(r"^-\.?\d")


def _add_observer(parser) -> None:
    """Add ``--observer`` (cfo or eso) and let option values such as ``-450`` through as values."""
    parser._negative_number_matcher = _NEGATIVE_VALUE
    parser.add_argument("--observer", choices=OBSERVERS, default="cfo")


def parse_poles(text: str) -> list:
    """``"-450,-450,-300+400j,-300-400j"`` -> list of complex (``i`` is accepted for ``j``)."""
    items = [p.strip() for p in (text or "").split(",") if p.strip()]
    poles = []
    for item in items:
        try:
            poles.append(complex(item.replace(" ", "").replace("i", "j")))
        except ValueError:
            raise InputError("--poles", item, "must be a number such as -450 or -300+400j") from None
    return poles


def _format_complex(value: complex) -> str:
    return f"{value.real:.6g}" if value.imag == 0 else f"{value.real:.6g}{value.imag:+.6g}j"


class Gains:
    COMMAND = ("gains",)
    HELP = "observer gains by pole placement (a named pattern scaled by a bandwidth, or given poles)"

    @staticmethod
    def add_arguments(parser):
        _add_observer(parser)
        parser.add_argument("--bandwidth", default=None, metavar="OMEGA",
                            help="observer bandwidth omega [rad/s] (default 450)")
        parser.add_argument("--pattern", choices=PATTERNS, default=None,
                            help="pole pattern scaled by omega (default paper: (s+w)^2 (s+4w)^2)")
        parser.add_argument("--poles", default=None, metavar="P1,P2,P3,P4",
                            help="four desired poles [rad/s] instead of a pattern, "
                                 "e.g. -450,-450,-1800,-1800 or -300+400j,-300-400j,-900,-1200")
        parser.add_argument("--solution", type=int, default=0, metavar="K",
                            help="which real positive solution to report when there are several")
        add_params(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        plant_from_args(args)  # validates --params; the error dynamics do not depend on the plant
        if args.poles is not None:
            if args.bandwidth is not None or args.pattern is not None:
                raise InputError("--poles", args.poles, "give either --poles or --bandwidth/--pattern")
            poles = parse_poles(args.poles)
            check_poles(poles, field="--poles", shown=args.poles)  # so errors name the option
            try:
                result = design(args.observer, poles=poles, solution=args.solution)
            except InputError as exc:
                if exc.field != "poles":
                    raise
                raise InputError("--poles", args.poles, exc.reason) from None
        else:
            bandwidth = "450" if args.bandwidth is None else args.bandwidth
            result = design(args.observer, bandwidth=bandwidth, pattern=args.pattern or "paper",
                            solution=args.solution)
        data = result.to_dict()
        lines = [f"{args.observer.upper()} gains"
                 + (f", pattern {result.pattern}, omega = {result.bandwidth:g} rad/s" if result.pattern else "")]
        lines += [f"  {k:>7} = {v:.6g}" for k, v in data["gains"].items()]
        lines.append("  poles: " + ", ".join(_format_complex(p) for p in result.poles))
        lines.append("  characteristic polynomial: " + ", ".join(f"{c:.6g}" for c in data["polynomial"]))
        lines.append(f"  stable: {'yes' if result.stability.stable else 'NO'}"
                     + ("" if result.unique else f"  ({len(result.solutions)} real positive solutions)"))
        return Output(data, "\n".join(lines))


#: The gain names ``check --gains`` takes (the CFO's ``lambda`` may also be given as ``lam``).
GAIN_NAMES = {"cfo": ("l1", "l2", "l3", "lambda"), "eso": ("le1", "le2", "le3", "le4")}


class Check:
    COMMAND = ("check",)
    HELP = "stability of the observer error dynamics for given gains (Routh and roots)"

    @staticmethod
    def add_arguments(parser):
        _add_observer(parser)
        parser.add_argument("--gains", required=True, metavar="NAME=VALUE,...",
                            help="CFO: l1=..,l2=..,l3=..,lambda=..; ESO: le1=..,le2=..,le3=..,le4=..")
        add_json(parser)

    @staticmethod
    def run(args):
        values = parse_assignments(args.gains, "--gains")
        cls = CFOGains if args.observer == "cfo" else ESOGains
        names = GAIN_NAMES[args.observer]
        for key in values:
            if key not in names and not (args.observer == "cfo" and key == "lam"):
                raise InputError("--gains", key, f"unknown {args.observer.upper()} gain "
                                                 f"(known: {', '.join(names)})")
        missing = [n for n in names if n not in values and not (n == "lambda" and "lam" in values)]
        if missing:
            raise InputError("--gains", args.gains, f"missing {', '.join(missing)}")
        for key, value in values.items():
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"--gains {key}", value, "must be finite and > 0")
        result = check_stability(from_mapping(cls, values, source="--gains"))
        data = result.to_dict()
        lines = [f"{args.observer.upper()} {'stable' if result.stable else 'NOT stable'}"
                 + ("" if result.agree else " (Routh and roots DISAGREE)")]
        for c in result.conditions:
            lines.append(f"  {'ok ' if c['satisfied'] else 'NO '} {c['expression']} = {c['value']:.6g}")
        lines.append("  roots: " + ", ".join(_format_complex(r) for r in result.roots))
        return Output(data, "\n".join(lines))


class Derive:
    COMMAND = ("derive",)
    HELP = "the symbolic derivation: plant terms, characteristic polynomials, Routh conditions, errata"

    @staticmethod
    def add_arguments(parser):
        add_params(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.studies import paper
        from ehss_design.model import symbolic

        plant = plant_from_args(args)
        form = symbolic.derive_plant()
        comparisons = paper.compare_all(include_slow=False)
        data = {
            "plant": {name: getattr(form, name) for name in
                      ("R1", "R2", "phi", "F", "jerk", "natural_frequency", "damping_ratio")},
            "plant_numeric": form.numeric(plant),
            "characteristic_polynomials": {o: symbolic.characteristic_polynomial(o) for o in OBSERVERS},
            "routh_conditions": {o: symbolic.stability_conditions(o) for o in OBSERVERS},
            "errata": [c.to_dict() for c in comparisons if not c.agrees],
            "comparisons": [c.to_dict() for c in comparisons],
            "unchecked": paper.unchecked(),
        }
        lines = ["Plant (eq 5, derived):"]
        lines += [f"  {k} = {v}" for k, v in data["plant"].items() if k != "jerk"]
        lines.append("Characteristic polynomials:")
        lines += [f"  {o}: {p}" for o, p in data["characteristic_polynomials"].items()]
        lines.append("Routh conditions (each > 0):")
        for o, conds in data["routh_conditions"].items():
            lines += [f"  {o}: {c}" for c in conds]
        lines.append(f"Errata ({len(data['errata'])} of {len(comparisons)} compared items differ):")
        for c in comparisons:
            if not c.agrees:
                lines.append(f"  {c.equation}: printed {c.printed}; derived {c.derived}")
        return Output(data, "\n".join(lines))


COMMANDS = [Gains, Check, Derive]
