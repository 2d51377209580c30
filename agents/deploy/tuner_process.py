"""The tuner of ``jerkadm deploy`` in its own process, so that the 500 Hz thread does only the tick.

The deployment's per-tick log lives in shared memory (:func:`shared_log`, an
anonymous ``mmap`` made before the fork). At the end of every window the
500 Hz thread sends a few bytes over a pipe (the window's index, its first
tick, its length, and whether the previous decision came into force); the
tuner's process reads the window from the shared log, classifies its bounds
with the limiters that were in force, computes the env's observation, runs
the policy's ``predict`` and sends the decision back. The 500 Hz thread
looks for the decision of window w at exactly tick ``decision_delay`` of
window w + 1 (:meth:`TunerProcess.take`, which never blocks on the real
clock): on time it comes into force at that tick; late, it is dropped, the
parameters hold and a miss is counted.

Time stamps are ``time.perf_counter`` (CLOCK_MONOTONIC, the same in both
processes), s.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import mmap
import multiprocessing
import signal
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from jerkadm_env.control.admittance import JerkLimitedAdmittance
from jerkadm_env.envs.measure import window_features
from jerkadm_env.loop.admittance_loop import LoopLog

__all__ = ["Decision", "TunerProcess", "TunerDied", "shared_log", "classify_segments"]

#: How long the first decision (with the tuner's warm-up: features and predict compiled) may take, s.
FIRST_DECISION_TIMEOUT = 300.0
#: How long close() waits for the tuner's process to end before it is killed, s.
CLOSE_TIMEOUT = 2.0
#: Byte alignment of each array in the shared log.
ALIGN = 64
#: A stall that never ends (the "tuner-stall" fault: the tuner's process stops answering), s.
FOREVER = math.inf


class TunerDied(RuntimeError):
    """The tuner's process ended or broke its pipe."""


@dataclasses.dataclass
class Decision:
    """One decision of the tuner: for the window ``window``, the limiter of the next one.

    ``limiter`` is None for the linear variant. ``sent_at`` / ``replied_at``: when the 500 Hz thread sent the
    window and when the tuner answered, s (perf_counter). ``observe_s`` / ``inference_s``: the features and
    observation, and the policy's predict, s.
    """

    window: int
    limiter: Any
    action: np.ndarray
    observation: np.ndarray
    summary: dict[str, float]
    u: np.ndarray
    observe_s: float
    inference_s: float
    sent_at: float
    replied_at: float

    @property
    def latency_s(self) -> float:
        """From the window's send to the tuner's answer, s."""
        return self.replied_at - self.sent_at


def shared_log(shapes: Mapping[str, tuple[tuple[int, ...], Any]]) -> dict[str, np.ndarray]:
    """Zeroed arrays ``{name: (shape, dtype)}`` in one anonymous shared ``mmap`` (shared with a forked child)."""
    offsets, total = {}, 0
    for name, (shape, dtype) in shapes.items():
        offsets[name] = total
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        total += -(-max(size, 1) // ALIGN) * ALIGN
    buf = mmap.mmap(-1, max(total, ALIGN))
    return {
        name: np.frombuffer(buf, dtype=dtype, count=int(np.prod(shape)), offset=offsets[name]).reshape(shape)
        for name, (shape, dtype) in shapes.items()
    }


def classify_segments(
    ctrl: JerkLimitedAdmittance,
    log: Mapping[str, np.ndarray],
    changes: list[tuple[int, Any]],
    ticks: int,
    v0: np.ndarray,
    a0: np.ndarray,
) -> None:
    """Fill ``log["bound"][:ticks]`` with the limiter in force at each tick.

    ``changes``: (first tick, limiter or None for "unchanged") in order, the first at tick 0; ``v0``, ``a0``:
    the controller's v (rad/s) and a (rad/s^2) before tick 0. ``ctrl`` is a scratch controller of the
    deployment's admittance and variant (its limiter is set here).
    """
    v_cmd, a_cmd = log["v_cmd"], log["a_cmd"]
    for i, (start, lim) in enumerate(changes):
        end = min(changes[i + 1][0] if i + 1 < len(changes) else ticks, ticks)
        if end <= start:
            continue
        if lim is not None:
            ctrl.set_limiter(lim)
        v_prev = np.concatenate([(v0 if start == 0 else v_cmd[start - 1])[None], v_cmd[start : end - 1]])
        a_prev = np.concatenate([(a0 if start == 0 else a_cmd[start - 1])[None], a_cmd[start : end - 1]])
        log["bound"][start:end] = ctrl.classify_bounds(
            v_prev, a_prev, log["j_star"][start:end], log["j_cmd"][start:end]
        )


def _scratch_controller(tuner, dt: float) -> JerkLimitedAdmittance:
    return JerkLimitedAdmittance(
        tuner.admittance, tuner.limiter0, dt, n_dof=len(tuner.joints), variant=tuner.variant, backend="numpy"
    )


def _decide(tuner, window: LoopLog | None, dt: float, sent_at: float) -> tuple:
    u_before = tuner.u.copy()
    lim = tuner.decide(window, dt)
    msg = (
        "decision",
        tuner.actions[-1],
        tuner.observations[-1],
        tuner.limiters[-1],
        tuner.u.copy(),
        tuner.observe_s[-1],
        tuner.inference_s[-1],
        sent_at,
        time.perf_counter(),
    )
    return lim, u_before, msg


def _serve(conn, tuner, log: dict[str, np.ndarray], dt: float, v0: np.ndarray, a0: np.ndarray) -> None:
    """The tuner's process: warm up, send the first decision, then one decision per window message."""
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):  # the deployment stops it; a signal to the group is for the parent
        signal.signal(getattr(signal, name), signal.SIG_IGN)
    try:
        ctrl = _scratch_controller(tuner, dt)
        n, c = tuner.ticks_per_step, len(tuner.joints)
        zeros = np.zeros((1, n, c))
        window_features(
            zeros, zeros, zeros, zeros, zeros, np.zeros((1, n, c), dtype=np.int8), zeros, V=tuner.V, A=tuner.A, dt=dt
        )
        lim, u_before, msg = _decide(tuner, None, dt, time.perf_counter())
        in_force, pending, pending_u = tuner.limiter0, lim, u_before  # the first comes into force in window 0
        conn.send((-1, *msg))
        while True:
            try:
                kind, *args = conn.recv()
            except EOFError:
                return
            if kind == "close":
                return
            if kind == "stall":
                end = time.perf_counter() + args[0]
                while time.perf_counter() < end:  # stops answering (a hung tuner); the parent kills it at the end
                    time.sleep(min(0.05, max(0.0, end - time.perf_counter())))
                continue
            w, start, length, change, sent_at = args
            window = {k: np.array(v[start : start + length]) for k, v in log.items()}
            changes: list[tuple[int, Any]] = [(0, in_force)]
            if change >= 0:  # the previous decision came into force at this tick of the window
                changes.append((change, pending))
                in_force = pending if pending is not None else in_force
            else:  # it did not: the tuner's parameters fall back to those in force
                tuner.u = pending_u
            wv0 = v0 if start == 0 else log["v_cmd"][start - 1]
            wa0 = a0 if start == 0 else log["a_cmd"][start - 1]
            classify_segments(ctrl, window, changes, length, wv0, wa0)
            pending, pending_u, msg = _decide(tuner, LoopLog(window, length), dt, sent_at)
            conn.send((w, *msg))
    except Exception as exc:  # noqa: BLE001 - reported to the 500 Hz thread, which stops the robot
        with contextlib.suppress(OSError, ValueError):
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class TunerProcess:
    """The tuner (an :class:`agents.deploy.tuner.Tuner`) in a forked process over the shared log ``log``.

    Args:
        tuner: the tuner (its policy and env are inherited by the fork, not pickled).
        log: the deployment's per-tick log, made by :func:`shared_log`.
        dt: the control period T, s.
        v0, a0: the controller's v (rad/s) and a (rad/s^2) before the run's first tick.
        wait_s: how long :meth:`take` waits for a decision that has not arrived, s: 0 on the real clock
            (the 500 Hz thread never blocks); a robot on a virtual clock has no real time to compare a
            decision's latency with, so tests wait (a decision is late only when it takes longer than this).

    Raises:
        TunerDied: the first decision did not come within FIRST_DECISION_TIMEOUT, or the process failed.
    """

    def __init__(self, tuner, log: dict[str, np.ndarray], dt: float, v0, a0, *, wait_s: float = 0.0) -> None:
        if not (math.isfinite(wait_s) and wait_s >= 0):
            raise ValueError(f"wait_s must be finite and >= 0 s, got {wait_s!r}")
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self.wait_s = float(wait_s)
        self.late = 0  # decisions that arrived after their deadline (dropped)
        self._proc = ctx.Process(
            target=_serve,
            args=(child, tuner, log, float(dt), np.asarray(v0, dtype=np.float64), np.asarray(a0, dtype=np.float64)),
            daemon=True,
            name="jerkadm-tuner",
        )
        self._proc.start()
        child.close()
        self._tuner = tuner
        if not self._conn.poll(FIRST_DECISION_TIMEOUT):
            self.close()
            raise TunerDied(f"the tuner's first decision did not come within {FIRST_DECISION_TIMEOUT:g} s")
        self.first = self._read()
        if self.first.window != -1:
            self.close()
            raise TunerDied("the tuner's process did not start")

    def _read(self) -> Decision:
        try:
            msg = self._conn.recv()
        except (EOFError, OSError) as exc:
            raise TunerDied(f"the tuner's process ended ({type(exc).__name__})") from exc
        if msg[0] == "error":
            raise TunerDied(f"policy error: {msg[1]}")
        w, _, action, obs, summary, u, observe_s, inference_s, sent_at, replied_at = msg
        return Decision(w, None, action, obs, summary, u, observe_s, inference_s, sent_at, replied_at)

    def _read_limiter(self, d: Decision) -> Decision:
        # the limiter object is rebuilt here from u (cheap, no pickled objects cross the pipe)
        from jerkadm_env.envs.tuning_env import limiter_from_u

        t = self._tuner
        d.limiter = None if t.variant == "linear" else limiter_from_u(t.codec, d.u, t.joints, t.per_joint)
        return d

    def send(self, window: int, start: int, length: int, change: int) -> None:
        """Tell the tuner's process that window ``window`` is complete.

        The window is ticks ``start`` .. ``start + length`` of the log; ``change``: the tick of this window at
        which the previous decision came into force, or -1 when it did not.
        """
        self._conn.send(("window", int(window), int(start), int(length), int(change), time.perf_counter()))

    def stall(self, seconds: float = FOREVER) -> None:
        """Make the tuner stop answering for ``seconds`` (a fault to rehearse; inf: until the end)."""
        self._conn.send(("stall", float(seconds)))

    def take(self, window: int) -> Decision | None:
        """The decision for ``window`` if it has arrived (waiting at most ``wait_s``), else None.

        Decisions for earlier windows that arrive now are late and dropped.

        Raises:
            TunerDied: the process ended or its policy raised.
        """
        wait = self.wait_s
        while self._conn.poll(wait):
            d = self._read()
            if d.window == window:
                return self._read_limiter(d)
            if d.window < window:
                self.late += 1
                continue
            wait = 0.0
        if not self._proc.is_alive():
            raise TunerDied(f"the tuner's process ended (exit code {self._proc.exitcode})")
        return None

    def first_decision(self) -> Decision:
        """The decision made before the run (no window yet; its window is -1).

        It is in force from tick ``decision_delay`` of window 0.
        """
        return self._read_limiter(self.first)

    def close(self) -> None:
        """End the tuner's process (killed when it does not end within CLOSE_TIMEOUT)."""
        with contextlib.suppress(OSError, ValueError):
            self._conn.send(("close",))
        self._proc.join(CLOSE_TIMEOUT)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(CLOSE_TIMEOUT)
        self._conn.close()
