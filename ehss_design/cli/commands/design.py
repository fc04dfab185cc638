"""``ehss-design gains``, ``check`` and ``derive``: gains from bandwidths, stability checks, the derivation."""

from ehss_design.cli.commands import NEGATIVE_VALUE, Output, add_design, add_json, complex_text, parse_assignments

__all__ = ["Gains", "Check", "Derive", "COMMANDS", "parse_poles"]

_OBSERVERS = ("cfo", "eso")
_LAWS = ("bsmc", "pid", "ladrc")
_PATTERNS = ("paper", "equal", "butterworth")


def parse_poles(text: str) -> list:
    """``"-450,-450,-300+400j,-300-400j"`` -> list of complex (``i`` is accepted for ``j``)."""
    from ehss_design.errors import InputError

    poles = []
    for item in (p.strip() for p in (text or "").split(",")):
        if not item:
            continue
        try:
            text = item.replace(" ", "")
            poles.append(complex(text[:-1] + "j" if text.endswith("i") else text))
        except ValueError:
            raise InputError("--poles", item, "must be a number such as -450 or -300+400j") from None
    return poles


class Gains:
    """The ``ehss-design gains`` command."""

    COMMAND = ("gains",)
    HELP = ("gains from a bandwidth: an observer's (--observer cfo|eso, pole placement, eq 21) or a law's "
            "(--controller bsmc|pid|ladrc), with the resulting poles")

    @staticmethod
    def add_arguments(parser):
        parser._negative_number_matcher = NEGATIVE_VALUE
        which = parser.add_mutually_exclusive_group()
        which.add_argument("--observer", choices=_OBSERVERS, default=None,
                           help="observer gains (default cfo when --controller is not given)")
        which.add_argument("--controller", choices=_LAWS, default=None,
                           help="control-law gains: bsmc (tracking poles), pid (velocity-gain rule), "
                                "ladrc (Gao's two bandwidths)")
        parser.add_argument("--bandwidth", default=None, metavar="OMEGA",
                            help="bandwidth [rad/s]: the observer's (default 450) or the law's tracking "
                                 "bandwidth (default: a tenth of the design's observer bandwidth)")
        parser.add_argument("--observer-bandwidth", default=None, metavar="OMEGA",
                            help="LADRC's observer bandwidth [rad/s] (default: the design's)")
        parser.add_argument("--order", default=None, metavar="N",
                            help="LADRC's order, 1, 2 or 3 (default: the design's, or the rule: 1 with the observer "
                                 "at or below half the hydraulic resonance, else 3)")
        parser.add_argument("--pattern", choices=_PATTERNS, default=None,
                            help="observer pole pattern (default paper: (s+w)^2 (s+4w)^2)")
        parser.add_argument("--poles", default=None, metavar="P1,P2,P3,P4",
                            help="four desired observer poles [rad/s] instead of a pattern, "
                                 "e.g. -450,-450,-1800,-1800 or -300+400j,-300-400j,-900,-1200")
        parser.add_argument("--solution", type=int, default=0, metavar="K",
                            help="which real positive observer solution to report when there are several")
        add_design(parser, "design file: the plant (PID's rule) and the observer bandwidth (default tracking "
                           "bandwidths); default: the paper's design")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.cli.commands import design_from_args
        from ehss_design.errors import InputError

        if args.controller != "ladrc" and args.order is not None:
            raise InputError("--order", args.order, "applies to --controller ladrc")
        if args.controller is None:
            if args.observer_bandwidth is not None:
                raise InputError("--observer-bandwidth", args.observer_bandwidth, "applies to --controller ladrc")
            return _observer_gains(args, design_from_args(args) if args.design else None)
        for option in ("pattern", "poles"):
            if getattr(args, option) is not None:
                raise InputError(f"--{option}", getattr(args, option), "applies to observer gains (--observer)")
        return _law_gains(args, design_from_args(args))


def _observer_gains(args, design):
    from ehss_design.design.observers import check_poles, design as place
    from ehss_design.errors import InputError

    observer = args.observer or "cfo"
    if args.poles is not None:
        if args.bandwidth is not None or args.pattern is not None:
            raise InputError("--poles", args.poles, "give either --poles or --bandwidth/--pattern")
        poles = parse_poles(args.poles)
        check_poles(poles, field="--poles", shown=args.poles)
        try:
            result = place(observer, poles=poles, solution=args.solution)
        except InputError as exc:
            raise _as_option(exc, poles=args.poles) from None
    else:
        table = design.table("observer") if design is not None else {"bandwidth": 450.0, "pattern": "paper"}
        bandwidth = table["bandwidth"] if args.bandwidth is None else args.bandwidth
        try:
            result = place(observer, bandwidth=bandwidth, pattern=args.pattern or table["pattern"],
                           solution=args.solution)
        except InputError as exc:
            raise _as_option(exc) from None
    data = result.to_dict()
    lines = [f"{observer.upper()} gains"
             + (f", pattern {result.pattern}, omega = {result.bandwidth:g} rad/s" if result.pattern else "")]
    lines += [f"  {k:>11} = {v:.6g}" for k, v in data["gains"].items()]
    lines.append("  poles: " + ", ".join(complex_text(p) for p in result.poles))
    lines.append("  characteristic polynomial: " + ", ".join(f"{c:.6g}" for c in data["polynomial"]))
    lines.append(f"  stable: {'yes' if result.stability.stable else 'NO'}"
                 + ("" if result.unique else f"  ({len(result.solutions)} real positive solutions)"))
    return Output(data, "\n".join(lines))


def _integer(text):
    """``--order``'s text as an int when it is one (else unchanged, for the check to name it)."""
    try:
        return int(text) if str(text).strip().lstrip("+-").isdigit() else text
    except ValueError:
        return text


def _as_option(exc, **shown):
    """The placement's InputError naming the command-line option (``--poles``, ``--bandwidth``, ``--solution``)."""
    from ehss_design.errors import InputError

    if exc.field in ("poles", "bandwidth", "solution"):
        return InputError(f"--{exc.field}", shown.get(exc.field, exc.value), exc.reason)
    return exc


def _law_gains(args, design):
    from ehss_design.design import bsmc, ladrc, pid
    from ehss_design.errors import InputError
    from ehss_design.model.parameters import check_bandwidth

    owner = {"bsmc": "cfo", "pid": "pid", "ladrc": "ladrc"}[args.controller]
    designed = design.gains(owner).provenance.get("law", {}).get("bandwidth")   # the file's bandwidth, as it is used
    default = designed if designed is not None else 0.1 * design.table("observer")["bandwidth"]
    bandwidth = default if args.bandwidth is None else check_bandwidth("--bandwidth", args.bandwidth)
    if args.observer_bandwidth is not None and args.controller != "ladrc":
        raise InputError("--observer-bandwidth", args.observer_bandwidth, "applies to --controller ladrc")
    if args.controller == "bsmc":
        table = design.table("bsmc")
        ratios = {k: table[k] for k in bsmc.PLACEMENT_DEFAULTS}
        try:
            gains = bsmc.gains_from_bandwidth(bandwidth, field="--bandwidth", **ratios)
        except InputError as exc:
            raise InputError("--bandwidth" if exc.field.endswith("bandwidth") else exc.field, exc.value,
                             exc.reason) from None
        poles = bsmc.tracking_poles(gains)
        check = bsmc.theorem2(gains)
        data = {"controller": "bsmc", "bandwidth": bandwidth, "ratios": ratios, "gains": gains.to_dict(),
                "poles": poles, "theorem2": check.to_dict()}
        extra = [f"  Theorem 2 conditions: {'all hold' if check.satisfied else 'NOT all hold'} "
                 f"(alpha0 = {check.alpha0:.6g} 1/s as eq 44 prints it)"]
        title = (f"BSMC gains, tracking poles at -{bandwidth:g}, -{ratios['surface_ratio'] * bandwidth:g} and "
                 f"-{ratios['reaching_ratio'] * bandwidth:g} rad/s")
    elif args.controller == "pid":
        gains, rule = pid.gains_from_bandwidth(bandwidth, design.plant, field_name="--bandwidth",
                                               integral_ratio=design.table("pid")["integral_ratio"])
        poles = pid.loop_poles(gains, design.plant)
        data = {"controller": "pid", "bandwidth": bandwidth, "rule": rule, "gains": gains.to_dict(), "poles": poles}
        extra = [f"  loop gain K = {rule['loop_gain']:.6g} 1/s" + (" (capped at zeta_h w_h for a 6 dB gain margin)"
                                                                   if rule["capped"] else ""),
                 f"  actuator: K_v = {rule['velocity_gain']:.6g} m/(s V), w_h = {rule['natural_frequency']:.6g} rad/s, "
                 f"zeta_h = {rule['damping_ratio']:.4g}"]
        title = f"PID gains, velocity-gain rule at {bandwidth:g} rad/s (poles on the linearised actuator at rest)"
    else:
        from ehss_design.analysis.closed_loop import analyze_closed_loop

        prov = design.gains("ladrc").provenance
        observer_bandwidth = prov["observer"]["bandwidth"] if args.observer_bandwidth is None else \
            check_bandwidth("--observer-bandwidth", args.observer_bandwidth)
        if args.bandwidth is None and (args.observer_bandwidth is not None
                                       or prov["law"]["bandwidth_from"] != "ladrc.bandwidth"):
            bandwidth = ladrc.DEFAULT_BANDWIDTH_RATIO * observer_bandwidth
        chosen_values = {"ladrc.observer_bandwidth": observer_bandwidth, "ladrc.bandwidth": bandwidth}
        if args.order is not None:
            chosen_values["ladrc.order"] = ladrc.check_order(_integer(args.order), "--order")
        chosen = design.with_values(chosen_values)
        designed = chosen.gains("ladrc")
        structure = designed.provenance["structure"]
        order = structure["order"]
        values = ladrc.used_gains(designed.values, order)
        poles = ladrc.idealised_poles(observer_bandwidth, bandwidth, order)
        loop = analyze_closed_loop(chosen, "ladrc", sampling=())
        slowest = max(z.real for z in loop.eigenvalues)
        dominant = [z for z in loop.eigenvalues if abs(z.real - slowest) <= 1e-9 * abs(slowest) + 1e-12]
        m = loop.margins
        omega_h = ladrc.hydraulic_resonance(design.nominal_model)
        rule = args.observer_bandwidth is None and prov["observer"]["bandwidth_from"] != "ladrc.observer_bandwidth"
        order_rule = structure["order_from"] != "ladrc.order" and args.order is None
        data = {"controller": "ladrc", "order": order, "order_from": "rule" if order_rule else (
                    "--order" if args.order is not None else "ladrc.order"),
                "b0": structure["b0"], "b0_from": structure["b0_from"],
                "bandwidth": bandwidth, "observer_bandwidth": observer_bandwidth,
                "observer_bandwidth_from": "rule" if rule else ("--observer-bandwidth" if args.observer_bandwidth
                                                                 is not None else "ladrc.observer_bandwidth"),
                "hydraulic_resonance": omega_h, "gains": values, "poles": poles,
                "linearised": {"stable": loop.stable, "dominant_poles": dominant,
                               "phase_margin_deg": m.phase_margin_deg, "gain_margin": m.gain_margin,
                               "sensitivity_peak": m.sensitivity_peak}}
        where = (f"{ladrc.OBSERVER_OVER_RESONANCE:g} times it (the default rule: above the resonance)" if rule
                 else f"{observer_bandwidth / omega_h:.3g} times it (given)" if omega_h > 0 else "(given)")
        extra = [f"  order {order} ({'the rule: ' + structure['order_from'] if order_rule else 'given'}), "
                 f"b0 = {structure['b0_from']} = {structure['b0']:.6g}",
                 f"  hydraulic resonance sqrt(-R1) = {omega_h:.6g} rad/s; observer {where}",
                 f"  linearised closed loop: {'stable' if loop.stable else 'UNSTABLE'}, dominant poles "
                 + ", ".join(complex_text(z) for z in dominant)
                 + f"; phase margin {m.phase_margin_deg:.4g} deg, gain margin {m.gain_margin:.4g}, "
                   f"Ms {m.sensitivity_peak:.4g}"]
        title = f"LADRC gains, ESO poles at -{observer_bandwidth:g}, tracking poles at -{bandwidth:g} rad/s"
    lines = [title] + [f"  {k:>11} = {v:.6g}" for k, v in data["gains"].items()]
    lines.append(("  idealised poles (exact estimates, f constant): " if args.controller == "ladrc" else "  poles: ")
                 + ", ".join(complex_text(p) for p in poles))
    return Output(data, "\n".join(lines + extra))


class Check:
    """The ``ehss-design check`` command."""

    COMMAND = ("check",)
    HELP = "stability of an observer's error dynamics for given gains (Routh conditions and roots)"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--observer", choices=_OBSERVERS, default="cfo")
        parser.add_argument("--gains", required=True, metavar="NAME=VALUE,...",
                            help="CFO: l1=..,l2=..,l3=..,filter_gain=..; ESO: le1=..,le2=..,le3=..,le4=..")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.design.observers import CFOGains, ESOGains, check_stability
        from ehss_design.errors import InputError

        values = parse_assignments(args.gains, "--gains")
        cls = CFOGains if args.observer == "cfo" else ESOGains
        if args.observer == "cfo":
            for alias in ("lambda", "lam"):   # the paper's symbol: 0.2's spelling, kept one release
                if alias in values:
                    if "filter_gain" in values:
                        raise InputError("--gains", alias, "give filter_gain or lambda, not both")
                    import warnings

                    warnings.warn(f"--gains {alias}= is deprecated: write filter_gain= (the API's name)",
                                  DeprecationWarning, stacklevel=2)
                    values["filter_gain"] = values.pop(alias)
        names = [n for n in cls.__dataclass_fields__]
        for key in values:
            if key not in names:
                raise InputError("--gains", key, f"unknown {args.observer.upper()} gain (known: {', '.join(names)})")
        missing = [n for n in names if n not in values]
        if missing:
            raise InputError("--gains", args.gains, f"missing {', '.join(missing)}")
        try:
            gains = cls(**{k: values[k] for k in names})
        except InputError as exc:       # name the option: "--gains l1", not the dataclass's "cfo.l1"
            raise InputError(f"--gains {exc.field.rsplit('.', 1)[-1]}", exc.value, exc.reason) from None
        result = check_stability(gains)
        data = result.to_dict()
        lines = [f"{args.observer.upper()} {'stable' if result.stable else 'NOT stable'}"
                 + ("" if result.agree else " (Routh and roots DISAGREE)")]
        for c in result.conditions:
            lines.append(f"  {'ok ' if c['satisfied'] else 'NO '} {c['expression']} = {c['value']:.6g}")
        lines.append("  roots: " + ", ".join(complex_text(r) for r in result.roots))
        return Output(data, "\n".join(lines), status=0 if result.stable else 1)


class Derive:
    """The ``ehss-design derive`` command."""

    COMMAND = ("derive",)
    HELP = "the symbolic derivation: jerk form, characteristic polynomials, Routh conditions, the paper audit"

    @staticmethod
    def add_arguments(parser):
        add_design(parser, "design file (its plant for the numeric jerk coefficients); default: the paper's")
        parser.add_argument("--audit", action="store_true",
                            help="also check the paper's printed equations and numbers (studies.audit; a few seconds)")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.cli.commands import design_from_args
        from ehss_design.design import observers
        from ehss_design.model import symbolic

        design = design_from_args(args)
        form = symbolic.derive_plant()
        data = {
            "plant": {name: getattr(form, name) for name in
                      ("R1", "R2", "phi", "F", "jerk", "natural_frequency", "damping_ratio")},
            "plant_numeric": form.numeric(design.plant),
            "characteristic_polynomials": {o: observers.characteristic_polynomial(o) for o in _OBSERVERS},
            "routh_conditions": {o: observers.stability_conditions(o) for o in _OBSERVERS},
        }
        lines = ["Plant (eq 5, derived):"]
        lines += [f"  {k} = {v}" for k, v in data["plant"].items() if k != "jerk"]
        lines.append("Characteristic polynomials:")
        lines += [f"  {o}: {p}" for o, p in data["characteristic_polynomials"].items()]
        lines.append("Routh conditions (each > 0):")
        for o, conditions in data["routh_conditions"].items():
            lines += [f"  {o}: {c}" for c in conditions]
        if args.audit:
            from ehss_design.studies import audit

            result = audit.audit()
            summary = audit.summary(result)
            data["audit"] = {"summary": summary.to_dict(), "comparisons": [c.to_dict() for c in result.comparisons],
                             "coverage": audit.coverage(result).to_dict()}
            lines.append(f"Paper audit: {summary.total} items, {summary.errors} errors; "
                         + ", ".join(f"{v} {k}" for k, v in summary.others.items())
                         + f" ({summary.needs_run} need the report's Case 2 run)")
            for c in result.comparisons:
                if c.kind == "error":
                    lines.append(f"  error {c.item}: printed {c.printed}; derived {c.derived}")
        return Output(data, "\n".join(lines))


COMMANDS = [Gains, Check, Derive]
