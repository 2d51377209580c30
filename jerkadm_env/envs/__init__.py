"""Gymnasium environments of jerkadm (registered on ``import jerkadm_env``)."""

from .tuning_env import EVAL_SEEDS, SCENARIOS, TRAIN_SEED_LIMIT, VALIDATION_SEEDS, JerkAdmittanceTuningEnv
from .wrappers import SeedSequenceReset

__all__ = [
    "JerkAdmittanceTuningEnv",
    "SCENARIOS",
    "EVAL_SEEDS",
    "VALIDATION_SEEDS",
    "TRAIN_SEED_LIMIT",
    "ENV_IDS",
    "SeedSequenceReset",
]

#: Registered ids -> (scenario, episode length in env steps of 0.1 s, default kwargs).
ENV_IDS = {
    "jerkadm/HandGuide-v0": ("hand_guide", 90, {}),
    "jerkadm/PoleContact-v0": ("pole_contact", 40, {"responsiveness_weight": 0.2}),
    "jerkadm/Circle6D-v0": ("circle6d", 90, {}),
    "jerkadm/Mixed-v0": ("mixed", 90, {}),
}


def register_envs() -> None:
    """Register the ids of ``ENV_IDS`` with Gymnasium (idempotent)."""
    import gymnasium as gym

    for env_id, (scenario, steps, kwargs) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="jerkadm_env.envs.tuning_env:JerkAdmittanceTuningEnv",
            max_episode_steps=steps,
            kwargs={"scenario": scenario, **kwargs},
        )
