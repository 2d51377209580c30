"""The distilled preference-conditioned pole tuner against the BestFixed searched at each w.

Teachers, each the shipped pole recipe trained at one trade-off w (``configs/preference_teachers/``),
are distilled into one tuner that observes w (``configs/distill_preference_pole.yaml``). This
script plays, at each w of the front, that w's teacher, every distilled student given, and the
BestFixed searched at that w (``results/preference_bf/``), on the same seeds, and writes
``results/<name>.json``: per w and policy the mean [95 % bootstrap interval] of the return and of
the vibration and responsiveness costs per step, each one's paired difference (seed by seed)
from BestFixed,
and whether both mean costs are <= BestFixed's (the issue's goal):

    python scripts/preference_distill.py --seeds validation --name preference_teachers_validation
    python scripts/preference_distill.py --seeds eval --students runs/preference_s0 runs/preference_s1 \
        runs/preference_s2 --name preference_distill_pole
    python scripts/preference_distill.py --table results/preference_distill_pole.json   # the README's table

``--teachers`` gives the teacher of each w as W=RUN (default: the distillation config's); a
teacher trained at another w' is asked as at w' (``AtTradeOff``, as ``retarget: true`` distils it).

``--calibrate`` chooses which teacher answers each w, on the VALIDATION seeds: a policy's costs do
not depend on the w it is played at (w only weighs them in the reward), so each teacher is played
once at its own w' and each BestFixed once; the teacher of w is then, among those whose two mean
costs are both <= BestFixed(w)'s, the one of the highest return at w (-(w vibration + (1 - w)
responsiveness) per step); where none is, the teacher trained at w:

    python scripts/preference_distill.py --calibrate --seeds validation --teachers 0=runs/pt_w0 \
        0.25=runs/pt_w0.25 ... --name preference_calibration
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from tuner_study import RESULTS_DIR, write_result  # noqa: E402

from agents.common.provenance import git_commit  # noqa: E402

#: The distillation config whose teachers are the default.
DISTILL_CONFIG = "configs/distill_preference_pole.yaml"
#: Where each w's BestFixed JSON lies (``preference_study.py --write-bf``).
BF_DIR = "results/preference_bf"
#: The costs the goal compares.
COSTS = ("vibration", "responsiveness")


def _teachers(args) -> dict[float, str]:
    from agents.training.distill import load_distill_config, parse_task

    if args.teachers:
        return {float(w): run for w, _, run in (t.partition("=") for t in args.teachers)}
    doc = load_distill_config(DISTILL_CONFIG)
    return {float(parse_task(key)[1]): run for key, run in doc["teachers"].items()}


def _best_fixed(args, w: float, name: str | None = None):
    """The BestFixed searched at ``w`` (``--bf-dir``), to be played at the evaluation's own w."""
    from agents.evaluation.policies import BestFixed

    bf = BestFixed.load(os.path.join(args.bf_dir, f"best_fixed_w{w:g}.json"))
    bf.env_kwargs = {}  # the episode's w is the evaluation's
    if name is not None:
        bf.name = name
    return bf


def table(path: str) -> str:
    """Per w and policy: the costs, the return's paired difference from BestFixed, the goal's verdict."""
    with open(path) as fh:
        doc = json.load(fh)
    out = "| w | policy | vibration cost / step; − BestFixed | responsiveness cost / step; − BestFixed | return − BestFixed | both costs ≤ BestFixed's |\n"
    out += "|---|---|---|---|---|---|\n"
    for w, rows in doc["by_w"].items():
        for r in rows:
            cells = []
            for m in COSTS:
                cell = f"{r[m]:.3f} [{r[m + '_lo']:.3f}, {r[m + '_hi']:.3f}]"
                p = r.get(f"{m}_minus_best_fixed")
                cells.append(cell + (f"; {p['mean_difference']:+.3f} [{p['lo']:+.3f}, {p['hi']:+.3f}]" if p else ""))
            d = r.get("return_minus_best_fixed")
            diff = f"{d['mean_difference']:+.2f} [{d['lo']:+.2f}, {d['hi']:+.2f}]" if d else ""
            verdict = {True: "yes", False: "no", None: ""}[r.get("both_costs_le_best_fixed")]
            out += f"| {w} | {r['policy']} | " + " | ".join(cells) + f" | {diff} | {verdict} |\n"
    return out


def calibrate(teachers: dict[float, str], weights: list[float], seeds: list[int], args, doc: dict) -> None:
    """Each teacher's and each BestFixed's costs on ``seeds``, and each w's choice (module doc) into ``doc``."""
    from agents.evaluation.evaluate import evaluate, summarize
    from agents.training.runs import load_checked

    costs: dict[str, dict] = {}
    for w_own, run in sorted(teachers.items()):
        pol = load_checked(run, name=f"teacher w'={w_own:g}")
        (row,) = summarize(evaluate([pol], [args.env_id], seeds, env_kwargs={"preference": w_own}, verbose=False))
        costs[f"teacher {w_own:g}"] = row
    for w in weights:
        bf = _best_fixed(args, w, name=f"BestFixed w={w:g}")
        (row,) = summarize(evaluate([bf], [args.env_id], seeds, env_kwargs={"preference": w}, verbose=False))
        costs[f"BestFixed {w:g}"] = row
    doc["costs"] = costs
    doc["choice"] = {}
    for w in weights:
        bf = costs[f"BestFixed {w:g}"]
        own = {w_own: costs[f"teacher {w_own:g}"] for w_own in teachers}
        fits = [w_own for w_own, c in own.items() if all(c[m] <= bf[m] for m in COSTS)]
        score = {w_own: -(w * own[w_own]["vibration"] + (1 - w) * own[w_own]["responsiveness"]) for w_own in fits}
        chosen = max(fits, key=lambda x: score[x]) if fits else w
        doc["choice"][f"{w:g}"] = {"teacher_trained_at": chosen, "dominating": sorted(fits)}
        print(f"w={w:g}: BestFixed vib {bf['vibration']:.3f} resp {bf['responsiveness']:.3f}; dominated by the "
              f"teachers at {sorted(fits)}; chosen: {chosen:g}", flush=True)  # fmt: skip
    for name, r in costs.items():
        print(f"{name:>16}: vibration {r['vibration']:.3f}, responsiveness {r['responsiveness']:.3f}")


def main(argv: list[str] | None = None) -> int:
    if argv is None and len(sys.argv) == 3 and sys.argv[1] == "--table":
        print(table(sys.argv[2]), end="")
        return 0
    from agents.training.runs import load_checked
    from jerkadm_env.envs import EVAL_SEEDS, VALIDATION_SEEDS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", choices=("validation", "eval"), required=True)
    p.add_argument("--episodes", type=int, default=None, help="the first N seeds (default: all of the set)")
    p.add_argument("--teachers", nargs="*", default=None, metavar="W=RUN")
    p.add_argument("--students", nargs="*", default=[], metavar="RUN", help="distilled runs (preference: random)")
    p.add_argument("--bf-dir", default=BF_DIR)
    p.add_argument("--env-id", default="jerkadm/PoleContact-v0")
    p.add_argument("--name", required=True)
    p.add_argument("--calibrate", action="store_true", help="choose each w's teacher (module doc)")
    p.add_argument("--weights", type=float, nargs="+", default=[0.0, 0.25, 0.5, 0.75, 1.0])
    args = p.parse_args(argv)
    seeds = list(EVAL_SEEDS if args.seeds == "eval" else VALIDATION_SEEDS)[: args.episodes]
    teachers = _teachers(args)
    students = [load_checked(run, name=f"student {os.path.basename(os.path.normpath(run))}") for run in args.students]
    doc = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "commit": git_commit(mark_uncommitted=True),
        "seeds": args.seeds,
        "seed_list": seeds,
        "teachers": {f"{w:g}": run for w, run in teachers.items()},
        "students": list(args.students),
        "best_fixed_dir": args.bf_dir,
        "load_at_start": list(os.getloadavg()),
    }
    t0 = time.time()
    if args.calibrate:
        calibrate(teachers, args.weights, seeds, args, doc)
    else:
        doc["by_w"] = _front(teachers, students, seeds, args)
    doc["seconds"] = round(time.time() - t0, 1)
    doc["load_at_end"] = list(os.getloadavg())
    os.makedirs(RESULTS_DIR, exist_ok=True)
    write_result(os.path.join(RESULTS_DIR, f"{args.name}.json"), doc)
    return 0


def _front(teachers: dict[float, str], students: list, seeds: list[int], args) -> dict[str, list]:
    """At each w of ``teachers``: its teacher, the students and BestFixed(w), summarised (module doc)."""
    from agents.evaluation.evaluate import evaluate, paired_differences, summarize
    from agents.training.distill import teacher_at
    from agents.training.runs import load_checked

    by_w: dict[str, list] = {}
    for w, run in sorted(teachers.items()):
        bf = _best_fixed(args, w)
        # a teacher trained at another w is asked as at its own, as a retargeted distillation asks it
        pols = [teacher_at(load_checked(run, name="teacher"), w, retarget=True, where=run), *students, bf]
        episodes = evaluate(pols, [args.env_id], seeds, env_kwargs={"preference": w}, verbose=False)
        rows = summarize(episodes)
        by = {r["policy"]: r for r in rows}
        diffs = {
            metric: {d["policy"]: d for d in paired_differences(episodes, metric) if d["versus"] == bf.name}
            for metric in ("return", *COSTS)
        }
        for r in rows:
            if r["policy"] == bf.name:
                continue
            for metric, by_policy in diffs.items():  # paired, seed by seed: policy - BestFixed
                r[f"{metric}_minus_best_fixed"] = by_policy.get(r["policy"])
            r["both_costs_le_best_fixed"] = all(r[m] <= by[bf.name][m] for m in COSTS)
        by_w[f"{w:g}"] = rows
        print(f"w={w:g}: " + "; ".join(
            f"{r['policy']} vib {r['vibration']:.3f} resp {r['responsiveness']:.3f} ret {r['return']:.2f}"
            + (" BOTH<=" if r.get("both_costs_le_best_fixed") else "")
            for r in rows
        ), flush=True)  # fmt: skip
    return by_w


if __name__ == "__main__":
    sys.exit(main())
