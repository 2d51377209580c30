"""Train a tuning policy with stable-baselines3 from a YAML config.

    jerkadm train --config configs/ppo_pole.yaml [--name NAME] [--total-timesteps N]

A config (all keys optional except ``env_id``; unknown keys are an error)::

    algo: ppo                   # ppo | sac
    env_id: jerkadm/PoleContact-v0
    env_kwargs: {}              # passed to gym.make
    n_envs: 2                   # robots trained on side by side
    vec_env: native             # native: one process, the batched JerkAdmittanceTuningVecEnv;
                                # subproc: one process per env (SubprocVecEnv)
    total_timesteps: 20000
    seed: 0                     # training seeds lie below TRAIN_SEED_LIMIT
    policy: MlpPolicy
    policy_kwargs: {net_arch: [64, 64]}
    algo_kwargs: {n_steps: 256} # any keyword of the SB3 algorithm
    normalize: true             # VecNormalize (observations and rewards)
    eval_freq: 2000             # env steps between evaluations (0: none)
    n_eval_episodes: 5          # the same first episodes of VALIDATION_SEEDS at every evaluation
    checkpoint_freq: 0          # env steps between checkpoints (0: none)
    progress_bar: true
    runs_dir: runs

Each run writes ``runs/<name>/``: ``model.zip``, ``vecnormalize.pkl`` (when
normalising), ``config.yaml`` (the resolved config), ``git_commit.txt``,
``evaluations.npz`` (EvalCallback history), ``checkpoints/`` and
``tensorboard/``.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import time
from typing import Any

import yaml

__all__ = ["TrainConfig", "load_config", "train", "make_env_fn"]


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
        from jerkadm_env.envs import TRAIN_SEED_LIMIT

        if not 0 <= self.seed < TRAIN_SEED_LIMIT - 10_000:
            raise ValueError(f"seed must lie in [0, {TRAIN_SEED_LIMIT - 10_000}) to stay clear of the evaluation seeds")


ALGOS = ("ppo", "sac")
VEC_ENVS = ("native", "subproc")
#: torch threads for the learner (the policies are small MLPs).
TORCH_THREADS = 1


def load_config(path: str | None = None, **overrides: Any) -> TrainConfig:
    """Read a YAML config; ``overrides`` (not None) replace its keys.

    Raises:
        ValueError: on unknown keys (with the list of valid ones) or bad values.
    """
    doc: dict[str, Any] = {}
    if path is not None:
        with open(path) as fh:
            doc = yaml.safe_load(fh) or {}
        if not isinstance(doc, dict):
            raise ValueError(f"{path}: a config must be a YAML mapping")
    doc.update({k: v for k, v in overrides.items() if v is not None})
    valid = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(doc) - valid)
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown} in {path or 'overrides'}; valid keys: {sorted(valid)}")
    return TrainConfig(**doc)


def make_env_fn(env_id: str, env_kwargs: dict, seed: int, rank: int, eval_seeds=None):
    """A thunk for SB3 vector envs: a Monitor-wrapped env seeded with seed + rank."""

    def _thunk():
        import gymnasium as gym
        from stable_baselines3.common.monitor import Monitor

        import jerkadm_env  # noqa: F401  (registers the ids in subprocesses)
        from jerkadm_env.envs import SeedSequenceReset

        env = gym.make(env_id, **env_kwargs)
        keys = ("reward_vibration", "reward_responsiveness", "termination_reason")
        env = Monitor(env, info_keywords=keys)
        if eval_seeds is not None:
            env = SeedSequenceReset(env, eval_seeds)
        if eval_seeds is None:
            env.reset(seed=seed + rank)  # an evaluation env's first reset is its first seed
        env.action_space.seed(seed + rank)
        return env

    return _thunk


def make_train_env(cfg: TrainConfig):
    """The training VecEnv: the native batched env in this process (default), or one process per env.
    Sub-env i is seeded with cfg.seed + i either way."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if cfg.vec_env == "native":
        from .sb3_adapter import make_sb3_vec_env

        venv = make_sb3_vec_env(cfg.env_id, cfg.n_envs, cfg.env_kwargs)
        venv.seed(cfg.seed)
        return venv
    fns = [make_env_fn(cfg.env_id, cfg.env_kwargs, cfg.seed, i) for i in range(cfg.n_envs)]
    return SubprocVecEnv(fns) if cfg.n_envs > 1 else DummyVecEnv(fns)


def _git_commit() -> str:
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"


def train(cfg: TrainConfig, verbose: int = 1) -> str:
    """Train per ``cfg``; return the run directory."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    from jerkadm_env.envs import VALIDATION_SEEDS

    name = cfg.name or f"{cfg.algo}_{cfg.env_id.split('/')[-1]}_s{cfg.seed}_{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir = os.path.join(cfg.runs_dir, name)
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, "config.yaml"), "w") as fh:
        yaml.safe_dump({**dataclasses.asdict(cfg), "name": name}, fh, sort_keys=False)
    with open(os.path.join(run_dir, "git_commit.txt"), "w") as fh:
        fh.write(_git_commit() + "\n")

    # Small MLPs: one torch thread, so the env workers keep the other cores.
    torch.set_num_threads(TORCH_THREADS)
    venv = make_train_env(cfg)
    eval_env = DummyVecEnv([make_env_fn(cfg.env_id, cfg.env_kwargs, cfg.seed, 0, eval_seeds=VALIDATION_SEEDS)])
    if cfg.vec_env == "native":  # the same wrapper stack as the training env, for VecNormalize's sync
        eval_env = VecMonitor(eval_env)
    if cfg.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, training=False)

    algo_cls = {"ppo": PPO, "sac": SAC}[cfg.algo]
    model = algo_cls(
        cfg.policy,
        venv,
        seed=cfg.seed,
        verbose=verbose,
        policy_kwargs=cfg.policy_kwargs or None,
        tensorboard_log=os.path.join(run_dir, "tensorboard"),
        device="cpu",
        **cfg.algo_kwargs,
    )
    callbacks = []
    if cfg.eval_freq:
        callbacks.append(
            _seeded_eval_callback(  # EvalCallback syncs the VecNormalize statistics itself
                eval_env,
                n_eval_episodes=cfg.n_eval_episodes,
                eval_freq=max(cfg.eval_freq // cfg.n_envs, 1),
                log_path=run_dir,
                best_model_save_path=os.path.join(run_dir, "best"),
                deterministic=True,
                verbose=verbose,
            )
        )
    if cfg.checkpoint_freq:
        callbacks.append(
            CheckpointCallback(max(cfg.checkpoint_freq // cfg.n_envs, 1), os.path.join(run_dir, "checkpoints"), save_vecnormalize=True)
        )
    t0 = time.time()
    model.learn(total_timesteps=cfg.total_timesteps, callback=CallbackList(callbacks), progress_bar=cfg.progress_bar)
    model.save(os.path.join(run_dir, "model.zip"))
    if cfg.normalize:
        venv.save(os.path.join(run_dir, "vecnormalize.pkl"))
    with open(os.path.join(run_dir, "train_info.yaml"), "w") as fh:
        yaml.safe_dump({"wall_seconds": round(time.time() - t0, 1), "total_timesteps": cfg.total_timesteps}, fh)
    venv.close()
    eval_env.close()
    return run_dir


def _seeded_eval_callback(eval_env, **kwargs):
    """An EvalCallback that plays the same validation episodes at every evaluation."""
    from stable_baselines3.common.callbacks import EvalCallback

    class SeededEvalCallback(EvalCallback):
        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.env_method("restart")
            return super()._on_step()

    return SeededEvalCallback(eval_env, **kwargs)


def main(argv: list[str] | None = None) -> int:
    from .errors import CliParser
    from .validate import checked_train_config

    p = CliParser(prog="jerkadm train", description="Train a tuning policy (SB3) from a YAML config.")
    p.add_argument("--config", help="YAML config (see agents/train.py)")
    p.add_argument("--name", help="run name (directory under runs_dir)")
    p.add_argument("--total-timesteps", type=int, dest="total_timesteps")
    p.add_argument("--seed", type=int)
    p.add_argument("--runs-dir", dest="runs_dir")
    args = p.parse_args(argv)
    cfg = checked_train_config(args.config, name=args.name, total_timesteps=args.total_timesteps, seed=args.seed, runs_dir=args.runs_dir)
    print(f"run: {train(cfg)}")
    return 0

