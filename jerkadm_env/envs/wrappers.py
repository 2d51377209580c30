"""Wrappers for evaluation protocols."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym


class SeedSequenceReset(gym.Wrapper):
    """Reset episode i with ``seeds[i % len(seeds)]`` whenever no seed is given.

    Evaluation code that resets without seeds (stable-baselines3's
    ``evaluate_policy``, ``EvalCallback``) then plays exactly the held-out
    episodes, e.g. ``jerkadm_env.envs.EVAL_SEEDS``, in order.
    """

    def __init__(self, env: gym.Env, seeds: Sequence[int]) -> None:
        super().__init__(env)
        if len(seeds) == 0:
            raise ValueError("seeds must not be empty")
        self.seeds = [int(s) for s in seeds]
        self.episode = 0

    def restart(self) -> None:
        """Start again from ``seeds[0]`` at the next reset (before each evaluation)."""
        self.episode = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the wrapped env with ``seed``, or, when it is None, with the next seed of ``seeds``.

        Only a reset without a seed moves on to the next seed of the sequence.
        """
        if seed is None:
            seed = self.seeds[self.episode % len(self.seeds)]
            self.episode += 1
        return self.env.reset(seed=seed, options=options)
