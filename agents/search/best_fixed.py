"""The BestFixed search: the best constant limiter parameters, found with Optuna.

:func:`tune_fixed` plays constant actions (the fixed baselines' protocol,
:mod:`agents.evaluation.policies`) on batches of robots, one Optuna trial per action, from
any number of worker processes sharing one storage (SQLite or PostgreSQL), and writes the
winner as the :class:`~agents.evaluation.policies.BestFixed` result file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import time
from typing import Any

import gymnasium as gym
import numpy as np

import jerkadm_env  # noqa: F401  (registers the env ids)
from jerkadm_env.envs import TRAIN_SEED_LIMIT

from ..evaluation.policies import BASELINES, BestFixed, FixedPolicy, Linear, SimpleJerk, Table1, action_codec  # noqa: F401  (re-exported)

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
#: Seconds between the heartbeats a worker records for every trial it holds.
HEARTBEAT_INTERVAL = 5
#: Seconds without a heartbeat after which a RUNNING trial counts as abandoned
#: (its worker died): it is marked FAIL and retried.
GRACE_PERIOD = 20
#: Retries of one trial (after a dead or interrupted worker) before it is given up.
MAX_RETRY = 3
#: Seconds a worker keeps retrying a storage call while the server does not
#: answer (a restart); past that it stops with an error that says to rerun.
STORAGE_OUTAGE_SECONDS = 120.0
#: Seconds between those retries, and between looks at other workers' trials
#: while a finished worker waits for them.
STORAGE_POLL_SECONDS = 1.0
#: Attempts at opening a storage whose schema other workers are creating at the same time.
SCHEMA_ATTEMPTS = 5
#: Seconds a process waits for a locked SQLite study before it fails.
SQLITE_TIMEOUT = 60.0
#: Random stream of the trials' episode seeds (with the search seed and the trial number).
EPISODE_STREAM = 7
#: Seconds an interrupted tune-fixed gives its workers to hand their trials back.
INTERRUPT_GRACE = 30.0
#: Prefix of the storage URLs that a driver package must serve, and the extra that installs it.
DRIVER_EXTRAS = {"postgresql": "distributed"}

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
        venv.reset(seed=[int(s) for s in seeds[:, e]] + [int(seeds[0, e])] * (num_envs - n))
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


def open_storage(url: str | None, heartbeat_interval: int = HEARTBEAT_INTERVAL, grace_period: int = GRACE_PERIOD):
    """An Optuna RDB storage for ``url`` with heartbeats and retries of abandoned trials.

    A RUNNING trial whose heartbeat is older than ``grace_period`` s is marked FAIL by
    ``optuna.storages.fail_stale_trials`` and re-enqueued (up to ``MAX_RETRY`` times) with its
    parameters; the retry records the trial it retries (``failed_trial``, ``retry_history`` in
    its system attributes). SQLite gets a lock timeout, so that parallel workers wait; server
    URLs get pre-pinged connections, so that a restarted server is reconnected to.

    Args:
        url: an SQLAlchemy URL, or None (in memory: no storage object).
        heartbeat_interval: seconds between heartbeats (whole seconds, as Optuna wants).
        grace_period: seconds, > heartbeat_interval.

    Raises:
        ImportError: the URL's database driver is missing (the message names the extra).
        ValueError: bad heartbeat settings.
    """
    import warnings

    import optuna

    if url is None:
        return None
    if int(heartbeat_interval) < 1 or int(grace_period) <= int(heartbeat_interval):
        raise ValueError(
            f"need heartbeat_interval >= 1 s and grace_period > heartbeat_interval, "
            f"got {heartbeat_interval} and {grace_period}"
        )
    if url.startswith("sqlite"):
        engine_kwargs = {"connect_args": {"timeout": SQLITE_TIMEOUT}}
    else:
        engine_kwargs = {"pool_pre_ping": True}
    retry = (
        getattr(optuna.storages, "RetryHeartbeatStaleTrialCallback", None) or optuna.storages.RetryFailedTrialCallback
    )
    import sqlalchemy.exc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            for attempt in range(SCHEMA_ATTEMPTS):
                try:
                    return optuna.storages.RDBStorage(
                        url,
                        engine_kwargs=engine_kwargs,
                        heartbeat_interval=int(heartbeat_interval),
                        grace_period=int(grace_period),
                        heartbeat_stale_trial_callback=retry(max_retry=MAX_RETRY),
                    )
                except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError):
                    # Workers that reach a fresh database together race to create Optuna's
                    # tables and types; the losers find them made on the next attempt.
                    if attempt == SCHEMA_ATTEMPTS - 1:
                        raise
                    time.sleep(STORAGE_POLL_SECONDS)
        except ImportError as exc:
            scheme = url.split(":", 1)[0]
            extra = next((e for prefix, e in DRIVER_EXTRAS.items() if scheme.startswith(prefix)), None)
            hint = (
                f'install the [{extra}] extra: pip install -e ".[{extra}]" (psycopg 3)'
                if extra
                else "install the driver SQLAlchemy names for it"
            )
            raise ImportError(f"no database driver for the storage URL scheme {scheme!r}: {hint}") from exc


def shown_url(url: str | None) -> str | None:
    """``url`` with its password masked, for results and logs."""
    if url is None:
        return None
    from sqlalchemy.engine import make_url

    return make_url(url).render_as_string(hide_password=True)


def _storage_errors() -> tuple[type[BaseException], ...]:
    import optuna
    import sqlalchemy.exc

    return (optuna.exceptions.StorageInternalError, sqlalchemy.exc.OperationalError, sqlalchemy.exc.InterfaceError)


class TrialBook:
    """The trials one search worker holds, and all it does with them.

    The one place that asks for trials (a batch at a time), records a heartbeat for each held
    trial (a thread, every heartbeat interval of the storage), tells results, fails trials
    (and hands each to the storage's retry callback), fails other workers' abandoned trials,
    and counts the study's env steps against the budget. Storage calls ride out a server
    that does not answer for up to ``outage_seconds`` s (a restart) and then raise a
    RuntimeError that says to rerun.

    User attributes it writes on a trial: ``worker`` (host:pid of the worker playing it),
    ``taken_up`` (the trial's own number, once a worker has recorded its first heartbeat),
    ``episodes_of`` (the trial number whose episode seeds it plays: its own, or the first
    one of the trials it retries), ``env_steps`` (env steps it played), ``fail_reason``.

    Args:
        study: the Optuna study.
        worker: this worker's id (host:pid).
        distributions: the search space, sampled at ask.
        grace_period: seconds after which a RUNNING trial nobody ever took up is abandoned.
        outage_seconds: how long storage calls are retried.
    """

    def __init__(
        self,
        study,
        worker: str,
        distributions: dict,
        grace_period: float = GRACE_PERIOD,
        outage_seconds: float = STORAGE_OUTAGE_SECONDS,
    ) -> None:
        import threading

        self.study = study
        self.storage = study._storage  # noqa: SLF001 (Optuna's own fail_stale_trials reads it too)
        self.worker = worker
        self.distributions = distributions
        self.grace_period = float(grace_period)
        self.outage_seconds = float(outage_seconds)
        self.held: dict[int, Any] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        interval = getattr(
            self.storage, "get_heartbeat_interval", lambda: None
        )()  # RDB storages beat, in-memory ones do not
        self.heartbeat_interval = interval
        self._beater = None
        if interval:
            self._beater = threading.Thread(target=self._beat_loop, args=(float(interval),), daemon=True)
            self._beater.start()

    # ------------------------------------------------------------- storage calls
    def _call(self, fn, what: str):
        """``fn()``, retried while the storage does not answer (up to ``outage_seconds``)."""
        errors = _storage_errors()
        t0 = time.monotonic()
        warned = False
        while True:
            try:
                return fn()
            except errors as exc:
                waited = time.monotonic() - t0
                if waited > self.outage_seconds:
                    raise RuntimeError(
                        f"the study storage has not answered for {waited:.0f} s ({what}: {exc.__class__.__name__}); "
                        f"the trials this worker held are retried when the study is resumed: rerun the same command"
                    ) from exc
                if not warned:
                    _warn(
                        f"worker {self.worker}: storage unreachable during {what}; retrying for up to {self.outage_seconds:.0f} s"
                    )
                    warned = True
                time.sleep(STORAGE_POLL_SECONDS)

    def _beat_loop(self, interval: float) -> None:
        failing = False
        while not self._stop.wait(interval):
            with self._lock:
                ids = [t._trial_id for t in self.held.values()]  # noqa: SLF001
            try:
                for trial_id in ids:
                    self.storage.record_heartbeat(trial_id)
                failing = False
            except Exception as exc:  # noqa: BLE001 (a heartbeat that fails must not kill the worker)
                if not failing:
                    _warn(f"worker {self.worker}: heartbeat failed ({exc.__class__.__name__}); retrying")
                failing = True

    def _frozen(self, trial):
        return self.storage.get_trial(trial._trial_id)  # noqa: SLF001

    # ------------------------------------------------------------- the study
    def trials(self, states=None) -> list:
        return self._call(lambda: self.study.get_trials(deepcopy=False, states=states), "reading the trials")

    def used_steps(self) -> int:
        """Env steps of the study's finished trials (COMPLETE and FAIL), the ones the budget counts."""
        from optuna.trial import TrialState

        return sum(int(t.user_attrs.get("env_steps", 0)) for t in self.trials((TrialState.COMPLETE, TrialState.FAIL)))

    def pending(self) -> tuple[int, int]:
        """(WAITING trials, RUNNING trials held by other workers)."""
        from optuna.trial import TrialState

        ts = self.trials((TrialState.WAITING, TrialState.RUNNING))
        waiting = sum(t.state == TrialState.WAITING for t in ts)
        return waiting, sum(t.state == TrialState.RUNNING and t.number not in self.held for t in ts)

    def fail_abandoned(self) -> None:
        """Fail (and retry) other workers' trials: stale heartbeats, and RUNNING trials no worker ever took up."""
        import datetime

        import optuna
        from optuna.trial import TrialState

        if self.heartbeat_interval is None:
            return
        self._call(lambda: optuna.storages.fail_stale_trials(self.study), "failing stale trials")
        # A worker that died between ask and its first heartbeat leaves a trial that
        # fail_stale_trials never sees (no heartbeat): its clock starts at datetime_start.
        too_old = datetime.datetime.now() - datetime.timedelta(seconds=self.grace_period)
        for t in self.trials((TrialState.RUNNING,)):
            if (
                t.user_attrs.get("taken_up") != t.number
                and t.number not in self.held
                and t.datetime_start
                and t.datetime_start < too_old
            ):
                self.fail(t, "abandoned before its worker took it up")

    def fail(self, frozen, reason: str) -> None:
        """Mark one trial FAIL and hand it to the storage's retry callback."""
        import optuna
        from optuna.trial import TrialState

        try:
            self.storage.set_trial_user_attr(frozen._trial_id, "fail_reason", reason)  # noqa: SLF001
            if not self.storage.set_trial_state_values(frozen._trial_id, state=TrialState.FAIL):  # noqa: SLF001
                return
        except optuna.exceptions.UpdateFinishedTrialError:
            return  # another worker finished or failed it first
        callback = getattr(self.storage, "get_heartbeat_stale_trial_callback", lambda: None)()
        if callback is not None:
            callback(self.study, self.storage.get_trial(frozen._trial_id))  # noqa: SLF001

    # ------------------------------------------------------------- this worker's trials
    def ask(self, n: int) -> list:
        """Ask for ``n`` trials (enqueued ones first, then the sampler's) and take them up."""
        out = []
        for _ in range(n):
            with _sigint_deferred():  # between ask and take-up a Ctrl-C would orphan the trial
                trial = self._call(lambda: self.study.ask(self.distributions), "ask")
                with self._lock:
                    self.held[trial.number] = trial
                self._call(lambda trial=trial: self._take_up(trial), "taking up a trial")
            out.append(trial)
        return out

    def claim_waiting(self):
        """Take up one WAITING (enqueued or retried) trial, or return None; never samples a new one."""
        import optuna
        from optuna.trial import TrialState

        for frozen in self.trials((TrialState.WAITING,)):
            with _sigint_deferred():
                try:
                    if not self._call(
                        lambda frozen=frozen: self.storage.set_trial_state_values(
                            frozen._trial_id, state=TrialState.RUNNING
                        ),  # noqa: SLF001
                        "claiming a trial",
                    ):
                        continue  # another worker took it
                except optuna.exceptions.UpdateFinishedTrialError:
                    continue
                trial = optuna.trial.Trial(self.study, frozen._trial_id)  # noqa: SLF001
                with self._lock:
                    self.held[trial.number] = trial
                self._call(lambda trial=trial: self._take_up(trial), "taking up a trial")
            return trial
        return None

    def _take_up(self, trial) -> None:
        if self.heartbeat_interval:
            self.storage.record_heartbeat(trial._trial_id)  # noqa: SLF001
        if "episodes_of" not in trial.user_attrs:  # a retry keeps the one it inherited
            trial.set_user_attr("episodes_of", trial.number)
        trial.set_user_attr("worker", self.worker)
        trial.set_user_attr("taken_up", trial.number)  # last; a retry inherits its original's, with another number

    def tell(self, trial, value: float, env_steps: int) -> bool:
        """Record ``env_steps`` and tell ``value``; False where the trial was no longer this worker's."""
        import optuna

        try:
            if self._call(lambda: self._frozen(trial).user_attrs.get("worker"), "checking a trial") != self.worker:
                _warn(
                    f"worker {self.worker}: trial {trial.number} was handed to another worker too; leaving it to that one"
                )
                return False
            self._call(lambda: trial.set_user_attr("env_steps", int(env_steps)), "recording env steps")
            self._call(lambda: self.study.tell(trial, float(value), skip_if_finished=True), "tell")
            return True
        except optuna.exceptions.UpdateFinishedTrialError:
            _warn(
                f"worker {self.worker}: trial {trial.number} was failed while it ran (its heartbeat lapsed); its retry plays it again"
            )
            return False
        finally:
            with self._lock:
                self.held.pop(trial.number, None)

    def drop(self, trial, reason: str) -> None:
        """End a held trial as FAIL with no retry (a duplicate of another one), noting ``reason``."""
        import optuna
        from optuna.trial import TrialState

        with self._lock:
            self.held.pop(trial.number, None)
        try:
            self._call(
                lambda: self.storage.set_trial_user_attr(trial._trial_id, "fail_reason", reason), "dropping a trial"
            )  # noqa: SLF001
            self._call(
                lambda: self.storage.set_trial_state_values(trial._trial_id, state=TrialState.FAIL), "dropping a trial"
            )  # noqa: SLF001
        except optuna.exceptions.UpdateFinishedTrialError:
            pass

    def fail_held(self, reason: str) -> None:
        """Fail every trial this worker holds (each one is retried); one attempt each, for a quick exit."""
        with self._lock:
            held = list(self.held.values())
            self.held.clear()
        for trial in held:
            try:
                self.fail(self._frozen(trial), reason)
            except Exception as exc:  # noqa: BLE001 (the server may be gone; the heartbeat then does it)
                _warn(
                    f"worker {self.worker}: could not fail trial {trial.number} ({exc.__class__.__name__}); "
                    f"it is failed and retried once its heartbeat is older than the grace period"
                )

    def close(self) -> None:
        self._stop.set()
        if self._beater is not None:
            self._beater.join()


def _warn(msg: str) -> None:
    import sys

    print(f"jerkadm: {msg}", file=sys.stderr, flush=True)


def _worker_id(pid: int | None = None) -> str:
    """A worker's id in the study: host:pid (of this process by default)."""
    import socket

    return f"{socket.gethostname()}:{os.getpid() if pid is None else pid}"


def action_space_of(env_id: str, env_kwargs: dict[str, Any]) -> dict:
    """The search space: one FloatDistribution in [-1, 1] per action dimension."""
    from optuna.distributions import FloatDistribution

    dim = action_codec(bool(env_kwargs.get("per_joint", False))).size
    return {f"a{i}": FloatDistribution(-1.0, 1.0) for i in range(dim)}


def _sampler_seed(seed: int, worker: int, storage: str | None) -> int:
    """TPE's seed for a worker: seed + worker on this machine's storages (reproducible with one
    worker); mixed with host and pid on a server, where workers on other machines use the same
    worker numbers."""
    if storage is None or storage.startswith("sqlite"):
        return seed + worker
    import socket
    import zlib

    mix = [seed, worker, os.getpid(), zlib.crc32(socket.gethostname().encode())]
    return int(np.random.SeedSequence(mix).generate_state(1)[0])


def quiet_optuna() -> None:
    """Optuna's notes on what this search does on purpose: heartbeats outside Study.optimize,
    fail_stale_trials (experimental), and the INFO line per trial."""
    import warnings

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used with Study.optimize")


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
    book = TrialBook(study, _worker_id(), action_space_of(env_id, env_kwargs), grace_period=grace_period)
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
        with _sigint_ignored():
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


@contextlib.contextmanager
def _sigint_ignored():
    """Ignore Ctrl-C during a cleanup that must not itself be interrupted (main thread only)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def _sigint_deferred():
    """Hold a Ctrl-C that arrives inside the block until its end (main thread only), so that a
    trial created in the storage is always one this worker knows it holds."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if caught:
        raise KeyboardInterrupt


def study_progress(study) -> dict[str, int]:
    """Counts a fresh reader sees: trials per state and the env steps the budget counts."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    out = {s.name: sum(t.state == s for t in trials) for s in TrialState}
    out["env_steps"] = sum(
        int(t.user_attrs.get("env_steps", 0)) for t in trials if t.state in (TrialState.COMPLETE, TrialState.FAIL)
    )
    return out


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
        with _sigint_ignored():
            for p in procs:
                if p.is_alive():
                    os.kill(p.pid, signal.SIGINT)  # a terminal's Ctrl-C reached them already; a second one is ignored
            deadline = time.monotonic() + INTERRUPT_GRACE
            for p in procs:
                p.join(max(deadline - time.monotonic(), 0.0))
                if p.is_alive():
                    p.kill()
                    p.join()
            _fail_trials_of(spec, {_worker_id(p.pid) for p in procs})
        raise
    return [p.exitcode for p in procs]


def _fail_trials_of(spec: SearchSpec, workers: set[str]) -> None:
    """Fail (and retry) the RUNNING trials that the given workers still hold."""
    from optuna.trial import TrialState

    study = _load_study(spec.study_name, spec.storage, spec.heartbeat_interval, spec.grace_period, spec.seed)
    book = TrialBook(study, _worker_id(), {}, grace_period=spec.grace_period)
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
                _warn(f"workers ended with exit codes {codes}; finishing the study in this process")
                _search(spec, n_workers)
            elif any(codes):
                _warn(f"workers ended with exit codes {codes}; the others finished the study (its trials were retried)")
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
