"""A whole window of control ticks (:meth:`AdmittanceLoop.tick`, repeated) in one compiled call.

:func:`run_window` does what :class:`jerkadm_env.loop.AdmittanceLoop` does over the
simulated plant's protocol, tick by tick in the same order and arithmetic, with the
controller's and the plant's compiled twins (:mod:`jerkadm_env.control.compiled`,
:mod:`jerkadm_env.robots.sim.kernels`); it holds no GIL.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.compiled import bound_code, controller_step
from ..control.layout import C_VV, N_COEFFS, S_A, S_APREV, S_JERK, S_JSTAR, S_Q, S_V, S_VPREV
from ..robots.gravity import gravity_torque
from ..robots.sim.kernels import (
    F_VR,
    I_COUNT,
    I_HEAD,
    I_STOPPED,
    I_SUBSTEP,
    ST_CONTROLLER,
    ST_DIVERGED,
    ST_NONFINITE_READING,
    ST_OK,
    ST_PROTECTIVE_STOP,
    plant_advance,
    plant_schedule,
)
from ..robots.ur3e import N_JOINTS

__all__ = ["run_window", "N_WCFG"]
# =============================================================================
# A whole window of control ticks (loop.AdmittanceLoop.tick, repeated) in one call.
# =============================================================================

# Integer window configuration (wcfg).
W_VARIANT = 0  # controller variant code
W_MOCAP = 1  # hand mocap index (-1: no hand)
W_EE_SITE = 2  # ee site id
W_HAND_TENDON = 3  # hand spring tendon id (-1: none)
W_CONTACT_SENSOR = 4  # sensordata index of the tool-pole contact (-1: none)
N_WCFG = 5


@numba.njit(nogil=True, cache=True)
def run_window(n_ticks, plant, hand, est, ctrl, wcfg, joints, pd, fd, accel_step, noise, hand_target, log, switch):
    """``n_ticks`` control ticks of the admittance loop on the MuJoCo plant.

    The same steps, in the same order and arithmetic, as
    :meth:`jerkadm_env.loop.AdmittanceLoop.tick` over :class:`~jerkadm_env.robot.URPlant`
    with the world updates of :class:`~jerkadm_env.scenarios.Experiment`:
    move the hand, record the hand force and the contact; read q_s and c;
    the force estimate (34); the controller step (24); v = (q_k - q_{k-1})/T
    to speedJ; stop if the robot is protectively stopped; advance T.

    Args (tuples of arrays):
        plant: :meth:`URPlant.kernel_arrays`.
        hand: (mocap_pos, site_xpos, ten_velocity, [k N/m, d N s/m]).
        est: (motor torque view (Nm), k_c (Nm/A), F (Nm), gravity scale,
            GravityModel's dh, masses, coms, g).
        ctrl: (controller state, coefficients, [empty-L_k count, switched]) of JerkLimitedAdmittance.
        wcfg: W_* integers. joints: controlled joint indices.
        pd: (n_ticks, n_c) desired positions, rad. fd: (n_c,) desired force, Nm.
        accel_step: (6,) A* T of speedJ, rad/s. noise: (n_ticks, 6) current noise, A.
        hand_target: (n_ticks, 3) hand positions (m), or (0, 3) to leave the hand.
        log: rows of LOG_FIELDS (bound excepted) plus contact, hand force and the Bound codes.
        switch: (tick, limiter rows C_VV..C_JY (N_COEFFS - C_VV, n_c or 1)): before that tick of the
            window (-1: none) the limiter rows of the coefficients become the new ones (the
            decision that takes effect mid-window), and ``counters[1]`` is set to 1. The Bound
            code of each tick is classified with the limiter in force at that tick, as
            :meth:`JerkLimitedAdmittance.classify_bounds` does.

    Returns:
        (ticks completed, status code).
    """
    (
        m_ptr,
        d_ptr,
        istate,
        fstate,
        icfg,
        pcfg,
        line_due,
        line_vr,
        qpos,
        qvel,
        qref,
        ctrl_arr,
        sensordata,
        limits,
        ki_t,
        actuator_force,
        gravcomp,
        warnings,
    ) = plant
    mocap_pos, site_xpos, ten_velocity, hand_kd = hand
    tau_view, kt, deadzone, gscale, g_dh, g_mass, g_com, g_vec = est
    cstate, ccoeffs, counters = ctrl
    (
        log_pd,
        log_q_cmd,
        log_v_cmd,
        log_a_cmd,
        log_j_cmd,
        log_j_star,
        log_f,
        log_q,
        log_qd,
        log_target_qd,
        log_tau,
        log_contact,
        log_hand_force,
        log_bound,
    ) = log
    switch_tick, new_rows = switch
    n_c = joints.shape[0]
    variant = wcfg[W_VARIANT]
    mocap = wcfg[W_MOCAP]
    ee = wcfg[W_EE_SITE]
    tendon = wcfg[W_HAND_TENDON]
    contact_sensor = wcfg[W_CONTACT_SENSOR]
    moving_hand = hand_target.shape[0] > 0
    q_s = np.empty(N_JOINTS)
    current = np.empty(N_JOINTS)
    grav = np.empty(N_JOINTS)
    f_c = np.empty(n_c)
    command = np.zeros(N_JOINTS)
    for k in range(n_ticks):
        if k == switch_tick:
            width = new_rows.shape[1]  # n_c, or 1 for one setting of every joint
            for r in range(N_COEFFS - C_VV):
                for c in range(n_c):
                    ccoeffs[C_VV + r, c] = new_rows[r, c % width]
            counters[1] = 1
        # --- the world, before the tick
        if moving_hand:
            for r in range(3):
                mocap_pos[mocap, r] = hand_target[k, r]
        if tendon >= 0:
            dx = mocap_pos[mocap, 0] - site_xpos[ee, 0]
            dy = mocap_pos[mocap, 1] - site_xpos[ee, 1]
            dz = mocap_pos[mocap, 2] - site_xpos[ee, 2]
            length = np.sqrt(dx * dx + dy * dy + dz * dz)
            if length == 0.0:
                for r in range(3):
                    log_hand_force[k, r] = 0.0
            else:
                tension = hand_kd[0] * length + hand_kd[1] * ten_velocity[tendon]
                log_hand_force[k, 0] = tension * dx / length
                log_hand_force[k, 1] = tension * dy / length
                log_hand_force[k, 2] = tension * dz / length
        if contact_sensor >= 0:
            log_contact[k] = sensordata[contact_sensor] > 0.0
        # --- read the robot: getActualQ, getActualCurrent
        finite = True
        for j in range(N_JOINTS):
            q_s[j] = qpos[j]
            current[j] = tau_view[j] / kt[j]
            if not (np.isfinite(q_s[j]) and np.isfinite(current[j])):
                finite = False
        if not finite:
            return k, ST_NONFINITE_READING
        # --- the force estimate (34): f = dzn(f_g(q_s) - k_c (c + noise))
        gravity_torque(q_s, g_dh, g_mass, g_com, g_vec, grav)
        for j in range(N_JOINTS):
            tau_m = kt[j] * (current[j] + noise[k, j])
            log_tau[k, j] = tau_m
            raw = grav[j] * gscale[j]
            raw -= tau_m
            f_all = raw - min(max(raw, -deadzone[j]), deadzone[j])
            for c in range(n_c):
                if joints[c] == j:
                    f_c[c] = f_all
        # --- the controller (24)
        n_empty = controller_step(cstate, ccoeffs, variant, f_c, pd[k], fd)
        if n_empty < 0:
            return k, ST_CONTROLLER
        counters[0] += n_empty
        for c in range(n_c):
            command[joints[c]] = cstate[S_V, c]
            log_pd[k, c] = pd[k, c]
            log_q_cmd[k, c] = cstate[S_Q, c]
            log_v_cmd[k, c] = cstate[S_V, c]
            log_a_cmd[k, c] = cstate[S_A, c]
            log_j_cmd[k, c] = cstate[S_JERK, c]
            log_j_star[k, c] = cstate[S_JSTAR, c]
            log_f[k, c] = f_c[c]
            log_bound[k, c] = bound_code(
                ccoeffs, c, variant, cstate[S_VPREV, c], cstate[S_APREV, c], cstate[S_JSTAR, c], cstate[S_JERK, c]
            )
        # getTargetQd before the command, as the reference reads it
        head = istate[I_HEAD]
        pending = istate[I_COUNT] > 0 and line_due[head] <= istate[I_SUBSTEP]
        for j in range(N_JOINTS):
            log_q[k, j] = q_s[j]
            log_qd[k, j] = qvel[j]
            log_target_qd[k, j] = line_vr[head, j] if pending else fstate[F_VR, j]
        # --- speedJ (ignored while protectively stopped), then stop or advance
        if istate[I_STOPPED]:
            return k, ST_PROTECTIVE_STOP
        plant_schedule(istate, fstate, icfg, line_due, line_vr, command, accel_step)
        code = plant_advance(*plant)
        if code == ST_DIVERGED:
            return k + 1, ST_DIVERGED
    return n_ticks, ST_OK
