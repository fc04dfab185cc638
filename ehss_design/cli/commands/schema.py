"""``ehss-design schema``: the design-file reference (every table and key), from the loader's own schema."""

from ehss_design.cli.commands import Output, add_json, check_output

__all__ = ["Schema", "COMMANDS"]


class Schema:
    """The ``ehss-design schema`` command."""

    COMMAND = ("schema",)
    HELP = "the design-file reference: every table and key with type, unit, default, range and meaning"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("-o", "--output", metavar="FILE", default=None,
                            help="write the Markdown reference to FILE instead of printing it")
        parser.add_argument("--models", action="store_true",
                            help="the actuator-model reference instead: every registered plant model with its "
                                 "states, parameters and sympy-derived equations (docs/actuator-models.md)")
        add_json(parser)

    @staticmethod
    def run(args):
        from ehss_design.design import schema
        from ehss_design.model.schema import atomic_write_text
        from ehss_design.presentation.reference import design_file_reference

        check_output(args.output, "--output", kind="file")
        if args.models:
            from ehss_design.model import actuators

            text = actuators.models_reference()
            data = {"models": [{"name": m.name, "label": m.label, "states": list(m.state_names),
                                "parameters": [q.name for q in m.parameters]} for m in actuators.models()]}
        else:
            text = design_file_reference()
            data = {"tables": [t.describe() for t in schema()]}
        if args.output:
            atomic_write_text(args.output, text)
            return Output(dict(data, written=args.output), f"wrote {args.output}")
        return Output(data, text.rstrip("\n"))


COMMANDS = [Schema]
