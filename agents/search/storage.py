"""The Optuna storage adapter: the one module that touches Optuna's private parts.

:class:`TrialBook` holds a search worker's trials and does everything the BestFixed search
(:mod:`agents.search.best_fixed`) and the sweep (:mod:`agents.search.sweep`) need from the study
storage: asking and taking up trials, heartbeats, failing and retrying abandoned trials, telling
results. Optuna's public API has no call for a trial's storage id or a study's storage, so this
module reads ``Study._storage`` and ``Trial._trial_id``, and only this module; ``pyproject.toml``
pins optuna to the minor release that the tests cover.
"""

from __future__ import annotations

import contextlib
import os
import time
from typing import Any

__all__ = [
    "HEARTBEAT_INTERVAL",
    "GRACE_PERIOD",
    "MAX_RETRY",
    "STORAGE_OUTAGE_SECONDS",
    "STORAGE_POLL_SECONDS",
    "open_storage",
    "shown_url",
    "storage_errors",
    "TrialBook",
    "worker_id",
    "quiet_optuna",
    "sigint_deferred",
    "sigint_ignored",
    "study_progress",
    "warn",
]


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

#: Prefix of the storage URLs that a driver package must serve, and the extra that installs it.
DRIVER_EXTRAS = {"postgresql": "distributed"}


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
    engine_kwargs: dict[str, Any]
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


def storage_errors() -> tuple[type[BaseException], ...]:
    """The exceptions of a storage that does not answer (Optuna's and SQLAlchemy's), the ones retried."""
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
        errors = storage_errors()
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
                    warn(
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
                    warn(f"worker {self.worker}: heartbeat failed ({exc.__class__.__name__}); retrying")
                failing = True

    def _frozen(self, trial):
        return self.storage.get_trial(trial._trial_id)  # noqa: SLF001

    # ------------------------------------------------------------- the study
    def trials(self, states=None) -> list:
        """The study's trials in ``states`` (default: all), not copied; retried while the storage does not answer."""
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
            with sigint_deferred():  # between ask and take-up a Ctrl-C would orphan the trial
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
            with sigint_deferred():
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
                warn(
                    f"worker {self.worker}: trial {trial.number} was handed to another worker too; leaving it to that one"
                )
                return False
            self._call(lambda: trial.set_user_attr("env_steps", int(env_steps)), "recording env steps")
            self._call(lambda: self.study.tell(trial, float(value), skip_if_finished=True), "tell")
            return True
        except optuna.exceptions.UpdateFinishedTrialError:
            warn(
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
                warn(
                    f"worker {self.worker}: could not fail trial {trial.number} ({exc.__class__.__name__}); "
                    f"it is failed and retried once its heartbeat is older than the grace period"
                )

    def close(self) -> None:
        """Stop the heartbeat thread and wait for it to end."""
        self._stop.set()
        if self._beater is not None:
            self._beater.join()


def warn(msg: str) -> None:
    """Print ``msg`` on stderr, prefixed ``jerkadm:``."""
    import sys

    print(f"jerkadm: {msg}", file=sys.stderr, flush=True)


def worker_id(pid: int | None = None) -> str:
    """A worker's id in the study: host:pid (of this process by default)."""
    import socket

    return f"{socket.gethostname()}:{os.getpid() if pid is None else pid}"


def quiet_optuna() -> None:
    """Silence Optuna's notes on what this search does on purpose.

    Those are: heartbeats outside Study.optimize, fail_stale_trials (experimental), and the INFO
    line per trial.
    """
    import warnings

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used with Study.optimize")


@contextlib.contextmanager
def sigint_ignored():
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
def sigint_deferred():
    """Hold a Ctrl-C that arrives inside the block until its end (main thread only).

    That way a trial created in the storage is always one this worker knows it holds.
    """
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
