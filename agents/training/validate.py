"""Checks of what a user asks for, in the parent process, before any worker starts.

A mistake found inside a SubprocVecEnv or Optuna worker reaches the user as
a worker's traceback followed by ``ConnectionResetError``; found here it is
one :class:`~agents.common.errors.UsageError` naming the cause. Each check costs
at most one env construction and reset (well under a second).
"""

from __future__ import annotations

import inspect
import json
import os
from typing import TYPE_CHECKING, Any

from ..common.errors import UsageError
from .config import RUN_CONFIG, RUN_MODEL

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

__all__ = ["check_env_config", "check_algo_kwargs", "checked_train_config", "check_run_dir", "check_file", "json_dict"]

#: Seed of the one reset the env check plays (any seed; nothing is kept).
CHECK_SEED = 0
#: Keywords of the SB3 algorithm that ``jerkadm train`` sets itself (from other config keys).
TRAIN_SETS = ("seed", "verbose", "policy_kwargs", "tensorboard_log", "device")
#: Config keys whose value is a mapping of keywords.
MAPPING_KEYS = ("env_kwargs", "policy_kwargs", "algo_kwargs")
#: Files a training run directory must hold for ``evaluate --run`` and ``video --policy``.
RUN_FILES = (RUN_CONFIG, RUN_MODEL)


def check_env_config(env_id: str, env_kwargs: dict[str, Any] | None = None) -> None:
    """Make ``env_id`` with ``env_kwargs`` and reset it once; turn a rejection into a UsageError.

    Raises:
        UsageError: for an unknown env id (with the jerkadm ids), a keyword
            the env does not take, or a value it rejects (its own message,
            e.g. "deadtime must be finite and >= 0 s, got -0.004").
    """
    import gymnasium as gym

    import jerkadm_env  # noqa: F401  (registers the ids)
    from jerkadm_env.envs import ENV_IDS

    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise UsageError(f"env kwargs must be a mapping, got {env_kwargs!r}")
    kwargs = dict(env_kwargs or {})
    if env_id not in gym.registry:
        raise UsageError(f"unknown env id {env_id!r}; the jerkadm envs are {', '.join(ENV_IDS)}")
    where = f"{env_id} with env_kwargs {kwargs}" if kwargs else env_id
    _check_keywords(gym.spec(env_id), kwargs)
    try:
        env = gym.make(env_id, disable_env_checker=True, **kwargs)
        try:
            env.reset(seed=CHECK_SEED)
        finally:
            env.close()
    except (ValueError, TypeError, gym.error.Error) as exc:
        raise UsageError(f"{where}: {' '.join(str(exc).split())}") from exc


def _check_keywords(spec, kwargs: dict[str, Any]) -> None:
    """UsageError for keys that the env's constructor does not take (with the ones it does)."""
    from gymnasium.envs.registration import load_env_creator

    creator = spec.entry_point if callable(spec.entry_point) else load_env_creator(spec.entry_point)
    params = inspect.signature(creator).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    unknown = sorted(set(kwargs) - set(params))
    if unknown:
        raise UsageError(f"{spec.id} takes no env kwarg(s) {unknown}; valid: {sorted(params)}")


def check_algo_kwargs(algo_cls: type[BaseAlgorithm], algo_kwargs: dict[str, Any]) -> None:
    """Check that every key of ``algo_kwargs`` is a keyword of ``algo_cls`` (an SB3 algorithm).

    Raises:
        UsageError: naming the unknown keys and the valid ones.
    """
    params = inspect.signature(algo_cls.__init__).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return  # takes any keyword
    named = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    valid = sorted(k for k, p in params.items() if k not in ("self", "policy", "env") and p.kind in named)
    taken = sorted(set(algo_kwargs) & set(TRAIN_SETS))
    if taken:
        raise UsageError(
            f"algo_kwargs {taken} are set by jerkadm train itself; use the config keys seed and policy_kwargs"
        )
    unknown = sorted(set(algo_kwargs) - set(valid))
    if unknown:
        raise UsageError(f"algo_kwargs {unknown} are not keywords of {algo_cls.__name__}; valid: {valid}")


def checked_train_config(path: str | None, **overrides: Any):
    """:func:`agents.training.train.load_config`, with every mistake as a UsageError, and the env checked.

    Checks the file, its YAML, its keys and values, the algorithm's
    keywords, and that the env id with the env kwargs makes and resets.
    """
    import yaml

    from .config import algorithm_class, load_config

    if path is not None:
        check_file(path, "config file")
    try:
        cfg = load_config(path, **overrides)
    except yaml.YAMLError as exc:
        raise UsageError(f"{path} is not valid YAML: {' '.join(str(exc).split())}") from exc
    except (ValueError, TypeError) as exc:
        raise UsageError(" ".join(str(exc).split())) from exc
    for key in MAPPING_KEYS:
        if not isinstance(getattr(cfg, key), dict):
            raise UsageError(f"{key} must be a mapping (e.g. {{}}), got {getattr(cfg, key)!r}")
    check_algo_kwargs(algorithm_class(cfg.algo), cfg.algo_kwargs)
    check_env_config(cfg.env_id, cfg.env_kwargs)
    return cfg


def check_file(path: str, what: str = "file") -> None:
    """Raise UsageError unless ``path`` is an existing regular file."""
    if not os.path.exists(path):
        raise UsageError(f"{what} not found: {path}")
    if not os.path.isfile(path):
        raise UsageError(f"{what} is not a file: {path}")


def check_run_dir(path: str) -> None:
    """Raise UsageError unless ``path`` is a training run directory (``jerkadm train``'s output)."""
    if not os.path.isdir(path):
        raise UsageError(f"run directory not found: {path}" if not os.path.exists(path) else f"not a directory: {path}")
    missing = [f for f in RUN_FILES if not os.path.isfile(os.path.join(path, f))]
    if missing:
        raise UsageError(f"{path} is not a training run: {', '.join(missing)} missing (jerkadm train writes them)")


def json_dict(text: str, flag: str) -> dict[str, Any]:
    """Parse a command-line JSON object; UsageError if it is not one."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{flag}: not valid JSON ({exc.msg} at character {exc.pos}): {text}") from None
    if not isinstance(value, dict):
        raise UsageError(f"{flag} must be a JSON object such as '{{\"deadtime\": 0.006}}', got {text}")
    return value
