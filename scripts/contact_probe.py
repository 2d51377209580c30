"""Where the shipped pole tuner is below the hindsight oracle: is it its setting at contact?

    python scripts/contact_probe.py            # results/contact_probe_pole.json

For each EVAL seed of PoleContact-v0 (the standard draws), this plays the shipped tuner
(``models/pole``) three ways and writes every return beside the per-episode hindsight oracle
(``results/shipped_headroom_pole/headroom.json``: the best of 96 constant settings):

- ``tuner``: the tuner throughout;
- ``oracle_at_contact``: the tuner until the episode's first contact, then the oracle's constant
  setting of that episode;
- ``corner_at_contact``: the tuner until the first contact, then the corner of the ranges that the
  tuner pins on most seeds in contact (J and J_s at their minimum, P and H at their maximum).

It also writes the tuner's own median J, J_s, H (and P) before and after the first contact, with
the seed's servo bandwidth (Hz) and pole stiffness scale. Long runs are not tests; this one takes
about 10 s.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from tuner_study import write_result  # noqa: E402  (a sibling script)

from agents.common.provenance import environment, git_commit  # noqa: E402

OUT = os.path.join("results", "contact_probe_pole.json")
ENV_ID = "jerkadm/PoleContact-v0"
TUNER_RUN = os.path.join("models", "pole")
HEADROOM = os.path.join("results", "shipped_headroom_pole", "headroom.json")
#: The action of the ranges' corner: J, J_y (as a share of J) and J_s at their minimum, P and H at their maximum.
CORNER = (-1.0, -1.0, -1.0, 1.0, 1.0)
#: The limiter fields reported, in the order of the action's groups.
FIELDS = ("J", "Js", "H", "P")
MODES = ("tuner", "oracle_at_contact", "corner_at_contact")


def play(tuner, seed: int, mode: str, oracle_action) -> dict:
    """One episode from ``reset(seed=seed)``: its return and the tuner's median settings before and after contact."""
    import gymnasium as gym

    env = gym.make(ENV_ID, disable_env_checker=True, **getattr(tuner, "env_kwargs", {}))
    obs, _ = env.reset(seed=seed)
    sim = env.unwrapped
    ret, settings = 0.0, {"free": [], "contact": []}
    after = {"oracle_at_contact": oracle_action, "corner_at_contact": np.array(CORNER, dtype=np.float32)}.get(mode)
    while True:
        touched = bool(sim.experiment.contact[: sim.experiment.k].any())  # a contact before this step
        action, _ = tuner.predict(obs, deterministic=True)
        if touched and after is not None:
            action = after
        obs, reward, terminated, truncated, _ = env.step(action)
        ret += float(reward)
        lim = sim.limiter
        settings["contact" if touched else "free"].append([float(np.ravel(getattr(lim, f))[0]) for f in FIELDS])
        if terminated or truncated:
            break
    plant = sim.experiment.cfg
    env.close()
    medians = {
        k: dict(zip(FIELDS, np.median(v, axis=0).tolist(), strict=True)) if v else None for k, v in settings.items()
    }
    return {
        "return": ret,
        "servo_bandwidth_hz": float(plant.servo_bandwidth),
        "pole_stiffness_scale": float(plant.pole_stiffness_scale),
        "median_free": medians["free"],
        "median_contact": medians["contact"],
    }


def main() -> int:
    from agents.evaluation.evaluate import load_run

    t0 = time.time()
    tuner = load_run(TUNER_RUN, name="tuner")
    with open(HEADROOM) as fh:
        oracle = {r["seed"]: r for r in json.load(fh)["per_seed"]}
    doc: dict = {
        "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
        "commit": git_commit(),
        "tuner": TUNER_RUN,
        "oracle": HEADROOM,
        "load_at_start": os.getloadavg(),
        "environment": environment(),
        "seeds": [],
    }
    for seed in sorted(oracle):
        action = np.array(oracle[seed]["oracle_action"], dtype=np.float32)
        runs = {mode: play(tuner, seed, mode, action) for mode in MODES}
        row = {"seed": seed, "oracle": oracle[seed]["oracle"], **{m: r["return"] for m, r in runs.items()}}
        row.update({k: runs["tuner"][k] for k in ("servo_bandwidth_hz", "pole_stiffness_scale")})
        row.update(tuner_median_free=runs["tuner"]["median_free"], tuner_median_contact=runs["tuner"]["median_contact"])
        doc["seeds"].append(row)
        print(
            f"{seed} servo {row['servo_bandwidth_hz']:5.1f} Hz: oracle {row['oracle']:+8.2f} "
            + " ".join(f"{m} {row[m]:+8.2f}" for m in MODES),
            flush=True,
        )
    doc["seconds"] = round(time.time() - t0, 1)
    doc["load_at_end"] = os.getloadavg()
    write_result(OUT, doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
