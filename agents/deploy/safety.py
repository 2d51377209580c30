"""The deployment's own safety.

The envelope checked before every speedJ (:class:`SafetyEnvelope`) and the pre-flight at rest
(:func:`preflight`). Units: rad, rad/s, Nm, kg, m, s.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jerkadm_env.control.status import Status
from jerkadm_env.robots.rtde.plant import RTDEPlant
from jerkadm_env.robots.sensing import ForceEstimator

from .config import JOINT_LIMIT, MS, PAYLOAD_COG_TOLERANCE, PAYLOAD_MASS_TOLERANCE, REST_SPEED, DeployConfig

__all__ = ["SafetyEnvelope", "joint_window", "preflight"]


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
    """Pre-flight at rest: what the robot says, then readings over ``cfg.preflight_ticks`` cycles; the verdict.

    Nothing is sent to the robot.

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
        qs.append(q)
        qds.append(qd)
        taus.append(envelope.torque_estimate(q, c))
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
