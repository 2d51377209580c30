"""The controller's compiled twin (numba): eq. (24) on the plain arrays.

:func:`controller_step` mirrors :func:`jerkadm_env.control.admittance.step_reference`
operation for operation in the same order, on the state and coefficient arrays of
:class:`jerkadm_env.control.JerkLimitedAdmittance`, so that the two agree to the last
few ulps (the tests hold them to 1e-12). It needs numba and numpy only, no MuJoCo;
:mod:`jerkadm_env.control.admittance` imports it only when a controller uses it.

Everything is compiled with ``nogil=True`` (threads can run robots side by
side) and ``cache=True`` (the machine code is kept in ``__pycache__``: the
first use on a machine compiles, later processes load it).
"""

from __future__ import annotations

import numba
import numpy as np

from .layout import (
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

__all__ = ["controller_step", "flat_input", "bound_code", "limiter_rows", "LIMIT_P", "LIMIT_H"]

_LINEAR = 2
_PROPOSED = 0
# Bound codes (jerkadm_env.control.admittance.Bound): the level of each bound; negative for a lower one.
_LEVEL_V = 1
_LEVEL_A = 2
_LEVEL_J = 3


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
        js, dpd, _ = _jstar(state, c, i, f[i % mf], pd[i % mp], fd[i % md])
        v1 = state[S_V, i]
        a1 = state[S_A, i]
        if variant == _LINEAR:
            j = js
            lo = -np.inf
            hi = np.inf
        else:
            vb, vt, ab, at, jb, jt = _bounds(c, i, variant, v1, a1)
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


#: :func:`limiter_rows`' flags: P < A/J - T, H < 1/P (condition (28)).
LIMIT_P, LIMIT_H = 1, 2


@numba.njit(nogil=True, cache=True)
def limiter_rows(V, A, J, P, H, Js, Jy, dt, out):
    """Rows C_VV..C_JY of the coefficients into ``out`` (8, n), and the test of condition (28).

    The compiled twin of :func:`jerkadm_env.control.admittance.limiter_coefficients`, in its
    operations.

    Args:
        V, A, J, P, H, Js, Jy: (m,) the limiter's fields (rad/s, rad/s^2, rad/s^3, s, 1/s,
            rad/s^3, rad/s^3); element i of a row uses index i % m.
        dt: control period T, s.

    Returns:
        0, or the LIMIT_* flags of the parts of (28) that fail somewhere (the rows are written
        either way).
    """
    T = dt
    flags = 0
    for i in range(out.shape[1]):
        v, a, j, p, h, js, jy = (
            V[i % V.shape[0]],
            A[i % A.shape[0]],
            J[i % J.shape[0]],
            P[i % P.shape[0]],
            H[i % H.shape[0]],
            Js[i % Js.shape[0]],
            Jy[i % Jy.shape[0]],
        )
        inv_v = 1.0 / (T * T + p * T)
        inv_h = 1.0 / (1.0 + h * T)
        out[0, i] = -inv_v
        out[1, i] = -(T + p) * inv_v
        out[2, i] = v * inv_v
        out[3, i] = a / T
        out[4, i] = -h * inv_h
        out[5, i] = js * inv_h
        out[6, i] = j
        out[7, i] = jy
        if a / j - T > p:
            flags |= LIMIT_P
        if 1.0 / p > h:
            flags |= LIMIT_H
    return flags


@numba.njit(nogil=True, cache=True)
def _bounds(c, i, variant, v1, a1):
    """(24e)-(24j) for element i: (Vb, Vt, Ab, At, Jb, Jt), rad/s^3.

    In the operations of :func:`jerkadm_env.control.admittance.interval_bounds` (not for the
    linear variant).
    """
    neg_a1_t = a1 * c[C_NEG_INV_T, i]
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
    return vb, vt, ab, at, jb, jt


@numba.njit(nogil=True, cache=True)
def bound_code(c, i, variant, v1, a1, jstar, jerk):
    """The Bound code (int) of one recorded step of element i.

    The compiled twin of :meth:`JerkLimitedAdmittance.classify_bounds` (v1 rad/s and a1 rad/s^2
    before the step, j* and the applied j in rad/s^3, the coefficients ``c`` in force). The
    binding bound is the one equal to the applied jerk; where several are, acceleration wins over
    velocity over jerk.
    """
    if variant == _LINEAR:
        return 0
    vb, vt, ab, at, jb, jt = _bounds(c, i, variant, v1, a1)
    code = 0
    up = jstar < jerk  # a lower bound was active
    down = jstar > jerk  # an upper bound was active
    if up and jerk == jb:
        code = -_LEVEL_J
    if down and jerk == jt:
        code = _LEVEL_J
    if up and jerk == vb:
        code = -_LEVEL_V
    if down and jerk == vt:
        code = _LEVEL_V
    if up and jerk == ab:
        code = -_LEVEL_A
    if down and jerk == at:
        code = _LEVEL_A
    return code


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
