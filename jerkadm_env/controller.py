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

import dataclasses
import enum
from typing import Literal

import numpy as np

__all__ = [
    "AdmittanceParams",
    "LimiterParams",
    "Bound",
    "VARIANTS",
    "check_condition_28",
    "JerkLimitedAdmittance",
    "IdealAdmittance",
]

#: The controller variants: the paper's cP, cN, and plain admittance.
VARIANTS = ("proposed", "simple", "linear")
Variant = Literal["proposed", "simple", "linear"]

ArrayLike = float | np.ndarray


def _as_param(name: str, value: ArrayLike, *, allow_zero: bool = False) -> np.ndarray:
    """Return ``value`` as a read-only float array after checking it.

    Raises ValueError when any element is not finite, or is not positive
    (not non-negative where ``allow_zero``).
    """
    arr = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr!r}")
    bad = arr < 0.0 if allow_zero else arr <= 0.0
    if np.any(bad):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be {kind}, got {arr!r}")
    arr.setflags(write=False)
    return arr


def _fmt(x: np.ndarray) -> str:
    return np.array2string(np.asarray(x), precision=6, separator=", ")


@dataclasses.dataclass(frozen=True, eq=False)
class AdmittanceParams:
    """Proxy dynamics of eq. (5): M (q'' - pd'') + B (q' - pd') + K (q - pd) = f + fd.

    Each field is a scalar or a per-joint array (broadcast against the
    controller's ``(..., n_dof)`` state).

    Attributes:
        M: virtual inertia, kg m^2 (> 0).
        B: virtual viscosity, Nm s/rad (>= 0).
        K: virtual stiffness, Nm/rad (>= 0; 0 gives the mass-damper of Fig. 1(c)).
    """

    M: ArrayLike
    B: ArrayLike
    K: ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "M", _as_param("M", self.M))
        object.__setattr__(self, "B", _as_param("B", self.B, allow_zero=True))
        object.__setattr__(self, "K", _as_param("K", self.K, allow_zero=True))

    @classmethod
    def table1(cls) -> "AdmittanceParams":
        """The paper's Table 1: M = 0.0625 kg m^2 (= B^2/4K), B = 0.5 Nm s/rad, K = 1 Nm/rad."""
        return cls(M=TABLE1_M, B=TABLE1_B, K=TABLE1_K)

    def replace(self, **changes: ArrayLike) -> "AdmittanceParams":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True, eq=False)
class LimiterParams:
    """Limits of eqs. (7)-(8): |q' + P q''| <= V, |q''| <= A, q''' in J(q'').

    Each field is a scalar or a per-joint array.

    Attributes:
        V: velocity limit, rad/s.
        A: acceleration limit, rad/s^2.
        J: jerk limit at low acceleration, rad/s^3.
        P: time constant of the velocity limit, s.
        H: slope of the jerk limit against acceleration (Fig. 2(c)), 1/s.
        Js: intercept of the jerk limit (Fig. 2(c)), rad/s^3.
        Jy: jerk limit at high acceleration, rad/s^3 (0 < Jy <= J; ERRATA item 1).
    """

    V: ArrayLike
    A: ArrayLike
    J: ArrayLike
    P: ArrayLike
    H: ArrayLike
    Js: ArrayLike
    Jy: ArrayLike

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            object.__setattr__(self, field.name, _as_param(field.name, getattr(self, field.name)))
        if np.any(self.Jy > self.J):
            raise ValueError(
                f"Jy must not exceed J (ERRATA item 1: J_y <= J), got Jy={_fmt(self.Jy)}, J={_fmt(self.J)}"
            )

    @classmethod
    def table1(cls) -> "LimiterParams":
        """The paper's Table 1: V 1.5 rad/s, A 5 rad/s^2, J 300 rad/s^3, P 0.015 s,
        H 3000 1/s, Js 500 rad/s^3, Jy 30 rad/s^3."""
        return cls(V=TABLE1_V, A=TABLE1_A, J=TABLE1_J, P=TABLE1_P, H=TABLE1_H, Js=TABLE1_JS, Jy=TABLE1_JY)

    def replace(self, **changes: ArrayLike) -> "LimiterParams":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, np.ndarray]:
        """The fields by name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


# Table 1 of the paper.
TABLE1_M = 0.0625  # kg m^2
TABLE1_B = 0.5  # Nm s/rad
TABLE1_K = 1.0  # Nm/rad
TABLE1_V = 1.5  # rad/s
TABLE1_A = 5.0  # rad/s^2
TABLE1_J = 300.0  # rad/s^3
TABLE1_P = 0.015  # s
TABLE1_H = 3000.0  # 1/s
TABLE1_JS = 500.0  # rad/s^3
TABLE1_JY = 30.0  # rad/s^3


def check_condition_28(limiter: LimiterParams, dt: float, *, check_h: bool = True) -> None:
    """Raise ValueError unless condition (28) holds: P >= A/J - T and H >= 1/P.

    Args:
        limiter: the limiter parameters (scalars or per-joint arrays).
        dt: the control period T, s.
        check_h: also check H >= 1/P (the simple variant cN does not use H).

    Raises:
        ValueError: naming condition (28) and the offending numbers.
    """
    p_min = limiter.A / limiter.J - dt
    bad_p = limiter.P < p_min
    if np.any(bad_p):
        raise ValueError(
            "condition (28) violated: P >= A/J - T requires "
            f"P={_fmt(limiter.P)} s >= A/J - T = {_fmt(p_min)} s "
            f"(A={_fmt(limiter.A)} rad/s^2, J={_fmt(limiter.J)} rad/s^3, T={dt} s)"
        )
    if check_h:
        h_min = 1.0 / limiter.P
        if np.any(limiter.H < h_min):
            raise ValueError(
                "condition (28) violated: H >= 1/P requires "
                f"H={_fmt(limiter.H)} 1/s >= 1/P = {_fmt(h_min)} 1/s (P={_fmt(limiter.P)} s)"
            )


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


class JerkLimitedAdmittance:
    """Admittance controller with the jerk limiter of eq. (24).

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

    The controller starts at rest at q = 0; call :meth:`reset` to place it.

    Example:
        >>> ctrl = JerkLimitedAdmittance(AdmittanceParams.table1(), LimiterParams.table1(), 0.002)
        >>> ctrl.reset(0.0)
        >>> q = ctrl.step(f=2.0, pd=0.0)   # Nm in, rad out
    """

    def __init__(
        self,
        admittance: AdmittanceParams,
        limiter: LimiterParams,
        dt: float,
        n_dof: int = 1,
        variant: Variant = "proposed",
        *,
        batch_shape: tuple[int, ...] = (),
        enforce_condition_28: bool = True,
    ) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a positive finite period in s, got {dt!r}")
        if int(n_dof) != n_dof or n_dof < 1:
            raise ValueError(f"n_dof must be a positive integer, got {n_dof!r}")
        self.dt = float(dt)
        self.n_dof = int(n_dof)
        self.variant: Variant = variant
        self.enforce_condition_28 = enforce_condition_28
        self._set_admittance(admittance)
        self.reset(np.zeros(tuple(batch_shape) + (self.n_dof,)))
        self.set_limiter(limiter)

    # ------------------------------------------------------------------ setup
    def _set_admittance(self, adm: AdmittanceParams) -> None:
        T = self.dt
        den = adm.M + adm.B * T + adm.K * T * T
        # (24a)-(24b), rewritten with q_{k-2} = q_{k-1} - T v_{k-1} and
        # q_{k-3} = q_{k-1} - 2 T v_{k-1} + T^2 a_{k-1} (same values, fewer
        # cancellations):
        #   j* = [(pd - pd1) - c2 (pd1 - pd2) + kq (q1 - pd1) + c3 (f + fd)] / T^3
        #        + (c2 - 1) v1 / T^2 - a1 / T
        # with c2 = M/den, c3 = T^2/den, kq = (2M + BT)/den - c2 - 1 = -K T^2/den.
        inv_t3 = 1.0 / T**3
        c2 = adm.M / den
        self._k_dpd1 = -c2 * inv_t3  # 1/s^3
        self._k_e1 = -adm.K * T * T / den * inv_t3  # 1/s^3
        self._k_u = T * T / den * inv_t3  # rad/(Nm s^3)
        self._k_v1 = (c2 - 1.0) / (T * T)  # 1/s^2
        self._inv_t3 = inv_t3
        self._neg_inv_t = -1.0 / T
        self.admittance = adm

    def set_limiter(self, limiter: LimiterParams) -> None:
        """Change the limiter parameters between steps; the motion state is kept.

        Raises:
            ValueError: if the parameters break condition (28) (unless
                ``enforce_condition_28`` is False), or do not broadcast
                against the state shape. The old parameters stay in force.
        """
        if self.variant != "linear" and self.enforce_condition_28:
            check_condition_28(limiter, self.dt, check_h=self.variant == "proposed")
        shape = self._q1.shape
        _check_broadcast("limiter", limiter.as_dict(), shape)
        T = self.dt
        inv_v = 1.0 / (T * T + limiter.P * T)
        # (24e, f): Vb/Vt = base_v -+ V/(T^2 + PT), base_v = -(v1 + (T + P) a1)/(T^2 + PT)
        self._k_vv = np.broadcast_to(-inv_v, shape).copy()
        self._k_va = np.broadcast_to(-(T + limiter.P) * inv_v, shape).copy()
        self._v_off = np.broadcast_to(limiter.V * inv_v, shape).copy()
        # (24g, h): Ab/At = -a1/T -+ A/T
        self._a_off = np.broadcast_to(limiter.A / T, shape).copy()
        # (24i, j): proj_[-J,-Jy](base_j - Js'), proj_[Jy,J](base_j + Js'),
        # base_j = -H a1/(1 + HT), Js' = Js/(1 + HT)
        inv_h = 1.0 / (1.0 + limiter.H * T)
        self._k_ja = np.broadcast_to(-limiter.H * inv_h, shape).copy()
        self._j_off = np.broadcast_to(limiter.Js * inv_h, shape).copy()
        self._J = np.broadcast_to(limiter.J, shape).copy()
        self._neg_J = -self._J
        self._Jy = np.broadcast_to(limiter.Jy, shape).copy()
        self._neg_Jy = -self._Jy
        self.limiter = limiter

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
        shape = np.broadcast_shapes(q0.shape, (self.n_dof,))
        pd0 = q0 if pd0 is None else np.asarray(pd0, dtype=np.float64)
        v_start = np.zeros(shape) if v0 is None else np.array(np.broadcast_to(v0, shape), dtype=np.float64)
        a_start = np.zeros(shape) if a0 is None else np.array(np.broadcast_to(a0, shape), dtype=np.float64)
        if not all(np.all(np.isfinite(x)) for x in (q0, pd0, v_start, a_start)):
            raise ValueError("reset: q0, pd0, v0 and a0 must be finite")
        adm = self.admittance
        _check_broadcast("admittance", {"M": adm.M, "B": adm.B, "K": adm.K}, shape)
        limiter = getattr(self, "limiter", None)
        if limiter is not None:
            _check_broadcast("limiter", limiter.as_dict(), shape)
        self._q1 = np.array(np.broadcast_to(q0, shape))  # q_{k-1}, rad
        self._v1, self._a1 = v_start, a_start
        self._pd1 = np.array(np.broadcast_to(pd0, shape))  # p_{d,k-1}, rad
        self._k_dpd1_x_prev = np.zeros(shape)  # -c2 (pd_{k-1} - pd_{k-2}) / T^3, rad/s^3
        self._jerk = np.zeros(shape)
        self._jstar = np.zeros(shape)
        self._lo = np.full(shape, -np.inf)
        self._hi = np.full(shape, np.inf)
        self._bounds: tuple[np.ndarray, ...] | None = None
        self.empty_set_count = 0
        self.steps = 0
        if limiter is not None and self._J.shape != shape:
            self.set_limiter(limiter)

    # ------------------------------------------------------------------ state
    @property
    def shape(self) -> tuple[int, ...]:
        """The state shape ``(..., n_dof)``."""
        return self._q1.shape

    @property
    def position(self) -> np.ndarray:
        """q_k, the commanded position after the last step, rad."""
        return self._q1.copy()

    @property
    def velocity(self) -> np.ndarray:
        """v_k = (q_k - q_{k-1}) / T, rad/s (10)."""
        return self._v1.copy()

    @property
    def acceleration(self) -> np.ndarray:
        """a_k = (q_k - 2 q_{k-1} + q_{k-2}) / T^2, rad/s^2 (11)."""
        return self._a1.copy()

    @property
    def jerk(self) -> np.ndarray:
        """j_k, the jerk applied in the last step, rad/s^3 (12), (24l)."""
        return self._jerk.copy()

    @property
    def jerk_star(self) -> np.ndarray:
        """j*_k, the jerk the linear proxy (24a) asked for in the last step, rad/s^3 (24b)."""
        return self._jstar.copy()

    def state_view(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_k, v_k, a_k, j_k, j*_k) of the last step without copies (rad, rad/s,
        rad/s^2, rad/s^3, rad/s^3). For hot loops; do not modify them. Each
        step replaces the arrays, so earlier views stay valid snapshots."""
        return self._q1, self._v1, self._a1, self._jerk, self._jstar

    @property
    def feasible_interval(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of L_k in the last step, rad/s^3 (24k); +-inf for ``"linear"``."""
        return self._lo.copy(), self._hi.copy()

    @property
    def active_bound(self) -> np.ndarray:
        """Per-joint :class:`Bound` code (int8) of the bound that clipped j*_k in the last step."""
        if self._bounds is None:
            return np.zeros(self.shape, dtype=np.int8)
        return _bound_codes(self._jstar, self._jerk, self._bounds)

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
        return _bound_codes(jstar, jerk, self._interval_bounds(v_prev, a_prev))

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

        The returned array is the controller's own; copy it to keep it.
        """
        T = self.dt
        q1, v1, a1 = self._q1, self._v1, self._a1
        u = f if isinstance(fd, float) and fd == 0.0 else np.add(f, fd)
        # (24a)-(24b), see _set_admittance
        dpd = np.subtract(pd, self._pd1)  # p_{d,k} - p_{d,k-1}, rad
        neg_a1_t = a1 * self._neg_inv_t  # -a1/T, rad/s^3; also base of (24g, h)
        jstar = self._k_e1 * (q1 - self._pd1)
        jstar += dpd * self._inv_t3
        jstar += self._k_dpd1_x_prev
        jstar += np.multiply(self._k_u, u)
        jstar += self._k_v1 * v1
        jstar += neg_a1_t
        if not np.isfinite(jstar).all():
            raise ValueError(
                "non-finite input or command: f, pd and fd must be finite "
                f"(f={f!r}, pd={pd!r}, fd={fd!r})"
            )
        if jstar.shape != q1.shape:
            raise ValueError(f"inputs of shape {jstar.shape} do not match the state shape {q1.shape}")
        j = jstar if self.variant == "linear" else self._project(jstar, a1, v1, neg_a1_t)
        a = j * T
        a += a1
        v = a * T
        v += v1
        q = v * T
        q += q1
        self._q1, self._v1, self._a1 = q, v, a
        self._pd1 = self._pd1 + dpd  # p_{d,k}, to 1 ulp, in the state shape
        self._k_dpd1_x_prev = self._k_dpd1 * dpd
        self._jstar, self._jerk = jstar, j
        self.steps += 1
        return q

    def _interval_bounds(self, v1: np.ndarray, a1: np.ndarray, base_a: np.ndarray | None = None):
        """(24e)-(24j): the bounds (Vb, Vt, Ab, At, Jb, Jt) of L_k from v_{k-1}, a_{k-1}, rad/s^3."""
        if base_a is None:
            base_a = a1 * self._neg_inv_t
        base_v = self._k_vv * v1
        base_v += self._k_va * a1
        vb = base_v - self._v_off
        vt = base_v + self._v_off
        ab = base_a - self._a_off
        at = base_a + self._a_off
        if self.variant == "proposed":
            base_j = self._k_ja * a1
            jb = base_j - self._j_off
            np.maximum(jb, self._neg_J, out=jb)
            np.minimum(jb, self._neg_Jy, out=jb)
            jt = base_j + self._j_off
            np.maximum(jt, self._Jy, out=jt)
            np.minimum(jt, self._J, out=jt)
        else:
            jb, jt = self._neg_J, self._J
        return vb, vt, ab, at, jb, jt

    def _project(
        self, jstar: np.ndarray, a1: np.ndarray, v1: np.ndarray, base_a: np.ndarray
    ) -> np.ndarray:
        """(24k)-(24l): project j* onto L_k, with the documented rule when L_k is empty."""
        bounds = vb, vt, ab, at, jb, jt = self._interval_bounds(v1, a1, base_a)
        lo = np.maximum(vb, ab)
        np.maximum(lo, jb, out=lo)
        hi = np.minimum(vt, at)
        np.minimum(hi, jt, out=hi)
        empty = lo > hi
        if empty.any():
            self.empty_set_count += int(np.count_nonzero(empty))
            lo, hi = _intersect_by_priority(((ab, at), (vb, vt), (jb, jt)))
        self._lo, self._hi = lo, hi
        self._bounds = bounds
        j = np.maximum(jstar, lo)
        np.minimum(j, hi, out=j)
        return j


class IdealAdmittance:
    """The plain admittance law (5) over a window, in one shot: what
    ``JerkLimitedAdmittance(..., variant="linear")`` would command.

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


def _check_broadcast(what: str, values: dict[str, np.ndarray], shape: tuple[int, ...]) -> None:
    """Raise ValueError unless every parameter broadcasts to the state ``shape``."""
    for name, value in values.items():
        try:
            ok = np.broadcast_shapes(value.shape, shape) == shape
        except ValueError:
            ok = False
        if not ok:
            raise ValueError(
                f"{what} parameter {name} of shape {value.shape} does not broadcast "
                f"to the state shape {shape}"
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
