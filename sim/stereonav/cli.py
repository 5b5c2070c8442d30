"""The stereonav command line: `stereonav COMMAND ...` (see `stereonav --help`)."""
from __future__ import annotations

import argparse
import sys


def _cmd_demo(args: argparse.Namespace) -> int:
    from stereonav.demo import main as demo_main

    return demo_main()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stereonav", description="stereonav: stereo motion determination of an "
                                "uncooperative target - simulation, Monte Carlo, reports.")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="end-to-end demo of the flight stages (triangulation, cost)")
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
