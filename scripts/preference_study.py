"""One tuner for every trade-off: train PPO over random w, search BestFixed at each w with the
same env-step budget, evaluate the front on the held-out seeds, write ``results/<name>.json``
and ``results/<name>.png``.

    python scripts/preference_study.py --config configs/ppo_pole_fast.yaml --name preference_front
    python scripts/preference_study.py --table results/preference_front.json   # the README's table
    python scripts/preference_study.py --write-bf results/preference_front_pole.json results/preference_bf

The budgets may differ and the stages may run apart (two lanes on two cores): ``--bf-budget N``
gives each w's search N env steps (default: the tuner's own budget, at each w); ``--search-only``
runs only the searches into ``--bf-dir``, where a w whose BestFixed JSON is there already is not
searched again (an interrupted study resumes); ``--run DIR`` evaluates a run trained apart
(``jerkadm train --config CONFIG``, whose env_kwargs must hold ``preference: random``) instead of
training one:

    python scripts/preference_study.py --config configs/preference_pole.yaml --bf-budget 80000 --bf-dir runs/pref_bf --search-only
    jerkadm train --config configs/preference_pole.yaml --name preference_pole_s0
    python scripts/preference_study.py --config configs/preference_pole.yaml --bf-budget 80000 --bf-dir runs/pref_bf \
        --run runs/preference_pole_s0 --name preference_front_pole

The JSON holds the command, the config, the commit, per policy and w the summary (mean and
95 % bootstrap interval of return, vibration and responsiveness cost per step), and per w
whether the tuner's mean costs are both <= BestFixed's at that w (the issue's target).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from tuner_study import RESULTS_DIR  # noqa: E402

from agents.common.provenance import git_commit  # noqa: E402


def table(path: str) -> str:
    """The front as markdown: per policy (and w) the mean [95 %] vibration and responsiveness costs."""
    with open(path) as fh:
        doc = json.load(fh)
    out = (
        "| policy | vibration cost / step | responsiveness cost / step | return | tuner's costs both <= BestFixed's |\n"
    )
    out += "|---|---|---|---|---|\n"
    ok = doc["tuner_costs_both_le_best_fixed"]
    for r in doc["summary"]:
        w = r["policy"].rpartition(" w=")[2] if r["policy"].startswith("PPO tuner w=") else None
        cells = [f"{r[m]:.3f} [{r[m + '_lo']:.3f}, {r[m + '_hi']:.3f}]" for m in ("vibration", "responsiveness")]
        cells.append(
            f"{r['return']:.2f} [{r['return_lo']:.2f}, {r['return_hi']:.2f}]" if " w=" in r["policy"] else "(w-free)"
        )
        out += (
            f"| {r['policy']} | " + " | ".join(cells) + f" | {('yes' if ok[w] else 'no') if w is not None else ''} |\n"
        )
    return out


def write_best_fixed(result: str, bf_dir: str) -> list[str]:
    """Write each w's BestFixed JSON into ``bf_dir`` from the limiters an earlier study recorded.

    A study's ``best_fixed_limiters`` (w -> the limiter its search found) become the files that
    ``--bf-dir`` reuses and that ``init_action`` takes: the action is the codec's inverse of the
    limiter (``ActionCodec.to_action``), so the search need not run again. Returns the paths.
    """
    from agents.evaluation.policies import action_codec
    from jerkadm_env.control import LimiterParams

    with open(result) as fh:
        doc = json.load(fh)
    os.makedirs(bf_dir, exist_ok=True)
    codec = action_codec(per_joint=False)
    paths = []
    for w, limiter in doc["best_fixed_limiters"].items():
        action = codec.to_action(LimiterParams(**limiter))
        path = os.path.join(bf_dir, f"best_fixed_w{float(w):g}.json")
        with open(path, "w") as fh:
            json.dump(
                {
                    "name": "BestFixed",
                    "env_id": doc["config"]["env_id"],
                    "env_kwargs": {"preference": float(w)},
                    "action": [float(a) for a in np.ravel(action)],
                    "limiter": limiter,
                    "from": f"{result}: best_fixed_limiters[{w!r}] (searched at commit {doc['commit']}, "
                    f"{doc['best_fixed']['budget_steps_per_w']} env steps)",
                },
                fh,
                indent=1,
            )
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    if argv is None and len(sys.argv) == 3 and sys.argv[1] == "--table":
        print(table(sys.argv[2]), end="")
        return 0
    if argv is None and len(sys.argv) == 4 and sys.argv[1] == "--write-bf":
        print("\n".join(write_best_fixed(sys.argv[2], sys.argv[3])))
        return 0
    from agents.evaluation.evaluate import FRONT_WEIGHTS, evaluate_front, load_run, plot_front, summarize
    from agents.evaluation.policies import BestFixed, SimpleJerk, Table1
    from agents.search.best_fixed import tune_fixed
    from agents.training.train import load_config, train
    from jerkadm_env.envs import EVAL_SEEDS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True)
    p.add_argument("--name", default="preference_front")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timesteps", type=int, default=None)
    p.add_argument("--weights", type=float, nargs="+", default=list(FRONT_WEIGHTS))
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--bf-episodes-per-trial", type=int, default=4)
    p.add_argument("--runs-dir", default="runs/study")
    p.add_argument("--bf-budget", type=int, default=None, help="env steps of each w's search (default: the tuner's)")
    p.add_argument("--bf-dir", default=None, help="where each w's BestFixed JSON goes (default: the run's directory)")
    p.add_argument("--search-only", action="store_true", help="only the searches (into --bf-dir)")
    p.add_argument("--run", default=None, help="a run trained apart, evaluated instead of training one")
    args = p.parse_args(argv)
    if args.search_only and args.bf_dir is None:
        p.error("--search-only needs --bf-dir")
    cfg = load_config(
        args.config,
        seed=args.seed,
        name=f"{args.name}_s{args.seed}",
        runs_dir=args.runs_dir,
        **({"total_timesteps": args.timesteps} if args.timesteps else {}),
    )
    cfg = dataclasses.replace(cfg, env_kwargs={**cfg.env_kwargs, "preference": "random"}, progress_bar=False)
    bf_budget = args.bf_budget or cfg.total_timesteps
    doc = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "config": dataclasses.asdict(cfg),
        "commit": git_commit(mark_uncommitted=True),
        "weights": args.weights,
        "eval_seeds": list(EVAL_SEEDS[: args.episodes]),
        "best_fixed": {"budget_steps_per_w": bf_budget, "episodes_per_trial": args.bf_episodes_per_trial},
        "seconds": {},
    }
    run_dir = args.run
    if run_dir is not None:
        import yaml

        with open(os.path.join(run_dir, "config.yaml")) as fh:
            trained = yaml.safe_load(fh) or {}
        if (trained.get("env_kwargs") or {}).get("preference") != "random":
            p.error(f"--run {run_dir} was not trained over random w (its env_kwargs lack preference: random)")
        doc["run"] = {"dir": run_dir, "config": trained}
    if run_dir is None and not args.search_only:
        t0 = time.time()
        run_dir = train(cfg, verbose=0)
        doc["seconds"]["train"] = round(time.time() - t0, 1)
    bf_dir = args.bf_dir or run_dir
    os.makedirs(bf_dir, exist_ok=True)
    best = {}
    t0 = time.time()
    for w in args.weights:
        path = os.path.join(bf_dir, f"best_fixed_w{w:g}.json")
        if os.path.exists(path):  # searched before (an earlier lane, or an interrupted study)
            with open(path) as fh:
                res = json.load(fh)
        else:
            res = tune_fixed(
                cfg.env_id,
                bf_budget,
                env_kwargs={"preference": w},
                seed=args.seed,
                episodes_per_trial=args.bf_episodes_per_trial,
                out=path,
                verbose=False,
            )
        bf = BestFixed.load(path)
        bf.env_kwargs = {}
        best[float(w)] = bf
        doc.setdefault("best_fixed_limiters", {})[f"{w:g}"] = res["limiter"]
        print(f"BestFixed w={w:g}: {res['trials']} trials, {res['limiter']}", flush=True)
    doc["seconds"]["best_fixed"] = round(time.time() - t0, 1)
    if args.search_only:
        return 0
    t0 = time.time()
    tuner = load_run(run_dir, name="PPO tuner")
    episodes = evaluate_front(
        [tuner], best, [Table1(), SimpleJerk()], cfg.env_id, args.weights, EVAL_SEEDS[: args.episodes], verbose=False
    )
    doc["seconds"]["evaluate"] = round(time.time() - t0, 1)
    rows = summarize(episodes)
    doc["summary"] = rows
    by = {r["policy"]: r for r in rows}
    doc["tuner_costs_both_le_best_fixed"] = {
        f"{w:g}": (
            by[f"PPO tuner w={w:g}"]["vibration"] <= by[f"BestFixed w={w:g}"]["vibration"]
            and by[f"PPO tuner w={w:g}"]["responsiveness"] <= by[f"BestFixed w={w:g}"]["responsiveness"]
        )
        for w in args.weights
    }
    os.makedirs(RESULTS_DIR, exist_ok=True)
    with open(os.path.join(RESULTS_DIR, f"{args.name}.json"), "w") as fh:
        json.dump(doc, fh, indent=1)
    plot_front(rows, os.path.join(RESULTS_DIR, f"{args.name}.png"))
    for r in rows:
        print(
            f"{r['policy']:>22}: vibration {r['vibration']:.3f} [{r['vibration_lo']:.3f}, {r['vibration_hi']:.3f}], "
            f"responsiveness {r['responsiveness']:.3f} [{r['responsiveness_lo']:.3f}, {r['responsiveness_hi']:.3f}]"
        )
    print(doc["tuner_costs_both_le_best_fixed"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
