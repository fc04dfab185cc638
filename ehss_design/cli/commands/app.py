"""``ehss-design app``: the interactive design page, served on this machine."""

from ehss_design.cli.commands import add_design, add_json

__all__ = ["App", "COMMANDS"]


class App:
    """The ``ehss-design app`` command."""

    COMMAND = ("app",)
    HELP = ("the interactive design page: move a bandwidth, see the Bode and Nyquist plots, the poles, the "
            "nonlinear responses and the requirements change (a local web page; Ctrl-C stops it)")

    @staticmethod
    def add_arguments(parser):
        add_design(parser, "design file to start from (default: the paper's design)")
        parser.add_argument("--port", default="5006", metavar="P", help="TCP port of the page (default 5006)")
        parser.add_argument("--host", default="127.0.0.1", metavar="H",
                            help="address to listen on (default 127.0.0.1: this machine only; the page has no "
                                 "authentication and its buttons write files)")
        parser.add_argument("--no-browser", action="store_true", help="do not open the page in a browser")
        add_json(parser)

    @staticmethod
    def run(args):
        import importlib.util

        from ehss_design.cli.commands import design_from_args
        from ehss_design.errors import ComputationError, InputError
        from ehss_design.presentation.app.session import check_port

        port = check_port("--port", args.port)
        if not args.host.strip():
            raise InputError("--host", args.host, "must be an address such as 127.0.0.1")
        if importlib.util.find_spec("bokeh") is None:
            raise ComputationError("the page needs Bokeh: pip install \"ehss-design[app]\"")
        design = design_from_args(args)
        from ehss_design.presentation.app import serve

        serve(design, host=args.host.strip(), port=port, open_browser=not args.no_browser)
        return None


COMMANDS = [App]
