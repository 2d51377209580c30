"""``jerkadm reproduce``: the paper's Fig. 6 and Experiments I-III in simulation (PNGs and claims.json)."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    """Add the ``reproduce`` command to the ``jerkadm`` subparsers ``sub``."""
    p = sub.add_parser("reproduce", help="reproduce Fig. 6 and Experiments I-III; writes PNGs and claims.json")
    p.add_argument("--out", default="out/reproduce", help="output directory (default: out/reproduce)")
    p.add_argument("--seed", type=int, default=0, help="seed of the current noise (default 0)")
    p.add_argument(
        "--plant-config",
        default=None,
        help="a plant config from jerkadm identify: your robot's deadtime, noise, servo and friction",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``jerkadm reproduce``: Fig. 6 and Experiments I-III into ``args.out``; returns 0.

    With ``args.plant_config``, the experiments run on that plant config (from ``jerkadm identify``).
    """
    from jerkadm_env.paper.reproduce import reproduce

    plant = None
    if args.plant_config:
        from ..training.plant_config import read_plant_config

        plant = read_plant_config(args.plant_config)
    reproduce(args.out, seed=args.seed, plant=plant)
    return 0
