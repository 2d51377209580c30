"""Describing function (30) and harmonic balance (33) of the controller (24).

Pure numpy; no MuJoCo. Sec. 3.4 of Mae & Kikuuwe analyses the controller
(24) in contact with a stiff environment by the describing-function method:

- :func:`describing_function` evaluates Psi(U, omega) of eq. (30) by running
  :class:`~jerkadm_env.control.admittance.JerkLimitedAdmittance` on the sinusoidal
  force (29), many (U, omega) pairs at once as one batch.
- :func:`linear_transfer_function` is the z-domain transfer function of the
  linear proxy (24a), the small-signal limit of (30) in discrete time
  (ERRATA, "Numbers worth knowing"); :func:`continuous_transfer_function` is
  the right-hand side of (31), its continuous-time counterpart.
- :func:`harmonic_balance` solves (33), Ke P(j omega) Psi(U, omega) = -1, for
  the amplitude U and angular frequency omega of a limit cycle.
- :func:`delay_plant` is the frequency response of a pure deadtime, to first
  order the UR3e speedJ interface of Sec. 4.

Units
-----
Force (joint torque) amplitudes U in Nm, angular frequencies omega in rad/s,
frequencies in Hz, positions in rad, times in s. Psi and the transfer
functions are in rad/Nm (position out per force in); a plant response P is
dimensionless (rad of robot position per rad of command); an environment
stiffness Ke is in Nm/rad, so Ke P Psi is dimensionless.

Sign conventions
----------------
The force fed to the controller is f = -Ke p, with p the robot position: an
environment pushing back on penetration (p > 0 gives f < 0). The loop is then
q = Psi f, p = P q, f = -Ke p, its open-loop transfer function is
-Ke P Psi, and a self-sustained oscillation of f at (U, omega) needs
Ke P(j omega) Psi(U, omega) = -1 + 0j, eq. (33). Phasors use
x_k = Re(X exp(j k omega T)), so a deadtime of tau seconds is
P = exp(-j omega tau) and a phase lag is a negative argument.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from .admittance import AdmittanceParams, JerkLimitedAdmittance, LimiterParams, Variant
from .params import CONTROL_PERIOD

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_PERIODS",
    "SETTLE_TIME_CONSTANTS",
    "MIN_SETTLE_PERIODS",
    "DEFAULT_OMEGA_GRID",
    "DEFAULT_U_GRID",
    "RESIDUAL_TOL",
    "NEWTON_TOL",
    "LimitCycle",
    "describing_function",
    "default_settle_time",
    "linear_transfer_function",
    "continuous_transfer_function",
    "delay_plant",
    "harmonic_balance",
    "limit_cycles",
]

#: Control period of the UR e-series RTDE interface, s.
DEFAULT_DT = CONTROL_PERIOD

#: Default number of whole periods of the input over which (30) is evaluated.
DEFAULT_PERIODS = 4

#: Default settling time, in time constants of the proxy's slowest decaying
#: mode (see :func:`default_settle_time`). (1 + x) exp(-x) at x = 20 is
#: 4.3e-8: even a repeated (critically damped) pole, as in Table 1, has
#: decayed to below 1e-7 of its initial size.
SETTLE_TIME_CONSTANTS = 20.0

#: The settling transient always spans at least this many input periods, s/s.
MIN_SETTLE_PERIODS = 2

#: Default angular-frequency grid of :func:`harmonic_balance`, rad/s:
#: 56 points log-spaced from 0.2 Hz to 120 Hz (about half the 250 Hz Nyquist
#: frequency of T = 2 ms). The low end matters: with Table 1 and a 6 ms
#: deadtime the limit cycle is a velocity-limited one near 0.66 Hz.
DEFAULT_OMEGA_GRID = 2.0 * np.pi * np.logspace(np.log10(0.2), np.log10(120.0), 56)

#: Default force-amplitude grid of :func:`harmonic_balance`, Nm: 41 points
#: log-spaced over 1e-4 .. 1e4 Nm, from far inside the unsaturated regime of
#: Table 1 to deep saturation.
DEFAULT_U_GRID = np.logspace(-4.0, 4.0, 41)

#: A refined harmonic-balance solution is accepted when |Ke P Psi + 1|
#: (dimensionless) is below this. In saturation Psi is only known to a few
#: 1e-3 (the instants at which bounds switch are quantised to ticks), and the
#: describing-function method itself is good to tens of percent, so 1 % is
#: strict enough.
RESIDUAL_TOL = 1e-2

#: The Newton refinement stops when |(log|h|, arg h)| is below this.
NEWTON_TOL = 1e-3

#: Number of damping factors tried per Newton step.
LINE_SEARCH = 5

#: Two refined solutions closer than this in log U and (relatively) in omega
#: are one solution reached from two grid cells.
DUPLICATE_LOG_U = 0.1
DUPLICATE_REL_OMEGA = 0.03

#: Finite-difference steps of the Newton Jacobian: in log U, and relative in omega.
NEWTON_STEP_LOGU = 2e-2
NEWTON_STEP_OMEGA = 5e-3


@dataclasses.dataclass(frozen=True)
class LimitCycle:
    """A solution of the harmonic-balance equation (33).

    Attributes:
        U: amplitude of the force oscillation f, Nm.
        omega: its angular frequency, rad/s.
        frequency_hz: omega / (2 pi), Hz.
        residual: |Ke P(j omega) Psi(U, omega) + 1| at the solution, dimensionless.
    """

    U: float
    omega: float
    frequency_hz: float
    residual: float


# ---------------------------------------------------------------- linear parts
def _adm_floats(admittance: AdmittanceParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.asarray(admittance.M), np.asarray(admittance.B), np.asarray(admittance.K)


def linear_transfer_function(omega, admittance: AdmittanceParams | None = None, dt: float = DEFAULT_DT):
    """z-domain transfer function f -> q of the linear proxy (24a), rad/Nm.

    G(z) = T^2 / ((M + B T + K T^2) - (2 M + B T) z^-1 + M z^-2) at
    z = exp(j omega T): the small-signal limit of Psi in (30) (ERRATA,
    "Numbers worth knowing"); with Table 1 and T = 2 ms, |G| = 0.015833 rad/Nm
    at 5 Hz.

    Args:
        omega: angular frequency, rad/s (array-like).
        admittance: M (kg m^2), B (Nm s/rad), K (Nm/rad); default Table 1.
        dt: control period T, s.

    Returns:
        complex ndarray of omega's shape, rad/Nm.
    """
    admittance = AdmittanceParams.table1() if admittance is None else admittance
    M, B, K = _adm_floats(admittance)
    T = float(dt)
    zinv = np.exp(-1j * np.asarray(omega, dtype=np.float64) * T)
    return T * T / ((M + B * T + K * T * T) - (2.0 * M + B * T) * zinv + M * zinv * zinv)


def continuous_transfer_function(omega, admittance: AdmittanceParams | None = None):
    """Continuous transfer function f -> q of the linear admittance (5), rad/Nm.

    1 / (K - M omega^2 + j B omega), the right-hand side of (31); with Table 1,
    |.| = 0.015953 rad/Nm at 5 Hz.

    Args:
        omega: angular frequency, rad/s (array-like).
        admittance: M (kg m^2), B (Nm s/rad), K (Nm/rad); default Table 1.
    """
    admittance = AdmittanceParams.table1() if admittance is None else admittance
    M, B, K = _adm_floats(admittance)
    w = np.asarray(omega, dtype=np.float64)
    return 1.0 / (K - M * w * w + 1j * B * w)


def delay_plant(deadtime: float, dt: float = DEFAULT_DT) -> Callable[[np.ndarray], np.ndarray]:
    """Frequency response of a pure deadtime: P(j omega) = exp(-j omega deadtime).

    To first order this is the UR3e speedJ interface (6 ms = 3 ticks of 2 ms).
    In the sampled loop p_k = q_{k-d} with deadtime = d T this is exact at
    z = exp(j omega T).

    Args:
        deadtime: the delay, s (>= 0).
        dt: the control period T, s; the returned function rejects angular
            frequencies outside (0, pi/T], which a sampled loop cannot carry.

    Returns:
        P(omega) -> complex ndarray (dimensionless), omega in rad/s.
    """
    deadtime = float(deadtime)
    dt = float(dt)
    if not (np.isfinite(deadtime) and deadtime >= 0.0):
        raise ValueError(f"deadtime must be a finite non-negative time in s, got {deadtime!r}")
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive period in s, got {dt!r}")
    nyquist = np.pi / dt

    def plant(omega):
        w = np.asarray(omega, dtype=np.float64)
        if np.any(w <= 0.0) or np.any(w > nyquist * (1 + 1e-12)):
            raise ValueError(f"omega must lie in (0, pi/T] = (0, {nyquist:.6g}] rad/s")
        return np.exp(-1j * w * deadtime)

    plant.deadtime = deadtime  # type: ignore[attr-defined]
    plant.dt = dt  # type: ignore[attr-defined]
    return plant


# ---------------------------------------------------------------- describing function
def default_settle_time(admittance: AdmittanceParams | None = None) -> float:
    """The default settling time of :func:`describing_function`, s.

    SETTLE_TIME_CONSTANTS time constants of the slowest decaying mode of the
    proxy M s^2 + B s + K: tau = 1 / min |Re s| over its roots with Re s < 0.
    For Table 1 (critically damped, double root at -B/2M = -4 1/s) tau is
    0.25 s and the settling time 5 s. A root at s = 0 (K = 0, the
    mass-damper of Fig. 1(c)) is left out: it only shifts q by a constant,
    which the evaluation of (30) removes. With B = 0 no mode decays and a
    ValueError asks for an explicit settle_time.
    """
    admittance = AdmittanceParams.table1() if admittance is None else admittance
    M, B, K = (np.ravel(x).astype(float) for x in _adm_floats(admittance))
    M, B, K = np.broadcast_arrays(M, B, K)
    taus = []
    for m, b, k in zip(M, B, K, strict=True):
        roots = np.roots([m, b, k])
        decaying = roots.real[roots.real < -1e-12]
        if decaying.size == 0:
            raise ValueError("the proxy has no decaying mode (B = 0): pass settle_time explicitly")
        taus.append(1.0 / np.min(-decaying))
    return SETTLE_TIME_CONSTANTS * float(max(taus))


def _window_lengths(omega: np.ndarray, dt: float, periods: int) -> np.ndarray:
    """Samples per evaluation window: round(periods * 2 pi / (omega T)), >= 3."""
    n = np.rint(periods * 2.0 * np.pi / (omega * dt)).astype(np.int64)
    return np.maximum(n, 3)


def _simulate_psi(
    U: np.ndarray,
    omega: np.ndarray,
    n_window: np.ndarray,
    n_settle: np.ndarray,
    admittance: AdmittanceParams,
    limiter: LimiterParams,
    dt: float,
    variant: Variant,
) -> np.ndarray:
    """Evaluate (30) for flat arrays of one length, batching by run length.

    Elements whose runs (settle + window, in ticks) have about the same
    length (within a factor 2) are simulated together, so a grid spanning
    decades of omega does not run its fast elements for as long as its
    slowest one.
    """
    U, omega, n_window, n_settle = (np.ravel(a) for a in np.broadcast_arrays(U, omega, n_window, n_settle))
    total = n_settle + n_window
    group = np.floor(np.log2(total)).astype(int)
    out = np.empty(U.shape, dtype=np.complex128)
    for gid in np.unique(group):
        sel = group == gid
        out[sel] = _simulate_batch(U[sel], omega[sel], n_window[sel], n_settle[sel], admittance, limiter, dt, variant)
    return out


def _simulate_batch(
    U: np.ndarray,
    omega: np.ndarray,
    n_window: np.ndarray,
    n_settle: np.ndarray,
    admittance: AdmittanceParams,
    limiter: LimiterParams,
    dt: float,
    variant: Variant,
) -> np.ndarray:
    """Run one batch of the controller and evaluate (30) on each element's window (1-D arrays)."""
    shape = U.shape
    ctrl = JerkLimitedAdmittance(admittance, limiter, dt, n_dof=1, variant=variant)
    ctrl.reset(np.zeros(shape + (1,)))
    theta = (omega * dt)[..., None]  # rad per tick
    amp = U[..., None]
    first = n_settle[..., None]
    last = (n_settle + n_window)[..., None]
    n_start = int(n_settle.min())
    n_end = int(last.max())
    # Running sums for the least-squares projection onto {cos, sin, 1}.
    g = np.zeros(shape + (1, 6))  # cc, ss, cs, c, s, n
    r = np.zeros(shape + (1, 3))  # qc, qs, q
    for k in range(n_end):
        ck = np.cos(k * theta)
        q = ctrl.step(amp * ck, 0.0)
        if k < n_start:
            continue
        w = ((k >= first) & (k < last)).astype(np.float64)
        sk = np.sin(k * theta)
        wc, ws = w * ck, w * sk
        g[..., 0] += wc * ck
        g[..., 1] += ws * sk
        g[..., 2] += wc * sk
        g[..., 3] += wc
        g[..., 4] += ws
        g[..., 5] += w
        r[..., 0] += wc * q
        r[..., 1] += ws * q
        r[..., 2] += w * q
    if not np.all(np.isfinite(r)):
        raise FloatingPointError("the controller's output was not finite")
    cc, ss, cs, c, s, n = np.moveaxis(g[..., 0, :], -1, 0)
    gram = np.stack([np.stack([cc, cs, c], -1), np.stack([cs, ss, s], -1), np.stack([c, s, n], -1)], -2)
    coef = np.linalg.solve(gram, r[..., 0, :, None])[..., 0]
    # q_k ~ a cos + b sin + c0 = Re(U Psi e^{j k theta}) + c0  =>  Psi = (a - j b)/U
    return (coef[..., 0] - 1j * coef[..., 1]) / U


def describing_function(
    U,
    omega,
    *,
    admittance: AdmittanceParams | None = None,
    limiter: LimiterParams | None = None,
    dt: float = DEFAULT_DT,
    variant: Variant | str = Variant.PROPOSED,
    settle_time: float | None = None,
    periods: int = DEFAULT_PERIODS,
) -> np.ndarray:
    """The describing function Psi(U, omega) of the controller, eq. (30), rad/Nm.

    The controller starts at rest at q = 0 with p_d = 0 and f_d = 0 and is
    driven by f_k = U cos(k omega T), k = 0, 1, ... (29). The first
    n = ceil(settle_time / T) samples are discarded as the settling
    transient; (30) is evaluated over the next N samples, all (U, omega)
    pairs being one batch of the controller.

    Window and non-integer periods: the period 2 pi / (omega T) is in general
    not a whole number of ticks. N = round(periods * 2 pi / (omega T)) is
    the whole number of samples closest to ``periods`` periods, so the
    window misses whole periods by at most half a sample. The fundamental is
    then taken as the least-squares fit q_k ~ a cos(k omega T) +
    b sin(k omega T) + c over the window, Psi = (a - j b) / U. When N samples
    are exactly whole periods (e.g. 5 Hz at T = 2 ms, 100 ticks a period), the
    three basis sequences are orthogonal over the window and this is (30)
    exactly as written; otherwise it removes the leakage that (30) would
    suffer (of order 1/N) from the negative-frequency half of the fundamental
    and from a constant offset of q, leaving only the (much smaller) leakage
    of the response's harmonics.

    Settling in saturation: the default settling time covers the linear
    proxy's transient. Where the limits are active but the velocity does not
    reach +-V (e.g. U ~ 1..100 Nm at 10..40 Hz with Table 1), the constant
    parts of v and a are only weakly restored and can take much longer to
    settle (or drift); pass a longer settle_time there and check convergence.

    Args:
        U: force amplitude, Nm (> 0); broadcast against omega.
        omega: angular frequency, rad/s, in (0, pi/T).
        admittance: M, B, K; default Table 1.
        limiter: V, A, J, P, H, Js, Jy; default Table 1 (unused by "linear").
        dt: control period T, s.
        variant: "proposed" (cP), "simple" (cN) or "linear".
        settle_time: discarded transient, s. Default
            :func:`default_settle_time` (20 time constants of the proxy's
            slowest mode: 5 s for Table 1), and for each element never
            less than MIN_SETTLE_PERIODS periods of its input.
        periods: whole periods of the input in the evaluation window (>= 1).

    Returns:
        complex ndarray of the broadcast shape of U and omega, rad/Nm (a
        0-d array for scalar inputs).
    """
    admittance = AdmittanceParams.table1() if admittance is None else admittance
    limiter = LimiterParams.table1() if limiter is None else limiter
    U_b, w_b = np.broadcast_arrays(np.asarray(U, dtype=np.float64), np.asarray(omega, dtype=np.float64))
    _check_inputs(U_b, w_b, dt)
    if int(periods) != periods or periods < 1:
        raise ValueError(f"periods must be a positive integer, got {periods!r}")
    if U_b.size == 0:
        return np.zeros(U_b.shape, dtype=np.complex128)
    n_window = _window_lengths(w_b, dt, int(periods))
    n_settle = _settle_steps(settle_time, admittance, w_b, dt)
    psi = _simulate_psi(U_b, w_b, n_window, n_settle, admittance, limiter, float(dt), Variant(variant))
    return psi.reshape(U_b.shape)


def _check_inputs(U: np.ndarray, omega: np.ndarray, dt: float) -> None:
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive period in s, got {dt!r}")
    if not (np.all(np.isfinite(U)) and np.all(U > 0.0)):
        raise ValueError("U must be positive and finite (Nm)")
    if not (np.all(np.isfinite(omega)) and np.all(omega > 0.0) and np.all(omega < np.pi / dt)):
        raise ValueError(f"omega must lie in (0, pi/T) = (0, {np.pi / dt:.6g}) rad/s")


def _settle_steps(settle_time: float | None, admittance: AdmittanceParams, omega: np.ndarray, dt: float) -> np.ndarray:
    """Discarded ticks per element (array of omega's shape)."""
    if settle_time is None:
        t = np.maximum(default_settle_time(admittance), MIN_SETTLE_PERIODS * 2.0 * np.pi / omega)
    else:
        if not (np.isfinite(settle_time) and settle_time >= 0.0):
            raise ValueError(f"settle_time must be a non-negative time in s, got {settle_time!r}")
        t = np.full(np.shape(omega), float(settle_time))
    return np.ceil(t / dt - 1e-9).astype(np.int64)


# ---------------------------------------------------------------- harmonic balance
def _log_residual(h: np.ndarray) -> np.ndarray:
    """(log|h|, arg h) of h = -Ke P Psi, stacked on a last axis; zero at a solution of (33)."""
    return np.stack([np.log(np.abs(h)), np.angle(h)], -1)


def limit_cycles(
    plant_response: Callable[[np.ndarray], np.ndarray],
    Ke: float,
    *,
    omega_grid=None,
    U_grid=None,
    admittance: AdmittanceParams | None = None,
    limiter: LimiterParams | None = None,
    dt: float = DEFAULT_DT,
    variant: Variant | str = Variant.PROPOSED,
    settle_time: float | None = None,
    periods: int = DEFAULT_PERIODS,
    max_iter: int = 12,
) -> tuple[LimitCycle, ...]:
    """All stable solutions of (33) bracketed on the grid, by increasing U.

    See :func:`harmonic_balance`, which returns the first of them.
    """
    admittance = AdmittanceParams.table1() if admittance is None else admittance
    limiter = LimiterParams.table1() if limiter is None else limiter
    Ke = float(Ke)
    if not (np.isfinite(Ke) and Ke > 0.0):
        raise ValueError(f"Ke must be a positive stiffness in Nm/rad, got {Ke!r}")
    w_grid = np.sort(np.asarray(DEFAULT_OMEGA_GRID if omega_grid is None else omega_grid, dtype=float))
    u_grid = np.sort(np.asarray(DEFAULT_U_GRID if U_grid is None else U_grid, dtype=float))
    if w_grid.ndim != 1 or u_grid.ndim != 1 or w_grid.size < 2 or u_grid.size < 2:
        raise ValueError("omega_grid and U_grid must be 1-D with at least two points")
    w_grid = w_grid[w_grid < np.pi / dt]
    kw: dict[str, Any] = dict(
        admittance=admittance, limiter=limiter, dt=dt, variant=variant, settle_time=settle_time, periods=periods
    )

    # 1. Grid: h = -Ke P Psi on (U, omega); (33) is h = 1, i.e. r = (log|h|, arg h) = 0.
    psi = describing_function(u_grid[:, None], w_grid[None, :], **kw)
    h = -Ke * np.asarray(plant_response(w_grid))[None, :] * psi
    r = _log_residual(h)
    # 2. Bracket: grid cells where both components change sign, with Re h > 0
    #    at all four corners (arg h continuous there, away from the +-pi cut).
    corners = [r[:-1, :-1], r[1:, :-1], r[:-1, 1:], r[1:, 1:]]
    re_pos = (h.real[:-1, :-1] > 0) & (h.real[1:, :-1] > 0) & (h.real[:-1, 1:] > 0) & (h.real[1:, 1:] > 0)
    cmin = np.minimum.reduce(corners)
    cmax = np.maximum.reduce(corners)
    bracket = re_pos & np.all((cmin <= 0) & (cmax >= 0), axis=-1)
    cells = np.argwhere(bracket)
    if cells.size == 0:
        return ()
    # 3. Refine each bracketed cell by a damped Newton iteration on (log U, omega).
    x = np.stack(
        [
            0.5 * (np.log(u_grid[cells[:, 0]]) + np.log(u_grid[cells[:, 0] + 1])),
            0.5 * (w_grid[cells[:, 1]] + w_grid[cells[:, 1] + 1]),
        ],
        -1,
    )
    sols = _newton(plant_response, Ke, x, kw, max_iter)
    found: list[LimitCycle] = []
    for (logu, w), _, stable in sols:
        if not stable:
            continue
        u = float(np.exp(logu))
        res = float(np.abs(Ke * plant_response(np.array([w]))[0] * describing_function(u, w, **kw) + 1.0))
        if res > RESIDUAL_TOL:
            continue
        cycle = LimitCycle(U=u, omega=float(w), frequency_hz=float(w / (2 * np.pi)), residual=res)
        same = [
            i
            for i, c in enumerate(found)
            if abs(np.log(c.U / u)) < DUPLICATE_LOG_U and abs(c.omega - w) < DUPLICATE_REL_OMEGA * w
        ]
        if same:  # the same solution reached from two cells: keep the better one
            if res < found[same[0]].residual:
                found[same[0]] = cycle
            continue
        found.append(cycle)
    return tuple(sorted(found, key=lambda c: c.U))


def _newton(plant_response, Ke, x0: np.ndarray, kw: dict, max_iter: int):
    """Damped Newton on r(log U, omega) = 0 for several starts at once.

    r = (log|h|, arg h), h = -Ke P Psi. The Jacobian is by forward
    differences with steps NEWTON_STEP_LOGU in log U and NEWTON_STEP_OMEGA
    (relative) in omega: large enough to average over the tick-level
    jitter of the numerically evaluated Psi in saturation, where the instants
    at which bounds switch are quantised to control ticks. The base and
    perturbed points use the same evaluation windows, so the rounding of the
    window length does not enter the differences. A step is halved (up to 8
    times) until |r| decreases. Returns [(x, |r|, stable)], stable meaning
    d log|h| / d log U < 0 (property (32) at the solution: a larger
    oscillation shrinks).
    """
    dt = kw["dt"]
    periods = kw["periods"]
    adm, lim, variant = kw["admittance"], kw["limiter"], kw["variant"]
    nyq = np.pi / dt

    def evaluate(logu: np.ndarray, w: np.ndarray, n_win: np.ndarray) -> np.ndarray:
        n_settle = _settle_steps(kw["settle_time"], adm, w, dt)
        psi = _simulate_psi(np.exp(logu), w, n_win, n_settle, adm, lim, dt, variant)
        h = -Ke * np.asarray(plant_response(w)) * psi
        return _log_residual(h)

    x = np.array(x0, dtype=float)
    n = x.shape[0]
    norm = np.full(n, np.inf)
    active = np.ones(n, bool)
    hu, hw = NEWTON_STEP_LOGU, NEWTON_STEP_OMEGA
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        m = idx.size
        xa = x[idx]
        n_win = _window_lengths(xa[:, 1], dt, periods)
        rr = evaluate(
            np.concatenate([xa[:, 0], xa[:, 0] + hu, xa[:, 0]]),
            np.concatenate([xa[:, 1], xa[:, 1], xa[:, 1] * (1 + hw)]),
            np.concatenate([n_win] * 3),
        )
        r0, ru, rw = rr[:m], rr[m : 2 * m], rr[2 * m :]
        jac = np.stack([(ru - r0) / hu, (rw - r0) / (xa[:, 1:2] * hw)], -1)  # (m, 2, 2)
        norm[idx] = np.linalg.norm(r0, axis=-1)
        det = np.linalg.det(jac)
        done = (norm[idx] < NEWTON_TOL) | (np.abs(det) < 1e-12)
        active[idx[done]] = False
        go = ~done
        if not go.any():
            break
        gi = idx[go]
        step = -np.linalg.solve(jac[go], r0[go][..., None])[..., 0]
        step[:, 0] = np.clip(step[:, 0], -2.0, 2.0)  # at most a factor e^2 in U
        step[:, 1] = np.clip(step[:, 1], -0.5 * xa[go, 1], 0.5 * xa[go, 1])
        # Line search: the damped steps lam = 1, 1/2, ..., 1/2^(LINE_SEARCH - 1)
        # in one batch; take the largest that lowers |r|.
        lams = 0.5 ** np.arange(LINE_SEARCH)
        trial = x[gi][None, :, :] + lams[:, None, None] * step[None, :, :]  # (L, g, 2)
        trial[..., 1] = np.clip(trial[..., 1], 1e-3, 0.99 * nyq)
        flat = trial.reshape(-1, 2)
        rt = evaluate(flat[:, 0], flat[:, 1], _window_lengths(flat[:, 1], dt, periods))
        nt = np.linalg.norm(rt, axis=-1).reshape(LINE_SEARCH, gi.size)
        better = nt < norm[gi][None, :]
        first = np.argmax(better, axis=0)
        accepted = better.any(axis=0)
        cols = np.flatnonzero(accepted)
        x[gi[cols]] = trial[first[cols], cols]
        norm[gi[cols]] = nt[first[cols], cols]
        active[gi[~accepted]] = False  # no descent along the Newton direction: stop there
    # Residual and Jacobian at the final points, for the stability test.
    n_win = _window_lengths(x[:, 1], dt, periods)
    rr = evaluate(
        np.concatenate([x[:, 0], x[:, 0] + hu, x[:, 0]]),
        np.concatenate([x[:, 1], x[:, 1], x[:, 1] * (1 + hw)]),
        np.concatenate([n_win] * 3),
    )
    r0, ru, rw = rr[:n], rr[n : 2 * n], rr[2 * n :]
    jac = np.stack([(ru - r0) / hu, (rw - r0) / (x[:, 1:2] * hw)], -1)
    norm = np.linalg.norm(r0, axis=-1)
    det = np.linalg.det(jac)
    return [(x[i], float(norm[i]), bool(det[i] > 0)) for i in range(n)]


def harmonic_balance(
    plant_response: Callable[[np.ndarray], np.ndarray],
    Ke: float,
    *,
    omega_grid=None,
    U_grid=None,
    admittance: AdmittanceParams | None = None,
    limiter: LimiterParams | None = None,
    dt: float = DEFAULT_DT,
    variant: Variant | str = Variant.PROPOSED,
    settle_time: float | None = None,
    periods: int = DEFAULT_PERIODS,
) -> LimitCycle | None:
    """Solve the harmonic-balance equation (33) for a stable limit cycle.

    Finds (U, omega) with Ke P(j omega) Psi(U, omega) = -1 (sign convention:
    f = -Ke p, see the module doc). Psi is evaluated on the grid
    U_grid x omega_grid (one batch); grid cells where both log|Ke P Psi| and
    arg(-Ke P Psi) change sign (with Re(-Ke P Psi) > 0 at the corners) bracket
    solutions; each is refined by a damped Newton iteration on
    (log U, omega) with a finite-difference Jacobian of the numerically
    evaluated Psi.

    Only stable limit cycles are kept. Stability is the Loeb criterion: with
    h = -Ke P Psi and the Jacobian of (log|h|, arg h) with respect to
    (log U, omega), a cycle is stable when its determinant
    d log|h|/d log U * d arg h/d omega - d arg h/d log U * d log|h|/d omega
    is positive. (A slightly growing oscillation, U + dU at s = sigma + j omega,
    has sigma of opposite sign to dU exactly then.) Where arg Psi does not
    depend on U this reduces to the argument of Sec. 3.4: (32),
    d|Psi|/dU < 0, with a phase lag growing with omega. Where the phase lag
    of Psi grows with U it can fail although (32) holds: such a solution is
    an unstable cycle, a threshold above which oscillations grow (it appears
    for stiffnesses below the linear stability limit, together with a stable
    large cycle). Of the stable cycles the one with the smallest U is
    returned: the one an oscillation growing from rest reaches first.

    Args:
        plant_response: P(omega) -> complex, the frequency response from the
            position command q to the robot position p (dimensionless), omega
            in rad/s; e.g. :func:`delay_plant`.
        Ke: environment stiffness, Nm/rad (> 0).
        omega_grid: angular frequencies to bracket on, rad/s (default
            DEFAULT_OMEGA_GRID, 0.2 .. 120 Hz).
        U_grid: force amplitudes to bracket on, Nm (default DEFAULT_U_GRID,
            1e-4 .. 1e4 Nm).
        admittance, limiter, dt, variant, settle_time, periods: as in
            :func:`describing_function`.

    Returns:
        The :class:`LimitCycle` (U in Nm, omega in rad/s, frequency in Hz,
        dimensionless residual), or None when no stable solution with
        residual below RESIDUAL_TOL lies in the grid: e.g. the loop is stable
        (|Ke P Psi| < 1 at the phase crossover for every U), or the variant is
        "linear" (Psi does not depend on U, so there is no isolated solution).
    """
    sols = limit_cycles(
        plant_response,
        Ke,
        omega_grid=omega_grid,
        U_grid=U_grid,
        admittance=admittance,
        limiter=limiter,
        dt=dt,
        variant=variant,
        settle_time=settle_time,
        periods=periods,
    )
    return sols[0] if sols else None
