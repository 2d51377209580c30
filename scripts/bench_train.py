"""Benchmark of ``jerkadm train``'s throughput against its own vector env's; prints JSON.

On the config's env (default ``configs/shipped_pole.yaml``: PPO on ``jerkadm/PoleContact-v0``,
16 robots in the native vector env), all in one process, with the machine's load average
(1, 5, 15 min) before and after each figure, since the machines this runs on are shared:

- ``vector_env``: env steps per second (one robot's step = one) of the vector env alone, the
  very one ``jerkadm train`` builds (same N, same threads, same kwargs), random actions,
  NEXT_STEP autoresets included;
- ``train``: env steps per second of :func:`agents.training.train.train` over a short run
  (``--total-timesteps``), timed around the algorithm's ``learn`` (SB3's own fps figure: no
  imports, env or model construction, no final saves), and the whole call's wall time beside it;
- ``ratio``: ``train`` over ``vector_env``, the share of the env's speed that training keeps;
- ``breakdown``: one PPO iteration (``n_steps`` x N env steps, then the update) of the same
  stack, averaged over ``--iterations`` after a warm-up one: the env step as SB3 sees it
  (VecNormalize over VecMonitor over the adapter over the vector env), layer by layer; the
  policy forward during the rollout; the rest of the rollout (SB3's buffer and tensors); and
  PPO's ``train()`` update, also at other torch thread counts (``update_s_by_torch_threads``);
- ``adapter_split_infos_ms``: the adapter turning one step's vector info into N dicts.

Each speed is given for every repeat, with the best (the code's cost where the machine let it
run) and the median.

    python scripts/bench_train.py [--config configs/shipped_pole.yaml] [--env-steps 2048]
        [--total-timesteps 8192] [--iterations 4] [--repeats 2] [--out results/bench_train.json]
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)  # the checkout's agents/ and jerkadm_env/, wherever this runs from

from agents.common.provenance import git_commit  # noqa: E402

DEFAULT_CONFIG = os.path.join("configs", "shipped_pole.yaml")
DEFAULT_OUT = os.path.join("results", "bench_train.json")
#: Env steps (one robot's step each) of the bare vector env per repeat.
DEFAULT_ENV_STEPS = 2048
#: Env steps of the short ``jerkadm train`` run: 8 PPO iterations of 64 steps x 16 robots.
DEFAULT_TOTAL_TIMESTEPS = 8192
#: PPO iterations timed in the breakdown, after one warm-up iteration.
DEFAULT_ITERATIONS = 4
DEFAULT_REPEATS = 2
#: Seed of the random actions of the bare vector env.
ACTION_SEED = 0
#: Untimed vector env steps first (numba compiles or loads its cache on first use).
WARMUP_BATCHES = 2
#: Calls timed for the adapter's info split (one call per env step).
SPLIT_INFO_CALLS = 200
#: Decimals kept: seconds, milliseconds, rates.
S_DIGITS, MS_DIGITS, RATE_DIGITS = 4, 3, 1


def load() -> list[float]:
    """The machine's load average over 1, 5 and 15 minutes."""
    return [round(x, 2) for x in os.getloadavg()]


def speeds(rates: list[float]) -> dict[str, Any]:
    """Every repeat's rate (per s), the best and the median."""
    return {
        "repeats": [round(r, RATE_DIGITS) for r in rates],
        "best": round(max(rates), RATE_DIGITS),
        "median": round(statistics.median(rates), RATE_DIGITS),
    }


def bench_config(path: str, total_timesteps: int, runs_dir: str):
    """The config at ``path`` as a short, quiet run: no evaluations, no progress bar."""
    from agents.training.config import load_config

    cfg = load_config(path, total_timesteps=total_timesteps)
    return dataclasses.replace(cfg, eval_freq=0, progress_bar=False, runs_dir=runs_dir)


def inner_vector_env(venv):
    """The Gymnasium vector env under ``make_train_env``'s stack (VecMonitor, then the adapter)."""
    return venv.unwrapped.venv


# ------------------------------------------------------------------ (a) the vector env alone
def vector_env_steps_per_s(cfg, env_steps: int) -> tuple[float, dict[str, Any]]:
    """Env steps per second of the vector env ``jerkadm train`` builds, random actions, autoresets included."""
    from agents.training.train import make_train_env

    venv = make_train_env(cfg)
    vec = inner_vector_env(venv)
    vec.reset(seed=cfg.seed)
    rng = np.random.default_rng(ACTION_SEED)
    space = vec.single_action_space
    batches = max(env_steps // vec.num_envs, 1)
    shape = (WARMUP_BATCHES + batches, vec.num_envs, *space.shape)
    actions = rng.uniform(space.low, space.high, shape).astype(space.dtype)
    for a in actions[:WARMUP_BATCHES]:
        vec.step(a)
    t0 = time.perf_counter()
    for a in actions[WARMUP_BATCHES:]:
        vec.step(a)
    elapsed = time.perf_counter() - t0
    about = {"num_envs": vec.num_envs, "num_threads": getattr(vec.unwrapped, "num_threads", None)}
    venv.close()
    return batches * vec.num_envs / elapsed, about


# ------------------------------------------------------------------ (b) jerkadm train
@contextlib.contextmanager
def timed_learn(algo_cls, into: list[float]) -> Iterator[None]:
    """Record the wall time (s) of each ``algo_cls.learn`` call made inside the block."""
    original = algo_cls.learn

    def learn(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            into.append(time.perf_counter() - t0)

    algo_cls.learn = learn
    try:
        yield
    finally:
        algo_cls.learn = original


def train_steps_per_s(cfg) -> tuple[float, float]:
    """Env steps per second of :func:`agents.training.train.train` over ``cfg``'s run, timed around
    ``learn``; and the whole call's wall time (s)."""
    from agents.training.config import algorithm_class
    from agents.training.train import train

    learn_s: list[float] = []
    t0 = time.perf_counter()
    with timed_learn(algorithm_class(cfg.algo), learn_s):
        train(dataclasses.replace(cfg, name=f"bench_{time.time_ns()}"), verbose=0)
    whole = time.perf_counter() - t0
    return cfg.total_timesteps / learn_s[-1], whole


# ------------------------------------------------------------------ (c) one PPO iteration
class Timers:
    """Wall time and calls of methods wrapped on their instances."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def wrap(self, obj: Any, method: str, key: str) -> None:
        original: Callable = getattr(obj, method)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[key] += time.perf_counter() - t0
                self.calls[key] += 1

        setattr(obj, method, timed)

    def clear(self) -> None:
        self.seconds.clear()
        self.calls.clear()


def build_model(cfg, torch_threads: int):
    """VecNormalize over the training env and the config's algorithm, as :func:`train` builds them."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.training.config import algorithm_class, policy_kwargs
    from agents.training.train import make_train_env

    torch.set_num_threads(torch_threads)
    venv = make_train_env(cfg)
    if cfg.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
    model = algorithm_class(cfg.algo)(
        cfg.policy,
        venv,
        seed=cfg.seed,
        verbose=0,
        policy_kwargs=policy_kwargs(cfg),  # as jerkadm train builds it
        device="cpu",
        **cfg.algo_kwargs,  # PPO takes them as they are (the breakdown is of PPO)
    )
    return model, venv


def breakdown(cfg, iterations: int, other_threads: list[int]) -> dict[str, Any]:
    """Seconds per PPO iteration, by part, averaged over ``iterations`` after a warm-up one."""
    import torch

    from agents.training.config import TORCH_THREADS

    if cfg.algo != "ppo":
        raise SystemExit(f"the breakdown is of PPO's iteration; the config's algo is {cfg.algo!r}")
    model, venv = build_model(cfg, TORCH_THREADS)
    per_iteration = model.n_steps * model.n_envs
    model.learn(per_iteration)  # warm-up: the first reset, numba and torch first calls
    t = Timers()
    t.wrap(model, "collect_rollouts", "rollout")
    t.wrap(model, "train", "update")
    t.wrap(model.policy, "forward", "policy_forward")
    t.wrap(model.policy, "predict_values", "policy_values")
    t.wrap(venv, "step", "env_step")
    monitor = venv.venv if cfg.normalize else None
    adapter = venv.unwrapped
    vec = adapter.venv
    if monitor is not None:
        t.wrap(monitor, "step_wait", "monitor_step_wait")
    t.wrap(adapter, "step_wait", "adapter_step_wait")
    t.wrap(adapter, "_split_infos", "adapter_split_infos")
    t.wrap(vec, "step", "vector_env_step")
    t.wrap(vec, "reset", "vector_env_masked_reset")
    t0 = time.perf_counter()
    model.learn(iterations * per_iteration, reset_num_timesteps=False)
    learn_s = time.perf_counter() - t0
    s = {k: v / iterations for k, v in t.seconds.items()}
    inner = s["vector_env_step"] + s["vector_env_masked_reset"]
    adapter_own = s["adapter_step_wait"] - inner - s["adapter_split_infos"]
    above = s["env_step"] - (s["monitor_step_wait"] if monitor is not None else s["adapter_step_wait"])
    monitor_own = s["monitor_step_wait"] - s["adapter_step_wait"] if monitor is not None else 0.0
    policy = s["policy_forward"] + s["policy_values"]
    iteration = learn_s / iterations
    parts = {
        "iteration_s": iteration,
        "rollout_s": s["rollout"],
        "env_step_s": s["env_step"],
        "of_which_vector_env_step_s": s["vector_env_step"],
        "of_which_vector_env_masked_reset_s": s["vector_env_masked_reset"],
        "of_which_adapter_split_infos_s": s["adapter_split_infos"],
        "of_which_adapter_rest_s": adapter_own,
        "of_which_vecmonitor_s": monitor_own,
        "of_which_vecnormalize_s": above,
        "policy_forward_in_rollout_s": policy,
        "rollout_rest_s": s["rollout"] - s["env_step"] - policy,
        "ppo_update_s": s["update"],
        "learn_rest_s": iteration - s["rollout"] - s["update"],
    }
    out: dict[str, Any] = {k: round(v, S_DIGITS) for k, v in parts.items()}
    out["env_steps_per_iteration"] = per_iteration
    out["torch_threads"] = torch.get_num_threads()
    out["share_env_step"] = round(s["env_step"] / iteration, 3)
    out["share_ppo_update"] = round(s["update"] / iteration, 3)
    out["env_steps_per_s_in_rollout"] = round(per_iteration / s["env_step"], RATE_DIGITS)
    out["env_steps_per_s_whole_iteration"] = round(per_iteration / iteration, RATE_DIGITS)
    out["update_s_by_torch_threads"] = update_by_threads(model, [TORCH_THREADS, *other_threads])
    torch.set_num_threads(TORCH_THREADS)
    venv.close()
    return out


def update_by_threads(model, threads: list[int]) -> dict[str, float]:
    """PPO's ``train()`` on the last rollout (s), at each torch thread count (the model learns on; timing only)."""
    import torch

    out = {}
    for n in dict.fromkeys(threads):
        torch.set_num_threads(n)
        model.train()  # once untimed: a changed thread count's first call
        t0 = time.perf_counter()
        model.train()
        out[str(n)] = round(time.perf_counter() - t0, S_DIGITS)
    return out


def split_infos_ms(cfg) -> float:
    """Milliseconds of the adapter's info split for one step's vector info."""
    from agents.training.train import make_train_env

    venv = make_train_env(cfg)
    adapter, vec = venv.unwrapped, inner_vector_env(venv)
    vec.reset(seed=cfg.seed)
    info = vec.step(np.zeros((vec.num_envs, *vec.single_action_space.shape), dtype=np.float32))[4]
    t0 = time.perf_counter()
    for _ in range(SPLIT_INFO_CALLS):
        adapter._split_infos(info)
    elapsed = time.perf_counter() - t0
    venv.close()
    return round(elapsed / SPLIT_INFO_CALLS * 1e3, MS_DIGITS)


def measured(f: Callable[[], Any]) -> tuple[Any, dict[str, list[float]]]:
    """``f()`` and the load average before and after it."""
    before = load()
    value = f()
    return value, {"load_before": before, "load_after": load()}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=DEFAULT_CONFIG)
    parser.add_argument("--env-steps", type=int, default=DEFAULT_ENV_STEPS, help="env steps of the bare vector env")
    parser.add_argument("--total-timesteps", type=int, default=DEFAULT_TOTAL_TIMESTEPS, help="of the train run")
    parser.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS, help="PPO iterations in the breakdown")
    parser.add_argument("--repeats", type=int, default=DEFAULT_REPEATS)
    parser.add_argument("--other-torch-threads", type=int, nargs="*", default=[os.cpu_count() or 1])
    parser.add_argument("--out", default=DEFAULT_OUT, help="JSON file written (relative paths: to the checkout)")
    args = parser.parse_args(argv)

    import torch  # noqa: F401  (imported before the first timing)

    import jerkadm_env  # noqa: F401  (registers the ids)

    started = time.time()
    doc: dict[str, Any] = {
        "command": " ".join(["python", "scripts/bench_train.py", *(argv if argv is not None else sys.argv[1:])]),
        "commit": git_commit(mark_uncommitted=True),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "load_before": load(),
    }
    config = args.config if os.path.isabs(args.config) else os.path.join(ROOT, args.config)
    with tempfile.TemporaryDirectory() as runs:
        cfg = bench_config(config, args.total_timesteps, runs)
        doc["config"] = {"path": args.config, "env_id": cfg.env_id, "n_envs": cfg.n_envs, "algo": cfg.algo}
        vec_rates, train_rates, train_whole, vec_loads, train_loads = [], [], [], [], []
        about: dict[str, Any] = {}
        for _ in range(args.repeats):  # interleaved, so that both see the same spells of load
            (rate, about), loads = measured(lambda: vector_env_steps_per_s(cfg, args.env_steps))
            vec_rates.append(rate)
            vec_loads.append(loads)
            (rate, whole), loads = measured(lambda: train_steps_per_s(cfg))
            train_rates.append(rate)
            train_whole.append(round(whole, 1))
            train_loads.append(loads)
        doc["vector_env"] = {
            **about,
            "env_steps": args.env_steps,
            "env_steps_per_s": speeds(vec_rates),
            "load": vec_loads,
        }
        doc["train"] = {
            "total_timesteps": cfg.total_timesteps,
            "env_steps_per_s": speeds(train_rates),
            "whole_call_wall_s": train_whole,
            "load": train_loads,
        }
        doc["ratio"] = {
            "best": round(max(train_rates) / max(vec_rates), 3),
            "median": round(statistics.median(train_rates) / statistics.median(vec_rates), 3),
        }
        parts, loads = measured(lambda: breakdown(cfg, args.iterations, args.other_torch_threads))
        doc["breakdown"] = {**parts, "iterations": args.iterations, "load": loads}
        ms, loads = measured(lambda: split_infos_ms(cfg))
        doc["adapter_split_infos_ms"] = {"ms": ms, "load": loads}
    doc["load_after"] = load()
    doc["wall_seconds"] = round(time.time() - started, 1)
    text = json.dumps(doc, indent=2)
    print(text)
    out = args.out if os.path.isabs(args.out) else os.path.join(ROOT, args.out)
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    with open(out, "w") as fh:
        fh.write(text + "\n")
    return doc


if __name__ == "__main__":
    main()
