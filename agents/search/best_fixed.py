"""The BestFixed search: the best constant limiter parameters, found with Optuna.

:func:`tune_fixed` plays constant actions (the fixed baselines' protocol,
:mod:`agents.evaluation.policies`) on batches of robots, one Optuna trial per action, from
any number of worker processes sharing one storage (SQLite or PostgreSQL), and writes the
winner as the :class:`~agents.evaluation.policies.BestFixed` result file.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from typing import Any, cast

import gymnasium as gym
import numpy as np

import jerkadm_env  # noqa: F401  (registers the env ids)
from jerkadm_env.envs import TRAIN_SEED_LIMIT

from ..evaluation.policies import BASELINES, BestFixed, FixedPolicy, Linear, SimpleJerk, Table1, action_codec  # noqa: F401  (re-exported)
from .storage import (
    GRACE_PERIOD,
    HEARTBEAT_INTERVAL,
    STORAGE_POLL_SECONDS,
    TrialBook,
    open_storage,
    quiet_optuna,
    shown_url,
    sigint_ignored,
    study_progress,
    warn,
    worker_id,
)

__all__ = [
    "FixedPolicy",
    "Table1",
    "SimpleJerk",
    "Linear",
    "BestFixed",
    "tune_fixed",
    "BASELINES",
    "make_batch_env",
    "play_batch",
    "open_storage",
    "TrialBook",
    "study_progress",
    "action_space_of",
    "quiet_optuna",
]


# ---------------------------------------------------------------- BestFixed search
#: Episodes each trial averages. Two noisy episodes let a lucky trial win
#: (README); four halve the variance of a trial's score.
DEFAULT_EPISODES_PER_TRIAL = 4
#: Trials a worker asks for at once and plays side by side in one vector env.
DEFAULT_BATCH = 8
#: Random stream of the trials' episode seeds (with the search seed and the trial number).
EPISODE_STREAM = 7
#: Seconds an interrupted tune-fixed gives its workers to hand their trials back.
INTERRUPT_GRACE = 30.0

_MEMORY_STUDIES: dict[str, Any] = {}


def make_batch_env(env_id: str, num_envs: int, env_kwargs: dict[str, Any] | None = None) -> gym.vector.VectorEnv:
    """``num_envs`` copies of ``env_id`` behind Gymnasium's VectorEnv API (NEXT_STEP autoreset).

    The search plays its trials through this one function: the jerkadm ids get their native
    batched env (:class:`jerkadm_env.envs.JerkAdmittanceTuningVecEnv`), other ids a SyncVectorEnv.
    """
    mode = "vector_entry_point" if gym.spec(env_id).vector_entry_point else "sync"  # the native env where there is one
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **(env_kwargs or {}))


def play_batch(venv: gym.vector.VectorEnv, actions: np.ndarray, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Play constant actions side by side: sub-env i plays ``actions[i]`` for episodes ``seeds[i]``.

    Episode e of every trial runs in lockstep from ``reset(seed=seeds[:, e])`` until each
    sub-env has ended once; a sub-env that has ended is masked out (the step that autoresets it,
    and those after, are not counted). Sub-envs beyond ``len(actions)`` idle and are ignored.

    Args:
        venv: a vector env with at least ``len(actions)`` sub-envs.
        actions: (n, action_dim) actions in [-1, 1].
        seeds: (n, episodes) reset seeds.

    Returns:
        (returns, steps): (n, episodes) episode returns and (n,) env steps played per trial.
    """
    actions = np.asarray(actions, dtype=np.float32)
    seeds = np.asarray(seeds, dtype=np.int64)
    n, episodes = seeds.shape
    num_envs = venv.num_envs
    if not 1 <= n <= num_envs or actions.shape[0] != n:
        raise ValueError(f"{n} trials with {actions.shape[0]} actions do not fit {num_envs} sub-envs")
    full = np.repeat(actions[:1], num_envs, axis=0)
    full[:n] = actions
    returns = np.zeros((n, episodes))
    steps = np.zeros(n, dtype=np.int64)
    for e in range(episodes):
        # VectorEnv.reset declares seed: int | None; its sub-classes (Sync, Async, the native one) take a list
        cast(Any, venv).reset(seed=[int(s) for s in seeds[:, e]] + [int(seeds[0, e])] * (num_envs - n))
        live = np.zeros(num_envs, dtype=bool)
        live[:n] = True
        while live.any():
            _, reward, terminated, truncated, _ = venv.step(full)
            mine = live[:n]
            returns[mine, e] += np.asarray(reward, dtype=np.float64)[:n][mine]
            steps[mine] += 1
            live &= ~(np.asarray(terminated) | np.asarray(truncated))
    return returns, steps


def trial_episode_seeds(seed: int, number: int, episodes: int) -> np.ndarray:
    """Reset seeds of trial ``number``'s episodes: training seeds, never ``EVAL_SEEDS``.

    They depend on the search seed and the trial's number only (not on the worker), so a
    retry (which keeps the number of the trial it retries) plays the same episodes.
    """
    return np.random.default_rng([seed, EPISODE_STREAM, number]).integers(TRAIN_SEED_LIMIT, size=episodes)


def action_space_of(env_id: str, env_kwargs: dict[str, Any]) -> dict:
    """The search space: one FloatDistribution in [-1, 1] per action dimension."""
    from optuna.distributions import FloatDistribution

    dim = action_codec(bool(env_kwargs.get("per_joint", False))).size
    return {f"a{i}": FloatDistribution(-1.0, 1.0) for i in range(dim)}


def _sampler_seed(seed: int, worker: int, storage: str | None) -> int:
    """TPE's seed for a worker.

    seed + worker on this machine's storages (reproducible with one worker); mixed with host and
    pid on a server, where workers on other machines use the same worker numbers.
    """
    if storage is None or storage.startswith("sqlite"):
        return seed + worker
    import socket
    import zlib

    mix = [seed, worker, os.getpid(), zlib.crc32(socket.gethostname().encode())]
    return int(np.random.SeedSequence(mix).generate_state(1)[0])


def _load_study(study_name: str, storage: str | None, heartbeat_interval: int, grace_period: int, sampler_seed: int):
    import optuna

    quiet_optuna()
    sampler = optuna.samplers.TPESampler(seed=sampler_seed, constant_liar=True)
    if storage is None:  # one worker, in this process: the study keeps the sampler it was made with
        return _MEMORY_STUDIES[study_name]
    return optuna.load_study(
        study_name=study_name, storage=open_storage(storage, heartbeat_interval, grace_period), sampler=sampler
    )


def _play(book: TrialBook, venv, trials: list, seed: int, episodes_per_trial: int) -> None:
    """Play ``trials`` in one batch and tell each its mean episode return."""
    names = list(book.distributions)
    actions = np.array([[t.params[k] for k in names] for t in trials], dtype=np.float32)
    seeds = np.stack(
        [trial_episode_seeds(seed, int(t.user_attrs.get("episodes_of", t.number)), episodes_per_trial) for t in trials]
    )
    returns, steps = play_batch(venv, actions, seeds)
    for t, r, n in zip(trials, returns, steps, strict=True):
        book.tell(t, float(np.mean(r)), int(n))


@dataclasses.dataclass(frozen=True)
class SearchSpec:
    """What every worker of one BestFixed search shares (see :func:`tune_fixed` for each field)."""

    env_id: str
    env_kwargs: dict[str, Any]
    budget_steps: int
    episodes_per_trial: int
    seed: int
    storage: str | None
    study_name: str
    batch: int
    heartbeat_interval: int
    grace_period: int
    verbose: bool


def _search(spec: SearchSpec, worker: int) -> None:
    """One search worker: ask a batch, play it, tell, until the study's env steps reach the budget.

    Past the budget it still plays the WAITING retries, and waits until no other worker holds
    a RUNNING trial (each ends as COMPLETE, or as FAIL with a retry once its heartbeat is
    stale), so that whichever worker finishes leaves a finished study. Any exception, Ctrl-C
    included, fails the trials it holds (they are retried) before it propagates.
    """
    env_id, env_kwargs, budget_steps, episodes_per_trial = (
        spec.env_id,
        spec.env_kwargs,
        spec.budget_steps,
        spec.episodes_per_trial,
    )
    seed, storage, study_name, batch = spec.seed, spec.storage, spec.study_name, spec.batch
    heartbeat_interval, grace_period, verbose = spec.heartbeat_interval, spec.grace_period, spec.verbose
    study = _load_study(study_name, storage, heartbeat_interval, grace_period, _sampler_seed(seed, worker, storage))
    book = TrialBook(study, worker_id(), action_space_of(env_id, env_kwargs), grace_period=grace_period)
    venv = make_batch_env(env_id, batch, env_kwargs)
    t0 = time.time()
    try:
        while True:
            book.fail_abandoned()
            used = book.used_steps()
            waiting, running = book.pending()
            if used >= budget_steps and waiting == 0:
                if running == 0:
                    break
                time.sleep(STORAGE_POLL_SECONDS)  # other workers' last trials, or a dead one's going stale
                continue
            _play(book, venv, book.ask(batch if used < budget_steps else min(batch, waiting)), seed, episodes_per_trial)
            if verbose and worker == 0:
                print(
                    f"  tune-fixed: {len(study.trials)} trials, {book.used_steps()}/{budget_steps} env steps "
                    f"({time.time() - t0:.0f} s)",
                    flush=True,
                )
    except BaseException as exc:
        with sigint_ignored():
            book.fail_held("interrupted" if isinstance(exc, KeyboardInterrupt) else f"{exc.__class__.__name__}: {exc}")
        raise
    finally:
        book.close()
        venv.close()


def _worker_main(spec: SearchSpec, worker: int) -> None:
    """A spawned worker process: :func:`_search`, with Ctrl-C as a quiet exit (code 130)."""
    import sys

    try:
        _search(spec, worker)
    except KeyboardInterrupt:
        sys.exit(130)


def _run_workers(spec: SearchSpec, n_workers: int) -> list[int]:
    """Spawn ``n_workers`` :func:`_search` processes and wait; return their exit codes.

    Ctrl-C: each worker fails the trials it holds; any that does not end within
    ``INTERRUPT_GRACE`` s is killed and this process fails its trials.
    """
    import multiprocessing as mp
    import signal

    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_worker_main, args=(spec, w)) for w in range(n_workers)]
    for p in procs:
        p.start()
    try:
        for p in procs:
            p.join()
    except KeyboardInterrupt:
        with sigint_ignored():
            for p in procs:
                if p.is_alive():
                    assert p.pid is not None  # started above: it has a pid
                    os.kill(p.pid, signal.SIGINT)  # a terminal's Ctrl-C reached them already; a second one is ignored
            deadline = time.monotonic() + INTERRUPT_GRACE
            for p in procs:
                p.join(max(deadline - time.monotonic(), 0.0))
                if p.is_alive():
                    p.kill()
                    p.join()
            _fail_trials_of(spec, {worker_id(p.pid) for p in procs})
        raise
    return cast("list[int]", [p.exitcode for p in procs])  # all joined (no timeout): each has its exit code


def _fail_trials_of(spec: SearchSpec, workers: set[str]) -> None:
    """Fail (and retry) the RUNNING trials that the given workers still hold."""
    from optuna.trial import TrialState

    study = _load_study(spec.study_name, spec.storage, spec.heartbeat_interval, spec.grace_period, spec.seed)
    book = TrialBook(study, worker_id(), {}, grace_period=spec.grace_period)
    try:
        for t in book.trials((TrialState.RUNNING,)):
            if t.user_attrs.get("worker") in workers:
                book.fail(t, "interrupted")
    finally:
        book.close()


def tune_fixed(
    env_id: str,
    budget_steps: int,
    *,
    env_kwargs: dict[str, Any] | None = None,
    episodes_per_trial: int = DEFAULT_EPISODES_PER_TRIAL,
    seed: int = 0,
    storage: str | None = None,
    study_name: str | None = None,
    out: str | None = None,
    n_workers: int = 1,
    batch: int = DEFAULT_BATCH,
    heartbeat_interval: int = HEARTBEAT_INTERVAL,
    grace_period: int = GRACE_PERIOD,
    verbose: bool = True,
) -> dict[str, Any]:
    """Search the best constant action with Optuna (TPE) within ``budget_steps`` env steps.

    Each trial plays ``episodes_per_trial`` training episodes (seeds drawn below
    ``TRAIN_SEED_LIMIT`` from the search seed and the trial number, never the evaluation
    seeds) and scores their mean return. A worker asks for ``batch`` trials at once and plays
    them side by side in one vector env (:func:`make_batch_env`). The search stops when the
    env steps of the finished trials reach the budget, so it sees as much experience as the RL
    run it is compared with; each worker may pass it by up to one batch (the result says how
    many steps were used). The first trial is Table 1.

    Several workers share one study through ``storage``: processes started here
    (``n_workers``), or ``jerkadm tune-fixed`` with the same ``--storage`` and ``--study-name``
    on other machines. A worker records a heartbeat for every trial it holds; the trials of a
    worker that dies are marked FAIL once their heartbeat is ``grace_period`` s old and
    played again by the others (the study still finishes its budget); Ctrl-C fails the trials
    held, and they are retried when the study is resumed. If workers started here die,
    this process finishes the study itself.

    Args:
        env_id: registered env id.
        budget_steps: env steps for the whole search.
        env_kwargs: passed to the env.
        episodes_per_trial: episodes averaged per trial (default 4).
        seed: seed of the sampler and the episode seeds (with ``n_workers`` 1 and a storage
            on this machine the search is reproducible; parallel workers race).
        storage: an Optuna RDB URL (``sqlite:///best_fixed.db``, or
            ``postgresql://user@host:port/db`` with the ``[distributed]`` extra); default: an
            SQLite file next to ``out`` (in memory without ``out``). An existing study of the
            same name is resumed.
        study_name: name of the study in the storage (default from env id and seed).
        out: JSON file to write the result to.
        n_workers: processes searching in parallel on this machine (needs a storage).
        batch: trials a worker plays at once (default 8).
        heartbeat_interval: s between heartbeats (default 5).
        grace_period: s without a heartbeat before a trial counts as abandoned (default 20).

    Returns:
        dict with the best action, its limiter parameters, its mean training return, the
        trials run (per state) and the env steps used.

    Raises:
        RuntimeError: the study could not be finished (every worker failed).
    """
    import optuna

    env_kwargs = dict(env_kwargs or {})
    if budget_steps < 1 or episodes_per_trial < 1 or batch < 1 or n_workers < 1:
        raise ValueError("budget_steps, episodes_per_trial, batch and n_workers must be >= 1")
    if out is not None:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    if storage is None and out is not None:
        storage = "sqlite:///" + os.path.splitext(os.path.abspath(out))[0] + ".db"
    if n_workers > 1 and storage is None:
        raise ValueError("n_workers > 1 needs a storage (an RDB URL or an out file)")
    study_name = study_name or f"best_fixed_{env_id.replace('/', '_')}_{seed}"
    quiet_optuna()
    study = optuna.create_study(
        direction="maximize",
        storage=open_storage(storage, heartbeat_interval, grace_period),
        study_name=study_name,
        load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=seed, constant_liar=True),
    )
    if storage is None:
        _MEMORY_STUDIES[study_name] = study
    t0 = time.time()
    space = action_space_of(env_id, env_kwargs)
    spec = SearchSpec(
        env_id=env_id,
        env_kwargs=env_kwargs,
        budget_steps=budget_steps,
        episodes_per_trial=episodes_per_trial,
        seed=seed,
        storage=storage,
        study_name=study_name,
        batch=batch,
        heartbeat_interval=heartbeat_interval,
        grace_period=grace_period,
        verbose=verbose,
    )
    try:
        if len(study.trials) == 0:
            # Start from the paper's choice, so the search can only improve on it.
            table1 = Table1(bool(env_kwargs.get("per_joint", False))).action
            study.enqueue_trial({k: float(v) for k, v in zip(space, table1, strict=True)}, skip_if_exists=True)
        if n_workers > 1:
            codes = _run_workers(spec, n_workers)
            study = optuna.load_study(
                study_name=study_name, storage=open_storage(storage, heartbeat_interval, grace_period)
            )
            progress = study_progress(study)
            if any(codes) and (progress["env_steps"] < budget_steps or progress["RUNNING"] or progress["WAITING"]):
                warn(f"workers ended with exit codes {codes}; finishing the study in this process")
                _search(spec, n_workers)
            elif any(codes):
                warn(f"workers ended with exit codes {codes}; the others finished the study (its trials were retried)")
        else:
            _search(spec, 0)
        if storage is not None:  # what a fresh reader of the storage sees
            study = optuna.load_study(
                study_name=study_name, storage=open_storage(storage, heartbeat_interval, grace_period)
            )
        progress = study_progress(study)
        best_trial = study.best_trial
    finally:
        _MEMORY_STUDIES.pop(study_name, None)
    assert best_trial.value is not None  # the best trial is a COMPLETE one: it has a value
    best = np.array([best_trial.params[k] for k in space], dtype=np.float32)
    lim = action_codec(bool(env_kwargs.get("per_joint", False))).to_params(best)
    result = {
        "name": "BestFixed",
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "action": best.tolist(),
        "limiter": {k: np.asarray(v).tolist() for k, v in lim.as_dict().items()},
        "train_return": float(best_trial.value),
        "best_trial": int(best_trial.number),
        "trials": len(study.trials),
        "trial_states": {k: v for k, v in progress.items() if k != "env_steps" and v},
        "env_steps": int(progress["env_steps"]),
        "budget_steps": int(budget_steps),
        "episodes_per_trial": int(episodes_per_trial),
        "batch": int(batch),
        "storage": shown_url(storage),
        "study_name": study_name,
        "n_workers": int(n_workers),
        "seconds": time.time() - t0,
    }
    if out is not None:
        with open(out, "w") as fh:
            json.dump(result, fh, indent=2)
    return result
