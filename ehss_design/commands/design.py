"""``ehss-design gains``: observer gains from a bandwidth."""

from ..observers import design_gains, OBSERVERS
from ..params import PATTERNS
from . import Output, add_json, add_params


class Gains:
    COMMAND = ("gains",)
    HELP = "observer gains from a bandwidth (pole placement)"

    @staticmethod
    def add_arguments(parser):
        parser.add_argument("--observer", choices=OBSERVERS, default="cfo")
        parser.add_argument("--bandwidth", default="450", metavar="OMEGA",
                            help="observer bandwidth omega [rad/s] (default 450)")
        parser.add_argument("--pattern", choices=PATTERNS, default="paper")
        add_params(parser)
        add_json(parser)

    @staticmethod
    def run(args):
        gains = design_gains(args.observer, args.bandwidth, args.pattern)
        data = {"observer": args.observer, "bandwidth": float(args.bandwidth),
                "pattern": args.pattern, "gains": gains.to_dict()}
        text = "\n".join(f"{k:>7} = {v:.6g}" for k, v in gains.to_dict().items())
        return Output(data, text)


COMMANDS = [Gains]
