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

    @property
    def is_divergence(self) -> bool:
        """True for the statuses whose reason reads "diverged": the physics, the readings or the controller."""
        return self in (Status.DIVERGED, Status.NONFINITE_READING, Status.CONTROLLER_ERROR)

    @property
    def is_stop(self) -> bool:
        """True for every status that ends a run."""
        return self is not Status.OK
