"""Train a tuner config for several seeds, search BestFixed with the same budget, evaluate both
on the held-out seeds, and write everything to ``results/<name>.json``.

    python scripts/tuner_study.py run --config configs/ppo_pole_fast.yaml --seeds 0 1 2 --name pole_40k
    python scripts/tuner_study.py table results/pole_40k.json      # the README's markdown table

Long runs are not tests: this script is how the README's learned-tuner figures are made. The
JSON holds the command, the resolved config, the commit (and whether the tree was dirty), the
wall time of every stage, and per training seed: the tuner's and the baselines' summaries
(mean and 95 % bootstrap interval per metric) and the paired per-seed differences of return
(tuner minus BestFixed, tuner minus Table 1). It is rewritten after every seed, so an
interrupted study keeps what it finished.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from agents.common.provenance import git_commit  # noqa: E402

#: Where the study's JSON goes.
RESULTS_DIR = "results"
#: The tuner's label in the evaluation.
TUNER = "PPO tuner"


def write_result(path: str, doc: dict) -> None:
    """Write a study's JSON record ``doc`` to ``path`` (indented, as results/ keeps them) and say so."""
    with open(path, "w") as fh:
        json.dump(doc, fh, indent=1)
    print(f"wrote {path}")


def run_study(args: argparse.Namespace) -> dict:
    from agents.evaluation.evaluate import evaluate, load_run, paired_differences, summarize
    from agents.evaluation.policies import BASELINES, BestFixed
    from agents.search.best_fixed import tune_fixed
    from agents.training.train import load_config, train
    from jerkadm_env.envs import EVAL_SEEDS

    overrides = json.loads(args.override) if args.override else {}
    base = load_config(args.config, **overrides, **({"total_timesteps": args.timesteps} if args.timesteps else {}))
    out = args.out or os.path.join(RESULTS_DIR, f"{args.name}.json")
    doc = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "config_file": args.config,
        "config": dataclasses.asdict(base),
        "commit": git_commit(mark_uncommitted=True),
        "best_fixed": {
            "budget_steps": base.total_timesteps,
            "episodes_per_trial": args.bf_episodes_per_trial,
            "workers": args.bf_workers,
        },
        "eval_seeds": list(EVAL_SEEDS[: args.episodes]),
        "machine": {"cpus": os.cpu_count(), "load_at_start": os.getloadavg()[0]},
        "seeds": [],
    }
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    baselines = [make() for name, make in BASELINES.items() if name in args.baselines]
    for seed in args.seeds:
        cfg = dataclasses.replace(
            base, seed=seed, name=f"{args.name}_s{seed}", runs_dir=args.runs_dir, progress_bar=False
        )
        t0 = time.time()
        run_dir = train(cfg, verbose=0)
        t_train = time.time() - t0
        t0 = time.time()
        bf = tune_fixed(
            cfg.env_id,
            cfg.total_timesteps,
            env_kwargs=cfg.env_kwargs,
            seed=seed,
            episodes_per_trial=args.bf_episodes_per_trial,
            n_workers=args.bf_workers,
            out=os.path.join(run_dir, "best_fixed.json"),
            verbose=False,
        )
        t_bf = time.time() - t0
        t0 = time.time()
        policies = [load_run(run_dir, name=TUNER), BestFixed.load(os.path.join(run_dir, "best_fixed.json")), *baselines]
        env_ids = args.eval_env or [cfg.env_id]
        episodes = evaluate(policies, env_ids, EVAL_SEEDS[: args.episodes], env_kwargs=cfg.env_kwargs, verbose=False)
        t_eval = time.time() - t0
        paired = [r for r in paired_differences(episodes) if r["policy"] == TUNER]
        per_episode = [{"policy": e.policy, "env": e.env_id, "seed": e.seed, **e.values} for e in episodes]
        doc["seeds"].append(
            {
                "seed": seed,
                "run_dir": run_dir,
                "seconds": {"train": round(t_train, 1), "best_fixed": round(t_bf, 1), "evaluate": round(t_eval, 1)},
                "best_fixed": {k: bf[k] for k in ("action", "limiter", "train_return", "trials", "env_steps")},
                "summary": summarize(episodes),
                "paired": paired,
                "episodes": per_episode,
            }
        )
        with open(out, "w") as fh:
            json.dump(doc, fh, indent=1)
        for r in paired:
            print(
                f"seed {seed} {r['env']}: {TUNER} - {r['versus']}: {r['mean_difference']:+.2f} "
                f"[{r['lo']:+.2f}, {r['hi']:+.2f}] ({r['higher_on']}/{r['seeds']}); train {t_train:.0f} s, "
                f"BestFixed {t_bf:.0f} s ({bf['trials']} trials), eval {t_eval:.0f} s",
                flush=True,
            )
    return doc


def table(paths: list[str]) -> str:
    """Markdown: one row per training seed and comparison, then the spread across seeds."""
    lines = [
        "| study | env | training seed | tuner − | mean difference of return [95 %] | higher on | "
        "train s | BestFixed trials |",
        "|---|---|---|---|---|---|---|---|",
    ]
    spread: dict[tuple, list] = {}  # over every seed of every file given (one study split over runs)
    for path in paths:
        with open(path) as fh:
            doc = json.load(fh)
        name = os.path.splitext(os.path.basename(path))[0]
        for s in doc["seeds"]:
            for r in s["paired"]:
                lines.append(
                    f"| {name} | {r['env'].split('/')[-1]} | {s['seed']} | {r['versus']} | "
                    f"{r['mean_difference']:+.2f} [{r['lo']:+.2f}, {r['hi']:+.2f}] | "
                    f"{r['higher_on']}/{r['seeds']} | {s['seconds']['train']:.0f} | {s['best_fixed']['trials']} |"
                )
                spread.setdefault((r["env"], r["versus"]), []).append(r)
    for (env, versus), rows in spread.items():
        means = [r["mean_difference"] for r in rows]
        above = sum(r["lo"] > 0 for r in rows)
        lines.append(
            f"| all | {env.split('/')[-1]} | all {len(rows)} | {versus} | mean of seeds "
            f"{sum(means) / len(means):+.2f} (min {min(means):+.2f}, max {max(means):+.2f}) | "
            f"interval above 0 for {above}/{len(rows)} seeds | | |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--config", required=True)
    r.add_argument("--name", required=True)
    r.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    r.add_argument("--timesteps", type=int, default=None)
    r.add_argument("--override", default=None, help="JSON dict of config keys to replace")
    r.add_argument("--episodes", type=int, default=20)
    r.add_argument("--eval-env", action="append", default=[])
    r.add_argument("--baselines", nargs="*", default=["Table1", "SimpleJerk"])
    r.add_argument("--bf-episodes-per-trial", type=int, default=4)
    r.add_argument("--bf-workers", type=int, default=1)
    r.add_argument("--runs-dir", default="runs/study")
    r.add_argument("--out", default=None)
    t = sub.add_parser("table")
    t.add_argument("paths", nargs="+")
    args = p.parse_args(argv)
    if args.cmd == "run":
        run_study(args)
    else:
        print(table(args.paths), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
