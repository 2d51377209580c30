"""The ``jerkadm`` command line.

    jerkadm demo                  controller demo (pure numpy)
"""

from __future__ import annotations

import argparse
import sys


def _cmd_demo(args: argparse.Namespace) -> int:
    from . import demo

    demo.main()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jerkadm", description="Jerk-limited admittance control on a simulated UR3e.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="compare cP, cN and plain admittance on a constant push (no robot)")
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
