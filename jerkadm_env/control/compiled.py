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

__all__ = ["controller_step", "flat_input"]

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
