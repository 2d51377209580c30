"""Are the action's ranges too narrow? Settings at and beyond the corner the last round's tuner pinned.

    python scripts/range_probe.py            # results/range_probe.json

The last round's PoleContact tuner, at contact, pinned J and J_s at their minimum and H at its
maximum, which suggested widening the ranges (within condition (28), P_MAX moving with J_MIN).
This probe plays Table 1 until the first contact and a candidate setting after it, on 10 EVAL
seeds of PoleContact-v0 (the robot's unknowns drawn, decisions 20 ms into each window), with the
codec's ranges widened for the probe only (J down to 5, J_s to 1, H up to 2e5 1/s, P up to 1.6 s),
so that settings beyond today's corner can be played. Every setting keeps (28): P = A/J - T + margin.
A setting that beat Table 1 beyond the corner would argue for wider ranges; none did.
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from tuner_study import write_result  # noqa: E402  (a sibling script)

from agents.common.provenance import git_commit  # noqa: E402

OUT = os.path.join("results", "range_probe.json")
EPISODES = 10
#: The widened ranges of the probe (rad/s^3, rad/s^3, 1/s, s).
WIDE = {"J_MIN": 5.0, "JS_MIN": 1.0, "H_MAX": 2e5, "P_MAX": 1.6}
#: name -> (J, J_s, H, J_y) after the first contact; P = A/J - T + margin.
SETTINGS = {
    "today's corner (J 30, Js 10, H 2e4, Jy 0.01 J)": (30.0, 10.0, 2e4, 0.3),
    "today's corner, Jy = J": (30.0, 10.0, 2e4, 30.0),
    "J 10 (beyond)": (10.0, 10.0, 2e4, 0.1),
    "J 10, Js 2, H 1e5 (beyond)": (10.0, 2.0, 1e5, 0.1),
    "J 30, Js 2, H 1e5 (beyond)": (30.0, 2.0, 1e5, 0.3),
    "J 15, Js 5, H 5e4 (beyond)": (15.0, 5.0, 5e4, 0.15),
    "J 100, Js 10, H 2e4": (100.0, 10.0, 2e4, 1.0),
}


def main() -> int:
    import gymnasium as gym

    import jerkadm_env  # noqa: F401
    import jerkadm_env.envs.codec as codec
    from jerkadm_env.control.admittance import LimiterParams
    from jerkadm_env.envs import EVAL_SEEDS

    for key, value in WIDE.items():
        setattr(codec, key, value)  # the probe's own process only
    table1 = LimiterParams.table1()

    def play(after_contact: LimiterParams) -> list[float]:
        returns = []
        for seed in EVAL_SEEDS[:EPISODES]:
            env = gym.make("jerkadm/PoleContact-v0").unwrapped
            env.reset(seed=seed)
            before, after = env.params_to_action(table1), env.params_to_action(after_contact)
            total, touched, done = 0.0, False, False
            while not done:
                _, r, term, trunc, info = env.step(after if touched else before)
                total += r
                done = term or trunc
                touched = touched or info["contact"]
            returns.append(total)
        return returns

    rows = {"Table 1 throughout": play(table1)}
    for name, (J, Js, H, Jy) in SETTINGS.items():
        P = max(table1.A / J - 0.002, 0.0) + codec.P_MARGIN
        rows[name] = play(table1.replace(J=J, Js=Js, H=H, Jy=Jy, P=P))
        print(f"{name}: mean return {np.mean(rows[name]):.2f}", flush=True)
    doc = {
        "command": "python scripts/range_probe.py",
        "commit": git_commit(mark_uncommitted=True),
        "load_average": os.getloadavg(),
        "seeds": list(EVAL_SEEDS[:EPISODES]),
        "widened_ranges": WIDE,
        "mean_return": {k: float(np.mean(v)) for k, v in rows.items()},
        "returns": rows,
    }
    write_result(OUT, doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
