"""The ``jerkadm`` command line.

    jerkadm demo                  controller demo (pure numpy)
    jerkadm reproduce --out DIR   the paper's Fig. 6 and Experiments I-III in simulation
"""

from __future__ import annotations

import argparse
import sys


def _cmd_demo(args: argparse.Namespace) -> int:
    from . import demo

    demo.main()
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    doc = reproduce(args.out, seed=args.seed)
    return 0 if doc["claims"] else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jerkadm", description="Jerk-limited admittance control on a simulated UR3e.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="compare cP, cN and plain admittance on a constant push (no robot)")
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser("reproduce", help="reproduce Fig. 6 and Experiments I-III; writes PNGs and claims.json")
    p.add_argument("--out", default="out/reproduce", help="output directory (default: out/reproduce)")
    p.add_argument("--seed", type=int, default=0, help="seed of the current noise (default 0)")
    p.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
