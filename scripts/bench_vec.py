"""Benchmark of the native vector env against raw MuJoCo physics; prints JSON.

Raw physics here is ``mujoco.mj_step(m, d, nstep=n_substeps)`` on N MjData of
the PoleContact model in one thread: the bare cost of the same physics. Each
figure is env-ticks per second (one control tick of one robot = 4 substeps),
all measured in the same run, best of ``--repeats``:

- the single env (``gym.make``) against raw physics of one model;
- the native vector env at N = 1, 4, 16, 64, one thread and two threads,
  against raw physics of N models, one thread;
- the Python time per robot per env step outside the compiled calls (N = 16, one thread): the
  step's thread time less that spent in the compiled window, measurement and observation; and
  by part of the step (:func:`python_parts`);
- RSS memory per sub-env (MB), from the growth of the process between N = 0 and N = 64;
- numba's compile time on first use: cold (an empty cache) and from the cache.

    python scripts/bench_vec.py [--steps 60] [--repeats 2] [--sizes 1 4 16 64]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np

TICKS_PER_STEP = 50
ENV_ID = "jerkadm/PoleContact-v0"
_COMPILE_PROBE = (
    "import time; t=time.perf_counter(); import gymnasium as gym, jerkadm_env; "
    "e=gym.make('jerkadm/HandGuide-v0'); e.reset(seed=0); e.step(e.action_space.sample()); "
    "print(time.perf_counter()-t)"
)


def raw_ticks_per_s(model: mujoco.MjModel, n_models: int, n_sub: int, ticks: int) -> float:
    datas = [mujoco.MjData(model) for _ in range(n_models)]
    for d in datas:
        mujoco.mj_forward(model, d)
    t0 = time.perf_counter()
    for _ in range(ticks):
        for d in datas:
            mujoco.mj_step(model, d, n_sub)
    return ticks * n_models / (time.perf_counter() - t0)


def vec_ticks_per_s(n: int, threads: int, steps: int) -> float:
    from jerkadm_env.envs import JerkAdmittanceTuningVecEnv

    vec = JerkAdmittanceTuningVecEnv(n, scenario="pole_contact", responsiveness_weight=0.2, num_threads=threads)
    vec.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, n, 5)).astype(np.float32)
    t0 = time.perf_counter()
    for a in acts:
        vec.step(a)  # autoresets included, as in training
    elapsed = time.perf_counter() - t0
    vec.close()
    return steps * n * TICKS_PER_STEP / elapsed


def _timed_steps(n: int, steps: int, start: Callable[[], None]) -> float:
    """Thread time (s) of ``steps`` steps of the vector env (N = ``n``, one thread, PoleContact,
    random actions, autoresets included) after two untimed ones, then ``start()``."""
    from jerkadm_env.envs import JerkAdmittanceTuningVecEnv

    vec = JerkAdmittanceTuningVecEnv(n, scenario="pole_contact", responsiveness_weight=0.2, num_threads=1)
    vec.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (steps + 2, n, 5)).astype(np.float32)
    for a in acts[:2]:
        vec.step(a)
    start()
    t0 = time.thread_time()
    for a in acts[2:]:
        vec.step(a)
    total = time.thread_time() - t0
    vec.close()
    return total


def python_us_per_robot_step(n: int, steps: int) -> dict[str, float]:
    """Thread time (us) per robot per env step of the vector env (one thread, random actions,
    autoresets included) outside the compiled calls (run_window, measure_window,
    observation_into, env_window, which runs the three as one, and batch_window, which runs
    env_window for a batch of robots), and inside them."""
    from jerkadm_env.envs import tuning_env, vector_env
    from jerkadm_env.loop import window

    inside = [0.0]

    def timed(fn):
        def call(*args):
            t = time.thread_time()
            out = fn(*args)
            inside[0] += time.thread_time() - t
            return out

        return call

    # the compiled calls: the window alone, its measurement and observation, all three in one call,
    # and that call for a batch of robots
    names = [(window, "run_window")]
    names += [(tuning_env, n) for n in ("measure_window", "observation_into", "env_window") if hasattr(tuning_env, n)]
    names += [(vector_env, n) for n in ("batch_window",) if hasattr(vector_env, n)]
    originals = [getattr(module, name) for module, name in names]
    for (module, name), f in zip(names, originals, strict=True):
        setattr(module, name, timed(f))
    try:
        total = _timed_steps(n, steps, lambda: inside.__setitem__(0, 0.0))
    finally:
        for (module, name), f in zip(names, originals, strict=True):
            setattr(module, name, f)
    per = 1e6 / (steps * n)
    return {"python_us": round((total - inside[0]) * per, 1), "compiled_us": round(inside[0] * per, 1)}


#: The parts of the vector env's step that :func:`python_parts` times: (module, class or None, name).
PYTHON_PARTS = (
    ("tuning_env", "JerkAdmittanceTuningEnv", "reset"),
    ("tuning_env", "JerkAdmittanceTuningEnv", "batch_begin"),
    ("tuning_env", "JerkAdmittanceTuningEnv", "run_step"),
    ("vector_env", "JerkAdmittanceTuningVecEnv", "_decide"),
    ("vector_env", "JerkAdmittanceTuningVecEnv", "_batch_items"),
    ("vector_env", "JerkAdmittanceTuningVecEnv", "_batch_columns"),
    ("vector_env", "_Batch", "__init__"),
    ("vector_env", "_Batch", "finish"),
    ("vector_env", None, "batch_window"),
)


def python_parts(n: int, steps: int) -> dict[str, float]:
    """Thread time (us) per robot per env step of the vector env (one thread, as
    :func:`python_us_per_robot_step`) by part of its step: the sub-envs' resets, each batch's
    plans (``batch_begin``), the robots that take their Python step (``run_step``), the decoding,
    the items list, the info columns, the batch's arrays and its bookkeeping (``finish``), the
    compiled call (``batch_window``), and the rest of ``step`` (``other``)."""
    import importlib

    seconds: dict[str, float] = {}
    patched = []
    for module_name, cls_name, name in PYTHON_PARTS:
        module = importlib.import_module(f"jerkadm_env.envs.{module_name}")
        owner = getattr(module, cls_name) if cls_name else module
        original = getattr(owner, name)
        key = f"{cls_name.lstrip('_')}.{name}" if cls_name == "_Batch" else name

        def timed(*args, _f=original, _key=key, **kwargs):
            t = time.thread_time()
            try:
                return _f(*args, **kwargs)
            finally:
                seconds[_key] = seconds.get(_key, 0.0) + time.thread_time() - t

        setattr(owner, name, timed)
        patched.append((owner, name, original))
    try:
        total = _timed_steps(n, steps, seconds.clear)
    finally:
        for owner, name, original in patched:
            setattr(owner, name, original)
    per = 1e6 / (steps * n)
    out = {k: round(v * per, 1) for k, v in sorted(seconds.items(), key=lambda kv: -kv[1])}
    out["other"] = round((total - sum(seconds.values())) * per, 1)
    out["python_total"] = round((total - seconds.get("batch_window", 0.0)) * per, 1)
    return out


def single_ticks_per_s(steps: int) -> float:
    """Control ticks per second of the single env (``gym.make``), random actions, resets included."""
    from bench_env import bench_env  # the same loop as scripts/bench_env.py

    env_steps_per_s, ticks, _ = bench_env(ENV_ID, steps)
    return env_steps_per_s * ticks


_MEMORY_PROBE = (
    "import numpy as np, sys; from jerkadm_env.envs import JerkAdmittanceTuningVecEnv; n = int(sys.argv[1]); "
    "v = JerkAdmittanceTuningVecEnv(n, scenario='pole_contact') if n else None; "
    "(v.reset(seed=0), v.step(np.zeros((n, 5)))) if n else None; "
    "print([line.split()[1] for line in open('/proc/self/status') if line.startswith('VmRSS')][0])"
)


def memory_per_subenv(n: int = 64) -> float:
    """RSS growth (MB) per sub-env: a fresh process with n sub-envs against one with none."""
    rss = [
        float(
            subprocess.run(
                [sys.executable, "-c", _MEMORY_PROBE, str(k)], capture_output=True, text=True, check=True
            ).stdout.split()[-1]
        )
        / 1024.0
        for k in (0, n)
    ]
    return (rss[1] - rss[0]) / n


def thread_scaling(model: mujoco.MjModel, n_sub: int, ticks: int) -> float:
    """The machine's own two-thread speedup on bare physics: two MjData stepped by MuJoCo's
    ``mj_step`` (which releases the GIL) in two threads against one after the other. About 2 on
    two free cores; near 1 when only one core is free (then no two-thread figure can beat 1)."""
    datas = [mujoco.MjData(model) for _ in range(2)]
    t0 = time.perf_counter()
    for d in datas:
        mujoco.mj_step(model, d, n_sub * ticks)
    serial = time.perf_counter() - t0
    with ThreadPoolExecutor(2) as pool:
        t0 = time.perf_counter()
        list(pool.map(lambda d: mujoco.mj_step(model, d, n_sub * ticks), datas))
        parallel = time.perf_counter() - t0
    return serial / parallel


def compile_seconds() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}

        def run() -> float:
            out = subprocess.run(
                [sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True, text=True, check=True
            )
            return float(out.stdout.strip().splitlines()[-1])

        cold = run()
        warm = run()
    return {"first_use_cold_s": round(cold, 2), "first_use_cached_s": round(warm, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16, 64])
    args = parser.parse_args()

    from jerkadm_env.robots.sim.plant import URPlant

    plant = URPlant("pole")
    model, n_sub = plant.model, plant.n_substeps
    res: dict = {
        "env": ENV_ID,
        "ticks_per_step": TICKS_PER_STEP,
        "substeps_per_tick": n_sub,
        "load_average_start": [round(x, 2) for x in os.getloadavg()],
    }
    best = lambda f: max(f() for _ in range(args.repeats))  # noqa: E731
    raw1 = best(lambda: raw_ticks_per_s(model, 1, n_sub, args.steps * TICKS_PER_STEP * 2))
    single = best(lambda: single_ticks_per_s(args.steps * 2))
    res["single_env"] = {"ticks_per_s": round(single), "raw_ticks_per_s": round(raw1), "ratio": round(single / raw1, 3)}
    res["vector_env"] = []
    for n in args.sizes:
        steps = max(args.steps * 16 // n, 8)
        raw = best(lambda n=n, steps=steps: raw_ticks_per_s(model, n, n_sub, steps * TICKS_PER_STEP))
        one = best(lambda n=n, steps=steps: vec_ticks_per_s(n, 1, steps))
        two = best(lambda n=n, steps=steps: vec_ticks_per_s(n, 2, steps))
        res["vector_env"].append(
            {
                "num_envs": n,
                "raw_ticks_per_s": round(raw),
                "one_thread_ticks_per_s": round(one),
                "two_threads_ticks_per_s": round(two),
                "one_thread_ratio": round(one / raw, 3),
                "two_threads_ratio": round(two / raw, 3),
            }
        )
    res["python_per_robot_step_n16"] = min(
        (python_us_per_robot_step(16, max(args.steps, 20)) for _ in range(args.repeats)), key=lambda r: r["python_us"]
    )
    res["python_parts_us_n16"] = python_parts(16, max(args.steps * 2, 40))
    res["machine_two_thread_speedup_bare_physics"] = round(
        best(lambda: thread_scaling(model, n_sub, args.steps * TICKS_PER_STEP * 4)), 2
    )
    res["memory_mb_per_subenv"] = round(memory_per_subenv(), 2)
    res.update(compile_seconds())
    res["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    res["targets"] = {
        "single_env_ratio": 0.5,
        "vector_16_one_thread_ratio": 0.9,
        "vector_16_two_threads_ratio": 1.6,
        "python_us_per_robot_step": 50,
        "memory_mb_per_subenv": 5,
    }
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
