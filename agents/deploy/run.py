"""``jerkadm deploy``: the jerk-limited admittance controller on a UR e-series arm, tuned by a policy.

    jerkadm deploy (--host IP | --sim) --joints 0 (--policy runs/NAME | --params table1 | --params FILE.json)
                   [--duration 30] [--log out/run.npz] [safety and controller flags]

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
(:func:`warm_up`); then a pre-flight at rest (:func:`preflight`). While it
runs, every cycle reads what the robot says (:meth:`RTDEPlant.robot_fault`),
a safety envelope (:class:`SafetyEnvelope`) is checked before every speedJ,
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
import json
import math
import os
import signal
import threading
import time
from typing import Any

import numpy as np

from jerkadm_env.control.admittance import JerkLimitedAdmittance
from jerkadm_env.control.params import CONTROL_FREQUENCY
from jerkadm_env.control.status import Status
from jerkadm_env.envs.measure import window_features
from jerkadm_env.envs.tuning_env import limiter_from_u, next_u, observation_vector, window_inputs
from jerkadm_env.loop.admittance_loop import LOG_FIELDS, SPEEDJ_ACCELERATION, AdmittanceLoop, LoopLog
from jerkadm_env.robots.gravity import GravityModel
from jerkadm_env.robots.rtde.double import ROBOT_FAULTS
from jerkadm_env.robots.rtde.plant import DEFAULT_MAX_LATENESS, DEFAULT_OVERRUN_STREAK, MonotonicClock, RTDEPlant
from jerkadm_env.robots.sensing import ForceEstimator
from jerkadm_env.robots.sim.plant import UR3E_TORQUE_CONSTANTS, UR3E_TORQUE_LIMITS
from jerkadm_env.tasks.task import EXP1_DEADZONE

from ..common.parsing import floats
from ..training.config import TORCH_THREADS

__all__ = [
    "DeployConfig",
    "Tuner",
    "SafetyEnvelope",
    "DeployResult",
    "preflight",
    "run_deploy",
    "start_tuner",
    "write_log",
    "plot_log",
    "EXIT_REFUSED",
    "EXIT_STOPPED",
    "EXIT_STOP_BASE",
    "exit_code_of",
    "warm_up",
    "StopSignals",
    "Interrupted",
    "INJECT_KINDS",
    "timing_summary",
]

#: Exit status when the pre-flight refused to move the robot.
EXIT_REFUSED = 3
#: Exit status when the safety envelope (joint window, speed, torque estimate) ended the run.
EXIT_STOPPED = 4
#: Every other stop exits with this plus its Status number (PROTECTIVE_STOP 11, ..., POLICY_ERROR 27).
EXIT_STOP_BASE = 10
#: Decisions the tuner may miss in a row before the robot stops.
DEFAULT_MAX_MISSES = 3
#: On a virtual clock the 500 Hz thread waits this long (real s) for a decision at its deadline (tests).
VIRTUAL_DECISION_WAIT = 2.0
#: Controller steps of the warm-up before the watchdog is armed.
WARM_UP_STEPS = 3
#: The robot's payload must equal --payload-mass within this, kg, and --payload-com within this, m.
PAYLOAD_MASS_TOLERANCE = 0.05
PAYLOAD_COG_TOLERANCE = 0.01
#: Relative tolerance when matching the robot's period to the policy's T.
PERIOD_TOLERANCE = 1e-9
#: Half width of the default joint window around the start pose, rad.
DEFAULT_WINDOW_HALFWIDTH = 0.5
#: A UR e-series joint turns +-2 pi (the window is cut to this), rad.
JOINT_LIMIT = 2.0 * math.pi
#: Largest measured or commanded joint speed the envelope allows, rad/s (Table 1's V is 1.5).
DEFAULT_SPEED_LIMIT = 1.0
#: The envelope's torque-estimate limit as a fraction of the UR3e's joint torque limits.
TORQUE_LIMIT_FRACTION = 0.75
#: Per-joint torque-estimate limits, Nm: |f_g(q) - k_c c| of a controlled joint above it stops the run.
DEFAULT_TORQUE_LIMITS = tuple(float(x) for x in TORQUE_LIMIT_FRACTION * UR3E_TORQUE_LIMITS)
#: Cycles of readings at rest that the pre-flight averages (50 ms).
DEFAULT_PREFLIGHT_TICKS = 25
#: Largest joint speed that counts as at rest in the pre-flight, rad/s.
REST_SPEED = 0.01
#: Default run length, s.
DEFAULT_DURATION = 30.0
#: Percentiles of the timing report.
TIMING_PERCENTILES = (50, 99)
#: Seconds -> milliseconds.
MS = 1e3


@dataclasses.dataclass(frozen=True)
class DeployConfig:
    """What a deployment does and where it must stop (units in the comments).

    ``pd`` and ``window_center`` default to the start pose (None).
    """

    joints: tuple[int, ...] = (0,)  # admittance-controlled joints
    duration: float = DEFAULT_DURATION  # s
    deadzone: float | tuple[float, ...] = EXP1_DEADZONE  # Nm, F of (34), the paper's Exp I
    pd: tuple[float, ...] | None = None  # rad, desired position of the controlled joints
    window_center: tuple[float, ...] | None = None  # rad, all six joints
    window_halfwidth: float = DEFAULT_WINDOW_HALFWIDTH  # rad
    speed_limit: float = DEFAULT_SPEED_LIMIT  # rad/s
    torque_limits: tuple[float, ...] = DEFAULT_TORQUE_LIMITS  # Nm per joint
    overrun_streak: int = DEFAULT_OVERRUN_STREAK  # ticks in a row over T
    payload_mass: float = 0.0  # kg on the flange
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, flange frame
    gravity_scale: float = 1.0  # gravity-model calibration factor (jerkadm identify)
    torque_constants: tuple[float, ...] = tuple(float(x) for x in UR3E_TORQUE_CONSTANTS)  # Nm/A
    preflight_ticks: int = DEFAULT_PREFLIGHT_TICKS
    speedj_acceleration: float = SPEEDJ_ACCELERATION  # A*, rad/s^2
    controller_backend: str = "compiled"  # "compiled" (numba) or "numpy" (the reference)
    decision_delay: int | None = None  # ticks into the next window a decision comes into force (None: the env's)
    max_misses: int = DEFAULT_MAX_MISSES  # late decisions in a row that stop the robot
    max_lateness: float = DEFAULT_MAX_LATENESS  # s, total lateness of the cycles that stops the robot

    def __post_init__(self) -> None:
        """Refuse what a deployment cannot run with, as ``jerkadm deploy`` refuses its flags.

        Raises:
            ValueError: naming the field, its flag and the value.
        """
        joints = tuple(self.joints)
        if not joints or len(set(joints)) != len(joints) or not all(_is_whole(j) and 0 <= j < 6 for j in joints):
            raise ValueError(f"--joints takes distinct joints 0..5 (joints), got {self.joints!r}")
        for name in ("duration", "window_halfwidth", "speed_limit", "max_lateness", "speedj_acceleration"):
            value = getattr(self, name)
            if not (_is_number(value) and math.isfinite(value) and value > 0):
                raise ValueError(f"{_flag(name)} must be positive ({name}), got {value!r}")
        for name in ("overrun_streak", "preflight_ticks", "max_misses"):
            value = getattr(self, name)
            if not (_is_whole(value) and value >= 1):
                raise ValueError(f"{_flag(name)} must be a whole number >= 1 ({name}), got {value!r}")
        if self.decision_delay is not None and not (_is_whole(self.decision_delay) and self.decision_delay >= 0):
            raise ValueError(f"decision_delay must be a whole number of ticks >= 0, got {self.decision_delay!r}")
        if not (_is_number(self.payload_mass) and math.isfinite(self.payload_mass) and self.payload_mass >= 0):
            raise ValueError(f"--payload-mass must be >= 0 kg (payload_mass), got {self.payload_mass!r}")
        if not (_is_number(self.gravity_scale) and math.isfinite(self.gravity_scale) and self.gravity_scale > 0):
            raise ValueError(f"--gravity-scale must be positive (gravity_scale), got {self.gravity_scale!r}")
        _check_values("deadzone", self.deadzone, (1, 6), low=0.0)
        _check_values("payload_com", self.payload_com, (3,))
        _check_values("torque_limits", self.torque_limits, (6,), low=0.0, strict=True)
        _check_values("torque_constants", self.torque_constants, (6,), low=0.0, strict=True)
        if self.pd is not None:
            _check_values("pd", self.pd, (len(joints),))
        if self.window_center is not None:
            _check_values("window_center", self.window_center, (6,))
        if self.controller_backend not in CONTROLLER_BACKENDS:
            raise ValueError(
                f"--controller must be one of {CONTROLLER_BACKENDS} (controller_backend), got {self.controller_backend!r}"
            )

    def per_joint(self, value) -> np.ndarray:
        """A scalar or (6,) value as a float array (6,)."""
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (6,)).copy()


#: The controller kernels a deployment may use (``DeployConfig.controller_backend``).
CONTROLLER_BACKENDS = ("compiled", "numpy")
#: Command-line flags whose name is not the field's.
_FLAGS = {"torque_limits": "--torque-limit", "controller_backend": "--controller", "payload_com": "--payload-com"}


def _flag(name: str) -> str:
    return _FLAGS.get(name, "--" + name.replace("_", "-"))


def _is_number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def _is_whole(x) -> bool:
    return _is_number(x) and float(x).is_integer()


def _check_values(name: str, value, sizes: tuple[int, ...], *, low: float | None = None, strict: bool = False) -> None:
    """ValueError unless ``value`` holds finite numbers, as many as one of ``sizes``, above ``low``."""
    arr = np.atleast_1d(np.asarray(value, dtype=object))
    ok = arr.ndim == 1 and arr.size in sizes and all(_is_number(v) and math.isfinite(v) for v in arr)
    if ok and low is not None:
        ok = all(v > low if strict else v >= low for v in arr)
    if not ok:
        bound = "" if low is None else f" {'>' if strict else '>='} {low:g}"
        raise ValueError(
            f"{_flag(name)} takes {' or '.join(map(str, sizes))} finite numbers{bound} ({name}), got {value!r}"
        )


class Tuner:
    """The policy in the loop, as the env runs it: observation, normalisation, action, limiter.

    Args:
        policy: anything with SB3's ``predict(obs, deterministic=True)``
            (:class:`agents.evaluation.evaluate.TrainedPolicy` normalises inside).
        env: the policy's env (unwrapped :class:`JerkAdmittanceTuningEnv`),
            for its codec, per_joint, variant, ticks_per_step, max_param_rate,
            admittance and limits; it is not stepped.
        joints: the deployment's controlled joints.
    """

    def __init__(self, policy, env, joints) -> None:
        self.policy = policy
        self.codec = env.codec
        self.per_joint = env.per_joint
        self.variant = env.variant
        self.ticks_per_step = env.ticks_per_step
        self.control_period = float(env.control_period)  # T, s: the robot must run at it
        #: the tick of each window at which a decision comes into force (the env's decision contract)
        self.decision_delay = int(env.decision_delay)
        self.max_param_rate = env.max_param_rate
        cfg = env.experiment.cfg
        self.admittance, self.limiter0 = cfg.admittance(), cfg.limiter()
        self.V, self.A = env.V, env.A
        self.joints = np.asarray(joints, dtype=np.intp)
        # a preference-conditioned tuner sees its trade-off w as the env showed it (None: no such entry)
        self.preference = env.episode_preference
        self.u = (self.codec.to_action(type(self.limiter0).table1()).astype(np.float64) + 1.0) / 2.0
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.limiters: list[dict[str, float]] = []
        self.applied_at: list[int] = []  # tick from which each decision's limiter was in force
        self.inference_s: list[float] = []  # s per decision: the policy's predict (normalisation included)
        self.observe_s: list[float] = []  # s per decision: the window's features and the observation
        self.latency_s: list[float] = []  # s per decision in force: from the window's send to the tuner's answer
        self.missed: list[int] = []  # windows whose decision was late (not applied)

    def observe(self, window: LoopLog | None, dt: float) -> np.ndarray:
        """The env's observation after ``window`` (None: the run's start, no features yet), float32."""
        t0 = time.perf_counter()
        feats = None
        if window is not None and window.ticks >= 2:
            arrays = window_inputs(window, self.joints)
            feats = window_features(*(x[None] for x in arrays), V=self.V, A=self.A, dt=dt)[0]
        obs = observation_vector(feats, self.joints, self.u, self.preference)
        self.observe_s.append(time.perf_counter() - t0)
        return obs

    def act(self, obs: np.ndarray):
        """The policy's limiter for an observation; None for the linear variant (whose limiter the env
        leaves alone too)."""
        t0 = time.perf_counter()
        action, _ = self.policy.predict(obs, deterministic=True)
        self.inference_s.append(time.perf_counter() - t0)
        self.u = next_u(self.codec, action, self.u, self.max_param_rate)
        self.observations.append(obs)
        self.actions.append(np.asarray(action, dtype=np.float32).reshape(-1))
        lim = limiter_from_u(self.codec, self.u, self.joints, self.per_joint)
        self.limiters.append({k: float(np.mean(getattr(lim, k))) for k in ("J", "Jy", "Js", "P", "H")})
        return None if self.variant == "linear" else lim

    def decide(self, window: LoopLog | None, dt: float):
        """:meth:`act` on :meth:`observe`: the limiter for the next window."""
        return self.act(self.observe(window, dt))


class SafetyEnvelope:
    """The checks before every speedJ (``RTDEPlant.guard``): a reason to stop, or None.

    Args:
        joints: the controlled joints (the torque check covers them).
        lo, hi: the joint window, rad, (6,).
        speed_limit: largest |measured| and |commanded| joint speed, rad/s.
        torque_limits: largest |f_g(q) - k_c c| per joint, Nm, (6,).
        estimator: the deployment's force estimate (its k_c, gravity model, scale).
    """

    def __init__(self, joints, lo, hi, speed_limit: float, torque_limits, estimator: ForceEstimator) -> None:
        self.joints = np.asarray(joints, dtype=np.intp)
        self.lo, self.hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        self.speed_limit = float(speed_limit)
        self.torque_limits = np.asarray(torque_limits, dtype=np.float64)
        self.estimator = estimator

    def torque_estimate(self, q: np.ndarray, current: np.ndarray) -> np.ndarray:
        """Gravity-compensated torque estimate f_g(q) - k_c c (Nm, (6,)): what the deadzone of (34) sees."""
        est = self.estimator
        return est.gravity(q) * est.gravity_scale - est.torque_constants * current

    def check(self, plant, qd_cmd: np.ndarray) -> tuple[Status, str] | None:
        """(status, reason) when the command qd_cmd (rad/s) must not be sent; None when it may."""
        q, qd, current = plant.getActualQ(), plant.getActualQd(), plant.getActualCurrent()
        for name, x in (("q", q), ("qd", qd), ("current", current), ("speedJ command", qd_cmd)):
            if not np.all(np.isfinite(x)):
                return (
                    Status.NONFINITE_READING,
                    f"non-finite {name} from the robot or controller: {np.round(x, 4).tolist()}",
                )
        out = np.flatnonzero((q < self.lo) | (q > self.hi))
        if out.size:
            j = int(out[0])
            return Status.SAFETY_STOP, (
                f"joint window: joint {j} at {q[j]:.4f} rad, outside [{self.lo[j]:.4f}, {self.hi[j]:.4f}] rad"
            )
        for name, v in (("measured", qd), ("commanded", qd_cmd)):
            fast = np.flatnonzero(np.abs(v) > self.speed_limit)
            if fast.size:
                j = int(fast[0])
                return Status.SAFETY_STOP, (
                    f"speed limit: joint {j} {name} |qd| = {abs(v[j]):.4f} rad/s > {self.speed_limit:.4f} rad/s"
                )
        tau = self.torque_estimate(q, current)
        j_c = self.joints
        over = np.flatnonzero(np.abs(tau[j_c]) > self.torque_limits[j_c])
        if over.size:
            j = int(j_c[over[0]])
            return Status.SAFETY_STOP, (
                f"torque-estimate limit: joint {j} |f_g - k_c c| = {abs(tau[j]):.2f} Nm > "
                f"{self.torque_limits[j]:.2f} Nm"
            )
        return None


def joint_window(center, halfwidth: float) -> tuple[np.ndarray, np.ndarray]:
    """The window [center - halfwidth, center + halfwidth], cut to the joint limits, rad, each (6,)."""
    c = np.asarray(center, dtype=np.float64)
    return np.maximum(c - halfwidth, -JOINT_LIMIT), np.minimum(c + halfwidth, JOINT_LIMIT)


def preflight(plant: RTDEPlant, cfg: DeployConfig, envelope: SafetyEnvelope) -> tuple[dict[str, Any], str | None]:
    """What the robot says, then readings at rest over ``cfg.preflight_ticks`` cycles (nothing is sent); the
    verdict.

    Refuses (returns a reason with the numbers; ``report["refusal_status"]`` names the robot's own stop when
    there is one) unless: connected; no emergency or protective stop; safety mode NORMAL, robot mode
    RUNNING, the control program running and the speed slider at 100 % (:meth:`RTDEPlant.robot_fault`);
    the payload set on the robot equal to ``--payload-mass`` / ``--payload-com``; freedrive off; the whole
    joint window of every controlled joint inside the robot's configured safety limits; every pre-flight
    cycle on time (an overrun here means a path was not warmed up: it refuses, and the overrun stays in the
    plant's count and lateness); every reading finite; every joint inside the window and at rest; the mean
    gravity-compensated torque estimate of every controlled joint within the deadzone F.
    """
    report: dict[str, Any] = {}
    if not plant.isConnected():
        return report, "pre-flight: the robot is not connected"
    robot = plant.robot_state()
    report["robot"] = robot
    fault = plant.robot_fault(robot)
    if fault is not None:
        report["refusal_status"] = fault[0]
        return report, f"pre-flight: {fault[1]}; clear it on the teach pendant"
    mass, cog = plant.payload()
    report["robot_payload_kg"], report["robot_payload_cog_m"] = mass, cog.tolist()
    report["robot_tcp_offset"] = plant.tcp_offset().tolist()
    com = np.asarray(cfg.payload_com, dtype=np.float64)
    if abs(mass - cfg.payload_mass) > PAYLOAD_MASS_TOLERANCE or (
        cfg.payload_mass > 0 and np.max(np.abs(cog - com)) > PAYLOAD_COG_TOLERANCE
    ):
        return report, (
            f"pre-flight: the robot's payload is {mass:.3f} kg at {np.round(cog, 4).tolist()} m, but --payload-mass "
            f"{cfg.payload_mass:.3f} kg at --payload-com {np.round(com, 4).tolist()} m: set the same on both"
        )
    freedrive = plant.freedrive_status()
    report["freedrive_status"] = freedrive
    if freedrive != 0:
        return report, f"pre-flight: the robot is in freedrive (getFreedriveStatus = {freedrive}); end it first"
    q0 = plant.getActualQ()
    for j in envelope.joints:
        for end, value in (("lower", envelope.lo[j]), ("upper", envelope.hi[j])):
            q = q0.copy()
            q[j] = value
            if not plant.within_safety_limits(q):
                return report, (
                    f"pre-flight: joint {int(j)}'s window {end} end {value:.4f} rad is outside the robot's "
                    "configured safety limits: narrow --window-halfwidth or move the start pose"
                )
    qs, qds, taus = [], [], []
    for i in range(cfg.preflight_ticks):
        q, qd, c = plant.getActualQ(), plant.getActualQd(), plant.getActualCurrent()
        qs.append(q), qds.append(qd), taus.append(envelope.torque_estimate(q, c))
        if i + 1 < cfg.preflight_ticks:
            if plant.advance() != Status.OK:
                report["refusal_status"] = plant.status
                return report, f"pre-flight: {plant.protective_stop_reason}"
            if plant.overruns:
                return report, (
                    f"pre-flight: {plant.overruns} of its cycles took longer than T = "
                    f"{plant.control_period * MS:.1f} ms at rest (the longest {max(plant.busy_times) * MS:.2f} ms)"
                )
    q, qd, tau = np.mean(qs, axis=0), np.max(np.abs(qds), axis=0), np.mean(taus, axis=0)
    F = cfg.per_joint(cfg.deadzone)
    report.update(
        {
            "q": q.tolist(),
            "max_abs_qd": qd.tolist(),
            "torque_estimate": tau.tolist(),
            "window_lo": envelope.lo.tolist(),
            "window_hi": envelope.hi.tolist(),
            "deadzone": F.tolist(),
        }
    )
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(tau))):
        return report, "pre-flight: non-finite readings from the robot"
    out = np.flatnonzero((q < envelope.lo) | (q > envelope.hi))
    if out.size:
        j = int(out[0])
        return report, (
            f"pre-flight: joint {j} at {q[j]:.4f} rad is outside its window "
            f"[{envelope.lo[j]:.4f}, {envelope.hi[j]:.4f}] rad"
        )
    moving = np.flatnonzero(qd > REST_SPEED)
    if moving.size:
        j = int(moving[0])
        return report, f"pre-flight: joint {j} moves at {qd[j]:.4f} rad/s (at rest: below {REST_SPEED} rad/s)"
    j_c = envelope.joints
    loaded = np.flatnonzero(np.abs(tau[j_c]) > F[j_c])
    if loaded.size:
        j = int(j_c[loaded[0]])
        return report, (
            f"pre-flight: joint {j} torque estimate |f_g - k_c c| = {abs(tau[j]):.2f} Nm at rest exceeds the "
            f"deadzone F = {F[j]:.2f} Nm (a payload? give --payload-mass and --payload-com)"
        )
    return report, None


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP (or SIGINT) asked the deployment to stop; args[0] names the signal."""


#: The signals that stop the robot as Ctrl-C does.
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


class StopSignals:
    """While entered, SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` once; any later one is only
    counted, so that the stop (speedStop, stopScript, disconnect) and the log always finish."""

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
    """The exit code of a run that ended with ``status``: 0 for OK, EXIT_STOPPED for the safety envelope,
    EXIT_STOP_BASE + the status's number for every other stop (each stop its own code)."""
    if status is Status.OK:
        return 0
    if status is Status.SAFETY_STOP:
        return EXIT_STOPPED
    return EXIT_STOP_BASE + int(status)


def warm_up(estimator: ForceEstimator, cfg: DeployConfig, tuner: Tuner, T: float) -> None:
    """Call every compiled path of the 500 Hz thread once (the gravity model, the force estimate, the controller
    step and its bounds) so that none of them compiles or loads its cache inside a cycle; then collect and
    ``gc.freeze()`` what is alive, so that the collector has less to walk during the run. The tuner's
    process warms up its own paths (window features, the policy's predict) before its first decision."""
    joints = np.asarray(cfg.joints, dtype=np.intp)
    q = np.zeros(6)
    estimator.estimate(np.zeros(6), q)
    estimator.gravity(q)
    ctrl = JerkLimitedAdmittance(
        tuner.admittance, tuner.limiter0, T, n_dof=len(joints), variant=tuner.variant, backend=cfg.controller_backend
    )
    ctrl.reset(q[joints])
    for _ in range(WARM_UP_STEPS):
        ctrl.step(np.zeros(len(joints)), q[joints], 0.0)
    gc.collect()
    gc.freeze()


@dataclasses.dataclass
class StartedTuner:
    """The tuner's process and the shared log it reads (:func:`start_tuner`)."""

    process: Any  # agents.deploy.tuner_process.TunerProcess
    log: dict[str, np.ndarray]


def _new_log(ticks: int, n_c: int) -> dict[str, np.ndarray]:
    from .tuner_process import shared_log

    return shared_log(
        {
            name: ((ticks, n_c if axis == "c" else 6), np.int8 if name == "bound" else np.float64)
            for name, axis in LOG_FIELDS.items()
        }
    )


def start_tuner(cfg: DeployConfig, tuner: Tuner, decision_wait: float) -> StartedTuner:
    """The run's shared log and the tuner's process over it, with its first decision made (warm-up done).

    Raises:
        agents.deploy.tuner_process.TunerDied: the process did not start or its policy raised.
    """
    from .tuner_process import TunerProcess

    T = tuner.control_period
    log = _new_log(int(round(cfg.duration / T)), len(cfg.joints))
    zeros = np.zeros(len(cfg.joints))  # the controller starts at rest (v, a of loop.reset)
    return StartedTuner(TunerProcess(tuner, log, T, zeros, zeros, wait_s=decision_wait), log)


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
    full = started.log if started is not None else _new_log(ticks, n_c)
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


def timing_summary(result: DeployResult) -> dict[str, float]:
    """Tick compute time (cycle start to speedJ sent and advance), cycle busy time (to waitPeriod), and in the
    tuner's process the policy's inference, the observation and each decision's latency (each ms: p50, p99,
    max), and the overruns (busy > T)."""
    out: dict[str, float] = {
        "ticks": float(len(result.compute_s)),
        "overruns": float(result.overruns),
        "period_ms": result.dt * MS,
    }
    for label, xs in (
        ("compute", result.compute_s),
        ("busy", result.busy_s),
        ("inference", np.asarray(result.tuner.inference_s)),
        ("observe", np.asarray(result.tuner.observe_s)),
        ("latency", np.asarray(result.tuner.latency_s[1:])),  # the first decision is made before the run
    ):
        if len(xs):
            for p in TIMING_PERCENTILES:
                out[f"{label}_p{p}_ms"] = float(np.percentile(xs, p) * MS)
            out[f"{label}_max_ms"] = float(np.max(xs) * MS)
    return out


def format_timing(summary: dict[str, float]) -> str:
    """The timing summary as one line for the screen."""

    def part(label: str) -> str:
        if f"{label}_max_ms" not in summary:
            return f"{label}: none"
        return (
            f"{label} p50 {summary[f'{label}_p50_ms']:.3f} ms, p99 {summary[f'{label}_p99_ms']:.3f} ms, "
            f"max {summary[f'{label}_max_ms']:.3f} ms"
        )

    return (
        f"{int(summary['ticks'])} ticks of {summary['period_ms']:.1f} ms: tick {part('compute')}; cycle "
        f"{part('busy')} ({int(summary['overruns'])} overruns); tuner process: policy {part('inference')}, "
        f"observation {part('observe')}, decision {part('latency')}"
    )


def write_log(path: str, result: DeployResult, cfg: DeployConfig, extra: dict[str, Any] | None = None) -> str:
    """Write the run's log (``.npz``): the robot-measurable Trace fields, per-window policy records, timing,
    status and reason; returns the path. ``contact`` and ``phase`` are simulation-only and not in it."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tuner = result.tuner
    lims = tuner.limiters[: len(tuner.applied_at)]  # the decisions that came into force
    windows = {k: np.array([d[k] for d in lims]) for k in ("J", "Jy", "Js", "P", "H")}
    meta = {
        "status": result.status.name,
        "reason": result.reason,
        "refused": result.refused,
        "exit_code": result.exit_code,
        "config": dataclasses.asdict(cfg),
        "preflight": result.preflight,
        "timing": timing_summary(result),
        "stop_errors": result.stop_errors,
        "decision_delay": result.decision_delay,
        "missed_windows": list(tuner.missed),
        "lateness_s": result.lateness_s,
        **(extra or {}),
    }
    np.savez(
        path,
        t=np.arange(result.ticks) * result.dt,
        **result.arrays,
        compute_s=result.compute_s,
        busy_s=result.busy_s,
        window_t=np.array(tuner.applied_at, dtype=np.float64) * result.dt,
        window_applied_tick=np.array(tuner.applied_at, dtype=np.int64),
        **{f"window_{k}": v for k, v in windows.items()},
        actions=np.array(tuner.actions),
        observations=np.array(tuner.observations),
        inference_s=np.array(tuner.inference_s),
        observe_s=np.array(tuner.observe_s),
        latency_s=np.array(tuner.latency_s),
        status=np.int64(result.status),
        exit_code=np.int64(result.exit_code),
        reason=np.str_(result.reason or ""),
        meta=np.str_(json.dumps(meta, default=float)),
    )
    return path


def plot_log(path: str, result: DeployResult, title: str = "jerkadm deploy") -> str:
    """A figure like the paper's Figs. 8-10: q and p_d, f_hat_c and f, a, j of the controlled joints,
    and the limiter parameters the policy chose; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, t = result.arrays, np.arange(result.ticks) * result.dt
    joints = list(result.tuner.joints)
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    axes[0].plot(t, a["q"][:, joints], label="q (measured)")
    axes[0].plot(t, a["pd"], "--", label="p_d")
    axes[0].set_ylabel("rad")
    axes[1].plot(t, a["tau_motor"][:, joints], label="f_hat_c = k_c c")
    axes[1].plot(t, a["f"], label="f (after deadzone)")
    axes[1].set_ylabel("Nm")
    axes[2].plot(t, a["a_cmd"], label="a")
    axes[2].set_ylabel("rad/s^2")
    axes[3].plot(t, a["j_cmd"], label="j")
    axes[3].set_ylabel("rad/s^3")
    tuner = result.tuner
    applied = len(tuner.applied_at)  # decisions that came into force
    wt = np.array(tuner.applied_at) * result.dt
    for k in ("J", "Jy", "Js", "H"):
        axes[4].step(wt, [d[k] for d in tuner.limiters[:applied]], where="post", label=k)
    axes[4].set_yscale("log")
    axes[4].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    end = f"{result.status.name}: {result.reason}" if result.reason else "completed"
    axes[0].set_title(f"{title} ({end})"[:120], fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# ------------------------------------------------------------------ the command line
#: The env a --params policy's codec and window come from when it names none.
DEFAULT_ENV_ID = "jerkadm/PoleContact-v0"
#: Host name the --sim robot answers to (nothing is contacted).
SIM_HOST = "sim"
#: RTDE rate of the simulated UR3e, Hz (its control period is 2 ms).
SIM_FREQUENCY = CONTROL_FREQUENCY
#: The world of a --sim run: the hand of the paper's Exp I pushes and grasps the tool.
SIM_EXPERIMENT = "exp1"
#: Log written when --log is not given.
DEFAULT_LOG = "out/deploy.npz"
#: What --inject can rehearse on --sim: the robot's own stops, and the tuner's process that stops answering.
INJECT_KINDS = (*ROBOT_FAULTS, "tuner-stall")


def parse_injections(texts: list[str], sim: bool) -> list[tuple[str, float]]:
    """``--inject KIND@SECONDS`` values as (kind, s); UsageError for a bad one or without --sim."""
    from ..common.errors import UsageError

    out = []
    for text in texts:
        kind, sep, when = text.partition("@")
        if not sep or kind not in INJECT_KINDS:
            raise UsageError(f"--inject takes KIND@SECONDS with KIND one of {', '.join(INJECT_KINDS)}, got {text!r}")
        try:
            seconds = float(when)
        except ValueError:
            raise UsageError(f"--inject {text!r}: SECONDS must be a number") from None
        if not (math.isfinite(seconds) and seconds >= 0):
            raise UsageError(f"--inject {text!r}: SECONDS must be finite and >= 0")
        out.append((kind, seconds))
    if out and not sim:
        raise UsageError("--inject rehearses faults on the simulated robot: give --sim, not --host")
    return out


def add_parser(sub) -> None:
    """Register ``jerkadm deploy`` on the subcommands ``sub``."""
    p = sub.add_parser("deploy", help="run the controller with a tuner on a UR e-series arm over RTDE (or --sim)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--host", help='the robot\'s IP address (needs the [robot] extra: pip install "jerkadm[robot]")')
    where.add_argument(
        "--sim",
        action="store_true",
        help="the same path on the MuJoCo UR3e with real-time pacing (Exp I's hand pushes): a dry run",
    )
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--policy", help="a training run directory (it holds pickles: only runs you trust)")
    who.add_argument("--params", help="constant parameters: table1, simplejerk, linear or a tune-fixed result JSON")
    p.add_argument("--joints", default="0", help="admittance-controlled joints, e.g. 0 or 0,1,2 (default 0)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION, help="s (default %(default)s)")
    p.add_argument("--log", default=DEFAULT_LOG, help="the log to write (.npz; a .png figure beside it)")
    p.add_argument("--frequency", type=float, default=CONTROL_FREQUENCY, help="RTDE rate, Hz (default %(default)s)")
    p.add_argument(
        "--deadzone", default=str(EXP1_DEADZONE), help="F of (34), Nm: one number or six (default Exp I's 28)"
    )
    p.add_argument("--pd", default=None, help="desired position of the controlled joints, rad (default the start pose)")
    p.add_argument(
        "--window-center", default=None, help="centre of the joint window, six angles in rad (default the start pose)"
    )
    p.add_argument("--window-halfwidth", type=float, default=DEFAULT_WINDOW_HALFWIDTH, help="rad (default %(default)s)")
    p.add_argument(
        "--speed-limit",
        type=float,
        default=DEFAULT_SPEED_LIMIT,
        help="largest joint speed, measured or commanded, rad/s (default %(default)s)",
    )
    p.add_argument(
        "--torque-limit",
        default=None,
        help="largest |f_g - k_c c| of a controlled joint, Nm: one number or six "
        f"(default {TORQUE_LIMIT_FRACTION:g} x the UR3e's joint torque limits)",
    )
    p.add_argument(
        "--overrun-streak",
        type=int,
        default=DEFAULT_OVERRUN_STREAK,
        help="ticks in a row over T that stop the run (default %(default)s)",
    )
    p.add_argument(
        "--payload-mass", type=float, default=0.0, help="kg on the flange, for the gravity model (default 0)"
    )
    p.add_argument("--payload-com", default="0,0,0", help="its centre of mass in the flange frame, m (x,y,z)")
    p.add_argument(
        "--gravity-scale", type=float, default=1.0, help="gravity-model calibration factor (jerkadm identify)"
    )
    p.add_argument(
        "--preflight-ticks", type=int, default=DEFAULT_PREFLIGHT_TICKS, help="cycles the pre-flight averages at rest"
    )
    p.add_argument(
        "--controller", choices=("compiled", "numpy"), default="compiled", help="controller backend (default compiled)"
    )
    p.add_argument(
        "--max-misses",
        type=int,
        default=DEFAULT_MAX_MISSES,
        help="late tuner decisions in a row that stop the robot (default %(default)s)",
    )
    p.add_argument(
        "--max-lateness",
        type=float,
        default=DEFAULT_MAX_LATENESS,
        help="total lateness of the cycles (time beyond T, summed) that stops the run, s (default %(default)s)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        help="ur_rtde's real-time priority for its threads (needs the rights: see the README; default ur_rtde's)",
    )
    p.add_argument(
        "--inject",
        action="append",
        default=[],
        metavar="KIND@SECONDS",
        help=f"--sim only, repeatable: a fault at SECONDS after the pre-flight; KIND one of {', '.join(INJECT_KINDS)}",
    )
    p.add_argument(
        "--plant-config",
        default=None,
        help="a plant config from jerkadm identify: its gravity_scale enters the "
        "force estimate; with --sim its deadtime and current noise make the simulated robot",
    )
    p.add_argument("--seed", type=int, default=0, help="--sim: seed of the current noise (default 0)")
    p.set_defaults(func=command)


def config_from_args(args) -> DeployConfig:
    """The :class:`DeployConfig` of parsed arguments (UsageError for a bad value)."""
    from ..common.errors import UsageError

    joints = tuple(float(x) for x in floats(args.joints, "--joints", tuple(range(1, 7))))
    joints = tuple(int(j) if float(j).is_integer() else j for j in joints)  # 0.5 stays, and is refused below
    if not (math.isfinite(args.frequency) and args.frequency > 0):
        raise UsageError(f"--frequency must be positive, got {args.frequency!r}")
    if args.rt_priority is not None and args.rt_priority < 0:
        raise UsageError(f"--rt-priority must be >= 0, got {args.rt_priority!r}")
    try:
        return _config_from_args(args, joints)
    except ValueError as err:  # DeployConfig refuses a field: say it as a usage error
        raise UsageError(str(err)) from None


def _config_from_args(args, joints: tuple) -> DeployConfig:
    """The DeployConfig of parsed arguments; ValueError (from DeployConfig) for a bad value."""
    deadzone = floats(args.deadzone, "--deadzone", (1, 6))
    pd = floats(args.pd, "--pd", (len(joints),)) if args.pd is not None else None
    center = floats(args.window_center, "--window-center", (6,)) if args.window_center is not None else None
    torque = (
        floats(args.torque_limit, "--torque-limit", (1, 6)) if args.torque_limit is not None else DEFAULT_TORQUE_LIMITS
    )
    return DeployConfig(
        joints=joints,
        duration=args.duration,
        deadzone=deadzone if len(deadzone) > 1 else deadzone[0],
        pd=pd,
        window_center=center,
        window_halfwidth=args.window_halfwidth,
        speed_limit=args.speed_limit,
        torque_limits=tuple(np.broadcast_to(torque, (6,)).tolist()),
        overrun_streak=args.overrun_streak,
        payload_mass=args.payload_mass,
        payload_com=floats(args.payload_com, "--payload-com", (3,)),
        gravity_scale=args.gravity_scale,
        preflight_ticks=args.preflight_ticks,
        controller_backend=args.controller,
        max_misses=args.max_misses,
        max_lateness=args.max_lateness,
    )


def make_tuner(policy_dir: str | None, params: str | None, joints) -> Tuner:
    """The tuner of ``--policy`` or ``--params``, with the env its policy was made for."""
    import gymnasium as gym
    import torch

    import jerkadm_env  # noqa: F401  (registers the env ids)

    from ..evaluation.video import load_policy

    torch.set_num_threads(TORCH_THREADS)  # a 64x64 MLP gains nothing from threads; they add jitter to the cycle
    policy = load_policy(policy_dir, params)
    env_id = getattr(policy, "env_id", None) or DEFAULT_ENV_ID
    env = gym.make(env_id, disable_env_checker=True, **dict(getattr(policy, "env_kwargs", {}) or {}))
    print(f"deploy: the policy was trained on {trained_on(env.unwrapped)}", flush=True)
    return Tuner(policy, env.unwrapped, joints)


def trained_on(env) -> str:
    """The task or tasks of a tuning env, in words (e.g. ``"Mixed-v0: hand_guide, pole_contact, circle6d"``)."""
    from jerkadm_env.envs.tuning_env import SCENARIOS

    tasks = list(SCENARIOS) if env.scenario == "mixed" else [env.scenario]
    name = env.spec.id if getattr(env, "spec", None) is not None else env.scenario
    return f"{name}: {', '.join(tasks)} ({', '.join(SCENARIOS.get(t, t) for t in tasks)})"


def sim_robot(cfg: DeployConfig, variant: str, *, clock, seed: int = 0, plant_config: dict | None = None):
    """The --sim robot: the MuJoCo UR3e in Exp I's world for ``cfg.duration``, with current noise."""
    from jerkadm_env.robots.rtde.double import SimRobot
    from jerkadm_env.tasks.experiment import Experiment, experiment_config

    plant = dict(plant_config or {})
    overrides = {**plant.get("overrides", {}), **({"deadtime": plant["deadtime"]} if "deadtime" in plant else {})}
    exp_cfg = experiment_config(SIM_EXPERIMENT, duration=cfg.duration, **overrides)
    exp = Experiment(exp_cfg, variant, seed=seed, compiled=False)
    return SimRobot(
        exp,
        clock=clock,
        current_noise_std=exp_cfg.current_noise_std,
        seed=seed,
        payload_mass=cfg.payload_mass,  # the simulated robot is set up as the command line says
        payload_cog=cfg.payload_com,
    )


def command(args, clock=None, decision_wait: float | None = None) -> int:
    """``jerkadm deploy``: returns the exit code (0, EXIT_REFUSED, or the stop's own code).

    ``clock`` replaces the real clock (tests pace --sim on a virtual one); ``decision_wait``: see run_deploy.
    SIGINT, SIGTERM and SIGHUP stop the robot; a second one during the stop is ignored.
    """
    from jerkadm_env.robots.rtde.plant import MissingRobotExtra, RobotConnectionError, probe

    from ..common.errors import UsageError

    cfg = config_from_args(args)
    injections = parse_injections(args.inject, bool(args.sim))
    if not args.sim:
        try:  # before the policy loads and the tuner warms up: a wrong address fails at once
            probe(args.host)
        except RobotConnectionError as exc:
            raise UsageError(str(exc)) from exc
    plant_config = None
    if args.plant_config:
        from ..training.plant_config import read_plant_config

        plant_config = read_plant_config(args.plant_config)
        scale = plant_config.get("overrides", {}).get("gravity_scale")
        if scale is not None and args.gravity_scale == 1.0:  # the flag, when given, wins
            cfg = dataclasses.replace(cfg, gravity_scale=float(scale))
    tuner = make_tuner(args.policy, args.params, cfg.joints)  # before connecting: the watchdog starts with pacing
    if abs(1.0 / args.frequency - tuner.control_period) > PERIOD_TOLERANCE * tuner.control_period:
        raise UsageError(
            f"--frequency {args.frequency:g} Hz: the policy runs at T = {tuner.control_period * MS:g} ms "
            f"({1.0 / tuner.control_period:g} Hz), the RTDE rate of an e-series; give that or leave it out"
        )
    clock = clock or MonotonicClock()
    if decision_wait is None:
        decision_wait = 0.0 if isinstance(clock, MonotonicClock) else VIRTUAL_DECISION_WAIT
    from .tuner_process import TunerDied

    try:  # forked before ur_rtde starts its threads (a fork copies none of them, and none of their locks)
        started = start_tuner(cfg, tuner, decision_wait)
    except TunerDied as exc:
        print(f"deploy: refused to move: the tuner did not start: {exc}")
        return EXIT_REFUSED
    factories = {}
    stalls: list[tuple[int, float]] = []
    if args.sim:
        robot = sim_robot(cfg, tuner.variant, clock=clock, seed=args.seed, plant_config=plant_config)
        factories = {"control_factory": robot.control, "receive_factory": robot.receive}
        lead = cfg.preflight_ticks - 1  # the robot's cycles before the run's first tick
        for kind, seconds in injections:
            tick = int(round(seconds / tuner.control_period))
            if kind == "tuner-stall":
                stalls.append((tick, math.inf))
            else:
                robot.schedule(kind, lead + tick)
    host = SIM_HOST if args.sim else args.host
    try:
        plant = RTDEPlant(
            host,
            args.frequency,
            clock=clock,
            overrun_streak=cfg.overrun_streak,
            max_lateness=cfg.max_lateness,
            rt_priority=args.rt_priority,
            **factories,
        )
    except (MissingRobotExtra, RobotConnectionError) as exc:
        started.process.close()
        raise UsageError(str(exc)) from exc
    where = "the simulated UR3e (real-time pacing)" if args.sim else f"the robot at {host}"
    print(f"deploy: {where}, joints {list(cfg.joints)}, {cfg.duration:g} s; Ctrl-C stops it")
    with StopSignals() as signals:
        result = run_deploy(plant, cfg, tuner, tuner_stalls=tuple(stalls), decision_wait=decision_wait, started=started)
        extra = {
            "host": host,
            "sim": bool(args.sim),
            "policy": args.policy,
            "params": args.params,
            "inject": [f"{k}@{t:g}" for k, t in injections],
            "signal": signals.first,
        }
        path = write_log(args.log, result, cfg, extra)
        png = plot_log(os.path.splitext(path)[0] + ".png", result)
    if result.refused:
        print(f"deploy: refused to move: {result.reason}")
    elif result.reason:
        print(
            f"deploy: stopped after {result.ticks * result.dt:.3f} s ({result.status.name}, exit "
            f"{result.exit_code}): {result.reason}"
        )
    else:
        print(f"deploy: completed {result.ticks * result.dt:.3f} s")
    for err in result.stop_errors:
        print(f"deploy: while stopping: {err}")
    print(f"deploy: timing: {format_timing(timing_summary(result))}")
    print(f"deploy: wrote {path} and {png}")
    return result.exit_code
