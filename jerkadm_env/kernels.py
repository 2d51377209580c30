"""Compiled twins (numba) of the tick's numerical work.

Each function here mirrors a numpy reference elsewhere in the package,
operation for operation in the same order, so that the two agree to the
last few ulps (the tests hold them to 1e-12):

- :func:`controller_step`: :func:`jerkadm_env.controller.step_reference`,
  eq. (24), on the plain state and coefficient arrays of
  :class:`jerkadm_env.controller.JerkLimitedAdmittance`.

Everything is compiled with ``nogil=True`` (threads can run robots side by
side) and ``cache=True`` (the machine code is kept in ``__pycache__``: the
first use on a machine compiles, later processes load it).
"""

from __future__ import annotations

import numba
import numpy as np

from .controller import (
    C_AOFF,
    C_DPD1,
    C_E1,
    C_INV_T3,
    C_J,
    C_JA,
    C_JOFF,
    C_JY,
    C_NEG_INV_T,
    C_T,
    C_U,
    C_V1,
    C_VA,
    C_VOFF,
    C_VV,
    S_A,
    S_APREV,
    S_DPD,
    S_HI,
    S_JERK,
    S_JSTAR,
    S_LO,
    S_PD,
    S_Q,
    S_V,
    S_VPREV,
    STEP_NONFINITE,
)

__all__ = ["controller_step", "flat_input", "plant_schedule", "plant_advance", "run_window"]

_LINEAR = 2
_PROPOSED = 0


@numba.njit(nogil=True, cache=True)
def _jstar(state, c, i, f, pd, fd):
    """j*_k of (24a)-(24b) for element i, rad/s^3 (the reference's order of operations)."""
    q1 = state[S_Q, i]
    pd1 = state[S_PD, i]
    a1 = state[S_A, i]
    u = f + fd
    dpd = pd - pd1
    neg_a1_t = a1 * c[C_NEG_INV_T, i]
    js = c[C_E1, i] * (q1 - pd1)
    js += dpd * c[C_INV_T3, i]
    js += state[S_DPD, i]
    js += c[C_U, i] * u
    js += c[C_V1, i] * state[S_V, i]
    js += neg_a1_t
    return js, dpd, neg_a1_t


@numba.njit(nogil=True, cache=True)
def controller_step(state, coeffs, variant, f, pd, fd):
    """Eq. (24) on flat arrays: the compiled twin of ``step_reference``.

    Args:
        state: (N_STATE, n) float64, updated in place.
        coeffs: (N_COEFFS, n) float64.
        variant: 0 proposed (cP), 1 simple (cN), 2 linear.
        f, pd, fd: (m,) float64 with m = 1, the joint count or n; element i
            uses index i % m (a scalar, a per-joint vector, or one value per
            element). Nm, rad, Nm.

    Returns:
        the number of elements whose L_k was empty, or STEP_NONFINITE
        (the state is then untouched).
    """
    n = state.shape[1]
    mf, mp, md = f.shape[0], pd.shape[0], fd.shape[0]
    for i in range(n):
        js, _, _ = _jstar(state, coeffs, i, f[i % mf], pd[i % mp], fd[i % md])
        if not np.isfinite(js):
            return STEP_NONFINITE
    c = coeffs
    n_empty = 0
    for i in range(n):
        js, dpd, neg_a1_t = _jstar(state, c, i, f[i % mf], pd[i % mp], fd[i % md])
        v1 = state[S_V, i]
        a1 = state[S_A, i]
        if variant == _LINEAR:
            j = js
            lo = -np.inf
            hi = np.inf
        else:
            base_v = c[C_VV, i] * v1
            base_v += c[C_VA, i] * a1
            vb = base_v - c[C_VOFF, i]
            vt = base_v + c[C_VOFF, i]
            ab = neg_a1_t - c[C_AOFF, i]
            at = neg_a1_t + c[C_AOFF, i]
            if variant == _PROPOSED:
                base_j = c[C_JA, i] * a1
                jb = min(max(base_j - c[C_JOFF, i], -c[C_J, i]), -c[C_JY, i])
                jt = min(max(base_j + c[C_JOFF, i], c[C_JY, i]), c[C_J, i])
            else:
                jb = -c[C_J, i]
                jt = c[C_J, i]
            lo = max(max(vb, ab), jb)
            hi = min(min(vt, at), jt)
            if lo > hi:
                # the documented priority: acceleration, then velocity, then jerk
                n_empty += 1
                lo, hi = ab, at
                lo, hi = _narrow(lo, hi, vb, vt)
                lo, hi = _narrow(lo, hi, jb, jt)
            j = min(max(js, lo), hi)
        T = c[C_T, i]
        a = j * T + a1
        v = a * T + v1
        q = v * T + state[S_Q, i]
        state[S_VPREV, i] = v1
        state[S_APREV, i] = a1
        state[S_Q, i] = q
        state[S_V, i] = v
        state[S_A, i] = a
        state[S_PD, i] = state[S_PD, i] + dpd
        state[S_DPD, i] = c[C_DPD1, i] * dpd
        state[S_JERK, i] = j
        state[S_JSTAR, i] = js
        state[S_LO, i] = lo
        state[S_HI, i] = hi
    return n_empty


@numba.njit(nogil=True, cache=True)
def _narrow(lo, hi, lo_n, hi_n):
    """One step of the priority intersection (controller._intersect_by_priority)."""
    new_lo = max(lo, lo_n)
    new_hi = min(hi, hi_n)
    if new_lo > new_hi:
        nearest = hi if lo_n > hi else lo
        return nearest, nearest
    return new_lo, new_hi


def flat_input(x, shape: tuple[int, ...], size: int) -> np.ndarray:
    """``x`` as a flat float64 array that ``controller_step`` indexes with i % len."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0 or arr.shape == shape or arr.shape == shape[-1:]:
        return arr.reshape(-1)
    try:
        return np.ascontiguousarray(np.broadcast_to(arr, shape)).reshape(size)
    except ValueError:
        raise ValueError(f"inputs of shape {arr.shape} do not match the state shape {shape}") from None


# =============================================================================
# The UR e-series plant's bookkeeping (robot.URPlant): speedJ's deadtime line,
# the A*-limited target velocity, the servo's slow integral, the limit checks.
# The physics itself is MuJoCo's mj_step, called through ctypes on the
# addresses of the model and data (the same C function the Python bindings
# call), so that a whole control period, or a whole window of them, runs
# without returning to Python.
# =============================================================================
import glob  # noqa: E402
import os  # noqa: E402

import mujoco  # noqa: E402


def _load_mj_step():
    """``mj_step(const mjModel*, mjData*)`` of the libmujoco the bindings loaded, as an
    external symbol: compiled code calls it by name (so it can be cached) after the
    library's symbols are made visible to numba's linker."""
    import llvmlite.binding

    here = os.path.dirname(mujoco.__file__)
    libs = [
        p
        for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll")
        for p in sorted(glob.glob(os.path.join(here, pattern)))
    ]
    if not libs:
        raise ImportError(f"libmujoco not found beside {mujoco.__file__}")
    llvmlite.binding.load_library_permanently(libs[0])
    # pointers travel as integers (the addresses of MjModel and MjData); same ABI on every platform
    return numba.types.ExternalFunction("mj_step", numba.types.void(numba.types.intp, numba.types.intp))


_mj_step = _load_mj_step()

# Integer plant state (istate), one int64 array per plant.
I_SUBSTEP = 0  # physics steps since reset
I_TICK = 1  # control periods since reset
I_SCHED_TICK = 2  # control tick of the latest internal schedule
I_STOPPED = 3  # 1 after a protective stop
I_OVERLOADING = 4  # 1 while a torque sits at its limit
I_HEAD = 5  # deadtime ring: index of the oldest entry
I_COUNT = 6  # deadtime ring: entries not yet in force
I_STOP_KIND = 7  # what stopped the robot (a Status code)
I_STOP_JOINT = 8  # which joint
I_WARNINGS = 9  # MuJoCo's bad-qpos/qvel/qacc warning count at reset
N_ISTATE = 10
# Float plant state (fstate rows, each (6,)).
F_VR = 0  # v_r in force, rad/s
F_SCHED_VR = 1  # v_r of the latest scheduled internal tick, rad/s
F_SCHED_PREV = 2  # ... and of the one before it, rad/s
F_LAST_CMD = 3  # last speedJ velocity, rad/s
F_LAST_STEP = 4  # A* T of the last command, rad/s
F_OVERLOAD = 5  # time at the torque limit, s
F_STOP = 6  # [value, limit, overload time (s), time (s)] of the stop
N_FSTATE = 7
# Float plant configuration (pcfg).
P_T = 0  # control period, s
P_OVERLOAD_TIME = 1  # s
P_STOP_STEP = 2  # stop deceleration * T, rad/s
P_TOL = 3  # relative tolerance of the overload timer
P_TIMESTEP = 4  # physics timestep, s
N_PCFG = 5
# Integer plant configuration (icfg).
IC_NSUB = 0  # physics steps per control period
IC_DEADTIME = 1  # deadtime in physics steps
N_ICFG = 2
# MuJoCo warnings that mean the simulation diverged (mjWARN_BADQPOS, _BADQVEL, _BADQACC).
DIVERGENCE_WARNINGS = (3, 4, 5)

# Status codes shared with jerkadm_env.status.Status.
ST_OK = 0
ST_PROTECTIVE_STOP = 1
ST_DIVERGED = 2
ST_NONFINITE_READING = 3
ST_CONTROLLER = 4
# kinds of protective stop
STOP_SPEED = 1
STOP_TORQUE = 2


@numba.njit(nogil=True, cache=True)
def plant_schedule(istate, fstate, icfg, line_due, line_vr, v, step):
    """One internal-controller tick for the current period's command v (rad/s)
    with |dv_r| <= step (A* T, rad/s): URPlant._schedule."""
    cap = line_due.shape[0]
    tick = istate[I_TICK]
    if istate[I_SCHED_TICK] == tick:
        # a second command in the same period replaces the first
        istate[I_COUNT] -= 1
        for j in range(6):
            fstate[F_SCHED_VR, j] = fstate[F_SCHED_PREV, j]
    slot = (istate[I_HEAD] + istate[I_COUNT]) % cap
    delay = 0 if istate[I_STOPPED] else icfg[IC_DEADTIME]
    line_due[slot] = tick * icfg[IC_NSUB] + delay
    for j in range(6):
        base = fstate[F_SCHED_VR, j]
        dv = min(v[j] - base, step[j])
        dv = max(dv, -step[j])
        vr = base + dv
        line_vr[slot, j] = vr
        fstate[F_SCHED_PREV, j] = base
        fstate[F_SCHED_VR, j] = vr
        fstate[F_LAST_CMD, j] = v[j]
        fstate[F_LAST_STEP, j] = step[j]
    istate[I_COUNT] += 1
    istate[I_SCHED_TICK] = tick


@numba.njit(nogil=True, cache=True)
def plant_advance(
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
    ctrl,
    sensordata,
    limits,
    ki_t,
    actuator_force,
    gravcomp,
    warnings,
):
    """Advance the physics by one control period T: URPlant.advance.

    Returns a status code: ST_OK, ST_PROTECTIVE_STOP (this period's limit
    check stopped the robot) or ST_DIVERGED (MuJoCo flagged a bad state).
    """
    if istate[I_SCHED_TICK] != istate[I_TICK]:
        # no speedJ this period: the internal controller re-applies the last command
        plant_schedule(istate, fstate, icfg, line_due, line_vr, fstate[F_LAST_CMD].copy(), fstate[F_LAST_STEP].copy())
    cap = line_due.shape[0]
    now = istate[I_SUBSTEP]
    end = now + icfg[IC_NSUB]
    while istate[I_COUNT] > 0 and line_due[istate[I_HEAD]] < end:
        head = istate[I_HEAD]
        due = line_due[head]
        while now < due:
            _mj_step(m_ptr, d_ptr)
            now += 1
        for j in range(6):
            vr = line_vr[head, j]
            ctrl[j] = vr  # servo_p_j*: q_ref integrates v_r
            ctrl[6 + j] = vr  # servo_v_j*: the velocity reference
            fstate[F_VR, j] = vr
        istate[I_HEAD] = (head + 1) % cap
        istate[I_COUNT] -= 1
    while now < end:
        _mj_step(m_ptr, d_ptr)
        now += 1
    istate[I_SUBSTEP] = end
    istate[I_TICK] += 1
    bad = 0
    for w in DIVERGENCE_WARNINGS:
        bad += warnings[w]
    if bad > istate[I_WARNINGS]:
        return ST_DIVERGED
    if istate[I_STOPPED]:
        return ST_OK
    for j in range(6):
        ctrl[12 + j] += (qref[j] - qpos[j]) * ki_t[j]  # the ki term, once per period
    flagged = False
    for i in range(12):
        if abs(sensordata[i]) > limits[i]:
            flagged = True
    if istate[I_OVERLOADING] or flagged:
        return _check_limits(
            istate,
            fstate,
            pcfg,
            line_due,
            qpos,
            qvel,
            qref,
            ctrl,
            sensordata,
            limits,
            actuator_force,
            gravcomp,
            end * pcfg[P_TIMESTEP],
        )
    return ST_OK


@numba.njit(nogil=True, cache=True)
def _check_limits(
    istate, fstate, pcfg, line_due, qpos, qvel, qref, ctrl, sensordata, limits, actuator_force, gravcomp, time_now
):
    """The slow path of the limit check: speed limits, overload timers, protective stops."""
    for j in range(6):
        if abs(sensordata[j]) > limits[j]:
            fstate[F_STOP, 0] = abs(sensordata[j])
            fstate[F_STOP, 1] = limits[j]
            _protective_stop(istate, fstate, pcfg, qpos, qvel, qref, ctrl, STOP_SPEED, j, time_now)
            return ST_PROTECTIVE_STOP
    any_sat = False
    first_over = -1
    for j in range(6):
        if abs(sensordata[6 + j]) > limits[6 + j]:
            fstate[F_OVERLOAD, j] += pcfg[P_T]
            any_sat = True
        else:
            fstate[F_OVERLOAD, j] = 0.0
        if first_over < 0 and fstate[F_OVERLOAD, j] >= pcfg[P_OVERLOAD_TIME] - pcfg[P_TOL]:
            first_over = j
    istate[I_OVERLOADING] = 1 if any_sat else 0
    if first_over >= 0:
        j = first_over
        demand = actuator_force[j] + actuator_force[6 + j] + actuator_force[12 + j] + gravcomp[j]
        fstate[F_STOP, 0] = demand
        fstate[F_STOP, 1] = limits[6 + j]
        fstate[F_STOP, 2] = fstate[F_OVERLOAD, j]
        _protective_stop(istate, fstate, pcfg, qpos, qvel, qref, ctrl, STOP_TORQUE, j, time_now)
        return ST_PROTECTIVE_STOP
    return ST_OK


@numba.njit(nogil=True, cache=True)
def _protective_stop(istate, fstate, pcfg, qpos, qvel, qref, ctrl, kind, joint, time_now):
    """Stop as a UR does: brake v_r from the actual motion at the stop deceleration, hold."""
    istate[I_STOPPED] = 1
    istate[I_STOP_KIND] = kind
    istate[I_STOP_JOINT] = joint
    fstate[F_STOP, 3] = time_now
    istate[I_OVERLOADING] = 0
    istate[I_COUNT] = 0
    istate[I_SCHED_TICK] = istate[I_TICK] - 1
    for j in range(6):
        fstate[F_OVERLOAD, j] = 0.0
        qref[j] = qpos[j]  # hold where the robot is
        ctrl[12 + j] = 0.0  # drop the wound-up integral
        vr = qvel[j]  # brake from the actual motion
        ctrl[j] = vr
        ctrl[6 + j] = vr
        fstate[F_VR, j] = vr
        fstate[F_SCHED_VR, j] = vr
        fstate[F_SCHED_PREV, j] = vr
        fstate[F_LAST_CMD, j] = 0.0
        fstate[F_LAST_STEP, j] = pcfg[P_STOP_STEP]


# =============================================================================
# A whole window of control ticks (loop.AdmittanceLoop.tick, repeated) in one call.
# =============================================================================
from .gravity import gravity_torque  # noqa: E402

# Integer window configuration (wcfg).
W_VARIANT = 0  # controller variant code
W_MOCAP = 1  # hand mocap index (-1: no hand)
W_EE_SITE = 2  # ee site id
W_HAND_TENDON = 3  # hand spring tendon id (-1: none)
W_CONTACT_SENSOR = 4  # sensordata index of the tool-pole contact (-1: none)
N_WCFG = 5


@numba.njit(nogil=True, cache=True)
def run_window(n_ticks, plant, hand, est, ctrl, wcfg, joints, pd, fd, accel_step, noise, hand_target, log):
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
        ctrl: (controller state, coefficients, [empty-L_k count]) of JerkLimitedAdmittance.
        wcfg: W_* integers. joints: controlled joint indices.
        pd: (n_ticks, n_c) desired positions, rad. fd: (n_c,) desired force, Nm.
        accel_step: (6,) A* T of speedJ, rad/s. noise: (n_ticks, 6) current noise, A.
        hand_target: (n_ticks, 3) hand positions (m), or (0, 3) to leave the hand.
        log: rows of LOG_FIELDS (bound excepted) plus contact and hand force.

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
    ) = log
    n_c = joints.shape[0]
    variant = wcfg[W_VARIANT]
    mocap = wcfg[W_MOCAP]
    ee = wcfg[W_EE_SITE]
    tendon = wcfg[W_HAND_TENDON]
    contact_sensor = wcfg[W_CONTACT_SENSOR]
    moving_hand = hand_target.shape[0] > 0
    q_s = np.empty(6)
    current = np.empty(6)
    grav = np.empty(6)
    f_c = np.empty(n_c)
    command = np.zeros(6)
    for k in range(n_ticks):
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
        for j in range(6):
            q_s[j] = qpos[j]
            current[j] = tau_view[j] / kt[j]
            if not (np.isfinite(q_s[j]) and np.isfinite(current[j])):
                finite = False
        if not finite:
            return k, ST_NONFINITE_READING
        # --- the force estimate (34): f = dzn(f_g(q_s) - k_c (c + noise))
        gravity_torque(q_s, g_dh, g_mass, g_com, g_vec, grav)
        for j in range(6):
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
        # getTargetQd before the command, as the reference reads it
        head = istate[I_HEAD]
        pending = istate[I_COUNT] > 0 and line_due[head] <= istate[I_SUBSTEP]
        for j in range(6):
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
