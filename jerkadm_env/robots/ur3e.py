"""The UR3e and its RTDE interface: every constant of the robot, once (numpy only, no MuJoCo).

The simulated plant (:mod:`jerkadm_env.robots.sim.plant`) and the real one over ur_rtde
(:mod:`jerkadm_env.robots.rtde.plant`) both import them from here; the control period T and its
500 Hz live with the controller (:mod:`jerkadm_env.control.params`) and are re-exported here.
"""

from __future__ import annotations

import numpy as np

from ..control.params import CONTROL_FREQUENCY, CONTROL_PERIOD

__all__ = [
    "CONTROL_PERIOD",
    "CONTROL_FREQUENCY",
    "DEFAULT_DEADTIME",
    "SPEEDSTOP_DECELERATION",
    "N_JOINTS",
    "JOINT_NAMES",
    "UR3E_TORQUE_CONSTANTS",
    "UR3E_TORQUE_LIMITS",
    "UR3E_MAX_SPEEDS",
    "UR3E_COULOMB_FRICTION",
    "UR3E_VISCOUS_FRICTION",
    "UR3E_ARMATURE",
]

#: Deadtime from speedJ to the internal controller measured on the UR3e (s).
DEFAULT_DEADTIME = 0.006
#: speedStop's deceleration (rad/s^2), ur_rtde's default.
SPEEDSTOP_DECELERATION = 10.0

N_JOINTS = 6
JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: Motor torque constants k_t (Nm/A), as estimated in the paper (Sec. 4.1).
UR3E_TORQUE_CONSTANTS = np.array([18.0, 18.0, 9.5, 4.0, 4.0, 4.0])
#: Maximum joint torques (Nm), UR3e (joint sizes 2/2/1/0/0/0).
UR3E_TORQUE_LIMITS = np.array([54.0, 54.0, 28.0, 9.0, 9.0, 9.0])
#: Maximum joint speeds (rad/s): 180 deg/s (base, shoulder, elbow), 360 deg/s (wrists).
UR3E_MAX_SPEEDS = np.deg2rad([180.0, 180.0, 180.0, 360.0, 360.0, 360.0])
#: The model's drive-train estimates (``robots/sim/assets/ur3e.xml``; UR publishes none): Coulomb friction
#: (Nm), viscous friction (Nm s/rad) and reflected rotor inertia (kg m^2) per joint.
UR3E_COULOMB_FRICTION = np.array([2.0, 2.0, 1.0, 0.3, 0.2, 0.15])
UR3E_VISCOUS_FRICTION = np.array([2.0, 2.0, 1.0, 0.3, 0.2, 0.15])
UR3E_ARMATURE = np.array([0.12, 0.12, 0.06, 0.025, 0.025, 0.025])
