"""ur_rtde's two interfaces over the MuJoCo UR3e: the test double, and ``jerkadm deploy --sim``.

:class:`SimRobot` is one simulated robot; :meth:`SimRobot.control` and
:meth:`SimRobot.receive` have the signatures of ``RTDEControlInterface(host,
frequency)`` and ``RTDEReceiveInterface(host, frequency)``, so that
:class:`jerkadm_env.robots.rtde.plant.RTDEPlant` runs over it exactly as over a robot.
The physics of one cycle runs inside ``waitPeriod`` (the robot's controller
runs while the PC waits); ``waitPeriod`` then sleeps on the robot's clock to
the cycle's deadline: a :class:`~jerkadm_env.robots.rtde.plant.VirtualClock` in tests, the
real clock for ``--sim`` (real-time pacing).

What the double adds to :class:`~jerkadm_env.robots.sim.plant.URPlant`:

- the readings a real robot gives: current with seeded Gaussian noise, one
  sample per cycle (the same sequence as the simulation's
  :class:`~jerkadm_env.robots.sensing.ForceEstimator` draws for the same seed);
- the world of an :class:`~jerkadm_env.tasks.experiment.Experiment` (the hand of
  Exp I or III, the pole of Exp II), cycle by cycle;
- a record of every call (:attr:`SimRobot.calls`) and injected faults
  (:meth:`SimRobot.inject`): a NaN reading, an exception mid-run;
- ur_rtde's watchdog, checked when each command arrives (as the robot's
  is) and at each cycle: no kick within ``1 / min_frequency`` s of the
  robot's clock stops the robot program by itself, and speedJ then returns False;
- the robot's own reports (robot and safety mode, emergency and protective
  stop, program running, speed slider, payload, TCP, freedrive, joint
  safety limits, timestamp) and the stops a real robot makes by itself,
  scheduled at a cycle with :meth:`SimRobot.schedule` (:data:`ROBOT_FAULTS`):
  an emergency stop, a protective stop, the program stopped, a safety-mode
  change, speedJ refused, a reconnect (ur_rtde re-uploads its script: the
  watchdog is gone, the data stream stalls), the speed slider moved, the link lost.

Units: rad, rad/s, rad/s^2, A, s, Hz.
"""

from __future__ import annotations

import datetime
from collections.abc import Callable
from typing import Any

import numpy as np

from ..sensing import ForceEstimator
from ..ur3e import N_JOINTS
from .plant import Clock, VirtualClock

__all__ = ["SimRobot", "ROBOT_FAULTS"]

#: The stops a real robot makes by itself that the simulated one can be told to make (SimRobot.schedule).
ROBOT_FAULTS = (
    "estop",
    "protective-stop",
    "program-stop",
    "safety-mode",
    "speedj-false",
    "reconnect",
    "slider",
    "disconnect",
)
#: Where the speed slider goes when "slider" is scheduled (a fraction of full speed).
SIM_SLIDER_FRACTION = 0.5
#: Cycles the robot's data stream stalls during a reconnect (ur_rtde serves the last package meanwhile).
SIM_RECONNECT_CYCLES = 10
#: The robot's mode and safety mode numbers the simulated robot reports (ur_rtde's getRobotMode/getSafetyMode).
ROBOT_MODE_RUNNING = 7
ROBOT_MODE_POWER_ON = 4
SAFETY_MODE_NORMAL = 1
SAFETY_MODE_REDUCED = 2
SAFETY_MODE_PROTECTIVE_STOP = 3
SAFETY_MODE_ROBOT_EMERGENCY_STOP = 7
#: The UR3e's default joint limits (the safety configuration's), rad.
UR3E_SAFETY_JOINT_LIMIT = 2.0 * np.pi


class SimRobot:
    """A simulated UR3e behind ur_rtde's control and receive interfaces.

    Args:
        experiment: the world and plant (its ``plant``, ``task``); made with
            ``compiled=False`` or not, only its plant and task are used.
        clock: the robot's clock (default a :class:`VirtualClock`).
        current_noise_std: Gaussian noise on getActualCurrent, A (scalar or (6,)).
        seed: seed of that noise.
        window_ticks: compute the hand's path in segments that end at
            multiples of this many ticks (as the env's windows do), so that
            its floating point equals the simulation's; None: between world
            events only (as a whole-run Experiment).
    """

    def __init__(
        self,
        experiment,
        *,
        clock: Clock | None = None,
        current_noise_std: float | np.ndarray = 0.0,
        seed: int = 0,
        window_ticks: int | None = None,
        payload_mass: float = 0.0,
        payload_cog=(0.0, 0.0, 0.0),
        joint_limits=UR3E_SAFETY_JOINT_LIMIT,
    ) -> None:
        self.experiment = experiment
        self.plant = experiment.plant
        self.task = experiment.task
        self.clock = clock if clock is not None else VirtualClock()
        self.period = self.plant.control_period
        self.calls: list[tuple[str, int]] = []  # (call, cycle)
        self.k = 0  # cycles the robot has run
        self.window_ticks = window_ticks
        self._noise = ForceEstimator(
            self.plant.torque_constants,
            0.0,
            lambda q: np.zeros(N_JOINTS),
            current_noise_std=current_noise_std,
            rng=np.random.default_rng(seed),
        )
        self._noise_k = -1
        self._noise_row = np.zeros(N_JOINTS)
        self._faults: dict[str, list[tuple[int, Any]]] = {}
        self.connected = False
        self.script_running = False
        self.watchdog_period: float | None = None
        self.last_kick = 0.0
        self.watchdog_tripped = False
        # what the robot reports (ur_rtde's receive interface and the control script)
        self.emergency_stopped = False
        self.protective_stopped = False
        self.robot_mode = ROBOT_MODE_RUNNING
        self.safety_mode = SAFETY_MODE_NORMAL
        self.speed_fraction = 1.0
        self.speedj_refuses = False
        self.freedrive = 0
        self.payload_mass = float(payload_mass)
        self.payload_cog = np.asarray(payload_cog, dtype=np.float64)
        self.tcp_offset = np.zeros(N_JOINTS)
        self.joint_limits = np.broadcast_to(np.asarray(joint_limits, dtype=np.float64), (N_JOINTS,)).copy()
        self.reconnects = 0
        self.timestamp = 0.0  # s, the robot's time since its controller started
        self._stale_until = -1
        self._scheduled: list[tuple[int, str]] = []
        n = self.task.ticks
        self.contact = np.zeros(n, dtype=bool)  # simulation-only records, per cycle
        self.hand_force = np.zeros((n, 3))
        self._next_event = 0
        self._targets = np.zeros((0, 3))
        self._segment_end = 0
        self._world(0)

    # ------------------------------------------------------------ the ur_rtde classes
    def control(self, host: str, frequency: float = -1.0, **_: Any) -> _Control:
        """``RTDEControlInterface(host, frequency, ...)`` on this robot (rt_priority and flags are accepted)."""
        self._connect(host, frequency)
        self.script_running = True
        return _Control(self)

    def receive(self, host: str, frequency: float = -1.0, **_: Any) -> _Receive:
        """``RTDEReceiveInterface(host, frequency, ...)`` on this robot (rt_priority is accepted)."""
        self._connect(host, frequency)
        return _Receive(self)

    def _connect(self, host: str, frequency: float) -> None:
        if frequency > 0 and abs(1.0 / frequency - self.period) > 1e-12:
            raise RuntimeError(f"the simulated robot runs at {1.0 / self.period:g} Hz, not {frequency:g} Hz")
        self.connected = True

    # ------------------------------------------------------------ faults and records
    def inject(self, call: str, at_cycle: int, fault: BaseException | Callable[[np.ndarray], Any]) -> None:
        """Inject a fault into ``call`` from cycle ``at_cycle`` on.

        From then on ``call`` raises ``fault`` (an exception) or returns ``fault(value)`` (a callable)
        instead of its value.
        """
        self._faults.setdefault(call, []).append((int(at_cycle), fault))

    def record(self, name: str, value=None):
        """Log one interface call at this cycle and return ``value``, or what an injected fault makes of it."""
        self.calls.append((name, self.k))
        for at, fault in self._faults.get(name, ()):
            if self.k >= at:
                if isinstance(fault, BaseException):
                    raise fault
                value = fault(value)
        return value

    def schedule(self, kind: str, at_cycle: int) -> None:
        """At the start of cycle ``at_cycle`` the robot does ``kind`` by itself (one of :data:`ROBOT_FAULTS`).

        Raises:
            ValueError: an unknown kind (the message lists the known ones) or a negative cycle.
        """
        if kind not in ROBOT_FAULTS:
            raise ValueError(f"unknown robot fault {kind!r}; known: {', '.join(ROBOT_FAULTS)}")
        if int(at_cycle) != at_cycle or at_cycle < 0:
            raise ValueError(f"at_cycle must be a whole number >= 0, got {at_cycle!r}")
        self._scheduled.append((int(at_cycle), kind))
        self._scheduled.sort()
        self._due()

    def _due(self) -> None:
        while self._scheduled and self._scheduled[0][0] <= self.k:
            self._fault(self._scheduled.pop(0)[1])

    def _fault(self, kind: str) -> None:
        """What the robot does by itself on ``kind``."""
        if kind == "estop":
            self.emergency_stopped, self.safety_mode = True, SAFETY_MODE_ROBOT_EMERGENCY_STOP
            self.robot_mode, self.script_running = ROBOT_MODE_POWER_ON, False
            self.plant.speedStop()
        elif kind == "protective-stop":
            self.protective_stopped, self.safety_mode, self.script_running = True, SAFETY_MODE_PROTECTIVE_STOP, False
            self.plant.speedStop()
        elif kind == "program-stop":  # the pendant's Stop button
            self.script_running = False
            self.plant.speedStop()
        elif kind == "safety-mode":
            self.safety_mode = SAFETY_MODE_REDUCED
        elif kind == "speedj-false":
            self.speedj_refuses = True
        elif kind == "reconnect":  # ur_rtde reconnects and re-uploads its script: the watchdog is gone
            self.reconnects += 1
            self.watchdog_period = None
            self._stale_until = self.k + SIM_RECONNECT_CYCLES
        elif kind == "slider":
            self.speed_fraction = SIM_SLIDER_FRACTION
        elif kind == "disconnect":
            self.connected = False

    def check_watchdog(self) -> None:
        """ur_rtde's watchdog, on the robot's clock: no kick for its period stops the program."""
        if (
            self.watchdog_period is not None
            and self.script_running
            and self.clock.now() - self.last_kick > self.watchdog_period
        ):
            self.watchdog_tripped = True
            self.script_running = False
            self.plant.speedStop()

    def names(self) -> list[str]:
        """The recorded calls' names, in order."""
        return [name for name, _ in self.calls]

    # ------------------------------------------------------------ the robot's cycle
    def _world(self, k: int) -> None:
        """The experiment's world for cycle k: events, the hand's target, the records."""
        plant, task = self.plant, self.task
        if k >= task.ticks:
            return
        events = task.events
        if self._next_event < len(events) and events[self._next_event] == k:
            task.apply_event(k, plant)
            self._next_event += 1
        if k >= self._segment_end:
            nxt = events[self._next_event] if self._next_event < len(events) else task.ticks
            if self.window_ticks:
                nxt = min(nxt, (k // self.window_ticks + 1) * self.window_ticks)
            self._targets, self._segment_start, self._segment_end = task.hand_targets(k, nxt - k), k, nxt
        if len(self._targets):
            plant.set_hand_target(self._targets[k - self._segment_start])
        if plant.hand_tendon_id >= 0:
            self.hand_force[k] = plant.hand_force()
        self.contact[k] = plant.ee_contact()

    def run_cycle(self) -> None:
        """One RTDE cycle of the robot: the watchdog, the physics for T, then the next cycle's world and faults."""
        self.check_watchdog()
        self.plant.advance()
        self.k += 1
        if self.k > self._stale_until:
            self.timestamp = self.k * self.period
        self._world(self.k)
        self._due()

    def current(self) -> np.ndarray:
        """This cycle's motor currents with its noise sample, A."""
        if self._noise_k != self.k:
            self._noise_row = self._noise.noise_rows(1)[0]
            self._noise_k = self.k
        return self.plant.getActualCurrent() + self._noise_row


class _Control:
    """``rtde_control.RTDEControlInterface`` on a :class:`SimRobot`."""

    def __init__(self, robot: SimRobot) -> None:
        self.robot = robot

    def _live(self, name: str) -> SimRobot:
        r = self.robot
        r.record(name)
        if not r.connected:
            raise RuntimeError(f"{name}: RTDE control interface is not connected")
        return r

    def setWatchdog(self, min_frequency: float = 10.0) -> bool:
        r = self._live("setWatchdog")
        r.watchdog_period, r.last_kick = 1.0 / min_frequency, r.clock.now()
        return True

    def kickWatchdog(self) -> bool:
        r = self._live("kickWatchdog")
        r.last_kick = r.clock.now()
        return True

    def initPeriod(self) -> datetime.timedelta:
        return datetime.timedelta(seconds=self._live("initPeriod").clock.now())

    def waitPeriod(self, t_start: datetime.timedelta) -> None:
        r = self._live("waitPeriod")
        r.run_cycle()
        r.clock.sleep_until(t_start.total_seconds() + r.period)

    def speedJ(self, qd, acceleration: float = 0.5, time: float = 0.0) -> bool:
        r = self._live("speedJ")
        r.check_watchdog()  # the robot checks its watchdog when a command arrives
        if not r.script_running or r.speedj_refuses:
            return False
        return r.plant.speedJ(np.asarray(qd, dtype=np.float64) * r.speed_fraction, acceleration, 0.0)

    def speedStop(self, a: float = 10.0) -> bool:
        self._live("speedStop").plant.speedStop(a)
        return True

    def stopScript(self) -> None:
        self._live("stopScript").script_running = False

    def disconnect(self) -> None:
        r = self.robot
        r.record("disconnect")
        r.connected = False

    def isConnected(self) -> bool:
        return self.robot.connected

    def isProgramRunning(self) -> bool:
        r = self.robot
        return bool(r.record("isProgramRunning", r.script_running and r.connected))

    def getTCPOffset(self) -> list[float]:
        return list(self.robot.record("getTCPOffset", self.robot.tcp_offset))

    def getFreedriveStatus(self) -> int:
        return int(self.robot.record("getFreedriveStatus", self.robot.freedrive))

    def isJointsWithinSafetyLimits(self, q) -> bool:
        r = self.robot
        return bool(r.record("isJointsWithinSafetyLimits", bool(np.all(np.abs(np.asarray(q)) <= r.joint_limits))))


class _Receive:
    """``rtde_receive.RTDEReceiveInterface`` on a :class:`SimRobot`."""

    def __init__(self, robot: SimRobot) -> None:
        self.robot = robot

    def _read(self, name: str, value: np.ndarray) -> list[float]:
        return list(self.robot.record(name, value))

    def getActualQ(self) -> list[float]:
        return self._read("getActualQ", self.robot.plant.getActualQ())

    def getActualQd(self) -> list[float]:
        return self._read("getActualQd", self.robot.plant.getActualQd())

    def getActualCurrent(self) -> list[float]:
        return self._read("getActualCurrent", self.robot.current())

    def getTargetQd(self) -> list[float]:
        return self._read("getTargetQd", self.robot.plant.getTargetQd())

    def isProtectiveStopped(self) -> bool:
        r = self.robot
        return bool(r.record("isProtectiveStopped", r.protective_stopped or r.plant.isProtectiveStopped()))

    def isEmergencyStopped(self) -> bool:
        return bool(self.robot.record("isEmergencyStopped", self.robot.emergency_stopped))

    def getSafetyMode(self) -> int:
        r = self.robot
        mode = SAFETY_MODE_PROTECTIVE_STOP if r.plant.isProtectiveStopped() else r.safety_mode
        return int(r.record("getSafetyMode", mode))

    def getRobotMode(self) -> int:
        return int(self.robot.record("getRobotMode", self.robot.robot_mode))

    def getTargetSpeedFraction(self) -> float:
        return float(self.robot.record("getTargetSpeedFraction", self.robot.speed_fraction))

    def getSpeedScaling(self) -> float:
        return float(self.robot.record("getSpeedScaling", self.robot.speed_fraction))

    def getTimestamp(self) -> float:
        return float(self.robot.record("getTimestamp", self.robot.timestamp))

    def getPayload(self) -> float:
        return float(self.robot.record("getPayload", self.robot.payload_mass))

    def getPayloadCog(self) -> list[float]:
        return list(self.robot.record("getPayloadCog", self.robot.payload_cog))

    def isConnected(self) -> bool:
        return self.robot.connected

    def disconnect(self) -> None:
        self.robot.record("disconnect receive")
