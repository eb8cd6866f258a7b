"""The ``biobiped`` command line: the study, bag tools, and model information.

    biobiped model [--config FILE] [--set KEY=VALUE ...] [--mjcf OUT.xml]
    biobiped hop ...            (the paper's study: not yet available, issue 6)
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="biobiped", description="BioBiped stack command line")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("model", help="print the plant model and its standing equilibria", add_help=False)
    sub.add_parser("hop", help="the paper's hopping study (not yet available)", add_help=False)
    args, rest = parser.parse_known_args(argv)
    if args.command == "model":
        from biobiped_sim.model_info import main as model_main  # noqa: PLC0415

        return model_main(rest)
    if args.command == "hop":
        print("biobiped hop: not yet available — the hopping study lands with issue 6.")
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
