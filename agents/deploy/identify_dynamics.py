"""The servo's bandwidth and the joint friction, for ``jerkadm identify``.

Two more small, slow experiments on one joint through the identification
session of :mod:`agents.deploy.identify` (the same RTDE plant and safety envelope),
each from rest and each undone, so the joint ends where it started:

1. **servo bandwidth**: a speedJ step of ``SERVO_STEP_SPEED`` rad/s (A* =
   ``SERVO_STEP_ACCELERATION``), held ``SERVO_STEP_HOLD`` s, then stopped and
   undone, ``SERVO_STEP_REPEATS`` times in each direction. The servo law of
   :mod:`jerkadm_env.robots.sim.plant` (the simulator's), with the gains of one closed-loop
   triple pole w = 2 pi f at the nominal inertia J (``SERVO_NOMINAL_INERTIA``)::

       u = k_t c - f_g(q) = J (3 w e_v + 3 w^2 e_p + w^3 integral(e_p)) + u_0 + u_1 t

   with e_v = v_r - v_s (rad/s), e_p = integral(v_r) - (q - q(0)) (rad) and
   u_0 + u_1 t the torque held at rest and the unknown start of the position
   reference. The fit needs no model of the joint's inertia or friction: it
   is the controller's law, read from what it commands (the current) and what
   it sees (v_r, q, v_s). f (Hz) is the 1-parameter least-squares fit (the
   offsets projected out) of each step; the value is their mean, its
   uncertainty the standard error over the steps combined with the fit's own.
2. **friction**: constant-speed moves at each of ``FRICTION_SPEEDS`` rad/s,
   out by ``FRICTION_TRAVEL`` rad and back; at constant speed the motor holds
   only friction, so the mean torque k_t c - f_g(q) of each move's steady part
   against its speed v is::

       tau = F_c sign(v) + b v + tau_0        (Nm; Nm, Nm s/rad, Nm)

   (tau_0: the gravity model's error at the pose, the same both ways). F_c
   (Coulomb) and b (viscous) are the weighted least-squares fit (each move's
   mean weighted by its standard error), with their standard errors.

Units: rad, rad/s, rad/s^2, A, Nm, Nm s/rad, s, Hz.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jerkadm_env.robots.sim.plant import SERVO_NOMINAL_INERTIA
from jerkadm_env.robots.ur3e import N_JOINTS

__all__ = ["measure_servo", "measure_friction", "fit_servo_bandwidth", "fit_friction", "servo_regressors"]

# --- servo step
#: The step, rad/s, its A*, rad/s^2, and how long it is held, s (the joint moves ~SPEED x HOLD rad).
SERVO_STEP_SPEED = 0.05
SERVO_STEP_ACCELERATION = 10.0
SERVO_STEP_HOLD = 0.1
#: Seconds at rest before each step, and recorded after its stop command (the servo settles).
SERVO_STEP_LEAD = 0.05
SERVO_STEP_TAIL = 0.1
#: Steps in each direction.
SERVO_STEP_REPEATS = 2
#: The search range of the bandwidth fit, Hz (log-spaced grid, then golden-section refinement).
BANDWIDTH_SEARCH = (1.0, 500.0)
BANDWIDTH_GRID = 200
GOLDEN_ITERATIONS = 60
#: Lags of the current reading behind the state tried by the fit, evenly over [0, T].
LAG_STEPS = 9
#: Relative error of the fit's sampled servo law (2 ms samples of a 6 ms closed loop, the lag on a
#: grid): on the simulator it recovers 10-50 Hz within this, noise aside; part of the uncertainty.
BANDWIDTH_MODEL_ERROR = 0.02

# --- friction ramp
#: Speeds of the constant-speed moves, rad/s (each both ways), and their A*, rad/s^2.
FRICTION_SPEEDS = (0.04, 0.08, 0.16)
FRICTION_ACCELERATION = 2.0
#: Travel of each move out (and back), rad.
FRICTION_TRAVEL = 0.06
#: Seconds after v_r reaches the speed (within REACHED_SPEED, rad/s) before the mean starts (the servo settles).
FRICTION_SETTLE = 0.05
REACHED_SPEED = 1e-9
#: Floor of a move's torque standard error in the weights, Nm (a noise-free simulation has none).
MIN_TORQUE_ERROR = 1e-3
#: Seconds at rest before each move.
FRICTION_LEAD = 0.05
#: Seconds at rest before each move: the previous one's stop at FRICTION_ACCELERATION, then FRICTION_LEAD.
FRICTION_REST = max(FRICTION_SPEEDS) / FRICTION_ACCELERATION + FRICTION_LEAD


def _torque(session, q: np.ndarray, current: np.ndarray, joint: int) -> np.ndarray:
    """The motor torque less the gravity model, k_t c - f_g(q), of ``joint`` per row, Nm."""
    return np.array(
        [session.k_c[joint] * c[joint] - session.gravity(x)[joint] for x, c in zip(q, current, strict=True)]
    )


def _record(session, joint: int, speeds: np.ndarray, acceleration: float) -> dict[str, np.ndarray]:
    """Command ``speeds[k]`` (rad/s) on ``joint`` cycle by cycle; the readings at each cycle's start."""
    cmd = np.zeros(N_JOINTS)
    rows: dict[str, list[np.ndarray]] = {"q": [], "qd": [], "current": [], "v_r": []}
    for speed in speeds:
        cmd[joint] = speed
        qd = session.plant.getActualQd()
        q, current, v_r = session.cycle(cmd, acceleration)
        for key, value in zip(rows, (q, qd, current, v_r), strict=True):
            rows[key].append(value)
    return {key: np.asarray(value) for key, value in rows.items()}


# ------------------------------------------------------------------ servo bandwidth
def servo_regressors(
    q: np.ndarray, qd: np.ndarray, v_r: np.ndarray, T: float, lag: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The servo law's regressors of one joint: e_v (rad/s), e_p (rad) and integral(e_p) (rad s).

    They hold when the current read at sample k is the torque the servo applied ``lag`` s (0 <= lag <= T)
    before it, under the v_r of the period before (samples every ``T`` s of q rad, qd rad/s, v_r rad/s;
    v_r[k] in force from sample k on).
    """
    v_prev = np.concatenate([[v_r[0]], v_r[:-1]])
    q_ref = q[0] + T * np.concatenate([[0.0], np.cumsum(v_r[:-1])]) - lag * v_prev

    def back(x: np.ndarray) -> np.ndarray:  # x(t_k - lag), linearly between the samples
        return x - (lag / T) * (x - np.concatenate([[x[0]], x[:-1]]))

    e_p = q_ref - back(q)
    integral = T * np.concatenate([[0.0], np.cumsum(e_p[:-1])])
    return v_prev - back(qd), e_p, integral


def fit_servo_bandwidth(
    u: np.ndarray, q: np.ndarray, qd: np.ndarray, v_r: np.ndarray, inertia: float, T: float
) -> dict[str, float]:
    """The bandwidth f (Hz) of the servo law u = J (3w e_v + 3w^2 e_p + w^3 integral) + u_0 + u_1 t.

    Here w = 2 pi f, fitted to the torques ``u`` (Nm) of one joint's record (q rad, qd rad/s, v_r rad/s,
    every ``T`` s), with the reading's lag (s, on a grid of LAG_STEPS in [0, T]) fitted too.

    ``inertia``: J, kg m^2. Returns {"bandwidth_hz", "std_error_hz" (from the residuals, the lag held),
    "lag_s", "residual_rms_Nm"}.
    """
    t = np.arange(len(u)) * T
    offsets = np.stack([np.ones_like(t), t], axis=1)

    def model(f: float, reg) -> np.ndarray:
        w = 2.0 * math.pi * f
        return inertia * (3.0 * w * reg[0] + 3.0 * w * w * reg[1] + w**3 * reg[2])

    def rss(f: float, reg) -> float:
        r = u - model(f, reg)
        coef, *_ = np.linalg.lstsq(offsets, r, rcond=None)
        return float(np.sum((r - offsets @ coef) ** 2))

    def best_f(reg) -> float:
        grid = np.geomspace(*BANDWIDTH_SEARCH, BANDWIDTH_GRID)
        i = int(np.argmin([rss(f, reg) for f in grid]))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        ratio = (math.sqrt(5.0) - 1.0) / 2.0
        for _ in range(GOLDEN_ITERATIONS):
            a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
            if rss(a, reg) < rss(b, reg):
                hi = b
            else:
                lo = a
        return 0.5 * (lo + hi)

    fits = []
    for lag in np.linspace(0.0, T, LAG_STEPS):
        reg = servo_regressors(q, qd, v_r, T, float(lag))
        f = best_f(reg)
        fits.append((rss(f, reg), f, float(lag), reg))
    rss_min, f, lag, reg = min(fits, key=lambda x: x[0])
    # standard error: the Jacobian of the model in (f, u_0, u_1) at the fit, s^2 (A^T A)^-1
    w = 2.0 * math.pi * f
    d_model = inertia * 2.0 * math.pi * (3.0 * reg[0] + 6.0 * w * reg[1] + 3.0 * w * w * reg[2])
    A = np.column_stack([d_model, offsets])
    dof = max(len(u) - A.shape[1] - 1, 1)
    cov = rss_min / dof * np.linalg.pinv(A.T @ A)
    return {
        "bandwidth_hz": f,
        "std_error_hz": float(math.sqrt(max(cov[0, 0], 0.0))),
        "lag_s": lag,
        "residual_rms_Nm": math.sqrt(rss_min / len(u)),
    }


def measure_servo(session, joint: int) -> dict[str, Any]:
    """Steps of SERVO_STEP_SPEED on ``joint`` from rest, both ways, each undone; the bandwidth fit of each.

    Returns {"bandwidth_hz": mean, "bandwidth_std_error_hz": its uncertainty, "steps_hz": each step's,
    "fit_std_error_hz": each fit's, "joint", "inertia"}.
    """
    T = session.T
    lead, hold, tail = (int(round(x / T)) for x in (SERVO_STEP_LEAD, SERVO_STEP_HOLD, SERVO_STEP_TAIL))
    inertia = float(SERVO_NOMINAL_INERTIA[joint])
    fits = []
    for sign in (1.0, -1.0) * SERVO_STEP_REPEATS:
        for direction in (sign, -sign):  # the step, then the same step back: the joint returns
            session.hold(SERVO_STEP_LEAD, SERVO_STEP_ACCELERATION)
            speeds = np.concatenate([np.zeros(lead), np.full(hold, direction * SERVO_STEP_SPEED), np.zeros(tail)])
            rec = _record(session, joint, speeds, SERVO_STEP_ACCELERATION)
            if direction == sign:
                u = _torque(session, rec["q"], rec["current"], joint)
                fits.append(
                    fit_servo_bandwidth(u, rec["q"][:, joint], rec["qd"][:, joint], rec["v_r"][:, joint], inertia, T)
                )
    steps = np.array([fit["bandwidth_hz"] for fit in fits])
    fit_se = np.array([fit["std_error_hz"] for fit in fits])
    mean = float(np.mean(steps))
    spread = float(np.std(steps, ddof=1) / math.sqrt(len(steps))) if len(steps) > 1 else 0.0
    sigma = math.sqrt(spread**2 + float(np.mean(fit_se**2)) + (BANDWIDTH_MODEL_ERROR * mean) ** 2)
    return {
        "joint": joint,
        "inertia_kg_m2": inertia,
        "steps_hz": steps.tolist(),
        "fit_std_error_hz": fit_se.tolist(),
        "lag_s": [fit["lag_s"] for fit in fits],
        "residual_rms_Nm": [fit["residual_rms_Nm"] for fit in fits],
        "bandwidth_hz": mean,
        "bandwidth_std_error_hz": sigma,
    }


# ------------------------------------------------------------------ friction
def fit_friction(speeds, torques, torque_std_errors) -> dict[str, float]:
    """Weighted least squares tau = F_c sign(v) + b v + tau_0 over moves at ``speeds`` (rad/s).

    The moves hold mean ``torques`` (Nm) with standard errors ``torque_std_errors`` (Nm).

    Returns F_c (Nm), b (Nm s/rad), tau_0 (Nm) and the standard errors of F_c and b: from the weights,
    scaled up by the residuals where they scatter more than the weights say (the Birge ratio).
    """
    v, tau = np.asarray(speeds, dtype=float), np.asarray(torques, dtype=float)
    weight = 1.0 / np.maximum(np.asarray(torque_std_errors, dtype=float), MIN_TORQUE_ERROR) ** 2
    A = np.column_stack([np.sign(v), v, np.ones_like(v)])
    normal = A.T @ (weight[:, None] * A)
    coef = np.linalg.solve(normal, A.T @ (weight * tau))
    dof = max(len(v) - A.shape[1], 1)
    birge2 = max(float(np.sum(weight * (tau - A @ coef) ** 2)) / dof, 1.0)
    se = np.sqrt(np.maximum(np.diag(np.linalg.inv(normal)) * birge2, 0.0))
    return {
        "coulomb_Nm": float(coef[0]),
        "viscous_Nm_s_per_rad": float(coef[1]),
        "offset_Nm": float(coef[2]),
        "coulomb_std_error_Nm": float(se[0]),
        "viscous_std_error_Nm_s_per_rad": float(se[1]),
    }


def measure_friction(session, joint: int) -> dict[str, Any]:
    """Constant-speed moves of ``joint`` at each FRICTION_SPEEDS, out by FRICTION_TRAVEL and back, from rest.

    Returns the fit of :func:`fit_friction` with the moves' speeds (rad/s) and mean held torques (Nm).
    """
    T = session.T
    settle = int(round(FRICTION_SETTLE / T))
    speeds, torques, errors = [], [], []
    for speed in FRICTION_SPEEDS:
        n = int(round(FRICTION_TRAVEL / speed / T))
        for direction in (1.0, -1.0):  # out, then back
            session.hold(FRICTION_REST, FRICTION_ACCELERATION)
            rec = _record(session, joint, np.full(n, direction * speed), FRICTION_ACCELERATION)
            reached = np.flatnonzero(np.abs(rec["v_r"][:, joint] - direction * speed) <= REACHED_SPEED)
            if len(reached) == 0 or reached[0] + settle >= n:
                raise ValueError(f"a move at {speed} rad/s over {FRICTION_TRAVEL} rad never reached a steady speed")
            steady = slice(reached[0] + settle, n)
            speeds.append(float(np.mean(rec["qd"][steady, joint])))
            held = _torque(session, rec["q"][steady], rec["current"][steady], joint)
            torques.append(float(np.mean(held)))
            errors.append(float(np.std(held, ddof=1) / math.sqrt(len(held))))
        session.hold(FRICTION_REST, FRICTION_ACCELERATION)
    fit = fit_friction(speeds, torques, errors)
    return {"joint": joint, "speeds_rad_s": speeds, "torques_Nm": torques, "torque_std_errors_Nm": errors, **fit}
