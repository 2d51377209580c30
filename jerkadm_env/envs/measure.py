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

from ..metrics import CHATTER_CUTOFF_HZ
from .codec import J_MAX

__all__ = ["window_features", "vibration_band_rms", "N_FEATURES", "TAU_SCALE", "TAU_VIB_SCALE", "ACC_VIB_SCALE"]

TAU_SCALE = 10.0  # Nm
TAU_VIB_SCALE = 1.0  # Nm of band RMS
ACC_VIB_SCALE = 1.0  # rad/s^2 of band RMS
#: Features per joint (see :func:`window_features`).
N_FEATURES = 13


@numba.njit(nogil=True, cache=True)
def _window_stats(tau, v_cmd, a_cmd, j_cmd, qd, bound, f, V, A, out):
    """The time-domain features (all but 2, 3 and 6) of (B, n, c) windows into out (B, c, N_FEATURES)."""
    nb, n, nc = tau.shape
    for b in range(nb):
        for c in range(nc):
            s_tau = 0.0
            s_f = 0.0
            for k in range(n):
                s_tau += tau[b, k, c]
                s_f += f[b, k, c]
            m_tau = s_tau / n
            ss_tau = ss_v = ss_a = ss_j = ss_qd = 0.0
            at_v = at_a = at_j = 0
            for k in range(n):
                d = tau[b, k, c] - m_tau
                ss_tau += d * d
                ss_v += v_cmd[b, k, c] * v_cmd[b, k, c]
                ss_a += a_cmd[b, k, c] * a_cmd[b, k, c]
                ss_j += j_cmd[b, k, c] * j_cmd[b, k, c]
                ss_qd += qd[b, k, c] * qd[b, k, c]
                code = abs(bound[b, k, c])
                at_v += code == 1
                at_a += code == 2
                at_j += code == 3
            out[b, c, 0] = m_tau / TAU_SCALE
            out[b, c, 1] = np.sqrt(ss_tau / n) / TAU_SCALE
            out[b, c, 4] = np.sqrt(ss_v / n) / V[b]
            out[b, c, 5] = np.sqrt(ss_a / n) / A[b]
            out[b, c, 7] = np.sqrt(ss_j / n) / J_MAX
            out[b, c, 8] = np.sqrt(ss_qd / n) / V[b]
            out[b, c, 9] = at_v / n
            out[b, c, 10] = at_a / n
            out[b, c, 11] = at_j / n
            out[b, c, 12] = s_f / n / TAU_SCALE


@numba.njit(nogil=True, cache=True)
def _detrend_into(x, linear, out, slot):
    """x (B, n, c) minus its mean (and, if ``linear``, its least-squares line) along time, into
    out[:, slot] of shape (n, S, B, c): :func:`jerkadm_env.metrics.detrend_linear` per window."""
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
    """Frequencies (Hz) of an n-point rfft and the one-sided band weights f >= f_lo of
    :func:`jerkadm_env.metrics.band_rms`, shaped to broadcast over ndim - 1 trailing axes."""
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
    """Band RMS above ``cutoff_hz`` (linear trend removed) of f_hat_c (Nm) and of a (rad/s^2)
    over the trailing windows ``tau_hist``, ``acc_hist`` of shape (B, n, c); each (B, c).
    Those of :func:`jerkadm_env.metrics.band_rms`, from one FFT of both."""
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
