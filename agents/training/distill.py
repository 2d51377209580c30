"""One general tuner from several task tuners: policy distillation with DAgger.

PPO on the mixture of Experiments I-III (``jerkadm/Mixed-v0``) learns a general tuner that beats
each task's BestFixed on hand guiding but not on the pole, where the pole's own tuner does
(``docs/studies.md``). Distillation (Rusu et al., "Policy Distillation", 2016; Ross et al.,
DAgger, 2011) trains one network to answer every task as that task's tuner (its *teacher*) does:

1. Each teacher plays episodes of its own task (on the draws it was trained on); every
   observation is kept with the teacher's deterministic action.
2. The student (the same SB3 ``MlpPolicy`` as a trained run's) is fitted to all the pairs so far:
   its mean action to the teacher's, by mean squared error, on observations normalised by
   statistics of the pairs.
3. The student then plays the episodes itself, the teacher labels the observations the student
   reaches, and step 2 repeats on the grown set (DAgger's iterations).

Episode seeds are drawn below ``TRAIN_SEED_LIMIT`` from the distillation seed, never the
EVAL or VALIDATION seeds. The result is a run directory like ``jerkadm train``'s (``config.yaml``
with the observation layout and decision delay, ``model.zip``, ``vecnormalize.pkl``), which
``evaluate``, ``deploy`` and ``--init-from`` take; its ``distill.json`` records the teachers (with
the SHA-256 of each model), the iterations' imitation errors and the wall time.

    jerkadm distill --config configs/distill_general.yaml --seed 0 --out runs/general_s0
    jerkadm distill --teacher jerkadm/PoleContact-v0=models/pole --teacher jerkadm/HandGuide-v0=models/mixed --out runs/two
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any, cast

import numpy as np

__all__ = ["DistillConfig", "distill", "main"]

#: Mixed into the distillation seed for the episodes' seeds (the network's own seed is the seed itself).
EPISODE_STREAM = 0x44495354
#: The general tuner's env: every task's observation has its layout.
STUDENT_ENV = "jerkadm/Mixed-v0"
#: The file of a distilled run that records how it was made.
DISTILL_RECORD = "distill.json"


@dataclass
class DistillConfig:
    """What a distillation runs.

    Attributes:
        teachers: env id -> the run directory of that task's tuner (a shipped one is loaded through
            ``load_shipped``, i.e. after its SHA256SUMS match).
        seed: the network's seed and the episodes' (drawn below TRAIN_SEED_LIMIT).
        iterations: DAgger iterations after the teachers' own episodes (0: behaviour cloning only).
        episodes: episodes of each task per iteration.
        epochs: passes over the data set at each fit.
        batch_size: pairs per gradient step.
        learning_rate: Adam's step size.
        net_arch: hidden layers of the student's policy and value networks.
        log_std_init: the student's exploration noise (log of the std, action units), for a later
            PPO fine-tuning (``--init-from``); its deterministic actions do not use it.
    """

    teachers: dict[str, str]
    seed: int = 0
    iterations: int = 6
    episodes: int = 24
    epochs: int = 30
    batch_size: int = 256
    learning_rate: float = 1e-3
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    log_std_init: float = -1.0

    def __post_init__(self) -> None:
        """Raise ValueError, naming the key and its value, for a setting that cannot run."""
        import math

        for key, least in (("iterations", 0), ("episodes", 1), ("epochs", 1), ("batch_size", 1)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"distill: {key} must be an integer >= {least}, got {value!r}")
        if not (isinstance(self.learning_rate, (int, float)) and math.isfinite(self.learning_rate)):
            raise ValueError(f"distill: learning_rate must be a finite number > 0, got {self.learning_rate!r}")
        if self.learning_rate <= 0:
            raise ValueError(f"distill: learning_rate must be a finite number > 0, got {self.learning_rate!r}")
        if not self.net_arch or not all(
            isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in self.net_arch
        ):
            raise ValueError(f"distill: net_arch must list positive integers, got {self.net_arch!r}")
        if not isinstance(self.teachers, dict):
            raise ValueError(f"distill: teachers must map env ids to run directories, got {self.teachers!r}")


def _sha256(path: str) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def _load_teacher(run_dir: str):
    from .integrity import MANIFEST_NAME
    from .runs import load_run, load_shipped

    return load_shipped(run_dir) if os.path.isfile(os.path.join(run_dir, MANIFEST_NAME)) else load_run(run_dir)


def _episode(env, seed: int, teacher, act) -> tuple[np.ndarray, np.ndarray, float]:
    """Play one episode from ``reset(seed)`` with ``act(obs)`` (None: the teacher's own actions).

    Returns every observation, the teacher's deterministic action at each, and the return.
    """
    obs, _ = env.reset(seed=seed)
    observations, labels, total = [], [], 0.0
    while True:
        label = np.asarray(teacher.predict(obs, deterministic=True)[0], dtype=np.float32)
        observations.append(np.asarray(obs, dtype=np.float32))
        labels.append(label)
        obs, reward, term, trunc, _ = env.step(label if act is None else act(obs))
        total += float(reward)
        if term or trunc:
            return np.stack(observations), np.stack(labels), total


class _Student:
    """The student: an SB3 PPO model on the general env, fitted by regression of its mean action."""

    def __init__(self, cfg: DistillConfig) -> None:
        import gymnasium as gym
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        from .config import TORCH_THREADS

        torch.set_num_threads(TORCH_THREADS)
        self.cfg = cfg
        self.venv = VecNormalize(
            DummyVecEnv([lambda: gym.make(STUDENT_ENV)]), norm_obs=True, norm_reward=False, training=False
        )
        self.model = PPO(
            "MlpPolicy",
            self.venv,
            seed=cfg.seed,
            device="cpu",
            policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init},
        )
        self.initial_state = {k: v.clone() for k, v in self.model.policy.state_dict().items()}

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self.venv.normalize_obs(obs), dtype=np.float32)

    def fit(self, obs: np.ndarray, labels: np.ndarray, rng: np.random.Generator) -> float:
        """Refit from the initial weights to (obs, labels); the normaliser from ``obs``. Returns the final MSE."""
        import torch
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        stats = RunningMeanStd(shape=obs.shape[1:])
        stats.mean, stats.var, stats.count = (
            obs.mean(axis=0).astype(np.float64),
            obs.var(axis=0).astype(np.float64),
            len(obs),
        )
        self.venv.obs_rms = cast(Any, stats)  # one Box observation: one RunningMeanStd
        policy = self.model.policy
        policy.load_state_dict(self.initial_state)
        x = torch.as_tensor(self.normalize(obs))
        y = torch.as_tensor(labels)
        params = [p for name, p in policy.named_parameters() if not name.startswith(("value_net", "log_std"))]
        optim = torch.optim.Adam(params, lr=self.cfg.learning_rate)
        n = len(x)
        for _ in range(self.cfg.epochs):
            order = torch.as_tensor(rng.permutation(n))
            for start in range(0, n, self.cfg.batch_size):
                idx = order[start : start + self.cfg.batch_size]
                loss = torch.mean((self._mean(x[idx]) - y[idx]) ** 2)
                optim.zero_grad()
                loss.backward()
                optim.step()
        with torch.no_grad():
            return float(torch.mean((self._mean(x) - y) ** 2))

    def _mean(self, x):
        dist = self.model.policy.get_distribution(x)
        return dist.distribution.mean

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.model.predict(self.normalize(obs), deterministic=True)[0]

    def mse(self, obs: np.ndarray, labels: np.ndarray) -> float:
        import torch

        with torch.no_grad():
            pred = np.clip(self._mean(torch.as_tensor(self.normalize(obs))).numpy(), -1.0, 1.0)
        return float(np.mean((pred - labels) ** 2))


def distill(cfg: DistillConfig, out_dir: str, verbose: bool = True, policies: dict[str, Any] | None = None) -> str:
    """Distil ``cfg.teachers`` into one general tuner in ``out_dir``; return ``out_dir``.

    ``policies`` (env id -> a policy with SB3's ``predict``, e.g. a baseline) replaces the teachers
    of ``cfg.teachers`` for those envs; each plays on its ``env_kwargs``.

    Raises:
        agents.training.runs.ObservationLayoutError: a teacher's observation or decision delay is
            not the general env's.
        ValueError: no teacher, or a teacher's env id that is not a task of the general env.
    """
    import gymnasium as gym
    import yaml

    import jerkadm_env  # noqa: F401  (registers the env ids)
    from jerkadm_env.envs import ENV_IDS, TRAIN_SEED_LIMIT

    from ..common.provenance import git_commit
    from .config import OBS_LAYOUT_KEY, RUN_CONFIG, RUN_MODEL, RUN_VECNORMALIZE, run_obs_layout

    given = dict(policies or {})
    if not cfg.teachers and not given:
        raise ValueError("distill needs at least one teacher (--teacher ENV_ID=RUN_DIR)")
    for env_id in {**cfg.teachers, **given}:
        if env_id not in ENV_IDS or env_id == STUDENT_ENV:
            raise ValueError(f"a teacher's env must be one task of {STUDENT_ENV}, got {env_id!r}")
    t0 = time.time()
    teachers = {env_id: given.get(env_id) or _load_teacher(run_dir) for env_id, run_dir in cfg.teachers.items()}
    teachers.update(given)
    envs = {}
    student = _Student(cfg)
    for env_id, teacher in teachers.items():
        trained = teacher.run_kwargs() if hasattr(teacher, "run_kwargs") else dict(teacher.env_kwargs)
        envs[env_id] = gym.make(env_id, **trained)  # the draws it was trained on
        if hasattr(teacher, "check_env"):  # a trained run: its observation and decision delay are the envs'
            teacher.check_env(envs[env_id])
            teacher.check_env(student.venv.envs[0])
    rng = np.random.default_rng([cfg.seed, EPISODE_STREAM])
    fit_rng = np.random.default_rng(cfg.seed)
    data: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {env_id: [] for env_id in teachers}
    history = []
    for it in range(cfg.iterations + 1):
        row: dict[str, Any] = {"iteration": it, "player": "teacher" if it == 0 else "student", "tasks": {}}
        for env_id, teacher in teachers.items():
            returns, new = [], []
            for _ in range(cfg.episodes):
                seed = int(rng.integers(TRAIN_SEED_LIMIT))
                obs, labels, ret = _episode(envs[env_id], seed, teacher, None if it == 0 else student.act)
                new.append((obs, labels))
                returns.append(ret)
            task = {"mean_return": float(np.mean(returns)), "pairs": int(sum(len(o) for o, _ in new))}
            if it > 0:  # how well the last fit imitates on the states the student reaches itself
                task["mse_on_student_states"] = student.mse(
                    np.concatenate([o for o, _ in new]), np.concatenate([y for _, y in new])
                )
            data[env_id].extend(new)
            row["tasks"][env_id] = task
        obs = np.concatenate([o for pairs in data.values() for o, _ in pairs])
        labels = np.concatenate([y for pairs in data.values() for _, y in pairs])
        row["fit_mse"] = student.fit(obs, labels, fit_rng)
        row["pairs"] = int(len(obs))
        row["seconds"] = round(time.time() - t0, 1)
        history.append(row)
        if verbose:
            tasks = ", ".join(
                f"{e.split('/')[-1]} {t['mean_return']:+.1f}"
                + (f" (mse {t['mse_on_student_states']:.4f})" if "mse_on_student_states" in t else "")
                for e, t in row["tasks"].items()
            )
            print(f"iteration {it} ({row['player']}): {tasks}; fit mse {row['fit_mse']:.4f} on {row['pairs']} pairs")
    os.makedirs(out_dir, exist_ok=True)
    student.model.save(os.path.join(out_dir, RUN_MODEL))
    student.venv.save(os.path.join(out_dir, RUN_VECNORMALIZE))
    name = os.path.basename(os.path.normpath(out_dir))
    run_cfg = {
        "env_id": STUDENT_ENV,
        "algo": "ppo",
        "env_kwargs": {},
        "seed": cfg.seed,
        "policy": "MlpPolicy",
        "policy_kwargs": {"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init},
        "normalize": True,
        "name": name,
        OBS_LAYOUT_KEY: run_obs_layout({}),
    }
    with open(os.path.join(out_dir, RUN_CONFIG), "w") as fh:
        yaml.safe_dump(run_cfg, fh, sort_keys=False)
    with open(os.path.join(out_dir, "git_commit.txt"), "w") as fh:
        fh.write(git_commit() + "\n")
    record = {
        "config": asdict(cfg),
        "teachers": {
            env_id: (
                {"policy": getattr(given[env_id], "name", type(given[env_id]).__name__)}
                if env_id in given
                else {
                    "run": cfg.teachers[env_id],
                    "model_sha256": _sha256(os.path.join(cfg.teachers[env_id], RUN_MODEL)),
                }
            )
            for env_id in teachers
        },
        "history": history,
        "wall_seconds": round(time.time() - t0, 1),
    }
    with open(os.path.join(out_dir, DISTILL_RECORD), "w") as fh:
        json.dump(record, fh, indent=1)
    for env in envs.values():
        env.close()
    student.venv.close()
    return out_dir


def _teacher(text: str) -> tuple[str, str]:
    env_id, sep, run_dir = text.partition("=")
    if not sep or not env_id or not run_dir:
        raise argparse.ArgumentTypeError(f"a teacher is ENV_ID=RUN_DIR, got {text!r}")
    return env_id, run_dir


def load_distill_config(path: str | None) -> dict[str, Any]:
    """The keys of a distillation YAML (those of :class:`DistillConfig`); {} without a file.

    Raises:
        UsageError: the file is not a mapping, or has a key DistillConfig does not.
    """
    import dataclasses

    import yaml

    from ..common.errors import UsageError

    if path is None:
        return {}
    with open(path) as fh:
        doc = yaml.safe_load(fh) or {}
    if not isinstance(doc, dict):
        raise UsageError(f"{path}: a distillation config is a mapping of DistillConfig's keys")
    known = {f.name for f in dataclasses.fields(DistillConfig)}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise UsageError(f"{path}: unknown key(s) {unknown}; the keys are {sorted(known)}")
    return doc


def main(argv: list[str] | None = None) -> int:
    """``jerkadm distill``: one general tuner from task tuners."""
    from ..common.errors import CliParser, UsageError
    from .validate import check_run_dir

    parser = CliParser(prog="jerkadm distill", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default=None, help="a YAML of DistillConfig's keys (configs/distill_general.yaml)")
    parser.add_argument(
        "--teacher", type=_teacher, action="append", default=[], metavar="ENV_ID=RUN_DIR", help="a task's tuner"
    )
    parser.add_argument("--out", required=True, help="the distilled run's directory")
    for key in ("seed", "iterations", "episodes", "epochs", "batch_size"):
        parser.add_argument(f"--{key.replace('_', '-')}", type=int, default=None)
    parser.add_argument("--learning-rate", type=float, default=None)
    args = parser.parse_args(argv)
    doc = load_distill_config(args.config)
    doc["teachers"] = {**(doc.get("teachers") or {}), **dict(args.teacher)}
    for key in ("seed", "iterations", "episodes", "epochs", "batch_size", "learning_rate"):
        if getattr(args, key) is not None:
            doc[key] = getattr(args, key)
    if not doc["teachers"]:
        raise UsageError("no teacher: give --teacher ENV_ID=RUN_DIR or a --config with teachers")
    try:
        cfg = DistillConfig(**doc)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for run_dir in cfg.teachers.values():
        check_run_dir(run_dir)
    if os.path.exists(os.path.join(args.out, "model.zip")):
        raise UsageError(f"--out {args.out} already holds a model")
    try:
        distill(cfg, args.out)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(f"distilled into {args.out}")
    return 0
