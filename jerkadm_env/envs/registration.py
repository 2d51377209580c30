"""The env ids and their registration with Gymnasium: string entry points, nothing imported.

Registering imports Gymnasium only (no MuJoCo, no env code): each id names its entry point as a
``"module:Class"`` string that Gymnasium imports on the first ``gym.make``.
"""

from __future__ import annotations

__all__ = ["ENV_IDS", "MO_ENV_IDS", "register_envs"]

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
