"""The ``jerkadm`` command line.

    jerkadm quickstart            train a small tuner and compare it with every baseline
    jerkadm train --config FILE   train a tuning policy (SB3) from a YAML config (--resume runs/NAME continues one)
    jerkadm sweep ...             train a config for many seeds, shared by several machines
    jerkadm tune-fixed ...        search the best fixed parameters (Optuna)
    jerkadm evaluate ...          evaluate tuners and baselines on held-out seeds
    jerkadm reproduce --out DIR   the paper's Fig. 6 and Experiments I-III in simulation
    jerkadm demo                  controller demo (pure numpy, no robot)
"""

from __future__ import annotations

import argparse
import sys


def _cmd_demo(args: argparse.Namespace) -> int:
    from jerkadm_env import demo

    demo.main()
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from jerkadm_env.reproduce import reproduce

    reproduce(args.out, seed=args.seed)
    return 0


def _cmd_quickstart(args: argparse.Namespace) -> int:
    from .quickstart import quickstart

    quickstart(args.out, timesteps=args.timesteps, episodes=args.episodes, seed=args.seed)
    return 0


def _cmd_tune_fixed(args: argparse.Namespace) -> int:
    import json

    from .baselines import tune_fixed

    res = tune_fixed(args.env, args.budget, episodes_per_trial=args.episodes_per_trial, seed=args.seed,
                     storage=args.storage, study_name=args.study_name, out=args.out, n_workers=args.workers,
                     env_kwargs=json.loads(args.env_kwargs), batch=args.batch,
                     heartbeat_interval=args.heartbeat_interval, grace_period=args.grace_period)
    print(json.dumps({k: res[k] for k in ("action", "limiter", "train_return", "trials", "env_steps", "storage")}, indent=2))
    return 0


#: Subcommands whose own argument parser takes the rest of the command line.
PASSTHROUGH = {"train": "agents.train", "evaluate": "agents.evaluate", "sweep": "agents.sweep"}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jerkadm", description="Jerk-limited admittance control on a simulated UR3e.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("quickstart", help="train a small tuner, evaluate it against every baseline (a few minutes)")
    p.add_argument("--out", default="runs/quickstart", help="run directory (default runs/quickstart)")
    p.add_argument("--timesteps", type=int, default=None, help="env steps of training and of the BestFixed search (default 40000)")
    p.add_argument("--episodes", type=int, default=20, help="held-out evaluation episodes (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_cmd_quickstart)
    sub.add_parser("train", help="train a tuning policy from a YAML config (jerkadm train --help)")
    sub.add_parser("evaluate", help="evaluate runs and baselines on the held-out seeds (jerkadm evaluate --help)")
    sub.add_parser("sweep", help="train a config for many seeds, shared by machines through an Optuna storage (jerkadm sweep --help)")
    from . import baselines

    p = sub.add_parser("tune-fixed", help="search the best fixed limiter parameters with Optuna")
    p.add_argument("--env", default="jerkadm/PoleContact-v0")
    p.add_argument("--budget", type=int, default=20000, help="env steps for the whole search (match the RL run)")
    p.add_argument("--episodes-per-trial", type=int, default=baselines.DEFAULT_EPISODES_PER_TRIAL, help="episodes averaged per trial (default %(default)s)")
    p.add_argument("--batch", type=int, default=baselines.DEFAULT_BATCH, help="trials a worker plays at once in one vector env (default %(default)s)")
    p.add_argument("--env-kwargs", default="{}", help="JSON object of env keyword arguments")
    p.add_argument("--heartbeat-interval", type=int, default=baselines.HEARTBEAT_INTERVAL, help="s between a worker's heartbeats (default %(default)s)")
    p.add_argument("--grace-period", type=int, default=baselines.GRACE_PERIOD, help="s without a heartbeat before a worker's trials are failed and retried (default %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--storage", default=None, help="Optuna RDB URL (default: an SQLite file beside --out); an existing study of the same name is resumed and its env steps count against --budget")
    p.add_argument("--study-name", default=None)
    p.add_argument("--workers", type=int, default=1, help="parallel search processes sharing the storage")
    p.add_argument("--out", default="runs/best_fixed.json")
    p.set_defaults(func=_cmd_tune_fixed)
    p = sub.add_parser("demo", help="compare cP, cN and plain admittance on a constant push (no robot)")
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser("reproduce", help="reproduce Fig. 6 and Experiments I-III; writes PNGs and claims.json")
    p.add_argument("--out", default="out/reproduce", help="output directory (default: out/reproduce)")
    p.add_argument("--seed", type=int, default=0, help="seed of the current noise (default 0)")
    p.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in PASSTHROUGH:
        import importlib

        return int(importlib.import_module(PASSTHROUGH[argv[0]]).main(argv[1:]) or 0)
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
