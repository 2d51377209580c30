"""``jerkadm quickstart``: train a small tuner, compare it with every baseline.

On 2 CPU cores it takes a few minutes with the defaults:

1. train PPO on ``jerkadm/PoleContact-v0`` (Experiment II's randomised
   family) for ``--timesteps`` env steps (default 40000, 16 robots in the native vector env);
2. at the same time, in a second process, search the best fixed parameters
   (BestFixed) with Optuna, with the same number of env steps, 16 trials at a
   time in the native vector env;
3. evaluate the tuner, Table1, SimpleJerk (cN), Linear and BestFixed on the
   held-out evaluation seeds; print the table; write it and the plots.
"""

from __future__ import annotations

import json
import os
import shutil
import time

from ..evaluation.evaluate import evaluate, load_run, markdown_table, paired_differences, paired_table, write_outputs
from ..evaluation.policies import BASELINES, BestFixed
from ..search.best_fixed import tune_fixed
from ..training.train import TrainConfig, train

#: Processes of the BestFixed search: one, playing BEST_FIXED_BATCH trials side by side in the
#: native vector env on both cores (two processes of 8 gained nothing on the 2-core machine).
BEST_FIXED_WORKERS = 1
BEST_FIXED_BATCH = 16

#: The built-in default (also in configs/ppo_pole_fast.yaml): 16 robots in the native vector env.
QUICKSTART_CONFIG = dict(
    algo="ppo",
    env_id="jerkadm/PoleContact-v0",
    n_envs=16,
    vec_env="native",
    total_timesteps=40000,
    seed=0,
    # a small initial exploration noise (std 0.37 in the [-1, 1] box): with
    # std 1 the parameters jump about every 0.1 s and PPO settles on cN-like
    # bouncing (measured: return -41 against -35 at 20000 steps)
    policy_kwargs={"net_arch": [64, 64], "log_std_init": -1.0},
    algo_kwargs={
        "n_steps": 64,
        "batch_size": 128,
        "n_epochs": 10,
        "gamma": 0.98,
        "gae_lambda": 0.95,
        "learning_rate": 3e-4,
        "ent_coef": 0.0,
    },
    normalize=True,
    eval_freq=0,
    n_eval_episodes=5,
    checkpoint_freq=0,
    progress_bar=True,
)


def _timed(fn, *args, **kwargs):
    """``(fn(*args, **kwargs), seconds)`` (for the search run in a worker process)."""
    t0 = time.time()
    out = fn(*args, **kwargs)
    return out, time.time() - t0


def quickstart(
    out_dir: str = "runs/quickstart", timesteps: int | None = None, episodes: int = 20, seed: int = 0
) -> dict:
    """Run the three stages; return a summary (also written to ``out_dir/quickstart.json``)."""
    t_all = time.time()
    if os.path.isdir(out_dir):
        # A rerun starts over: the BestFixed study in the old directory would
        # otherwise be resumed with its budget already spent.
        print(f"replacing the previous run in {out_dir}", flush=True)
        shutil.rmtree(out_dir)
    cfg = TrainConfig(
        **{
            **QUICKSTART_CONFIG,
            "seed": seed,
            "runs_dir": os.path.dirname(out_dir) or ".",
            "name": os.path.basename(out_dir),
            **({"total_timesteps": timesteps} if timesteps else {}),
        }
    )
    run_dir = os.path.join(cfg.runs_dir, cfg.name)
    bf_out = os.path.join(run_dir, "best_fixed.json")
    print(
        f"[1/3] training PPO on {cfg.env_id} for {cfg.total_timesteps} env steps ({cfg.n_envs} envs), and beside it",
        flush=True,
    )
    print(
        f"[2/3] searching BestFixed with Optuna, {cfg.total_timesteps} env steps, in a second process ...", flush=True
    )
    # Side by side: neither keeps both cores busy alone (measured: 112 % CPU one after the other).
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    t0 = time.time()
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        search = pool.submit(
            _timed,
            tune_fixed,
            cfg.env_id,
            cfg.total_timesteps,
            seed=seed,
            out=bf_out,
            n_workers=BEST_FIXED_WORKERS,
            batch=BEST_FIXED_BATCH,
            verbose=False,
        )
        run_dir = train(cfg, verbose=0)
        t_train = time.time() - t0
        print(f"      training done in {t_train:.0f} s -> {run_dir}", flush=True)
        best, t_search = search.result()
    print(f"      BestFixed done in {t_search:.0f} s: {best['trials']} trials, limiter {best['limiter']}", flush=True)

    print(f"[3/3] evaluating on {episodes} held-out seeds ...", flush=True)
    from jerkadm_env.envs import EVAL_SEEDS

    policies = [load_run(run_dir, name="PPO tuner"), BestFixed.load(os.path.join(run_dir, "best_fixed.json"))]
    policies += [make() for make in BASELINES.values()]
    t0 = time.time()
    episodes_ = evaluate(policies, [cfg.env_id], EVAL_SEEDS[:episodes], env_kwargs=cfg.env_kwargs)
    rows = write_outputs(episodes_, os.path.join(run_dir, "evaluation"))
    t_eval = time.time() - t0
    table = markdown_table(rows)
    print()
    print(table)
    paired = [r for r in paired_differences(episodes_) if r["policy"] == "PPO tuner"]
    print(paired_table(paired))
    summary = {
        "env_id": cfg.env_id,
        "train_timesteps": cfg.total_timesteps,
        "best_fixed_env_steps": best["env_steps"],
        "eval_episodes": episodes,
        "seconds": {
            "train": round(t_train, 1),
            "best_fixed": round(t_search, 1),
            "evaluate": round(t_eval, 1),
            "total": round(time.time() - t_all, 1),
        },
        "summary": rows,
        "paired": paired,
    }
    with open(os.path.join(run_dir, "quickstart.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    print(f"wrote {run_dir}/evaluation/ (summary.md, paired.md, summary.csv, results.csv, traces_*.png, pareto.png)")
    print(f"total wall time {summary['seconds']['total']:.0f} s")
    return summary
