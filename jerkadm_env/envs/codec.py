"""The action codec: a point of [-1, 1]^5 (or ^30) <-> limiter parameters, feasible by construction.

Pure and small: no env, no MuJoCo. The tuning env, the baselines and a
deployment on a real robot use the same mapping.

Each group of five numbers a, with u = (a + 1)/2 in [0, 1], maps log-scaled to

| idx | parameter | range | unit |
|-----|-----------|-------|------|
| 0 | J   | J_MIN .. J_MAX = 30 .. 3000 | rad/s^3 |
| 1 | J_y | J * JY_RATIO_MIN^(1-u) : 0.01 J .. J (u = 1 is cN) | rad/s^3 |
| 2 | J_s | JS_MIN .. JS_MAX = 10 .. 10000 | rad/s^3 |
| 3 | P   | A/J - T + P_MARGIN .. P_MAX = 0.25 | s |
| 4 | H   | 1/P .. H_MAX = 20000 | 1/s |

so every point satisfies J_y <= J and condition (28), P >= A/J - T and
H >= 1/P. V and A are the codec's (Table 1: 1.5 rad/s, 5 rad/s^2).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.admittance import limiter_coefficients
from ..control.compiled import limiter_rows
from ..control.layout import C_VV, N_COEFFS
from ..control.params import CONTROL_PERIOD, TABLE1_A, TABLE1_V, DeferredLimiter, LimiterParams

__all__ = [
    "ActionCodec",
    "J_MIN",
    "J_MAX",
    "JS_MIN",
    "JS_MAX",
    "JY_RATIO_MIN",
    "P_MAX",
    "H_MAX",
    "P_MARGIN",
    "N_PARAMS",
    "decode_batch",
]

J_MIN, J_MAX = 30.0, 3000.0  # rad/s^3
JS_MIN, JS_MAX = 10.0, 10000.0  # rad/s^3
JY_RATIO_MIN = 0.01  # Jy / J at the bottom of its range
P_MAX = 0.25  # s; >= A/J_MIN - T + margin for A = 5 rad/s^2
H_MAX = 20000.0  # 1/s; >= 1/P at the smallest P
P_MARGIN = 1e-4  # s, P >= A/J - T + P_MARGIN keeps (28) strict
#: Numbers per parameter group (J, J_y, J_s, P, H).
N_PARAMS = 5
#: Slack of the inverse mapping's range check (normalised units).
RANGE_TOLERANCE = 1e-9
#: The UR e-series control period T, s.
DEFAULT_PERIOD = CONTROL_PERIOD


def _columns(actions: np.ndarray, A, dt) -> dict[str, np.ndarray]:
    """Decode clipped actions (rows, N_PARAMS) into the limiter's parameter columns.

    J, J_y, J_s (rad/s^3), P (s) and H (1/s) of the clipped actions, each (rows,);
    A (rad/s^2) and dt (s): scalars or (rows,). Row by row the same numbers for any number of rows.
    """
    u = (actions + 1.0) / 2.0
    J = J_MIN * (J_MAX / J_MIN) ** u[:, 0]
    Jy = J * JY_RATIO_MIN ** (1.0 - u[:, 1])
    Js = JS_MIN * (JS_MAX / JS_MIN) ** u[:, 2]
    p_lo = np.maximum(A / J - dt, 0.0) + P_MARGIN
    P = p_lo * (P_MAX / p_lo) ** u[:, 3]
    h_lo = 1.0 / P
    H = h_lo * (H_MAX / h_lo) ** u[:, 4]
    Jy = np.minimum(Jy, J)  # exact at u = 1 despite rounding
    return {"J": J, "P": P, "H": H, "Js": Js, "Jy": Jy}


def decode_batch(codecs: list[ActionCodec], u: np.ndarray, joints: list, with_arrays: bool = False) -> Any:
    """:meth:`ActionCodec.decode_u` of B robots in one numpy pass (the native vector env's step).

    The same limiters, robot by robot, as B calls, each with its coefficient rows C_VV..C_JY
    ((8, 1) for one group, else (8, n_c): those of :func:`limiter_coefficients`, for
    :meth:`jerkadm_env.tasks.experiment.Experiment.run`), or None where (28) fails somewhere in
    the batch (the controller's checked path then raises with the numbers).

    Args:
        codecs: each robot's codec (the same number of groups).
        u: (B, size) parameters in [0, 1] units.
        joints: each robot's controlled joints (read for per-joint groups only).
        with_arrays: also return the batch's arrays: (the list, {J, Jy, Js (rad/s^3), P (s), H (1/s):
            (B,) floats}, the (B, 8, 1) coefficient rows), the arrays None for per-joint groups
            (the rows also where (28) fails); for one group, each limiter is then a
            :class:`DeferredLimiter` of the same numbers.
    """
    groups, dt = codecs[0].groups, codecs[0].dt
    if any(c.groups != groups or c.dt != dt for c in codecs):
        raise ValueError("decode_batch needs codecs with the same number of groups and the same control period")
    actions = np.clip(2.0 * np.asarray(u, dtype=np.float64) - 1.0, -1.0, 1.0).reshape(-1, N_PARAMS)
    if groups == 1:  # each robot's floats and its (8, 1) rows: views of the batch's arrays
        A, V = np.array([c.A for c in codecs]), np.array([c.V for c in codecs])
        cols = _columns(actions, A, dt)
        written = np.empty((len(codecs), N_COEFFS - C_VV, 1))
        # limiter_coefficients' operations, compiled, written robot by robot; and the test of (28)
        broken = limiter_rows(V, A, cols["J"], cols["P"], cols["H"], cols["Js"], cols["Jy"], dt, written[:, :, 0].T)
        per_robot = None if broken else written  # a broken (28) somewhere: the controller's checked path names it
        floats = {k: v.tolist() for k, v in cols.items()}
        out: list[tuple[Any, np.ndarray | None]] = []
        for b, codec in enumerate(codecs):
            rows = None if per_robot is None else per_robot[b]
            if with_arrays:  # made when read: the vector env's robots mostly never read theirs
                out.append((DeferredLimiter(floats, b, codec.V, codec.A), rows))
                continue
            fields: dict[str, Any] = {k: v[b] for k, v in floats.items()}
            out.append((LimiterParams.trusted(V=codec.V, A=codec.A, **fields), rows))
        return (out, cols, per_robot) if with_arrays else out
    A = np.repeat(np.array([c.A for c in codecs]), groups)
    cols = _columns(actions, A, dt)
    V = np.repeat(np.array([c.V for c in codecs]), groups)
    coeffs: np.ndarray | None = np.ascontiguousarray(
        np.moveaxis(limiter_coefficients(LimiterParams.trusted(V=V, A=A, **cols), dt, V.shape), 0, 1)
    )
    if np.any(A / cols["J"] - dt > cols["P"]) or np.any(1.0 / cols["P"] > cols["H"]):
        coeffs = None  # a broken (28) somewhere: the controller's checked path names it
    out = []
    for b, codec in enumerate(codecs):
        sel = b * groups + np.asarray(list(joints[b]), dtype=np.intp)
        rows = None if coeffs is None else np.ascontiguousarray(coeffs[sel].T)
        out.append((LimiterParams.trusted(V=codec.V, A=codec.A, **{k: v[sel] for k, v in cols.items()}), rows))
    return (out, None, None) if with_arrays else out


class ActionCodec:
    """action <-> :class:`LimiterParams` for ``groups`` parameter groups.

    Args:
        groups: 1 (one setting for every joint) or the number of joints.
        V: velocity limit, rad/s. A: acceleration limit, rad/s^2.
        dt: control period T, s.

    Raises:
        ValueError: when A is too large for the ranges ((28) needs
            P >= A/J_MIN - T, above P_MAX).
    """

    def __init__(self, groups: int = 1, V: float = TABLE1_V, A: float = TABLE1_A, dt: float = DEFAULT_PERIOD) -> None:
        if int(groups) != groups or groups < 1:
            raise ValueError(f"groups must be a positive integer, got {groups!r}")
        p_lo = A / J_MIN - dt + P_MARGIN
        if p_lo >= P_MAX:
            raise ValueError(
                f"A = {A} rad/s^2 is too large for the action ranges: condition (28) needs "
                f"P >= A/J_MIN - T = {p_lo - P_MARGIN:.4f} s, above P_MAX = {P_MAX} s"
            )
        self.groups, self.V, self.A, self.dt = int(groups), float(V), float(A), float(dt)
        self.size = N_PARAMS * self.groups

    def check(self, action) -> np.ndarray:
        """The action as float64 (size,) clipped to [-1, 1]; ValueError on a wrong shape, NaN or inf."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (self.size,):
            raise ValueError(f"action must have shape ({self.size},), got {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        return np.clip(a, -1.0, 1.0)

    def to_params(self, action) -> LimiterParams:
        """Limiter parameters for an action (clipped to [-1, 1]).

        Scalars for one group, arrays of shape (groups,) otherwise; J_y <= J and (28) hold.
        """
        return LimiterParams(**self._fields(action))

    def decode_u(self, u: np.ndarray, joints) -> LimiterParams:
        """The limiter of ``u`` (parameters in [0, 1] units; the action 2u - 1).

        Per-joint fields cut to the controlled ``joints``: :meth:`to_params` in the same operations, without the
        constructor's checks, which hold by construction (the env's per-step path).

        Raises:
            ValueError: an action of the wrong shape, NaN or inf (as :meth:`check`).
        """
        fields = self._fields(2.0 * np.asarray(u, dtype=np.float64) - 1.0)
        if self.groups > 1:
            j = list(joints)
            fields = {k: v[j] if isinstance(v, np.ndarray) else v for k, v in fields.items()}
        return LimiterParams.trusted(**fields)

    def _fields(self, action) -> dict[str, Any]:
        """The fields of :meth:`to_params` (floats for one group, else (groups,) arrays)."""
        vals: dict[str, Any] = {
            "V": self.V,
            "A": self.A,
            **_columns(self.check(action).reshape(-1, N_PARAMS), self.A, self.dt),
        }
        if self.groups == 1:
            vals = {k: (float(v[0]) if isinstance(v, np.ndarray) else v) for k, v in vals.items()}
        return vals

    def to_action(self, limiter: LimiterParams) -> np.ndarray:
        """The action (float32) that :meth:`to_params` maps to ``limiter``.

        Raises:
            ValueError: if a parameter lies outside the action's ranges.
        """
        f = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), (self.groups,)) for k, v in limiter.as_dict().items()}
        J, Jy, Js, P, H = f["J"], f["Jy"], f["Js"], f["P"], f["H"]
        p_lo = np.maximum(f["A"] / J - self.dt, 0.0) + P_MARGIN
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.stack(
                [
                    np.log(J / J_MIN) / math.log(J_MAX / J_MIN),
                    1.0 - np.log(Jy / J) / math.log(JY_RATIO_MIN),
                    np.log(Js / JS_MIN) / math.log(JS_MAX / JS_MIN),
                    np.log(P / p_lo) / np.log(P_MAX / p_lo),
                    np.log(H * P) / np.log(H_MAX * P),
                ],
                axis=1,
            )
        if np.any(u < -RANGE_TOLERANCE) or np.any(u > 1 + RANGE_TOLERANCE) or not np.all(np.isfinite(u)):
            raise ValueError(
                "limiter parameters outside the action ranges "
                f"(J {J_MIN}..{J_MAX}, Jy {JY_RATIO_MIN}J..J, Js {JS_MIN}..{JS_MAX}, "
                f"P A/J-T+{P_MARGIN}..{P_MAX}, H 1/P..{H_MAX}): normalised {np.round(u, 4).tolist()}"
            )
        return (2.0 * np.clip(u, 0.0, 1.0) - 1.0).reshape(-1).astype(np.float32)
