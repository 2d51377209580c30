"""Constrained training: keep one mean cost at or below a limit while the other is minimised.

A run trained at a trade-off w (``env_kwargs: {preference: w}``) maximises the linear reward
``-(w * vibration + (1 - w) * responsiveness)``. A linear reward reaches only the convex hull of
what policies can achieve: where the front between the two costs bends inwards, the runs at
every w in the bend end at one end of it or the other (``docs/studies.md``, round 12). A
constraint instead asks for a point inside the bend: the least vibration whose mean
responsiveness cost is at most a limit (or the other way round). It is the Lagrangian method:
the reward's trade-off (the multiplier, as a weight) moves after each measurement of the cost
(every ``every`` rollouts) by the relative amount the mean cost broke or kept its limit, so
training settles where the cost meets its limit. PPO only: its rollouts are what the
measurements are scheduled by.

The config key (``TrainConfig.constraint``)::

    constraint: {cost: responsiveness, limit: 0.20, rate: 0.02, measure: deterministic, every: 4, episodes: 16}
    constraint: {cost: responsiveness, reference: results/preference_bf/best_fixed_w0.5.json, ratio: 0.85}

- ``cost``: ``vibration`` or ``responsiveness``, the mean per-step cost (as ``jerkadm evaluate``
  writes it, the negated ``reward_<cost>`` of each step's info) kept at or below the limit.
- ``limit``: the mean per-step cost allowed, finite and > 0 (dimensionless, as the env's reward terms); or
- ``reference`` and ``ratio`` (default 1): a BestFixed JSON (``jerkadm tune-fixed``) and the
  fraction of its cost allowed, its cost measured on the same episodes as the tuner's at the
  start of training (the deterministic measurement's), so that episodes harder or easier than
  average move both alike.
- ``rate``: how far the weight moves per measurement, per unit of relative violation (default
  0.02; a violation counts at most 1, so the weight moves at most ``rate`` at a time).
- ``measure``: ``deterministic`` (default): the cost of the tuner as it is deployed, its mean
  action, on ``episodes`` episodes of :data:`CONSTRAINT_SEEDS` (training seeds, the same ones at
  each measurement, played side by side in one native vector env), every ``every`` rollouts;
  ``rollouts``: the cost of each rollout's steps, exploration noise included, after every rollout
  (free, but that noise raises both costs well above the deployed tuner's; it takes no ``every``
  or ``episodes``).

The run must be trained at one trade-off w (``preference: w``): its observation then carries w,
and the weight of the constrained cost starts at that w's (w for vibration, 1 - w for
responsiveness), kept within [0.01, 0.99] (:data:`WEIGHT_FLOOR`): at w = 0 or 1 it starts at 0.01
or 0.99. The observation keeps w throughout; only the training reward's weights move, so the
trained tuner is a tuner of the task at w, as ``jerkadm distill`` takes it (``ENV_ID@w``). Each
measurement's mean costs and the weight after it go to ``constraint.json`` in the run directory.
``--resume`` continues from the checkpoint: measurements logged after it (a run killed between
checkpoints, or stopped during an update) are dropped and made again, and the measurements stay
on the uninterrupted run's schedule. With ``eval_freq``, the run's ``best/`` is ranked by the
return at w, which does not see the constraint.
"""

from __future__ import annotations

import json
import math
import os
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from jerkadm_env.envs import TRAIN_SEED_LIMIT

if TYPE_CHECKING:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

__all__ = [
    "CONSTRAINT_COSTS",
    "CONSTRAINT_LOG",
    "CONSTRAINT_SEEDS",
    "DEFAULT_RATE",
    "check_constraint",
    "constraint_callback",
    "deterministic_costs",
    "load_reference",
]

#: The costs a constraint can bound.
CONSTRAINT_COSTS = ("vibration", "responsiveness")
#: In a run directory: each rollout's mean costs and the constrained cost's weight after it.
CONSTRAINT_LOG = "constraint.json"
#: How far the constrained cost's weight moves per rollout, per unit of relative violation.
DEFAULT_RATE = 0.02
#: The constrained cost's weight stays in [WEIGHT_FLOOR, 1 - WEIGHT_FLOOR]: neither cost is ever dropped.
WEIGHT_FLOOR = 0.01
#: The keys of a constraint.
CONSTRAINT_KEYS = ("cost", "limit", "reference", "ratio", "rate", "measure", "every", "episodes")
#: The largest ratio of a reference's cost that a constraint may allow.
MAX_RATIO = 10.0
#: How a constraint measures its cost: the deployed (mean-action) tuner, or the rollouts themselves.
MEASURES = ("deterministic", "rollouts")
#: The deterministic measurement's defaults: every how many rollouts, on how many episodes.
DEFAULT_EVERY, DEFAULT_EPISODES = 4, 16
#: Training seeds (below TRAIN_SEED_LIMIT, apart from EVAL and VALIDATION) of the deterministic measurement.
CONSTRAINT_SEEDS = tuple(range(TRAIN_SEED_LIMIT - 1000, TRAIN_SEED_LIMIT - 900))


def check_constraint(constraint: Any, env_kwargs: dict, algo: str = "ppo") -> dict | None:
    """``constraint`` as a run keeps it (every key of the module doc, defaults filled in), or None.

    Raises:
        ValueError: an algorithm other than PPO; not a mapping; an unknown key, cost or measure;
            neither or both of limit and reference, or a ratio with a limit; a limit that is not
            finite, or a limit, ratio or rate out of its range; every or episodes with the rollouts'
            measurement, or not an integer in its range; a run without one trade-off w
            (``env_kwargs.preference`` a number).
    """
    if constraint is None:
        return None
    if algo != "ppo":
        raise ValueError(f"constraint: PPO only (its rollouts schedule the measurements), got algo {algo!r}")
    if not isinstance(constraint, dict):
        raise ValueError(f"constraint must be a mapping {{cost, limit, rate}}, got {constraint!r}")
    unknown = sorted(set(constraint) - set(CONSTRAINT_KEYS))
    if unknown:
        raise ValueError(f"constraint: unknown keys {unknown} (it takes {', '.join(CONSTRAINT_KEYS)})")
    cost = constraint.get("cost")
    if cost not in CONSTRAINT_COSTS:
        raise ValueError(f"constraint: cost must be one of {CONSTRAINT_COSTS}, got {cost!r}")
    limit, reference = constraint.get("limit"), constraint.get("reference")
    if (limit is None) == (reference is None):
        raise ValueError("constraint: give either limit or reference (a BestFixed JSON, with its ratio)")
    measure = constraint.get("measure", MEASURES[0])
    if measure not in MEASURES:
        raise ValueError(f"constraint: measure must be one of {MEASURES}, got {measure!r}")
    if reference is not None and (not isinstance(reference, str) or measure != "deterministic"):
        raise ValueError("constraint: reference must be a BestFixed JSON's path, measured deterministically")
    if limit is not None and "ratio" in constraint:
        raise ValueError("constraint: ratio goes with reference, not with limit")
    rate, ratio = constraint.get("rate", DEFAULT_RATE), constraint.get("ratio", 1.0)
    numbers = [("rate", rate, 1.0), ("ratio", ratio, MAX_RATIO)] + (
        [("limit", limit, math.inf)] if limit is not None else []
    )
    for name, value, hi in numbers:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value <= hi and value < math.inf):
            span = f"(0, {hi}]" if hi < math.inf else "(0, inf)"
            raise ValueError(f"constraint: {name} must be a finite number in {span}, got {value!r}")
    if measure == "rollouts" and ("every" in constraint or "episodes" in constraint):
        raise ValueError("constraint: every and episodes go with measure: deterministic, not with rollouts")
    counts = {}  # the deterministic measurement's schedule and episodes
    if measure == "deterministic":
        counts = {
            "every": constraint.get("every", DEFAULT_EVERY),
            "episodes": constraint.get("episodes", DEFAULT_EPISODES),
        }
    for name, value in counts.items():
        top = len(CONSTRAINT_SEEDS) if name == "episodes" else math.inf
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= top:
            raise ValueError(f"constraint: {name} must be an integer in [1, {top}], got {value!r}")
    w = env_kwargs.get("preference")
    if isinstance(w, bool) or not isinstance(w, (int, float)):
        raise ValueError(
            "constraint: the run must be trained at one trade-off w (env_kwargs.preference a number in [0, 1]), "
            f"got preference {w!r}"
        )
    assert isinstance(rate, (int, float)) and isinstance(ratio, (int, float))  # checked above
    bound: dict[str, Any] = {"limit": float(limit)} if limit is not None else {"reference": reference, "ratio": ratio}
    return {"cost": cost, **bound, "rate": float(rate), "measure": measure, **counts}


def deterministic_costs(predict, env_id: str, env_kwargs: dict, seeds, normalize=None) -> dict[str, float]:
    """The mean per-step costs of a policy's mean action on one episode per seed, played side by side.

    Args:
        predict: SB3's ``predict(obs, deterministic=True)`` of the policy (a batch of observations).
        env_id, env_kwargs: the env, as the run trains on it.
        seeds: one episode from ``reset(seed=s)`` of each.
        normalize: the observations' normalisation (VecNormalize's ``normalize_obs``), or None.

    Returns:
        {vibration, responsiveness}: each episode's mean per-step cost (as ``jerkadm evaluate`` writes
        it), averaged over the episodes.
    """
    import gymnasium as gym

    seeds = [int(s) for s in seeds]
    n = len(seeds)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **env_kwargs)
    try:
        obs, _ = venv.reset(seed=seeds)
        sums, steps = np.zeros((n, len(CONSTRAINT_COSTS))), np.zeros(n)
        playing = np.ones(n, dtype=bool)
        while playing.any():
            action, _ = predict(obs if normalize is None else normalize(obs), deterministic=True)
            obs, _, terminated, truncated, info = venv.step(action)
            sums[playing] -= np.stack([info["reward_" + c] for c in CONSTRAINT_COSTS], axis=1)[playing]
            steps[playing] += 1
            playing &= ~(terminated | truncated)  # each sub-env's first episode only
    finally:
        venv.close()
    means = (sums / steps[:, None]).mean(axis=0)
    return {c: float(m) for c, m in zip(CONSTRAINT_COSTS, means, strict=True)}


def _set_weights(venv, cost: str, weight: float) -> None:
    """Every training env's reward weights: ``weight`` for the constrained ``cost``, the rest for the other."""
    other = CONSTRAINT_COSTS[1 - CONSTRAINT_COSTS.index(cost)]
    venv.env_method("set_reward_weights", **{cost: weight, other: 1.0 - weight})


def load_reference(constraint: dict):
    """A constant policy's ``predict`` playing the action of the constraint's ``reference`` (a BestFixed JSON).

    Raises:
        ValueError: the file cannot be read as a BestFixed JSON (its path named).
    """
    from ..common.errors import UsageError
    from ..common.parsing import best_fixed_action

    try:
        action = np.asarray(best_fixed_action(constraint["reference"], "reference"), dtype=np.float32)
    except UsageError as exc:
        raise ValueError(f"constraint: {constraint['reference']}: {exc}") from None

    def predict(obs, deterministic: bool = True):
        """The reference's action for every observation of the batch ``obs``."""
        return np.broadcast_to(action, (len(obs), len(action))).copy(), None

    return predict


def constraint_callback(constraint: dict, env_id: str, env_kwargs: dict, run_dir: str, resume: bool, reference=None):
    """An SB3 callback that keeps ``constraint`` (:func:`check_constraint`) by moving the reward's weights.

    The constrained cost's weight starts at the trade-off w's (``env_kwargs["preference"]``: w for
    vibration, 1 - w for responsiveness). With ``resume`` it starts at the last one of ``run_dir``'s
    :data:`CONSTRAINT_LOG` that the resumed model's env steps reach: later ones (logged after the
    checkpoint) are dropped, to be measured again. At each measurement (after each rollout, or for
    the deterministic one after the rollouts whose count, from the run's start, is a multiple of
    ``every``) it becomes ``weight + rate * clip((mean cost - limit) / limit, -1, 1)``, kept
    within [:data:`WEIGHT_FLOOR`, 1 - :data:`WEIGHT_FLOOR`], and is set on every training env.
    ``reference``: :func:`load_reference`'s policy where the caller has loaded it already.

    Raises:
        ValueError: a reference whose cost is 0 (or not finite) on the measurement's episodes.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    cost, rate, measure = constraint["cost"], constraint["rate"], constraint["measure"]
    preference = float(env_kwargs["preference"])
    path = os.path.join(run_dir, CONSTRAINT_LOG)
    seeds = CONSTRAINT_SEEDS[: constraint.get("episodes", DEFAULT_EPISODES)]  # the deterministic measurement's
    history: list[dict[str, Any]] = []
    doc: dict[str, Any] = {
        "constraint": constraint,
        "preference": preference,
        "seeds": list(seeds) if measure == "deterministic" else None,  # the rollouts' measurement has none
    }
    start = float(np.clip(preference if cost == "vibration" else 1.0 - preference, WEIGHT_FLOOR, 1.0 - WEIGHT_FLOOR))
    if resume and os.path.exists(path):
        with open(path) as fh:
            doc = json.load(fh)
        history = doc["measurements"]
    elif "reference" in constraint:  # the reference's costs on the measurement's episodes
        reference = reference if reference is not None else load_reference(constraint)
        doc["reference_costs"] = deterministic_costs(reference, env_id, env_kwargs, seeds)
        allowed = doc["reference_costs"][cost]
        if not (math.isfinite(allowed) and allowed > 0.0):
            raise ValueError(
                f"constraint: the reference {constraint['reference']}'s {cost} cost on the measurement's "
                f"episodes is {allowed!r}; a limit must be a ratio of a cost above 0"
            )
        doc["limit"] = constraint["ratio"] * allowed
    else:
        doc["limit"] = constraint["limit"]
    doc["measurements"] = history
    limit = float(doc["limit"])

    def write_log() -> None:
        with open(path + ".tmp", "w") as fh:
            json.dump(doc, fh)
        os.replace(path + ".tmp", path)

    class ConstraintKeeper(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.sums = np.zeros(len(CONSTRAINT_COSTS))
            self.steps = 0
            self.weight = start

        def _on_training_start(self) -> None:
            reached = [m for m in history if m["num_timesteps"] <= self.model.num_timesteps]
            if len(reached) < len(history):  # logged after the checkpoint: measured again on the way
                history[:] = reached
                write_log()
            if history:
                self.weight = float(history[-1]["weight_after"])
            _set_weights(self.training_env, cost, self.weight)

        def _on_rollout_start(self) -> None:
            self.sums[:] = 0.0
            self.steps = 0

        def _on_step(self) -> bool:
            if measure == "rollouts":
                for info in self.locals["infos"]:
                    self.sums -= [info["reward_" + c] for c in CONSTRAINT_COSTS]
                    self.steps += 1
            return True

        def _on_rollout_end(self) -> None:
            if measure == "rollouts":
                if not self.steps:
                    return
                costs = dict(zip(CONSTRAINT_COSTS, (self.sums / self.steps).tolist(), strict=True))
            else:
                model = cast("OnPolicyAlgorithm", self.model)  # PPO: checkpoints fall on its rollouts' boundaries
                if (model.num_timesteps // (model.n_steps * model.n_envs)) % constraint["every"]:
                    return
                normalize = getattr(self.training_env, "normalize_obs", None)  # VecNormalize's, where it is
                costs = deterministic_costs(self.model.predict, env_id, env_kwargs, seeds, normalize)
            before = self.weight
            violation = float(np.clip((costs[cost] - limit) / limit, -1.0, 1.0))  # relative, at most 1 either way
            self.weight = float(np.clip(before + rate * violation, WEIGHT_FLOOR, 1.0 - WEIGHT_FLOOR))
            _set_weights(self.training_env, cost, self.weight)
            history.append(
                {
                    "num_timesteps": int(self.model.num_timesteps),
                    **costs,
                    "weight_before": before,
                    "weight_after": self.weight,
                }
            )
            write_log()

    return ConstraintKeeper()
