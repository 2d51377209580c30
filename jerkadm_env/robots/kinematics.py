"""UR3e Denavit-Hartenberg forward kinematics (numpy only, no MuJoCo).

The constants are Universal Robots' published DH parameters for the UR3e
("DH Parameters for calculations of kinematics and dynamics",
universal-robots.com, e-Series software 5.1.0).  Convention: standard
(distal) DH, ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, with
``theta_i = q_i`` (UR's DH offsets are all zero).  Frame 0 is the robot base
frame (z up, through the axis of joint 0); frame 6 is the tool flange.

Lengths in m, angles in rad.
"""

from __future__ import annotations

import numpy as np

from .ur3e import N_JOINTS

#: DH link offsets d_i (m), i = 1..6.
UR3E_DH_D = np.array([0.15185, 0.0, 0.0, 0.13105, 0.08535, 0.0921])
#: DH link lengths a_i (m), i = 1..6 (UR's "a" is Wikipedia's "r").
UR3E_DH_A = np.array([0.0, -0.24355, -0.2132, 0.0, 0.0, 0.0])
#: DH link twists alpha_i (rad), i = 1..6.
UR3E_DH_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])

#: Link masses (kg), links 1..6, from the same UR page.
UR3E_LINK_MASSES = np.array([1.98, 3.4445, 1.437, 0.871, 0.805, 0.261])
#: Link centres of mass (m), each expressed in its own DH frame i.
UR3E_LINK_COMS = np.array(
    [
        [0.0, -0.02, 0.0],
        [0.13, 0.0, 0.1157],
        [0.05, 0.0, 0.0238],
        [0.0, 0.0, 0.01],
        [0.0, 0.0, 0.01],
        [0.0, 0.0, -0.02],
    ]
)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """One standard DH step ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a 4x4 matrix.

    theta, alpha in rad; d, a in m.
    """
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_frames(q) -> np.ndarray:
    """Poses of DH frames 1..6 in the base frame, shape (6, 4, 4).

    q: joint angles (rad), shape (6,).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (N_JOINTS,):
        raise ValueError(f"q must have shape ({N_JOINTS},), got {q.shape}")
    frames = np.empty((N_JOINTS, 4, 4))
    pose = np.eye(4)
    for i in range(N_JOINTS):
        pose = pose @ dh_transform(q[i], UR3E_DH_D[i], UR3E_DH_A[i], UR3E_DH_ALPHA[i])
        frames[i] = pose
    return frames


def dh_forward(q) -> np.ndarray:
    """Pose of the UR3e tool flange (DH frame 6) in the base frame, 4x4.

    q: joint angles (rad), shape (6,).  Translation part in m.
    """
    return dh_frames(q)[-1]
