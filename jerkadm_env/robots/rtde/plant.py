"""A real UR e-series arm behind the loop's plant protocol, over ur_rtde.

:class:`RTDEPlant` implements :class:`jerkadm_env.loop.admittance_loop.URInterface` through
``rtde_control.RTDEControlInterface`` and ``rtde_receive.RTDEReceiveInterface``
(the ``ur-rtde`` package, the ``[robot]`` extra, imported only when a plant
is made). The loop runs over it exactly as over the MuJoCo
:class:`jerkadm_env.robots.sim.plant.URPlant`:

- ``speedJ`` / ``speedStop`` go to the control interface;
- ``getActualQ`` / ``getActualQd`` / ``getActualCurrent`` / ``getTargetQd`` /
  ``isProtectiveStopped`` come from the receive interface;
- ``advance()`` is ur_rtde's pacing: ``kickWatchdog()``,
  ``waitPeriod(t_start)``, then ``t_start = initPeriod()`` for the next cycle.

Safety (what the plant itself guarantees, whoever drives it):

- ur_rtde's watchdog is armed by :meth:`RTDEPlant.begin` (``setWatchdog``):
  if the Python process stops kicking it (every ``advance``) for
  ``1 / watchdog_frequency`` s, the robot stops by itself. Warm every
  compiled path up before ``begin`` (``agents.deploy.tuner.warm_up``);
- before every ``speedJ`` the plant reads what the robot says
  (:meth:`RTDEPlant.robot_fault`): connection, emergency and protective stop,
  safety mode, robot mode, program running, speed slider, and a stalled
  data stream (a reconnect); any of them stops the robot with its own
  :class:`~jerkadm_env.control.status.Status` instead of sending the command;
- a ``speedJ`` the robot refuses (returns False) stops it (SPEEDJ_REFUSED);
- an optional ``guard(plant, qd) -> (status, reason) | None`` runs before
  every ``speedJ``; a fault stops the robot instead of sending the command;
- a streak of ``overrun_streak`` cycles whose busy time exceeds T, or a total
  lateness (the sum of every cycle's time beyond T) over ``max_lateness``,
  stops it (DEADLINE);
- :meth:`RTDEPlant.stop` sends ``speedStop``, ``stopScript`` and disconnects
  both interfaces, once, each step tried even when one raises (a second
  Ctrl-C included); after it nothing is sent (``speedJ`` returns False).

Time: a :class:`Clock` measures each tick's compute time (from the start of
the cycle to ``advance``: the speedJ is sent by then) and each cycle's busy
time (to ``waitPeriod``: with the work :meth:`RTDEPlant.between` queued into
the cycle's slack, such as the tuner's inference). :class:`MonotonicClock` is the real one;
:class:`VirtualClock` moves only when told to, so tests of pacing never
depend on how loaded the machine is.

Units: rad, rad/s, rad/s^2, A, s, Hz.
"""

from __future__ import annotations

import collections
import math
import time as _time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from ...control.status import Status
from ..ur3e import CONTROL_FREQUENCY, N_JOINTS, SPEEDSTOP_DECELERATION

__all__ = [
    "RTDEPlant",
    "RobotConnectionError",
    "MissingRobotExtra",
    "Clock",
    "MonotonicClock",
    "VirtualClock",
    "import_ur_rtde",
    "probe",
    "RTDE_PORT",
    "DEFAULT_FREQUENCY",
    "DEFAULT_MAX_LATENESS",
    "ROBOT_EXTRA",
]

#: The RTDE port of a UR controller (both interfaces connect there first).
RTDE_PORT = 30004
#: RTDE rate of an e-series controller, Hz (T = 2 ms).
DEFAULT_FREQUENCY = CONTROL_FREQUENCY
#: ur_rtde's watchdog: the robot stops if it is not kicked at least this often, Hz (100 ms).
DEFAULT_WATCHDOG_FREQUENCY = 10.0
#: Consecutive ticks over the period T that stop the robot.
DEFAULT_OVERRUN_STREAK = 5
#: Total lateness (the sum over cycles of busy time beyond T) that stops the robot, s (half the watchdog's 100 ms).
DEFAULT_MAX_LATENESS = 0.05
#: ur_rtde's robot mode RUNNING (getRobotMode): powered, brakes released, ready to move.
ROBOT_MODE_RUNNING = 7
#: ur_rtde's safety mode NORMAL (getSafetyMode).
SAFETY_MODE_NORMAL = 1
#: Names of the UR robot modes (getRobotMode), for people.
ROBOT_MODES = {
    -1: "NO_CONTROLLER",
    0: "DISCONNECTED",
    1: "CONFIRM_SAFETY",
    2: "BOOTING",
    3: "POWER_OFF",
    4: "POWER_ON",
    5: "IDLE",
    6: "BACKDRIVE",
    7: "RUNNING",
    8: "UPDATING_FIRMWARE",
}
#: Names of the UR safety modes (getSafetyMode), for people.
SAFETY_MODES = {
    1: "NORMAL",
    2: "REDUCED",
    3: "PROTECTIVE_STOP",
    4: "RECOVERY",
    5: "SAFEGUARD_STOP",
    6: "SYSTEM_EMERGENCY_STOP",
    7: "ROBOT_EMERGENCY_STOP",
    8: "VIOLATION",
    9: "FAULT",
    10: "VALIDATE_JOINT_ID",
    11: "UNDEFINED_SAFETY_MODE",
    12: "AUTOMATIC_MODE_SAFEGUARD_STOP",
    13: "SYSTEM_THREE_POSITION_ENABLING_STOP",
}
#: The speed slider must read 1 (100 %) within this (getTargetSpeedFraction).
SPEED_FRACTION_TOLERANCE = 1e-3
#: Checks in a row with the same robot timestamp that mean its data stream stopped (ur_rtde is reconnecting).
STALE_CHECKS = 3
#: Deceleration of speedStop at the end of a run or after a fault, rad/s^2 (ur_rtde's default).
DEFAULT_STOP_DECELERATION = SPEEDSTOP_DECELERATION
#: What to install for the robot backend.
ROBOT_EXTRA = 'pip install "jerkadm[robot]"'
#: How long probe() waits for the robot's RTDE port to accept a connection, s.
PROBE_TIMEOUT = 2.0
#: MonotonicClock sleeps with time.sleep until this long before a deadline, then spins, s.
SPIN_MARGIN = 2e-4


class MissingRobotExtra(ImportError):
    """ur-rtde is not installed; the message names the extra that brings it."""


class RobotConnectionError(ConnectionError):
    """The robot did not answer at host:port; the message names both."""

    def __init__(self, host: str, port: int, cause: BaseException | str) -> None:
        super().__init__(
            f"could not connect to the UR robot at {host}:{port} (RTDE): {cause}. "
            "Check the IP, that the robot is on and in remote control, and the network"
        )
        self.host, self.port = host, port


def probe(host: str, port: int = RTDE_PORT, timeout: float = PROBE_TIMEOUT) -> None:
    """Check that ``host:port`` accepts a TCP connection (closed at once), without ur_rtde and its threads.

    Raises:
        RobotConnectionError: nothing answered (names host and port).
    """
    import socket

    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        raise RobotConnectionError(host, port, exc) from exc


def import_ur_rtde():
    """The ``rtde_control`` and ``rtde_receive`` modules of ur-rtde.

    Raises:
        MissingRobotExtra: when ur-rtde is not installed.
    """
    try:
        import rtde_control
        import rtde_receive
    except ImportError as exc:
        raise MissingRobotExtra(
            f"the robot backend needs the ur-rtde package, which is not installed: {ROBOT_EXTRA} ({exc})"
        ) from exc
    return rtde_control, rtde_receive


class Clock(Protocol):
    """Seconds on a monotonic time line."""

    def now(self) -> float:
        """The current time, s."""

    def sleep_until(self, t: float) -> None:
        """Return at time ``t`` (s) or at once if it has passed."""


class MonotonicClock:
    """The real clock: ``time.perf_counter``; sleeps, then spins the last ``SPIN_MARGIN`` s."""

    now = staticmethod(_time.perf_counter)

    def sleep_until(self, t: float) -> None:
        """Return at time ``t`` (s, ``perf_counter``) or at once if it has passed.

        Sleeps until ``SPIN_MARGIN`` s before ``t``, then spins (busy-waits) the rest.
        """
        rest = t - _time.perf_counter()
        if rest > SPIN_MARGIN:
            _time.sleep(rest - SPIN_MARGIN)
        while _time.perf_counter() < t:
            pass


class VirtualClock:
    """A clock that moves only by :meth:`sleep_until` and :meth:`advance` (tests)."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = float(start)

    def now(self) -> float:
        """The virtual time, s."""
        return self.t

    def sleep_until(self, t: float) -> None:
        """Move the virtual time on to ``t`` (s); a time that has passed leaves it where it is."""
        self.t = max(self.t, float(t))

    def advance(self, dt: float) -> None:
        """Let ``dt`` s pass (for example: a slow computation)."""
        self.t += float(dt)


class RTDEPlant:
    """A UR e-series robot over RTDE, with the calls of :class:`jerkadm_env.loop.admittance_loop.URInterface`.

    Args:
        host: the robot's IP address.
        frequency: RTDE rate, Hz; the control period is ``1 / frequency`` s.
        control_factory, receive_factory: ``(host, frequency) -> interface``;
            default ur_rtde's ``RTDEControlInterface`` and
            ``RTDEReceiveInterface`` (a test double takes their place).
        clock: measures the compute time of each tick (default the real one).
        watchdog_frequency: ur_rtde's watchdog, Hz (armed by :meth:`begin`).
        overrun_streak: that many ticks in a row over T stop the robot.
        stop_deceleration: speedStop's deceleration, rad/s^2.
        guard: ``(plant, qd) -> (Status, reason) | None``, run before every
            speedJ with the command qd (rad/s); a pair stops the robot instead.
        max_lateness: total lateness (busy time beyond T, summed over cycles) that stops the robot, s.
        rt_priority: ur_rtde's real-time priority of its receive and control threads (None: ur_rtde's
            default; needs the rights to set it, see the README).

    Raises:
        MissingRobotExtra: ur-rtde is not installed (and no factories were given).
        RobotConnectionError: an interface could not connect (names host and port).
    """

    n_joints = N_JOINTS

    def __init__(
        self,
        host: str,
        frequency: float = DEFAULT_FREQUENCY,
        *,
        control_factory: Callable | None = None,
        receive_factory: Callable | None = None,
        clock: Clock | None = None,
        watchdog_frequency: float = DEFAULT_WATCHDOG_FREQUENCY,
        overrun_streak: int = DEFAULT_OVERRUN_STREAK,
        stop_deceleration: float = DEFAULT_STOP_DECELERATION,
        guard: Callable[[RTDEPlant, np.ndarray], tuple[Status, str] | None] | None = None,
        max_lateness: float = DEFAULT_MAX_LATENESS,
        rt_priority: int | None = None,
    ) -> None:
        if not (math.isfinite(frequency) and frequency > 0):
            raise ValueError(f"frequency must be positive, Hz, got {frequency!r}")
        if not (math.isfinite(watchdog_frequency) and watchdog_frequency > 0):
            raise ValueError(f"watchdog_frequency must be positive, Hz, got {watchdog_frequency!r}")
        if int(overrun_streak) != overrun_streak or overrun_streak < 1:
            raise ValueError(f"overrun_streak must be a positive whole number, got {overrun_streak!r}")
        if not (math.isfinite(max_lateness) and max_lateness > 0):
            raise ValueError(f"max_lateness must be positive, s, got {max_lateness!r}")
        if rt_priority is not None and (int(rt_priority) != rt_priority or rt_priority < 0):
            raise ValueError(f"rt_priority must be a whole number >= 0, got {rt_priority!r}")
        if control_factory is None or receive_factory is None:
            rtde_control, rtde_receive = import_ur_rtde()
            control_factory = control_factory or rtde_control.RTDEControlInterface
            receive_factory = receive_factory or rtde_receive.RTDEReceiveInterface
        self.host, self.frequency = host, float(frequency)
        self.control_period = 1.0 / self.frequency
        self.clock = clock if clock is not None else MonotonicClock()
        self.watchdog_frequency = float(watchdog_frequency)
        self.overrun_streak = int(overrun_streak)
        self.stop_deceleration = float(stop_deceleration)
        self.guard = guard
        self.max_lateness = float(max_lateness)
        self._connect_kw = {} if rt_priority is None else {"rt_priority": int(rt_priority)}
        self._stopped = False
        self._status = Status.OK
        self._reason: str | None = None
        self.stop_errors: list[str] = []  # what failed while stopping (the link may be gone)
        self._receive = self._connect(receive_factory)
        try:
            self._control = self._connect(control_factory)
        except RobotConnectionError:
            self._receive.disconnect()
            raise
        self._begun = False
        self._t_period = None
        self._tick_start = 0.0
        self._streak = 0
        self.compute_times: list[float] = []  # s per tick, from the cycle's start to advance()
        self.busy_times: list[float] = []  # s per cycle, to waitPeriod: the tick and the work queued by between()
        self.overruns = 0
        self.lateness = 0.0  # s, the sum over cycles of busy time beyond T (never reset)
        self.refused_speedj = 0  # speedJ calls the robot answered False
        self.speedj_sent = 0  # speedJ calls forwarded to the robot
        self._last_stamp: float | None = None
        self._same_stamp = 0
        self._between: collections.deque[Callable[[], None]] = collections.deque()
        self.between_error: Exception | None = None

    def _connect(self, factory):
        try:
            return factory(self.host, self.frequency, **self._connect_kw)
        except (RuntimeError, OSError) as exc:
            raise RobotConnectionError(self.host, RTDE_PORT, exc) from exc

    # ------------------------------------------------------------ pacing
    def begin(self) -> None:
        """Arm the watchdog and start the first RTDE cycle (once; advance() and speedJ call it)."""
        if self._begun:
            return
        self._begun = True
        self._control.setWatchdog(self.watchdog_frequency)
        self._t_period = self._control.initPeriod()
        self._tick_start = self.clock.now()

    def advance(self) -> Status:
        """End this cycle and start the next.

        Note its compute time, run the work queued by :meth:`between`, kick the
        watchdog, ``waitPeriod``; start the next cycle.

        The tick's compute time runs from the cycle's start to this call (its
        speedJ is sent by then); the cycle's busy time adds the queued work.
        A cycle whose busy time exceeds T is an overrun. Returns OK, or
        SAFETY_STOP when ``overrun_streak`` overruns in a row stopped the
        robot (nothing more is sent then).
        """
        if self._stopped:
            return self._status
        self.begin()
        clock = self.clock
        now = clock.now()
        self.compute_times.append(now - self._tick_start)
        work = self._between.popleft() if self._between else None
        if work is not None:
            try:
                work()
            except Exception as exc:  # noqa: BLE001 - kept for the caller, the cycle goes on
                self.between_error = exc
            now = clock.now()
        busy = now - self._tick_start
        self.busy_times.append(busy)
        if busy > self.control_period:
            self.overruns += 1
            self._streak += 1
            self.lateness += busy - self.control_period
            if self._streak >= self.overrun_streak:
                self.stop(
                    Status.DEADLINE,
                    f"deadline overrun: {self._streak} cycles in a row took longer than "
                    f"T = {self.control_period * 1e3:.3f} ms (the last {busy * 1e3:.3f} ms)",
                )
                return self._status
            if self.lateness > self.max_lateness:
                self.stop(
                    Status.DEADLINE,
                    f"deadline lateness: the cycles ran {self.lateness * 1e3:.1f} ms late in total "
                    f"(bound {self.max_lateness * 1e3:.1f} ms; the last cycle took {busy * 1e3:.3f} ms)",
                )
                return self._status
        else:
            self._streak = 0
        control = self._control
        control.kickWatchdog()
        control.waitPeriod(self._t_period)
        self._t_period = control.initPeriod()
        self._tick_start = clock.now()
        return Status.OK

    def between(self, *pieces: Callable[[], None]) -> None:
        """Queue work for the cycles' slack.

        Each :meth:`advance` runs the next piece after its tick's
        speedJ and before ``waitPeriod`` (one piece a cycle, in order). An exception a piece raises
        is kept in ``between_error`` (KeyboardInterrupt goes through).
        """
        self._between.extend(pieces)

    def reset_timing(self) -> None:
        """Forget the compute and busy times so far.

        The overruns, the streak and the lateness stay: a late pre-flight still counts towards the bound.
        """
        self.compute_times.clear()
        self.busy_times.clear()

    # ------------------------------------------------------------ commands
    def speedJ(self, qd, acceleration: float = 0.5, time: float = 0.0) -> bool:
        """Send joint velocities qd (rad/s) with acceleration (rad/s^2).

        ``time`` (s) 0 sends one control period (as ur_rtde's examples do). False, and
        nothing sent, once stopped, when the robot reports a stop (:meth:`robot_fault`, read before the
        send) or when the guard stops the robot. A speedJ the robot refuses stops it (SPEEDJ_REFUSED).
        """
        if self._stopped:
            return False
        self.begin()
        fault = self.robot_fault()
        if fault is None and self.guard is not None:
            fault = self.guard(self, np.asarray(qd, dtype=np.float64))
        if fault is not None:
            self.stop(*fault)
            return False
        qd = np.asarray(qd, dtype=np.float64)
        self.speedj_sent += 1
        sent = bool(self._control.speedJ(qd.tolist(), float(acceleration), float(time) or self.control_period))
        if not sent:
            self.refused_speedj += 1
            self.stop(Status.SPEEDJ_REFUSED, "speedJ returned False: the robot did not take the command")
        return sent

    # ------------------------------------------------------------ what the robot says
    def robot_state(self) -> dict[str, Any]:
        """What the robot reports now (ur_rtde 1.6 names).

        Connection of both interfaces, emergency and protective stop, safety mode, robot mode, program
        running, speed slider (fraction), timestamp (s).
        """
        r, c = self._receive, self._control
        return {
            "connected": bool(c.isConnected()) and bool(r.isConnected()),
            "emergency_stopped": bool(r.isEmergencyStopped()),
            "protective_stopped": bool(r.isProtectiveStopped()),
            "safety_mode": int(r.getSafetyMode()),
            "robot_mode": int(r.getRobotMode()),
            "program_running": bool(c.isProgramRunning()),
            "speed_fraction": float(r.getTargetSpeedFraction()),
            "timestamp": float(r.getTimestamp()),
        }

    def robot_fault(self, state: dict[str, Any] | None = None) -> tuple[Status, str] | None:
        """(status, reason) when the robot reports anything but normal operation; None when it may move.

        ``state`` defaults to :meth:`robot_state` now; each call also watches the robot's timestamp, and
        STALE_CHECKS calls in a row with the same one mean its data stream stopped: the link dropped and
        ur_rtde is reconnecting by itself (re-uploading its script, without the watchdog).
        """
        s = self.robot_state() if state is None else state
        if not s["connected"]:
            return Status.CONNECTION_LOST, "the link to the robot is down (isConnected is False)"
        if s["emergency_stopped"]:
            return Status.EMERGENCY_STOP, "the robot reports an emergency stop"
        if s["protective_stopped"]:
            return Status.PROTECTIVE_STOP, "the robot reports a protective stop"
        if s["safety_mode"] != SAFETY_MODE_NORMAL:
            name = SAFETY_MODES.get(s["safety_mode"], "unknown")
            return Status.SAFETY_MODE, f"the robot's safety mode is {s['safety_mode']} ({name}), not NORMAL"
        if s["robot_mode"] != ROBOT_MODE_RUNNING:
            name = ROBOT_MODES.get(s["robot_mode"], "unknown")
            return Status.ROBOT_MODE, f"the robot's mode is {s['robot_mode']} ({name}), not RUNNING"
        if not s["program_running"]:
            return Status.PROGRAM_STOPPED, (
                "the robot's control program is not running (its watchdog, the pendant's Stop button or stopScript)"
            )
        if abs(s["speed_fraction"] - 1.0) > SPEED_FRACTION_TOLERANCE:
            return Status.SPEED_SCALING, (
                f"the speed slider is at {s['speed_fraction'] * 100:.1f} %, not 100 %: it scales speedJ"
            )
        stamp = s["timestamp"]
        self._same_stamp = self._same_stamp + 1 if stamp == self._last_stamp else 0
        self._last_stamp = stamp
        if self._same_stamp >= STALE_CHECKS - 1:
            return Status.RECONNECT, (
                f"the robot's data stopped (timestamp {stamp:.3f} s for {STALE_CHECKS} cycles): the link dropped "
                "and ur_rtde reconnects by itself, re-uploading its script without the watchdog"
            )
        return None

    def payload(self) -> tuple[float, np.ndarray]:
        """The payload set on the robot: mass (kg) and centre of gravity in the flange frame (m, (3,))."""
        return float(self._receive.getPayload()), np.asarray(self._receive.getPayloadCog(), dtype=np.float64)

    def tcp_offset(self) -> np.ndarray:
        """The active TCP offset from the flange, a pose (m, rad axis-angle), (6,)."""
        return np.asarray(self._control.getTCPOffset(), dtype=np.float64)

    def freedrive_status(self) -> int:
        """ur_rtde's getFreedriveStatus: 0 in normal operation, otherwise freedrive is active or pending."""
        return int(self._control.getFreedriveStatus())

    def within_safety_limits(self, q) -> bool:
        """Whether joint angles q (rad, (6,)) are inside the robot's configured safety limits."""
        return bool(self._control.isJointsWithinSafetyLimits([float(x) for x in q]))

    def speedStop(self, a: float = DEFAULT_STOP_DECELERATION) -> None:
        """Decelerate to rest at ``a`` rad/s^2 (nothing is sent once stopped: stop() already did)."""
        if not self._stopped:
            self._control.speedStop(float(a))

    def stop(self, status: Status = Status.OK, reason: str | None = None) -> None:
        """End the session: speedStop, stopScript, disconnect both interfaces (once).

        Records ``status`` and ``reason`` (OK and None for a normal end).
        Each call is tried even when an earlier one fails (the link may be
        gone); the failures are kept in ``stop_errors``.
        """
        if self._stopped:
            return
        self._stopped = True
        self._status, self._reason = Status(status), reason
        steps = (
            ("speedStop", lambda: self._control.speedStop(self.stop_deceleration)),
            ("stopScript", self._control.stopScript),
            ("disconnect control", self._control.disconnect),
            ("disconnect receive", self._receive.disconnect),
        )
        for name, call in steps:
            try:
                call()
            except BaseException as exc:  # noqa: BLE001 - keep stopping (a second Ctrl-C included); report it
                self.stop_errors.append(f"{name}: {type(exc).__name__}: {exc}")

    @property
    def stopped(self) -> bool:
        """True after :meth:`stop` (normal end or fault)."""
        return self._stopped

    # ------------------------------------------------------------ readings
    def getActualQ(self) -> np.ndarray:
        """Measured joint angles, rad, (6,)."""
        return np.asarray(self._receive.getActualQ(), dtype=np.float64)

    def getActualQd(self) -> np.ndarray:
        """Measured joint velocities, rad/s, (6,)."""
        return np.asarray(self._receive.getActualQd(), dtype=np.float64)

    def getActualCurrent(self) -> np.ndarray:
        """Motor currents, A, (6,)."""
        return np.asarray(self._receive.getActualCurrent(), dtype=np.float64)

    def getTargetQd(self) -> np.ndarray:
        """The robot's target joint velocities v_r, rad/s, (6,)."""
        return np.asarray(self._receive.getTargetQd(), dtype=np.float64)

    def isProtectiveStopped(self) -> bool:
        """True when the robot reports a protective stop or this plant stopped it."""
        return self._stopped or bool(self._receive.isProtectiveStopped())

    def isConnected(self) -> bool:
        """Both interfaces connected (False after :meth:`stop`)."""
        return (not self._stopped) and bool(self._control.isConnected()) and bool(self._receive.isConnected())

    @property
    def status(self) -> Status:
        """OK, the status :meth:`stop` recorded, or PROTECTIVE_STOP when the robot reports one."""
        if self._stopped:
            return self._status
        return Status.PROTECTIVE_STOP if self._receive.isProtectiveStopped() else Status.OK

    @property
    def protective_stop_reason(self) -> str | None:
        """Why the run stopped, for people (None while running or after a normal end)."""
        if self._stopped:
            return self._reason
        if self._receive.isProtectiveStopped():
            return "the robot reports a protective stop"
        return None
