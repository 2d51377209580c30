"""What the tuning env measures about a window: pure functions over a batch of windows.

Everything here is computed from quantities a real UR3e running the
controller can measure (motor torque estimate f_hat_c = k_c c, the commanded
v, a, j, the measured velocity, which bound was active, the admittance input
f), so the env, the native vector env and a deployment on a robot share it.

Arrays carry a leading batch axis B (one window per robot), then time n,
then the c controlled joints: shape (B, n, c). Units: Nm, rad/s, rad/s^2,
rad/s^3, s.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

from ..control.layout import CLOCK_K, CLOCK_TICKS, S_Q, S_V, TALLY_EMPTY, TALLY_STEPS
from ..loop.window import ST_OK, ST_PROTECTIVE_STOP, run_window
from ..metrics import CHATTER_CUTOFF_HZ
from .codec import J_MAX

__all__ = [
    "window_features",
    "vibration_band_rms",
    "measure_window",
    "METRIC_ROWS",
    "N_FEATURES",
    "TAU_SCALE",
    "TAU_VIB_SCALE",
    "ACC_VIB_SCALE",
    "RESP_SCALE",
    "observation_into",
    "env_window",
    "batch_window",
    "ROW_W_VIBRATION",
    "ROW_W_RESPONSIVENESS",
    "ROW_PERIOD",
    "ROW_PREFERENCE",
    "N_ROW",
    "INFO_METRICS",
    "INFO_STOP",
    "INFO_TIME",
    "INFO_PREFERENCE",
    "INFO_LIMITER",
    "N_INFO",
    "new_items",
    "set_item",
]

TAU_SCALE = 10.0  # Nm
RESP_SCALE = 0.01  # rad of RMS tracking error against the ideal proxy
TAU_VIB_SCALE = 1.0  # Nm of band RMS
ACC_VIB_SCALE = 1.0  # rad/s^2 of band RMS
#: Features per joint (see :func:`window_features`).
N_FEATURES = 13
# The episode's row (float64) a sub-env keeps for :func:`batch_window`: the reward's weights
# (vibration, responsiveness), the control period T (s) and the preference w (NaN: none).
ROW_W_VIBRATION = 0
ROW_W_RESPONSIVENESS = 1
ROW_PERIOD = 2
ROW_PREFERENCE = 3
N_ROW = 4


@numba.njit(nogil=True, cache=True)
def _column_stats(tau, jt, v_cmd, a_cmd, j_cmd, qd, jq, bound, f, c, n, V, A, out):
    """The time-domain features (all but 2, 3 and 6) of one joint's window into out (N_FEATURES,).

    Rows 0..n-1 of column ``jt`` of ``tau`` (f_hat_c, Nm) and ``jq`` of ``qd`` (rad/s), column c
    of the others.
    """
    s_tau = 0.0
    s_f = 0.0
    for k in range(n):
        s_tau += tau[k, jt]
        s_f += f[k, c]
    m_tau = s_tau / n
    ss_tau = ss_v = ss_a = ss_j = ss_qd = 0.0
    at_v = at_a = at_j = 0
    for k in range(n):
        d = tau[k, jt] - m_tau
        ss_tau += d * d
        ss_v += v_cmd[k, c] * v_cmd[k, c]
        ss_a += a_cmd[k, c] * a_cmd[k, c]
        ss_j += j_cmd[k, c] * j_cmd[k, c]
        ss_qd += qd[k, jq] * qd[k, jq]
        code = abs(bound[k, c])
        at_v += code == 1
        at_a += code == 2
        at_j += code == 3
    out[0] = m_tau / TAU_SCALE
    out[1] = np.sqrt(ss_tau / n) / TAU_SCALE
    out[4] = np.sqrt(ss_v / n) / V
    out[5] = np.sqrt(ss_a / n) / A
    out[7] = np.sqrt(ss_j / n) / J_MAX
    out[8] = np.sqrt(ss_qd / n) / V
    out[9] = at_v / n
    out[10] = at_a / n
    out[11] = at_j / n
    out[12] = s_f / n / TAU_SCALE


@numba.njit(nogil=True, cache=True)
def _window_stats(tau, v_cmd, a_cmd, j_cmd, qd, bound, f, V, A, out):
    """The time-domain features (all but 2, 3 and 6) of (B, n, c) windows into out (B, c, N_FEATURES)."""
    nb, n, nc = tau.shape
    for b in range(nb):
        for c in range(nc):
            _column_stats(
                tau[b], c, v_cmd[b], a_cmd[b], j_cmd[b], qd[b], c, bound[b], f[b], c, n, V[b], A[b], out[b, c]
            )


@numba.njit(nogil=True, cache=True)
def _detrend_into(x, linear, out, slot):
    """Detrend x (B, n, c) along time into out[:, slot] of shape (n, S, B, c).

    x minus its mean (and, if ``linear``, its least-squares line) along time:
    :func:`jerkadm_env.metrics.detrend_linear` per window.
    """
    nb, n, nc = x.shape
    mid = (n - 1) / 2.0
    tt = 0.0
    for k in range(n):
        tt += (k - mid) * (k - mid)
    tt = max(tt, 1e-300)
    for b in range(nb):
        for c in range(nc):
            mean = 0.0
            for k in range(n):
                mean += x[b, k, c]
            mean /= n
            slope = 0.0
            if linear:
                for k in range(n):
                    slope += (k - mid) * (x[b, k, c] - mean)
                slope /= tt
            for k in range(n):
                out[k, slot, b, c] = x[b, k, c] - mean - slope * (k - mid)


@functools.cache
def _band_weights(n: int, dt: float, f_lo: float, ndim: int) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) of an n-point rfft and the one-sided band weights f >= f_lo.

    The weights of :func:`jerkadm_env.metrics.band_rms`; both shaped to broadcast over ndim - 1 trailing axes.
    """
    freqs = np.fft.rfftfreq(n, dt)
    weight = np.full(freqs.shape, 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    shape = (-1,) + (1,) * (ndim - 1)
    return freqs.reshape(shape), (weight * (freqs >= f_lo)).reshape(shape)


def _band_power(x: np.ndarray, dt: float, f_lo: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-sided power spectrum of x (n, ...) along axis 0, its frequencies (Hz) and the band weights."""
    spec = np.fft.rfft(x, axis=0)
    power = spec.real**2 + spec.imag**2
    freqs, band = _band_weights(x.shape[0], float(dt), float(f_lo), x.ndim)
    return power, freqs, band


def window_features(tau, v_cmd, a_cmd, j_cmd, qd, bound, f, *, V, A, dt: float) -> np.ndarray:
    """Per-joint window features, (B, c, N_FEATURES), each scaled to about unit size.

    | idx | feature | scale |
    |-----|---------|-------|
    | 0 | mean of f_hat_c | / 10 Nm |
    | 1 | std of f_hat_c | / 10 Nm |
    | 2 | band RMS of f_hat_c above 10 Hz (vibration) | / 1 Nm |
    | 3 | spectral centroid of f_hat_c above 10 Hz | / the Nyquist frequency |
    | 4 | RMS of commanded velocity v | / V rad/s |
    | 5 | RMS of commanded acceleration a | / A rad/s^2 |
    | 6 | band RMS of a above 10 Hz | / A rad/s^2 |
    | 7 | RMS of commanded jerk j | / J_MAX rad/s^3 |
    | 8 | RMS of measured velocity v_s | / V rad/s |
    | 9-11 | fraction of ticks at the velocity, acceleration, jerk bound | 1 |
    | 12 | mean admittance input f (after the deadzone) | / 10 Nm |

    The band RMS (linear trend removed) and the centroid (mean removed) are those of
    :func:`jerkadm_env.metrics.band_rms` and :func:`~jerkadm_env.metrics.spectral_centroid`,
    from one FFT of the three signals; the rest is one compiled pass.

    Args:
        tau, v_cmd, a_cmd, j_cmd, qd, f: (B, n, c) windows (Nm, rad/s, rad/s^2, rad/s^3, rad/s, Nm).
        bound: (B, n, c) Bound codes.
        V, A: velocity (rad/s) and acceleration (rad/s^2) limits, scalars or (B,).
        dt: control period T, s.
    """
    nb, n, nc = tau.shape
    V = np.broadcast_to(np.asarray(V, dtype=np.float64), (nb,))
    A = np.broadcast_to(np.asarray(A, dtype=np.float64), (nb,))
    out = np.zeros((nb, nc, N_FEATURES))
    _window_stats(
        tau, v_cmd, a_cmd, j_cmd, qd, bound.astype(np.int64), f, np.ascontiguousarray(V), np.ascontiguousarray(A), out
    )
    signals = np.empty((n, 3, nb, nc))  # tau and a without their lines, tau without its mean
    _detrend_into(tau, True, signals, 0)
    _detrend_into(a_cmd, True, signals, 1)
    _detrend_into(tau, False, signals, 2)
    power, freqs, band = _band_power(signals, dt, CHATTER_CUTOFF_HZ)
    band_rms = np.sqrt((band * power[:, :2]).sum(axis=0)) / n  # (2, B, c)
    centroid_power = power[:, 2] * (freqs[:, 0] >= CHATTER_CUTOFF_HZ)
    total = centroid_power.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = np.where(
            total > 0, (centroid_power * freqs[:, 0]).sum(axis=0) / np.where(total > 0, total, 1.0), 0.0
        )
    out[:, :, 2] = band_rms[0] / TAU_VIB_SCALE
    out[:, :, 3] = centroid * 2.0 * dt  # / the Nyquist frequency 1/(2T)
    out[:, :, 6] = band_rms[1] / A[:, None]
    return out


def vibration_band_rms(tau_hist, acc_hist, dt: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Band RMS above ``cutoff_hz`` (Hz; linear trend removed) of f_hat_c (Nm) and of a (rad/s^2).

    Over the trailing windows ``tau_hist``, ``acc_hist`` of shape (B, n, c); each (B, c).
    Those of :func:`jerkadm_env.metrics.band_rms`, from one FFT of both.
    """
    n = tau_hist.shape[1]
    if n < 2:
        zero = np.zeros((tau_hist.shape[0], tau_hist.shape[2]))
        return zero, zero.copy()
    signals = np.empty((n, 2, tau_hist.shape[0], tau_hist.shape[2]))
    _detrend_into(np.ascontiguousarray(tau_hist), True, signals, 0)
    _detrend_into(np.ascontiguousarray(acc_hist), True, signals, 1)
    power, _, band = _band_power(signals, dt, cutoff_hz)
    rms = np.sqrt((band * power).sum(axis=0)) / n
    return rms[0], rms[1]


# =============================================================================
# The whole measurement of one robot's window in one compiled call (the env's per-step path)
# =============================================================================
#: Rows of :func:`measure_window`'s ``metrics`` output, in order.
METRIC_ROWS = ("vibration", "responsiveness", "vib_tau_Nm", "vib_acc_rad_s2", "resp_err_rad")
N_METRICS = len(METRIC_ROWS)
# The rows of :func:`batch_window`'s ``finfo`` (float64, (N_INFO, robots)): the metrics (METRIC_ROWS
# from INFO_METRICS on), the stop term, the time (s) and w (NaN: none); the limiter's J, J_y, J_s,
# P and H (INFO_LIMITER on), which the native vector env writes itself.
INFO_METRICS = 0
INFO_STOP = N_METRICS
INFO_TIME = N_METRICS + 1
INFO_PREFERENCE = N_METRICS + 2
INFO_LIMITER = N_METRICS + 3
N_INFO = INFO_LIMITER + 5


@numba.njit(nogil=True, cache=True)
def _detrended(x, n, c, linear, out):
    """Detrend column c of x[:n] into out[:n].

    x[:n, c] minus its mean (and, if ``linear``, its least-squares line), into out[:n]: the
    operations of :func:`_detrend_into` for one column.
    """
    mid = (n - 1) / 2.0
    tt = 0.0
    for k in range(n):
        tt += (k - mid) * (k - mid)
    tt = max(tt, 1e-300)
    mean = 0.0
    for k in range(n):
        mean += x[k, c]
    mean /= n
    slope = 0.0
    if linear:
        for k in range(n):
            slope += (k - mid) * (x[k, c] - mean)
        slope /= tt
    for k in range(n):
        out[k] = x[k, c] - mean - slope * (k - mid)


@numba.njit(nogil=True, cache=True)
def _bin_power(x, n, k):
    """|X_k|^2 of the n-point DFT of x[:n]."""
    re = 0.0
    im = 0.0
    w = 2.0 * np.pi * k / n
    for t in range(n):
        re += x[t] * np.cos(w * t)
        im -= x[t] * np.sin(w * t)
    return re * re + im * im


@numba.njit(nogil=True, cache=True)
def _band_rms_parseval(x, n, dt, f_lo):
    """The one-sided band RMS above f_lo (Hz) of x[:n].

    :func:`jerkadm_env.metrics.band_rms` of an already detrended x: by Parseval, the whole power
    less that of the bins below f_lo.
    """
    total = 0.0
    for t in range(n):
        total += x[t] * x[t]
    total *= n
    k = 0
    while k <= n // 2 and k / (n * dt) < f_lo:
        weight = 1.0 if (k == 0 or 2 * k == n) else 2.0
        total -= weight * _bin_power(x, n, k)
        k += 1
    return np.sqrt(max(total, 0.0)) / n


@numba.njit(nogil=True, cache=True)
def _centroid(x, n, dt, f_lo):
    """Power-weighted mean frequency (Hz) of x[:n] above f_lo (Hz), 0 without power.

    x with its mean removed: :func:`jerkadm_env.metrics.spectral_centroid`.
    """
    num = 0.0
    den = 0.0
    for k in range(n // 2 + 1):
        f = k / (n * dt)
        if f >= f_lo:
            p = _bin_power(x, n, k)
            num += p * f
            den += p
    return num / den if den > 0.0 else 0.0


@numba.njit(nogil=True, cache=True)
def measure_window(
    n, tau6, v_cmd, a_cmd, j_cmd, qd6, bound, f, q6, pd, joints, V, A, dt,
    hist_tau, hist_acc, hist_len, vib_cutoff_hz, ideal, before, feats, metrics,
):  # fmt: skip
    """Everything the env measures about one robot's window of ``n`` >= 2 ticks, in one call.

    The features of :func:`window_features` (into ``feats``, (c, N_FEATURES)); the trailing
    vibration history (``hist_tau``, ``hist_acc``: (keep, c) rows, ``hist_len[0]`` of them
    filled, updated here) and its band RMS above ``vib_cutoff_hz`` (:func:`vibration_band_rms`);
    the ideal admittance's response (:class:`jerkadm_env.control.IdealAdmittance`, as its
    recursion) and the RMS error of the measured q against it; into ``metrics`` the rows of
    METRIC_ROWS (the env's reward terms before weighting, and their parts).

    Args:
        tau6, qd6, q6: (>= n, 6) f_hat_c (Nm), measured velocity (rad/s), measured q (rad).
        v_cmd, a_cmd, j_cmd, f, pd: (>= n, c) commanded v, a, j, the force f (Nm) and p_d (rad).
        bound: (>= n, c) Bound codes. joints: (c,) controlled joints.
        V, A: rad/s, rad/s^2. dt: T, s.
        ideal: (3, c) c1, c2, c3 of the recursion e_k = c1 e_{k-1} - c2 e_{k-2} + c3 f_k.
        before: (4, c) q (rad) and v (rad/s) of the controller, p_{d,k-1} and p_{d,k-2} (rad)
            before the window.
    """
    nc = joints.shape[0]
    keep = hist_tau.shape[0]
    # the trailing history: drop the oldest rows, append this window
    old = min(hist_len[0], keep - min(n, keep))
    start = hist_len[0] - old
    for r in range(old):
        for c in range(nc):
            hist_tau[r, c] = hist_tau[start + r, c]
            hist_acc[r, c] = hist_acc[start + r, c]
    first = n - min(n, keep)
    for r in range(n - first):
        for c in range(nc):
            hist_tau[old + r, c] = tau6[first + r, joints[c]]
            hist_acc[old + r, c] = a_cmd[first + r, c]
    m = old + n - first
    hist_len[0] = m
    x = np.empty(max(n, m))
    col = np.empty((n, 1))
    vib_sum = tau_sum = acc_sum = err_sum = 0.0
    for c in range(nc):
        j = joints[c]
        _column_stats(tau6, j, v_cmd, a_cmd, j_cmd, qd6, j, bound, f, c, n, V, A, feats[c])
        # the chatter band of f_hat_c and a, and f_hat_c's centroid
        for k in range(n):
            col[k, 0] = tau6[k, j]
        _detrended(col, n, 0, True, x)
        feats[c, 2] = _band_rms_parseval(x, n, dt, CHATTER_CUTOFF_HZ) / TAU_VIB_SCALE
        _detrended(col, n, 0, False, x)
        feats[c, 3] = _centroid(x, n, dt, CHATTER_CUTOFF_HZ) * 2.0 * dt
        _detrended(a_cmd, n, c, True, x)
        feats[c, 6] = _band_rms_parseval(x, n, dt, CHATTER_CUTOFF_HZ) / A
        # the reward's vibration band over the trailing history
        vt = va = 0.0
        if m >= 2:
            _detrended(hist_tau, m, c, True, x)
            vt = _band_rms_parseval(x, m, dt, vib_cutoff_hz)
            _detrended(hist_acc, m, c, True, x)
            va = _band_rms_parseval(x, m, dt, vib_cutoff_hz)
        vib_sum += vt / TAU_VIB_SCALE + va / ACC_VIB_SCALE
        tau_sum += vt
        acc_sum += va
        # the ideal admittance (5) from the controller's state before the window
        e1 = before[0, c] - before[2, c]
        e2 = before[0, c] - dt * before[1, c] - before[3, c]
        ss_e = 0.0
        for k in range(n):
            e = ideal[0, c] * e1 - ideal[1, c] * e2 + ideal[2, c] * f[k, c]
            d = q6[k, j] - (pd[k, c] + e)
            ss_e += d * d
            e2 = e1
            e1 = e
        err_sum += np.sqrt(ss_e / n)
    metrics[0] = -(vib_sum / nc) / 2.0
    metrics[1] = -(err_sum / nc) / RESP_SCALE
    metrics[2] = tau_sum / nc
    metrics[3] = acc_sum / nc
    metrics[4] = err_sum / nc


@numba.njit(nogil=True, cache=True)
def observation_into(feats, measured, joints, u, w, clip, out):
    """The observation of :func:`jerkadm_env.envs.tuning_env.observation_vector` into ``out`` (float32).

    The features (c, N_FEATURES) of the controlled joints in the 6-joint layout (zeros
    where not ``measured``), the joint mask, the parameters in force 2u - 1, then w unless it is
    NaN; NaN to 0, each entry clipped to +-``clip``.
    """
    n_joints = (out.shape[0] - u.shape[0] - (0 if np.isnan(w) else 1)) // (N_FEATURES + 1)
    for i in range(n_joints * (N_FEATURES + 1)):
        out[i] = 0.0
    for c in range(joints.shape[0]):
        out[n_joints * N_FEATURES + joints[c]] = 1.0
        if measured:
            for i in range(N_FEATURES):
                out[joints[c] * N_FEATURES + i] = _clip_finite(feats[c, i], clip)
    base = n_joints * (N_FEATURES + 1)
    for i in range(u.shape[0]):
        out[base + i] = _clip_finite(2.0 * u[i] - 1.0, clip)
    if not np.isnan(w):
        out[base + u.shape[0]] = _clip_finite(w, clip)


@numba.njit(nogil=True, cache=True)
def _clip_finite(x, clip):
    """np.clip(np.nan_to_num(x, nan=0, posinf=clip, neginf=-clip), -clip, clip)."""
    if np.isnan(x):
        return 0.0
    return min(max(x, -clip), clip)


@numba.njit(nogil=True, cache=True)
def env_window(
    n_ticks, plant, hand, est, ctrl, wcfg, joints, pd, fd, accel_step, noise, hand_target, log, switch, meas, obs
):
    """One env step's compiled part in one call: the window, its measurement and the observation.

    :func:`jerkadm_env.loop.window.run_window` with its arguments (the first 14, from
    :meth:`jerkadm_env.tasks.experiment.Experiment.window_call`), then, where it ran >= 2 ticks,
    :func:`measure_window` of its log, then :func:`observation_into`: the same calls, in the
    same order, as the env makes one by one.

    Args:
        meas: (V rad/s, A rad/s^2, T s, hist_tau, hist_acc, hist_len, vibration cutoff Hz,
            ideal, before, feats, metrics): :func:`measure_window`'s arguments after ``joints``.
        obs: (u, w, clip, out): :func:`observation_into`'s arguments after ``joints``.

    Returns:
        (ticks run, status code, measured).
    """
    ran, code = run_window(
        n_ticks, plant, hand, est, ctrl, wcfg, joints, pd, fd, accel_step, noise, hand_target, log, switch
    )
    V, A, dt, hist_tau, hist_acc, hist_len, cutoff, ideal, before, feats, metrics = meas
    u, w, clip, out = obs
    measured = ran >= 2
    if measured:
        log_pd, _q_cmd, v_cmd, a_cmd, j_cmd, _j_star, f, q, qd, _target_qd, tau, _contact, _hand_force, bound = log
        measure_window(
            ran, tau, v_cmd, a_cmd, j_cmd, qd, bound, f, q, log_pd, joints, V, A, dt,
            hist_tau, hist_acc, hist_len, cutoff, ideal, before, feats, metrics,
        )  # fmt: skip
    observation_into(feats, measured, joints, u, w, clip, out)
    return ran, code, measured


@numba.njit(nogil=True, cache=True)
def noise_window(rng, block, pos, std, n, scratch):
    """The next ``n`` rows of a robot's current noise (A), taken from its estimator's block.

    :meth:`jerkadm_env.robots.sensing.ForceEstimator.noise_rows`, compiled, on its estimator's
    ``rng`` and ``noise_block`` (block, [next row], std): rows of the block where they lie in it,
    else copied into ``scratch`` around a new block, drawn in place as ``rng.standard_normal``
    times std (the same numbers, in the same order). No noise (an empty block): ``scratch``'s zeros.
    """
    end = block.shape[0]
    if end == 0:
        return scratch[:n]
    nxt = pos[0]
    if nxt + n <= end:
        pos[0] = nxt + n
        return block[nxt : nxt + n]
    done = 0
    while done < n:
        if nxt >= end:
            for i in range(end):
                for j in range(block.shape[1]):
                    block[i, j] = rng.standard_normal() * std[j]
            nxt = 0
        take = min(n - done, end - nxt)
        scratch[done : done + take] = block[nxt : nxt + take]
        nxt += take
        done += take
    pos[0] = nxt
    return scratch[:n]


@numba.njit(nogil=True, cache=True)
def batch_window(
    items,
    rngs,
    robots,
    k0,
    n_ticks,
    switch,
    rows,
    u,
    clip,
    obs,
    rewards,
    truncated,
    status,
    contact,
    finfo,
    ran,
    measured,
    switched,
):
    """Robots' env steps in one call: for each, :func:`env_window` of its next window, from its state.

    For position b of ``robots`` (sub-env r = robots[b]): the state before the window (what the
    env's ``begin_step`` notes: the controller's q and v, p_d of the two ticks before), the hand's
    spring, then :func:`env_window` of ticks k0[b]..k0[b] + n_ticks[b] - 1 with the arguments of
    ``items[r]`` (:meth:`jerkadm_env.tasks.experiment.Experiment.batch_item`, then the measurement's
    arguments, the observation's length without its plant tail, the episode's row (ROW_*) and the
    plant tail): p_d and the log are rows of the episode's, the current noise the estimator's next
    rows (:func:`noise_window`, its generator ``rngs[r]``), the limiter switch at switch[b] to
    rows[b] ((8, 1) coefficient rows; -1: none), the observation into obs[r] from u[b] and the
    episode's w (NaN: none), then the plant tail.

    Then the bookkeeping the env would do: the experiment's clock (the ticks run) and the
    controller's tally (its steps, those of the empty-L_k rule); where the window ran to its end
    (status OK), the reward ``w_vib * vibration + w_resp * responsiveness`` into rewards[r] and
    whether the episode's ticks are all run into truncated[r] (a window that stopped leaves them
    to the env's ``finish_window``).

    Writes, at r: the status code (status), the contact of the last tick (contact), the info's
    numbers (finfo[:, r], rows INFO_*: the metrics of METRIC_ROWS, zeros unmeasured; the stop
    term 0; the time, s; w); at b: the ticks run (ran), whether it measured (measured) and
    whether the decision took effect inside it (switched).

    Returns:
        How many of the windows stopped (status not OK), so that the caller touches no array
        where none did.
    """
    stopped = 0
    for b in range(robots.shape[0]):
        r = robots[b]
        (plant, hand, est, ctrl, wcfg, joints, fd, accel_step, pd_all, noise_state, scratch, no_target,
         log_rows, contact_all, hand_force_all, bound, tendon_kd, _no_rows, counters, clock, tally, meas, n_obs,
         row, tail) = items[r]  # fmt: skip
        k = k0[b]
        n = n_ticks[b]
        before = meas[8]
        state = ctrl[0]
        for c in range(joints.shape[0]):
            before[0, c] = state[S_Q, c]
            before[1, c] = state[S_V, c]
            before[2, c] = pd_all[max(k - 1, 0), c]
            before[3, c] = pd_all[max(k - 2, 0), c]
        t = wcfg[3]
        if t >= 0:
            hand[3][0] = tendon_kd[0][t]
            hand[3][1] = tendon_kd[1][t]
        counters[0] = 0
        counters[1] = 0
        block, pos, std = noise_state
        noise = noise_window(rngs[r], block, pos, std, n, scratch)
        log = log_rows + (contact_all[k : k + n], hand_force_all[k : k + n], bound)
        w = row[ROW_PREFERENCE]
        done, code, ok = env_window(
            n, plant, hand, est, ctrl, wcfg, joints, pd_all[k : k + n], fd, accel_step, noise, no_target, log,
            (switch[b], rows[b]), meas, (u[b], w, clip, obs[r, :n_obs]),
        )  # fmt: skip
        for i in range(tail.shape[0]):
            obs[r, n_obs + i] = tail[i]
        ran[b] = done
        status[r] = code
        measured[b] = ok
        contact[r] = contact_all[k + done - 1] if k + done > 0 else False
        values = meas[10]
        for i in range(N_METRICS):
            finfo[INFO_METRICS + i, r] = values[i] if ok else 0.0
        finfo[INFO_STOP, r] = 0.0
        finfo[INFO_TIME, r] = (k + done) * row[ROW_PERIOD]
        finfo[INFO_PREFERENCE, r] = w
        switched[b] = counters[1] != 0
        clock[CLOCK_K] = k + done
        tally[TALLY_STEPS] += done + (1 if code == ST_PROTECTIVE_STOP else 0)
        tally[TALLY_EMPTY] += counters[0]
        if code == ST_OK:
            vibration, responsiveness = finfo[INFO_METRICS, r], finfo[INFO_METRICS + 1, r]
            rewards[r] = row[ROW_W_VIBRATION] * vibration + row[ROW_W_RESPONSIVENESS] * responsiveness + 0.0
            truncated[r] = clock[CLOCK_K] >= clock[CLOCK_TICKS]
        else:
            stopped += 1
    return stopped


@numba.njit(cache=True)
def new_items(item, n):
    """A numba typed List of ``n`` copies of ``item``: :func:`batch_window`'s ``items`` to fill with :func:`set_item`."""
    out = numba.typed.List()
    for _ in range(n):
        out.append(item)
    return out


@numba.njit(cache=True)
def set_item(items, i, item):
    """items[i] = item, for a typed List of :func:`new_items` (compiled, so that it is cached)."""
    items[i] = item
