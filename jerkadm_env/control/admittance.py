"""The jerk-limited admittance controller of Mae and Kikuuwe, eq. (24).

Pure numpy; no MuJoCo. One :class:`JerkLimitedAdmittance` steps any number of
independent controllers at once: arrays have shape ``(..., n_dof)``, batch
dimensions first, and every step is a fixed sequence of vectorised numpy
operations (no Python loop over joints, no iteration).

Units (joint space, as in the paper's Table 1): positions in rad, velocities
in rad/s, accelerations in rad/s^2, jerks in rad/s^3, forces (joint torques)
in Nm, times in s. ``M`` is in kg m^2 (= Nm s^2/rad), ``B`` in Nm s/rad, ``K``
in Nm/rad.

Variants
--------
``"proposed"`` (the paper's cP)
    Algorithm (24a)-(24m): the linear proxy (24a) followed by the projection
    of the jerk onto L_k (24k), the intersection of the velocity (24e, f),
    acceleration (24g, h) and acceleration-dependent jerk (24i, j) intervals.
``"simple"`` (the paper's cN)
    The same algorithm with the constant jerk interval J = [-J, J].
``"linear"``
    (24a) alone: q_k = q*_k, no limits; the implicit-Euler discretisation of
    the plain admittance (5).

Where L_k is empty
------------------
Condition (28) keeps L_k non-empty only while the previous state lies in the
region (8) (ERRATA item 8). After :meth:`JerkLimitedAdmittance.set_limiter`
mid-motion it can be empty. The controller then keeps a finite command by a
fixed priority: it intersects the acceleration interval (24g, h) first, then
the velocity interval (24e, f), then the jerk interval (24i, j); an interval
that would empty the intersection is replaced by its nearest point in the
intersection so far. The result is the feasible jerk nearest to j*_k among
those that keep acceleration and velocity safety first and violate the jerk
bound least. Such events are counted in
:attr:`JerkLimitedAdmittance.empty_set_count`. With a non-empty L_k the rule
is exactly (24k)-(24l).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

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
    N_COEFFS,
    N_STATE,
    N_TALLY,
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
    TALLY_EMPTY,
    TALLY_STEPS,
    VARIANT_CODES,
)
from .params import (
    VARIANTS,
    AdmittanceParams,
    ArrayLike,
    DeferredLimiter,
    LimiterParams,
    LimiterSlot,
    Variant,
    check_condition_28,
)

#: Backends of :class:`JerkLimitedAdmittance`: the numpy reference and its compiled twin.
BACKENDS = ("numpy", "compiled")


def default_backend() -> str:
    """``"compiled"`` when numba imports (the fast path), ``"numpy"`` (the reference) otherwise."""
    try:
        from . import compiled  # noqa: F401
    except ImportError:
        return "numpy"
    return "compiled"


__all__ = [
    "AdmittanceParams",
    "LimiterParams",
    "Bound",
    "VARIANTS",
    "check_condition_28",
    "JerkLimitedAdmittance",
    "IdealAdmittance",
    "step_reference",
    "admittance_coefficients",
    "limiter_coefficients",
    "N_STATE",
    "N_COEFFS",
    "VARIANT_CODES",
]


class Bound(enum.IntEnum):
    """Which bound of L_k was active for a joint in the last step.

    Negative values are lower bounds, positive values upper bounds.
    """

    JERK_LOWER = -3
    ACCELERATION_LOWER = -2
    VELOCITY_LOWER = -1
    NONE = 0
    VELOCITY_UPPER = 1
    ACCELERATION_UPPER = 2
    JERK_UPPER = 3


def admittance_coefficients(adm: AdmittanceParams, dt: float, shape: tuple[int, ...]) -> np.ndarray:
    """Rows C_DPD1..C_T of the coefficient array for (24a)-(24b), broadcast to ``shape``.

    (24a)-(24b), rewritten with q_{k-2} = q_{k-1} - T v_{k-1} and
    q_{k-3} = q_{k-1} - 2 T v_{k-1} + T^2 a_{k-1} (same values, fewer
    cancellations)::

        j* = [(pd - pd1) - c2 (pd1 - pd2) + kq (q1 - pd1) + c3 (f + fd)] / T^3
             + (c2 - 1) v1 / T^2 - a1 / T

    with den = M + B T + K T^2, c2 = M/den, c3 = T^2/den, kq = -K T^2/den.
    """
    T = float(dt)
    den = adm.M + adm.B * T + adm.K * T * T
    inv_t3 = 1.0 / T**3
    c2 = adm.M / den
    rows = (
        -c2 * inv_t3,
        -adm.K * T * T / den * inv_t3,
        T * T / den * inv_t3,
        (c2 - 1.0) / (T * T),
        inv_t3,
        -1.0 / T,
        T,
    )
    return _rows_array(rows, shape)


def _rows_array(rows: tuple, shape: tuple[int, ...]) -> np.ndarray:
    """``rows`` (scalars or arrays that broadcast to ``shape``) as one float64 array (len(rows),) + shape."""
    out = np.empty((len(rows),) + tuple(shape))
    for i, r in enumerate(rows):
        out[i] = r
    return out


def limiter_coefficients(limiter: LimiterParams, dt: float, shape: tuple[int, ...]) -> np.ndarray:
    """Rows C_VV..C_JY of the coefficient array for (24e)-(24j), broadcast to ``shape``.

    (24e, f): Vb/Vt = base_v -+ V/(T^2 + PT), base_v = -(v1 + (T + P) a1)/(T^2 + PT);
    (24g, h): Ab/At = -a1/T -+ A/T;
    (24i, j): proj_[-J,-Jy](base_j - Js'), proj_[Jy,J](base_j + Js'),
    base_j = -H a1/(1 + HT), Js' = Js/(1 + HT).
    """
    T = float(dt)
    inv_v = 1.0 / (T * T + limiter.P * T)
    inv_h = 1.0 / (1.0 + limiter.H * T)
    rows = (
        -inv_v,
        -(T + limiter.P) * inv_v,
        limiter.V * inv_v,
        limiter.A / T,
        -limiter.H * inv_h,
        limiter.Js * inv_h,
        limiter.J,
        limiter.Jy,
    )
    return _rows_array(rows, shape)


def step_reference(state: np.ndarray, coeffs: np.ndarray, variant: int, f, pd, fd, out: np.ndarray) -> int:
    """One step of eq. (24) on plain arrays: the numpy reference kernel.

    Args:
        state: (N_STATE, ..., n_dof) rows S_Q..S_APREV before the step.
        coeffs: (N_COEFFS, ..., n_dof) from :func:`admittance_coefficients`
            and :func:`limiter_coefficients`.
        variant: a code of ``VARIANT_CODES``.
        f, pd, fd: force f_k (Nm), desired position p_{d,k} (rad) and desired
            force f_{d,k} (Nm), broadcast against the state shape.
        out: where the new state goes (may be ``state`` itself).

    Returns:
        the number of joints whose L_k was empty (>= 0; the documented
        priority rule then applied), or ``STEP_NONFINITE`` when an input or
        the command was not finite; ``out`` is then not written.
    """
    c = coeffs
    q1, v1, a1, pd1 = state[S_Q], state[S_V], state[S_A], state[S_PD]
    u = np.add(f, fd)
    dpd = np.subtract(pd, pd1)  # p_{d,k} - p_{d,k-1}, rad
    neg_a1_t = a1 * c[C_NEG_INV_T]  # -a1/T, rad/s^3; also base of (24g, h)
    jstar = c[C_E1] * (q1 - pd1)
    jstar += dpd * c[C_INV_T3]
    jstar += state[S_DPD]
    jstar += c[C_U] * u
    jstar += c[C_V1] * v1
    jstar += neg_a1_t
    if not np.isfinite(jstar).all():
        return STEP_NONFINITE
    if jstar.shape != q1.shape:
        raise ValueError(f"inputs of shape {jstar.shape} do not match the state shape {q1.shape}")
    n_empty = 0
    if variant == VARIANT_CODES["linear"]:
        j, lo, hi = jstar, np.full(q1.shape, -np.inf), np.full(q1.shape, np.inf)
    else:
        vb, vt, ab, at, jb, jt = interval_bounds(c, variant, v1, a1, neg_a1_t)
        lo = np.maximum(vb, ab)
        np.maximum(lo, jb, out=lo)
        hi = np.minimum(vt, at)
        np.minimum(hi, jt, out=hi)
        empty = lo > hi
        if empty.any():
            n_empty = int(np.count_nonzero(empty))
            lo, hi = _intersect_by_priority(((ab, at), (vb, vt), (jb, jt)))
        j = np.maximum(jstar, lo)
        np.minimum(j, hi, out=j)
    a = j * c[C_T]
    a += a1
    v = a * c[C_T]
    v += v1
    q = v * c[C_T]
    q += q1
    pd_new = pd1 + dpd  # p_{d,k}, to 1 ulp, in the state shape
    out[S_VPREV], out[S_APREV] = v1, a1
    out[S_Q], out[S_V], out[S_A], out[S_PD] = q, v, a, pd_new
    out[S_DPD] = c[C_DPD1] * dpd
    out[S_JERK], out[S_JSTAR], out[S_LO], out[S_HI] = j, jstar, lo, hi
    return n_empty


def interval_bounds(c: np.ndarray, variant: int, v1, a1, base_a=None):
    """(24e)-(24j): the bounds (Vb, Vt, Ab, At, Jb, Jt) of L_k, rad/s^3.

    They follow from v_{k-1} (rad/s) and a_{k-1} (rad/s^2) with the coefficient rows ``c``.
    """
    if base_a is None:
        base_a = a1 * c[C_NEG_INV_T]
    base_v = c[C_VV] * v1
    base_v += c[C_VA] * a1
    vb = base_v - c[C_VOFF]
    vt = base_v + c[C_VOFF]
    ab = base_a - c[C_AOFF]
    at = base_a + c[C_AOFF]
    if variant == VARIANT_CODES["proposed"]:
        base_j = c[C_JA] * a1
        jb = base_j - c[C_JOFF]
        np.maximum(jb, -c[C_J], out=jb)
        np.minimum(jb, -c[C_JY], out=jb)
        jt = base_j + c[C_JOFF]
        np.maximum(jt, c[C_JY], out=jt)
        np.minimum(jt, c[C_J], out=jt)
    else:
        jb, jt = np.broadcast_to(-c[C_J], np.shape(base_v)), np.broadcast_to(c[C_J], np.shape(base_v))
    return vb, vt, ab, at, jb, jt


class JerkLimitedAdmittance:
    """Admittance controller with the jerk limiter of eq. (24).

    A thin wrapper around one pure kernel: the state and the coefficients
    that :meth:`set_limiter` derives are plain arrays (``state``, shape
    ``(N_STATE, ..., n_dof)``; ``coeffs``, ``(N_COEFFS, ..., n_dof)``), and
    every step is ``step(state, coeffs, variant, f, pd, fd, out) -> status``:
    :func:`step_reference` (numpy) or its compiled twin
    :func:`jerkadm_env.control.compiled.controller_step` (numba), which the tests hold
    to the reference to 1e-12.

    Args:
        admittance: M, B, K of (5).
        limiter: V, A, J, P, H, Js, Jy of (7); ignored by ``"linear"``.
        dt: control period T, s (0.002 on a UR e-series).
        n_dof: number of joints (last axis of every array).
        variant: ``"proposed"`` (cP), ``"simple"`` (cN) or ``"linear"``.
        batch_shape: leading batch dimensions of the state (default none);
            :meth:`reset` with a ``q0`` of another shape changes it.
        enforce_condition_28: check (28) on construction and in
            :meth:`set_limiter` (default). Turning it off is for studying what
            breaking (28) does; the controller stays finite (see module doc).
        backend: ``"compiled"`` (numba; the same numbers to 1e-12, a fraction
            of the time per step) or ``"numpy"`` (the reference). None (the
            default): compiled when numba imports, the reference otherwise.

    The controller starts at rest at q = 0; call :meth:`reset` to place it.

    Example:
        >>> ctrl = JerkLimitedAdmittance(AdmittanceParams.table1(), LimiterParams.table1(), 0.002)
        >>> ctrl.reset(0.0)
        >>> q = ctrl.step(f=2.0, pd=0.0)   # Nm in, rad out
    """

    #: the kernel's state, (N_STATE, ..., n_dof)
    state: np.ndarray
    #: the kernel's coefficients, (N_COEFFS, ..., n_dof) (set by the first reset)
    coeffs: np.ndarray = np.empty((0,))

    #: (steps since the last reset, of them by the empty-L_k rule), int64: what :attr:`steps` and
    #: :attr:`empty_set_count` read; compiled windows add to it in place
    tally: np.ndarray

    #: The limiter in force (a :class:`DeferredLimiter` set here is made on first read).
    limiter = LimiterSlot()

    def __init__(
        self,
        admittance: AdmittanceParams,
        limiter: LimiterParams,
        dt: float,
        n_dof: int = 1,
        variant: Variant | str = Variant.PROPOSED,
        *,
        batch_shape: tuple[int, ...] = (),
        enforce_condition_28: bool = True,
        backend: str | None = None,
    ) -> None:
        if backend is None:
            backend = default_backend()
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {[v.value for v in VARIANTS]}, got {variant!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite period in s, got {dt!r}")
        if int(n_dof) != n_dof or n_dof < 1:
            raise ValueError(f"n_dof must be a positive integer, got {n_dof!r}")
        self.dt = float(dt)
        self.n_dof = int(n_dof)
        self.variant = Variant(variant)
        self.variant_code = self.variant.code
        self.enforce_condition_28 = enforce_condition_28
        self.backend = backend
        if backend == "compiled":
            from . import compiled

            self._kernels = compiled
            self._scalar_buffers = (np.zeros(1), np.zeros(1), np.zeros(1))
        self.admittance = admittance
        self.limiter = limiter
        self.tally = np.zeros(N_TALLY, dtype=np.int64)
        if variant != "linear" and enforce_condition_28:
            check_condition_28(limiter, self.dt, check_h=variant == "proposed")
        self.reset(np.zeros(tuple(batch_shape) + (self.n_dof,)))

    # ------------------------------------------------------------------ setup
    def set_limiter(self, limiter: LimiterParams) -> None:
        """Change the limiter parameters between steps; the motion state is kept.

        Raises:
            ValueError: if the parameters break condition (28) (unless
                ``enforce_condition_28`` is False), or do not broadcast
                against the state shape. The old parameters stay in force.
        """
        self.coeffs[C_VV:] = self.limiter_rows(limiter)
        self.limiter = limiter

    def swap_limiter(self, limiter: LimiterParams | DeferredLimiter) -> LimiterParams | DeferredLimiter:
        """Put ``limiter`` in force without deriving or checking its rows; return the one it replaces.

        For a compiled window that writes the rows itself at its switch (already checked,
        :func:`jerkadm_env.envs.codec.decode_batch`). The replaced limiter is returned as it was
        set (a :class:`DeferredLimiter` stays unmade), to be put back the same way.
        """
        previous = self.__dict__["_limiter"]
        self.limiter = limiter
        return previous

    def limiter_rows(self, limiter: LimiterParams) -> np.ndarray:
        """The coefficient rows C_VV..C_JY that :meth:`set_limiter` would write, not applied.

        Checked as :meth:`set_limiter` checks them; for a switch inside a compiled window.

        Raises:
            ValueError: as :meth:`set_limiter`.
        """
        shape = self.shape
        fields = limiter.as_dict()
        if self.backend == "compiled" and len(shape) == 1 and all(v.size in (1, shape[0]) for v in fields.values()):
            # the compiled twin (the same rows); the checked path below raises with the numbers
            rows = np.empty((N_COEFFS - C_VV,) + shape)
            V, A, J, P, H, Js, Jy = (v.reshape(-1) for v in fields.values())
            flags = self._kernels.limiter_rows(V, A, J, P, H, Js, Jy, self.dt, rows)
            failed = flags if self.variant == "proposed" else flags & self._kernels.LIMIT_P
            if not (failed and self.enforce_condition_28 and self.variant != "linear"):
                return rows
        if self.variant != "linear" and self.enforce_condition_28:
            check_condition_28(limiter, self.dt, check_h=self.variant == "proposed")
        _check_broadcast("limiter", fields, shape)
        return limiter_coefficients(limiter, self.dt, shape)

    def reset(
        self,
        q0: ArrayLike,
        pd0: ArrayLike | None = None,
        *,
        v0: ArrayLike | None = None,
        a0: ArrayLike | None = None,
    ) -> None:
        """Put the controller at rest at ``q0`` (rad): q_{k-1} = q_{k-2} = q_{k-3} = q0.

        Args:
            q0: initial position, rad; scalar, ``(n_dof,)`` or ``(..., n_dof)``.
                Its shape (broadcast with ``(n_dof,)``) fixes the batch shape.
            pd0: the desired-position history p_{d,k-1} = p_{d,k-2}, rad
                (default q0).
            v0, a0: start in motion instead, with v_{k-1} = v0 (rad/s) and
                a_{k-1} = a0 (rad/s^2) (default 0: at rest).
        """
        q0 = np.asarray(q0, dtype=np.float64)
        shape = q0.shape if q0.shape[-1:] == (self.n_dof,) else np.broadcast_shapes(q0.shape, (self.n_dof,))
        pd0 = q0 if pd0 is None else np.asarray(pd0, dtype=np.float64)
        v_start = np.zeros(shape) if v0 is None else np.broadcast_to(np.asarray(v0, dtype=np.float64), shape)
        a_start = np.zeros(shape) if a0 is None else np.broadcast_to(np.asarray(a0, dtype=np.float64), shape)
        given = (q0, pd0) + tuple(x for x, arg in ((v_start, v0), (a_start, a0)) if arg is not None)  # zeros: finite
        if not all(np.isfinite(x).all() for x in given):
            raise ValueError("reset: q0, pd0, v0 and a0 must be finite")
        adm = self.admittance
        _check_broadcast("admittance", {"M": adm.M, "B": adm.B, "K": adm.K}, shape)
        _check_broadcast("limiter", self.limiter.as_dict(), shape)
        state = np.zeros((N_STATE,) + shape)
        state[S_Q] = q0
        state[S_V], state[S_A] = v_start, a_start
        state[S_VPREV], state[S_APREV] = v_start, a_start
        state[S_PD] = pd0
        state[S_LO], state[S_HI] = -np.inf, np.inf
        self.state = state
        if self.coeffs.shape[1:] != shape:  # the first reset, or a new batch shape
            self.coeffs = np.concatenate(
                [admittance_coefficients(adm, self.dt, shape), limiter_coefficients(self.limiter, self.dt, shape)]
            )
        self.tally[:] = 0
        if self.backend == "compiled":
            size = self.state[0].size
            self._flat = (self.state.reshape(N_STATE, size), self.coeffs.reshape(N_COEFFS, size))

    # ------------------------------------------------------------------ state
    @property
    def steps(self) -> int:
        """Control steps taken since the last :meth:`reset`."""
        return int(self.tally[TALLY_STEPS])

    @steps.setter
    def steps(self, value: int) -> None:
        self.tally[TALLY_STEPS] = value

    @property
    def empty_set_count(self) -> int:
        """Of :attr:`steps`, those where L_k was empty and the empty-L_k rule chose the jerk."""
        return int(self.tally[TALLY_EMPTY])

    @empty_set_count.setter
    def empty_set_count(self, value: int) -> None:
        self.tally[TALLY_EMPTY] = value

    @property
    def shape(self) -> tuple[int, ...]:
        """The state shape ``(..., n_dof)``."""
        return self.state.shape[1:]

    @property
    def position(self) -> np.ndarray:
        """q_k, the commanded position after the last step, rad."""
        return self.state[S_Q].copy()

    @property
    def velocity(self) -> np.ndarray:
        """v_k = (q_k - q_{k-1}) / T, rad/s (10)."""
        return self.state[S_V].copy()

    @property
    def acceleration(self) -> np.ndarray:
        """a_k = (q_k - 2 q_{k-1} + q_{k-2}) / T^2, rad/s^2 (11)."""
        return self.state[S_A].copy()

    @property
    def jerk(self) -> np.ndarray:
        """j_k, the jerk applied in the last step, rad/s^3 (12), (24l)."""
        return self.state[S_JERK].copy()

    @property
    def jerk_star(self) -> np.ndarray:
        """j*_k, the jerk the linear proxy (24a) asked for in the last step, rad/s^3 (24b)."""
        return self.state[S_JSTAR].copy()

    def state_view(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_k, v_k, a_k, j_k, j*_k) of the last step without copies.

        In rad, rad/s, rad/s^2, rad/s^3 and rad/s^3. For hot loops: they are views of
        ``state``, which the next step overwrites; copy them to keep them.
        """
        s = self.state
        return s[S_Q], s[S_V], s[S_A], s[S_JERK], s[S_JSTAR]

    @property
    def feasible_interval(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of L_k in the last step, rad/s^3 (24k); +-inf for ``"linear"``."""
        return self.state[S_LO].copy(), self.state[S_HI].copy()

    @property
    def active_bound(self) -> np.ndarray:
        """Per-joint :class:`Bound` code (int8) of the bound that clipped j*_k in the last step."""
        if self.steps == 0:
            return np.zeros(self.shape, dtype=np.int8)
        s = self.state
        return self.classify_bounds(s[S_VPREV], s[S_APREV], s[S_JSTAR], s[S_JERK])

    def classify_bounds(
        self, v_prev: np.ndarray, a_prev: np.ndarray, jstar: np.ndarray, jerk: np.ndarray
    ) -> np.ndarray:
        """:class:`Bound` codes (int8) for recorded steps, vectorised over leading axes.

        Args:
            v_prev, a_prev: v_{k-1} (rad/s) and a_{k-1} (rad/s^2) before each step.
            jstar, jerk: j*_k and j_k of each step, rad/s^3.

        All arrays broadcast against the controller's state shape, e.g.
        ``(ticks, n_dof)`` for a log of an unbatched controller. Uses the
        current limiter parameters. Steps taken by the empty-L_k rule report
        the bound they ended on where it equals one of (24e)-(24j).
        """
        if self.variant == "linear":
            return np.zeros(np.shape(jstar), dtype=np.int8)
        return _bound_codes(jstar, jerk, interval_bounds(self.coeffs, self.variant_code, v_prev, a_prev))

    # ------------------------------------------------------------------- step
    def step(self, f: ArrayLike, pd: ArrayLike, fd: ArrayLike = 0.0) -> np.ndarray:
        """Advance one control period and return q_k (rad), shape ``(..., n_dof)``.

        Args:
            f: measured force (joint torque) f_k, Nm.
            pd: desired position p_{d,k}, rad.
            fd: desired force f_{d,k}, Nm; (24a) uses f_k + f_{d,k} (ERRATA item 4).

        Raises:
            ValueError: if any input is NaN or inf, or the step would produce
                a non-finite command. The state is then left unchanged.

        """
        if self.backend == "compiled":
            status = self._step_compiled(f, pd, fd)
        else:
            status = step_reference(self.state, self.coeffs, self.variant_code, f, pd, fd, self.state)
        if status < 0:
            raise ValueError(
                f"non-finite input or command: f, pd and fd must be finite (f={f!r}, pd={pd!r}, fd={fd!r})"
            )
        tally = self.tally
        tally[TALLY_EMPTY] += status
        tally[TALLY_STEPS] += 1
        return self.state[S_Q].copy()

    def _step_compiled(self, f, pd, fd) -> int:
        """The compiled kernel, with scalars and matching arrays passed without copies."""
        shape, size = self.shape, self.state[0].size
        args = []
        for x, buf in zip((f, pd, fd), self._scalar_buffers, strict=True):
            if isinstance(x, (float, int)):
                buf[0] = x
                args.append(buf)
            elif type(x) is np.ndarray and x.dtype == np.float64 and x.ndim == 1 and x.shape[0] == shape[-1]:
                args.append(x)
            else:
                args.append(self._kernels.flat_input(x, shape, size))
        state, coeffs = self._flat
        return self._kernels.controller_step(state, coeffs, self.variant_code, args[0], args[1], args[2])


class IdealAdmittance:
    """The plain admittance law (5) over a window, in one shot.

    What ``JerkLimitedAdmittance(..., variant="linear")`` would command.

    In e = q - pd, (24a) is the linear recursion
    e_k = c1 e_{k-1} - c2 e_{k-2} + c3 (f_k + fd_k), so a window's response
    is a fixed matrix (the impulse response, lower-triangular Toeplitz) times
    the force plus the free response to the two initial errors. The matrices
    are built once per window length by running that recursion.

    Args:
        admittance: M, B, K (scalars or per joint).
        dt: control period T, s.
        n_dof: joints.
    """

    def __init__(self, admittance: AdmittanceParams, dt: float, n_dof: int = 1) -> None:
        self.dt, self.n_dof = float(dt), int(n_dof)
        T = self.dt
        shape = (self.n_dof,)
        M, B, K = (np.broadcast_to(x, shape).astype(np.float64) for x in (admittance.M, admittance.B, admittance.K))
        den = M + B * T + K * T * T
        self._c = ((2.0 * M + B * T) / den, M / den, T * T / den)
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @property
    def coefficients(self) -> np.ndarray:
        """(3, n_dof): c1, c2 (1) and c3 (rad/Nm) of the recursion of (5).

        e_k = c1 e_{k-1} - c2 e_{k-2} + c3 (f_k + fd_k), with e = q - pd.
        """
        return np.array(self._c, dtype=np.float64)

    def _matrices(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if n not in self._cache:
            c1, c2, c3 = self._c
            # free responses to e_{-1} = 1 and to e_{-2} = 1, and the impulse response
            free = np.zeros((2, n + 2, self.n_dof))
            free[0, 1], free[1, 0] = 1.0, 1.0
            imp = np.zeros((n + 2, self.n_dof))
            for k in range(2, n + 2):
                free[:, k] = c1 * free[:, k - 1] - c2 * free[:, k - 2]
                imp[k] = c1 * imp[k - 1] - c2 * imp[k - 2] + (c3 if k == 2 else 0.0)
            h = imp[2:]  # (n, n_dof): response at k to a unit force at 0
            idx = np.arange(n)[:, None] - np.arange(n)[None, :]
            toeplitz = np.where(idx[..., None] >= 0, h[np.clip(idx, 0, None)], 0.0)  # (n, n, n_dof)
            self._cache[n] = (free[0, 2:], free[1, 2:], np.moveaxis(toeplitz, -1, 0).copy())
        return self._cache[n]

    def response(
        self,
        f: np.ndarray,
        pd: np.ndarray,
        q0: np.ndarray,
        v0: np.ndarray,
        pd_prev: np.ndarray,
        pd_prev2: np.ndarray | None = None,
        fd: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """Positions q_0..q_{n-1} (rad), shape (n, n_dof), from the state before the window.

        Args:
            f, pd: force (Nm) and desired position (rad) per tick, shape (n, n_dof).
            q0, v0: q_{k-1} (rad) and v_{k-1} (rad/s) before the window.
            pd_prev, pd_prev2: p_{d,k-1} and p_{d,k-2} before the window, rad
                (pd_prev2 defaults to pd_prev, as after ``reset``).
            fd: desired force, Nm.
        """
        f = np.asarray(f, dtype=np.float64)
        n = f.shape[0]
        phi1, phi2, toeplitz = self._matrices(n)
        pd_prev2 = pd_prev if pd_prev2 is None else pd_prev2
        q0 = np.asarray(q0, dtype=np.float64)
        e1 = q0 - pd_prev
        e2 = q0 - self.dt * np.asarray(v0, dtype=np.float64) - pd_prev2
        u = f + fd
        forced = np.einsum("jkl,lj->kj", toeplitz, u)
        return np.asarray(pd, dtype=np.float64) + phi1 * e1 + phi2 * e2 + forced


def _bound_codes(jstar: np.ndarray, jerk: np.ndarray, bounds: tuple[np.ndarray, ...]) -> np.ndarray:
    """Bound codes from j*, the applied j and the six bounds of (24e)-(24j)."""
    vb, vt, ab, at, jb, jt = bounds
    clipped_down = jstar > jerk  # an upper bound was active
    clipped_up = jstar < jerk  # a lower bound was active
    code = np.zeros(np.broadcast_shapes(np.shape(jstar), np.shape(vb)), dtype=np.int8)
    # The binding bound is the one equal to the applied jerk. Where several
    # are equal, the later entry wins: acceleration over velocity over jerk
    # (the priority of the empty-set rule).
    for lo_b, hi_b, level in ((jb, jt, 3), (vb, vt, 1), (ab, at, 2)):
        code[clipped_up & (jerk == lo_b)] = -level
        code[clipped_down & (jerk == hi_b)] = level
    return code


def _check_broadcast(what: str, values: Mapping[str, ArrayLike], shape: tuple[int, ...]) -> None:
    """Raise ValueError unless every parameter broadcasts to the state ``shape``."""
    for name, value in values.items():
        given = np.shape(value)
        if given == () or given == shape:  # the common cases, without numpy's general rule
            continue
        try:
            ok = np.broadcast_shapes(given, shape) == shape
        except ValueError:
            ok = False
        if not ok:
            raise ValueError(
                f"{what} parameter {name} of shape {np.shape(value)} does not broadcast to the state shape {shape}"
            )


def _intersect_by_priority(
    intervals: tuple[tuple[np.ndarray, np.ndarray], ...],
) -> tuple[np.ndarray, np.ndarray]:
    """Intersect intervals in priority order, elementwise.

    An interval that would make the running intersection empty is replaced
    by the point of the running intersection nearest to it, so the result
    is never empty and the earlier intervals always hold.
    """
    lo, hi = intervals[0]
    lo, hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
    for lo_n, hi_n in intervals[1:]:
        new_lo = np.maximum(lo, lo_n)
        new_hi = np.minimum(hi, hi_n)
        empty = new_lo > new_hi
        nearest = np.where(lo_n > hi, hi, lo)
        lo = np.where(empty, nearest, new_lo)
        hi = np.where(empty, nearest, new_hi)
    return lo, hi
