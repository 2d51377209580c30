"""Gymnasium environments of jerkadm (registered on ``import jerkadm_env``).

The ids and their registration (:mod:`.registration`) import no env code; the env classes and
seeds below load on first access (PEP 562), so that importing a lower layer stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

from .registration import ENV_IDS, MO_ENV_IDS, register_envs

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
    "register_envs",
]

#: Public name -> the module that defines it (imported when the name is first used).
_LAZY = {
    "JerkAdmittanceTuningEnv": ".tuning_env",
    "SCENARIOS": ".tuning_env",
    "EVAL_SEEDS": ".tuning_env",
    "VALIDATION_SEEDS": ".tuning_env",
    "TRAIN_SEED_LIMIT": ".tuning_env",
    "JerkAdmittanceTuningVecEnv": ".vector_env",
    "SeedSequenceReset": ".wrappers",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
