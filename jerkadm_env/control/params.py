"""The controller's parameters: admittance (M, B, K), limiter (V, A, J, P, H, J_s, J_y), Table 1.

Units as in the paper's Table 1 (joint space): M in kg m^2, B in Nm s/rad, K in Nm/rad, V in
rad/s, A in rad/s^2, J, J_s and J_y in rad/s^3, P in s, H in 1/s. Each parameter is a scalar or a
per-joint array.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np

from .layout import VARIANT_CODES

__all__ = [
    "Variant",
    "VARIANTS",
    "ArrayLike",
    "AdmittanceParams",
    "LimiterParams",
    "DeferredLimiter",
    "LimiterSlot",
    "resolved",
    "check_condition_28",
    "CONTROL_FREQUENCY",
    "CONTROL_PERIOD",
    "TABLE1_M",
    "TABLE1_B",
    "TABLE1_K",
    "TABLE1_V",
    "TABLE1_A",
    "TABLE1_J",
    "TABLE1_P",
    "TABLE1_H",
    "TABLE1_JS",
    "TABLE1_JY",
]


class Variant(enum.StrEnum):
    """The controller variants.

    Each member equals its name as a string, so ``"proposed"`` works wherever a Variant is asked
    for (configs and env kwargs keep their strings).
    """

    PROPOSED = "proposed"  # the paper's cP: (24) with the acceleration-dependent jerk bound
    SIMPLE = "simple"  # cN: (24) with a constant jerk bound (H and J_s unused)
    LINEAR = "linear"  # plain admittance (5): no limits

    @property
    def code(self) -> int:
        """The compiled kernel's code of the variant (``VARIANT_CODES``)."""
        return VARIANT_CODES[self.value]


#: The variants, in the paper's order.
VARIANTS: tuple[Variant, ...] = tuple(Variant)

ArrayLike = float | np.ndarray


def _as_param(name: str, value: ArrayLike, *, allow_zero: bool = False) -> np.ndarray:
    """Return ``value`` as a read-only float array after checking it.

    Raises ValueError when any element is not finite, or is not positive
    (not non-negative where ``allow_zero``).
    """
    if isinstance(value, float):  # the common scalar case, without array reductions
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
        if value < 0.0 if allow_zero else value <= 0.0:
            kind = "non-negative" if allow_zero else "positive"
            raise ValueError(f"{name} must be {kind}, got {value!r}")
        arr = np.array(value)
        arr.setflags(write=False)
        return arr
    arr = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr!r}")
    bad = arr < 0.0 if allow_zero else arr <= 0.0
    if np.any(bad):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be {kind}, got {arr!r}")
    arr.setflags(write=False)
    return arr


def _fmt(x: ArrayLike) -> str:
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
    def table1(cls) -> AdmittanceParams:
        """The paper's Table 1: M = 0.0625 kg m^2 (= B^2/4K), B = 0.5 Nm s/rad, K = 1 Nm/rad."""
        return cls(M=TABLE1_M, B=TABLE1_B, K=TABLE1_K)

    def replace(self, **changes: ArrayLike) -> AdmittanceParams:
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
        for name in _LIMITER_FIELDS:
            object.__setattr__(self, name, _as_param(name, getattr(self, name)))
        if np.any(self.Jy > self.J):
            raise ValueError(
                f"Jy must not exceed J (ERRATA item 1: J_y <= J), got Jy={_fmt(self.Jy)}, J={_fmt(self.J)}"
            )

    @classmethod
    def table1(cls) -> LimiterParams:
        """The paper's Table 1.

        V 1.5 rad/s, A 5 rad/s^2, J 300 rad/s^3, P 0.015 s, H 3000 1/s, Js 500 rad/s^3,
        Jy 30 rad/s^3.
        """
        return cls(V=TABLE1_V, A=TABLE1_A, J=TABLE1_J, P=TABLE1_P, H=TABLE1_H, Js=TABLE1_JS, Jy=TABLE1_JY)

    def replace(self, **changes: ArrayLike) -> LimiterParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def trusted(cls, **fields: ArrayLike) -> LimiterParams:
        """Parameters that their maker has checked already (finite, positive, J_y <= J).

        Stored as the constructor stores them, without its checks: for code that derives them
        by construction on every env step (:meth:`jerkadm_env.envs.codec.ActionCodec.decode_u`).
        """
        obj = object.__new__(cls)
        values = [fields[name] for name in _LIMITER_FIELDS]
        if all(type(v) is float for v in values):  # the common case: one setting, 0-d views of one array
            packed = np.array(values)
            packed.setflags(write=False)
            for i, name in enumerate(_LIMITER_FIELDS):
                object.__setattr__(obj, name, packed[i, ...])
            return obj
        for name, value in zip(_LIMITER_FIELDS, values, strict=True):
            arr = np.array(value, dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(obj, name, arr)
        return obj

    def as_dict(self) -> dict[str, np.ndarray]:
        """The fields by name."""
        return {name: getattr(self, name) for name in _LIMITER_FIELDS}


#: LimiterParams' fields, in order.
_LIMITER_FIELDS = tuple(f.name for f in dataclasses.fields(LimiterParams))


class DeferredLimiter:
    """:class:`LimiterParams` made on first use: row ``index`` of a batch's checked columns.

    The native vector env decodes every robot's action at once and most robots never read their
    limiter as an object; this holds the place of one until something does (:func:`resolved`).

    Args:
        columns: {J, Jy, Js (rad/s^3), P (s), H (1/s): a list of floats, one per robot}.
        index: this robot's row.
        V: velocity limit, rad/s. A: acceleration limit, rad/s^2.
    """

    __slots__ = ("_columns", "_index", "_V", "_A")

    def __init__(self, columns: dict[str, list[float]], index: int, V: float, A: float) -> None:
        self._columns, self._index, self._V, self._A = columns, index, V, A

    def resolve(self) -> LimiterParams:
        """The :class:`LimiterParams` (:meth:`LimiterParams.trusted` of the row's floats)."""
        b = self._index
        return LimiterParams.trusted(V=self._V, A=self._A, **{k: v[b] for k, v in self._columns.items()})


class LimiterSlot:
    """A class's limiter attribute that takes a :class:`DeferredLimiter` too, and makes it on first read.

    ``limiter = LimiterSlot()`` in a class body: reading ``obj.limiter`` gives :class:`LimiterParams`.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self._key = "_" + name

    def __get__(self, obj: Any, owner: type | None = None) -> LimiterParams:
        if obj is None:
            return self  # type: ignore[return-value]
        lim = obj.__dict__[self._key]
        if isinstance(lim, DeferredLimiter):
            lim = obj.__dict__[self._key] = lim.resolve()
        return lim

    def __set__(self, obj: Any, limiter: LimiterParams | DeferredLimiter) -> None:
        obj.__dict__[self._key] = limiter


def resolved(limiter: LimiterParams | DeferredLimiter | None) -> LimiterParams | None:
    """``limiter`` as :class:`LimiterParams` (a :class:`DeferredLimiter` made now); None stays None."""
    return limiter.resolve() if isinstance(limiter, DeferredLimiter) else limiter


#: The control rate: the RTDE cycle of a UR e-series, Hz (ur_rtde's 500 Hz).
CONTROL_FREQUENCY = 500.0
#: The control period T = 1 / 500 Hz = 2 ms, s: the controller's, the plant's and the robot's.
CONTROL_PERIOD = 1.0 / CONTROL_FREQUENCY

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
    bad_p = p_min > limiter.P
    if np.any(bad_p):
        raise ValueError(
            "condition (28) violated: P >= A/J - T requires "
            f"P={_fmt(limiter.P)} s >= A/J - T = {_fmt(p_min)} s "
            f"(A={_fmt(limiter.A)} rad/s^2, J={_fmt(limiter.J)} rad/s^3, T={dt} s)"
        )
    if check_h:
        h_min = 1.0 / limiter.P
        if np.any(h_min > limiter.H):
            raise ValueError(
                "condition (28) violated: H >= 1/P requires "
                f"H={_fmt(limiter.H)} 1/s >= 1/P = {_fmt(h_min)} 1/s (P={_fmt(limiter.P)} s)"
            )
