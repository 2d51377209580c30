"""Fixed-parameter baselines with stable-baselines3's ``predict()`` protocol.

A baseline answers every observation with the same action, so SB3's
``evaluate_policy`` and :mod:`agents.evaluation.evaluate` treat it exactly like a
trained agent. Some baselines also need the environment built differently
(plain admittance is a controller variant, not a parameter choice): their
``env_kwargs`` say how, and every evaluator here applies them.

- :class:`Table1`: cP with the paper's Table 1.
- :class:`SimpleJerk`: cN, the constant jerk interval (J_y = J).
- :class:`Linear`: plain admittance (5), no limits (``variant="linear"``).
- :class:`BestFixed`: the best constant parameters an Optuna search found
  (:func:`agents.search.best_fixed.tune_fixed`), with as many env steps as the RL
  run it is compared with.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np

import jerkadm_env  # noqa: F401  (registers the env ids)
from jerkadm_env.control.admittance import LimiterParams
from jerkadm_env.envs.codec import ActionCodec
from jerkadm_env.robots.sim.plant import N_JOINTS

__all__ = ["action_codec", "FixedPolicy", "Table1", "SimpleJerk", "Linear", "BestFixed", "BASELINES", "episode_return"]


class FixedPolicy:
    """A policy that always plays ``action``; SB3's ``predict`` protocol.

    Attributes:
        name: label in tables and plots.
        action: the action, float32, in the env's action space.
        env_kwargs: keyword arguments the env must be made with.
    """

    name = "fixed"
    env_kwargs: dict[str, Any] = {}

    def __init__(self, action: np.ndarray, name: str | None = None, env_kwargs: dict[str, Any] | None = None) -> None:
        self.action = np.asarray(action, dtype=np.float32)
        if name is not None:
            self.name = name
        if env_kwargs is not None:
            self.env_kwargs = dict(env_kwargs)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return (action, state) for one observation or a batch of them."""
        obs = np.asarray(observation)
        single = obs.ndim == 1
        actions = self.action if single else np.tile(self.action, (obs.shape[0], 1))
        return actions, state

    @classmethod
    def from_limiter(cls, limiter: LimiterParams, per_joint: bool = False, **kw) -> FixedPolicy:
        """The action that sets ``limiter`` (through the env's own inverse mapping)."""
        env = action_codec(per_joint)
        return cls(env.to_action(limiter), **kw)


def action_codec(per_joint: bool) -> ActionCodec:
    """The env's action codec (pure: no env, no MuJoCo), Table 1's V and A."""
    return ActionCodec(N_JOINTS if per_joint else 1)


def Table1(per_joint: bool = False) -> FixedPolicy:
    """The paper's cP with its Table 1 parameters."""
    return FixedPolicy.from_limiter(LimiterParams.table1(), per_joint, name="Table1")


def SimpleJerk(per_joint: bool = False) -> FixedPolicy:
    """cN: Table 1 with the constant jerk interval [-J, J] (J_y = J)."""
    t1 = LimiterParams.table1()
    return FixedPolicy.from_limiter(t1.replace(Jy=t1.J), per_joint, name="SimpleJerk")


def Linear(per_joint: bool = False) -> FixedPolicy:
    """Plain admittance: the env runs the linear variant; the action is ignored."""
    return FixedPolicy.from_limiter(LimiterParams.table1(), per_joint, name="Linear", env_kwargs={"variant": "linear"})


class BestFixed(FixedPolicy):
    """The constant action found by :func:`tune_fixed`, loaded from its result file."""

    name = "BestFixed"
    #: the env id its search ran on (None: not recorded)
    searched_on: str | None = None

    @classmethod
    def load(cls, path: str) -> BestFixed:
        """The BestFixed of a :func:`tune_fixed` result file (JSON: its action, name, env id and env kwargs)."""
        with open(path) as fh:
            doc = json.load(fh)
        policy = cls(
            np.asarray(doc["action"], dtype=np.float32),
            name=doc.get("name", "BestFixed"),
            env_kwargs=doc.get("env_kwargs") or None,
        )
        policy.searched_on = doc.get("env_id")
        return policy


BASELINES = {"Table1": Table1, "SimpleJerk": SimpleJerk, "Linear": Linear}


def episode_return(env: gym.Env, action: np.ndarray, seed: int) -> tuple[float, int]:
    """Return and length of one episode playing ``action`` from ``reset(seed=seed)``."""
    env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, _ = env.step(action)
        total += float(r)
        steps += 1
        if term or trunc:
            return total, steps
