"""``jerkadm identify``: measure on a robot what the simulation assumes, and write it as a plant config.

    jerkadm identify (--host IP | --sim) [--joint 0] [--out plant.json]

Three small, slow experiments through :class:`jerkadm_env.robots.rtde.plant.RTDEPlant`
(the deploy path's backend, with the same safety envelope):

1. **current noise at rest**: the robot holds still (speedJ 0) for
   ``REST_SECONDS``; the standard deviation of each joint's current about its
   linear trend, A;
2. **deadtime** (the paper's Fig. 6(c)): a speedJ step of ``STEP_SPEED``
   rad/s on one joint, with A* = ``STEP_ACCELERATION``; the deadtime is the
   time from the step to the first change of the target velocity v_r
   (getTargetQd), s, on the 2 ms grid of the RTDE cycle; the step is then
   undone (the joint comes back) and repeated ``STEP_REPEATS`` times (median);
3. **gravity model**: at a few poses ``POSE_OFFSET`` rad from the start
   (shoulder and elbow, one at a time), the held torque k_c c against the
   model f_g(q) of (34): a least-squares scale and the residual, Nm;
4. **servo bandwidth and friction** (:mod:`agents.deploy.identify_dynamics`): small
   velocity steps from rest (the servo law fitted to the current), and
   constant-speed moves both ways (the held torque against speed: Coulomb and
   viscous friction), on the same joint, each move undone.

The plant config (JSON, version ``PLANT_CONFIG_VERSION``; version 1 files,
without servo and friction, are still read) holds ``env_kwargs`` that the env,
``jerkadm reproduce --plant-config`` and ``jerkadm deploy --sim
--plant-config`` accept: ``deadtime`` and ``overrides: {current_noise_std,
gravity_scale, servo_bandwidth, coulomb_scale, viscous_scale}``;
``uncertainty``, one standard error of each; and ``measured``, the numbers
behind them. ``jerkadm train --plant-config`` centres the env's draws on the
values, +- ``RANGE_SIGMAS`` standard errors (:func:`plant_randomization`).

Units: rad, rad/s, rad/s^2, A, Nm, Nm s/rad, s, Hz.
"""

from __future__ import annotations

import gc
import math
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from jerkadm_env.control.status import Status
from jerkadm_env.robots.gravity import GravityModel
from jerkadm_env.robots.rtde.plant import RTDEPlant
from jerkadm_env.robots.sensing import ForceEstimator
from jerkadm_env.robots.sim.plant import UR3E_TORQUE_CONSTANTS
from jerkadm_env.robots.ur3e import N_JOINTS
from jerkadm_env.tasks.task import DEADTIME_STEP

from ..training.plant_config import (  # noqa: F401  (re-exported: identify's plant config)
    PHYSICAL_BOUNDS,
    PLANT_CONFIG_VERSION,
    RANGE_SIGMAS,
    READ_PLANT_CONFIG_VERSIONS,
    load_plant_config,
    plant_randomization,
    read_plant_config,
    write_plant_config,
)
from .config import DEFAULT_TORQUE_LIMITS, REST_SPEED
from .safety import SafetyEnvelope, joint_window

if TYPE_CHECKING:
    from jerkadm_env.control.params import Variant

__all__ = [
    "identify",
    "write_plant_config",
    "read_plant_config",
    "load_plant_config",
    "plant_randomization",
]


#: Seconds of rest for the current noise.
REST_SECONDS = 1.0
#: The speedJ step of the deadtime test, rad/s, and its A*, rad/s^2 (Fig. 6(c)).
STEP_SPEED = 0.05
STEP_ACCELERATION = 10.0
#: Seconds of zero command before each step, and of the step (the joint moves STEP_SPEED x this, rad).
STEP_LEAD = 0.05
STEP_HOLD = 0.1
#: Deadtime steps, and the largest deadtime looked for, s.
STEP_REPEATS = 3
MAX_DEADTIME = 0.05
#: v_r beyond this counts as moved, rad/s.
MOVED_SPEED = 1e-6
#: Gravity poses: offsets of these joints (shoulder, elbow) from the start pose, rad.
POSE_JOINTS = (1, 2)
POSE_OFFSET = 0.1
#: Speed and A* of moves between poses, rad/s and rad/s^2; position gain of that move, 1/s.
MOVE_SPEED = 0.1
MOVE_ACCELERATION = 0.5
MOVE_GAIN = 2.0
#: A move ends within this of its target, rad, and takes at most this long, s.
MOVE_TOLERANCE = 1e-3
MOVE_TIMEOUT = 5.0
#: Seconds held at each pose; the second half is averaged.
POSE_HOLD = 0.6
#: Joints whose model torque over the poses is below this carry no scale, Nm (RMS).
MIN_GRAVITY_TORQUE = 1.0
#: Speed limit of the envelope during identification, rad/s, and the window's margin past the poses, rad.
IDENTIFY_SPEED_LIMIT = 0.3
WINDOW_MARGIN = 0.1


class IdentifyError(RuntimeError):
    """The robot stopped or refused during identification (the message says why)."""


class _Session:
    """The robot with its envelope; every cycle sends one speedJ and reads the state."""

    def __init__(self, plant: RTDEPlant, start: np.ndarray, window: float, gravity: GravityModel) -> None:
        self.plant = plant
        self.T = plant.control_period
        est = ForceEstimator(UR3E_TORQUE_CONSTANTS, 0.0, gravity)
        lo, hi = joint_window(start, window)
        self.envelope = SafetyEnvelope(tuple(range(N_JOINTS)), lo, hi, IDENTIFY_SPEED_LIMIT, DEFAULT_TORQUE_LIMITS, est)
        plant.guard = self.envelope.check
        self.gravity = est.gravity
        self.k_c = est.torque_constants

    def cycle(self, qd: np.ndarray, acceleration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Read (q rad, current A, v_r rad/s), send speedJ(qd, acceleration), wait for the next cycle."""
        p = self.plant
        q, current, v_r = p.getActualQ(), p.getActualCurrent(), p.getTargetQd()
        if not p.speedJ(qd, acceleration) or p.advance() != Status.OK or p.isProtectiveStopped():
            raise IdentifyError(f"the robot stopped: {p.protective_stop_reason or 'speedJ refused'}")
        return q, current, v_r

    def hold(self, seconds: float, acceleration: float = MOVE_ACCELERATION) -> tuple[np.ndarray, np.ndarray]:
        """Command zero speed (A* ``acceleration``) for ``seconds``; the readings (n, 6) of q (rad) and current (A)."""
        n = int(round(seconds / self.T))
        zero = np.zeros(N_JOINTS)
        rows = [self.cycle(zero, acceleration) for _ in range(n)]
        return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])

    def move_to(self, target: np.ndarray) -> None:
        """Go to ``target`` (rad) at MOVE_SPEED with a proportional speed command, then stop."""
        for _ in range(int(round(MOVE_TIMEOUT / self.T))):
            err = target - self.plant.getActualQ()
            if np.max(np.abs(err)) < MOVE_TOLERANCE:
                break
            self.cycle(np.clip(MOVE_GAIN * err, -MOVE_SPEED, MOVE_SPEED), MOVE_ACCELERATION)
        else:
            raise IdentifyError(f"the robot did not reach {np.round(target, 4).tolist()} rad in {MOVE_TIMEOUT} s")
        self.hold(STEP_LEAD)


def _noise(current: np.ndarray) -> np.ndarray:
    """Standard deviation about the linear trend of each column of ``current`` (n, 6), A."""
    t = np.arange(len(current), dtype=np.float64)
    design = np.stack([np.ones_like(t), t], axis=1)
    coef, *_ = np.linalg.lstsq(design, current, rcond=None)
    return np.std(current - design @ coef, axis=0, ddof=2)


def _deadtime(session: _Session, joint: int) -> list[float]:
    """The deadtimes (s) of STEP_REPEATS speedJ steps on ``joint``, each undone after it."""
    T, out = session.T, []
    lead, hold, look = (int(round(x / T)) for x in (STEP_LEAD, STEP_HOLD, MAX_DEADTIME))
    for _ in range(STEP_REPEATS):
        cmd = np.zeros(N_JOINTS)
        session.hold(STEP_LEAD, STEP_ACCELERATION)
        speeds: list[float] = []
        for k in range(hold + look):
            cmd[joint] = STEP_SPEED if k < hold else 0.0
            speeds.append(session.cycle(cmd, STEP_ACCELERATION)[2][joint])
        v_r = np.asarray(speeds)
        moved = np.flatnonzero(np.abs(v_r - v_r[0]) > MOVED_SPEED)
        out.append(float(moved[0] * T) if len(moved) else math.nan)
        session.hold(MAX_DEADTIME + lead * T, STEP_ACCELERATION)
        for _ in range(hold):  # undo the step: the same time at -STEP_SPEED
            cmd[joint] = -STEP_SPEED
            session.cycle(cmd, STEP_ACCELERATION)
        session.hold(MAX_DEADTIME, STEP_ACCELERATION)
    return out


def _gravity(session: _Session, start: np.ndarray) -> dict[str, Any]:
    """Held torque k_c c against f_g(q) at the start pose and POSE_OFFSET away (shoulder, elbow)."""
    poses = [start.copy()]
    for j in POSE_JOINTS:
        for sign in (1.0, -1.0):
            pose = start.copy()
            pose[j] += sign * POSE_OFFSET
            poses.append(pose)
    measured, model = [], []
    half = int(round(POSE_HOLD / session.T)) // 2
    for pose in poses:
        session.move_to(pose)
        q, current = session.hold(POSE_HOLD)
        measured.append(np.mean(session.k_c * current[half:], axis=0))
        model.append(np.mean([session.gravity(x) for x in q[half:]], axis=0))
    session.move_to(start)
    tau, f_g = np.array(measured), np.array(model)
    loaded = np.sqrt(np.mean(f_g**2, axis=0)) > MIN_GRAVITY_TORQUE
    per_joint = np.where(loaded, np.sum(tau * f_g, axis=0) / np.maximum(np.sum(f_g**2, axis=0), 1e-12), 1.0)
    scale = float(np.sum(tau[:, loaded] * f_g[:, loaded]) / np.sum(f_g[:, loaded] ** 2)) if loaded.any() else 1.0
    return {
        "poses_rad": [p.tolist() for p in poses],
        "held_torque_Nm": tau.tolist(),
        "model_torque_Nm": f_g.tolist(),
        "model_error_rms_Nm": np.sqrt(np.mean((tau - f_g) ** 2, axis=0)).tolist(),
        "scale_per_joint": per_joint.tolist(),
        "scale": scale,
        "residual_after_scale_rms_Nm": np.sqrt(np.mean((tau - scale * f_g) ** 2, axis=0)).tolist(),
    }


def _dynamics(session: _Session, joint: int, start: np.ndarray) -> dict[str, Any]:
    """The servo step and the friction moves of :mod:`agents.deploy.identify_dynamics` on ``joint``, back at ``start``."""
    from .identify_dynamics import measure_friction, measure_servo

    servo = measure_servo(session, joint)
    friction = measure_friction(session, joint)
    session.move_to(start)
    return {"servo": servo, "friction": friction}


def with_dynamics(doc: dict[str, Any], dynamics: dict[str, Any]) -> dict[str, Any]:
    """The plant config ``doc`` with the servo bandwidth and friction of ``dynamics`` (:func:`_dynamics`).

    Both go in as ExperimentConfig overrides (servo_bandwidth Hz; coulomb_scale, viscous_scale: the measured
    friction over the model's, ``UR3E_COULOMB_FRICTION`` Nm and ``UR3E_VISCOUS_FRICTION`` Nm s/rad, of that
    joint), and ``uncertainty``: one standard error of each identified value, in its units.
    """
    from jerkadm_env.robots.sim import plant as robot

    servo, friction = dynamics["servo"], dynamics["friction"]
    j = friction["joint"]
    coulomb, viscous = float(robot.UR3E_COULOMB_FRICTION[j]), float(robot.UR3E_VISCOUS_FRICTION[j])
    measured = doc["measured"]
    gravity = measured["gravity"]
    overrides = doc["env_kwargs"]["overrides"]
    overrides.update(
        servo_bandwidth=servo["bandwidth_hz"],
        coulomb_scale=friction["coulomb_Nm"] / coulomb,
        viscous_scale=friction["viscous_Nm_s_per_rad"] / viscous,
    )
    noise = np.asarray(measured["current_noise_std_A"])
    doc["uncertainty"] = {
        "deadtime": measured["control_period_s"] / RANGE_SIGMAS,  # read on the RTDE cycle's grid: T is 2 sigma
        "current_noise_std": float(np.std(noise, ddof=1)),  # the joints' spread about the one value the env takes
        "gravity_scale": _gravity_scale_error(gravity),
        "servo_bandwidth": servo["bandwidth_std_error_hz"],
        "coulomb_scale": friction["coulomb_std_error_Nm"] / coulomb,
        "viscous_scale": friction["viscous_std_error_Nm_s_per_rad"] / viscous,
    }
    measured.update(servo=servo, friction=friction)
    doc["version"] = PLANT_CONFIG_VERSION
    return doc


def _gravity_scale_error(gravity: dict[str, Any]) -> float:
    """The standard error of the least-squares gravity scale of :func:`_gravity` (its residuals, loaded joints)."""
    tau, f_g = np.asarray(gravity["held_torque_Nm"]), np.asarray(gravity["model_torque_Nm"])
    loaded = np.sqrt(np.mean(f_g**2, axis=0)) > MIN_GRAVITY_TORQUE
    if not loaded.any():
        return 0.0
    residual = tau[:, loaded] - gravity["scale"] * f_g[:, loaded]
    return float(np.sqrt(np.sum(residual**2) / max(residual.size - 1, 1) / np.sum(f_g[:, loaded] ** 2)))


def identify(plant: RTDEPlant, joint: int = 0, gravity: GravityModel | None = None) -> dict[str, Any]:
    """Run the three measurements on ``plant`` (connected, at rest); return the plant config.

    ``gravity``: the model f_g to calibrate (default UR3e without payload; give the tool as its payload).

    Always ends with :meth:`RTDEPlant.stop`. Raises IdentifyError when the
    robot stopped or did not reach a pose.
    """
    try:
        if not plant.isConnected() or plant.isProtectiveStopped():
            raise IdentifyError("the robot is not connected or is in a protective stop")
        fault = plant.robot_fault()
        if fault is not None:
            raise IdentifyError(f"the robot cannot move: {fault[1]}")
        start = plant.getActualQ()
        session = _Session(plant, start, POSE_OFFSET + WINDOW_MARGIN, gravity or GravityModel())
        session.envelope.torque_estimate(start, plant.getActualCurrent())  # warm the gravity model up
        gc.collect()
        gc.freeze()
        moving = np.max(np.abs(plant.getActualQd()))
        if moving > REST_SPEED:
            raise IdentifyError(f"the robot moves at {moving:.4f} rad/s (at rest: below {REST_SPEED} rad/s)")
        plant.begin()  # the watchdog is armed after the warm-up
        _, rest_current = session.hold(REST_SECONDS)
        noise = _noise(rest_current)
        deadtimes = _deadtime(session, joint)
        gravity_fit = _gravity(session, start)
        dynamics = _dynamics(session, joint, start)
    except KeyboardInterrupt:
        plant.stop(Status.SAFETY_STOP, "interrupted (Ctrl-C)")
        raise
    except Exception as exc:
        plant.stop(Status.SAFETY_STOP, str(exc))
        raise
    plant.stop()
    deadtime = float(np.nanmedian(deadtimes))
    doc = {
        "version": PLANT_CONFIG_VERSION,
        "env_kwargs": {
            "deadtime": round(deadtime / DEADTIME_STEP) * DEADTIME_STEP,
            "overrides": {"current_noise_std": float(np.median(noise)), "gravity_scale": gravity_fit["scale"]},
        },
        "measured": {
            "control_period_s": plant.control_period,
            "deadtime_s": deadtimes,
            "deadtime_joint": joint,
            "current_noise_std_A": noise.tolist(),
            "gravity": gravity_fit,
        },
    }
    return with_dynamics(doc, dynamics)


def sim_plant(deadtime: float, noise: float, seed: int = 0, clock=None, **robot: float) -> RTDEPlant:
    """An RTDEPlant over the simulated UR3e (Exp I's pose, nobody touching it) with this deadtime and noise.

    ``robot``: more ExperimentConfig fields of the robot (servo_bandwidth Hz, coulomb_scale, viscous_scale ...).
    """
    from jerkadm_env.robots.rtde.double import SimRobot
    from jerkadm_env.robots.rtde.plant import VirtualClock
    from jerkadm_env.tasks.experiment import Experiment, experiment_config

    exp = Experiment(
        experiment_config(
            "exp1",
            deadtime=deadtime,
            current_noise_std=noise,
            t_push=math.inf,
            t_grasp=math.inf,
            t_release=math.inf,
            **robot,
        ),
        cast("Variant", "proposed"),  # Experiment takes a variant's name too (Variant is a StrEnum)
        seed=seed,
        compiled=False,
    )
    clock = clock or VirtualClock()
    sim = SimRobot(exp, clock=clock, current_noise_std=noise, seed=seed)
    return RTDEPlant("sim", control_factory=sim.control, receive_factory=sim.receive, clock=clock)
