"""Gymnasium environments of jerkadm (registered on ``import jerkadm_env``)."""

from .tuning_env import EVAL_SEEDS, SCENARIOS, TRAIN_SEED_LIMIT, VALIDATION_SEEDS, JerkAdmittanceTuningEnv
from .vector_env import JerkAdmittanceTuningVecEnv
from .wrappers import SeedSequenceReset

__all__ = [
    "JerkAdmittanceTuningEnv",
    "JerkAdmittanceTuningVecEnv",
    "SCENARIOS",
    "EVAL_SEEDS",
    "VALIDATION_SEEDS",
    "TRAIN_SEED_LIMIT",
    "ENV_IDS",
    "MO_ENV_IDS",
    "SeedSequenceReset",
]

#: Registered ids -> (scenario, default kwargs). The episode length is the
#: task's own (derived once from its duration and ``ticks_per_step``), so no
#: TimeLimit is registered: the env truncates when the experiment is over.
ENV_IDS = {
    "jerkadm/HandGuide-v0": ("hand_guide", {}),
    "jerkadm/PoleContact-v0": ("pole_contact", {"responsiveness_weight": 0.2}),
    "jerkadm/Circle6D-v0": ("circle6d", {}),
    "jerkadm/Mixed-v0": ("mixed", {}),
}


#: The multi-objective ids (:mod:`.mo`, vector reward): not in ``ENV_IDS``, whose
#: checkers want a scalar reward.
MO_ENV_IDS: dict[str, tuple[str, dict]] = {
    env_id.replace("-v0", "-mo-v0"): (scenario, {}) for env_id, (scenario, _) in ENV_IDS.items()
}


def register_envs() -> None:
    """Register the ids of ``ENV_IDS`` and ``MO_ENV_IDS`` with Gymnasium (idempotent)."""
    import gymnasium as gym

    for env_id, (scenario, kwargs) in MO_ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="jerkadm_env.envs.mo:MOJerkAdmittanceTuningEnv",
                kwargs={"scenario": scenario, **kwargs},
            )

    for env_id, (scenario, kwargs) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="jerkadm_env.envs.tuning_env:JerkAdmittanceTuningEnv",
            vector_entry_point="jerkadm_env.envs.vector_env:JerkAdmittanceTuningVecEnv",
            kwargs={"scenario": scenario, **kwargs},
        )
