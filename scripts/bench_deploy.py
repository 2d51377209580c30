"""Timing of ``jerkadm deploy --sim``: the 500 Hz thread with the tuner in its own process, real-time pacing.

    python scripts/bench_deploy.py [--policy runs/NAME] [--seconds 20] [--out results/bench_deploy.json]

Runs the deploy path (RTDEPlant over the simulated robot, the loop, the
robot's reports read before every speedJ, the safety envelope; the tuner's
process deciding every 50 ticks) on the real clock and reports:

- the compute time of a tick (from the start of its RTDE cycle to its
  ``advance``: reads, robot checks, force estimate, controller, envelope,
  speedJ; at a window's end, the few bytes sent to the tuner), p50/p99/max,
  and the cycles over T = 2 ms;
- the decision latency (from the window's send to the tuner's answer, across
  the two processes), p50/p99, against the decision_delay it must beat;
- the overruns, the lateness, the missed decisions, and the load average.

The simulated physics runs inside ``waitPeriod`` (on a robot it runs in the
controller box), so it is not compute time; here it shares the two cores.
Without ``--policy`` it trains a PPO run of a few env steps with
``configs/ppo_pole.yaml``'s network (64x64 MLP, VecNormalize): inference
costs the same whatever the weights. Not a test: its output is the record
(``results/bench_deploy.json``, with the command, the commit and the load).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

from agents.common.provenance import git_commit  # noqa: E402

#: Goal of the issue: p99 of a tick's compute at most this, ms, and no cycle over T after warm-up.
TARGET_P99_MS = 0.3
#: Env steps of the stand-in PPO run (only its network's shape matters here).
STAND_IN_TIMESTEPS = 64
#: Percentiles reported.
PERCENTILES = (50, 99)
#: Seconds -> milliseconds.
MS = 1e3
#: The timing stops lifted, so that a loaded machine is measured for the whole run instead of stopped (the
#: figures say what the default bounds would have done).
LIFTED = ("--max-lateness", "1e9", "--overrun-streak", "1000000000", "--max-misses", "1000000000")


def stand_in_run(runs_dir: str) -> str:
    """A PPO run of the shipped pole config's network, trained for a few steps."""
    import yaml

    from agents.training.train import TrainConfig, train

    with open(os.path.join(ROOT, "configs", "ppo_pole.yaml")) as fh:
        doc = yaml.safe_load(fh)
    cfg = TrainConfig(
        env_id=doc["env_id"],
        n_envs=1,
        total_timesteps=STAND_IN_TIMESTEPS,
        policy_kwargs=doc["policy_kwargs"],
        algo_kwargs={"n_steps": STAND_IN_TIMESTEPS, "batch_size": 32},
        eval_freq=0,
        progress_bar=False,
        runs_dir=runs_dir,
        name="bench_ppo",
    )
    return train(cfg, verbose=0)


def _stats(xs_s: np.ndarray) -> dict[str, float]:
    xs = np.asarray(xs_s, dtype=np.float64) * MS
    if not len(xs):
        return {}
    return {**{f"p{p}": float(np.percentile(xs, p)) for p in PERCENTILES}, "max": float(np.max(xs)), "n": len(xs)}


def bench(run: str, seconds: float, tmp: str) -> dict:
    """One --sim deploy of ``seconds``; its figures."""
    from agents.cli import build_parser, deploy

    log = os.path.join(tmp, "bench.npz")
    argv = ["deploy", "--sim", "--policy", run, "--duration", str(seconds), "--log", log, *LIFTED]
    parsed = build_parser().parse_args(argv)
    code = deploy.run(parsed)
    data = np.load(log)
    meta = json.loads(str(data["meta"]))
    compute, T = data["compute_s"], float(meta["timing"]["period_ms"]) / MS
    delay = int(meta["decision_delay"])
    latency = data["latency_s"][1:]  # the first decision is made before the run
    tick = _stats(compute)
    return {
        "exit_code": code,
        "status": meta["status"],
        "reason": meta["reason"],
        "cycles": len(compute),
        "tick_compute_ms": tick,
        "cycles_over_T": int(np.sum(compute > T)),
        "cycle_busy_ms": _stats(data["busy_s"]),
        "overruns": int(meta["timing"]["overruns"]),
        "lateness_ms": float(meta["lateness_s"]) * MS,
        "decision_delay_ticks": delay,
        "decision_deadline_ms": delay * T * MS,
        "decision_latency_ms": _stats(latency),
        "decisions_missed": len(meta["missed_windows"]),
        "tuner_inference_ms": _stats(data["inference_s"]),
        "tuner_observe_ms": _stats(data["observe_s"]),
        "tick_p99_meets_target": bool(tick and tick["p99"] <= TARGET_P99_MS),
        "default_stops_would_have_fired": _default_stops(data["busy_s"], T, meta["missed_windows"]),
    }


def _default_stops(busy: np.ndarray, T: float, missed: list[int]) -> dict:
    """When the default bounds (lifted for the benchmark) would have stopped the run, s (None: never)."""
    from agents.deploy.config import DEFAULT_MAX_MISSES as DEFAULT_MISSES
    from jerkadm_env.robots.rtde.plant import DEFAULT_MAX_LATENESS as DEFAULT_LATENESS_S
    from jerkadm_env.robots.rtde.plant import DEFAULT_OVERRUN_STREAK as DEFAULT_STREAK

    late = np.maximum(np.asarray(busy) - T, 0.0)
    over = np.flatnonzero(np.cumsum(late) > DEFAULT_LATENESS_S)
    streak, at = 0, None
    for k, b in enumerate(busy):
        streak = streak + 1 if b > T else 0
        if streak >= DEFAULT_STREAK:
            at = k
            break
    runs = [m for i, m in enumerate(missed) if missed[i : i + DEFAULT_MISSES] == list(range(m, m + DEFAULT_MISSES))]
    return {
        "lateness_at_s": float(over[0] * T) if over.size else None,
        "overrun_streak_at_s": None if at is None else at * T,
        "tuner_missed_window": runs[0] if runs else None,
    }


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=None, help="a training run (default: a stand-in PPO run)")
    ap.add_argument("--seconds", type=float, default=20.0, help="run length, s (20 s: 10,000 cycles)")
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "bench_deploy.json"))
    args = ap.parse_args(argv)
    if not args.seconds > 0:
        ap.error(f"--seconds must be positive, got {args.seconds!r}")
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        run = args.policy or stand_in_run(tmp)
        before = _uptime()
        figures = bench(run, args.seconds, tmp)
        after = _uptime()
    doc = {
        "command": " ".join(["python", "scripts/bench_deploy.py", *(argv if argv is not None else sys.argv[1:])]),
        "commit": git_commit(mark_uncommitted=True),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "wall_seconds": round(time.time() - t0, 1),
        "what": "jerkadm deploy --sim, real-time pacing, PPO (64x64 MLP, VecNormalize) in its own process, one "
        "decision per 50 ticks; tick compute = cycle start to advance (speedJ sent); the timing stops lifted "
        f"({' '.join(LIFTED)}) so that the whole run is measured",
        "target": {"tick_compute_p99_ms": TARGET_P99_MS, "cycles_over_T": 0},
        "uptime_before": before,
        "uptime_after": after,
        "load_average_after": os.getloadavg(),
        "figures": figures,
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(doc, fh, indent=2)
    print(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
