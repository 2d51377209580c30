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
The policy runs inline, in the slack of a window's last cycle: after that
tick's speedJ has gone out and before ``waitPeriod`` (:meth:`RTDEPlant.between`),
so that the new limiter is in force from the next window's first tick, as
in the env, and its inference never delays a speedJ (see the README's
timing figures).

Before it moves, a pre-flight at rest (:func:`preflight`); while it runs, a
safety envelope (:class:`SafetyEnvelope`, checked before every speedJ),
ur_rtde's watchdog, a deadline-overrun streak, and any exception (the
policy's, the connection's, Ctrl-C) end the run with speedStop, stopScript
and disconnect. Exit codes: 0 a full run, 2 a usage error,
:data:`EXIT_REFUSED` the pre-flight refused, :data:`EXIT_STOPPED` a fault
stopped the run. The log (``.npz``) and a figure (``.png``, like the paper's
Figs. 8-10) are written in every case.

Units: rad, rad/s, rad/s^2, rad/s^3, Nm, A, s.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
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
from jerkadm_env.robots.rtde.plant import DEFAULT_OVERRUN_STREAK, RTDEPlant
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
    "write_log",
    "plot_log",
    "EXIT_REFUSED",
    "EXIT_STOPPED",
    "timing_summary",
]

#: Exit status when the pre-flight refused to move the robot.
EXIT_REFUSED = 3
#: Exit status when a fault (safety envelope, overrun, exception, Ctrl-C) ended the run.
EXIT_STOPPED = 4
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
    tuner_timing: str = "slack"  # "slack": as the env, in the window's last cycle; "lagged": one window later

    def per_joint(self, value) -> np.ndarray:
        """A scalar or (6,) value as a float array (6,)."""
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (6,)).copy()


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
        #: the tick of each window at which a decision takes effect (the env's decision contract)
        self.decision_delay = env.decision_delay
        self.max_param_rate = env.max_param_rate
        cfg = env.experiment.cfg
        self.admittance, self.limiter0 = cfg.admittance(), cfg.limiter()
        self.V, self.A = env._V, env._A
        self.joints = np.asarray(joints, dtype=np.intp)
        # a preference-conditioned tuner sees its trade-off w as the env showed it (None: no such entry)
        self.preference = getattr(env, "_w", None)
        self.u = (self.codec.to_action(type(self.limiter0).table1()).astype(np.float64) + 1.0) / 2.0
        self.observations: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.limiters: list[dict[str, float]] = []
        self.applied_at: list[int] = []  # tick from which each decision's limiter was in force
        self.inference_s: list[float] = []  # s per decision: the policy's predict (normalisation included)
        self.observe_s: list[float] = []  # s per decision: the window's features and the observation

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
    """Readings at rest over ``cfg.preflight_ticks`` cycles (nothing is sent), and the verdict.

    Refuses (returns a reason with the numbers) unless: connected, not
    protectively stopped, every reading finite, every joint inside the
    window (and the joint limits) and at rest, and the mean
    gravity-compensated torque estimate of every controlled joint within
    the deadzone F.
    """
    report: dict[str, Any] = {}
    if not plant.isConnected():
        return report, "pre-flight: the robot is not connected"
    if plant.isProtectiveStopped():
        return report, "pre-flight: the robot is in a protective stop; clear it on the teach pendant"
    qs, qds, taus = [], [], []
    for i in range(cfg.preflight_ticks):
        q, qd, c = plant.getActualQ(), plant.getActualQd(), plant.getActualCurrent()
        qs.append(q), qds.append(qd), taus.append(envelope.torque_estimate(q, c))
        if i + 1 < cfg.preflight_ticks:
            plant.advance()
    q, qd, tau = np.mean(qs, axis=0), np.max(np.abs(qds), axis=0), np.mean(taus, axis=0)
    F = cfg.per_joint(cfg.deadzone)
    report = {
        "q": q.tolist(),
        "max_abs_qd": qd.tolist(),
        "torque_estimate": tau.tolist(),
        "window_lo": envelope.lo.tolist(),
        "window_hi": envelope.hi.tolist(),
        "deadzone": F.tolist(),
    }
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


class _PolicyFailure(Exception):
    """The tuner raised in a cycle's slack (the exception is args[0])."""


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

    @property
    def exit_code(self) -> int:
        """0 for a full run, EXIT_REFUSED, or EXIT_STOPPED."""
        if self.refused:
            return EXIT_REFUSED
        return EXIT_STOPPED if self.status.is_stop else 0


def run_deploy(plant: RTDEPlant, cfg: DeployConfig, tuner: Tuner) -> DeployResult:
    """Pre-flight, then the loop for ``cfg.duration`` with the tuner every ``tuner.ticks_per_step`` ticks; stop.

    Always ends with :meth:`RTDEPlant.stop` (speedStop, stopScript,
    disconnect); the result says why it ended.
    """
    T = plant.control_period
    joints = np.asarray(cfg.joints, dtype=np.intp)
    estimator = ForceEstimator(
        cfg.per_joint(cfg.torque_constants),
        cfg.per_joint(cfg.deadzone),
        GravityModel(cfg.payload_mass, cfg.payload_com),
        gravity_scale=cfg.gravity_scale,
    )
    ticks = int(round(cfg.duration / T))
    full = {name: np.zeros((0, len(joints) if axis == "c" else 6)) for name, axis in LOG_FIELDS.items()}
    status, reason, done, report = Status.OK, None, 0, {}

    def result(refused: bool = False) -> DeployResult:
        plant.stop(status, reason)
        return DeployResult(
            status,
            reason,
            refused,
            done,
            T,
            {name: full[name][:done] for name in full},
            np.asarray(plant.compute_times),
            np.asarray(plant.busy_times),
            plant.overruns,
            report,
            tuner,
            list(plant.stop_errors),
        )

    try:  # the first decision needs no reading (there is no window yet): made before anything moves
        first = tuner.decide(None, T)
    except Exception as exc:  # noqa: BLE001
        status, reason = Status.SAFETY_STOP, f"policy error: {type(exc).__name__}: {exc}"
        return result()
    try:
        plant.begin()
        start = plant.getActualQ()
        lo, hi = joint_window(start if cfg.window_center is None else cfg.window_center, cfg.window_halfwidth)
        envelope = SafetyEnvelope(joints, lo, hi, cfg.speed_limit, cfg.per_joint(cfg.torque_limits), estimator)
        report, refusal = preflight(plant, cfg, envelope)
    except KeyboardInterrupt:
        status, reason = Status.SAFETY_STOP, "interrupted (Ctrl-C) during the pre-flight"
        return result(refused=True)
    except Exception as exc:  # noqa: BLE001 - the link to the robot failed
        status, reason = Status.SAFETY_STOP, f"pre-flight: robot connection error: {type(exc).__name__}: {exc}"
        return result(refused=True)
    if refusal is not None:
        status, reason = Status.SAFETY_STOP, refusal
        return result(refused=True)
    plant.reset_timing()
    plant.guard = envelope.check
    ctrl = JerkLimitedAdmittance(
        tuner.admittance, tuner.limiter0, T, n_dof=len(joints), variant=tuner.variant, backend=cfg.controller_backend
    )
    loop = AdmittanceLoop(plant, ctrl, estimator, joints, speedj_acceleration=cfg.speedj_acceleration)
    pd = np.asarray(report["q"])[joints] if cfg.pd is None else np.asarray(cfg.pd, dtype=np.float64)
    loop.reset(pd0=pd)
    full = loop.new_log(ticks)
    pending: dict[str, Any] = {"limiter": first}
    lagged = cfg.tuner_timing == "lagged"

    def classify(log: dict, since: dict, n: int):
        def piece() -> None:  # the window's bound codes since the decision, with the limiter in force
            loop.classify_bounds(log, since["v0"], since["a0"], n, since["row"])

        return piece

    def observe(log: dict, n: int):
        def piece() -> None:  # the window's features and the observation
            pending["obs"] = tuner.observe(LoopLog(log, n), T)

        return piece

    def act() -> None:  # the policy's inference and the limiter
        pending["limiter"] = tuner.act(pending.pop("obs"))

    def slack(*pieces):
        def piece() -> None:
            for p in pieces:
                p()

        return piece

    previous = None  # (log, n) of the last whole window
    try:
        while done < ticks:
            decided = "limiter" in pending
            lim = pending.pop("limiter", None)
            n = min(tuner.ticks_per_step, ticks - done)
            last = done + n >= ticks
            log = {name: full[name][done : done + n] for name in full}  # views: the ticks write the full log
            since = {"v0": ctrl.velocity, "a0": ctrl.acceleration, "row": 0}  # the limiter in force from this row
            if lagged and previous is not None and not last:
                plant.between(observe(*previous), act)  # cycles 0 and 1 of this window; in force from the next
            ran = 0
            while ran < n:
                if decided and ran == tuner.decision_delay:  # the decision takes effect at its tick, as in the env
                    loop.classify_bounds(log, since["v0"], since["a0"], ran, 0)
                    since = {"v0": ctrl.velocity, "a0": ctrl.acceleration, "row": ran}
                    tuner.applied_at.append(done + ran)
                    if lim is not None:
                        ctrl.set_limiter(lim)
                    decided = False
                if ran == n - 1 and not last:  # this window's last cycle, after its speedJ
                    plant.between(
                        slack(classify(log, since, n))
                        if lagged
                        else slack(classify(log, since, n), observe(log, n), act)
                    )  # in force from the next
                ok = loop.tick(pd, 0.0, log, ran)
                if not ok:
                    break
                ran += 1
                if loop.status.is_stop or plant.stopped or plant.between_error is not None:
                    break
            done += ran
            previous = (log, n)
            if plant.between_error is not None:
                raise _PolicyFailure(plant.between_error)
            if ran < n or last or loop.status.is_stop or plant.stopped:
                loop.classify_bounds(log, since["v0"], since["a0"], ran, since["row"])
                break
    except KeyboardInterrupt:
        status, reason = Status.SAFETY_STOP, "interrupted (Ctrl-C)"
    except _PolicyFailure as exc:
        cause = exc.args[0]
        status, reason = Status.SAFETY_STOP, f"policy error: {type(cause).__name__}: {cause}"
    except Exception as exc:  # noqa: BLE001 - a fault ends the run safely, with its reason
        status, reason = Status.SAFETY_STOP, f"robot connection error: {type(exc).__name__}: {exc}"
    if reason is None:
        if plant.stopped:
            status, reason = plant.status, plant.protective_stop_reason
        elif loop.status.is_stop:
            status, reason = loop.status, loop.stop_reason
    return result()


def timing_summary(result: DeployResult) -> dict[str, float]:
    """Tick compute time (cycle start to speedJ sent and advance), cycle busy time (with the tuner's work in
    the slack), the policy's inference time (each ms: p50, p99, max), and the overruns (busy > T)."""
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
        f"{part('busy')} ({int(summary['overruns'])} overruns); policy {part('inference')}, "
        f"observation {part('observe')}"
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
        status=np.int64(result.status),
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
        "--tuner-timing",
        choices=("slack", "lagged"),
        default="slack",
        help="slack (default): the policy runs in the slack of each window's last cycle, after its speedJ, "
        "and its limiter is in force from the next window, as in the env; lagged: observation and "
        "inference in the first two cycles of the next window, in force one window later (a slow PC)",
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

    joints = tuple(int(x) for x in floats(args.joints, "--joints", tuple(range(1, 7))))
    if len(set(joints)) != len(joints) or not all(0 <= j < 6 for j in joints):
        raise UsageError(f"--joints takes distinct joints 0..5, got {args.joints!r}")
    for flag, value in (
        ("--duration", args.duration),
        ("--window-halfwidth", args.window_halfwidth),
        ("--speed-limit", args.speed_limit),
        ("--frequency", args.frequency),
    ):
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag} must be positive, got {value!r}")
    if args.overrun_streak < 1 or args.preflight_ticks < 1:
        raise UsageError("--overrun-streak and --preflight-ticks must be >= 1")
    if not (math.isfinite(args.payload_mass) and args.payload_mass >= 0):
        raise UsageError(f"--payload-mass must be >= 0 kg, got {args.payload_mass!r}")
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
        tuner_timing=args.tuner_timing,
    )


def make_tuner(policy_dir: str | None, params: str | None, joints) -> Tuner:
    """The tuner of ``--policy`` or ``--params``, with the env its policy was made for."""
    import gymnasium as gym
    import torch

    import jerkadm_env  # noqa: F401  (registers the env ids)

    from ..evaluation.video import _load_policy

    torch.set_num_threads(TORCH_THREADS)  # a 64x64 MLP gains nothing from threads; they add jitter to the cycle
    policy = _load_policy(policy_dir, params)
    env_id = getattr(policy, "env_id", None) or DEFAULT_ENV_ID
    env = gym.make(env_id, disable_env_checker=True, **dict(getattr(policy, "env_kwargs", {}) or {}))
    return Tuner(policy, env.unwrapped, joints)


def sim_robot(cfg: DeployConfig, variant: str, *, clock, seed: int = 0, plant_config: dict | None = None):
    """The --sim robot: the MuJoCo UR3e in Exp I's world for ``cfg.duration``, with current noise."""
    from jerkadm_env.robots.rtde.double import SimRobot
    from jerkadm_env.tasks.experiment import Experiment, experiment_config

    plant = dict(plant_config or {})
    overrides = {**plant.get("overrides", {}), **({"deadtime": plant["deadtime"]} if "deadtime" in plant else {})}
    exp_cfg = experiment_config(SIM_EXPERIMENT, duration=cfg.duration, **overrides)
    exp = Experiment(exp_cfg, variant, seed=seed, compiled=False)
    return SimRobot(exp, clock=clock, current_noise_std=exp_cfg.current_noise_std, seed=seed)


def command(args, clock=None) -> int:
    """``jerkadm deploy``: returns the exit code (0, EXIT_REFUSED or EXIT_STOPPED).

    ``clock`` replaces the real clock (tests pace --sim on a virtual one).
    """
    from jerkadm_env.robots.rtde.plant import MissingRobotExtra, MonotonicClock, RobotConnectionError

    from ..common.errors import UsageError

    cfg = config_from_args(args)
    plant_config = None
    if args.plant_config:
        from ..training.plant_config import read_plant_config

        plant_config = read_plant_config(args.plant_config)
        scale = plant_config.get("overrides", {}).get("gravity_scale")
        if scale is not None and args.gravity_scale == 1.0:  # the flag, when given, wins
            cfg = dataclasses.replace(cfg, gravity_scale=float(scale))
    if args.sim and args.frequency != SIM_FREQUENCY:
        raise UsageError(f"--sim runs the simulated UR3e at {SIM_FREQUENCY:g} Hz, not --frequency {args.frequency:g}")
    tuner = make_tuner(args.policy, args.params, cfg.joints)  # before connecting: the watchdog starts with pacing
    clock = clock or MonotonicClock()
    factories = {}
    if args.sim:
        robot = sim_robot(cfg, tuner.variant, clock=clock, seed=args.seed, plant_config=plant_config)
        factories = {"control_factory": robot.control, "receive_factory": robot.receive}
    host = SIM_HOST if args.sim else args.host
    try:
        plant = RTDEPlant(host, args.frequency, clock=clock, overrun_streak=cfg.overrun_streak, **factories)
    except (MissingRobotExtra, RobotConnectionError) as exc:
        raise UsageError(str(exc)) from exc
    where = "the simulated UR3e (real-time pacing)" if args.sim else f"the robot at {host}"
    print(f"deploy: {where}, joints {list(cfg.joints)}, {cfg.duration:g} s; Ctrl-C stops it")
    result = run_deploy(plant, cfg, tuner)
    path = write_log(
        args.log, result, cfg, {"host": host, "sim": bool(args.sim), "policy": args.policy, "params": args.params}
    )
    png = plot_log(os.path.splitext(path)[0] + ".png", result)
    if result.refused:
        print(f"deploy: refused to move: {result.reason}")
    elif result.reason:
        print(f"deploy: stopped after {result.ticks * result.dt:.3f} s ({result.status.name}): {result.reason}")
    else:
        print(f"deploy: completed {result.ticks * result.dt:.3f} s")
    for err in result.stop_errors:
        print(f"deploy: while stopping: {err}")
    print(f"deploy: timing: {format_timing(timing_summary(result))}")
    print(f"deploy: wrote {path} and {png}")
    return result.exit_code
