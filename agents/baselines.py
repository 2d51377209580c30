"""Fixed-parameter baselines with stable-baselines3's ``predict()`` protocol.

A baseline answers every observation with the same action, so SB3's
``evaluate_policy`` and :mod:`agents.evaluate` treat it exactly like a
trained agent. Some baselines also need the environment built differently
(plain admittance is a controller variant, not a parameter choice): their
``env_kwargs`` say how, and every evaluator here applies them.

- :class:`Table1`: cP with the paper's Table 1.
- :class:`SimpleJerk`: cN, the constant jerk interval (J_y = J).
- :class:`Linear`: plain admittance (5), no limits (``variant="linear"``).
- :class:`BestFixed`: the best constant parameters an Optuna search found
  (:func:`tune_fixed`), with as many env steps as the RL run it is compared
  with.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

import gymnasium as gym
import numpy as np

import jerkadm_env  # noqa: F401  (registers the env ids)
from jerkadm_env.controller import LimiterParams
from jerkadm_env.envs import TRAIN_SEED_LIMIT, JerkAdmittanceTuningEnv

__all__ = ["FixedPolicy", "Table1", "SimpleJerk", "Linear", "BestFixed", "tune_fixed", "BASELINES"]


class FixedPolicy:
    """A policy that always plays ``action``; SB3's ``predict`` protocol.

    Attributes:
        name: label in tables and plots.
        action: the action, float32, in the env's action space.
        env_kwargs: keyword arguments the env must be made with.
    """

    name = "fixed"
    env_kwargs: dict[str, Any] = {}

    def __init__(self, action: np.ndarray, name: str | None = None, env_kwargs: dict[str, Any] | None = None) -> None:
        self.action = np.asarray(action, dtype=np.float32)
        if name is not None:
            self.name = name
        if env_kwargs is not None:
            self.env_kwargs = dict(env_kwargs)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return (action, state) for one observation or a batch of them."""
        obs = np.asarray(observation)
        single = obs.ndim == 1
        actions = self.action if single else np.tile(self.action, (obs.shape[0], 1))
        return actions, state

    @classmethod
    def from_limiter(cls, limiter: LimiterParams, per_joint: bool = False, **kw) -> "FixedPolicy":
        """The action that sets ``limiter`` (through the env's own inverse mapping)."""
        env = _mapping_env(per_joint)
        return cls(env.params_to_action(limiter), **kw)


_MAPPERS: dict[bool, JerkAdmittanceTuningEnv] = {}


def _mapping_env(per_joint: bool) -> JerkAdmittanceTuningEnv:
    """An env instance used only for its action mapping (cached)."""
    if per_joint not in _MAPPERS:
        _MAPPERS[per_joint] = JerkAdmittanceTuningEnv("pole_contact", per_joint=per_joint)
    return _MAPPERS[per_joint]


def Table1(per_joint: bool = False) -> FixedPolicy:
    """cP with the paper's Table 1 parameters."""
    return FixedPolicy.from_limiter(LimiterParams.table1(), per_joint, name="Table1")


def SimpleJerk(per_joint: bool = False) -> FixedPolicy:
    """cN: Table 1 with the constant jerk interval [-J, J] (J_y = J)."""
    t1 = LimiterParams.table1()
    return FixedPolicy.from_limiter(t1.replace(Jy=t1.J), per_joint, name="SimpleJerk")


def Linear(per_joint: bool = False) -> FixedPolicy:
    """Plain admittance: the env runs the linear variant; the action is ignored."""
    return FixedPolicy.from_limiter(LimiterParams.table1(), per_joint, name="Linear", env_kwargs={"variant": "linear"})


class BestFixed(FixedPolicy):
    """The constant action found by :func:`tune_fixed`, loaded from its result file."""

    name = "BestFixed"

    @classmethod
    def load(cls, path: str) -> "BestFixed":
        with open(path) as fh:
            doc = json.load(fh)
        return cls(np.asarray(doc["action"], dtype=np.float32), name=doc.get("name", "BestFixed"),
                   env_kwargs=doc.get("env_kwargs") or None)


BASELINES = {"Table1": Table1, "SimpleJerk": SimpleJerk, "Linear": Linear}


def episode_return(env: gym.Env, action: np.ndarray, seed: int) -> tuple[float, int]:
    """Return and length of one episode playing ``action`` from ``reset(seed=seed)``."""
    env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, _ = env.step(action)
        total += float(r)
        steps += 1
        if term or trunc:
            return total, steps


def _search(
    env_id: str,
    env_kwargs: dict[str, Any],
    budget_steps: int,
    episodes_per_trial: int,
    seed: int,
    storage: str | None,
    study_name: str,
    worker: int,
    verbose: bool,
):
    """One search worker: ask, play, tell, until the study's env steps reach the budget."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    env = gym.make(env_id, disable_env_checker=True, **env_kwargs)
    sampler = optuna.samplers.TPESampler(seed=seed + worker, constant_liar=True)
    if storage:
        study = optuna.load_study(study_name=study_name, storage=_rdb(storage), sampler=sampler)
    else:
        study = _MEMORY_STUDIES[study_name]
    rng = np.random.default_rng([seed, worker])
    t0 = time.time()

    def used() -> int:
        return sum(int(t.user_attrs.get("env_steps", 0)) for t in study.get_trials(deepcopy=False))

    while used() < budget_steps:
        _play_trial(study, study.ask(), env, episodes_per_trial, rng)
        if verbose and worker == 0 and len(study.trials) % 20 == 0:
            print(f"  tune-fixed: {len(study.trials)} trials, {used()}/{budget_steps} env steps, "
                  f"best return {study.best_value:.2f} ({time.time() - t0:.0f} s)", flush=True)
    env.close()


_MEMORY_STUDIES: dict[str, Any] = {}
#: Random stream of the first (Table 1) trial's episode seeds; workers use 0, 1, ...
FIRST_TRIAL_STREAM = 2**31
#: Seconds a process waits for a locked SQLite study before it fails.
SQLITE_TIMEOUT = 60.0


def _rdb(storage: str):
    """An Optuna storage for the URL; SQLite gets a lock timeout so that parallel workers wait."""
    import optuna

    if storage.startswith("sqlite"):
        return optuna.storages.RDBStorage(storage, engine_kwargs={"connect_args": {"timeout": SQLITE_TIMEOUT}})
    return storage


def _play_trial(study, trial, env: gym.Env, episodes_per_trial: int, rng: np.random.Generator) -> None:
    """Play ``episodes_per_trial`` training episodes with the trial's constant action and tell the mean return."""
    dim = env.action_space.shape[0]
    action = np.array([trial.suggest_float(f"a{i}", -1.0, 1.0) for i in range(dim)], dtype=np.float32)
    returns, steps = [], 0
    for _ in range(episodes_per_trial):
        r, n = episode_return(env, action, int(rng.integers(TRAIN_SEED_LIMIT)))
        returns.append(r)
        steps += n
    trial.set_user_attr("env_steps", steps)
    study.tell(trial, float(np.mean(returns)))


def tune_fixed(
    env_id: str,
    budget_steps: int,
    *,
    env_kwargs: dict[str, Any] | None = None,
    episodes_per_trial: int = 2,
    seed: int = 0,
    storage: str | None = None,
    study_name: str | None = None,
    out: str | None = None,
    n_workers: int = 1,
    verbose: bool = True,
) -> dict[str, Any]:
    """Search the best constant action with Optuna (TPE) within ``budget_steps`` env steps.

    Each trial plays ``episodes_per_trial`` training episodes (seeds drawn
    below ``TRAIN_SEED_LIMIT``, never the evaluation seeds) and scores their
    mean return. The search stops when the env steps of all trials reach the
    budget, so it sees as much experience as the RL run it is compared with
    (it may pass the budget by up to ``n_workers - 1`` trials; the result
    says how many steps were used). The first trial is Table 1.

    Args:
        env_id: registered env id.
        budget_steps: env steps for the whole search.
        env_kwargs: passed to ``gym.make``.
        episodes_per_trial: episodes averaged per trial.
        seed: seed of the sampler and the episode seeds (with ``n_workers``
            1 the search is reproducible; parallel workers race).
        storage: an Optuna RDB URL (e.g. ``sqlite:///best_fixed.db`` or a
            PostgreSQL URL shared by several processes or machines, each
            running ``jerkadm tune-fixed`` with the same ``--study-name``);
            default: an embedded SQLite file next to ``out`` (in memory
            without ``out``).
        study_name: name of the study in the storage (default from env id and seed).
        out: JSON file to write the result to.
        n_workers: processes searching in parallel (needs a storage).

    Returns:
        dict with the best action, its limiter parameters, its mean training
        return, the trials run and the env steps used.
    """
    import multiprocessing as mp

    import optuna

    env_kwargs = dict(env_kwargs or {})
    if out is not None:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    if storage is None and out is not None:
        storage = "sqlite:///" + os.path.splitext(os.path.abspath(out))[0] + ".db"
    if n_workers > 1 and storage is None:
        raise ValueError("n_workers > 1 needs a storage (an RDB URL or an out file)")
    study_name = study_name or f"best_fixed_{env_id.replace('/', '_')}_{seed}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="maximize",
        storage=_rdb(storage) if storage else None,
        study_name=study_name,
        load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=seed, constant_liar=True),
    )
    if storage is None:
        _MEMORY_STUDIES[study_name] = study
    env = gym.make(env_id, disable_env_checker=True, **env_kwargs)
    base: JerkAdmittanceTuningEnv = env.unwrapped
    t0 = time.time()
    # Start from the paper's choice, so the search can only improve on it. It is
    # played here, before any worker starts: an enqueued trial handed to two
    # parallel workers at once would make one of them fail.
    if len(study.trials) == 0:
        study.enqueue_trial({f"a{i}": float(v) for i, v in enumerate(Table1(base.per_joint).action)})
        _play_trial(study, study.ask(), env, episodes_per_trial, np.random.default_rng([seed, FIRST_TRIAL_STREAM]))
    args = (env_id, env_kwargs, budget_steps, episodes_per_trial, seed, storage, study_name)
    if n_workers > 1:
        ctx = mp.get_context("spawn")
        procs = [ctx.Process(target=_search, args=(*args, w, verbose)) for w in range(n_workers)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
        if any(p.exitcode != 0 for p in procs):
            raise RuntimeError(f"a tune-fixed worker failed (exit codes {[p.exitcode for p in procs]})")
        study = optuna.load_study(study_name=study_name, storage=_rdb(storage))
    else:
        _search(*args, 0, verbose)
    best_trial = study.best_trial
    dim = base.action_space.shape[0]
    best = np.array([best_trial.params[f"a{i}"] for i in range(dim)], dtype=np.float32)
    lim = base.action_to_params(best)
    used = sum(int(t.user_attrs.get("env_steps", 0)) for t in study.trials)
    result = {
        "name": "BestFixed",
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "action": best.tolist(),
        "limiter": {k: np.asarray(v).tolist() for k, v in lim.as_dict().items()},
        "train_return": float(best_trial.value),
        "trials": len(study.trials),
        "env_steps": int(used),
        "budget_steps": int(budget_steps),
        "storage": storage,
        "study_name": study_name,
        "n_workers": int(n_workers),
        "seconds": time.time() - t0,
    }
    _MEMORY_STUDIES.pop(study_name, None)
    env.close()
    if out is not None:
        with open(out, "w") as fh:
            json.dump(result, fh, indent=2)
    return result
