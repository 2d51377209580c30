"""The ``jerkadm`` command line.

    jerkadm quickstart            the shipped tuner against every baseline; a short training run
    jerkadm train --config FILE   train a tuning policy (SB3) from a YAML config (--resume runs/NAME continues one)
    jerkadm sweep ...             train a config for many seeds, shared by several machines
    jerkadm tune-fixed ...        search the best fixed parameters (Optuna)
    jerkadm evaluate ...          evaluate tuners and baselines on held-out seeds (--suite ood, --preference W ...)
    jerkadm headroom ...          the per-episode oracle against BestFixed, Table 1 and a tuner
    jerkadm reproduce --out DIR   the paper's Fig. 6 and Experiments I-III in simulation
    jerkadm demo                  controller demo (pure numpy, no robot)
    jerkadm video ...             render one episode offscreen to an mp4
    jerkadm deploy ...            run a tuned controller on a UR e-series arm over RTDE (--sim: on the simulator)
    jerkadm identify ...          measure deadtime, noise, gravity model, servo bandwidth and friction of a robot (--sim)

A user mistake (a missing file, an unknown env id or config key, env
kwargs the env rejects, a storage without its driver) ends as one line on
stderr, ``jerkadm <subcommand>: error: ...``, and exit code 2; ``--debug``,
anywhere on the command line, shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys

from .errors import DEBUG_FLAG, USAGE_EXIT, USER_OS_ERRORS, CliParser, UsageError, check_storage, one_line, positive_int


def _cmd_demo(args: argparse.Namespace) -> int:
    from jerkadm_env import demo

    demo.main()
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from jerkadm_env.reproduce import reproduce

    plant = None
    if args.plant_config:
        from .identify import read_plant_config

        plant = read_plant_config(args.plant_config)
    reproduce(args.out, seed=args.seed, plant=plant)
    return 0


def _cmd_quickstart(args: argparse.Namespace) -> int:
    from .quickstart import quickstart

    quickstart(args.out, timesteps=args.timesteps, episodes=args.episodes, seed=args.seed)
    return 0


def _cmd_tune_fixed(args: argparse.Namespace) -> int:
    import json

    from .baselines import tune_fixed
    from .validate import check_env_config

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


def _cmd_video(args: argparse.Namespace) -> int:
    from .video import ensure_offscreen_backend

    ensure_offscreen_backend()  # before anything imports MuJoCo
    from .validate import json_dict
    from .video import record_episode

    kwargs = json_dict(args.env_kwargs, "--env-kwargs") if args.env_kwargs is not None else None
    res = record_episode(
        args.out,
        policy=args.policy,
        params=args.params,
        env_id=args.env,
        seed=args.seed,
        fps=args.fps,
        seconds=args.seconds,
        env_kwargs=kwargs,
    )
    end = f", ended by {res.termination_reason}" if res.termination_reason else ""
    print(f"wrote {res.path}: {res.frames} frames at {res.fps:g} fps, {res.seconds:.2f} s of the episode{end}")
    return 0


#: Subcommands whose own argument parser takes the rest of the command line.
PASSTHROUGH = {
    "train": "agents.train",
    "evaluate": "agents.evaluate",
    "sweep": "agents.sweep",
    "headroom": "agents.headroom",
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
)


def build_parser() -> argparse.ArgumentParser:
    parser = CliParser(
        prog="jerkadm",
        description="Jerk-limited admittance control on a simulated UR3e.",
        epilog=f"{DEBUG_FLAG}: show the traceback of an error (anywhere on the command line)",
    )
    parser.add_argument(DEBUG_FLAG, action="store_true", help="show the traceback of an error instead of one line")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser(
        "quickstart",
        help="the shipped tuner against every baseline, then a short training run as proof that training works (~3 min)",
    )
    p.add_argument("--out", default="runs/quickstart", help="run directory (default runs/quickstart)")
    p.add_argument(
        "--timesteps",
        type=positive_int,
        default=None,
        help="env steps of the short training run (default 40000)",
    )
    p.add_argument("--episodes", type=positive_int, default=20, help="held-out evaluation episodes (default 20)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_cmd_quickstart)
    sub.add_parser("train", help="train a tuning policy from a YAML config (jerkadm train --help)")
    sub.add_parser("evaluate", help="evaluate runs and baselines on the held-out seeds (jerkadm evaluate --help)")
    sub.add_parser(
        "headroom",
        help="per-episode oracle (Optuna per held-out seed) against BestFixed, Table 1 and a tuner (jerkadm headroom --help)",
    )
    sub.add_parser(
        "sweep",
        help="train a config for many seeds, shared by machines through an Optuna storage (jerkadm sweep --help)",
    )
    from . import baselines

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
    p.set_defaults(func=_cmd_tune_fixed)
    p = sub.add_parser("demo", help="compare cP, cN and plain admittance on a constant push (no robot)")
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser("reproduce", help="reproduce Fig. 6 and Experiments I-III; writes PNGs and claims.json")
    p.add_argument("--out", default="out/reproduce", help="output directory (default: out/reproduce)")
    p.add_argument("--seed", type=int, default=0, help="seed of the current noise (default 0)")
    p.add_argument(
        "--plant-config",
        default=None,
        help="a plant config from jerkadm identify: your robot's deadtime, noise, servo and friction",
    )
    p.set_defaults(func=_cmd_reproduce)
    p = sub.add_parser(
        "video", help="render one episode offscreen to an mp4, with the live limiter parameters and f_hat_c beside it"
    )
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--policy", help="a training run directory (it holds pickles: only runs you trust)")
    who.add_argument("--params", help="constant parameters: table1, simplejerk, linear or a tune-fixed result JSON")
    p.add_argument("--env", default=None, help="env id (default: the run's env, else jerkadm/PoleContact-v0)")
    p.add_argument("--seed", type=int, default=0, help="the episode's seed (default 0)")
    p.add_argument("--out", default="episode.mp4", help="the mp4 to write (default episode.mp4)")
    p.add_argument("--fps", type=float, default=None, help="frames per simulated second, --params only (default 25)")
    p.add_argument("--seconds", type=float, default=None, help="cut the episode to this many simulated seconds")
    p.add_argument("--env-kwargs", default=None, help="JSON dict of env keyword arguments")
    p.set_defaults(func=_cmd_video)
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
