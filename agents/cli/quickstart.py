"""``jerkadm quickstart``: the shipped tuner against every baseline, then proof that training works here.

On 2 CPU cores it takes about three minutes with the defaults:

1. **the headline**: the shipped PoleContact tuner (``models/pole``, PPO trained for 400,000 env
   steps on Experiment II's randomised family, the robot's unknowns included, its policy started
   at its BestFixed, then fine-tuned for 400,000 more with a third of its episodes on slow servos
   with stiff poles and a third on stiff poles; loaded only after its files match
   ``models/pole/SHA256SUMS``) against that
   BestFixed (searched with 400,000 env steps), Table 1, SimpleJerk (cN) and Linear (plain
   admittance) on the held-out evaluation seeds, paired by seed; then the same on the paper's
   nominal setting;
2. **proof that training works on this machine**: a short PPO run (``--timesteps``, default
   40,000 env steps, 16 robots in the native vector env) from scratch, against Table 1 on the
   same seeds. A short run is not the shipped tuner: it shows the pipeline, not the result.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from typing import Any

from ..common.provenance import environment, git_commit

#: The shipped PoleContact tuner and its BestFixed (``scripts/ship_results.py ship``).
SHIPPED_MODEL_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "models", "pole")
SHIPPED_BEST_FIXED = "best_fixed_PoleContact-v0.json"
#: Labels of the shipped tuner and of the short run in the tables.
SHIPPED = "shipped tuner"
SHORT = "short run"

#: The built-in default (also in configs/ppo_pole_fast.yaml): 16 robots in the native vector env.
QUICKSTART_CONFIG: dict[str, Any] = dict(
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


def _stage(policies, env_id: str, seeds, env_kwargs: dict | None, out_dir: str, tuner: str) -> dict:
    """Evaluate ``policies`` on ``seeds``; print and write the tables; the summary and the tuner's paired rows."""
    from ..evaluation.evaluate import evaluate, markdown_table, paired_differences, paired_table, write_outputs

    episodes = evaluate(policies, [env_id], seeds, env_kwargs=env_kwargs, verbose=False)
    rows = write_outputs(episodes, out_dir)
    paired = [r for r in paired_differences(episodes) if r["policy"] == tuner]
    print(markdown_table(rows))
    print(paired_table(paired))
    return {"summary": rows, "paired": paired, "episodes": episodes}


def quickstart(
    out_dir: str = "runs/quickstart",
    timesteps: int | None = None,
    episodes: int = 20,
    seed: int = 0,
    models: str = SHIPPED_MODEL_DIR,
) -> dict:
    """Run both stages; return a summary (also written to ``out_dir/quickstart.json``)."""
    from jerkadm_env.envs import EVAL_SEEDS

    from ..evaluation.evaluate import evaluate, load_run, load_shipped, paired_differences, paired_table
    from ..evaluation.policies import BASELINES, BestFixed
    from ..training.train import TrainConfig, train

    t_all = time.time()
    if os.path.isdir(out_dir):
        print(f"replacing the previous run in {out_dir}", flush=True)
        shutil.rmtree(out_dir)
    os.makedirs(out_dir)
    seeds = EVAL_SEEDS[:episodes]
    tuner = load_shipped(models, name=SHIPPED)
    env_id = tuner.env_id or "jerkadm/PoleContact-v0"
    best = BestFixed.load(os.path.join(models, SHIPPED_BEST_FIXED))
    baselines = [make() for make in BASELINES.values()]
    print(
        f"[1/2] the shipped tuner ({os.path.relpath(models)}, PPO, 400,000 env steps started at its BestFixed, "
        "then 400,000 with a third of the episodes on slow servos with stiff poles and a third on stiff poles) "
        f"against that BestFixed (searched with 400,000 env steps), Table 1, cN and plain admittance on "
        f"{episodes} held-out seeds "
        f"of {env_id} ...",
        flush=True,
    )
    t0 = time.time()
    shipped = _stage([tuner, best, *baselines], env_id, seeds, None, os.path.join(out_dir, "shipped"), SHIPPED)
    print("      ... and on the paper's nominal setting (randomize=False):", flush=True)
    nominal = _stage(
        [tuner, best, *baselines], env_id, seeds, {"randomize": False}, os.path.join(out_dir, "nominal"), SHIPPED
    )
    t_shipped = time.time() - t0

    cfg = TrainConfig(
        **{
            **QUICKSTART_CONFIG,
            "seed": seed,
            "runs_dir": out_dir,
            "name": "short_run",
            **({"total_timesteps": timesteps} if timesteps else {}),
        }
    )
    print(
        f"[2/2] proof that training works here: PPO from scratch for {cfg.total_timesteps} env steps "
        f"({cfg.n_envs} robots), far short of the shipped 400,000 ...",
        flush=True,
    )
    t0 = time.time()
    run_dir = train(cfg, verbose=0)
    t_train = time.time() - t0
    short = evaluate([load_run(run_dir, name=SHORT)], [env_id], seeds, verbose=False)
    table1 = [e for e in shipped["episodes"] if e.policy == "Table1"]
    short_paired = [r for r in paired_differences(short + table1) if r["policy"] == SHORT]
    print(f"      trained in {t_train:.0f} s -> {run_dir}")
    print(paired_table(short_paired))
    summary: dict[str, Any] = {
        "env_id": env_id,
        "shipped_model": os.path.relpath(models),
        "eval_episodes": episodes,
        "shipped": {k: shipped[k] for k in ("summary", "paired")},
        "nominal": {k: nominal[k] for k in ("summary", "paired")},
        "short_run": {
            "train_timesteps": cfg.total_timesteps,
            "return": float(sum(e.values["return"] for e in short) / len(short)),
            "paired": short_paired,
        },
        "seconds": {"shipped": round(t_shipped, 1), "train": round(t_train, 1), "total": round(time.time() - t_all, 1)},
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "commit": git_commit(),
        "environment": environment(),  # the numbers are bit-identical only on the same CPU and libraries
    }
    with open(os.path.join(out_dir, "quickstart.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    print(f"wrote {out_dir}/ (shipped/, nominal/: summary.md, paired.md, summary.csv, results.csv, plots)")
    print(f"total wall time {summary['seconds']['total']:.0f} s")
    print(
        "next: one tuner for hand guiding, the pole and the circle is models/general (distilled from each task's "
        "tuner; README, 'The general tuner'); its dry run on the simulated robot: "
        "jerkadm deploy --sim --joints 0 --policy models/general --duration 9"
    )
    return summary


def add_parser(sub) -> None:
    """``jerkadm quickstart``'s arguments."""
    from ..common.errors import positive_int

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
    p.set_defaults(func=run)


def run(args) -> int:
    """``jerkadm quickstart``: the shipped tuner against every baseline, then a short training run."""
    quickstart(args.out, timesteps=args.timesteps, episodes=args.episodes, seed=args.seed)
    return 0
