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

import numpy as np

from ..metrics import band_rms, spectral_centroid
from .codec import J_MAX

__all__ = ["window_features", "vibration_band_rms", "N_FEATURES", "TAU_SCALE", "TAU_VIB_SCALE", "ACC_VIB_SCALE"]

TAU_SCALE = 10.0  # Nm
TAU_VIB_SCALE = 1.0  # Nm of band RMS
ACC_VIB_SCALE = 1.0  # rad/s^2 of band RMS
#: Features per joint (see :func:`window_features`).
N_FEATURES = 13


def _time_first(x: np.ndarray) -> np.ndarray:
    return np.moveaxis(x, 1, 0)  # (n, B, c): the metrics' time axis first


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

    Args:
        tau, v_cmd, a_cmd, j_cmd, qd, f: (B, n, c) windows (Nm, rad/s, rad/s^2, rad/s^3, rad/s, Nm).
        bound: (B, n, c) Bound codes.
        V, A: velocity (rad/s) and acceleration (rad/s^2) limits, scalars or (B,).
        dt: control period T, s.
    """
    V = np.reshape(np.asarray(V, dtype=np.float64), (-1, 1))
    A = np.reshape(np.asarray(A, dtype=np.float64), (-1, 1))
    code = np.abs(bound.astype(np.int16))
    rms = lambda x: np.sqrt(np.mean(x * x, axis=1))  # noqa: E731
    cols = [
        tau.mean(axis=1) / TAU_SCALE,
        tau.std(axis=1) / TAU_SCALE,
        band_rms(_time_first(tau), dt, detrend="linear") / TAU_VIB_SCALE,
        spectral_centroid(_time_first(tau), dt) * 2.0 * dt,  # / the Nyquist frequency 1/(2T)
        rms(v_cmd) / V,
        rms(a_cmd) / A,
        band_rms(_time_first(a_cmd), dt, detrend="linear") / A,
        rms(j_cmd) / J_MAX,
        rms(qd) / V,
        np.mean(code == 1, axis=1),
        np.mean(code == 2, axis=1),
        np.mean(code == 3, axis=1),
        f.mean(axis=1) / TAU_SCALE,
    ]
    return np.stack(cols, axis=-1)


def vibration_band_rms(tau_hist, acc_hist, dt: float, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Band RMS above ``cutoff_hz`` (linear trend removed) of f_hat_c (Nm) and of a (rad/s^2)
    over the trailing windows ``tau_hist``, ``acc_hist`` of shape (B, n, c); each (B, c)."""
    return (band_rms(_time_first(tau_hist), dt, cutoff_hz, detrend="linear"),
            band_rms(_time_first(acc_hist), dt, cutoff_hz, detrend="linear"))
