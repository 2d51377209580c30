"""A training run's config: the keys of the YAML, their checks, and the facts a run records.

:func:`load_config` reads a YAML config into a :class:`TrainConfig`, which checks its fields in
``__post_init__``; :mod:`agents.training.train` runs it.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import yaml

__all__ = [
    "algorithm_class",
    "RUN_CONFIG",
    "RUN_MODEL",
    "RUN_VECNORMALIZE",
    "TrainConfig",
    "ALGOS",
    "OBS_LAYOUT_KEY",
    "run_obs_layout",
    "VEC_ENVS",
    "INTERRUPTED_EXIT",
    "TORCH_THREADS",
    "load_config",
    "policy_kwargs",
]


@dataclasses.dataclass
class TrainConfig:
    """A training run; see the module doc for the meaning of each key."""

    env_id: str = "jerkadm/PoleContact-v0"
    algo: str = "ppo"
    env_kwargs: dict = dataclasses.field(default_factory=dict)
    n_envs: int = 2
    vec_env: str = "native"
    total_timesteps: int = 20000
    seed: int = 0
    policy: str = "MlpPolicy"
    policy_kwargs: dict = dataclasses.field(default_factory=dict)
    algo_kwargs: dict = dataclasses.field(default_factory=dict)
    normalize: bool = True
    eval_freq: int = 2000
    n_eval_episodes: int = 5
    checkpoint_freq: int = 0
    progress_bar: bool = True
    runs_dir: str = "runs"
    name: str | None = None
    init_from: str | None = None  # a run or shipped model (models/<name>) whose weights the run starts from
    plant_config: dict | None = None  # the plant config (jerkadm identify) whose draws env_kwargs holds, as read
    init_action: str | None = None  # a BestFixed JSON (tune-fixed) whose action the new policy's mean starts at
    constraint: dict | None = None  # {cost, limit or reference, ...}: keep that mean cost <= it (training.constraint)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {sorted(ALGOS)}, got {self.algo!r}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {self.vec_env!r}")
        for key in ("n_envs", "total_timesteps", "n_eval_episodes"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"{key} must be >= 1, got {getattr(self, key)!r}")
        for key in ("eval_freq", "checkpoint_freq"):
            if int(getattr(self, key)) < 0:
                raise ValueError(f"{key} must be >= 0, got {getattr(self, key)!r}")
        if self.init_action is not None and self.init_from is not None:
            raise ValueError("init_action and init_from exclude each other: init_from brings its own weights")
        from jerkadm_env.envs import TRAIN_SEED_LIMIT

        from .constraint import check_constraint

        self.constraint = check_constraint(self.constraint, self.env_kwargs, self.algo)

        if not 0 <= self.seed < TRAIN_SEED_LIMIT - 10_000:
            raise ValueError(f"seed must lie in [0, {TRAIN_SEED_LIMIT - 10_000}) to stay clear of the evaluation seeds")


#: The SB3 algorithms a config can name (``algo``); :func:`algorithm_class` maps each to its class.
ALGOS = ("ppo", "sac")


def algorithm_class(algo: str) -> type:
    """The stable-baselines3 class of ``algo`` (one of ``ALGOS``); imports stable-baselines3."""
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


#: The files of a run directory: the resolved config, the model and the VecNormalize statistics.
RUN_CONFIG = "config.yaml"
RUN_MODEL = "model.zip"
RUN_VECNORMALIZE = "vecnormalize.pkl"
#: Beside them, the commit the run was made at.
RUN_GIT_COMMIT = "git_commit.txt"
#: The key of config.yaml that records the observation layout the run was trained on.
OBS_LAYOUT_KEY = "obs_layout"


def run_obs_layout(env_kwargs: dict | None) -> dict:
    """The observation layout (:func:`jerkadm_env.envs.tuning_env.observation_layout`) of an env made with ``env_kwargs``."""
    from jerkadm_env.envs.tuning_env import DEFAULT_TICKS_PER_STEP, default_decision_delay, observation_layout

    kw = env_kwargs or {}
    return observation_layout(
        bool(kw.get("per_joint", False)),
        kw.get("preference"),
        kw.get("decision_delay", default_decision_delay(kw.get("ticks_per_step", DEFAULT_TICKS_PER_STEP))),
        bool(kw.get("observe_plant", False)),
    )


#: SB3's own Adam epsilon for on-policy algorithms (ActorCriticPolicy adds it when given no optimizer_kwargs).
SB3_ON_POLICY_ADAM_EPS = 1e-5


def policy_kwargs(cfg: TrainConfig) -> dict:
    """The SB3 ``policy_kwargs`` of ``cfg``: its own, with Adam's multi-tensor (``foreach``) update by default.

    torch picks the per-tensor loop on the CPU; the multi-tensor one computes the same numbers (the
    same weights, bit for bit, after a PPO update: ``tests/test_agents.py``) in fewer, larger
    operations. A config that sets ``optimizer_class`` or ``optimizer_kwargs`` keeps its own.
    """
    out = dict(cfg.policy_kwargs)
    if "optimizer_class" not in out and "optimizer_kwargs" not in out:
        defaults: dict[str, Any] = {"eps": SB3_ON_POLICY_ADAM_EPS} if cfg.algo == "ppo" else {}
        out["optimizer_kwargs"] = {**defaults, "foreach": True}
    return out


VEC_ENVS = ("native", "subproc")
#: Exit code of a run stopped with Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED_EXIT = 130
#: torch threads for the learner (the policies are small MLPs).
TORCH_THREADS = 1


#: The keys that say where a run starts: one at most.
START_KEYS = ("init_from", "init_action")


def load_config(path: str | None = None, **overrides: Any) -> TrainConfig:
    """Read a YAML config; ``overrides`` (not None) replace its keys.

    A start given alone (``init_from`` or ``init_action``, e.g. ``--init-from`` on the command line)
    replaces the config's other one: a run starts from one of them.

    Raises:
        ValueError: on unknown keys (with the list of valid ones) or bad values.
    """
    doc: dict[str, Any] = {}
    if path is not None:
        with open(path) as fh:
            doc = yaml.safe_load(fh) or {}
        if not isinstance(doc, dict):
            raise ValueError(f"{path}: a config must be a YAML mapping")
    for key in START_KEYS:
        if overrides.get(key) == "" or doc.get(key) == "":
            raise ValueError(f"{key} must name a run directory or a BestFixed JSON, got ''")
    given = [k for k in START_KEYS if overrides.get(k) is not None]
    if len(given) == 1 and not all(doc.get(k) is not None for k in START_KEYS):
        # the start given replaces the config's other one (a config naming both is refused by TrainConfig)
        doc.pop(next(k for k in START_KEYS if k not in given), None)
    doc.update({k: v for k, v in overrides.items() if v is not None})
    doc.pop(OBS_LAYOUT_KEY, None)  # recorded by train(), checked by load_run(); not a setting
    valid = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(doc) - valid)
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown} in {path or 'overrides'}; valid keys: {sorted(valid)}")
    return TrainConfig(**doc)
