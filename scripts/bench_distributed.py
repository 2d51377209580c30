"""BestFixed search on a PostgreSQL server of its own: trials per minute with 1 and 2 workers,
and how long a killed worker's trials take to be failed and played again. Prints JSON.

    python scripts/bench_distributed.py [--budget 6400] [--out results/bench_distributed.json]

Defaults of ``jerkadm tune-fixed`` throughout (batch 8, 4 episodes per trial, heartbeat every
5 s, grace period 20 s) on ``jerkadm/PoleContact-v0`` (40 env steps an episode).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

import optuna
from optuna.trial import TrialState

from agents.search.best_fixed import GRACE_PERIOD, HEARTBEAT_INTERVAL, study_progress, tune_fixed

# the test suite's PostgreSQL helper (tests/pgserver.py)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "tests"))
from pgserver import PostgresServer  # noqa: E402

ENV = "jerkadm/PoleContact-v0"
#: Seconds between looks at the study while waiting for the kill's consequences.
POLL = 0.1
TIMEOUT = 600.0


def throughput(url: str, workers: int, budget: int) -> dict:
    res = tune_fixed(ENV, budget, storage=url, study_name=f"throughput_{workers}", n_workers=workers, verbose=False)
    return {
        "workers": workers,
        "trials": res["trials"],
        "env_steps": res["env_steps"],
        "seconds": round(res["seconds"], 1),
        "trials_per_minute": round(60.0 * res["trials"] / res["seconds"], 1),
    }


def retry_after_kill(url: str, budget: int) -> dict:
    """Kill one of two workers mid-trial; time until its trials are FAIL and until a retry is COMPLETE."""
    name = "killed"
    cmd = [
        sys.executable,
        "-m",
        "agents.cli",
        "tune-fixed",
        "--storage",
        url,
        "--study-name",
        name,
        "--budget",
        str(budget),
        "--workers",
        "2",
        "--out",
        os.devnull,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    def trials(*states):
        try:
            return optuna.load_study(study_name=name, storage=url).get_trials(states=states or None)
        except KeyError:
            return []

    t0 = time.monotonic()
    while True:
        held = [t for t in trials(TrialState.RUNNING) if "worker" in t.user_attrs]
        if held or time.monotonic() - t0 > TIMEOUT:
            break
        time.sleep(POLL)
    victim = held[0].user_attrs["worker"]
    victim_trials = {t.number for t in trials(TrialState.RUNNING) if t.user_attrs.get("worker") == victim}
    os.kill(int(victim.rsplit(":", 1)[1]), signal.SIGKILL)
    t_kill = time.monotonic()
    t_fail = t_retry = None
    while time.monotonic() - t_kill < TIMEOUT and (t_fail is None or t_retry is None):
        ts = trials()
        if t_fail is None and all(t.state == TrialState.FAIL for t in ts if t.number in victim_trials):
            t_fail = time.monotonic() - t_kill
        done = [
            t
            for t in ts
            if t.state == TrialState.COMPLETE and set(t.system_attrs.get("retry_history", [])) & victim_trials
        ]
        if t_retry is None and done:
            t_retry = time.monotonic() - t_kill
        time.sleep(POLL)
    _, err = proc.communicate(timeout=TIMEOUT)
    progress = study_progress(optuna.load_study(study_name=name, storage=url))
    return {
        "killed_trials": len(victim_trials),
        "seconds_to_fail": round(t_fail, 1),
        "seconds_to_retried_complete": round(t_retry, 1),
        "exit_code": proc.returncode,
        "env_steps": progress["env_steps"],
        "budget": budget,
        "left_running": progress["RUNNING"],
        "left_waiting": progress["WAITING"],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--budget", type=int, default=6400, help="env steps per search (default 6400: 5 batches of 8 trials)"
    )
    p.add_argument("--out", default=None, help="also write the JSON here")
    args = p.parse_args()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    doc = {
        "env_id": ENV,
        "cpus": os.cpu_count(),
        "load_average_at_start": [round(x, 2) for x in os.getloadavg()],
        "heartbeat_interval_s": HEARTBEAT_INTERVAL,
        "grace_period_s": GRACE_PERIOD,
    }
    with PostgresServer() as pg:
        doc["throughput"] = [throughput(pg.url, w, args.budget) for w in (1, 2)]
        doc["killed_worker"] = retry_after_kill(pg.url, args.budget)
    doc["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    text = json.dumps(doc, indent=2)
    print(text)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
