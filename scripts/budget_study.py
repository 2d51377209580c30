"""The training budget study: the same PoleContact config trained longer, against the same baselines.

    python scripts/budget_study.py --run 400k=DIR --run 800k=DIR --out results/budget_pole.json
    python scripts/budget_study.py --table results/budget_pole.json   # the markdown table, with the oracle
    python scripts/budget_study.py --by-plant results/wide_robot_pole.json results/wide_robot_pole_s2.json
    python scripts/budget_study.py --run s0=runs/sel/sel_s0/best ... --out results/selection_pole.json

The last form evaluates the policies a run chose on the VALIDATION_SEEDS during training
(``runs/NAME/best/``, ``eval_freq`` of the config); their ``selection.json`` goes into the JSON.

Each run is one training seed of ``configs/scratch_pole.yaml`` (or a variant of it) saved at a given number of env steps
(a run directory, or a checkpoint of one beside its run's ``config.yaml``). Each is evaluated on the
20 EVAL seeds (never trained on) against the shipped BestFixed (``models/pole``: searched with
400,000 env steps), Table 1, cN and plain admittance, randomised and on the paper's nominal setting,
paired by seed with 95 % bootstrap intervals (the protocol of ``scripts/ship_results.py``). The JSON
holds the command, the commit, the load average and every episode's return. Long runs are not tests.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from ship_results import TUNER, compare  # noqa: E402  (a sibling script)
from tuner_study import write_result  # noqa: E402  (a sibling script)

#: The shipped PoleContact BestFixed: the constant the tuner must beat.
BEST_FIXED = os.path.join("models", "pole", "best_fixed_PoleContact-v0.json")
ENV_ID = "jerkadm/PoleContact-v0"
#: The per-episode hindsight oracle of the same EVAL seeds (``jerkadm headroom``): no constant beats it.
HEADROOM = os.path.join("results", "shipped_headroom_pole", "headroom.json")
#: What a run directory needs to load (a checkpoint has the last two; its run has the config).
RUN_FILES = ("config.yaml", "model.zip", "vecnormalize.pkl")


def as_run_dir(path: str, work: str) -> str:
    """``path`` itself when it is a run directory; a checkpoint joined with its run's config otherwise."""
    if os.path.exists(os.path.join(path, "config.yaml")):
        return path
    config = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(path))), "config.yaml")
    if not os.path.exists(config):
        raise SystemExit(f"{path}: neither a run directory nor a checkpoint beside its run's config.yaml")
    out = os.path.join(work, os.path.basename(os.path.normpath(path)))
    os.makedirs(out)
    for name, src in zip(RUN_FILES, (config, *(os.path.join(path, n) for n in RUN_FILES[1:])), strict=True):
        shutil.copy2(src, os.path.join(out, name))
    return out


def table(path: str, headroom: str = HEADROOM) -> str:
    """Markdown: per run, the tuner's paired differences and how it stands against the per-episode oracle."""
    import numpy as np

    with open(path) as fh:
        doc = json.load(fh)
    with open(headroom) as fh:
        oracle = {r["seed"]: r["oracle"] for r in json.load(fh)["per_seed"]}
    lines = [
        "| run | setting | tuner − | mean difference of return [95 %] | higher on |",
        "|---|---|---|---|---|",
    ]
    notes = []
    for run in doc["runs"]:
        for setting in ("randomised", "nominal"):
            for r in run[setting]["paired"]:
                if r["versus"] in ("BestFixed", "Table1"):
                    lines.append(
                        f"| {run['label']} | {setting} | {r['versus']} | {r['mean_difference']:+.2f} "
                        f"[{r['lo']:+.2f}, {r['hi']:+.2f}] | {r['higher_on']}/{r['seeds']} |"
                    )
        eps = run["randomised"]["episodes"]
        tuner = {e["seed"]: e["return"] for e in eps if e["policy"] == TUNER}
        fixed = {e["seed"]: e["return"] for e in eps if e["policy"] == "BestFixed"}
        seeds = [s for s in tuner if s in oracle]
        d = np.array([tuner[s] - oracle[s] for s in seeds])
        gap = np.array([oracle[s] - fixed[s] for s in seeds])
        notes.append(
            f"{run['label']}: tuner − oracle {d.mean():+.2f} on average, >= 0 on {int((d >= 0).sum())}/{len(seeds)} "
            f"seeds (lowest {d.min():+.2f}); oracle − BestFixed {gap.mean():+.2f} on average (largest {gap.max():+.2f})"
        )
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def by_plant(paths: list[str], headroom: str = HEADROOM) -> str:
    """Markdown: each EVAL seed's drawn servo bandwidth (Hz) and pole stiffness scale, slowest servo
    first, with every run's tuner − oracle return on it (the runs of the written studies at ``paths``)."""
    import gymnasium as gym

    import jerkadm_env  # noqa: F401  (registers the envs)

    with open(headroom) as fh:
        oracle = {r["seed"]: r["oracle"] for r in json.load(fh)["per_seed"]}
    runs = {}
    for path in paths:
        with open(path) as fh:
            for run in json.load(fh)["runs"]:
                eps = run["randomised"]["episodes"]
                runs[run["label"]] = {e["seed"]: e["return"] for e in eps if e["policy"] == TUNER}
    env = gym.make(ENV_ID).unwrapped  # the standard draws, as the studies evaluate
    plant = {}
    for seed in oracle:
        env.reset(seed=seed)
        cfg = env.experiment.cfg
        plant[seed] = (cfg.servo_bandwidth, cfg.pole_stiffness_scale)
    env.close()
    lines = [
        "| seed | servo (Hz) | pole stiffness | " + " | ".join(f"{label} − oracle" for label in runs) + " |",
        "|---|---|---|" + "---|" * len(runs),
    ]
    for seed in sorted(oracle, key=lambda s: plant[s][0]):
        diffs = " | ".join(f"{r[seed] - oracle[seed]:+.2f}" if seed in r else "" for r in runs.values())
        lines.append(f"| {seed} | {plant[seed][0]:.1f} | {plant[seed][1]:.2f} | {diffs} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Evaluate each ``--run LABEL=DIR`` and write the JSON (or print the table of one)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--table", metavar="JSON", help="print the markdown table of a written study and stop")
    p.add_argument("--by-plant", nargs="+", metavar="JSON", help="print each seed's plant and tuner − oracle, and stop")
    p.add_argument("--headroom", default=HEADROOM, help="the oracle's headroom.json for --table and --by-plant")
    p.add_argument("--run", action="append", help="LABEL=DIR (a run directory or a checkpoint)")
    p.add_argument("--best-fixed", default=BEST_FIXED)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--out", default=os.path.join("results", "budget_pole.json"))
    args = p.parse_args(argv)
    if args.table:
        print(table(args.table, args.headroom), end="")
        return 0
    if args.by_plant:
        print(by_plant(args.by_plant, args.headroom), end="")
        return 0
    if not args.run:
        p.error("give --run LABEL=DIR (one or more), --table JSON or --by-plant JSON ...")

    from agents.common.provenance import environment, git_commit
    from agents.evaluation.evaluate import load_run
    from agents.evaluation.policies import BASELINES, BestFixed
    from jerkadm_env.envs import EVAL_SEEDS

    seeds = list(EVAL_SEEDS[: args.episodes])
    fixed = BestFixed.load(args.best_fixed)
    baselines = [make() for make in BASELINES.values()]
    doc: dict = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "commit": git_commit(),
        "best_fixed": args.best_fixed,
        "eval_seeds": seeds,
        "load_at_start": os.getloadavg(),
        "environment": environment(),
        "runs": [],
    }
    with tempfile.TemporaryDirectory() as work:
        for spec in args.run:
            label, _, path = spec.partition("=")
            t0 = time.time()
            tuner = load_run(as_run_dir(path, work), name=TUNER)
            row = {
                "label": label,
                "path": path,
                "randomised": compare([tuner, fixed, *baselines], [ENV_ID], seeds),
                "nominal": compare([tuner, fixed, *baselines], [ENV_ID], seeds, {"randomize": False}),
                "seconds": round(time.time() - t0, 1),
            }
            selection = os.path.join(path, "selection.json")
            if os.path.exists(selection):
                with open(selection) as fh:
                    row["selection"] = json.load(fh)
            doc["runs"].append(row)
            for setting in ("randomised", "nominal"):
                for r in row[setting]["paired"]:
                    print(
                        f"{label} {setting}: tuner - {r['versus']} {r['mean_difference']:+.2f} "
                        f"[{r['lo']:+.2f}, {r['hi']:+.2f}] ({r['higher_on']}/{r['seeds']})",
                        flush=True,
                    )
    doc["load_at_end"] = os.getloadavg()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_result(args.out, doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
