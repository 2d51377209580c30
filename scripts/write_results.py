"""Run the benchmarks and keep their figures as JSON under results/, with the command and commit.

    python scripts/write_results.py bench [NAME ...]  # runs bench_controller.py and bench_vec.py (or those named), writes results/
    python scripts/write_results.py table     # the README's speed table, from results/ (markdown)

Long runs are not tests: their output files are the record the README's tables are built from.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

from agents.common.provenance import git_commit  # noqa: E402

RESULTS = os.path.join(ROOT, "results")
BENCHES = {
    "bench_controller": [sys.executable, os.path.join(HERE, "bench_controller.py")],
    "bench_vec": [sys.executable, os.path.join(HERE, "bench_vec.py")],
}


def bench(names: list[str] | None = None) -> None:
    os.makedirs(RESULTS, exist_ok=True)
    for name, cmd in BENCHES.items():
        if names and name not in names:
            continue
        load_start = [round(x, 2) for x in os.getloadavg()]
        t0 = time.time()
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=ROOT).stdout
        doc = {
            "command": " ".join(["python", os.path.relpath(cmd[1], ROOT)] + cmd[2:]),
            "commit": git_commit(mark_uncommitted=True),
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
            "wall_seconds": round(time.time() - t0, 1),
            "load_average_start_end": [load_start, [round(x, 2) for x in os.getloadavg()]],
            "figures": json.loads(out),
        }
        with open(os.path.join(RESULTS, f"{name}.json"), "w") as fh:
            json.dump(doc, fh, indent=2)
        print(f"wrote results/{name}.json")


def table() -> str:
    with open(os.path.join(RESULTS, "bench_controller.json")) as fh:
        ctrl = json.load(fh)
    with open(os.path.join(RESULTS, "bench_vec.json")) as fh:
        vec = json.load(fh)
    c, v = ctrl["figures"], vec["figures"]
    rows = [
        "| figure | measured | target |",
        "|---|---|---|",
        f"| one 6-DOF controller step, compiled / ruckig update, same run | {c['single_6dof_us']} µs / "
        f"{c['ruckig_update_us']} µs = {c['single_over_ruckig']} | <= 1 |",
        f"| the same step, numpy reference | {c['single_6dof_us_numpy']} µs | |",
        f"| single env / raw `mj_step` of one model | {v['single_env']['ratio']} | >= 0.5 |",
    ]
    targets = v.get("targets", {})
    for r in v["vector_env"]:
        rows.append(
            f"| vector env, N = {r['num_envs']}: 1 thread / 2 threads, against raw physics of N models "
            f"in 1 thread | {r['one_thread_ratio']} / {r['two_threads_ratio']} "
            f"({r['one_thread_ticks_per_s']:,} / {r['two_threads_ticks_per_s']:,} env-ticks/s) | "
            + (
                f">= {targets.get('vector_16_one_thread_ratio')} / >= {targets.get('vector_16_two_threads_ratio')} |"
                if r["num_envs"] == 16
                else "|"
            )
        )
    if "python_per_robot_step_n16" in v:
        p = v["python_per_robot_step_n16"]
        rows.append(
            f"| Python per robot per env step outside the compiled calls (N = 16, 1 thread) | "
            f"{p['python_us']} µs (compiled: {p['compiled_us']} µs) | <= {targets.get('python_us_per_robot_step')} µs |"
        )
    rows.append(
        f"| the machine's own two-thread speedup on bare `mj_step`, same run | "
        f"{v.get('machine_two_thread_speedup_bare_physics', 'n/a')} | about 2 on two free cores |"
    )
    rows.append(
        f"| memory per sub-env | {v['memory_mb_per_subenv']} MB | <= {targets.get('memory_mb_per_subenv', 30)} MB |"
    )
    rows.append(
        f"| numba compile on first use: cold / from the cache | {v['first_use_cold_s']} s / "
        f"{v['first_use_cached_s']} s | |"
    )
    rows.append("")
    load = vec.get("load_average_start_end")
    rows.append(
        f"Commit {vec['commit'][:12]}, {vec['machine']}, {vec['date']}"
        + (f", load average {load[0][0]} at the start, {load[1][0]} at the end." if load else ".")
    )
    return "\n".join(rows)


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "table"
    if what == "bench":
        bench(sys.argv[2:])
    print(table())
