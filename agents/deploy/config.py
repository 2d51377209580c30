"""What a deployment is asked to do: :class:`DeployConfig`, validated on construction, and its defaults.

A library caller gets the same refusals as ``jerkadm deploy`` (which turns each ValueError into a
usage error). Units: rad, rad/s, Nm, kg, m, s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jerkadm_env.loop.admittance_loop import SPEEDJ_ACCELERATION
from jerkadm_env.robots.rtde.plant import DEFAULT_MAX_LATENESS, DEFAULT_OVERRUN_STREAK
from jerkadm_env.robots.sim.plant import UR3E_TORQUE_CONSTANTS, UR3E_TORQUE_LIMITS
from jerkadm_env.robots.ur3e import N_JOINTS
from jerkadm_env.tasks.task import EXP1_DEADZONE

__all__ = [
    "DEFAULT_MAX_MISSES",
    "VIRTUAL_DECISION_WAIT",
    "WARM_UP_STEPS",
    "PAYLOAD_MASS_TOLERANCE",
    "PAYLOAD_COG_TOLERANCE",
    "PERIOD_TOLERANCE",
    "DEFAULT_WINDOW_HALFWIDTH",
    "JOINT_LIMIT",
    "DEFAULT_SPEED_LIMIT",
    "TORQUE_LIMIT_FRACTION",
    "DEFAULT_TORQUE_LIMITS",
    "DEFAULT_PREFLIGHT_TICKS",
    "REST_SPEED",
    "DEFAULT_DURATION",
    "MS",
    "DeployConfig",
    "CONTROLLER_BACKENDS",
    "flag_of",
]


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
        if not joints or len(set(joints)) != len(joints) or not all(_is_whole(j) and 0 <= j < N_JOINTS for j in joints):
            raise ValueError(f"--joints takes distinct joints 0..5 (joints), got {self.joints!r}")
        for name in ("duration", "window_halfwidth", "speed_limit", "max_lateness", "speedj_acceleration"):
            value = getattr(self, name)
            if not (_is_number(value) and math.isfinite(value) and value > 0):
                raise ValueError(f"{flag_of(name)} must be positive ({name}), got {value!r}")
        for name in ("overrun_streak", "preflight_ticks", "max_misses"):
            value = getattr(self, name)
            if not (_is_whole(value) and value >= 1):
                raise ValueError(f"{flag_of(name)} must be a whole number >= 1 ({name}), got {value!r}")
        if self.decision_delay is not None and not (_is_whole(self.decision_delay) and self.decision_delay >= 0):
            raise ValueError(f"decision_delay must be a whole number of ticks >= 0, got {self.decision_delay!r}")
        if not (_is_number(self.payload_mass) and math.isfinite(self.payload_mass) and self.payload_mass >= 0):
            raise ValueError(f"--payload-mass must be >= 0 kg (payload_mass), got {self.payload_mass!r}")
        if not (_is_number(self.gravity_scale) and math.isfinite(self.gravity_scale) and self.gravity_scale > 0):
            raise ValueError(f"--gravity-scale must be positive (gravity_scale), got {self.gravity_scale!r}")
        _check_values("deadzone", self.deadzone, (1, N_JOINTS), low=0.0)
        _check_values("payload_com", self.payload_com, (3,))
        _check_values("torque_limits", self.torque_limits, (N_JOINTS,), low=0.0, strict=True)
        _check_values("torque_constants", self.torque_constants, (N_JOINTS,), low=0.0, strict=True)
        if self.pd is not None:
            _check_values("pd", self.pd, (len(joints),))
        if self.window_center is not None:
            _check_values("window_center", self.window_center, (N_JOINTS,))
        if self.controller_backend not in CONTROLLER_BACKENDS:
            raise ValueError(
                f"--controller must be one of {CONTROLLER_BACKENDS} (controller_backend), got {self.controller_backend!r}"
            )

    def per_joint(self, value) -> np.ndarray:
        """A scalar or (6,) value as a float array (6,)."""
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (N_JOINTS,)).copy()


#: The controller kernels a deployment may use (``DeployConfig.controller_backend``).
CONTROLLER_BACKENDS = ("compiled", "numpy")


#: Command-line flags whose name is not the field's.
_FLAGS = {"torque_limits": "--torque-limit", "controller_backend": "--controller", "payload_com": "--payload-com"}


def flag_of(name: str) -> str:
    """The command-line flag of the DeployConfig field ``name`` (e.g. ``payload_com``: ``--payload-com``)."""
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
            f"{flag_of(name)} takes {' or '.join(map(str, sizes))} finite numbers{bound} ({name}), got {value!r}"
        )
