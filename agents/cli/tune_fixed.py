"""``jerkadm tune-fixed``: search the best fixed limiter parameters (BestFixed) with Optuna."""

from __future__ import annotations

import argparse

from ..common.errors import check_storage, positive_int


def add_parser(sub) -> None:
    """Add the ``tune-fixed`` command to the ``jerkadm`` subparsers ``sub``."""
    from ..search import best_fixed as baselines

    p = sub.add_parser("tune-fixed", help="search the best fixed limiter parameters with Optuna")
    p.add_argument("--env", default="jerkadm/PoleContact-v0")
    p.add_argument(
        "--budget", type=positive_int, default=20000, help="env steps for the whole search (match the RL run)"
    )
    p.add_argument(
        "--episodes-per-trial",
        type=positive_int,
        default=baselines.DEFAULT_EPISODES_PER_TRIAL,
        help="episodes averaged per trial (default %(default)s)",
    )
    p.add_argument(
        "--batch",
        type=positive_int,
        default=baselines.DEFAULT_BATCH,
        help="trials a worker plays at once in one vector env (default %(default)s)",
    )
    p.add_argument("--env-kwargs", default="{}", help="JSON object of env keyword arguments")
    p.add_argument(
        "--heartbeat-interval",
        type=positive_int,
        default=baselines.HEARTBEAT_INTERVAL,
        help="s between a worker's heartbeats (default %(default)s)",
    )
    p.add_argument(
        "--grace-period",
        type=positive_int,
        default=baselines.GRACE_PERIOD,
        help="s without a heartbeat before a worker's trials are failed and retried (default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--storage",
        default=None,
        help="Optuna RDB URL (default: an SQLite file beside --out); an existing study of the same name is resumed and its env steps count against --budget",
    )
    p.add_argument("--study-name", default=None)
    p.add_argument("--workers", type=positive_int, default=1, help="parallel search processes sharing the storage")
    p.add_argument("--out", default="runs/best_fixed.json")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``jerkadm tune-fixed``: the BestFixed search with Optuna; prints its result as JSON and returns 0."""
    import json

    from ..search.best_fixed import tune_fixed
    from ..training.validate import check_env_config

    check_storage(args.storage)
    check_env_config(args.env)
    res = tune_fixed(
        args.env,
        args.budget,
        episodes_per_trial=args.episodes_per_trial,
        seed=args.seed,
        storage=args.storage,
        study_name=args.study_name,
        out=args.out,
        n_workers=args.workers,
        env_kwargs=json.loads(args.env_kwargs),
        batch=args.batch,
        heartbeat_interval=args.heartbeat_interval,
        grace_period=args.grace_period,
    )
    print(
        json.dumps(
            {k: res[k] for k in ("action", "limiter", "train_return", "trials", "env_steps", "storage")}, indent=2
        )
    )
    return 0
