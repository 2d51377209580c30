"""Why a tick, a window or an episode ended: one IntEnum from the plant to evaluation.

The codes travel as numbers through the compiled kernels
(:mod:`jerkadm_env.robots.sim.kernels` uses the same values), through the loop and the
env (``info["status"]``) to evaluation, which counts them; the text in
``info["termination_reason"]`` is only for people.
"""

from __future__ import annotations

import enum

__all__ = ["Status"]


class Status(enum.IntEnum):
    """Outcome of a control tick (or of everything up to it)."""

    #: running normally
    OK = 0
    #: the robot's safety system stopped it (speed or torque limit)
    PROTECTIVE_STOP = 1
    #: the simulation blew up (MuJoCo flagged a bad position, velocity or acceleration)
    DIVERGED = 2
    #: the robot reported NaN or inf
    NONFINITE_READING = 3
    #: the controller met a non-finite input or command
    CONTROLLER_ERROR = 4
    #: a deployment's safety envelope ended the run (robot backends only)
    SAFETY_STOP = 5
    # The stops below come from a real robot's own reports or the deployment's timing (robot backends only).
    #: the robot reports an emergency stop
    EMERGENCY_STOP = 6
    #: the robot's control program is not running (watchdog, the pendant's Stop button, stopScript)
    PROGRAM_STOPPED = 7
    #: the robot's safety mode is not normal (reduced, recovery, safeguard stop, violation, fault, ...)
    SAFETY_MODE = 8
    #: the robot's mode is not running (power off, idle, backdrive, ...)
    ROBOT_MODE = 9
    #: speedJ returned False: the robot did not take the command
    SPEEDJ_REFUSED = 10
    #: the link to the robot dropped and came back (ur_rtde reconnects by itself; its watchdog is gone)
    RECONNECT = 11
    #: the cycles ran late: a streak of overruns, or their total lateness over a bound
    DEADLINE = 12
    #: the speed slider (target speed fraction) is not 100 %: it scales speedJ under the admittance model
    SPEED_SCALING = 13
    #: the tuner missed its decision deadline too many times in a row, or its process died
    TUNER_MISSED = 14
    #: Ctrl-C, SIGTERM or SIGHUP
    INTERRUPTED = 15
    #: the link to the robot failed (an exception from ur_rtde, or not connected)
    CONNECTION_LOST = 16
    #: the tuner's policy raised
    POLICY_ERROR = 17

    @property
    def is_divergence(self) -> bool:
        """True for the statuses whose reason reads "diverged": the physics, the readings or the controller."""
        return self in (Status.DIVERGED, Status.NONFINITE_READING, Status.CONTROLLER_ERROR)

    @property
    def is_stop(self) -> bool:
        """True for every status that ends a run."""
        return self is not Status.OK
