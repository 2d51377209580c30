"""The multi-objective face of the tuning env, after MO-Gymnasium's conventions.

``jerkadm/<Name>-mo-v0`` (``MO_ENV_IDS``) is the scalar env with a vector reward

    reward = (vibration + stop, responsiveness + stop)     (``reward_space``: Box of shape (2,))

with the named terms of :class:`~jerkadm_env.envs.tuning_env.JerkAdmittanceTuningEnv` (each
<= 0; the stop term, when a protective stop ends the episode, in both components, so that any
weights summing to 1 charge it once). ``mo_gymnasium.make`` accepts the ids (it is
``gym.make`` without the scalar env checker), and ``mo_gymnasium.wrappers.LinearReward`` with
weights (w, 1 - w) gives back the scalar env's reward at ``preference=w``. The observation is
the scalar env's without w (MO-Gymnasium's agents hold the weights themselves); the ids are
not in ``ENV_IDS``, whose checkers want a scalar reward.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .tuning_env import JerkAdmittanceTuningEnv

__all__ = ["MOJerkAdmittanceTuningEnv", "REWARD_NAMES"]

#: The components of the vector reward, in order.
REWARD_NAMES = ("vibration", "responsiveness")


class MOJerkAdmittanceTuningEnv(JerkAdmittanceTuningEnv):
    """:class:`JerkAdmittanceTuningEnv` with the vector reward (vibration, responsiveness), stop in each.

    Takes the scalar env's keywords except the reward weights and ``preference``
    (a multi-objective env has no scalarisation of its own).

    Raises:
        ValueError: ``preference``, ``vibration_weight`` or ``responsiveness_weight`` given.
    """

    def __init__(self, scenario: str = "pole_contact", **kwargs) -> None:
        given = sorted(k for k in ("preference", "vibration_weight", "responsiveness_weight") if k in kwargs)
        if given:
            raise ValueError(
                f"the multi-objective env has no reward weights; drop {given} "
                f"(scalarise with mo_gymnasium.wrappers.LinearReward)"
            )
        super().__init__(scenario, **kwargs)
        self.reward_space = spaces.Box(-np.inf, 0.0, (len(REWARD_NAMES),), dtype=np.float64)
        self.reward_dim = len(REWARD_NAMES)

    def finish_window(self, log, measured, info_as_row: bool = False, obs: np.ndarray | None = None):
        """The scalar env's step result with the vector reward in place of the scalar one.

        Returns:
            (observation, reward (2,) float64: vibration + stop, responsiveness + stop, terminated,
            truncated, info).
        """
        obs, _, terminated, truncated, info = super().finish_window(log, measured, obs=obs)
        stop = info["reward_stop"]
        vector = np.array([info[f"reward_{name}"] + stop for name in REWARD_NAMES], dtype=np.float64)
        return obs, vector, terminated, truncated, (tuple(info.values()) if info_as_row else info)
