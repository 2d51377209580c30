"""The deployment's run loop (:func:`run_deploy`).

The jerk-limited admittance controller on a UR e-series arm, tuned by a policy. The command line
over it is :mod:`agents.cli.deploy` (``jerkadm deploy``).

The same loop as the simulation: :class:`jerkadm_env.loop.admittance_loop.AdmittanceLoop`
ticks over :class:`jerkadm_env.robots.rtde.plant.RTDEPlant` at the RTDE rate (500 Hz);
every env step (``ticks_per_step`` ticks, 0.1 s) the window's observation is
computed by the env's own functions (:func:`~jerkadm_env.envs.tuning_env.window_inputs`,
:func:`~jerkadm_env.envs.measure.window_features`,
:func:`~jerkadm_env.envs.tuning_env.observation_vector`), normalised by the
run's VecNormalize (inside :class:`agents.evaluation.evaluate.TrainedPolicy`), and the
policy's action becomes the limiter through the env's codec
(:func:`~jerkadm_env.envs.tuning_env.next_u`, :func:`~jerkadm_env.envs.tuning_env.limiter_from_u`).
The tuner runs in its own process (:mod:`agents.deploy.tuner_process`): the
500 Hz thread does only the tick, hands each finished window to the tuner
through shared memory, and applies the decision at exactly tick
``decision_delay`` of the next window if it has arrived (else the parameters
hold and a miss is counted; ``max_misses`` in a row stop the robot).

Before it arms the watchdog, every compiled path is warmed up
(:func:`agents.deploy.tuner.warm_up`); then a pre-flight at rest (:func:`agents.deploy.safety.preflight`). While it
runs, every cycle reads what the robot says (:meth:`RTDEPlant.robot_fault`),
a safety envelope (:class:`agents.deploy.safety.SafetyEnvelope`) is checked before every speedJ,
ur_rtde's watchdog is kicked, the cycles' lateness is bounded, and any
exception (the tuner's, the connection's, Ctrl-C, SIGTERM, SIGHUP) ends the
run with speedStop, stopScript and disconnect. Each stop has its own
:class:`~jerkadm_env.control.status.Status` and exit code (:func:`exit_code_of`):
0 a full run, 2 a usage error, :data:`EXIT_REFUSED` the pre-flight refused,
:data:`EXIT_STOPPED` the safety envelope, EXIT_STOP_BASE + the status
number for every other stop. The log (``.npz``: every tick up to the last
speedJ sent) and a figure (``.png``, like the paper's Figs. 8-10) are
written in every case.

Units: rad, rad/s, rad/s^2, rad/s^3, Nm, A, s.
"""

from __future__ import annotations

import dataclasses
import gc
import signal
import threading
from typing import Any

import numpy as np

from jerkadm_env.control.admittance import JerkLimitedAdmittance
from jerkadm_env.control.status import Status
from jerkadm_env.loop.admittance_loop import AdmittanceLoop
from jerkadm_env.robots.gravity import GravityModel
from jerkadm_env.robots.rtde.plant import MonotonicClock, RTDEPlant
from jerkadm_env.robots.sensing import ForceEstimator

from .config import MS, PERIOD_TOLERANCE, VIRTUAL_DECISION_WAIT, DeployConfig
from .safety import SafetyEnvelope, joint_window, preflight
from .tuner import StartedTuner, Tuner, new_log, start_tuner, warm_up

# DeployConfig, SafetyEnvelope and Tuner are re-exported: the run's inputs, importable beside it.
__all__ = [
    "DeployConfig",
    "SafetyEnvelope",
    "Tuner",
    "EXIT_REFUSED",
    "EXIT_STOPPED",
    "EXIT_STOP_BASE",
    "Interrupted",
    "STOP_SIGNALS",
    "StopSignals",
    "DeployResult",
    "exit_code_of",
    "run_deploy",
]


#: Exit status when the pre-flight refused to move the robot.
EXIT_REFUSED = 3

#: Exit status when the safety envelope (joint window, speed, torque estimate) ended the run.
EXIT_STOPPED = 4

#: Every other stop exits with this plus its Status number (PROTECTIVE_STOP 11, ..., POLICY_ERROR 27).
EXIT_STOP_BASE = 10


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP (or SIGINT) asked the deployment to stop; args[0] names the signal."""


#: The signals that stop the robot as Ctrl-C does.
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


class StopSignals:
    """While entered, SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` once.

    Any later one is only counted, so that the stop (speedStop, stopScript, disconnect) and the log
    always finish.
    """

    def __init__(self) -> None:
        self.first: str | None = None
        self.later = 0
        self._old: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.first is None:
            self.first = name
            raise Interrupted(name)
        self.later += 1

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for name in STOP_SIGNALS:
                num = getattr(signal, name, None)
                if num is not None:
                    self._old[num] = signal.signal(num, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for num, old in self._old.items():
            signal.signal(num, old)


@dataclasses.dataclass
class DeployResult:
    """What a deployment did: the log, the outcome, the timing."""

    status: Status
    reason: str | None
    refused: bool
    ticks: int
    dt: float
    arrays: dict[str, np.ndarray]
    compute_s: np.ndarray
    busy_s: np.ndarray
    overruns: int
    preflight: dict[str, Any]
    tuner: Tuner
    stop_errors: list[str]
    decision_delay: int = 0
    misses: int = 0
    lateness_s: float = 0.0

    @property
    def exit_code(self) -> int:
        """0 for a full run, EXIT_REFUSED, or the stop's own code (:func:`exit_code_of`)."""
        if self.refused:
            return EXIT_REFUSED
        return exit_code_of(self.status)


def exit_code_of(status: Status) -> int:
    """The exit code of a run that ended with ``status``.

    0 for OK, EXIT_STOPPED for the safety envelope, EXIT_STOP_BASE + the status's number for every
    other stop (each stop its own code).
    """
    if status is Status.OK:
        return 0
    if status is Status.SAFETY_STOP:
        return EXIT_STOPPED
    return EXIT_STOP_BASE + int(status)


def run_deploy(
    plant: RTDEPlant,
    cfg: DeployConfig,
    tuner: Tuner,
    *,
    tuner_stalls: tuple[tuple[int, float], ...] = (),
    decision_wait: float | None = None,
    started: StartedTuner | None = None,
) -> DeployResult:
    """Warm up, pre-flight, then the loop for ``cfg.duration`` with the tuner in its own process; stop.

    The decision made from window w comes into force at tick ``decision_delay`` of window w + 1 when it has
    arrived by then; otherwise the parameters hold and a miss is counted (``cfg.max_misses`` in a row stop the
    robot, TUNER_MISSED). ``tuner_stalls``: (tick, seconds) at which the tuner's process stops answering for
    that long (a fault to rehearse). ``decision_wait``: how long the 500 Hz thread waits for a decision at
    its deadline, s (default 0 on the real clock; VIRTUAL_DECISION_WAIT on another, see TunerProcess).
    ``started``: the tuner's process from :func:`start_tuner` (``jerkadm deploy`` forks it before it connects
    to the robot, whose ur_rtde threads a fork should not copy); None starts it here.

    Always ends with :meth:`RTDEPlant.stop` (speedStop, stopScript, disconnect); the result says why it ended,
    and its log holds every tick up to the last speedJ sent.
    """
    from .tuner_process import TunerDied, classify_segments

    T = plant.control_period
    if abs(T - tuner.control_period) > PERIOD_TOLERANCE * T:
        raise ValueError(
            f"the robot's period {T * MS:g} ms differs from the policy's T = {tuner.control_period * MS:g} ms"
        )
    delay = tuner.decision_delay if cfg.decision_delay is None else int(cfg.decision_delay)
    if not 0 <= delay < tuner.ticks_per_step:
        raise ValueError(f"decision_delay must be in 0..{tuner.ticks_per_step - 1} ticks, got {delay!r}")
    if decision_wait is None:
        decision_wait = 0.0 if isinstance(plant.clock, MonotonicClock) else VIRTUAL_DECISION_WAIT
    joints = np.asarray(cfg.joints, dtype=np.intp)
    estimator = ForceEstimator(
        cfg.per_joint(cfg.torque_constants),
        cfg.per_joint(cfg.deadzone),
        GravityModel(cfg.payload_mass, cfg.payload_com),
        gravity_scale=cfg.gravity_scale,
    )
    ticks = int(round(cfg.duration / T))
    n_c = len(joints)
    state: dict[str, Any] = {"status": Status.OK, "reason": None, "done": 0, "report": {}, "misses": 0}
    first_cycle = 0
    proc = started.process if started is not None else None
    full = started.log if started is not None else new_log(ticks, n_c)
    changes: list[tuple[int, Any]] = [(0, None)]  # (tick, limiter) in force from that tick; None: the config's
    v0 = a0 = np.zeros(n_c)

    def result(refused: bool = False) -> DeployResult:
        plant.stop(state["status"], state["reason"])
        gc.unfreeze()  # frozen by the warm-up for the run
        if proc is not None:
            proc.close()
        done = max(state["done"], plant.speedj_sent)  # every tick whose speedJ went out (its row is written)
        if done and changes:
            classify_segments(
                JerkLimitedAdmittance(
                    tuner.admittance, tuner.limiter0, T, n_dof=n_c, variant=tuner.variant, backend="numpy"
                ),
                full,
                changes,
                done,
                v0,
                a0,
            )
        return DeployResult(
            state["status"],
            state["reason"],
            refused,
            done,
            T,
            {name: np.array(full[name][:done]) for name in full},
            np.asarray(plant.compute_times[first_cycle:]),
            np.asarray(plant.busy_times[first_cycle:]),
            plant.overruns,
            state["report"],
            tuner,
            list(plant.stop_errors),
            delay,
            state["misses"],
            plant.lateness,
        )

    def fail(status: Status, reason: str, refused: bool = False) -> DeployResult:
        state["status"], state["reason"] = status, reason
        return result(refused)

    def record(d, tick: int) -> None:  # a decision that came into force at ``tick``
        tuner.actions.append(np.asarray(d.action, dtype=np.float32).reshape(-1))
        tuner.observations.append(d.observation)
        tuner.limiters.append(d.summary)
        tuner.observe_s.append(d.observe_s)
        tuner.inference_s.append(d.inference_s)
        tuner.latency_s.append(d.latency_s)
        tuner.applied_at.append(tick)
        tuner.u = d.u
        changes.append((tick, d.limiter))

    ctrl = JerkLimitedAdmittance(
        tuner.admittance, tuner.limiter0, T, n_dof=n_c, variant=tuner.variant, backend=cfg.controller_backend
    )
    loop = AdmittanceLoop(plant, ctrl, estimator, joints, speedj_acceleration=cfg.speedj_acceleration)
    try:
        warm_up(estimator, cfg, tuner, T)  # before the watchdog is armed and before the pre-flight's first cycle
        if proc is None:
            started = start_tuner(cfg, tuner, decision_wait)  # warms its own paths up first
            proc, full = started.process, started.log  # the child reads this log
        first = proc.first_decision()
        start = plant.getActualQ()
        lo, hi = joint_window(start if cfg.window_center is None else cfg.window_center, cfg.window_halfwidth)
        envelope = SafetyEnvelope(joints, lo, hi, cfg.speed_limit, cfg.per_joint(cfg.torque_limits), estimator)
        state["report"], refusal = preflight(plant, cfg, envelope)
    except KeyboardInterrupt as exc:
        return fail(Status.INTERRUPTED, f"interrupted ({_signal_name(exc)}) during the pre-flight", refused=True)
    except TunerDied as exc:
        return fail(Status.POLICY_ERROR, f"pre-flight: the tuner did not start: {exc}", refused=True)
    except Exception as exc:  # noqa: BLE001 - the link to the robot failed
        reason = f"pre-flight: robot connection error: {type(exc).__name__}: {exc}"
        return fail(Status.CONNECTION_LOST, reason, refused=True)
    if refusal is not None:
        return fail(state["report"].get("refusal_status", Status.SAFETY_STOP), refusal, refused=True)
    first_cycle = len(plant.compute_times)  # the pre-flight's cycles stay in the plant's overruns and lateness
    plant.guard = envelope.check
    pd = np.asarray(state["report"]["q"])[joints] if cfg.pd is None else np.asarray(cfg.pd, dtype=np.float64)
    loop.reset(pd0=pd)
    v0, a0 = ctrl.velocity.copy(), ctrl.acceleration.copy()
    stalls = sorted(tuner_stalls)
    window = 0
    try:
        while state["done"] < ticks:
            done = state["done"]
            n = min(tuner.ticks_per_step, ticks - done)
            last = done + n >= ticks
            log = {name: full[name][done : done + n] for name in full}  # views: the ticks write the shared log
            change = -1  # the tick of this window at which the last decision came into force, or -1
            stopped = False
            for ran in range(n):
                k = done + ran
                while stalls and stalls[0][0] <= k:
                    proc.stall(stalls.pop(0)[1])
                if ran == delay:  # the previous window's decision (the first: made before the run): now, or never
                    d = proc.take(window - 1) if window > 0 else first
                    if d is not None:
                        record(d, k)
                        change = ran
                        state["misses"] = 0
                        if d.limiter is not None:
                            ctrl.set_limiter(d.limiter)
                    else:
                        tuner.missed.append(window - 1)
                        state["misses"] += 1
                        if state["misses"] >= cfg.max_misses:
                            plant.stop(
                                Status.TUNER_MISSED,
                                f"the tuner missed {state['misses']} decisions in a row (each due "
                                f"{delay} ticks into its next window)",
                            )
                            stopped = True
                            break
                if not loop.tick(pd, 0.0, log, ran):
                    stopped = True
                    break
                state["done"] = k + 1
                if loop.status.is_stop or plant.stopped:
                    stopped = True
                    break
            if stopped or last:
                break
            proc.send(window, done, n, change)
            window += 1
    except KeyboardInterrupt as exc:
        state["status"], state["reason"] = Status.INTERRUPTED, f"interrupted ({_signal_name(exc)})"
    except TunerDied as exc:
        state["status"], state["reason"] = Status.POLICY_ERROR, f"the tuner failed: {exc}"
    except Exception as exc:  # noqa: BLE001 - a fault ends the run safely, with its reason
        state["status"], state["reason"] = (
            Status.CONNECTION_LOST,
            f"robot connection error: {type(exc).__name__}: {exc}",
        )
    if state["reason"] is None:
        if plant.stopped:
            state["status"], state["reason"] = plant.status, plant.protective_stop_reason
        elif loop.status.is_stop:
            state["status"], state["reason"] = loop.status, loop.stop_reason
    return result()


def _signal_name(exc: BaseException) -> str:
    return exc.args[0] if isinstance(exc, Interrupted) and exc.args else "Ctrl-C"
