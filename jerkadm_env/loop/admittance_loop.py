"""One 2 ms control tick of the admittance loop, and runs of many ticks.

A tick does, in order (docs/architecture.md, "Data flow"):

1. read the plant: q_s (getActualQ), v_s (getActualQd), c (getActualCurrent),
   v_r (getTargetQd);
2. estimate the force f = dzn(-k_c c + f_g(q_s)) (eq. (34), :mod:`jerkadm_env.robots.sensing`);
3. step the controller: q_k (eq. (24), :mod:`jerkadm_env.control.admittance`);
4. v = (q_k - q_{k-1}) / T (the controller's velocity);
5. plant.speedJ(v, A*); joints outside the controlled set get 0 and are held
   by the robot's servo;
6. advance the physics by T (on a real robot: wait for the next RTDE cycle).

The loop talks to the plant only through :class:`URInterface`, shaped like
ur_rtde's RTDEControlInterface/RTDEReceiveInterface, so that a backend
driving a real UR3e can take the simulator's place unchanged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Protocol

import numpy as np

from ..control.admittance import JerkLimitedAdmittance
from ..control.status import Status
from ..robots.sensing import ForceEstimator
from ..robots.ur3e import N_JOINTS

__all__ = ["URInterface", "AdmittanceLoop", "LoopLog", "SPEEDJ_ACCELERATION", "Status"]

#: A*, the acceleration argument of speedJ used in the paper (Sec. 4.1), rad/s^2.
SPEEDJ_ACCELERATION = 5.0
#: Relative tolerance when matching the controller's period to the plant's.
PERIOD_TOLERANCE = 1e-9
#: Reason text of a simulation that blew up.
DIVERGED_REASON = "diverged: the physics reported a bad position, velocity or acceleration"


class URInterface(Protocol):
    """The calls of a UR e-series robot the loop uses (ur_rtde names and units).

    :class:`jerkadm_env.robots.sim.plant.URPlant` (MuJoCo) implements it; a backend for
    a real arm implements the same calls over RTDE.
    """

    #: the control period T of one :meth:`advance`, s (0.002 on an e-series)
    control_period: float

    def speedJ(self, qd: np.ndarray, acceleration: float = 0.5, time: float = 0.0) -> bool:
        """Joint velocity command qd (rad/s) with acceleration limit (rad/s^2).

        False (and ignored) while the robot is stopped.
        """

    def speedStop(self, a: float = 10.0) -> None:
        """Decelerate the joints to rest at a (rad/s^2)."""

    def getActualQ(self) -> np.ndarray:
        """Measured joint angles, rad."""

    def getActualQd(self) -> np.ndarray:
        """Measured joint velocities, rad/s."""

    def getActualCurrent(self) -> np.ndarray:
        """Motor currents, A."""

    def getTargetQd(self) -> np.ndarray:
        """The controller's target velocity v_r, rad/s."""

    def isProtectiveStopped(self) -> bool:
        """Whether the robot is in a protective stop."""

    @property
    def status(self) -> Status:
        """OK, or why the robot stopped (PROTECTIVE_STOP, DIVERGED, ...)."""

    @property
    def protective_stop_reason(self) -> str | None:
        """What stopped the robot, for people (None while running)."""

    def advance(self) -> Status | None:
        """Let one control period T pass and return the period's status.

        Simulation: integrate the physics; a robot: wait for the next RTDE cycle.
        """


#: Per-tick fields of a :class:`LoopLog`, with their shapes' last axis:
#: "c" = controlled joints, "r" = all robot joints.
LOG_FIELDS = {
    "pd": "c",  # rad, desired position
    "q_cmd": "c",  # rad, controller output q_k
    "v_cmd": "c",  # rad/s, v_k (sent with speedJ)
    "a_cmd": "c",  # rad/s^2, a_k
    "j_cmd": "c",  # rad/s^3, j_k
    "j_star": "c",  # rad/s^3, j*_k
    "bound": "c",  # Bound code (int)
    "f": "c",  # Nm, admittance input
    "q": "r",  # rad, measured position
    "qd": "r",  # rad/s, measured velocity
    "target_qd": "r",  # rad/s, v_r
    "tau_motor": "r",  # Nm, k_c c (f_hat_c)
}


@dataclasses.dataclass
class LoopLog:
    """Per-tick arrays of a run; each field has shape (ticks, n_joints).

    ``ticks`` is the number of ticks actually run: fewer than asked for when
    the run stopped (``stop_reason`` is then set).
    """

    arrays: dict[str, np.ndarray]
    ticks: int
    stop_reason: str | None = None
    status: Status = Status.OK

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.arrays[name][: self.ticks]
        except KeyError:
            raise AttributeError(name) from None


class AdmittanceLoop:
    """The jerk-limited admittance loop on a UR-like plant.

    Args:
        plant: anything with the :class:`URInterface` calls.
        controller: the admittance controller, with ``n_dof == len(joints)``.
        estimator: the force estimate (34) over all robot joints.
        joints: indices of the admittance-controlled joints.
        n_joints: number of robot joints (6 for a UR).
        speedj_acceleration: A*, rad/s^2.
    """

    def __init__(
        self,
        plant: URInterface,
        controller: JerkLimitedAdmittance,
        estimator: ForceEstimator,
        joints: tuple[int, ...] | list[int] | np.ndarray,
        *,
        n_joints: int = N_JOINTS,
        speedj_acceleration: float = SPEEDJ_ACCELERATION,
    ) -> None:
        self.joints = np.asarray(joints, dtype=np.intp)
        if controller.n_dof != len(self.joints):
            raise ValueError(f"controller has {controller.n_dof} DOF but {len(self.joints)} joints are controlled")
        if not (np.isfinite(speedj_acceleration) and speedj_acceleration > 0):
            raise ValueError(f"speedj_acceleration must be positive, rad/s^2, got {speedj_acceleration!r}")
        period = float(plant.control_period)
        if abs(controller.dt - period) > PERIOD_TOLERANCE * period:
            raise ValueError(f"controller period {controller.dt} s differs from the plant's control period {period} s")
        self.plant = plant
        self.controller = controller
        self.estimator = estimator
        self.n_joints = int(n_joints)
        self.speedj_acceleration = float(speedj_acceleration)
        self._command = np.zeros(self.n_joints)  # rad/s, the full speedJ vector
        self.stop_reason: str | None = None
        self.status = Status.OK

    def reset(self, pd0: np.ndarray | float | None = None) -> None:
        """Put the controller at rest at the robot's measured position of the controlled joints."""
        q = np.asarray(self.plant.getActualQ(), dtype=np.float64)[self.joints]
        self.controller.reset(q, pd0)
        self._command[:] = 0.0
        self.stop_reason = None
        self.status = Status.OK

    def _stop(self, status: Status, reason: str) -> bool:
        self.status, self.stop_reason = status, reason
        return False

    def tick(self, pd: np.ndarray | float, fd: np.ndarray | float = 0.0, log: dict | None = None, k: int = 0) -> bool:
        """Run one control tick.

        Returns False (and sets ``status`` and ``stop_reason``) if the run must stop.

        Args:
            pd: desired position of the controlled joints, rad.
            fd: desired force, Nm.
            log: optional arrays (see ``LOG_FIELDS``) to write row ``k`` of.
        """
        plant = self.plant
        q_s = plant.getActualQ()
        current = plant.getActualCurrent()
        if not (np.all(np.isfinite(q_s)) and np.all(np.isfinite(current))):
            return self._stop(Status.NONFINITE_READING, "diverged: non-finite robot readings")
        f_all, tau_motor = self.estimator.estimate(current, q_s)
        f = f_all[self.joints]
        try:
            self.controller.step(f, pd, fd)
        except ValueError as exc:
            return self._stop(Status.CONTROLLER_ERROR, f"diverged: {exc}")
        q_k, v, a_k, j_k, j_star = self.controller.state_view()
        self._command[self.joints] = v
        if log is not None:
            log["pd"][k] = pd
            log["q_cmd"][k] = q_k
            log["v_cmd"][k] = v
            log["a_cmd"][k] = a_k
            log["j_cmd"][k] = j_k
            log["j_star"][k] = j_star
            log["f"][k] = f
            log["q"][k] = q_s
            log["qd"][k] = plant.getActualQd()
            log["target_qd"][k] = plant.getTargetQd()
            log["tau_motor"][k] = tau_motor
        sent = plant.speedJ(self._command, self.speedj_acceleration)
        if plant.isProtectiveStopped():
            return self._stop(Status.PROTECTIVE_STOP, f"protective stop: {plant.protective_stop_reason}")
        if not sent:  # the robot did not take the command: the run cannot go on as if it had
            status = plant.status
            return self._stop(
                status if status.is_stop else Status.SPEEDJ_REFUSED,
                f"speedJ refused: {plant.protective_stop_reason or 'the robot did not take the command'}",
            )
        if plant.advance() == Status.DIVERGED:
            self.status, self.stop_reason = Status.DIVERGED, DIVERGED_REASON
        return True

    def new_log(self, ticks: int) -> dict[str, np.ndarray]:
        """Preallocated log arrays for ``ticks`` ticks."""
        n_c = len(self.joints)
        out = {}
        for name, axis in LOG_FIELDS.items():
            width = n_c if axis == "c" else self.n_joints
            out[name] = np.zeros((ticks, width), dtype=np.int8 if name == "bound" else np.float64)
        return out

    def run(
        self,
        ticks: int,
        pd: Callable[[int], np.ndarray | float] | np.ndarray | float,
        fd: np.ndarray | float = 0.0,
        before_tick: Callable[[int], None] | None = None,
    ) -> LoopLog:
        """Run ``ticks`` ticks and return their log.

        Args:
            ticks: number of control ticks.
            pd: desired position, rad: a constant, an array (ticks, n_c), or a
                callable tick -> pd.
            fd: desired force, Nm.
            before_tick: called with the tick index before each tick (for
                example, to move a simulated hand).
        """
        log = self.new_log(ticks)
        if callable(pd):
            pd_at = pd
        else:
            arr = np.asarray(pd)
            pd_at = (lambda k: arr[k]) if arr.ndim == 2 else (lambda k: arr)
        _, v0, a0, _, _ = self.controller.state_view()
        done = 0
        for k in range(ticks):
            if before_tick is not None:
                before_tick(k)
            if not self.tick(pd_at(k), fd, log, k):
                break
            done += 1
            if self.status == Status.DIVERGED:  # the tick ran, the next one must not
                break
        self.classify_bounds(log, v0, a0, done)
        return LoopLog(log, done, self.stop_reason, self.status)

    def classify_bounds(
        self, log: dict[str, np.ndarray], v0: np.ndarray, a0: np.ndarray, ticks: int, start: int = 0
    ) -> None:
        """Fill ``log["bound"]`` for rows ``start``..``ticks - 1`` with the limiter in force now.

        Vectorised over the rows (cheaper than classifying at every tick). v0, a0: the
        controller's v (rad/s) and a (rad/s^2) before row ``start``.
        """
        if ticks <= start:
            return
        rows = slice(start, ticks)
        v_prev = np.concatenate([v0[None], log["v_cmd"][start : ticks - 1]])
        a_prev = np.concatenate([a0[None], log["a_cmd"][start : ticks - 1]])
        log["bound"][rows] = self.controller.classify_bounds(v_prev, a_prev, log["j_star"][rows], log["j_cmd"][rows])
