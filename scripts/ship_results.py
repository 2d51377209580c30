"""Evaluate the shipped tuners' study (``scripts/ship_study.sh``) into ``results/``, and ship models.

    python scripts/ship_results.py evaluate runs/ship        # results/shipped_pole.json, shipped_pole_finetune.json, shipped_mixed.json
    python scripts/ship_results.py evaluate STUDY --tasks mixed --no-ood --out results/X.json   # a study's record
    python scripts/ship_results.py ship runs/ship            # models/pole_base, models/pole, models/mixed (+ SHA256SUMS)
    python scripts/ship_results.py ship STUDY --tasks circle general   # the circle's tuner, the distilled general one
    python scripts/ship_results.py table                     # the README's tables from results/
    python scripts/ship_results.py check [results/shipped_pole_finetune.json]   # retrained seeds inside the shipped one's intervals?

Long runs are not tests. Every comparison is on the 20 EVAL seeds (never trained on), paired by
seed, with 95 % bootstrap intervals (``agents.evaluation.evaluate``):

- PoleContact, per training seed: the tuner against BestFixed (searched with the same 400,000 env
  steps), Table 1, cN and plain admittance; the same on the paper's nominal setting
  (``randomize=False``); for the shipped seed also the OOD suite. The per-episode hindsight oracle
  is ``jerkadm headroom --run models/pole ... --out results/shipped_headroom_pole`` beside it.
- Mixed-v0 (the general tuner), per training seed: on HandGuide, PoleContact and Circle6D against
  each task's own BestFixed (each searched with 400,000 env steps) and Table 1; for the shipped
  seed also the OOD suite, each condition against the BestFixed searched on its env.

The shipped model is training seed 0, chosen before any result was seen (not the best of three):
its ``best/``, the policy it chose on the VALIDATION_SEEDS during training, where it has one.
Each JSON holds the command, the commit, the load average, and every episode's return.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from agents.training.distill import DISTILL_RECORD  # noqa: E402  (after the path above)

RESULTS_DIR = "results"
MODELS_DIR = "models"
TUNER = "PPO tuner"
#: The training seed that is shipped (fixed in advance).
SHIPPED_SEED = 0
SEEDS = (0, 1, 2)
TASKS = {
    # the pole tuner's first stage (configs/shipped_pole.yaml), shipped as models/pole_base
    "pole": {
        "env": "jerkadm/PoleContact-v0",
        "best_fixed": {"jerkadm/PoleContact-v0": "bf_pole"},
        "model": "pole_base",
    },
    "mixed": {
        "env": "jerkadm/Mixed-v0",
        "best_fixed": {
            "jerkadm/HandGuide-v0": "bf_handguide",
            "jerkadm/PoleContact-v0": "bf_pole",
            "jerkadm/Circle6D-v0": "bf_circle6d",
        },
    },
    # Circle6D's own tuner, a teacher of the distilled general tuner
    "circle": {"env": "jerkadm/Circle6D-v0", "best_fixed": {"jerkadm/Circle6D-v0": "bf_circle6d"}},
}
# the shipped pole tuner: the first stage's seed 0 fine-tuned (configs/shipped_pole_finetune.yaml)
TASKS["pole_finetune"] = {**TASKS["pole"], "model": "pole"}
# the distilled general tuner (jerkadm distill): played and shipped as the PPO general tuner is
TASKS["general"] = {**TASKS["mixed"]}
#: The tasks that evaluate and ship take by default: the PPO tuners of scripts/ship_study.sh.
DEFAULT_TASKS = ["pole", "pole_finetune", "mixed"]
#: What travels with a shipped model: the run's files and its BestFixed result(s).
SHIPPED_RUN_FILES = ("config.yaml", "model.zip", "vecnormalize.pkl")
#: Beside them, from a run that chose its policy on the validation episodes: when and on which.
SELECTION_FILE = "selection.json"


def tuner_dir(run_dir: str) -> str:
    """The run's policy: its ``best/`` (chosen on the VALIDATION_SEEDS during training) when it has one."""
    from agents.training.train import BEST_DIR

    best = os.path.join(run_dir, BEST_DIR)
    return best if os.path.exists(os.path.join(best, "model.zip")) else run_dir


def _rows(episodes) -> list[dict]:
    return [{"policy": e.policy, "env": e.env_id, "seed": e.seed, "return": e.values["return"]} for e in episodes]


def compare(policies, env_ids, seeds, env_kwargs=None) -> dict:
    """Evaluate ``policies`` on the seeds: the summary, the tuner's paired differences, every episode's return."""
    from agents.evaluation.evaluate import evaluate, paired_differences, summarize

    episodes = evaluate(policies, env_ids, seeds, env_kwargs=env_kwargs, verbose=False)
    return {
        "summary": summarize(episodes),
        "paired": [r for r in paired_differences(episodes) if r["policy"] == TUNER],
        "episodes": _rows(episodes),
    }


def evaluate_task(task: str, study: str, episodes: int, ood: bool = True) -> dict:
    from agents.common.provenance import environment, git_commit
    from agents.evaluation.evaluate import evaluate_suite, load_run, paired_differences, suite_table, summarize
    from agents.evaluation.policies import BASELINES, BestFixed
    from jerkadm_env.envs import EVAL_SEEDS

    spec = TASKS[task]
    seeds = list(EVAL_SEEDS[:episodes])
    searched = {env: os.path.join(study, f"{name}.json") for env, name in spec["best_fixed"].items()}
    missing = sorted(env for env, path in searched.items() if not os.path.exists(path))
    for env in missing:  # a search not run yet: that env is compared with the fixed baselines only
        print(f"{task}: no BestFixed search for {env} in {study}", flush=True)
    fixed = {env: BestFixed.load(path) for env, path in searched.items() if env not in missing}
    baselines = [make() for make in BASELINES.values()]
    doc: dict = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "study": study,
        "study_commit": _read(os.path.join(study, f"{task}_s0", "git_commit.txt")),
        "commit": git_commit(),
        "eval_seeds": seeds,
        "load_at_start": os.getloadavg(),
        "environment": environment(),
        "best_fixed": {env: _read_json(path) for env, path in searched.items() if env not in missing},
        "best_fixed_missing": missing,
        "seeds": [],
    }
    for seed in SEEDS:
        run_dir = os.path.join(study, f"{task}_s{seed}")
        if not os.path.exists(os.path.join(run_dir, "model.zip")):
            print(f"{task} seed {seed}: not trained yet ({run_dir})", flush=True)
            continue
        t0 = time.time()
        chosen = tuner_dir(run_dir)
        tuner = load_run(chosen, name=TUNER)
        row: dict = {"seed": seed, "run_dir": chosen, "eval": {}}
        if chosen != run_dir:
            row["selection"] = _read_json(os.path.join(chosen, SELECTION_FILE))
        for env_id in searched:
            own = [fixed[env_id]] if env_id in fixed else []
            row["eval"][env_id] = compare([tuner, *own, *baselines], [env_id], seeds)
        if spec["env"] == "jerkadm/PoleContact-v0":  # the pole tuners: the nominal setting too
            env_id = spec["env"]
            row["nominal"] = compare([tuner, fixed[env_id], *baselines], [env_id], seeds, {"randomize": False})
        if seed == SHIPPED_SEED and ood:  # each condition against the BestFixed searched on its env
            eps = evaluate_suite([tuner, *fixed.values(), *baselines], "ood", seeds, verbose=False)
            row["ood"] = {
                "summary": summarize(eps),
                "paired": [r for r in paired_differences(eps) if r["policy"] == TUNER],
                "table": suite_table(eps, TUNER),
                "episodes": _rows(eps),
            }
        row["seconds"] = round(time.time() - t0, 1)
        doc["seeds"].append(row)
        for env_id, part in row["eval"].items():
            for r in part["paired"]:
                print(
                    f"{task} s{seed} {env_id}: tuner - {r['versus']} {r['mean_difference']:+.2f} "
                    f"[{r['lo']:+.2f}, {r['hi']:+.2f}] ({r['higher_on']}/{r['seeds']})",
                    flush=True,
                )
    doc["load_at_end"] = os.getloadavg()
    return doc


def _read(path: str) -> str:
    try:
        with open(path) as fh:
            return fh.read().strip()
    except OSError:
        return "unknown"


def _read_json(path: str) -> dict:
    with open(path) as fh:
        return json.load(fh)


def ship(study: str, tasks: list[str] | None = None) -> None:
    """models/<task>/: the shipped seed's run files, its BestFixed result(s), SHA256SUMS.

    A BestFixed search not run yet is left out and named (the README says which)."""
    from agents.training.integrity import MANIFEST_NAME, write_manifest

    for task, spec in TASKS.items():
        if tasks and task not in tasks:
            continue
        run_dir = os.path.join(study, f"{task}_s{SHIPPED_SEED}")
        if not os.path.exists(os.path.join(run_dir, "model.zip")):
            print(f"not shipped: {run_dir} has no model.zip yet")
            continue
        src = tuner_dir(run_dir)
        dst = os.path.join(MODELS_DIR, spec.get("model", task))
        if os.path.exists(dst):
            shutil.rmtree(dst)  # nothing of an older model stays beside the new one
        os.makedirs(dst)
        extra = (SELECTION_FILE,) if src != run_dir else ()
        extra += (DISTILL_RECORD,) if os.path.exists(os.path.join(src, DISTILL_RECORD)) else ()  # a distilled run's
        for name in SHIPPED_RUN_FILES + extra:
            shutil.copy2(os.path.join(src, name), os.path.join(dst, name))
        for env_id, bf in spec["best_fixed"].items():
            found = os.path.join(study, f"{bf}.json")
            if not os.path.exists(found):
                print(f"{task}: no BestFixed search for {env_id} in {study}: shipped without it")
                continue
            shutil.copy2(found, os.path.join(dst, f"best_fixed_{env_id.split('/')[-1]}.json"))
        with open(os.path.join(dst, "git_commit.txt"), "w") as fh:
            fh.write(_read(os.path.join(run_dir, "git_commit.txt")) + "\n")
        write_manifest(dst, [n for n in os.listdir(dst) if n != MANIFEST_NAME])  # every file, the BestFixed results too
        print(f"shipped {src} -> {dst}")


def table(paths: list[str]) -> str:
    """Markdown: per task, training seed and env, the tuner's paired difference to each baseline."""
    lines = ["| tuner | setting | env | training seed | tuner − | mean difference of return [95 %] | higher on |"]
    lines.append("|---|---|---|---|---|---|---|")
    for path in paths:
        doc = _read_json(path)
        task = os.path.splitext(os.path.basename(path))[0].removeprefix("shipped_")
        for s in doc["seeds"]:
            parts = [("randomised", s["eval"])] + ([("nominal", {"": s["nominal"]})] if "nominal" in s else [])
            for setting, by_env in parts:
                for part in by_env.values():
                    for r in part["paired"]:
                        lines.append(
                            f"| {task} | {setting} | {r['env'].split('/')[-1]} | {s['seed']} | {r['versus']} | "
                            f"{r['mean_difference']:+.2f} [{r['lo']:+.2f}, {r['hi']:+.2f}] | "
                            f"{r['higher_on']}/{r['seeds']} |"
                        )
    return "\n".join(lines) + "\n"


def within_shipped(path: str, shipped_seed: int = SHIPPED_SEED) -> list[dict]:
    """Each retrained seed's mean differences against the shipped seed's 95 % intervals.

    For every training seed of an ``evaluate`` JSON other than ``shipped_seed``, every setting
    (randomised, nominal), env and baseline: the seed's mean difference of return (tuner minus the
    baseline) and whether it lies inside the shipped seed's interval of the same comparison.
    """
    doc = _read_json(path)
    by_seed = {s["seed"]: s for s in doc["seeds"]}
    if shipped_seed not in by_seed:
        raise SystemExit(f"{path} has no training seed {shipped_seed} (the shipped one) to compare with")

    def parts(row: dict) -> dict:
        out = {("randomised", env): part for env, part in row["eval"].items()}
        if "nominal" in row:
            out[("nominal", row["nominal"]["paired"][0]["env"])] = row["nominal"]
        return out

    shipped = parts(by_seed[shipped_seed])
    rows = []
    for seed, row in sorted(by_seed.items()):
        if seed == shipped_seed:
            continue
        for key, part in parts(row).items():
            ref = {r["versus"]: r for r in shipped[key]["paired"]}
            for r in part["paired"]:
                q = ref[r["versus"]]
                rows.append(
                    {
                        "seed": seed,
                        "setting": key[0],
                        "env": key[1],
                        "versus": r["versus"],
                        "mean_difference": r["mean_difference"],
                        "shipped_lo": q["lo"],
                        "shipped_hi": q["hi"],
                        "inside": bool(q["lo"] <= r["mean_difference"] <= q["hi"]),
                    }
                )
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("evaluate")
    e.add_argument("study", nargs="?", default="runs/ship")
    e.add_argument("--tasks", nargs="+", default=DEFAULT_TASKS, choices=list(TASKS))
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument(
        "--no-ood", action="store_true", help="leave out the OOD suite (run it as jerkadm evaluate --suite ood)"
    )
    e.add_argument(
        "--out", help="the JSON file written, for one task (default results/shipped_<task>.json: the shipped record)"
    )
    s = sub.add_parser("ship")
    s.add_argument("study", nargs="?", default="runs/ship")
    s.add_argument("--tasks", nargs="+", default=DEFAULT_TASKS, choices=list(TASKS))
    c = sub.add_parser("check", help="do the retrained seeds' means lie inside the shipped seed's intervals?")
    c.add_argument("path", nargs="?", default=os.path.join(RESULTS_DIR, "shipped_pole_finetune.json"))
    t = sub.add_parser("table")
    shipped = [os.path.join(RESULTS_DIR, f"shipped_{k}.json") for k in TASKS]
    t.add_argument("paths", nargs="*", default=[path for path in shipped if os.path.exists(path)])
    args = p.parse_args(argv)
    if args.cmd == "evaluate":
        if args.out and len(args.tasks) != 1:
            p.error("--out names the file of one task: give --tasks with one")
        for task in args.tasks:
            doc = evaluate_task(task, args.study, args.episodes, ood=not args.no_ood)
            out = args.out or os.path.join(RESULTS_DIR, f"shipped_{task}.json")
            with open(out, "w") as fh:
                json.dump(doc, fh, indent=1)
            print(f"wrote {out}")
    elif args.cmd == "ship":
        ship(args.study, args.tasks)
    elif args.cmd == "check":
        rows = within_shipped(args.path)
        print("| training seed | setting | env | tuner − | its mean | the shipped seed's 95 % | inside |")
        print("|---|---|---|---|---|---|---|")
        for r in rows:
            print(
                f"| {r['seed']} | {r['setting']} | {r['env'].split('/')[-1]} | {r['versus']} | "
                f"{r['mean_difference']:+.2f} | [{r['shipped_lo']:+.2f}, {r['shipped_hi']:+.2f}] | "
                f"{'yes' if r['inside'] else 'NO'} |"
            )
        outside = [r for r in rows if not r["inside"]]
        print(f"{len(rows) - len(outside)} of {len(rows)} inside the shipped seed's intervals")
        return 1 if outside else 0
    else:
        print(table(args.paths), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
