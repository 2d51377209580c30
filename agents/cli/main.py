"""The ``jerkadm`` command line.

    jerkadm quickstart            the shipped tuner against every baseline; a short training run
    jerkadm train --config FILE   train a tuning policy (SB3) from a YAML config (--resume runs/NAME continues one)
    jerkadm distill ...           one general tuner from task tuners (policy distillation, DAgger)
    jerkadm sweep ...             train a config for many seeds, shared by several machines
    jerkadm tune-fixed ...        search the best fixed parameters (Optuna)
    jerkadm evaluate ...          evaluate tuners and baselines on held-out seeds (--suite ood, --preference W ...)
    jerkadm headroom ...          the per-episode oracle against BestFixed, Table 1 and a tuner
    jerkadm reproduce --out DIR   the paper's Fig. 6 and Experiments I-III in simulation
    jerkadm demo                  controller demo (pure numpy, no robot)
    jerkadm video ...             render one episode offscreen to an mp4
    jerkadm deploy ...            run a tuned controller on a UR e-series arm over RTDE (--sim: on the simulator)
    jerkadm identify ...          measure deadtime, noise, gravity model, servo bandwidth and friction of a robot (--sim)

Each subcommand is a module of this package (or of its own room: deploy, identify) with
``add_parser(sub)`` and ``run(args)``; train, evaluate, sweep and headroom parse their own
arguments (``PASSTHROUGH``).

A user mistake (a missing file, an unknown env id or config key, env
kwargs the env rejects, a storage without its driver) ends as one line on
stderr, ``jerkadm <subcommand>: error: ...``, and exit code 2; ``--debug``,
anywhere on the command line, shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys

from ..common.errors import DEBUG_FLAG, USAGE_EXIT, USER_OS_ERRORS, CliParser, UsageError, one_line
from . import demo, quickstart, reproduce, tune_fixed, video

#: Subcommands whose own argument parser takes the rest of the command line.
PASSTHROUGH = {
    "train": "agents.training.train",
    "evaluate": "agents.evaluation.evaluate",
    "sweep": "agents.search.sweep",
    "headroom": "agents.search.headroom",
    "distill": "agents.training.distill",
}
#: Every subcommand (the prefix of its error lines).
COMMANDS = (
    "quickstart",
    "train",
    "evaluate",
    "tune-fixed",
    "demo",
    "reproduce",
    "video",
    "sweep",
    "deploy",
    "identify",
    "headroom",
    "distill",
)


def build_parser() -> argparse.ArgumentParser:
    """The ``jerkadm`` argument parser, with every command."""
    parser = CliParser(
        prog="jerkadm",
        description="Jerk-limited admittance control on a simulated UR3e.",
        epilog=f"{DEBUG_FLAG}: show the traceback of an error (anywhere on the command line)",
    )
    parser.add_argument(DEBUG_FLAG, action="store_true", help="show the traceback of an error instead of one line")
    sub = parser.add_subparsers(dest="command", required=True)
    quickstart.add_parser(sub)
    sub.add_parser("train", help="train a tuning policy from a YAML config (jerkadm train --help)")
    sub.add_parser("evaluate", help="evaluate runs and baselines on the held-out seeds (jerkadm evaluate --help)")
    sub.add_parser(
        "headroom",
        help="per-episode oracle (Optuna per held-out seed) against BestFixed, Table 1 and a tuner (jerkadm headroom --help)",
    )
    sub.add_parser("distill", help="one general tuner from task tuners, by DAgger (jerkadm distill --help)")
    sub.add_parser(
        "sweep",
        help="train a config for many seeds, shared by machines through an Optuna storage (jerkadm sweep --help)",
    )
    for command in (tune_fixed, demo, reproduce, video):
        command.add_parser(sub)
    from . import deploy, identify

    deploy.add_parser(sub)
    identify.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; return its exit code (USAGE_EXIT for a user mistake)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = DEBUG_FLAG in argv
    argv = [a for a in argv if a != DEBUG_FLAG]
    command = argv[0] if argv and not argv[0].startswith("-") else None
    try:
        if command in PASSTHROUGH:
            import importlib

            return int(importlib.import_module(PASSTHROUGH[command]).main(argv[1:]) or 0)
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except (UsageError, *USER_OS_ERRORS) as exc:
        if debug:
            raise
        prog = f"jerkadm {command}" if command in COMMANDS else "jerkadm"
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return USAGE_EXIT


if __name__ == "__main__":
    sys.exit(main())
