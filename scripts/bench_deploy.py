"""Timing of ``jerkadm deploy --sim``: real-time pacing for 10 s with a PPO policy in the loop.

    python scripts/bench_deploy.py [--policy runs/NAME] [--seconds 10] [--out results/bench_deploy.json]

Both ``--tuner-timing`` modes, one after the other.

Runs the deploy path (RTDEPlant over the simulated robot, the loop, the
safety envelope, the tuner every 50 ticks) on the real clock and reports
the compute time of a tick (from the start of its RTDE cycle to its
``advance``: reads, force estimate, controller, envelope, speedJ), the busy
time of a cycle (to ``waitPeriod``: on a window's last cycle it adds the
tuner's observation and inference, which run after that speedJ), each
p50/p99/max, the overruns of the 2 ms cycle (busy > T), and the policy's
inference and observation times alone. The
simulated physics runs inside ``waitPeriod`` (on a robot it runs in the
controller box), so it is not compute time.

Without ``--policy`` it trains a PPO run of a few env steps with
``configs/ppo_pole.yaml``'s network (64x64 MLP, VecNormalize): inference costs
the same whatever the weights.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

#: Target of the issue: p99 of a tick's compute below this, ms (of the 2 ms cycle).
TARGET_P99_MS = 1.0
#: The two ways deploy runs the tuner (--tuner-timing).
TUNER_TIMINGS = ("slack", "lagged")
#: Env steps of the stand-in PPO run (only its network's shape matters here).
STAND_IN_TIMESTEPS = 64


def stand_in_run(runs_dir: str) -> str:
    """A PPO run of the shipped pole config's network, trained for a few steps."""
    import yaml

    from agents.training.train import TrainConfig, train

    with open(os.path.join(os.path.dirname(__file__), "..", "configs", "ppo_pole.yaml")) as fh:
        doc = yaml.safe_load(fh)
    cfg = TrainConfig(
        env_id=doc["env_id"],
        n_envs=1,
        total_timesteps=STAND_IN_TIMESTEPS,
        policy_kwargs=doc["policy_kwargs"],
        algo_kwargs={"n_steps": STAND_IN_TIMESTEPS, "batch_size": 32},
        eval_freq=0,
        progress_bar=False,
        runs_dir=runs_dir,
        name="bench_ppo",
    )
    return train(cfg, verbose=0)


def bench(run: str, seconds: float, timing: str, tmp: str) -> dict:
    """One --sim deploy of ``seconds`` with ``--tuner-timing timing``; its figures."""
    from agents.cli import build_parser
    from agents.deploy import run as deploy

    log = os.path.join(tmp, f"bench_{timing}.npz")
    parsed = build_parser().parse_args(
        ["deploy", "--sim", "--policy", run, "--duration", str(seconds), "--tuner-timing", timing, "--log", log]
    )
    code = deploy.command(parsed)
    data = np.load(log)
    meta = json.loads(str(data["meta"]))
    busy = data["busy_s"] * 1e3
    slack_cycles = busy[np.asarray(data["busy_s"]) > np.asarray(data["compute_s"])]  # cycles that ran tuner work
    return {
        "exit_code": code,
        "status": meta["status"],
        "timing": meta["timing"],
        "tuner_cycle_busy_ms": {"p50": float(np.percentile(slack_cycles, 50)), "max": float(np.max(slack_cycles))}
        if len(slack_cycles)
        else None,
        "cycles_busy_over_1ms_fraction": float(np.mean(busy > TARGET_P99_MS)),
        "tick_compute_p99_meets_target": meta["timing"]["compute_p99_ms"] < TARGET_P99_MS,
        "cycle_busy_p99_meets_target": meta["timing"]["busy_p99_ms"] < TARGET_P99_MS,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=None, help="a training run (default: a stand-in PPO run)")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--out", default="results/bench_deploy.json")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        run = args.policy or stand_in_run(tmp)
        modes = {timing: bench(run, args.seconds, timing, tmp) for timing in TUNER_TIMINGS}
    doc = {
        "what": "jerkadm deploy --sim, real-time pacing, PPO (64x64 MLP, VecNormalize) every 50 ticks; "
        "tick compute = cycle start to advance (speedJ sent); cycle busy = to waitPeriod (with tuner work)",
        "seconds": args.seconds,
        "target_p99_ms": TARGET_P99_MS,
        "tuner_timing": modes,
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(doc, fh, indent=2)
    print(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
