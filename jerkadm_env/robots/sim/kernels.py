"""Compiled twins (numba) of the simulated UR e-series plant's bookkeeping.

Each function mirrors :class:`jerkadm_env.robots.sim.plant.URPlant`'s numpy path,
operation for operation in the same order, so that the two agree to the last few
ulps (the tests hold them to 1e-12). Everything is compiled with ``nogil=True``
(threads can run robots side by side) and ``cache=True`` (the machine code is kept
in ``__pycache__``: the first use on a machine compiles, later processes load it).
"""

from __future__ import annotations

import glob
import os

import mujoco
import numba

from ...control.status import Status
from ..ur3e import N_JOINTS

__all__ = ["plant_schedule", "plant_advance"]

# =============================================================================
# The UR e-series plant's bookkeeping (robot.URPlant): speedJ's deadtime line,
# the A*-limited target velocity, the servo's slow integral, the limit checks.
# The physics itself is MuJoCo's mj_step, called through ctypes on the
# addresses of the model and data (the same C function the Python bindings
# call), so that a whole control period, or a whole window of them, runs
# without returning to Python.
# =============================================================================


def _load_mj_step():
    """``mj_step(const mjModel*, mjData*)`` of the libmujoco the bindings loaded, as an external symbol.

    Compiled code calls it by name (so it can be cached) after the
    library's symbols are made visible to numba's linker.
    """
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
ST_OK = int(Status.OK)
ST_PROTECTIVE_STOP = int(Status.PROTECTIVE_STOP)
ST_DIVERGED = int(Status.DIVERGED)
ST_NONFINITE_READING = int(Status.NONFINITE_READING)
ST_CONTROLLER = int(Status.CONTROLLER_ERROR)
# kinds of protective stop
STOP_SPEED = 1
STOP_TORQUE = 2


@numba.njit(nogil=True, cache=True)
def plant_schedule(istate, fstate, icfg, line_due, line_vr, v, step):
    """One internal-controller tick for the current period's command v (rad/s).

    With |dv_r| <= step (A* T, rad/s): URPlant._schedule.
    """
    cap = line_due.shape[0]
    tick = istate[I_TICK]
    if istate[I_SCHED_TICK] == tick:
        # a second command in the same period replaces the first
        istate[I_COUNT] -= 1
        for j in range(N_JOINTS):
            fstate[F_SCHED_VR, j] = fstate[F_SCHED_PREV, j]
    slot = (istate[I_HEAD] + istate[I_COUNT]) % cap
    delay = 0 if istate[I_STOPPED] else icfg[IC_DEADTIME]
    line_due[slot] = tick * icfg[IC_NSUB] + delay
    for j in range(N_JOINTS):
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
        for j in range(N_JOINTS):
            vr = line_vr[head, j]
            ctrl[j] = vr  # servo_p_j*: q_ref integrates v_r
            ctrl[N_JOINTS + j] = vr  # servo_v_j*: the velocity reference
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
    for j in range(N_JOINTS):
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
    for j in range(N_JOINTS):
        if abs(sensordata[j]) > limits[j]:
            fstate[F_STOP, 0] = abs(sensordata[j])
            fstate[F_STOP, 1] = limits[j]
            _protective_stop(istate, fstate, pcfg, qpos, qvel, qref, ctrl, STOP_SPEED, j, time_now)
            return ST_PROTECTIVE_STOP
    any_sat = False
    first_over = -1
    for j in range(N_JOINTS):
        if abs(sensordata[N_JOINTS + j]) > limits[N_JOINTS + j]:
            fstate[F_OVERLOAD, j] += pcfg[P_T]
            any_sat = True
        else:
            fstate[F_OVERLOAD, j] = 0.0
        if first_over < 0 and fstate[F_OVERLOAD, j] >= pcfg[P_OVERLOAD_TIME] - pcfg[P_TOL]:
            first_over = j
    istate[I_OVERLOADING] = 1 if any_sat else 0
    if first_over >= 0:
        j = first_over
        demand = actuator_force[j] + actuator_force[N_JOINTS + j] + actuator_force[2 * N_JOINTS + j] + gravcomp[j]
        fstate[F_STOP, 0] = demand
        fstate[F_STOP, 1] = limits[N_JOINTS + j]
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
    for j in range(N_JOINTS):
        fstate[F_OVERLOAD, j] = 0.0
        qref[j] = qpos[j]  # hold where the robot is
        ctrl[12 + j] = 0.0  # drop the wound-up integral
        vr = qvel[j]  # brake from the actual motion
        ctrl[j] = vr
        ctrl[N_JOINTS + j] = vr
        fstate[F_VR, j] = vr
        fstate[F_SCHED_VR, j] = vr
        fstate[F_SCHED_PREV, j] = vr
        fstate[F_LAST_CMD, j] = 0.0
        fstate[F_LAST_STEP, j] = pcfg[P_STOP_STEP]
