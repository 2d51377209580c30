"""Benchmark of the tuning env against raw MuJoCo; prints JSON.

Figures, all measured in the same run:
- ``env_steps_per_s`` and ``control_ticks_per_s`` of ``jerkadm/<id>``
  (random actions, resets included);
- ``raw_substeps_per_s``: ``mujoco.mj_step`` on the env's own model, in
  calls of ``n_substeps`` (the physics of one control tick);
- ``ratio``: physics substeps per second inside the env / raw substeps per
  second (1.0 would mean the env costs nothing beyond its physics);
- the same ratio for Gymnasium's Hopper-v5 (frame_skip 4), for scale.

Target (issue 4): ratio >= 0.5. Best of ``--repeats``.

    python scripts/bench_env.py [--env jerkadm/PoleContact-v0] [--steps 400] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import mujoco
import numpy as np

import jerkadm_env  # noqa: F401


def bench_env(env_id: str, steps: int) -> tuple[float, int, int]:
    env = gym.make(env_id, disable_env_checker=True)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    elapsed = time.perf_counter() - t0
    base = env.unwrapped
    ticks = getattr(base, "ticks_per_step", None) or base.frame_skip
    substeps = getattr(getattr(base, "_exp", None), "plant", None)
    n_sub = substeps.n_substeps if substeps is not None else 1
    env.close()
    return steps / elapsed, ticks, n_sub


def bench_raw(model: mujoco.MjModel, n_sub: int, calls: int) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    t0 = time.perf_counter()
    for _ in range(calls):
        mujoco.mj_step(model, data, n_sub)
    return calls * n_sub / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="jerkadm/PoleContact-v0")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-hopper", action="store_true")
    args = parser.parse_args()

    env = gym.make(args.env, disable_env_checker=True)
    env.reset(seed=0)
    model = env.unwrapped.model
    env.close()
    best_env, best_raw = 0.0, 0.0
    ticks = n_sub = 0
    for _ in range(args.repeats):
        sps, ticks, n_sub = bench_env(args.env, args.steps)
        best_env = max(best_env, sps)
        best_raw = max(best_raw, bench_raw(model, n_sub, args.steps * ticks))
    res = {
        "env": args.env,
        "env_steps_per_s": round(best_env, 1),
        "control_ticks_per_s": round(best_env * ticks, 1),
        "ticks_per_step": ticks,
        "substeps_per_tick": n_sub,
        "env_substeps_per_s": round(best_env * ticks * n_sub, 1),
        "raw_substeps_per_s": round(best_raw, 1),
        "ratio": round(best_env * ticks * n_sub / best_raw, 3),
        "target_ratio": 0.5,
    }
    if not args.no_hopper:
        h_best, h_raw = 0.0, 0.0
        hop = gym.make("Hopper-v5", disable_env_checker=True)
        hop.reset(seed=0)
        hmodel, frame_skip = hop.unwrapped.model, hop.unwrapped.frame_skip
        hop.close()
        for _ in range(args.repeats):
            h_best = max(h_best, bench_env("Hopper-v5", args.steps * 10)[0])
            h_raw = max(h_raw, bench_raw(hmodel, 1, args.steps * 10 * frame_skip))
        res["hopper_v5_ratio"] = round(h_best * frame_skip / h_raw, 3)
    res["meets_target"] = res["ratio"] >= 0.5
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    np.random.seed(0)
    main()
