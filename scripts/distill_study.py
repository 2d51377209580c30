"""The distilled general tuner's study: choose its settings on the VALIDATION seeds, never the EVAL ones.

    python scripts/distill_study.py validate RUN [RUN ...] [--episodes 10] [--out results/X.json]

Each run (a ``jerkadm distill`` or ``jerkadm train`` directory) plays HandGuide, PoleContact and
Circle6D on the first ``--episodes`` VALIDATION_SEEDS against each task's shipped BestFixed
(``models/mixed/best_fixed_*.json``, 400,000 env steps of search each), paired by seed. The EVAL
seeds are for the final table only (``scripts/ship_results.py evaluate STUDY --tasks general``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

#: Each task of the general env with its BestFixed (searched with 400,000 env steps, shipped).
TASK_BEST_FIXED = {
    "jerkadm/HandGuide-v0": "models/mixed/best_fixed_HandGuide-v0.json",
    "jerkadm/PoleContact-v0": "models/mixed/best_fixed_PoleContact-v0.json",
    "jerkadm/Circle6D-v0": "models/mixed/best_fixed_Circle6D-v0.json",
}


def validate(runs: list[str], episodes: int) -> dict:
    """Every run against each task's BestFixed on the VALIDATION seeds: paired differences of return."""
    from agents.common.provenance import environment, git_commit
    from agents.evaluation.evaluate import evaluate, paired_differences
    from agents.evaluation.policies import BestFixed
    from agents.training.runs import load_run
    from jerkadm_env.envs import VALIDATION_SEEDS

    seeds = list(VALIDATION_SEEDS[:episodes])
    doc: dict = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "commit": git_commit(),
        "validation_seeds": seeds,
        "load_at_start": os.getloadavg(),
        "environment": environment(),
        "runs": {},
    }
    for run in runs:
        tuner = load_run(run, name="tuner")
        doc["runs"][run] = {}
        for env_id, path in TASK_BEST_FIXED.items():
            eps = evaluate([tuner, BestFixed.load(path)], [env_id], seeds, env_kwargs={}, verbose=False)
            paired = [r for r in paired_differences(eps) if r["policy"] == "tuner"][0]
            doc["runs"][run][env_id] = paired
            print(
                f"{run} {env_id}: tuner - BestFixed {paired['mean_difference']:+.2f} "
                f"[{paired['lo']:+.2f}, {paired['hi']:+.2f}] ({paired['higher_on']}/{paired['seeds']})",
                flush=True,
            )
    doc["load_at_end"] = os.getloadavg()
    return doc


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("validate")
    p.add_argument("runs", nargs="+")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--out", default=None)
    args = parser.parse_args()
    doc = validate(args.runs, args.episodes)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(doc, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
