"""``jerkadm demo``: cP, cN and plain admittance on a constant push (the controller alone, no robot)."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    """Add the ``demo`` command to the ``jerkadm`` subparsers ``sub``."""
    p = sub.add_parser("demo", help="compare cP, cN and plain admittance on a constant push (no robot)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``jerkadm demo``: cP, cN and plain admittance on a constant push (no robot); returns 0."""
    from jerkadm_env.paper import demo

    demo.main()
    return 0
