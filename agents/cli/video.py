"""``jerkadm video``: one episode rendered offscreen to an mp4, the live limiter parameters beside it."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    """Add the ``video`` command to the ``jerkadm`` subparsers ``sub``."""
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``jerkadm video``: render one episode offscreen to ``args.out``, say what was written; returns 0."""
    from ..evaluation.video import ensure_offscreen_backend

    ensure_offscreen_backend()  # before anything imports MuJoCo
    from ..evaluation.video import record_episode
    from ..training.validate import json_dict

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
