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

A teacher's key may also name a trade-off w of one task's preference env, ``ENV_ID@W``: teachers
each trained at one w (``env_kwargs: {preference: W}``) then make one preference-conditioned
tuner of that task (its env with ``preference: random``, w observed), which answers each w as
that w's teacher does (``configs/distill_preference_pole.yaml``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any, cast

import numpy as np

__all__ = ["AtTradeOff", "DistillConfig", "DistillError", "distill", "main", "parse_task", "student_env", "teacher_at"]

#: Mixed into the distillation seed for the episodes' seeds (the network's own seed is the seed itself).
EPISODE_STREAM = 0x44495354
#: The general tuner's env: every task's observation has its layout.
STUDENT_ENV = "jerkadm/Mixed-v0"
#: The file of a distilled run that records how it was made.
DISTILL_RECORD = "distill.json"
#: Between a teacher key's env id and its trade-off w (``jerkadm/PoleContact-v0@0.25``).
PREFERENCE_SEP = "@"
#: The action space's bound (the env's actions lie in [-1, 1]).
ACTION_BOUND = 1.0


@dataclass
class DistillConfig:
    """What a distillation runs.

    Attributes:
        teachers: env id -> the run directory of that task's tuner (a shipped one is loaded through
            ``load_shipped``, i.e. after its SHA256SUMS match); or ``ENV_ID@W`` -> the tuner of one
            task at the trade-off w in [0, 1] (every key then names the same task with a w).
        seed: the network's seed and the episodes' (drawn below TRAIN_SEED_LIMIT).
        iterations: DAgger iterations after the teachers' own episodes (0: behaviour cloning only).
        episodes: episodes of each task per iteration.
        epochs: passes over the data set at each fit.
        batch_size: pairs per gradient step.
        learning_rate: Adam's step size.
        net_arch: hidden layers of the student's policy and value networks.
        log_std_init: the student's exploration noise (log of the std, action units), for a later
            PPO fine-tuning (``--init-from``); its deterministic actions do not use it.
        retarget: let an ``ENV_ID@W`` key take a tuner trained at another trade-off w': it plays
            the episodes at W and answers as it would at w' (it observes w'), so the student answers
            W as that tuner answers w'. False refuses such a teacher.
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
    retarget: bool = False

    def __post_init__(self) -> None:
        """Raise ValueError, naming the key and its value, for a setting that cannot run."""
        import math

        for key, least in (("iterations", 0), ("episodes", 1), ("epochs", 1), ("batch_size", 1)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ValueError(f"distill: {key} must be an integer >= {least}, got {value!r}")
        lr = self.learning_rate
        if not (isinstance(lr, (int, float)) and math.isfinite(lr) and lr > 0):
            raise ValueError(f"distill: learning_rate must be a finite number > 0, got {self.learning_rate!r}")
        if not self.net_arch or not all(
            isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in self.net_arch
        ):
            raise ValueError(f"distill: net_arch must list positive integers, got {self.net_arch!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**32:
            raise ValueError(f"distill: seed must be an integer in [0, 2**32), got {self.seed!r}")
        std = self.log_std_init
        if isinstance(std, bool) or not isinstance(std, (int, float)) or not math.isfinite(std):
            raise ValueError(f"distill: log_std_init must be a finite number, got {self.log_std_init!r}")
        if not isinstance(self.teachers, dict) or not all(
            isinstance(k, str) and isinstance(v, str) and k and v for k, v in self.teachers.items()
        ):
            raise ValueError(f"distill: teachers must map env ids to run directories, got {self.teachers!r}")
        if not isinstance(self.retarget, bool):
            raise ValueError(f"distill: retarget must be true or false, got {self.retarget!r}")


class DistillError(ValueError):
    """A distillation that cannot start: a teacher or an output directory it cannot take (nothing is written)."""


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

    def __init__(self, cfg: DistillConfig, env_id: str, env_kwargs: dict[str, Any]) -> None:
        import gymnasium as gym
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        from .config import TORCH_THREADS

        torch.set_num_threads(TORCH_THREADS)
        self.cfg = cfg
        self.venv = VecNormalize(
            DummyVecEnv([lambda: gym.make(env_id, **env_kwargs)]), norm_obs=True, norm_reward=False, training=False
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
        return self.mse(obs, labels)

    def _mean(self, x):
        dist = self.model.policy.get_distribution(x)
        return dist.distribution.mean

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.model.predict(self.normalize(obs), deterministic=True)[0]

    def mse(self, obs: np.ndarray, labels: np.ndarray) -> float:
        """The mean squared error of the student's deterministic actions against ``labels``.

        The actions clipped to the action space, as played; squared action units of [-1, 1], averaged
        over the pairs and the action's entries.
        """
        import torch

        with torch.no_grad():
            pred = np.clip(self._mean(torch.as_tensor(self.normalize(obs))).numpy(), -ACTION_BOUND, ACTION_BOUND)
        return float(np.mean((pred - labels) ** 2))


def _split_kwargs(teacher) -> tuple[dict[str, Any], dict[str, Any]]:
    """A teacher's env kwargs: (what its policy needs: observation, actions, decision delay; its draws).

    A trained run keeps them apart itself (:class:`~agents.training.runs.TrainedPolicy`); a baseline's
    ``env_kwargs`` are split by :data:`~agents.training.runs.EPISODE_KWARGS`.
    """
    from .runs import EPISODE_KWARGS

    if hasattr(teacher, "run_kwargs"):
        own = dict(teacher.env_kwargs)
        return own, {k: v for k, v in teacher.run_kwargs().items() if k not in own}
    kwargs = dict(getattr(teacher, "env_kwargs", {}) or {})
    return {k: v for k, v in kwargs.items() if k not in EPISODE_KWARGS}, {
        k: v for k, v in kwargs.items() if k in EPISODE_KWARGS
    }


def _check_out(out_dir: str) -> None:
    """Raise DistillError unless ``out_dir`` can be written: absent or an empty directory."""
    if os.path.exists(out_dir) and not (os.path.isdir(out_dir) and not os.listdir(out_dir)):
        raise DistillError(f"--out {out_dir}: exists and is not an empty directory (a distillation writes a new one)")
    parent = os.path.dirname(os.path.abspath(out_dir))
    if os.path.exists(parent) and not os.access(parent, os.W_OK):
        raise DistillError(f"--out {out_dir}: its directory {parent} cannot be written")


def parse_task(key: str) -> tuple[str, float | None]:
    """A teacher key's env id and trade-off w (None for a plain ``ENV_ID``).

    Raises:
        DistillError: a w that is not a number in [0, 1].
    """
    env_id, sep, text = key.partition(PREFERENCE_SEP)
    if not sep:
        return key, None
    try:
        w = float(text)
    except ValueError:
        w = float("nan")
    if not 0.0 <= w <= 1.0:  # NaN fails too
        raise DistillError(f"teacher {key!r}: the w after {PREFERENCE_SEP!r} must be a number in [0, 1]")
    return env_id, w


def student_env(keys) -> tuple[str, dict[str, Any]]:
    """The student's env id and its own kwargs for teacher ``keys``.

    The general env for tasks; the task's env over random w (``preference: random``) for
    ``ENV_ID@W`` keys.

    Raises:
        DistillError: keys that mix tasks with trade-offs, or name trade-offs of different tasks,
            or an env id that is not a task of the general env.
    """
    from jerkadm_env.envs import ENV_IDS
    from jerkadm_env.envs.tuning_env import PREFERENCE_RANDOM

    tasks = [parse_task(k) for k in keys]
    for key, (env_id, _) in zip(keys, tasks, strict=True):
        if env_id not in ENV_IDS or env_id == STUDENT_ENV:
            raise DistillError(f"a teacher's env must be one task of {STUDENT_ENV}, got {key!r}")
    with_w = {w is not None for _, w in tasks}
    if with_w == {False}:
        return STUDENT_ENV, {}
    envs = {env_id for env_id, _ in tasks}
    if with_w != {True} or len(envs) != 1:
        raise DistillError(
            f"teachers at trade-offs ({PREFERENCE_SEP}W) must all be of one task, each with its w; got {sorted(keys)}"
        )
    return envs.pop(), {"preference": PREFERENCE_RANDOM}


def _teachers(
    cfg: DistillConfig, given: dict[str, Any]
) -> tuple[dict[str, Any], dict[str, dict], tuple[str, dict[str, Any]]]:
    """Each task's teacher, its record for distill.json, and the student's env (:func:`student_env`).

    A run is loaded through its SHA256SUMS where it has one.

    Raises:
        DistillError: no teacher, an env id that is not a task of the general env, a teacher at a
            trade-off it was not trained with, or a run that cannot be loaded as a tuner.
    """
    from .config import RUN_MODEL
    from .integrity import file_sha256
    from .runs import load_checked

    if not cfg.teachers and not given:
        raise DistillError("distill needs at least one teacher (--teacher ENV_ID=RUN_DIR)")
    teachers: dict[str, Any] = {}
    records: dict[str, dict] = {}
    student = student_env(list({**cfg.teachers, **given}))  # first: nothing is loaded for keys that cannot go together
    for env_id in {**cfg.teachers, **given}:
        if env_id in given:
            teachers[env_id] = given[env_id]
            name = getattr(given[env_id], "name", type(given[env_id]).__name__)
            where, records[env_id] = name, {"policy": name}
        else:
            where = run_dir = cfg.teachers[env_id]
            sha = file_sha256(os.path.join(run_dir, RUN_MODEL))  # the bytes that load_shipped checks next
            try:
                teachers[env_id] = load_checked(run_dir)
            except ValueError as exc:  # an older observation layout, an integrity failure
                raise DistillError(f"teacher {env_id}={run_dir}: {exc}") from exc
            records[env_id] = {"run": run_dir, "model_sha256": sha}
        w = parse_task(env_id)[1]
        if w is not None:
            teachers[env_id] = teacher_at(teachers[env_id], w, cfg.retarget, f"{env_id}={where}")
            if isinstance(teachers[env_id], AtTradeOff):
                records[env_id]["trained_at"] = teachers[env_id].w
    return teachers, records, student


def teacher_at(policy, w: float, retarget: bool, where: str):
    """``policy`` as the teacher of the trade-off ``w``.

    Itself where it was trained at ``w`` or is a baseline (which observes no w of its own); an
    :class:`AtTradeOff` where it was trained at another w and ``retarget``.

    Raises:
        DistillError: a tuner trained at another w (without ``retarget``), over random w, or without one.
    """
    if not hasattr(policy, "trained_preference"):
        return policy
    trained = policy.trained_preference
    own = float(trained) if isinstance(trained, (int, float)) else None
    if own == w:
        return policy
    if retarget and own is not None:
        return AtTradeOff(policy, own)
    hint = " (retarget: true lets it answer another w)" if own is not None else ""
    raise DistillError(f"teacher {where}: trained at preference {trained!r}, not at w = {w:g}{hint}")


class AtTradeOff:
    """A tuner trained at the trade-off ``w`` that answers another.

    It sees ``w`` as the observed w (the observation's last entry: the env keeps it last, and
    refuses ``observe_plant`` beside a preference) whatever the episode's is, and is otherwise the
    tuner itself.
    """

    def __init__(self, policy, w: float) -> None:
        self.policy, self.w = policy, w

    def predict(self, obs, deterministic: bool = True):
        """The tuner's ``predict`` on ``obs`` (one or a batch) with its own w as the observed w."""
        seen = np.array(obs, dtype=np.float32, copy=True)
        seen[..., -1] = self.w
        return self.policy.predict(seen, deterministic=deterministic)

    def __getattr__(self, name: str):
        return getattr(self.policy, name)


def distill(cfg: DistillConfig, out_dir: str, verbose: bool = True, policies: dict[str, Any] | None = None) -> str:
    """Distil ``cfg.teachers`` into one general tuner in a new ``out_dir``; return ``out_dir``.

    ``policies`` (env id -> a policy with SB3's ``predict``, e.g. a baseline) replaces the teachers
    of ``cfg.teachers`` for those envs; each plays on its ``env_kwargs``. The student takes the
    teachers' common env kwargs (what a policy needs: observation, actions, decision delay); their
    draws are the student's too where every teacher has the same, else ``distill.json`` lists each
    task's. ``out_dir`` is written whole at the end (through a ``.partial`` directory beside it).

    Raises:
        DistillError: before anything is played or written: no teacher, a teacher's env id that is
            not a task of the general env, teachers that need different env kwargs, a teacher whose
            observation or decision delay is not the general env's, an ``out_dir`` that exists and is
            not empty.
    """
    import shutil

    import gymnasium as gym
    import yaml

    import jerkadm_env  # noqa: F401  (registers the env ids)
    from jerkadm_env.envs import TRAIN_SEED_LIMIT

    from ..common.provenance import git_commit
    from .config import OBS_LAYOUT_KEY, RUN_CONFIG, RUN_GIT_COMMIT, RUN_MODEL, RUN_VECNORMALIZE, run_obs_layout
    from .runs import ObservationLayoutError

    _check_out(out_dir)
    t0 = time.time()
    teachers, records, (student_id, student_own) = _teachers(cfg, dict(policies or {}))
    tasks = {key: parse_task(key) for key in teachers}  # (env id, w or None)
    split = {env_id: _split_kwargs(teacher) for env_id, teacher in teachers.items()}
    needs = {env_id: own for env_id, (own, _) in split.items()}
    common = next(iter(needs.values()))
    if any(own != common for own in needs.values()):
        raise DistillError(f"the teachers need different env kwargs, so no one student can take them all: {needs}")
    draws = {env_id: d for env_id, (_, d) in split.items()}
    for env_id, (_, w) in tasks.items():
        if w is not None:  # the episodes of a trade-off's teacher are at its w
            draws[env_id] = {**draws[env_id], "preference": w}
    unweighted = [{k: v for k, v in d.items() if k != "preference"} for d in draws.values()]
    shared = unweighted[0] if all(d == unweighted[0] for d in unweighted) else {}
    student = _Student(cfg, student_id, {**common, **student_own})
    envs = {}
    try:
        for env_id, teacher in teachers.items():
            envs[env_id] = gym.make(tasks[env_id][0], **common, **draws[env_id])  # the draws it was trained on
            if hasattr(teacher, "check_env"):  # a trained run: its observation and decision delay are the envs'
                teacher.check_env(envs[env_id])
                teacher.check_env(student.venv.envs[0])
    except (ObservationLayoutError, ValueError) as exc:
        for env in envs.values():
            env.close()
        student.venv.close()
        raise DistillError(f"teacher {env_id}: {exc}") from exc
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
            if it > 0:  # how well the previous fit imitates on the states the student reaches itself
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
            summary = ", ".join(
                f"{e.split('/')[-1]} {t['mean_return']:+.1f}"
                + (f" (mse {t['mse_on_student_states']:.4f})" if "mse_on_student_states" in t else "")
                for e, t in row["tasks"].items()
            )
            print(f"iteration {it} ({row['player']}): {summary}; fit mse {row['fit_mse']:.4f} on {row['pairs']} pairs")
    partial = os.path.normpath(out_dir) + ".partial"
    shutil.rmtree(partial, ignore_errors=True)
    os.makedirs(partial)
    student.model.save(os.path.join(partial, RUN_MODEL))
    student.venv.save(os.path.join(partial, RUN_VECNORMALIZE))
    run_cfg = {
        "env_id": student_id,
        "algo": "ppo",
        "env_kwargs": {**common, **shared, **student_own},
        "seed": cfg.seed,
        "policy": "MlpPolicy",
        "policy_kwargs": {"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init},
        "normalize": True,
        "name": os.path.basename(os.path.normpath(out_dir)),
        OBS_LAYOUT_KEY: run_obs_layout({**common, **student_own}),
    }
    with open(os.path.join(partial, RUN_CONFIG), "w") as fh:
        yaml.safe_dump(run_cfg, fh, sort_keys=False)
    with open(os.path.join(partial, RUN_GIT_COMMIT), "w") as fh:
        fh.write(git_commit() + "\n")
    record = {
        "config": asdict(cfg),
        "teachers": records,
        "draws": draws,
        "history": history,
        "history_note": "each row's returns and mse_on_student_states are of the fit before it (row 0: the "
        "teachers'); fit_mse is of the row's own fit on every pair so far; mse in squared action units of [-1, 1]",
        "wall_seconds": round(time.time() - t0, 1),
    }
    with open(os.path.join(partial, DISTILL_RECORD), "w") as fh:
        json.dump(record, fh, indent=1)
    for env in envs.values():
        env.close()
    student.venv.close()
    if os.path.isdir(out_dir):
        os.rmdir(out_dir)  # empty (checked at the start)
    os.replace(partial, out_dir)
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

    from ..common.errors import UsageError, one_line

    if path is None:
        return {}
    with open(path) as fh:
        try:
            doc = yaml.safe_load(fh) or {}
        except yaml.YAMLError as exc:
            raise UsageError(f"{path}: not valid YAML ({one_line(exc)})") from None
    if not isinstance(doc, dict):
        raise UsageError(f"{path}: a distillation config is a mapping of DistillConfig's keys")
    teachers = doc.get("teachers", {})
    if not isinstance(teachers, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in teachers.items()
    ):
        raise UsageError(f"{path}: teachers must map env ids to run directories, got {teachers!r}")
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
    helps = {
        "seed": "the network's and the episodes' seed",
        "iterations": "DAgger iterations after the teachers' own episodes",
        "episodes": "episodes of each task per iteration",
        "epochs": "passes over the pairs at each fit",
        "batch_size": "pairs per gradient step",
    }
    defaults = DistillConfig(teachers={})
    for key, text in helps.items():
        parser.add_argument(
            f"--{key.replace('_', '-')}", type=int, default=None, help=f"{text} (default {getattr(defaults, key)})"
        )
    parser.add_argument(
        "--learning-rate", type=float, default=None, help=f"Adam's step size (default {defaults.learning_rate})"
    )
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
    try:
        distill(cfg, args.out)
    except DistillError as exc:  # raised before anything is played or written (a busy --out first)
        raise UsageError(str(exc)) from exc
    print(f"distilled into {args.out}")
    return 0
