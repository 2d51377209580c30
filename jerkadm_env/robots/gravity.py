"""The gravity model f_g(q) of the force estimate (34), from the robot description.

f_g(q) is the joint torque (Nm) the motors must supply to hold the arm still
at q (rad) against gravity. It is computed here from UR's published
description of the UR3e (:mod:`jerkadm_env.robots.kinematics`: DH parameters, link
masses and centres of mass), not from the simulator, so that the same model
serves the MuJoCo plant and a real robot. A payload on the flange (mass in
kg, centre of mass in m in the flange frame) enters as one more point mass;
without it, a tool on a real flange reads as a push.

For a serial chain with joint j turning about the axis z_j through o_j (the
z axis of DH frame j - 1) and link i's centre of mass at c_i (world)::

    f_g,j(q) = sum_{i >= j} m_i (z_j x (c_i - o_j)) . (-g)

(g the gravity vector, m/s^2). The tests hold it to MuJoCo's inverse dynamics
of the project's MJCF at random poses.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .kinematics import UR3E_DH_A, UR3E_DH_ALPHA, UR3E_DH_D, UR3E_LINK_COMS, UR3E_LINK_MASSES
from .ur3e import N_JOINTS

__all__ = ["GravityModel", "STANDARD_GRAVITY", "gravity_torque"]

#: Standard gravity (m/s^2), MuJoCo's default.
STANDARD_GRAVITY = 9.81


@numba.njit(nogil=True, cache=True)
def gravity_torque(q, dh, masses, coms, g, out):
    """f_g(q) (Nm) into ``out`` (6,).

    Args:
        q: joint angles (6,), rad.
        dh: (6, 3) rows (d m, a m, alpha rad) of standard DH.
        masses: (7,) kg: links 1..6, then the payload.
        coms: (7, 3) m: each centre of mass in its own DH frame (the payload's in frame 6).
        g: (3,) gravity vector in the base frame, m/s^2.
    """
    rot = np.eye(3)
    pos = np.zeros(3)
    axes = np.zeros((N_JOINTS, 3))
    origins = np.zeros((N_JOINTS, 3))
    cw = np.zeros((N_JOINTS + 1, 3))
    new_rot = np.empty((3, 3))
    for i in range(N_JOINTS):
        for r in range(3):
            axes[i, r] = rot[r, 2]
            origins[i, r] = pos[r]
        ct, st = math.cos(q[i]), math.sin(q[i])
        ca, sa = math.cos(dh[i, 2]), math.sin(dh[i, 2])
        # T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i): offset (a ct, a st, d), rotation Rz Rx
        ox, oy, oz = dh[i, 1] * ct, dh[i, 1] * st, dh[i, 0]
        for r in range(3):
            pos[r] += rot[r, 0] * ox + rot[r, 1] * oy + rot[r, 2] * oz
            new_rot[r, 0] = rot[r, 0] * ct + rot[r, 1] * st
            new_rot[r, 1] = -rot[r, 0] * st * ca + rot[r, 1] * ct * ca + rot[r, 2] * sa
            new_rot[r, 2] = rot[r, 0] * st * sa - rot[r, 1] * ct * sa + rot[r, 2] * ca
        rot[:, :] = new_rot
        last = N_JOINTS if i == N_JOINTS - 1 else i  # the payload rides on frame 6
        for link in range(i, last + 1):
            for r in range(3):
                cw[link, r] = pos[r] + rot[r, 0] * coms[link, 0] + rot[r, 1] * coms[link, 1] + rot[r, 2] * coms[link, 2]
    for j in range(N_JOINTS):
        zx, zy, zz = axes[j, 0], axes[j, 1], axes[j, 2]
        tau = 0.0
        for i in range(j, N_JOINTS + 1):
            rx = cw[i, 0] - origins[j, 0]
            ry = cw[i, 1] - origins[j, 1]
            rz = cw[i, 2] - origins[j, 2]
            # (z x r) . g
            tau -= masses[i] * ((zy * rz - zz * ry) * g[0] + (zz * rx - zx * rz) * g[1] + (zx * ry - zy * rx) * g[2])
        out[j] = tau


class GravityModel:
    """f_g(q) of a UR arm from its description (default: the UR3e), with a payload.

    Args:
        payload_mass: kg on the flange (>= 0).
        payload_com: its centre of mass in the flange frame (DH frame 6), m.
        dh_d, dh_a, dh_alpha: standard DH (m, m, rad), default UR3e.
        link_masses: kg of links 1..6.
        link_coms: (6, 3) m, each in its own DH frame.
        gravity: magnitude, m/s^2, along -z of the base frame.
    """

    def __init__(
        self,
        payload_mass: float = 0.0,
        payload_com=(0.0, 0.0, 0.0),
        *,
        dh_d=UR3E_DH_D,
        dh_a=UR3E_DH_A,
        dh_alpha=UR3E_DH_ALPHA,
        link_masses=UR3E_LINK_MASSES,
        link_coms=UR3E_LINK_COMS,
        gravity: float = STANDARD_GRAVITY,
    ) -> None:
        com = np.asarray(payload_com, dtype=np.float64)
        if not (math.isfinite(payload_mass) and payload_mass >= 0.0):
            raise ValueError(f"payload_mass must be finite and >= 0 kg, got {payload_mass!r}")
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise ValueError(f"payload_com must be a finite (3,) position in m, got {payload_com!r}")
        self.dh = np.ascontiguousarray(np.stack([dh_d, dh_a, dh_alpha], axis=1), dtype=np.float64)
        self.masses = np.append(np.asarray(link_masses, dtype=np.float64), float(payload_mass))
        self.coms = np.ascontiguousarray(np.vstack([link_coms, com]), dtype=np.float64)
        self.g = np.array([0.0, 0.0, -float(gravity)])
        if self.dh.shape != (N_JOINTS, 3) or self.coms.shape != (N_JOINTS + 1, 3) or np.any(self.masses < 0):
            raise ValueError("the description needs 6 DH rows, 6 link masses (>= 0 kg) and 6 centres of mass")
        self.payload_mass, self.payload_com = float(payload_mass), com

    def torque(self, q) -> np.ndarray:
        """f_g(q), Nm, shape (6,), for joint angles q (rad, shape (6,))."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (N_JOINTS,):
            raise ValueError(f"q must have shape ({N_JOINTS},), got {q.shape}")
        out = np.empty(N_JOINTS)
        gravity_torque(q, self.dh, self.masses, self.coms, self.g, out)
        return out

    __call__ = torque
