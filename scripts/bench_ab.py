"""A/B benchmark of the vector env at two checkouts, interleaved in one run; prints JSON.

    python scripts/bench_ab.py --a /path/to/old/checkout --b . [--rounds 3] [--out results/bench_ab.json]

Each round runs, for checkout A then B (each in a fresh process with that checkout first on
``sys.path``): raw ``mj_step`` of 16 models on one thread, the vector env with N = 16 on one and on
two threads, and the Python time per robot per env step (``scripts/bench_vec.py``'s own functions).
Interleaving the two puts both under the same machine load, which these shared machines vary by
tens of percent from minute to minute; the load average is recorded around every measurement.
Benchmarks are not tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
#: What one process measures (run with the checkout's scripts/ and root on sys.path).
PROBE = """
import json, os, sys
sys.path[:0] = [{root!r}, os.path.join({root!r}, "scripts")]
import bench_vec
from jerkadm_env.robots.sim.plant import URPlant
plant = URPlant("pole")
steps = {steps}
raw = max(bench_vec.raw_ticks_per_s(plant.model, 16, plant.n_substeps, steps * bench_vec.TICKS_PER_STEP) for _ in range(2))
one = max(bench_vec.vec_ticks_per_s(16, 1, steps) for _ in range(2))
two = max(bench_vec.vec_ticks_per_s(16, 2, steps) for _ in range(2))
py = min((bench_vec.python_us_per_robot_step(16, steps) for _ in range(2)), key=lambda r: r["python_us"])
print(json.dumps({{"raw_ticks_per_s": round(raw), "one_thread_ratio": round(one / raw, 3),
                  "two_threads_ratio": round(two / raw, 3), "python_us": py["python_us"]}}))
"""


def measure(root: str, steps: int) -> dict:
    """One process's figures for the checkout at ``root``, with the load average around them."""
    before = [round(x, 2) for x in os.getloadavg()]
    env = {**os.environ, "PYTHONPATH": os.path.abspath(root)}
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(root=os.path.abspath(root), steps=steps)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return {**json.loads(out.stdout.strip().splitlines()[-1]), "load_before": before,
            "load_after": [round(x, 2) for x in os.getloadavg()]}  # fmt: skip


def commit_of(root: str) -> str:
    return subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", required=True, help="checkout A (the baseline)")
    p.add_argument("--b", default=os.path.dirname(HERE), help="checkout B (default: this one)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--out")
    args = p.parse_args()
    doc: dict = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "a": {"root": args.a, "commit": commit_of(args.a), "rounds": []},
        "b": {"root": args.b, "commit": commit_of(args.b), "rounds": []},
    }
    for _ in range(args.rounds):
        for side in ("a", "b"):
            doc[side]["rounds"].append(measure(doc[side]["root"], args.steps))
    for side in ("a", "b"):
        rounds = doc[side]["rounds"]
        doc[side]["best"] = {
            "one_thread_ratio": max(r["one_thread_ratio"] for r in rounds),
            "two_threads_ratio": max(r["two_threads_ratio"] for r in rounds),
            "python_us": min(r["python_us"] for r in rounds),
        }
    text = json.dumps(doc, indent=1)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
